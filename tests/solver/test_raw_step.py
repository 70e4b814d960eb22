"""The raw step path (``step_raw`` + ``last_cost``, what the controller uses per period) gives
exactly what ``step()`` reports."""

import numpy as np
import solver_problems as sp

from mpic.solver import Solver, SolverOptions


def test_step_raw_and_last_cost_match_step():
    opts = SolverOptions(horizon=0.5, dt=0.02, n_hor=11, max_grad_iter=4, max_mult_iter=1,
                         u_min=(-1.2, -1.2), u_max=(1.2, 1.2), line_search_max=10.0)
    a, b = Solver(sp.nl_problem(), opts), Solver(sp.nl_problem(), opts)
    P = sp.nl_params(11, theta_ref=1.0, omega_max=0.6, gate_T=0.0)
    xa = np.array([0.1, 0.0])
    costs = set()
    for k in range(15):
        res = a.step(xa, P, 0.02 * k)
        bits = b.step_raw(xa.copy(), P, 0.02 * k)
        assert bits == int(res.status)
        assert b.last_cost == res.cost
        costs.add(res.cost)
        assert np.array_equal(b.workspace.u, res.u)
        assert np.array_equal(b.workspace.xnext, res.xnext)
        xa = res.xnext.copy()
    assert len(costs) > 10  # the steps did move


def test_last_rebuilds_counts_the_gauss_newton_linearisations():
    from dataclasses import replace

    from mpic.solver import StepMethod
    from mpic.solver import _layout as L

    opts = SolverOptions(horizon=0.5, dt=0.02, n_hor=11, max_grad_iter=4, max_mult_iter=1,
                         u_min=(-1.2, -1.2), u_max=(1.2, 1.2), line_search_max=10.0)
    P = sp.nl_params(11, theta_ref=1.0, omega_max=0.6, gate_T=0.0)
    grad = Solver(sp.nl_problem(), opts)
    grad.step(np.array([0.1, 0.0]), P, 0.0)
    assert grad.last_rebuilds == 0  # the gradient step builds no model
    gn = Solver(sp.nl_problem(), replace(opts, step_method=StepMethod.GAUSS_NEWTON))
    gn.step(np.array([0.1, 0.0]), P, 0.0)
    assert gn.last_rebuilds >= 1  # the first step has no model to reuse
    assert gn.last_rebuilds == int(gn._ist[L.I_GN_REBUILDS])
