"""Shared helpers for the robot-layer tests: chains, random configurations, MuJoCo models."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mpic.robot.chain import SerialChain, Tool, homogeneous, panda, rpy_to_matrix


def random_q(chain: SerialChain, rng: np.random.Generator, count: int) -> np.ndarray:
    """``count`` configurations uniformly inside the joint limits, (count, n)."""
    return rng.uniform(chain.q_min, chain.q_max, size=(count, chain.n))


def _quat(R: np.ndarray) -> str:
    qt = np.empty(4)
    mujoco.mju_mat2Quat(qt, np.ascontiguousarray(R).ravel())
    return " ".join(f"{v:.17g}" for v in qt)


def _vec(v) -> str:
    return " ".join(f"{x:.17g}" for x in v)


def mjcf_from_transforms(
    base_T: np.ndarray, frames: list[np.ndarray], axes: list[np.ndarray], site_T: np.ndarray
) -> str:
    """A minimal kinematic MJCF: nested bodies at ``frames[i]`` (parent-relative), one hinge
    about ``axes[i]`` (body frame) each, a site at ``site_T`` in the last body."""
    xml = ["<mujoco><worldbody>"]
    xml.append(f'<body name="base" pos="{_vec(base_T[:3, 3])}" quat="{_quat(base_T[:3, :3])}">')
    for i, (T, ax) in enumerate(zip(frames, axes)):
        xml.append(f'<body name="b{i}" pos="{_vec(T[:3, 3])}" quat="{_quat(T[:3, :3])}">')
        xml.append(f'<joint name="j{i}" type="hinge" axis="{_vec(ax)}" limited="false"/>')
        xml.append('<inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>')
    xml.append(f'<site name="tool" pos="{_vec(site_T[:3, 3])}" quat="{_quat(site_T[:3, :3])}"/>')
    xml.extend(["</body>"] * (len(frames) + 1))
    xml.append("</worldbody></mujoco>")
    return "\n".join(xml)


def mujoco_model_of_chain(chain: SerialChain) -> mujoco.MjModel:
    """MuJoCo model from the chain's own joint_transforms (hinges about local z)."""
    z = np.array([0.0, 0.0, 1.0])
    xml = mjcf_from_transforms(
        chain.base_transform,
        [chain.joint_transforms[i] for i in range(chain.n)],
        [z] * chain.n,
        chain.tool_transform,
    )
    return mujoco.MjModel.from_xml_string(xml)


def mujoco_fk_jac(model: mujoco.MjModel, data: mujoco.MjData, q: np.ndarray):
    """MuJoCo's tool-site position, rotation and 6xn Jacobian at q."""
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tool")
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, sid)
    return (
        data.site_xpos[sid].copy(),
        data.site_xmat[sid].reshape(3, 3).copy(),
        np.vstack([jacp, jacr]),
    )


#: URDF-like description of a 7-joint arm with non-z axes (arbitrary but fixed numbers).
URDF_XYZ = np.array(
    [
        [0.0, 0.0, 0.15],
        [0.02, 0.0, 0.18],
        [0.0, 0.05, 0.30],
        [0.08, 0.0, 0.0],
        [-0.07, 0.01, 0.35],
        [0.0, 0.0, 0.02],
        [0.09, 0.0, 0.0],
    ]
)
URDF_RPY = np.array(
    [
        [0.0, 0.0, 0.0],
        [-np.pi / 2, 0.0, 0.1],
        [np.pi / 2, 0.2, 0.0],
        [np.pi / 2, 0.0, -0.3],
        [-np.pi / 2, 0.1, 0.0],
        [np.pi / 2, 0.0, 0.0],
        [np.pi / 2, -0.2, 0.4],
    ]
)
URDF_AXIS = np.array(
    [
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, -1.0],
        [0.3, -0.4, 0.866],
        [-1.0, 0.0, 0.0],
        [0.2, 0.9, 0.1],
    ]
)
URDF_FLANGE = homogeneous(rpy_to_matrix([0.1, -0.2, 0.3]), [0.01, -0.02, 0.107])


def urdf_chain() -> SerialChain:
    return SerialChain.from_joint_origins(
        "urdf_arm",
        URDF_XYZ,
        URDF_RPY,
        URDF_AXIS,
        flange_transform=URDF_FLANGE,
        tool=Tool("tip", translation=[0.01, 0.02, 0.1], rotation=rpy_to_matrix([0.3, 0.0, 0.5])),
        q_min=np.full(7, -2.9),
        q_max=np.full(7, 2.9),
        dq_max=np.full(7, 2.0),
        tau_max=np.full(7, 50.0),
        base_transform=homogeneous(rpy_to_matrix([0.05, -0.1, 0.7]), [0.3, -0.2, 0.1]),
    )


def mujoco_model_of_urdf() -> mujoco.MjModel:
    """MuJoCo model straight from the URDF numbers (axes as given, not aligned with z)."""
    ch = urdf_chain()
    frames = [homogeneous(rpy_to_matrix(URDF_RPY[i]), URDF_XYZ[i]) for i in range(7)]
    axes = [a / np.linalg.norm(a) for a in URDF_AXIS]
    return mujoco.MjModel.from_xml_string(
        mjcf_from_transforms(ch.base_transform, frames, axes, URDF_FLANGE @ ch.tool.transform)
    )


@pytest.fixture(scope="session")
def panda_chain() -> SerialChain:
    base = homogeneous(rpy_to_matrix([0.0, 0.0, 0.4]), [0.1, 0.2, 0.05])
    c = panda()
    return SerialChain(
        c.name,
        c.joint_transforms,
        c.flange_transform,
        c.tool,
        c.q_min,
        c.q_max,
        c.dq_max,
        c.tau_max,
        base,
    )
