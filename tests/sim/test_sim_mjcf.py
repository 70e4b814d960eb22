"""The generated MJCF has the robot layer's kinematics and inertias."""

import importlib

import mujoco
import numpy as np
import pytest

from mpic.robot.chain import SerialChain, Tool, homogeneous, panda, rot_z, rpy_to_matrix
from mpic.sim import LinkInertia, Plant, PlantConfig, build_mjcf

P = importlib.import_module("mpic.robot.panda")  # the parameter module, not chain.panda()


def chain_fk(chain, q):
    """Tool pose by a plain NumPy product of the chain's transforms."""
    T = chain.base_transform.copy()
    for i in range(chain.n):
        T = T @ chain.joint_transforms[i] @ homogeneous(rot_z(q[i]))
    return T @ chain.tool_transform


def _model(chain, inertia):
    m = mujoco.MjModel.from_xml_string(build_mjcf(chain, inertia))
    return m, mujoco.MjData(m)


def _site_pose(m, d, q):
    d.qpos[: len(q)] = q
    mujoco.mj_kinematics(m, d)
    sid = m.site("tool").id
    return d.site_xpos[sid].copy(), d.site_xmat[sid].reshape(3, 3).copy()


def _three_link():
    chain = SerialChain.from_joint_origins(
        "three",
        xyz=[[0, 0, 0.2], [0.1, 0.0, 0.3], [0.0, 0.25, 0.0]],
        rpy=[[0, 0, 0], [0.3, -0.2, 0.1], [0.0, 0.5, 0.0]],
        axis=[[0, 0, 1], [0, 1, 0], [1, 0, 1]],
        flange_transform=homogeneous(rpy_to_matrix([0.1, 0.2, 0.3]), [0.05, 0.0, 0.1]),
        tool=Tool.pushing_tip(),
        q_min=[-2, -2, -2],
        q_max=[2, 2, 2],
        dq_max=[1, 1, 1],
        tau_max=[10, 10, 10],
        base_transform=homogeneous(rpy_to_matrix([0.0, 0.0, 0.7]), [0.1, -0.2, 0.05]),
    )
    inertia = LinkInertia(
        [1.0, 0.8, 0.5],
        [[0, 0, 0.1], [0.05, 0, 0], [0, 0.1, 0]],
        [[0.01, 0.01, 0.005, 0, 0, 0]] * 3,
    )
    return chain, inertia


@pytest.mark.parametrize("which", ["panda", "three"])
def test_mjcf_kinematics_equal_chain_product(which):
    chain, inertia = (panda(), panda().inertia) if which == "panda" else _three_link()
    m, d = _model(chain, inertia)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(chain.q_min, chain.q_max)
        p, R = _site_pose(m, d, q)
        T = chain_fk(chain, q)
        assert np.max(np.abs(p - T[:3, 3])) < 1e-9
        assert np.max(np.abs(R - T[:3, :3])) < 1e-9


def test_mjcf_kinematics_equal_robot_layer():
    kin = pytest.importorskip("mpic.robot.kinematics")
    chain = panda()
    plant = Plant(PlantConfig(chain=chain))
    rng = np.random.default_rng(2)
    for _ in range(30):
        q = rng.uniform(chain.q_min, chain.q_max)
        pose = kin.forward_kinematics(chain, q)
        p, R = plant.tool_pose(q)
        assert np.max(np.abs(p - pose.position)) < 1e-9
        assert np.max(np.abs(R - pose.rotation)) < 1e-9
        assert np.max(np.abs(plant.tool_jacobian(q) - kin.jacobian(chain, q))) < 1e-9


def test_tool_jacobian_matches_central_differences():
    plant = Plant(PlantConfig())
    q = P.Q_READY + 0.1
    J = plant.tool_jacobian(q)
    h = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        (pp, Rp), (pm, Rm) = plant.tool_pose(q + dq), plant.tool_pose(q - dq)
        assert np.allclose((pp - pm) / (2 * h), J[:3, i], atol=1e-8)
        W = (Rp - Rm) / (2 * h) @ plant.tool_pose(q)[1].T  # skew(omega)
        assert np.allclose([W[2, 1], W[0, 2], W[1, 0]], J[3:, i], atol=1e-8)


def test_mjcf_inertia_and_limits_match_tables():
    chain = panda()
    m, _ = _model(chain, panda().inertia)
    for i in range(7):
        b = m.body(f"link{i + 1}")
        assert b.mass[0] == pytest.approx(P.LINK_MASS[i], rel=1e-12)
        j = m.joint(f"joint{i + 1}")
        assert np.allclose(j.range, [P.Q_MIN[i], P.Q_MAX[i]])
        assert np.allclose(m.actuator(f"motor{i + 1}").ctrlrange, [-P.TAU_MAX[i], P.TAU_MAX[i]])
    # the body inertia frame reproduces the full tensor of the table
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    for i in range(7):
        bid = m.body(f"link{i + 1}").id
        Rb, Ri = d.xmat[bid].reshape(3, 3), d.ximat[bid].reshape(3, 3)
        R = Rb.T @ Ri
        I = R @ np.diag(m.body_inertia[bid]) @ R.T
        ixx, iyy, izz, ixy, ixz, iyz = P.LINK_INERTIA[i]
        ref = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        assert np.allclose(I, ref, atol=1e-9)
        assert np.allclose(m.body_ipos[bid], P.LINK_COM[i]) or np.allclose(
            Rb.T @ (d.xipos[bid] - d.xpos[bid]), P.LINK_COM[i], atol=1e-12
        )


def test_link_inertia_and_build_validation():
    with pytest.raises(ValueError, match="mass"):
        LinkInertia([1.0, -1.0], np.zeros((2, 3)), np.ones((2, 6)))
    with pytest.raises(ValueError, match="com"):
        LinkInertia([1.0], np.zeros((2, 3)), np.ones((1, 6)))
    with pytest.raises(ValueError, match="positive-definite"):
        LinkInertia([1.0], np.zeros((1, 3)), [[1.0, 1.0, -1.0, 0, 0, 0]])
    with pytest.raises(ValueError, match="inertia"):
        build_mjcf(panda(), _three_link()[1])
    with pytest.raises(ValueError, match="armature"):
        build_mjcf(panda(), panda().inertia, armature=np.ones(3))
