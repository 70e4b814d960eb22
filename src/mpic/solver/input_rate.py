r"""The input-rate cost: a penalty on the input's time derivative, coupling neighbouring grid
points -- the one cost the pointwise problem functions (:mod:`mpic.solver.problem`) cannot
express, so the solver evaluates it itself (:class:`~mpic.solver.Problem`'s ``input_rate``).

With the input piecewise linear between the grid points (Δτ apart) and the last applied input
``u_last`` held for the MPC period Δt before grid point 0, the cost is the integral of the
squared rate over [-Δt, T], exactly::

    R(u) = ½ Σ_j W_j [ Σ_{i=0}^{N-2} (u_{i+1,j} - u_{i,j})² / Δτ  +  (u_{0,j} - u_last,j)² / Δt ]

``W`` (nu,) [s³ per squared input unit; rad/s inputs: s³/rad²]; the second sum only when a last
input is known (``has_last``). For u = q̇_d it is the command's acceleration [rad/s²] the 1 kHz
stream has to follow. Its gradient is a tridiagonal difference operator on u (and its Hessian a
constant one: ``W_j (2/Δτ)`` on the inner diagonal, ``-W_j/Δτ`` beside it).

Why a solver-level term and not an augmented state: an augmented state (the input as a state,
its rate the new input) changes the OCP's input and so its box, its warm start and every
caller's reading of the command; the difference operator leaves all of that as it is, costs
O(N nu) per pass, and its derivative is exact and separately checkable (:func:`gradient`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["cost", "add_gradient", "gradient", "value"]

_OPT = {"cache": True, "error_model": "numpy", "_nrt": False}


@njit(inline="always", **_OPT)
def cost(u, W, u_last, h, dt, has_last):
    """R(u) of the module docstring: ``u`` (N, nu), ``W`` (nu,), ``u_last`` (nu,), ``h`` = Δτ
    [s], ``dt`` = Δt [s] (> 0), ``has_last``: include the step from ``u_last``."""
    N, nu = u.shape
    acc = 0.0
    for j in range(nu):
        s = 0.0
        for i in range(N - 1):
            e = u[i + 1, j] - u[i, j]
            s += e * e
        s /= h
        if has_last:
            e = u[0, j] - u_last[j]
            s += e * e / dt
        acc += W[j] * s
    return 0.5 * acc


@njit(inline="always", **_OPT)
def _partial(u, W, u_last, h, dt, has_last, i, j):
    """∂R/∂u_{i,j}."""
    N = u.shape[0]
    g = 0.0
    if i > 0:
        g += (u[i, j] - u[i - 1, j]) / h
    if i < N - 1:
        g -= (u[i + 1, j] - u[i, j]) / h
    if i == 0 and has_last:
        g += (u[0, j] - u_last[j]) / dt
    return W[j] * g


@njit(inline="always", **_OPT)
def add_gradient(d, u, W, u_last, h, dt, has_last):
    """``d[i] += ∂R/∂u_i / (w_i Δτ)``, w_i the trapezoidal weights (½ at both ends, 1 inside):
    the solver's scaling of its gradient ``d`` (:func:`mpic.solver._kernels_template._backward`).
    """
    N, nu = u.shape
    for i in range(N):
        inv = 2.0 / h if (i == 0 or i == N - 1) else 1.0 / h
        for j in range(nu):
            d[i, j] += inv * _partial(u, W, u_last, h, dt, has_last, i, j)


@njit(**_OPT)
def _gradient(out, u, W, u_last, h, dt, has_last):
    N, nu = u.shape
    for i in range(N):
        for j in range(nu):
            out[i, j] = _partial(u, W, u_last, h, dt, has_last, i, j)


@njit(**_OPT)
def _cost(u, W, u_last, h, dt, has_last):
    return cost(u, W, u_last, h, dt, has_last)


def gradient(u, W, u_last, h: float, dt: float, has_last: bool = True) -> np.ndarray:
    """∂R/∂u (N, nu) (the raw gradient, no trapezoidal scaling), for checks and callers."""
    u = np.ascontiguousarray(u, dtype=np.float64)
    out = np.empty_like(u)
    _gradient(out, u, np.ascontiguousarray(W, dtype=np.float64),
              np.ascontiguousarray(u_last, dtype=np.float64), float(h), float(dt),
              bool(has_last))
    return out


def value(u, W, u_last, h: float, dt: float, has_last: bool = True) -> float:
    """R(u) (see the module docstring) from Python."""
    return float(_cost(np.ascontiguousarray(u, dtype=np.float64),
                       np.ascontiguousarray(W, dtype=np.float64),
                       np.ascontiguousarray(u_last, dtype=np.float64), float(h), float(dt),
                       bool(has_last)))
