import numpy as np
import pytest

from mpic.robot.chain import Tool, panda
from mpic.robot.ik import IKError, inverse_kinematics
from mpic.robot.kinematics import forward_kinematics
from mpic.robot.panda import Q_READY

TOOL_DOWN = np.diag([1.0, -1.0, -1.0])
TOOL_FORWARD = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # z along +x


@pytest.mark.parametrize(
    "position, rotation, tool",
    [
        ([0.5, 0.0, 0.2], TOOL_DOWN, Tool.pushing_tip()),
        ([0.45, 0.1, 0.9], TOOL_FORWARD, Tool.chalk()),
        ([0.4, -0.2, 0.4], TOOL_DOWN, Tool.flange()),
    ],
)
def test_ik_reaches_pose_inside_limits(position, rotation, tool):
    chain = panda(tool)
    q = inverse_kinematics(chain, position, rotation, Q_READY)
    pose = forward_kinematics(chain, q)
    np.testing.assert_allclose(pose.position, position, atol=1e-9)
    np.testing.assert_allclose(pose.rotation, rotation, atol=1e-9)
    assert np.all(q >= chain.q_min) and np.all(q <= chain.q_max)


def test_ik_unreachable_raises_with_the_error():
    with pytest.raises(IKError, match="out of reach"):
        inverse_kinematics(panda(), [2.0, 0.0, 0.5], TOOL_DOWN, Q_READY, max_iter=100)


def test_ik_bad_input():
    with pytest.raises(ValueError, match="position"):
        inverse_kinematics(panda(), [0.5, 0.0], TOOL_DOWN, Q_READY)
    with pytest.raises(ValueError, match="rotation"):
        inverse_kinematics(panda(), [0.5, 0.0, 0.3], np.ones((3, 3)), Q_READY)
