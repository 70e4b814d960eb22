r"""The input-rate cost: a penalty on the input's time derivative, coupling neighbouring grid
points -- the one cost the pointwise problem functions (:mod:`mpic.solver.problem`) cannot
express, so the solver evaluates it itself (:class:`~mpic.solver.Problem`'s ``input_rate``).

With the input piecewise linear between the grid points (Δτ apart) and the last applied input
``u_last`` reached over the MPC period Δt before grid point 0, the rate is constant on each
interval, ``r_{i,j} = (u_{i+1,j} - u_{i,j}) / Δτ`` and ``r_{-1,j} = (u_{0,j} - u_last,j) / Δt``,
and the cost is the integral over [-Δt, T] of the squared part of the rate beyond a free band
``a`` (a soft bound |du/dt| <= a; ``a = 0``: the plain squared rate), exactly::

    R(u) = ½ Σ_j W_j [ Σ_{i=0}^{N-2} Δτ e(r_{i,j}, a_j)²  +  Δt e(r_{-1,j}, a_j)² ],
    e(r, a) = r - a (r > a),  r + a (r < -a),  0 otherwise

``W`` (nu,) [s³ per squared input unit; rad/s inputs: s³/rad²], ``a`` (nu,) >= 0 [input units
per second]; the second sum only when a last input is known (``has_last``). For u = q̇_d the
rate is the command's acceleration [rad/s²] the 1 kHz stream has to follow. The gradient is a
difference operator on u, tridiagonal (with ``a = 0`` the Hessian is constant: ``2 W_j / Δτ``
on the inner diagonal, ``-W_j / Δτ`` beside it); the squared excess is C¹.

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
def _excess(r, a):
    """The part of the rate ``r`` beyond the free band ``a`` >= 0 (``a = 0``: ``r`` itself)."""
    if r > a:
        return r - a
    if r < -a:
        return r + a
    return 0.0


@njit(inline="always", **_OPT)
def cost(u, W, a, u_last, h, dt, has_last):
    """R(u) of the module docstring: ``u`` (N, nu), ``W`` (nu,), ``a`` (nu,) the free band,
    ``u_last`` (nu,), ``h`` = Δτ [s], ``dt`` = Δt [s] (> 0), ``has_last``: include the step
    from ``u_last``."""
    N, nu = u.shape
    acc = 0.0
    for j in range(nu):
        s = 0.0
        for i in range(N - 1):
            e = _excess((u[i + 1, j] - u[i, j]) / h, a[j])
            s += e * e
        s *= h
        if has_last:
            e = _excess((u[0, j] - u_last[j]) / dt, a[j])
            s += e * e * dt
        acc += W[j] * s
    return 0.5 * acc


@njit(inline="always", **_OPT)
def _partial(u, W, a, u_last, h, dt, has_last, i, j):
    """∂R/∂u_{i,j}."""
    N = u.shape[0]
    g = 0.0
    if i > 0:
        g += _excess((u[i, j] - u[i - 1, j]) / h, a[j])
    if i < N - 1:
        g -= _excess((u[i + 1, j] - u[i, j]) / h, a[j])
    if i == 0 and has_last:
        g += _excess((u[0, j] - u_last[j]) / dt, a[j])
    return W[j] * g


@njit(inline="always", **_OPT)
def add_gradient(d, u, W, a, u_last, h, dt, has_last):
    """``d[i] += ∂R/∂u_i / (w_i Δτ)``, w_i the trapezoidal weights (½ at both ends, 1 inside):
    the solver's scaling of its gradient ``d`` (:func:`mpic.solver._kernels_template._backward`).
    """
    N, nu = u.shape
    for i in range(N):
        inv = 2.0 / h if (i == 0 or i == N - 1) else 1.0 / h
        for j in range(nu):
            d[i, j] += inv * _partial(u, W, a, u_last, h, dt, has_last, i, j)


@njit(**_OPT)
def _gradient(out, u, W, a, u_last, h, dt, has_last):
    N, nu = u.shape
    for i in range(N):
        for j in range(nu):
            out[i, j] = _partial(u, W, a, u_last, h, dt, has_last, i, j)


@njit(**_OPT)
def _cost(u, W, a, u_last, h, dt, has_last):
    return cost(u, W, a, u_last, h, dt, has_last)


def _args(u, W, a, u_last, h, dt, has_last):
    f = np.ascontiguousarray
    u = f(u, dtype=np.float64)
    a = np.zeros(u.shape[1]) if a is None else f(a, dtype=np.float64)
    return (u, f(W, dtype=np.float64), a, f(u_last, dtype=np.float64), float(h), float(dt),
            bool(has_last))


def gradient(u, W, u_last, h: float, dt: float, has_last: bool = True, a=None) -> np.ndarray:
    """∂R/∂u (N, nu) (the raw gradient, no trapezoidal scaling), for checks and callers;
    ``a`` the free band (None: 0)."""
    args = _args(u, W, a, u_last, h, dt, has_last)
    out = np.empty_like(args[0])
    _gradient(out, *args)
    return out


def value(u, W, u_last, h: float, dt: float, has_last: bool = True, a=None) -> float:
    """R(u) (see the module docstring) from Python; ``a`` the free band (None: 0)."""
    return float(_cost(*_args(u, W, a, u_last, h, dt, has_last)))
