"""Test problems for the solver layer: compiled kernels plus plain-NumPy twins.

- ``lq_problem(nx, nu)``: ẋ = A x + B u, l = ½(xᵀQx + uᵀRu), V = ½ xᵀ P x, with A, B and the
  diagonals of Q, R, P packed into every parameter row.
- ``nl_problem()``: a damped pendulum with two torques, every constraint kind:
  g = u1 − u2 − p1 (path equality), h = [ω − ω_max, u1² + u2² − 2] (path inequalities),
  gT = p4·(θ(T) − θ_T) (gated terminal equality), hT = ω(T)² − 0.01 (terminal inequality).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from mpic.solver import Problem

# ---------------------------------------------------------------- linear-quadratic ---------


def lq_params(A, B, q, r, pT) -> np.ndarray:
    """Pack one parameter row."""
    return np.concatenate([np.ravel(A), np.ravel(B), q, r, pT]).astype(float)


@nb.njit(cache=True)
def lq_f(out, t, x, u, p, c, ci, w):
    nx = x.shape[0]
    nu = u.shape[0]
    ob = nx * nx
    for i in range(nx):
        acc = 0.0
        for j in range(nx):
            acc += p[i * nx + j] * x[j]
        for j in range(nu):
            acc += p[ob + i * nu + j] * u[j]
        out[i] = acc
    w[0] = t  # exercise the scratch row


@nb.njit(cache=True)
def lq_dfdx_vec(out, t, x, u, p, c, ci, w, vec):
    nx = x.shape[0]
    for j in range(nx):
        acc = 0.0
        for i in range(nx):
            acc += p[i * nx + j] * vec[i]
        out[j] = acc


@nb.njit(cache=True)
def lq_dfdu_vec(out, t, x, u, p, c, ci, w, vec):
    nx = x.shape[0]
    nu = u.shape[0]
    ob = nx * nx
    for j in range(nu):
        acc = 0.0
        for i in range(nx):
            acc += p[ob + i * nu + j] * vec[i]
        out[j] = acc


@nb.njit(cache=True)
def lq_l(t, x, u, p, c, ci, w):
    nx = x.shape[0]
    nu = u.shape[0]
    oq = nx * nx + nx * nu
    acc = 0.0
    for i in range(nx):
        acc += p[oq + i] * x[i] * x[i]
    for j in range(nu):
        acc += p[oq + nx + j] * u[j] * u[j]
    return 0.5 * acc


@nb.njit(cache=True)
def lq_dldx(out, t, x, u, p, c, ci, w):
    nx = x.shape[0]
    nu = u.shape[0]
    oq = nx * nx + nx * nu
    for i in range(nx):
        out[i] = p[oq + i] * x[i]


@nb.njit(cache=True)
def lq_dldu(out, t, x, u, p, c, ci, w):
    nx = x.shape[0]
    nu = u.shape[0]
    orr = nx * nx + nx * nu + nx
    for j in range(nu):
        out[j] = p[orr + j] * u[j]


@nb.njit(cache=True)
def lq_V(t, x, p, c, ci, w):
    nx = x.shape[0]
    op = p.shape[0] - nx
    acc = 0.0
    for i in range(nx):
        acc += p[op + i] * x[i] * x[i]
    return 0.5 * acc


@nb.njit(cache=True)
def lq_dVdx(out, t, x, p, c, ci, w):
    nx = x.shape[0]
    op = p.shape[0] - nx
    for i in range(nx):
        out[i] = p[op + i] * x[i]


def lq_problem(nx: int, nu: int) -> Problem:
    return Problem(nx=nx, nu=nu, np=nx * nx + nx * nu + 2 * nx + nu, nw=1, f=lq_f,
                   dfdx_vec=lq_dfdx_vec, dfdu_vec=lq_dfdu_vec, l=lq_l, dldx=lq_dldx,
                   dldu=lq_dldu, V=lq_V, dVdx=lq_dVdx, name=f"lq{nx}x{nu}")


# ---------------------------------------------------------------- nonlinear ----------------
# p = [theta_ref, g_offset, omega_max, theta_T, gate_T]
NL_B = 0.1


@nb.njit(cache=True)
def nl_f(out, t, x, u, p, c, ci, w):
    # Cached for the other functions at the same point. h, V, hT and dhTdx_vec read ω from
    # w[2] instead of x[1]: a solver that broke the scratch contract would give wrong values
    # there, which the tests (NumPy references, FD gradients, SLSQP) would catch.
    w[0] = math.sin(x[0])
    w[1] = math.cos(x[0])
    w[2] = x[1]
    out[0] = x[1]
    out[1] = -w[0] - NL_B * x[1] + u[0] + 0.5 * u[1]


@nb.njit(cache=True)
def nl_dfdx_vec(out, t, x, u, p, c, ci, w, vec):
    out[0] = -w[1] * vec[1]
    out[1] = vec[0] - NL_B * vec[1]


@nb.njit(cache=True)
def nl_dfdu_vec(out, t, x, u, p, c, ci, w, vec):
    out[0] = vec[1]
    out[1] = 0.5 * vec[1]


@nb.njit(cache=True)
def nl_l(t, x, u, p, c, ci, w):
    e = x[0] - p[0]
    return 0.5 * (e * e + 0.1 * x[1] * x[1] + 0.1 * u[0] * u[0] + 0.1 * u[1] * u[1])


@nb.njit(cache=True)
def nl_dldx(out, t, x, u, p, c, ci, w):
    out[0] = x[0] - p[0]
    out[1] = 0.1 * x[1]


@nb.njit(cache=True)
def nl_dldu(out, t, x, u, p, c, ci, w):
    out[0] = 0.1 * u[0]
    out[1] = 0.1 * u[1]


@nb.njit(cache=True)
def nl_V(t, x, p, c, ci, w):
    e = x[0] - p[0]
    return 0.5 * (2.0 * e * e + w[2] * w[2])


@nb.njit(cache=True)
def nl_dVdx(out, t, x, p, c, ci, w):
    out[0] = 2.0 * (x[0] - p[0])
    out[1] = x[1]


@nb.njit(cache=True)
def nl_g(out, t, x, u, p, c, ci, w):
    out[0] = u[0] - u[1] - p[1]


@nb.njit(cache=True)
def nl_dgdx_vec(out, t, x, u, p, c, ci, w, vec):
    out[0] = 0.0
    out[1] = 0.0


@nb.njit(cache=True)
def nl_dgdu_vec(out, t, x, u, p, c, ci, w, vec):
    out[0] = vec[0]
    out[1] = -vec[0]


@nb.njit(cache=True)
def nl_h(out, t, x, u, p, c, ci, w):
    out[0] = w[2] - p[2]
    out[1] = u[0] * u[0] + u[1] * u[1] - 2.0


@nb.njit(cache=True)
def nl_dhdx_vec(out, t, x, u, p, c, ci, w, vec):
    out[0] = 0.0
    out[1] = vec[0]


@nb.njit(cache=True)
def nl_dhdu_vec(out, t, x, u, p, c, ci, w, vec):
    out[0] = 2.0 * u[0] * vec[1]
    out[1] = 2.0 * u[1] * vec[1]


@nb.njit(cache=True)
def nl_gT(out, t, x, p, c, ci, w):
    out[0] = p[4] * (x[0] - p[3])


@nb.njit(cache=True)
def nl_dgTdx_vec(out, t, x, p, c, ci, w, vec):
    out[0] = p[4] * vec[0]
    out[1] = 0.0


@nb.njit(cache=True)
def nl_hT(out, t, x, p, c, ci, w):
    out[0] = w[2] * w[2] - 0.01


@nb.njit(cache=True)
def nl_dhTdx_vec(out, t, x, p, c, ci, w, vec):
    out[0] = 0.0
    out[1] = 2.0 * w[2] * vec[0]


def nl_problem() -> Problem:
    return Problem(nx=2, nu=2, np=5, nw=3, ng=1, nh=2, ngT=1, nhT=1, f=nl_f,
                   dfdx_vec=nl_dfdx_vec, dfdu_vec=nl_dfdu_vec, l=nl_l, dldx=nl_dldx,
                   dldu=nl_dldu, V=nl_V, dVdx=nl_dVdx, g=nl_g, dgdx_vec=nl_dgdx_vec,
                   dgdu_vec=nl_dgdu_vec, h=nl_h, dhdx_vec=nl_dhdx_vec, dhdu_vec=nl_dhdu_vec,
                   gT=nl_gT, dgTdx_vec=nl_dgTdx_vec, hT=nl_hT, dhTdx_vec=nl_dhTdx_vec,
                   name="pendulum")


def nl_params(n_hor: int, theta_ref=1.0, g_offset=0.2, omega_max=0.6, theta_T=1.0,
              gate_T=1.0) -> np.ndarray:
    row = np.array([theta_ref, g_offset, omega_max, theta_T, gate_T])
    return np.tile(row, (n_hor, 1))


# ---------------------------------------------------------------- NumPy references ---------
TABLEAUS = {
    "EULER": (np.zeros((1, 1)), np.array([1.0]), np.array([0.0])),
    "HEUN": (np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.5, 0.5]), np.array([0.0, 1.0])),
    "RK4": (np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]]),
            np.array([1, 2, 2, 1]) / 6.0, np.array([0.0, 0.5, 0.5, 1.0])),
}
PROW = {"EULER": [0], "HEUN": [0, 1], "RK4": [0, 0, 0, 1]}


def np_rollout(fnp, x0, U, P, h, scheme="HEUN", t0=0.0):
    """Plain-NumPy explicit RK rollout with piecewise-linear input; returns X (N, nx)."""
    A, b, c = TABLEAUS[scheme]
    N = U.shape[0]
    X = np.zeros((N, len(x0)))
    X[0] = x0
    for i in range(N - 1):
        ks = []
        for s in range(len(b)):
            y = X[i] + h * sum(A[s, r] * ks[r] for r in range(s))
            us = (1 - c[s]) * U[i] + c[s] * U[i + 1]
            ks.append(fnp(t0 + (i + c[s]) * h, y, us, P[i + PROW[scheme][s]]))
        X[i + 1] = X[i] + h * sum(b[s] * ks[s] for s in range(len(b)))
    return X


def trap_weights(N, h):
    wt = np.full(N, h)
    wt[0] = wt[-1] = 0.5 * h
    return wt


def lq_f_np(nx, nu):
    def f(t, x, u, p):
        A = p[: nx * nx].reshape(nx, nx)
        B = p[nx * nx: nx * nx + nx * nu].reshape(nx, nu)
        return A @ x + B @ u
    return f


def nl_f_np(t, x, u, p):
    return np.array([x[1], -np.sin(x[0]) - NL_B * x[1] + u[0] + 0.5 * u[1]])


def nl_l_np(x, u, p):
    return 0.5 * ((x[0] - p[0]) ** 2 + 0.1 * x[1] ** 2 + 0.1 * u[0] ** 2 + 0.1 * u[1] ** 2)


def nl_V_np(x, p):
    return 0.5 * (2.0 * (x[0] - p[0]) ** 2 + x[1] ** 2)


def nl_constraints_np(X, U, P):
    """(g (N,), h (N, 2), gT (1,), hT (1,)) of the pendulum on a trajectory."""
    g = U[:, 0] - U[:, 1] - P[:, 1]
    h = np.stack([X[:, 1] - P[:, 2], U[:, 0] ** 2 + U[:, 1] ** 2 - 2.0], axis=1)
    gT = np.array([P[-1, 4] * (X[-1, 0] - P[-1, 3])])
    hT = np.array([X[-1, 1] ** 2 - 0.01])
    return g, h, gT, hT


def nl_cost_np(x0, U, P, h, scheme="HEUN"):
    X = np_rollout(nl_f_np, x0, U, P, h, scheme)
    wt = trap_weights(U.shape[0], h)
    J = sum(wt[i] * nl_l_np(X[i], U[i], P[i]) for i in range(U.shape[0]))
    return J + nl_V_np(X[-1], P[-1]), X


def fd_gradient(solver, x0, P, U, which: int = 0, step: float = 1e-6) -> np.ndarray:
    """Central differences of ``solver.evaluate``'s cost (``which`` 0) or augmented cost (1)
    with respect to every grid input of ``U``."""
    fd = np.zeros_like(U)
    for k in np.ndindex(U.shape):
        E = np.zeros_like(U)
        E[k] = step
        fd[k] = (solver.evaluate(x0, P, U + E, gradient=False)[which]
                 - solver.evaluate(x0, P, U - E, gradient=False)[which]) / (2 * step)
    return fd
