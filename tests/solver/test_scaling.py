"""Input scaling (``SolverOptions.input_scale``, GRAMPC's uScale): the same optimum, reached in
fewer iterations where the inputs are ill-scaled; no scaling given is GRAMPC's iteration bit for
bit (ones change nothing either)."""

import numpy as np
import pytest
import solver_problems as sp
from test_lq import dense_lq_optimum, planar_double_integrator

from mpic.solver import Integrator, LineSearchType, Solver, SolverOptions, Status

#: Input 2 acts 300 times as strongly as input 1 and is weighted accordingly: the reduced
#: Hessian's curvature along u2 is ~1e5 times that along u1, which one step size serves badly.
GAIN = 300.0


def ill_scaled_lq():
    A, B = planar_double_integrator()
    B = B * np.array([1.0, GAIN])
    q = np.array([1.0, 0.1, 0.5, 0.2])
    r = np.array([0.1, 0.1 * GAIN**2])
    pT = np.array([2.0, 1.0, 1.0, 0.5])
    x0 = np.array([1.0, -0.5, -0.3, 0.2])
    return A, B, q, r, pT, x0


def solve(opt_kw, P, x0, iters):
    A, B, *_ = ill_scaled_lq()
    opt = SolverOptions(horizon=2.0, dt=0.05, n_hor=21, max_grad_iter=iters,
                        integrator=Integrator.HEUN, **opt_kw)
    return Solver(sp.lq_problem(*B.shape), opt).step(x0, P)


def rel_error(u, u_ref):
    """Largest error of each input relative to that input's own magnitude."""
    return float(np.max(np.abs(u - u_ref).max(axis=0) / np.abs(u_ref).max(axis=0)))


@pytest.mark.parametrize("ls", list(LineSearchType))
def test_scaled_inputs_converge_faster_on_an_ill_scaled_lq(ls):
    A, B, q, r, pT, x0 = ill_scaled_lq()
    u_ref, P = dense_lq_optimum(A, B, q, r, pT, x0, 21, 2.0 / 20, "HEUN")
    scale = (1.0, 1.0 / GAIN)
    err = {}
    for name, kw in (("none", {}), ("scaled", {"input_scale": scale})):
        err[name] = [rel_error(solve(dict(kw, line_search_type=ls), P, x0, n).u, u_ref)
                     for n in (100, 400)]
    # measured: scaled 0.4-3 % after 100 and 1e-9 .. 7e-7 after 400 iterations; unscaled
    # still off by 47-100 % of an input's magnitude after 400
    assert err["scaled"][0] < 0.1 * err["none"][0], err
    assert err["scaled"][1] < 1e-5, err
    assert err["none"][1] > 0.1, err


def test_scaled_iteration_reaches_the_same_optimum():
    """Scaling changes the path, not the fixed point: many iterations give the dense optimum."""
    A, B, q, r, pT, x0 = ill_scaled_lq()
    u_ref, P = dense_lq_optimum(A, B, q, r, pT, x0, 21, 2.0 / 20, "HEUN")
    res = solve({"input_scale": (1.0, 1.0 / GAIN), "convergence_check": True,
                 "convergence_gradient_rel_tol": 1e-12}, P, x0, 3000)
    assert res.ok and Status.GRADIENT_CONVERGED in res.status
    assert rel_error(res.u, u_ref) < 1e-6


@pytest.mark.parametrize("ls", list(LineSearchType))
def test_unit_scale_is_the_unscaled_iteration_bit_for_bit(ls):
    """Receding steps of the constrained pendulum (shift, multipliers, every constraint kind)."""
    P = sp.nl_params(30)
    kw = dict(horizon=0.3, dt=0.01, n_hor=30, max_grad_iter=4, line_search_type=ls,
              u_min=(-1.5, -1.5), u_max=(1.5, 1.5))
    runs = []
    for extra in ({}, {"input_scale": (1.0, 1.0)}):
        s = Solver(sp.nl_problem(), SolverOptions(**kw, **extra))
        x = np.array([0.3, 0.0])
        us = []
        for k in range(15):
            res = s.step(x, P, t0=0.01 * k)
            us.append(res.u.copy())
            x = res.xnext
        runs.append(np.array(us))
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("value", [(1.0,), (1.0, 0.0), (1.0, -2.0), (1.0, np.nan),
                                   (1.0, np.inf)])
def test_bad_input_scale_is_named(value):
    with pytest.raises(ValueError, match="input_scale"):
        A, B, *_ = ill_scaled_lq()
        Solver(sp.lq_problem(*B.shape), SolverOptions(horizon=1.0, dt=0.1, input_scale=value))


@pytest.mark.parametrize("scale", [None, (1.0, 1.0), (0.7, 1.3), (1.0, 1.0 / GAIN)])
def test_the_fused_update_is_the_line_search_projection_bit_for_bit(scale):
    """The step's fused update (u_prev, d_prev and η in the same sweep) computes u as the line
    search's projection does, scaled or not: one arithmetic path, the same bits."""
    kern = Solver(sp.nl_problem(), SolverOptions(horizon=0.3, dt=0.01, n_hor=30))._kern
    rng = np.random.default_rng(7)
    u, d = rng.standard_normal((30, 2)), rng.standard_normal((30, 2)) * 3.0
    umin, umax = np.array([-1.5, -1.2]), np.array([1.5, 1.2])
    us = np.ones(2) if scale is None else np.array(scale)
    for alpha in (0.37, 1e-3, 0.1 / 3.0):
        expected = np.empty_like(u)
        if scale is None:
            kern._project(expected, u, alpha, d, umin, umax)
        else:
            kern._project_scaled(expected, u, alpha, d, umin, umax, us)
        got, u_prev, d_prev = u.copy(), np.empty_like(u), np.empty_like(d)
        eta = kern._gradient_update(got, u_prev, d, d_prev, alpha, umin, umax,
                                    scale is not None, us)
        assert np.array_equal(got, expected)
        assert np.array_equal(u_prev, u) and np.array_equal(d_prev, d)
        rows = np.sqrt(((got - u) ** 2).sum(axis=1)).max() / np.sqrt((got**2).sum(axis=1)).max()
        assert eta == pytest.approx(rows, rel=1e-14)
    if scale is not None and scale[1] == 1.0:  # a unit scale is the unscaled step
        plain = np.empty_like(u)
        kern._project(plain, u, 0.37, d, umin, umax)
        kern._project_scaled(expected, u, 0.37, d, umin, umax, us)
        assert np.array_equal(plain, expected)
