"""The OCP's per-step writes, compiled (output first, scratch passed in, no allocation): the
initial state ``x_k``, the force lead's update of its wrench, and the step's data (K̄ and the
references' grid rows).

Each does the arithmetic of the NumPy code it replaced in :class:`~mpic.ocp.InteractionOCP`
(copies, one orientation error, ``F += lag * Ḟ``, the reference shift's one addition), so the
results are the same bits (``tests/ocp/test_state_kernels.py``).
"""

from __future__ import annotations

import math

from numba import njit

from mpic.robot.rotations import orientation_error_kernel

__all__ = ["grid_rows_kernel", "initial_state_kernel", "lead_kernel"]


@njit(cache=True)
def initial_state_kernel(x, q, q_d, F, T, R_anchor, dq, R, Ra, e3) -> None:
    """``x`` (nx,) = ``[q, q_d, F, p, dq]``: the joint positions ``q`` and the command ``q_d``
    (n,) [rad], the wrench ``F`` (6,) [N, N*m], the tool pose ``p`` -- the position of ``T``
    (4, 4) [m] and the orientation error of its rotation relative to ``R_anchor`` (3, 3)
    (:func:`~mpic.robot.rotations.orientation_error_kernel`) -- and, for the lagged model,
    the joint velocities ``dq`` (n,) [rad/s] (empty without it). ``R``, ``Ra`` (3, 3) and
    ``e3`` (3,) scratch (contiguous copies of the rotations)."""
    n = q.shape[0]
    for i in range(n):
        x[i] = q[i]
        x[n + i] = q_d[i]
    for i in range(6):
        x[2 * n + i] = F[i]
    o = 2 * n + 6
    for i in range(3):
        x[o + i] = T[i, 3]
        for j in range(3):
            R[i, j] = T[i, j]
            Ra[i, j] = R_anchor[i, j]
    orientation_error_kernel(e3, R, Ra)
    for i in range(3):
        x[o + 3 + i] = e3[i]
    for i in range(dq.shape[0]):
        x[o + 6 + i] = dq[i]


@njit(cache=True)
def lead_kernel(x, f, start, lag) -> bool:
    """``x[start:start + 6] += lag * f[start:start + 6]`` if that block of the dynamics ``f``
    (nx,) (the wrench rate [N/s, N*m/s]) is finite; whether it was."""
    for i in range(start, start + 6):
        if not math.isfinite(f[i]):
            return False
    for i in range(start, start + 6):
        x[i] += lag * f[i]
    return True


@njit(cache=True)
def grid_rows_kernel(P, kbar, K_bar, q_src, q0, F_src, f0, pos, shift, has_shift, rot, p0) -> None:
    """The step's data: ``kbar`` (36,) = ``K_bar`` (6, 6) row by row, and the grid rows ``P``
    (m, np): columns ``q0:q0+n`` from ``q_src``, ``f0:f0+6`` from ``F_src``, ``p0:p0+3``
    from ``pos`` (plus ``shift`` (3,) when ``has_shift``) and ``p0+3:p0+6`` from ``rot``.
    Each source is (m, dim) with m = ``P.shape[0]``, or (1, dim) for the same row on the
    whole grid (any other row count is read as per-row: the caller's shapes are checked)."""
    for r in range(6):
        for c in range(6):
            kbar[6 * r + c] = K_bar[r, c]
    for i in range(P.shape[0]):
        iq = i if q_src.shape[0] > 1 else 0
        for j in range(q_src.shape[1]):
            P[i, q0 + j] = q_src[iq, j]
        iF = i if F_src.shape[0] > 1 else 0
        for j in range(6):
            P[i, f0 + j] = F_src[iF, j]
        ip = i if pos.shape[0] > 1 else 0
        for j in range(3):
            P[i, p0 + j] = pos[ip, j] + shift[j] if has_shift else pos[ip, j]
        ir = i if rot.shape[0] > 1 else 0
        for j in range(3):
            P[i, p0 + 3 + j] = rot[ir, j]
