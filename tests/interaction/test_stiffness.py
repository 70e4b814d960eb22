"""Stiffness model (11)-(13): limits, series-spring law, task-frame rotation, validation."""

from __future__ import annotations

import numpy as np
import pytest

from mpic.interaction import stiffness as st
from mpic.robot import kinematics as kin
from mpic.robot.chain import panda, rot_x

Q = np.array([0.1, -0.5, 0.2, -2.0, 0.3, 1.5, 0.7])


@pytest.fixture(scope="module")
def J():
    return kin.jacobian(panda(), Q)


@pytest.fixture(scope="module")
def K_cart(J):
    return st.cartesian_stiffness(J, np.array([600, 600, 600, 600, 250, 150, 50.0]))


def test_cartesian_stiffness_matches_pseudo_inverse_formula(J):
    kp = np.array([600, 600, 600, 600, 250, 150, 50.0])
    K = st.cartesian_stiffness(J, kp)
    Jp = np.linalg.pinv(J)
    assert np.allclose(K, Jp.T @ np.diag(kp) @ Jp, rtol=1e-10, atol=1e-8)
    # redundant arm, full row rank: J# = J^T (J J^T)^-1
    A = np.linalg.inv(J @ J.T)
    assert np.allclose(K, A @ J @ np.diag(kp) @ J.T @ A, rtol=1e-9, atol=1e-6)
    assert np.allclose(K, K.T) and np.linalg.eigvalsh(K).min() > 0
    # uniform gains: equals the exact series-compliance stiffness (J K_P^-1 J^T)^-1
    Ku = st.cartesian_stiffness(J, np.full(7, 300.0))
    assert np.allclose(Ku, np.linalg.inv(J @ J.T / 300.0), rtol=1e-9)
    # (n, n) gains accepted and equal to the diagonal form
    assert np.allclose(st.cartesian_stiffness(J, np.diag(kp)), K)


def test_zero_environment_gives_zero(K_cart):
    Kb = st.equivalent_stiffness(np.zeros((6, 6)), K_cart)
    assert np.max(np.abs(Kb)) <= 1e-12 * np.max(np.abs(K_cart))


def test_stiff_and_rigid_environment_give_controller_stiffness(K_cart):
    Kb = st.equivalent_stiffness(np.full(6, 1e12), K_cart)
    assert np.max(np.abs(Kb - K_cart)) <= 1e-6 * np.max(np.abs(K_cart))
    Kr = st.equivalent_stiffness(np.full(6, np.inf), K_cart)
    assert np.all(np.isfinite(Kr))
    assert np.allclose(Kr, K_cart, rtol=0, atol=1e-12 * np.max(np.abs(K_cart)))


def test_partial_rigid_is_the_limit_of_large_stiffness(K_cart):
    ke = np.array([0.0, 0.0, np.inf, 0.0, 0.0, 0.0])
    Kr = st.equivalent_stiffness(ke, K_cart)
    Kl = st.equivalent_stiffness(np.array([0.0, 0.0, 1e14, 0.0, 0.0, 0.0]), K_cart)
    assert np.allclose(Kr, Kl, rtol=0, atol=1e-7 * np.max(np.abs(K_cart)))
    # a single rigid normal direction with a coupled controller: rank-1 stiffness
    assert np.linalg.matrix_rank(Kr, tol=1e-9 * np.max(np.abs(K_cart))) == 1


@pytest.mark.parametrize("ke", [1.0, 500.0, 2e4, 1e9])
def test_scalar_series_spring_law(ke):
    kc = 3000.0
    K_cart = np.diag([kc, 2 * kc, 3 * kc, 50.0, 60.0, 70.0])
    Kb = st.equivalent_stiffness(np.array([0, 0, ke, 0, 0, 0.0]), K_cart)
    assert 1.0 / Kb[2, 2] == pytest.approx(1.0 / ke + 1.0 / (3 * kc), rel=1e-12)
    Kb[2, 2] = 0.0
    assert np.max(np.abs(Kb)) < 1e-9
    # the paper's form (K_e + K_c)^-1 K_e K_c agrees where both are finite
    Ke = np.diag([ke] * 3 + [10.0] * 3)
    paper = np.linalg.solve(Ke + K_cart, Ke @ K_cart)
    assert np.allclose(st.equivalent_stiffness(Ke, K_cart), paper, rtol=1e-9)


def test_general_coupled_is_the_series_connection(K_cart):
    rng = np.random.default_rng(0)
    A = rng.standard_normal((6, 6))
    Ke = A @ A.T * 1e3
    Kb = st.equivalent_stiffness(Ke, K_cart)
    # series springs: compliances add, (K_e^-1 + K_c^-1)^-1 = K_e (K_e + K_c)^-1 K_c
    series = np.linalg.inv(np.linalg.inv(Ke) + np.linalg.inv(K_cart))
    assert np.allclose(Kb, series, rtol=1e-8, atol=1e-7)
    assert np.allclose(Kb, Ke @ np.linalg.solve(Ke + K_cart, K_cart), rtol=1e-8, atol=1e-7)
    assert np.allclose(Kb, Kb.T)
    # the paper's literal (K_e + K_c)^-1 K_e K_c equals it only when K_e and K_c commute
    paper = np.linalg.solve(Ke + K_cart, Ke @ K_cart)
    assert not np.allclose(paper, paper.T)


def test_tilted_plane_rotation(K_cart):
    R = rot_x(np.deg2rad(30.0))  # plane tilted by 30 deg about x; task z = its normal
    ke = np.array([0.0, 0.0, 500.0, 0.0, 0.0, 0.0])
    Kb = st.equivalent_stiffness(ke, K_cart, R)
    # by hand: controller stiffness into the task frame, series formula, back to base
    Rb = np.zeros((6, 6))
    Rb[:3, :3] = Rb[3:, 3:] = R
    Kc_o = Rb.T @ K_cart @ Rb
    Ke = np.diag(ke)
    Kb_o = Ke @ np.linalg.solve(Ke + Kc_o, Kc_o)  # (12) in series form, task frame
    Kb_hand = Rb @ Kb_o @ Rb.T  # (13)
    assert np.allclose(Kb, Kb_hand, rtol=1e-9, atol=1e-9)
    # decoupled controller: K_bar is k_bar n n^T along the tilted normal
    Kd = np.diag([4000.0, 4000.0, 4000.0, 80.0, 80.0, 80.0])
    Kb2 = st.equivalent_stiffness(ke, Kd, R)
    n = R[:, 2]
    kbar = 1.0 / (1.0 / 500.0 + 1.0 / 4000.0)
    assert np.allclose(Kb2[:3, :3], kbar * np.outer(n, n), atol=1e-10)
    assert np.allclose(Kb2[3:, :], 0.0, atol=1e-12)
    assert not np.allclose(Kb2, st.equivalent_stiffness(ke, Kd))  # rotation matters
    # rotate_stiffness helper is Rb K Rb^T
    assert np.allclose(st.rotate_stiffness(Kb_o, R), Rb @ Kb_o @ Rb.T)


def test_njit_kernels_match_python(K_cart, J):
    out = np.empty((6, 6))
    st.cartesian_stiffness_kernel(out, J, np.diag(np.full(7, 200.0)))
    Jp = np.linalg.pinv(J)
    assert np.allclose(out, 200.0 * Jp.T @ Jp, rtol=1e-10)
    R = rot_x(0.4)
    Ke = np.diag([0.0, 0.0, np.inf, 0.0, 0.0, 5.0])
    st.equivalent_stiffness_kernel(out, Ke, K_cart, R)
    assert np.allclose(out, st.equivalent_stiffness(Ke, K_cart, R))


def test_bad_input(K_cart, J):
    with pytest.raises(ValueError, match=r"J: expected shape \(6, n\)"):
        st.cartesian_stiffness(np.zeros((3, 7)), np.ones(7))
    with pytest.raises(ValueError, match="J: expected finite"):
        st.cartesian_stiffness(np.full((6, 7), np.nan), np.ones(7))
    with pytest.raises(ValueError, match=r"kp: expected shape \(7,\) or \(7, 7\)"):
        st.cartesian_stiffness(J, np.ones(6))
    with pytest.raises(ValueError, match=r"kp: expected values >= 0 N\*m/rad"):
        st.cartesian_stiffness(J, -np.ones(7))
    with pytest.raises(ValueError, match="kp: expected finite values"):
        st.cartesian_stiffness(J, np.full(7, np.nan))
    with pytest.raises(ValueError, match="kp: expected finite values"):
        st.cartesian_stiffness(J, np.full((7, 7), np.inf))
    with pytest.raises(ValueError, match="kp: expected a symmetric"):
        st.cartesian_stiffness(J, np.triu(np.ones((7, 7))))
    with pytest.raises(ValueError, match=r"K_e: expected shape \(6,\) \(diagonal\) or \(6, 6\)"):
        st.equivalent_stiffness(np.zeros(3), K_cart)
    with pytest.raises(ValueError, match="K_e: expected no NaN"):
        st.equivalent_stiffness(np.full(6, np.nan), K_cart)
    with pytest.raises(ValueError, match="K_e: expected a positive semi-definite"):
        st.equivalent_stiffness(np.array([1.0, -1, 0, 0, 0, 0]), K_cart)
    with pytest.raises(ValueError, match="K_e: expected a symmetric"):
        Ke = np.zeros((6, 6))
        Ke[0, 1] = 1.0
        st.equivalent_stiffness(Ke, K_cart)
    with pytest.raises(ValueError, match="K_e: infinite entries are allowed on the diagonal"):
        Ke = np.zeros((6, 6))
        Ke[0, 1] = Ke[1, 0] = np.inf
        st.equivalent_stiffness(Ke, K_cart)
    with pytest.raises(ValueError, match="K_e: a rigid .* zero coupling"):
        Ke = np.diag([np.inf, 1.0, 0, 0, 0, 0])
        Ke[0, 1] = Ke[1, 0] = 0.5
        st.equivalent_stiffness(Ke, K_cart)
    with pytest.raises(ValueError, match="K_cart: expected finite"):
        st.equivalent_stiffness(np.zeros(6), np.full((6, 6), np.inf))
    with pytest.raises(ValueError, match="K_cart: expected a positive semi-definite"):
        st.equivalent_stiffness(np.zeros(6), -np.eye(6))
    with pytest.raises(ValueError, match="R_base_obj: expected a rotation"):
        st.equivalent_stiffness(np.zeros(6), K_cart, 2 * np.eye(3))
