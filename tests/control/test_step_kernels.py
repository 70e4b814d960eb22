"""The controller's compiled per-step arithmetic against the NumPy expressions it replaced,
bit for bit (the closed loop is sensitive to the last bit)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mpic.control.step_kernels import (
    REF_F,
    REF_OK,
    REF_POSE,
    REF_Q,
    brake_along_normal_kernel,
    capped_stiffness_kernel,
    reference_check_kernel,
)
from mpic.robot.chain import panda
from mpic.robot.kinematics import jacobian


def _block(R):
    R6 = np.zeros((6, 6))
    R6[:3, :3] = R6[3:, 3:] = R
    return R6


@pytest.mark.parametrize("seed", range(3))
def test_capped_stiffness_is_the_numpy_expression(seed):
    rng = np.random.default_rng(seed)
    for it in range(300):
        R6 = _block(Rotation.random(random_state=seed * 1000 + it).as_matrix())
        J = rng.normal(size=(6, 7))
        if it % 7 == 0:
            J[:, :] = 0.0  # zero mobility: the 1e-12 floor
        inv_kd = 1.0 / rng.uniform(5.0, 50.0, 7)
        k = rng.uniform(0.0, 1e5, 6)
        k[rng.integers(6)] = np.inf  # a rigid direction: the cap
        dtau = 0.3 / 29
        Jt = R6.T @ J
        mobility = np.einsum("ij,j,ij->i", Jt, inv_kd, Jt)
        k_want = np.minimum(k, 1.0 / (dtau * np.maximum(mobility, 1e-12)))
        want = (R6 * k_want) @ R6.T
        out, k_got = np.empty((6, 6)), k.copy()
        capped_stiffness_kernel(out, J, R6, np.ascontiguousarray(R6.T), inv_kd, dtau, k_got,
                                np.empty((6, 7)), np.empty((6, 6)))
        assert np.array_equal(out, want) and np.array_equal(k_got, k_want)


def test_reference_check_names_the_first_non_finite_and_the_largest_press():
    rng = np.random.default_rng(0)
    cols = ((10, 17), (17, 23), (23, 29))
    F3, pressing = np.empty((30, 3)), np.empty(30)
    for _ in range(300):
        P = rng.normal(size=(30, 40))
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        F = P[:, 23:29]
        code, got = reference_check_kernel(P, *cols, n, F3, pressing)
        assert code == REF_OK and got == np.max(-(F[..., :3] @ n))
        code, got = reference_check_kernel(P, *cols, np.empty(0), F3, pressing)
        assert code == REF_OK and got == np.max(np.linalg.norm(F[..., :3], axis=-1))
    P = rng.normal(size=(30, 40))
    for col, want in ((12, REF_Q), (20, REF_POSE), (28, REF_F)):
        bad = P.copy()
        bad[7, col] = np.nan if want != REF_POSE else np.inf
        assert reference_check_kernel(bad, *cols, n, F3, pressing)[0] == want
    bad = P.copy()
    bad[0, 12] = bad[0, 28] = np.nan  # both: the first named
    assert reference_check_kernel(bad, *cols, n, F3, pressing)[0] == REF_Q


def test_along_normal_is_the_numpy_expression():
    from mpic.control.step_kernels import along_normal_kernel

    rng = np.random.default_rng(5)
    Jn, scaled = np.empty(7), np.empty(7)
    for _ in range(2000):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        J = rng.normal(size=(6, 7))
        gains = rng.uniform(5.0, 600.0, 7)
        want = (n @ J[:3]) @ ((n @ J[:3]) / gains)
        assert along_normal_kernel(n, J, gains, Jn, scaled) == want


def _brake_numpy(J, normal, ddq_max):
    """The controller's NumPy expression the kernel replaced."""
    n6 = np.concatenate([normal, np.zeros(3)])
    dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), n6)
    with np.errstate(divide="ignore"):
        return float(np.min(ddq_max / np.abs(dq)))


def test_brake_along_normal_is_the_numpy_solve():
    """Cholesky in place against NumPy's LU solve: to 1e-12 relative on the arm's and random
    full-rank Jacobians, to 1e-15 times the condition number of ``J J^T + 1e-6 I`` on
    near-singular ones (rank 5 and 3: the damping carries them; both solves' errors grow
    with it); a joint the normal motion does not use bounds nothing, NaN propagates."""
    rng = np.random.default_rng(5)
    A, y = np.empty((6, 6)), np.empty(6)
    chain = panda()
    worst = 0.0
    for it in range(600):
        if it % 3 == 0:
            q = rng.uniform(chain.q_min, chain.q_max)
            J = np.ascontiguousarray(jacobian(chain, q))
        else:
            J = rng.normal(size=(6, 7))
            if it % 5 == 0:
                J[5] = J[4]  # rank 5
            if it % 11 == 0:
                J[3:] = 0.0  # rank 3
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        ddq_max = rng.uniform(1.0, 20.0, 7)
        got = brake_along_normal_kernel(J, normal, ddq_max, A, y)
        want = _brake_numpy(J, normal, ddq_max)
        cond = np.linalg.cond(J @ J.T + 1e-6 * np.eye(6))
        worst = max(worst, abs(got - want) / want / max(1e-12, 1e-15 * cond))
    assert worst <= 1.0
    J = rng.normal(size=(6, 7))
    J[:, 3] = 0.0  # joint 3 moves nothing: no bound from it
    normal = np.array([0.0, 0.0, 1.0])
    got = brake_along_normal_kernel(J, normal, np.full(7, 10.0), A, y)
    assert np.isfinite(got) and got == pytest.approx(_brake_numpy(J, normal, np.full(7, 10.0)),
                                                     rel=1e-12)
    ddq = np.full(7, 10.0)
    ddq[2] = np.nan
    assert np.isnan(brake_along_normal_kernel(rng.normal(size=(6, 7)), normal, ddq, A, y))


def test_the_brake_kernels_cache_is_keyed_on_the_damping_source():
    """The damping is frozen into the cached kernel: its module must be one the cache key reads
    (an edit of DAMPING then recompiles instead of loading the old value)."""
    from mpic._numba_cache import reached_modules

    names = [m.__name__ for m in reached_modules(brake_along_normal_kernel.py_func)]
    assert "mpic.robot.pseudo_inverse" in names
