"""Finite-difference check of every derivative product a :class:`Problem` supplies (and of
the solver-level input-rate cost's gradient when the problem has one)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpic._checks import finite_array, integer, number
from mpic.solver import input_rate
from mpic.solver.problem import Problem

__all__ = ["DerivativeReport", "check_derivatives"]


@dataclass(frozen=True)
class DerivativeReport:
    """Worst error of each supplied derivative against central differences.

    Attributes
    ----------
    errors : dict[str, float]
        Per product (e.g. ``"dfdx_vec"``): max over random directions of
        ‖analytic − FD‖∞ / max(‖FD‖∞, 1) (relative above unit scale, absolute below).
    step : float
        Finite-difference step used (relative to max(1, |x_j|)).
    """

    errors: dict[str, float]
    step: float

    @property
    def worst(self) -> float:
        """The largest error over all products (0 if nothing was checked)."""
        return max(self.errors.values(), default=0.0)

    def ok(self, tol: float = 1e-6) -> bool:
        """True if every product's error is below ``tol``."""
        return self.worst <= tol

    def __str__(self) -> str:
        rows = [f"  {k:<10s} {v:.2e}" for k, v in sorted(self.errors.items())]
        return "derivative check (worst relative error)\n" + "\n".join(rows)


def check_derivatives(problem: Problem, x, u, p=None, t: float = 0.0, step: float = 1e-6,
                      n_directions: int = 3, seed: int = 0) -> DerivativeReport:
    """Compare every derivative product of ``problem`` with central differences at (t, x, u, p).

    Respects the scratch contract: f is called first, with a fresh scratch row, at every
    point where another function is evaluated.

    Parameters
    ----------
    problem : Problem
    x : (nx,) array, u : (nu,) array, p : (np,) array or None
        The point to check at (the constant data is the problem's own).
    t : float
        Time [s].
    step : float
        Central-difference step, scaled by max(1, |z_j|) per coordinate.
    n_directions : int
        Random multiplier vectors ``vec`` tried for each product (>= 1).
    seed : int
        Seed of the random directions.

    Returns
    -------
    DerivativeReport
    """
    pb = problem
    x = finite_array("x", x, (pb.nx,))
    u = finite_array("u", u, (pb.nu,))
    p = np.zeros(pb.np) if p is None else finite_array("p", p, (pb.np,), allow_inf=True,
                                                       why="+-inf: no bound")
    c, ci = pb.constants, pb.int_constants  # the problem's constant data, as the solver passes it
    n_directions = integer("n_directions", n_directions, lo=1)
    step = number("step", step, lo=0.0, lo_open=True, why="relative to max(1, |z_j|)")
    rng = np.random.default_rng(seed)
    t = number("t", t, unit="s")

    def scratch(xx, uu):
        w = np.zeros(pb.nw)
        pb.f(np.zeros(pb.nx), t, xx, uu, p, c, ci, w)
        return w

    def path_val(fn, n, xx, uu):
        out = np.zeros(n)
        fn(out, t, xx, uu, p, c, ci, scratch(xx, uu))
        return out

    def term_val(fn, n, xx):
        out = np.zeros(n)
        fn(out, t, xx, p, c, ci, scratch(xx, u))
        return out

    def fd(fun, z):
        """Jacobian (m, n) of fun at z by central differences."""
        cols = []
        for j in range(z.shape[0]):
            e = np.zeros_like(z)
            e[j] = step * max(1.0, abs(z[j]))
            cols.append((fun(z + e) - fun(z - e)) / (2.0 * e[j]))
        return np.array(cols).T

    def rel(a, b) -> float:
        return float(np.max(np.abs(a - b), initial=0.0) / max(np.max(np.abs(b), initial=0.0),
                                                               1.0))

    errors: dict[str, float] = {}
    w0 = scratch(x, u)

    def check_path(name_f, n, prod_x, prod_u):
        Jx = fd(lambda xx: path_val(name_f, n, xx, u), x)
        Ju = fd(lambda uu: path_val(name_f, n, x, uu), u)
        ex = eu = 0.0
        for _ in range(n_directions):
            v = rng.standard_normal(n)
            ox, ou = np.zeros(pb.nx), np.zeros(pb.nu)
            prod_x(ox, t, x, u, p, c, ci, w0, v)
            prod_u(ou, t, x, u, p, c, ci, w0, v)
            ex = max(ex, rel(ox, Jx.T @ v))
            eu = max(eu, rel(ou, Ju.T @ v))
        return ex, eu

    errors["dfdx_vec"], errors["dfdu_vec"] = check_path(pb.f, pb.nx, pb.dfdx_vec, pb.dfdu_vec)
    if pb.ng:
        errors["dgdx_vec"], errors["dgdu_vec"] = check_path(pb.g, pb.ng, pb.dgdx_vec,
                                                            pb.dgdu_vec)
    nh = pb.nh if pb.nh_active is None else pb.nh_active  # the rows the solver uses
    if nh:
        errors["dhdx_vec"], errors["dhdu_vec"] = check_path(pb.h, nh, pb.dhdx_vec,
                                                            pb.dhdu_vec)
    # running cost
    lx = fd(lambda xx: np.array([pb.l(t, xx, u, p, c, ci, scratch(xx, u))]), x)[0]
    lu = fd(lambda uu: np.array([pb.l(t, x, uu, p, c, ci, scratch(x, uu))]), u)[0]
    ox, ou = np.zeros(pb.nx), np.zeros(pb.nu)
    pb.dldx(ox, t, x, u, p, c, ci, w0)
    pb.dldu(ou, t, x, u, p, c, ci, w0)
    errors["dldx"], errors["dldu"] = rel(ox, lx), rel(ou, lu)
    # terminal
    Vx = fd(lambda xx: np.array([pb.V(t, xx, p, c, ci, scratch(xx, u))]), x)[0]
    pb.dVdx(ox, t, x, p, c, ci, w0)
    errors["dVdx"] = rel(ox, Vx)
    for name, fn, prod, n in (("dgTdx_vec", pb.gT, pb.dgTdx_vec, pb.ngT),
                              ("dhTdx_vec", pb.hT, pb.dhTdx_vec, pb.nhT)):
        if n == 0:
            continue
        Jx = fd(lambda xx, fn=fn, n=n: term_val(fn, n, xx), x)
        e = 0.0
        for _ in range(n_directions):
            v = rng.standard_normal(n)
            prod(ox, t, x, p, c, ci, w0, v)
            e = max(e, rel(ox, Jx.T @ v))
        errors[name] = e
    if pb.input_rate is not None:
        errors["input_rate"] = _check_input_rate(pb.input_rate, pb.input_rate_free, u, rng,
                                                 step, rel)
    return DerivativeReport(errors=errors, step=step)


def _check_input_rate(W, a, u, rng, step, rel) -> float:
    """The solver-level input-rate cost's gradient (:mod:`mpic.solver.input_rate`) against
    central differences on a random 6-point input trajectory around ``u``, with and without the
    step from a last input (grid step 10.3 ms, period 10 ms; free band ``a``, None: 0)."""
    W = np.asarray(W, dtype=float)
    U = u + rng.standard_normal((6, u.shape[0]))
    last = u + rng.standard_normal(u.shape[0])
    h, dt = 0.3 / 29, 0.01
    err = 0.0
    for has_last in (False, True):
        g = input_rate.gradient(U, W, last, h, dt, has_last, a)
        num = np.zeros_like(U)
        for k in np.ndindex(U.shape):
            E = np.zeros_like(U)
            E[k] = step * max(1.0, abs(U[k]))
            num[k] = (input_rate.value(U + E, W, last, h, dt, has_last, a)
                      - input_rate.value(U - E, W, last, h, dt, has_last, a)) / (2.0 * E[k])
        err = max(err, rel(g, num))
    return err
