"""The damped right pseudo-inverse (mpic.robot.pseudo_inverse): what its users wrote before, bit
for bit; the pseudo-inverse away from singularities; bounded at them; the compiled braking
kernel's J⁺ the same."""

import numpy as np

from mpic.control.step_kernels import brake_along_normal_kernel
from mpic.robot.chain import panda
from mpic.robot.kinematics import jacobian
from mpic.robot.panda import Q_READY
from mpic.robot.pseudo_inverse import DAMPING, damped_gram_solve, damped_pinv


def _jacobians():
    chain = panda()
    rng = np.random.default_rng(5)
    qs = [Q_READY] + [rng.uniform(chain.q_min, chain.q_max) for _ in range(5)]
    return [jacobian(chain, q) for q in qs]


def test_the_users_former_expressions_bit_for_bit():
    rng = np.random.default_rng(1)
    for J in _jacobians():
        A = J @ J.T + 1e-6 * np.eye(6)
        dx = rng.standard_normal(6)
        assert np.array_equal(damped_pinv(J, dx), J.T @ np.linalg.solve(A, dx))
        assert np.array_equal(damped_pinv(J), J.T @ np.linalg.solve(A, np.eye(6)))
        assert np.array_equal(damped_gram_solve(J, J), np.linalg.solve(A, J))
        A_ik = J @ J.T + 0.05**2 * np.eye(6)  # robot.ik's damping**2
        assert np.array_equal(damped_pinv(J, damping=0.05**2),
                              J.T @ np.linalg.solve(A_ik, np.eye(6)))
    assert DAMPING == 1e-6


def test_it_is_the_pseudo_inverse_away_from_singularities():
    # J⁺ - pinv(J) = -V diag(λ² / (σ (σ² + λ²))) U^T, J J⁺ - I = -λ² (J J^T + λ² I)^-1
    for J in _jacobians():
        P = damped_pinv(J)
        s_min = np.linalg.svd(J, compute_uv=False).min()
        gap = np.linalg.norm(P - np.linalg.pinv(J), 2)
        assert gap <= 1.001 * DAMPING / (s_min * (s_min**2 + DAMPING)) + 1e-12, (gap, s_min)
        assert gap >= 0.999 * DAMPING / (s_min * (s_min**2 + DAMPING)) - 1e-12  # damped, really
        res = np.linalg.norm(J @ P - np.eye(6), 2)
        assert res <= 1.001 * DAMPING / (s_min**2 + DAMPING) + 1e-12
        np.testing.assert_allclose(damped_gram_solve(J, J), P.T, atol=1e-12 * np.abs(P).max())


def test_bounded_at_a_singularity():
    J = _jacobians()[0].copy()
    J[2] = 0.0  # no motion along z at all: rank 5
    P = damped_pinv(J)
    assert np.isfinite(P).all()
    e_z = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    assert np.array_equal(damped_pinv(J, e_z), np.zeros(7))  # what it cannot do, it does not try
    assert np.abs(P).max() < 1e3


def test_the_braking_kernel_uses_the_same_pseudo_inverse():
    ddq_max = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
    normal = np.array([0.0, 0.0, 1.0])
    for J in _jacobians():
        Jc = np.ascontiguousarray(J)
        got = brake_along_normal_kernel(Jc, normal, ddq_max, np.empty((6, 6)), np.empty(6))
        dq = np.abs(damped_pinv(J, np.r_[normal, 0.0, 0.0, 0.0]))
        want = np.min(np.where(dq == 0.0, np.inf, ddq_max / np.where(dq == 0.0, 1.0, dq)))
        np.testing.assert_allclose(got, want, rtol=1e-9)
