"""The solver's input-rate cost: its gradient against finite differences, the exact optimum of
an LQ problem with it, the step from the last applied input, zero weights change nothing, and
bad weights are named."""

import dataclasses

import numpy as np
import pytest
import solver_problems as sp
from test_lq import CASES, dense_lq_optimum

from mpic.solver import Integrator, Solver, SolverOptions, Status
from mpic.solver import input_rate as rate


def _excess(r, a):
    return np.sign(r) * np.maximum(np.abs(r) - a, 0.0)


@pytest.mark.parametrize("free", [0.0, 60.0], ids=["whole-rate", "free-band"])
@pytest.mark.parametrize("has_last", [False, True])
def test_gradient_is_the_derivative_of_the_cost(has_last, free):
    rng = np.random.default_rng(1)
    N, nu, h, dt = 9, 3, 0.0103, 0.01
    U = rng.normal(size=(N, nu))
    W = rng.uniform(0.1, 2.0, size=nu)
    a = np.full(nu, free)
    last = rng.normal(size=nu)
    g = rate.gradient(U, W, last, h, dt, has_last, a)
    fd = np.zeros_like(U)
    for i in range(N):
        for j in range(nu):
            E = np.zeros_like(U)
            E[i, j] = 1e-6
            fd[i, j] = (rate.value(U + E, W, last, h, dt, has_last, a)
                        - rate.value(U - E, W, last, h, dt, has_last, a)) / 2e-6
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6)
    # the integral over [-dt, T] of the squared rate's excess over the free band, exactly
    r = np.diff(U, axis=0) / h  # the piecewise-linear input's rate per interval
    R = 0.5 * np.sum(W * np.sum(_excess(r, a) ** 2, axis=0) * h)
    if has_last:
        R += 0.5 * np.sum(W * _excess((U[0] - last) / dt, a) ** 2) * dt
    assert rate.value(U, W, last, h, dt, has_last, a) == pytest.approx(R, rel=1e-12)
    if free > 0:  # some rates inside the band, some beyond: both cases exercised
        assert 0 < np.sum(np.abs(r) > free) < r.size


def _rate_hessian(W, N, h):
    """The rate cost's Hessian in vec(U) (row-major: grid point, then input), no last input."""
    D = np.diff(np.eye(N), axis=0)  # (N-1, N)
    return np.kron(D.T @ D / h, np.diag(W))


def test_lq_with_input_rate_matches_the_dense_optimum():
    A, B, q, r, pT, x0 = CASES["random_4x2"]
    N, T = 21, 2.0
    h = T / (N - 1)
    W = np.array([0.3, 0.05])
    # the dense optimum of the LQ cost plus the rate cost (first step: no last input)
    u0, P = dense_lq_optimum(A, B, q, r, pT, x0, N, h, "HEUN")
    opt = SolverOptions(horizon=T, dt=0.05, n_hor=N, max_grad_iter=6000, convergence_check=True,
                        convergence_gradient_rel_tol=1e-13, integrator=Integrator.HEUN)
    base = Solver(sp.lq_problem(4, 2), opt)
    _, _, g0 = base.evaluate(x0, P, np.zeros((N, 2)))
    H = np.zeros((N * 2, N * 2))
    for k in range(N * 2):  # the LQ Hessian column by column from the exact gradient
        E = np.zeros(N * 2)
        E[k] = 1.0
        H[:, k] = (base.evaluate(x0, P, E.reshape(N, 2))[2] - g0).ravel()
    H += _rate_hessian(W, N, h)
    u_ref = np.linalg.solve(H, -g0.ravel()).reshape(N, 2)
    assert np.max(np.abs(u_ref - u0)) > 1e-2 * np.max(np.abs(u0))  # the rate term matters
    solver = Solver(dataclasses.replace(sp.lq_problem(4, 2), input_rate=tuple(W)), opt)
    res = solver.step(x0, P)
    assert res.ok and Status.GRADIENT_CONVERGED in res.status
    rel = np.max(np.abs(res.u - u_ref)) / np.max(np.abs(u_ref))
    assert rel < 1e-4, rel
    # the cost includes the rate term
    J_lq = base.evaluate(x0, P, res.u, gradient=False)[0]
    assert res.cost == pytest.approx(J_lq + rate.value(res.u, W, np.zeros(2), h, 0.05, False),
                                     rel=1e-10)


def test_solver_gradient_with_the_step_from_the_last_input_is_exact():
    A, B, q, r, pT, x0 = CASES["random_4x2"]
    N, T, dt = 11, 1.0, 0.05
    P = np.tile(sp.lq_params(A, B, q, r, pT), (N, 1))
    W = np.array([0.7, 0.2])
    solver = Solver(dataclasses.replace(sp.lq_problem(4, 2), input_rate=tuple(W)),
                    SolverOptions(horizon=T, dt=dt, n_hor=N, max_grad_iter=2))
    first = solver.step(x0, P)
    solver.step(x0, P)
    # the second step's last input: the first plan's u at dt (shift_control; dt = Δτ / 2)
    last = solver.workspace.u_last.copy()
    np.testing.assert_allclose(last, 0.5 * (first.u[0] + first.u[1]), rtol=1e-12)
    U = np.random.default_rng(0).standard_normal((N, 2))
    J, Ja, grad = solver.evaluate(x0, P, U)
    fd = sp.fd_gradient(solver, x0, P, U)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-8)
    base = Solver(sp.lq_problem(4, 2), SolverOptions(horizon=T, dt=dt, n_hor=N))
    J0 = base.evaluate(x0, P, U, gradient=False)[0]
    assert pytest.approx(J0 + rate.value(U, W, last, T / (N - 1), dt, True), rel=1e-12) == J


def test_a_given_last_input_replaces_the_solvers_own_once():
    A, B, q, r, pT, x0 = CASES["random_4x2"]
    N, T, dt = 11, 1.0, 0.05
    P = np.tile(sp.lq_params(A, B, q, r, pT), (N, 1))
    W = (50.0, 50.0)
    solver = Solver(dataclasses.replace(sp.lq_problem(4, 2), input_rate=W),
                    SolverOptions(horizon=T, dt=dt, n_hor=N, max_grad_iter=30))
    solver.set_last_input([3.0, -3.0])  # a strong rate weight pulls u_0 towards it
    u0 = solver.step(x0, P).unext
    assert u0[0] > 0.5 and u0[1] < -0.5
    assert solver.workspace.u_last.tolist() == [3.0, -3.0]
    u = solver.workspace.u.copy()
    solver.step(x0, P)  # used once: then the solver's own last command, u at dt = Δτ / 2
    np.testing.assert_allclose(solver.workspace.u_last, 0.5 * (u[0] + u[1]), rtol=1e-12)
    with pytest.raises(ValueError, match="u_last: expected finite values, got"):
        solver.set_last_input([1.0, np.nan])
    with pytest.raises(ValueError, match=r"u_last: expected shape \(2,\), got \(3,\)"):
        solver.set_last_input([1.0, 2.0, 3.0])


def test_zero_weights_change_nothing():
    A, B, q, r, pT, x0 = CASES["random_4x2"]
    N = 11
    P = np.tile(sp.lq_params(A, B, q, r, pT), (N, 1))
    opt = SolverOptions(horizon=1.0, dt=0.05, n_hor=N, max_grad_iter=4)
    a = Solver(sp.lq_problem(4, 2), opt)
    b = Solver(dataclasses.replace(sp.lq_problem(4, 2), input_rate=(0.0, 0.0)), opt)
    for _ in range(3):
        ra, rb = a.step(x0, P), b.step(x0, P)
        assert np.array_equal(ra.u, rb.u) and ra.cost == rb.cost


@pytest.mark.parametrize("value", [(1.0,), (1.0, -1.0), (1.0, np.inf), "ab", 3.0])
def test_bad_rate_weights_are_named(value):
    with pytest.raises(ValueError, match="input_rate: expected None or 2 finite values"):
        dataclasses.replace(sp.lq_problem(4, 2), input_rate=value)
    with pytest.raises(ValueError, match="input_rate_free: expected None or 2 finite values"):
        dataclasses.replace(sp.lq_problem(4, 2), input_rate_free=value)
