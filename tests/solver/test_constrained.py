"""Nonlinear constrained problem: exact discrete gradient of the augmented cost for every
integrator, and the converged solution against SLSQP on the same discretisation."""

import numpy as np
import pytest
import solver_problems as sp
from scipy.optimize import minimize

from mpic.solver import Integrator, Solver, SolverOptions, Status

N, T = 21, 2.0
H = T / (N - 1)
X0 = np.array([0.0, 0.0])
BOX = 1.2


def nl_options(**kw):
    base = dict(horizon=T, dt=0.05, n_hor=N, u_min=(-BOX, -BOX), u_max=(BOX, BOX))
    base.update(kw)
    return SolverOptions(**base)


@pytest.mark.parametrize("integrator", list(Integrator))
def test_augmented_gradient_is_exact_with_active_multipliers(integrator):
    solver = Solver(sp.nl_problem(), nl_options(integrator=integrator))
    rng = np.random.default_rng(1)
    ws = solver.workspace
    ws.mu_g[:] = rng.uniform(-1, 1, ws.mu_g.shape)
    ws.c_g[:] = rng.uniform(1, 3, ws.c_g.shape)
    ws.mu_h[:] = rng.uniform(0, 1, ws.mu_h.shape)
    ws.c_h[:] = rng.uniform(1, 3, ws.c_h.shape)
    ws.mu_gT[:] = 0.7
    ws.mu_hT[:] = 0.3
    P = sp.nl_params(N, omega_max=0.2)
    U = rng.uniform(-1, 1, (N, 2))
    J, Ja, grad = solver.evaluate(X0, P, U)
    Jnp, X = sp.nl_cost_np(X0, U, P, H, integrator.name)
    assert pytest.approx(Jnp, rel=1e-12) == J
    np.testing.assert_allclose(ws.x, X, rtol=1e-12, atol=1e-13)
    assert Ja != pytest.approx(J)
    fd = sp.fd_gradient(solver, X0, P, U, which=1)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-7)


def slsqp_reference(P, U0):
    def cost(z):
        return sp.nl_cost_np(X0, z.reshape(N, 2), P, H)[0]

    def cons(z):
        U = z.reshape(N, 2)
        X = sp.np_rollout(sp.nl_f_np, X0, U, P, H)
        return sp.nl_constraints_np(X, U, P)

    constraints = [
        {"type": "eq", "fun": lambda z: np.concatenate([cons(z)[0], cons(z)[2]])},
        {"type": "ineq", "fun": lambda z: -np.concatenate([cons(z)[1].ravel(), cons(z)[3]])},
    ]
    res = minimize(cost, U0.ravel(), method="SLSQP", bounds=[(-BOX, BOX)] * (2 * N),
                   constraints=constraints, options={"maxiter": 500, "ftol": 1e-14})
    assert res.success, res.message
    return res.x.reshape(N, 2)


@pytest.fixture(scope="module")
def reference():
    P = sp.nl_params(N)
    return P, slsqp_reference(P, np.zeros((N, 2)))


@pytest.mark.parametrize("u0", [(0.0, 0.0), (1.0, 0.5), (-1.0, 1.0)])
def test_constrained_solution_matches_slsqp(reference, u0):
    P, u_ref = reference
    # GRAMPC's defaults (line_search_max 0.75, penalty_min 1) assume a scaled problem and
    # converge slowly here; larger steps and penalties make the outer loop converge in ~40.
    opt = nl_options(max_grad_iter=300, max_mult_iter=80, convergence_check=True,
                     convergence_gradient_rel_tol=1e-9, constraints_abs_tol=1e-6,
                     line_search_max=50.0, penalty_min=100.0, penalty_increase_factor=1.5)
    solver = Solver(sp.nl_problem(), opt, u_init=np.array(u0))
    res = solver.step(X0, P)
    assert res.ok
    assert Status.CONSTRAINTS_CONVERGED in res.status
    assert res.constraint_violation <= 1e-6
    assert np.all(res.u >= -BOX) and np.all(res.u <= BOX)
    g, h, gT, hT = sp.nl_constraints_np(res.x, res.u, P)
    assert np.max(np.abs(g)) <= 1e-6 and np.max(h) <= 1e-6
    assert abs(gT[0]) <= 1e-6 and hT[0] <= 1e-6
    assert np.max(np.abs(res.u - u_ref)) < 1e-3, np.max(np.abs(res.u - u_ref))
    # the reference has active constraints: the problem is not trivially unconstrained
    X = sp.np_rollout(sp.nl_f_np, X0, u_ref, P, H)
    assert np.max(X[:, 1]) > P[0, 2] - 1e-6
