"""LinkInertia's input checks (mpic._checks wording): each bad field is named with what was
expected; a good one is stored read-only."""

import numpy as np
import pytest

from mpic.robot.inertia import LinkInertia, inertia_six, inertia_tensor

I6 = [0.1, 0.2, 0.3, 0.0, 0.0, 0.0]  # ixx iyy izz ixy ixz iyz [kg*m^2]


def test_good_values_are_stored_read_only():
    li = LinkInertia([1.0, 2.0], np.zeros((2, 3)), [I6, I6])
    assert li.mass.shape == (2,) and not li.mass.flags.writeable
    np.testing.assert_array_equal(inertia_six(inertia_tensor(I6)), I6)


@pytest.mark.parametrize("mass, com, inertia, match", [
    ([1.0, -1.0], np.zeros((2, 3)), [I6, I6], r"mass: expected values > 0 kg"),
    ([1.0, np.nan], np.zeros((2, 3)), [I6, I6], r"mass: expected finite values"),
    (1.0, np.zeros((1, 3)), [I6], r"mass: expected shape \(n,\) with n >= 1, got \(\)"),
    ([1.0], np.zeros((2, 3)), [I6], r"com: expected shape \(1, 3\), got \(2, 3\)"),
    ([1.0], [[0.0, np.inf, 0.0]], [I6], r"com: expected finite values"),
    ([1.0], np.zeros((1, 3)), [I6[:5]], r"inertia: expected shape \(1, 6\), got \(1, 5\)"),
    ([1.0], np.zeros((1, 3)), [[np.nan] * 6], r"inertia: expected finite values"),
    ([1.0], np.zeros((1, 3)), [[-0.1, 0.2, 0.3, 0, 0, 0]],
     r"inertia\[0\]: expected a positive-definite tensor"),
])
def test_bad_values_name_the_field(mass, com, inertia, match):
    with pytest.raises(ValueError, match=match):
        LinkInertia(mass, com, inertia)
