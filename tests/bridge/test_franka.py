"""FrankaRobot's construction checks (no robot or libfranka needed: it connects in start())."""

import numpy as np
import pytest

from mpic.bridge.franka import FrankaRobot
from mpic.robot.chain import panda


@pytest.mark.parametrize("kw, message", [
    ({"substeps": 0}, r"^substeps: expected an int >= 1, got 0$"),
    ({"substeps": 2.5}, r"^substeps: expected an int >= 1, got 2.5$"),
    ({"dt": 0.0}, r"^dt: expected a finite value > 0 s, got 0.0$"),
    ({"dt": float("nan")}, r"^dt: expected a finite value > 0 s, got nan$"),
])
def test_bad_period_or_substeps_raise_naming_the_value(kw, message):
    with pytest.raises(ValueError, match=message):
        FrankaRobot("127.0.0.1", panda(), np.ones(7), np.ones(7), **kw)


def test_servo_period_is_the_control_period_over_the_substeps():
    robot = FrankaRobot("127.0.0.1", panda(), np.ones(7), np.ones(7), dt=0.01, substeps=5)
    assert robot.substeps == 5 and robot.servo_dt == pytest.approx(0.002)
