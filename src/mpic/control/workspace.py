"""Keeping the command's tool point inside a convex set of half-spaces.

The workspace box (22a) is a soft constraint of the OCP (an augmented Lagrangian with one
multiplier iteration does not enforce it), and the contact supervisor's depth limit is not in
the OCP at all; both are enforced here on the command itself: if the tool point of the
commanded joint position, p(q_d), leaves ``{p : A p <= b}``, q_d is moved (damped least squares
on the position Jacobian, the orientation kept) to the projection of p(q_d) onto the set. The
PD loop follows q_d without overshoot (well-damped, eq. (7)), so the tool stays inside too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from mpic._checks import finite_array
from mpic.robot.chain import SerialChain
from mpic.robot.kinematics import KinematicsData

__all__ = ["HalfSpaces", "all_inside", "project_command", "step_inside", "TOL_M"]

#: How far outside the set the command's tool point may be before it is moved [m].
TOL_M = 1e-5


@njit(cache=True)
def violation_kernel(A, b, p) -> float:
    """``max(A p - b)`` [m] for ``A`` (m, 3), ``b`` (m,), ``p`` (3,) (-inf for m = 0); the
    product is NumPy's ``A @ p`` bit for bit (the same BLAS call: a dot for one row, a
    matrix-vector product for more)."""
    if A.shape[0] == 0:
        return -np.inf
    if A.shape[0] == 1:
        return np.dot(np.ascontiguousarray(A[0]), p) - b[0]
    Ap = np.dot(np.ascontiguousarray(A), p)
    worst = -np.inf
    for i in range(A.shape[0]):
        v = Ap[i] - b[i]
        if v > worst or math.isnan(v):  # np.max: NaN wins
            worst = v
            if math.isnan(v):
                break
    return worst


class HalfSpaces:
    """``{p in R^3 : A p <= b}``, a few rows (the workspace box's finite faces, a depth limit).

    Parameters
    ----------
    A : (m, 3) array
        Unit outward normals of the faces (normalised here).
    b : (m,) array
        Offsets [m].
    """

    def __init__(self, A, b):
        A = finite_array("A", A).reshape(-1, 3)
        b = finite_array("b", b, allow_inf=True, unit="m").reshape(-1)
        if A.shape[0] != b.shape[0]:
            raise ValueError(f"A, b: expected as many rows, got {A.shape[0]} and {b.shape[0]}")
        norms = np.linalg.norm(A, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError(f"A: expected non-zero face normals, got {A!r}")
        self.A = A / norms[:, None]
        self.b = b / norms

    @classmethod
    def of_unit_rows(cls, A_unit: np.ndarray, b_unit: np.ndarray) -> HalfSpaces:
        """The set of rows already normalised as the constructor normalises them (``A_unit``
        (m, 3) unit rows, ``b_unit`` (m,) offsets [m] divided by the rows' norms, no NaN): no
        copy, no re-check beyond NaN (for a limit that changes every step)."""
        if not (b_unit == b_unit).all():  # NaN; inline: the per-step path, one comparison
            raise ValueError(f"b: expected offsets [m] without NaN (inf allowed), got {b_unit!r}")
        out = cls.__new__(cls)
        out.A, out.b = A_unit, b_unit
        return out

    @classmethod
    def box(cls, p_min, p_max) -> HalfSpaces:
        """The finite faces of the box ``p_min <= p <= p_max`` (3,) [m] (inf: no face)."""
        rows, offs = [], []
        for i in range(3):
            e = np.zeros(3)
            e[i] = 1.0
            if np.isfinite(p_max[i]):
                rows.append(e), offs.append(p_max[i])
            if np.isfinite(p_min[i]):
                rows.append(-e), offs.append(-p_min[i])
        return cls(np.array(rows).reshape(-1, 3), np.array(offs))

    def __len__(self) -> int:
        return self.b.shape[0]

    def violation(self, p: np.ndarray) -> float:
        """Largest ``A p - b`` [m] (<= 0 inside; -inf for no rows), compiled
        (:func:`violation_kernel`)."""
        return violation_kernel(self.A, self.b, np.ascontiguousarray(p, dtype=np.float64))

    def project(self, p: np.ndarray, sweeps: int = 50) -> np.ndarray:
        """The closest point of the set to ``p`` (Dykstra's alternating projections)."""
        x = np.array(p, dtype=float)
        incr = np.zeros((len(self), 3))
        for _ in range(sweeps):
            moved = 0.0
            for i in range(len(self)):
                y = x + incr[i]
                v = self.A[i] @ y - self.b[i]
                x_new = y - max(v, 0.0) * self.A[i]
                incr[i] = y - x_new
                moved = max(moved, float(np.max(np.abs(x_new - x))))
                x = x_new
            if moved < 1e-12:
                break
        return x


def project_command(kin: KinematicsData, chain: SerialChain, q_d_prev: np.ndarray,
                    q_d_next: np.ndarray, sets: HalfSpaces, tol_m: float = TOL_M,
                    iters: int = 4) -> tuple[np.ndarray, bool]:
    """``q_d_next`` moved so that its tool point lies in ``sets``; ``(q, changed)``.

    ``kin`` is a scratch workspace for ``chain``. If the projection does not converge to within
    ``tol_m`` [m], the largest fraction of the step from ``q_d_prev`` that stays inside is
    taken (bisection), or ``q_d_prev`` itself (hold)."""
    kin.update(q_d_next)
    p = kin.tool_pos.copy()
    if sets.violation(p) <= tol_m:
        return q_d_next, False
    target = sets.project(p)
    q = q_d_next.copy()
    lam2 = 1e-6
    err = np.zeros(6)  # position error; zero angular error keeps the orientation
    for _ in range(iters):
        err[:3] = target - kin.tool_pos
        J = kin.J
        q = q + J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), err)
        q = np.clip(q, chain.q_min, chain.q_max)
        kin.update(q)
        if sets.violation(kin.tool_pos) <= tol_m and np.linalg.norm(
                target - kin.tool_pos) < 1e-4:
            return q, True
    if sets.violation(kin.tool_pos) <= tol_m:
        return q, True
    return step_inside(kin, q_d_prev, q_d_next, (sets,), tol_m), True


def all_inside(kin: KinematicsData, q: np.ndarray, sets: Sequence[HalfSpaces],
               tol_m: float = TOL_M) -> bool:
    """Whether the tool point at ``q`` (n,) [rad] lies in every one of ``sets`` (within
    ``tol_m`` [m]); ``kin`` is a scratch workspace (left at ``q``)."""
    kin.update(q)
    return all(s.violation(kin.tool_pos) <= tol_m for s in sets)


def step_inside(kin: KinematicsData, q_d_prev: np.ndarray, q_d_next: np.ndarray,
                sets: Sequence[HalfSpaces], tol_m: float = TOL_M) -> np.ndarray:
    """The largest fraction of the step from ``q_d_prev`` to ``q_d_next`` (n,) [rad] whose
    tool point lies in every one of ``sets`` (within ``tol_m`` [m]; bisection), or
    ``q_d_prev`` itself (hold) if that lies outside one. ``kin`` is a scratch workspace."""
    if not all_inside(kin, q_d_prev, sets, tol_m):
        return q_d_prev.copy()
    lo, hi = 0.0, 1.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if all_inside(kin, q_d_prev + mid * (q_d_next - q_d_prev), sets, tol_m):
            lo = mid
        else:
            hi = mid
    return q_d_prev + lo * (q_d_next - q_d_prev)
