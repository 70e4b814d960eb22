r"""Cartesian controller stiffness (11) and equivalent interaction stiffness (12)-(13).

Units: translational stiffness N/m, rotational N*m/rad, coupling blocks N/rad and N*m/m.

Controller stiffness (11)
-------------------------
``K_cart = (J^T)^# K_P J^#`` with the Moore-Penrose pseudo-inverse. For the redundant Panda
(n = 7 > 6, J full row rank) ``J^# = J^T (J J^T)^{-1}``, so
``K_cart = (J J^T)^{-1} J K_P J^T (J J^T)^{-1}``: the joint stiffness seen through the
*minimum-norm* joint motion that realizes a Cartesian displacement. The 1-D null-space motion
of the arm is ignored (the PD law resists it, but it does not load the tool). For a uniform
``K_P = k I`` this equals the exact series-compliance stiffness ``(J K_P^{-1} J^T)^{-1}``; for
non-uniform gains it is the paper's locally valid approximation. Near a singularity ``J J^T``
loses rank and ``K_cart`` is the pseudo-inverse's (finite) value, with small singular values
below ``rcond`` treated as zero.

Equivalent stiffness (12)-(13)
------------------------------
``oK_bar = (oK_e + oK_cart)^{-1} oK_e oK_cart`` is the series connection of environment and
controller springs in the task frame. Physically (compliances add,
``dp_od = (K_e^{-1} + K_c^{-1}) F``) the series stiffness is
``(K_e^{-1} + K_c^{-1})^{-1} = K_e (K_e + K_c)^{-1} K_c``, which is symmetric; the paper's
ordering agrees with it whenever ``K_e`` and ``K_c`` commute (e.g. both diagonal in the task
frame, the paper's case) but is not even symmetric for a coupled ``K_c``. mpic uses the
physical series form, evaluated in the algebraically equal and numerically benign way

.. math::  \bar K = K_c - K_c (K_e + K_c)^{+} K_c ,

which gives exactly 0 for ``K_e = 0`` and tends to ``K_c`` for ``K_e -> inf`` without forming
huge numbers. Infinite diagonal entries of ``K_e`` ("rigid" directions; their rows and columns
must otherwise be zero) are handled exactly: the inverse is taken on the finite directions only,
``K_bar = K_c - K_c[:, F] (K_e[F, F] + K_c[F, F])^+ K_c[F, :]``. The pseudo-inverse is taken
after a symmetric Jacobi scaling (unit diagonal), so a huge finite ``K_e`` (1e12 N/m next to
controller values ~1e3) keeps full relative accuracy; it only discards true null directions
(e.g. ``K_e = 0`` with a rank-deficient ``K_cart``).

Frames: ``K_e`` is given in the task (object) frame with orientation ``R_base_obj`` (columns:
object axes in base coordinates, ``v_base = R_base_obj v_obj``); ``K_cart`` comes from the
base-frame Jacobian. The controller stiffness is rotated into the task frame, combined, and the
result rotated back (13): ``K_bar_base = Rb oK_bar Rb^T``, ``Rb = blockdiag(R_base_obj,
R_base_obj)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mpic._checks import finite_array as _finite
from mpic._checks import rotation_matrix

__all__ = [
    "cartesian_stiffness",
    "cartesian_stiffness_kernel",
    "equivalent_stiffness",
    "equivalent_stiffness_kernel",
    "rotate_stiffness",
]

_NB = {"cache": True, "fastmath": False}

#: Relative cut-off for small singular values in the pseudo-inverses.
RCOND = 1e-10


def _check_sym_psd(name: str, K: np.ndarray, unit: str) -> None:
    if K.size == 0:
        return
    scale = max(1.0, float(np.max(np.abs(K))))
    if np.max(np.abs(K - K.T)) > 1e-9 * scale:
        raise ValueError(f"{name}: expected a symmetric matrix [{unit}], got {K!r}")
    lam = np.linalg.eigvalsh(0.5 * (K + K.T))
    if lam.min() < -1e-9 * scale:
        raise ValueError(
            f"{name}: expected a positive semi-definite matrix [{unit}], got smallest "
            f"eigenvalue {lam.min():.6g}"
        )


_rotation = rotation_matrix


def _joint_stiffness(kp, n: int) -> np.ndarray:
    arr = np.asarray(kp, dtype=np.float64)
    if arr.shape == (n,):
        return np.diag(_finite("kp", arr, nonnegative=True, unit="N*m/rad"))
    if arr.shape == (n, n):
        arr = _finite("kp", arr)
        _check_sym_psd("kp", arr, "N*m/rad")
        return arr
    raise ValueError(f"kp: expected shape ({n},) or ({n}, {n}), got {arr.shape}")


@njit(**_NB)
def cartesian_stiffness_kernel(out, J, K_P):
    """``out = pinv(J^T) @ K_P @ pinv(J)`` (6, 6), eq. (11).

    ``J`` (6, n) geometric Jacobian, ``K_P`` (n, n) joint stiffness [N*m/rad]. Allocates (an
    SVD); meant to be called once per MPC step, not inside the prediction.
    """
    Jp = np.linalg.pinv(J, rcond=RCOND)  # (n, 6)
    K = Jp.T @ K_P @ Jp
    for r in range(6):
        for c in range(6):
            out[r, c] = 0.5 * (K[r, c] + K[c, r])


def cartesian_stiffness(J, kp) -> np.ndarray:
    """Cartesian controller stiffness ``K_cart = (J^T)^# K_P J^#`` (6, 6), eq. (11).

    Parameters
    ----------
    J : (6, n) array
        Geometric Jacobian (base frame) [m/rad; 1].
    kp : (n,) or (n, n) array
        Joint stiffness K_P [N*m/rad]: diagonal gains or a symmetric PSD matrix.

    Returns
    -------
    (6, 6) array
        Symmetric PSD Cartesian stiffness, base frame [N/m, N*m/rad].
    """
    J = np.asarray(J, dtype=np.float64)
    if J.ndim != 2 or J.shape[0] != 6 or J.shape[1] < 1:
        raise ValueError(f"J: expected shape (6, n) with n >= 1, got {J.shape}")
    J = _finite("J", J, J.shape)
    K_P = _joint_stiffness(kp, J.shape[1])
    out = np.empty((6, 6))
    cartesian_stiffness_kernel(out, J, K_P)
    return out


@njit(**_NB)
def _blockrot(out, K, R, transpose):
    """out = Rb K Rb^T (transpose=False) or Rb^T K Rb (transpose=True), Rb = diag(R, R)."""
    Rb = np.zeros((6, 6))
    for a in range(3):
        for b in range(3):
            v = R[b, a] if transpose else R[a, b]
            Rb[a, b] = v
            Rb[a + 3, b + 3] = v
    M = Rb @ K @ Rb.T
    for r in range(6):
        for c in range(6):
            out[r, c] = M[r, c]


@njit(**_NB)
def equivalent_stiffness_kernel(out, K_e_obj, K_cart, R_base_obj):
    """Equivalent interaction stiffness, base frame (6, 6), eqs. (12)-(13).

    Parameters
    ----------
    out : (6, 6) float64 array, written
        ``K_bar`` in the base frame.
    K_e_obj : (6, 6) float64 array
        Environment stiffness in the task frame; ``inf`` on the diagonal marks rigid
        directions (their off-diagonal entries must be 0).
    K_cart : (6, 6) float64 array
        Controller stiffness, base frame (eq. (11)).
    R_base_obj : (3, 3) float64 array
        Task-frame orientation in the base frame.

    Notes
    -----
    Allocates (small 6x6 temporaries and an SVD); meant for once per MPC step.
    """
    Kc = np.empty((6, 6))
    _blockrot(Kc, K_cart, R_base_obj, True)  # task frame
    free = np.empty(6, dtype=np.int64)
    nf = 0
    for i in range(6):
        if not np.isinf(K_e_obj[i, i]):
            free[nf] = i
            nf += 1
    Kb = Kc.copy()
    if nf > 0:
        S = np.empty((nf, nf))
        C = np.empty((6, nf))
        for a in range(nf):
            for b in range(nf):
                S[a, b] = K_e_obj[free[a], free[b]] + Kc[free[a], free[b]]
            for r in range(6):
                C[r, a] = Kc[r, free[a]]
        # Jacobi scaling before the pseudo-inverse: a very stiff direction (K_e ~ 1e14) must not
        # push the controller-sized eigenvalues below the relative cut-off.
        d = np.empty(nf)
        for a in range(nf):
            d[a] = 1.0 / math.sqrt(S[a, a]) if S[a, a] > 0.0 else 1.0
        for a in range(nf):
            for b in range(nf):
                S[a, b] *= d[a] * d[b]
            for r in range(6):
                C[r, a] *= d[a]
        Kb -= C @ np.linalg.pinv(S, rcond=RCOND) @ C.T
    for r in range(6):
        for c in range(r + 1, 6):
            m = 0.5 * (Kb[r, c] + Kb[c, r])
            Kb[r, c] = m
            Kb[c, r] = m
    _blockrot(out, Kb, R_base_obj, False)


def _environment_stiffness(K_e) -> np.ndarray:
    arr = np.asarray(K_e, dtype=np.float64)
    if arr.shape == (6,):
        arr = np.diag(arr)
    if arr.shape != (6, 6):
        raise ValueError(f"K_e: expected shape (6,) (diagonal) or (6, 6), got {arr.shape}")
    if np.any(np.isnan(arr)):
        raise ValueError(f"K_e: expected no NaN, got {arr!r}")
    rigid = np.isinf(np.diag(arr))
    if np.any(np.isinf(arr) & ~np.eye(6, dtype=bool)):
        raise ValueError("K_e: infinite entries are allowed on the diagonal only (rigid)")
    if np.any(np.diag(arr)[rigid] < 0):
        raise ValueError("K_e: expected +inf (rigid) on the diagonal, got -inf")
    off = arr.copy()
    np.fill_diagonal(off, 0.0)
    if np.any(off[rigid, :] != 0) or np.any(off[:, rigid] != 0):
        raise ValueError(
            "K_e: a rigid (inf) direction must have zero coupling entries in its row and column"
        )
    F = ~rigid
    _check_sym_psd("K_e", arr[np.ix_(F, F)], "N/m, N*m/rad")
    return np.ascontiguousarray(arr)


def rotate_stiffness(K, R_base_obj) -> np.ndarray:
    """Express a task-frame stiffness (6, 6) in the base frame: ``Rb K Rb^T``, ``Rb =
    blockdiag(R_base_obj, R_base_obj)``."""
    K = _finite("K", K, (6, 6))
    R = _rotation("R_base_obj", R_base_obj)
    out = np.empty((6, 6))
    _blockrot(out, K, R, False)
    return out


def equivalent_stiffness(K_e, K_cart, R_base_obj=None) -> np.ndarray:
    """Equivalent interaction stiffness ``K_bar`` in the base frame, eqs. (12)-(13).

    Parameters
    ----------
    K_e : (6,) or (6, 6) array
        Environment stiffness in the task frame [N/m, N*m/rad]; a (6,) array is its diagonal.
        Symmetric PSD; ``np.inf`` on the diagonal marks a rigid direction.
    K_cart : (6, 6) array
        Controller stiffness in the base frame (:func:`cartesian_stiffness`), symmetric PSD.
    R_base_obj : (3, 3) array, optional
        Task-frame orientation in the base frame (identity by default).

    Returns
    -------
    (6, 6) array
        ``K_bar`` (base frame); 0 for ``K_e = 0``, ``K_cart`` for rigid directions, and per
        decoupled direction ``1/K_bar = 1/k_e + 1/k_c``.
    """
    K_e = _environment_stiffness(K_e)
    K_cart = _finite("K_cart", K_cart, (6, 6))
    _check_sym_psd("K_cart", K_cart, "N/m, N*m/rad")
    R = np.eye(3) if R_base_obj is None else _rotation("R_base_obj", R_base_obj)
    out = np.empty((6, 6))
    equivalent_stiffness_kernel(out, K_e, K_cart, R)
    return out
