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
    capped_stiffness_kernel,
    reference_check_kernel,
)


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
