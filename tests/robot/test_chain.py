"""SerialChain's rate limits (velocity, acceleration, jerk): optional, validated, kept by
with_tool, and the Panda's published values (libfranka rate_limiting.h)."""

import numpy as np
import pytest

from mpic.robot import panda as panda_data
from mpic.robot.chain import SerialChain, Tool, homogeneous, panda


def _two_link(**kw):
    limits = {"q_min": [-2, -2], "q_max": [2, 2], "dq_max": [1, 1], "tau_max": [10, 10]} | kw
    return SerialChain.from_joint_origins(
        "two", [[0, 0, 0], [0.3, 0, 0]], [[0, 0, 0], [0, 0, 0]], [[0, 0, 1], [0, 0, 1]],
        flange_transform=homogeneous(t=[0.3, 0, 0]), tool=Tool.flange(), **limits)


def test_panda_rate_limits_are_libfrankas():
    c = panda()
    dq, ddq, dddq = c.rate_limits()
    np.testing.assert_array_equal(dq, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_array_equal(ddq, [15, 7.5, 10, 12.5, 15, 20, 20])
    np.testing.assert_array_equal(dddq, [7500, 3750, 5000, 6250, 7500, 10000, 10000])
    np.testing.assert_array_equal(ddq, panda_data.DDQ_MAX)
    assert not ddq.flags.writeable and not dddq.flags.writeable


def test_with_tool_keeps_the_rate_limits():
    c = panda().with_tool(Tool.chalk())
    assert c.tool.name == "chalk"
    np.testing.assert_array_equal(c.ddq_max, panda_data.DDQ_MAX)
    np.testing.assert_array_equal(c.dddq_max, panda_data.DDDQ_MAX)


def test_rate_limits_are_optional_and_named_when_missing():
    c = _two_link()
    assert c.ddq_max is None and c.dddq_max is None
    with pytest.raises(ValueError, match="ddq_max"):
        c.rate_limits()
    c = _two_link(ddq_max=[5, 5])
    with pytest.raises(ValueError, match="dddq_max"):
        c.rate_limits()
    c = _two_link(ddq_max=[5, 5], dddq_max=[100, 200])
    np.testing.assert_array_equal(c.rate_limits()[2], [100, 200])
    np.testing.assert_array_equal(c.with_tool(Tool.pushing_tip()).ddq_max, [5, 5])


@pytest.mark.parametrize("bad", [[1.0], [1.0, 0.0], [1.0, -2.0], [1.0, np.nan], [1.0, np.inf]])
@pytest.mark.parametrize("name", ["ddq_max", "dddq_max"])
def test_bad_rate_limits_raise(name, bad):
    with pytest.raises(ValueError, match=name):
        _two_link(**{name: bad})


@pytest.mark.parametrize("name, bad, message", [
    ("dq_max", [1.0, 0.0], r"^dq_max: expected values > 0 rad/s, got array\(\[1., 0.\]\)$"),
    ("tau_max", [1.0, -1.0], r"^tau_max: expected values > 0 N\*m, got "),
    ("tau_max", None, r"^tau_max: expected shape \(2,\) \[N\*m\], got \(\)$"),
    ("default_kp", [1.0, np.nan], r"^default_kp: expected finite values \[N\*m/rad\], got "),
    ("dddq_max", [1.0], r"^dddq_max: expected shape \(2,\) \[rad/s\^3\], got \(1,\)$"),
    ("q_min", [0.0], r"^q_min: expected shape \(2,\) \[rad\], got \(1,\)$"),
])
def test_bad_limits_and_gains_name_the_value_and_unit(name, bad, message):
    kw = {name: bad}
    if name == "default_kp":
        kw["default_kd"] = [1.0, 1.0]
    with pytest.raises(ValueError, match=message):
        _two_link(**kw)


def test_modified_dh_constructor_takes_rate_limits():
    c = SerialChain.from_modified_dh(
        "one", [0.0], [0.1], [0.0], [0.0], flange_transform=np.eye(4), tool=Tool.flange(),
        q_min=[-1], q_max=[1], dq_max=[1], tau_max=[1], ddq_max=[3], dddq_max=[30])
    np.testing.assert_array_equal(c.rate_limits()[1], [3])


@pytest.mark.parametrize("field, bad, unit", [
    ("mass", -1.0, "kg"), ("mass", np.nan, "kg"), ("tip_radius", -1e-3, "m"),
    ("tip_radius", np.inf, "m"),
])
def test_tool_rejects_a_bad_mass_or_tip_radius_naming_it(field, bad, unit):
    with pytest.raises(ValueError, match=rf"{field}: expected a finite value >= 0 {unit}, got"):
        Tool("tip", **{field: bad})
