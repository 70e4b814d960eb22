"""Kinematics: MuJoCo and closed-form references, finite differences, NumPy twins, SO(3)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from numba import njit
from robot_models import (
    mujoco_fk_jac,
    mujoco_model_of_chain,
    mujoco_model_of_urdf,
    random_q,
    urdf_chain,
)

from mpic.robot import kinematics as kin
from mpic.robot.chain import SerialChain, Tool, homogeneous
from mpic.robot.panda import Q_READY

N_MUJOCO = 200


# ------------------------------------------------------------------------------------------
# plain NumPy references (independent formulas)
# ------------------------------------------------------------------------------------------
def _rz(a):
    c, s = np.cos(a), np.sin(a)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def np_frames(chain: SerialChain, q):
    T = chain.base_transform.copy()
    frames = []
    for i in range(chain.n):
        T = T @ chain.joint_transforms[i] @ _rz(q[i])
        frames.append(T.copy())
    return np.array(frames), T @ chain.tool_transform


def np_jacobian(chain, q):
    frames, T = np_frames(chain, q)
    p = T[:3, 3]
    J = np.zeros((6, chain.n))
    for i, F in enumerate(frames):
        J[:3, i] = np.cross(F[:3, 2], p - F[:3, 3])
        J[3:, i] = F[:3, 2]
    return T, J, frames


def np_dJ_tensor(chain, q):
    """dJ[:, i, j] = dJ_i/dq_j from the textbook form (no Jacobi-identity shortcut)."""
    T, J, frames = np_jacobian(chain, q)
    p = T[:3, 3]
    n = chain.n
    dJ = np.zeros((6, n, n))
    for i in range(n):
        zi, oi = frames[i][:3, 2], frames[i][:3, 3]
        for j in range(n):
            zj, oj = frames[j][:3, 2], frames[j][:3, 3]
            if j < i:
                dzi = np.cross(zj, zi)
                dr = np.cross(zj, p - oi)
            else:
                dzi = np.zeros(3)
                dr = np.cross(zj, p - oj)
            dJ[:3, i, j] = np.cross(dzi, p - oi) + np.cross(zi, dr)
            dJ[3:, i, j] = dzi
    return dJ


def fd_jac_of(f, q, h=1e-6):
    cols = [(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(q.size)]
    return np.stack(cols, axis=-1)


def rel_err(a, b):
    return np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b)))


# ------------------------------------------------------------------------------------------
# MuJoCo as the reference
# ------------------------------------------------------------------------------------------
def _compare_with_mujoco(chain, model, rng):
    data = mujoco.MjData(model)
    kd = kin.KinematicsData(chain)
    worst = 0.0
    for q in random_q(chain, rng, N_MUJOCO):
        p_mj, R_mj, J_mj = mujoco_fk_jac(model, data, q)
        kd.update(q)
        worst = max(
            worst,
            np.max(np.abs(kd.position - p_mj)),
            np.max(np.abs(kd.rotation - R_mj)),
            np.max(np.abs(kd.J - J_mj)),
        )
        pose = kin.forward_kinematics(chain, q)
        assert np.allclose(pose.position, p_mj, atol=1e-9, rtol=0)
    assert worst < 1e-9, worst


def test_panda_matches_mujoco(panda_chain):
    model = mujoco_model_of_chain(panda_chain)
    assert model.nq == 7
    _compare_with_mujoco(panda_chain, model, np.random.default_rng(1))


def test_from_joint_origins_matches_mujoco_with_urdf_axes():
    chain = urdf_chain()
    model = mujoco_model_of_urdf()  # built from xyz/rpy/axis directly, axes not along z
    _compare_with_mujoco(chain, model, np.random.default_rng(2))


def test_mujoco_comparison_detects_a_wrong_model(panda_chain):
    # the reference is sensitive: a 1 mm change in one link length is seen
    Tj = panda_chain.joint_transforms.copy()
    Tj[2, 2, 3] += 1e-3
    wrong = SerialChain(
        "wrong",
        Tj,
        panda_chain.flange_transform,
        panda_chain.tool,
        panda_chain.q_min,
        panda_chain.q_max,
        panda_chain.dq_max,
        panda_chain.tau_max,
        panda_chain.base_transform,
    )
    model = mujoco_model_of_chain(panda_chain)
    data = mujoco.MjData(model)
    q = np.array([0.1, -0.5, 0.2, -2.0, 0.3, 1.5, 0.7])
    p_mj, _, _ = mujoco_fk_jac(model, data, q)
    assert np.linalg.norm(kin.forward_kinematics(wrong, q).position - p_mj) > 5e-4


# ------------------------------------------------------------------------------------------
# hand-worked planar 2-link arm
# ------------------------------------------------------------------------------------------
def planar_2link(l1=0.7, l2=0.4):
    return SerialChain(
        "planar",
        np.stack([np.eye(4), homogeneous(t=[l1, 0.0, 0.0])]),
        homogeneous(t=[l2, 0.0, 0.0]),
        Tool.flange(),
        q_min=[-np.pi, -np.pi],
        q_max=[np.pi, np.pi],
        dq_max=[1.0, 1.0],
        tau_max=[1.0, 1.0],
    )


@pytest.mark.parametrize("q", [(0.0, 0.0), (0.3, -1.1), (2.5, 1.7), (-np.pi / 2, np.pi / 2)])
def test_planar_two_link_closed_form(q):
    l1, l2 = 0.7, 0.4
    chain = planar_2link(l1, l2)
    q1, q2 = q
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
    pose = kin.forward_kinematics(chain, q)
    assert np.allclose(pose.position, [l1 * c1 + l2 * c12, l1 * s1 + l2 * s12, 0.0], atol=1e-14)
    assert np.allclose(pose.rotation[:2, :2], [[c12, -s12], [s12, c12]], atol=1e-14)
    J_ref = np.array(
        [
            [-l1 * s1 - l2 * s12, -l2 * s12],
            [l1 * c1 + l2 * c12, l2 * c12],
            [0.0, 0.0],
            [0.0, 0.0],
            [0.0, 0.0],
            [1.0, 1.0],
        ]
    )
    assert np.allclose(kin.jacobian(chain, q), J_ref, atol=1e-14)
    # closed-form d(Jv)/dq for the planar arm
    v = np.array([0.8, -0.3])
    dJv_ref = np.zeros((6, 2))
    dJv_ref[0] = [-l1 * c1 * v[0] - l2 * c12 * (v[0] + v[1]), -l2 * c12 * (v[0] + v[1])]
    dJv_ref[1] = [-l1 * s1 * v[0] - l2 * s12 * (v[0] + v[1]), -l2 * s12 * (v[0] + v[1])]
    assert np.allclose(kin.jacobian_vector_derivative(chain, q, v), dJv_ref, atol=1e-14)


# ------------------------------------------------------------------------------------------
# derivative products: finite differences and NumPy reference
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["panda", "urdf"])
def test_derivative_products_match_finite_differences(which, panda_chain):
    chain = panda_chain if which == "panda" else urdf_chain()
    rng = np.random.default_rng(3)
    for q in random_q(chain, rng, 25):
        v = rng.standard_normal(chain.n)
        w = rng.standard_normal(6)
        fd_jv = fd_jac_of(lambda x, v=v: kin.jacobian(chain, x) @ v, q)
        fd_jtw = fd_jac_of(lambda x, w=w: kin.jacobian(chain, x).T @ w, q)
        fd_g = fd_jac_of(lambda x, v=v, w=w: np.array([w @ kin.jacobian(chain, x) @ v]), q)[0]
        assert rel_err(kin.jacobian_vector_derivative(chain, q, v), fd_jv) < 1e-6
        assert rel_err(kin.jacobian_transpose_derivative(chain, q, w), fd_jtw) < 1e-6
        assert rel_err(kin.grad_wjv(chain, q, v, w), fd_g) < 1e-6


def test_jacobian_matches_finite_differences_of_fk(panda_chain):
    rng = np.random.default_rng(4)
    for q in random_q(panda_chain, rng, 20):
        J = kin.jacobian(panda_chain, q)
        fd_p = fd_jac_of(lambda x: kin.forward_kinematics(panda_chain, x).position, q)
        assert rel_err(J[:3], fd_p) < 1e-6
        # angular part: R(q + h e_j) R(q)^T = exp(h J_w,j)
        R0 = kin.forward_kinematics(panda_chain, q).rotation
        fd_w = fd_jac_of(
            lambda x, R0=R0: kin.so3_log(kin.forward_kinematics(panda_chain, x).rotation @ R0.T),
            q,
        )
        assert rel_err(J[3:], fd_w) < 1e-6


def test_kernels_match_numpy_reference(panda_chain):
    rng = np.random.default_rng(5)
    kd = kin.KinematicsData(panda_chain)
    T = np.empty((4, 4))
    for q in random_q(panda_chain, rng, 30):
        T_ref, J_ref, frames_ref = np_jacobian(panda_chain, q)
        kin.fk_kernel(T, kd.joint_T, kd.tool_T, kd.base_T, q)
        assert np.allclose(T, T_ref, atol=1e-13, rtol=0)
        kd.update(q)
        assert np.allclose(kd.T, T_ref, atol=1e-13, rtol=0)
        assert np.allclose(kd.J, J_ref, atol=1e-13, rtol=0)
        assert np.allclose(kd.frames, frames_ref, atol=1e-13, rtol=0)
        dJ = np_dJ_tensor(panda_chain, q)
        v = rng.standard_normal(7)
        w = rng.standard_normal(6)
        assert np.allclose(
            kd.jacobian_vector_derivative(v), np.einsum("aij,i->aj", dJ, v), atol=1e-12, rtol=0
        )
        assert np.allclose(
            kd.jacobian_transpose_derivative(w), np.einsum("aij,a->ij", dJ, w), atol=1e-12, rtol=0
        )
        g_ref = np.einsum("aij,a,i->j", dJ, w, v)
        assert np.allclose(kd.grad_wjv(v, w), g_ref, atol=1e-12, rtol=0)
        # the three identities of the brief
        assert np.allclose(kd.grad, kd.jacobian_vector_derivative(v).T @ w, atol=1e-12)
        assert np.allclose(kd.grad, kd.jacobian_transpose_derivative(w).T @ v, atol=1e-12)


@njit(cache=True)
def _njit_caller(out_g, out_T, out_J, frames, joint_T, tool_T, base_T, qs, v, w):
    # the OCP calls the kernels from compiled code like this
    total = 0.0
    for k in range(qs.shape[0]):
        kin.fk_jacobian_kernel(out_T, out_J, frames, joint_T, tool_T, base_T, qs[k])
        kin.grad_wjv_kernel(out_g, out_J, frames, out_T[:3, 3], v, w)
        total += out_g[0]
    return total


def test_kernels_callable_from_njit(panda_chain):
    kd = kin.KinematicsData(panda_chain)
    qs = random_q(panda_chain, np.random.default_rng(6), 3)
    v, w = np.ones(7), np.arange(6.0)
    g = np.empty(7)
    total = _njit_caller(g, kd.T, kd.J, kd.frames, kd.joint_T, kd.tool_T, kd.base_T, qs, v, w)
    expected = sum(kin.grad_wjv(panda_chain, q, v, w)[0] for q in qs)
    assert total == pytest.approx(expected, rel=1e-12)
    assert np.allclose(g, kin.grad_wjv(panda_chain, qs[-1], v, w), atol=1e-14)


def test_workspace_does_not_allocate_new_arrays(panda_chain):
    kd = kin.KinematicsData(panda_chain)
    ids = [id(a) for a in (kd.T, kd.J, kd.frames, kd.dJv, kd.dJtw, kd.grad)]
    kd.update(Q_READY)
    out1 = kd.grad_wjv(np.ones(7), np.ones(6))
    assert out1 is kd.grad
    assert ids == [id(a) for a in (kd.T, kd.J, kd.frames, kd.dJv, kd.dJtw, kd.grad)]


# ------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------
def test_bad_input_raises_value_error(panda_chain):
    q = np.zeros(7)
    q[3] = -1.0
    with pytest.raises(ValueError, match=r"q: expected shape \(7,\)"):
        kin.forward_kinematics(panda_chain, np.zeros(6))
    with pytest.raises(ValueError, match="q: expected finite"):
        kin.jacobian(panda_chain, np.array([0, 0, 0, np.nan, 0, 0, 0]))
    with pytest.raises(ValueError, match=r"q\[3\].*outside the joint limits"):
        kin.forward_kinematics(panda_chain, np.zeros(7), check_limits=True)
    kin.forward_kinematics(panda_chain, np.zeros(7))  # kinematics itself is defined everywhere
    with pytest.raises(ValueError, match=r"v: expected shape \(7,\)"):
        kin.jacobian_vector_derivative(panda_chain, q, np.zeros(3))
    with pytest.raises(ValueError, match=r"w: expected shape \(6,\)"):
        kin.jacobian_transpose_derivative(panda_chain, q, np.zeros(7))
    with pytest.raises(ValueError, match="w: expected finite"):
        kin.grad_wjv(panda_chain, q, np.zeros(7), np.full(6, np.inf))
    with pytest.raises(ValueError, match="R: expected a rotation matrix"):
        kin.so3_log(2 * np.eye(3))
    with pytest.raises(ValueError, match=r"R_ref: expected shape \(3, 3\)"):
        kin.orientation_error(np.eye(3), np.eye(4))
    with pytest.raises(ValueError, match=r"e: expected a rotation vector with \|e\| < pi"):
        kin.so3_left_jacobian_inverse([4.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="chain: expected a SerialChain"):
        kin.forward_kinematics("panda", q)
    with pytest.raises(ValueError, match="rotation: expected a rotation matrix"):
        kin.Pose(np.zeros(3), np.ones((3, 3)))


# ------------------------------------------------------------------------------------------
# pure-Python path of the kernels and layering
# ------------------------------------------------------------------------------------------
def test_pure_python_kernels_equal_compiled(panda_chain):
    # the same source interpreted (what NUMBA_DISABLE_JIT=1 runs) gives the compiled results
    kd = kin.KinematicsData(panda_chain)
    q = random_q(panda_chain, np.random.default_rng(9), 1)[0]
    v, w = np.linspace(-1, 1, 7), np.array([0.3, -0.1, 0.7, 0.2, 0.0, -0.5])
    kd.update(q)
    T, J, F = np.empty((4, 4)), np.empty((6, 7)), np.empty((7, 4, 4))
    kin.fk_jacobian_kernel.py_func(T, J, F, kd.joint_T, kd.tool_T, kd.base_T, q)
    assert np.allclose(T, kd.T, atol=1e-14) and np.allclose(J, kd.J, atol=1e-14)
    out = np.empty((6, 7))
    kin.jv_dq_kernel.py_func(out, J, F, T[:3, 3], v)
    assert np.allclose(out, kd.jacobian_vector_derivative(v), atol=1e-14)
    out = np.empty((7, 7))
    kin.jtw_dq_kernel.py_func(out, J, F, T[:3, 3], w)
    assert np.allclose(out, kd.jacobian_transpose_derivative(w), atol=1e-14)
    g = np.empty(7)
    kin.grad_wjv_kernel.py_func(g, J, F, T[:3, 3], v, w)
    assert np.allclose(g, kd.grad_wjv(v, w), atol=1e-14)
    e = np.empty(3)
    R_ref = kin.so3_exp([0.1, 2.0, -0.3])
    kin.orientation_error_kernel.py_func(e, kd.rotation, R_ref)
    assert np.allclose(e, kin.orientation_error(kd.rotation, R_ref), atol=1e-14)


def test_robot_and_interaction_layers_do_not_import_mujoco():
    import subprocess
    import sys

    code = (
        "import sys, mpic.robot, mpic.interaction, mpic.robot.kinematics; "
        "assert 'mujoco' not in sys.modules, 'mujoco imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_panda_ready_pose_is_the_published_flange_pose():
    # Franka's "ready" pose: flange 0.3069 m ahead, 0.5903 m up (0.4869 m with the hand's
    # 0.1034 m), pointing straight down
    from mpic.robot.chain import panda as panda_factory

    pose = kin.forward_kinematics(panda_factory(Tool.flange()), Q_READY)
    assert np.allclose(pose.position, [0.30689, 0.0, 0.59028], atol=1e-5)
    assert np.allclose(pose.rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-12)


def test_kernel_signatures_are_pinned():
    import inspect

    expected = {
        "fk_kernel": ["out_T", "joint_T", "tool_T", "base_T", "q"],
        "fk_jacobian_kernel": [
            "out_T",
            "out_J",
            "work_frames",
            "joint_T",
            "tool_T",
            "base_T",
            "q",
        ],  # fmt: skip
        "jv_dq_kernel": ["out", "J", "work_frames", "tool_pos", "v"],
        "jtw_dq_kernel": ["out", "J", "work_frames", "tool_pos", "w"],
        "grad_wjv_kernel": ["out", "J", "work_frames", "tool_pos", "v", "w"],
        "so3_log_kernel": ["out", "R"],
        "so3_exp_kernel": ["out", "w"],
        "orientation_error_kernel": ["out", "R", "R_ref"],
    }
    for name, params in expected.items():
        fn = getattr(kin, name).py_func
        assert list(inspect.signature(fn).parameters) == params, name
