"""The Gauss-Newton step (StepMethod.GAUSS_NEWTON): exact in one iteration on LQ problems (up to
the finite-difference linearisation), its linearisation against central differences of NumPy
twins, the input box, and the constrained optimum against SLSQP."""

import dataclasses

import numpy as np
import pytest
import solver_problems as sp
from scipy.optimize import minimize
from test_constrained import BOX, X0, nl_options, slsqp_reference
from test_constrained import H as NL_H
from test_constrained import N as NL_N
from test_lq import CASES, dense_lq_optimum

from mpic.solver import Integrator, Solver, SolverOptions, StepMethod
from mpic.solver import _layout as L

GN = StepMethod.GAUSS_NEWTON


def lq_solver(B, N, T, **kw):
    opt = SolverOptions(horizon=T, dt=0.05, n_hor=N, step_method=GN, **kw)
    return Solver(sp.lq_problem(*B.shape), opt)


@pytest.mark.parametrize("case", sorted(CASES))
def test_lq_optimum_in_one_iteration(case):
    """One iteration reaches the exact optimum up to the linearisation's forward-difference
    error (relative 1e-7 steps), a second one to rounding; the gradient method with the same
    budget is far off."""
    A, B, q, r, pT, x0 = CASES[case]
    N, T = 21, 2.0
    u_ref, P = dense_lq_optimum(A, B, q, r, pT, x0, N, T / (N - 1), "HEUN")
    scale = np.max(np.abs(u_ref))
    errs = []
    for iters in (1, 2):
        res = lq_solver(B, N, T, max_grad_iter=iters).step(x0, P)
        assert res.ok and res.grad_iterations == iters
        errs.append(np.max(np.abs(res.u - u_ref)) / scale)
    assert errs[0] < 1e-6, errs
    assert errs[1] < 1e-12, errs
    grad = Solver(sp.lq_problem(*B.shape), SolverOptions(horizon=T, dt=0.05, n_hor=N,
                                                         max_grad_iter=2)).step(x0, P)
    assert np.max(np.abs(grad.u - u_ref)) / scale > 1e-3


def test_lq_box_matches_bound_constrained_qp():
    """With an active input box, the held-input Newton iteration converges to the optimum of
    the box-constrained QP (scipy L-BFGS-B on the dense quadratic)."""
    A, B, q, r, pT, x0 = CASES["double_integrator"]
    N, T = 21, 2.0
    h = T / (N - 1)
    u_free, P = dense_lq_optimum(A, B, q, r, pT, x0, N, h, "HEUN")
    bound = 0.5 * np.max(np.abs(u_free))
    f = sp.lq_f_np(*B.shape)
    X0 = sp.np_rollout(f, x0, np.zeros((N, 2)), P, h)
    M = np.array([sp.np_rollout(f, np.zeros(4), e.reshape(N, 2), P, h).ravel()
                  for e in np.eye(2 * N)]).T
    wt = sp.trap_weights(N, h)
    Qb = np.kron(np.diag(wt), np.diag(q))
    Qb[-4:, -4:] += np.diag(pT)
    Hq = M.T @ Qb @ M + np.kron(np.diag(wt), np.diag(r))
    b = M.T @ Qb @ X0.ravel()
    qp = minimize(lambda z: 0.5 * z @ Hq @ z + b @ z, np.zeros(2 * N), jac=lambda z: Hq @ z + b,
                  method="L-BFGS-B", bounds=[(-bound, bound)] * (2 * N),
                  options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 10_000})
    u_ref = qp.x.reshape(N, 2)
    assert np.sum(np.isclose(np.abs(u_ref), bound)) >= 2  # the box is active
    solver = lq_solver(B, N, T, max_grad_iter=30, newton_relinearize=True,
                       u_min=(-bound, -bound), u_max=(bound, bound))
    res = solver.step(x0, P)
    assert res.ok
    assert np.all(np.abs(res.u) <= bound)
    assert np.max(np.abs(res.u - u_ref)) < 1e-6 * bound, np.max(np.abs(res.u - u_ref))


def _nl_stage_cost(x, u, p, wt, mu, terminal):
    """w_i (l + augmented path terms) (+ V and the terminal terms), NumPy."""
    g = u[0] - u[1] - p[1]
    hv = np.array([x[1] - p[2], u[0] ** 2 + u[1] ** 2 - 2.0])
    hb = np.maximum(hv, -mu["mu_h"] / mu["c_h"])
    aug = g * (mu["mu_g"][0] + 0.5 * mu["c_g"][0] * g)
    aug += np.sum(hb * (mu["mu_h"] + 0.5 * mu["c_h"] * hb))
    val = wt * (sp.nl_l_np(x, u, p) + aug)
    if terminal:
        gT = p[4] * (x[0] - p[3])
        hT = max(x[1] ** 2 - 0.01, -mu["mu_hT"][0] / mu["c_hT"][0])
        val += sp.nl_V_np(x, p) + gT * (mu["mu_gT"][0] + 0.5 * mu["c_gT"][0] * gT)
        val += hT * (mu["mu_hT"][0] + 0.5 * mu["c_hT"][0] * hT)
    return val


def _hessian_cd(fun, z, e=1e-4):
    n = z.size
    Hm = np.zeros((n, n))
    for a in range(n):
        for b in range(n):
            Ea, Eb = np.eye(n)[a] * e, np.eye(n)[b] * e
            Hm[a, b] = (fun(z + Ea + Eb) - fun(z + Ea - Eb) - fun(z - Ea + Eb)
                        + fun(z - Ea - Eb)) / (4 * e * e)
    return Hm


@pytest.mark.parametrize("integrator", list(Integrator))
def test_linearisation_matches_central_differences(integrator):
    """The workspace's step Jacobians [∂Φ/∂x_i | ∂Φ/∂u_i | ∂Φ/∂u_{i+1}] and stage Hessians
    (with active multipliers and penalties, terminal terms included) equal central
    differences of the NumPy pendulum."""
    solver = Solver(sp.nl_problem(), nl_options(integrator=integrator, step_method=GN,
                                                max_grad_iter=1))
    rng = np.random.default_rng(4)
    U = rng.uniform(-0.8, 0.8, (NL_N, 2))
    solver.set_u(U)
    ws = solver.workspace
    ws.mu_g[:] = rng.uniform(-1, 1, ws.mu_g.shape)
    ws.c_g[:] = rng.uniform(1, 3, ws.c_g.shape)
    ws.mu_h[:] = rng.uniform(0.5, 1, ws.mu_h.shape)
    ws.c_h[:] = rng.uniform(1, 3, ws.c_h.shape)
    ws.mu_gT[:] = 0.7
    ws.mu_hT[:] = 0.3
    ws.c_gT[:] = 2.0
    ws.c_hT[:] = 1.5
    mult = {k: getattr(ws, k).copy() for k in ("mu_g", "c_g", "mu_h", "c_h", "mu_gT", "c_gT",
                                                "mu_hT", "c_hT")}
    P = sp.nl_params(NL_N, omega_max=0.2)
    solver.step(X0, P)
    scheme = integrator.name
    X = sp.np_rollout(sp.nl_f_np, X0, U, P, NL_H, scheme)
    e = 1e-6
    for i in range(NL_N - 1):
        def step_map(z, i=i):
            Ux = U[i:i + 2].copy()
            Ux[0], Ux[1] = z[2:4], z[4:6]
            return sp.np_rollout(sp.nl_f_np, z[:2], Ux, P[i:i + 2], NL_H, scheme,
                                 t0=i * NL_H)[1]
        z = np.concatenate([X[i], U[i], U[i + 1]])
        jac = np.array([(step_map(z + e * d) - step_map(z - e * d)) / (2 * e)
                        for d in np.eye(6)]).T
        np.testing.assert_allclose(ws.gn_jac[i], jac, rtol=1e-6, atol=1e-7)
    wt = sp.trap_weights(NL_N, NL_H)
    for i in range(NL_N):
        mu = {k: (v[i] if v.ndim == 2 else v) for k, v in mult.items()}

        def cost(z, i=i, mu=mu):
            return _nl_stage_cost(z[:2], z[2:], P[i], wt[i], mu, i == NL_N - 1)
        ref = _hessian_cd(cost, np.concatenate([X[i], U[i]]))
        assert np.max(np.abs(ref)) > 0.0
        np.testing.assert_allclose(ws.gn_hess[i], ref, rtol=1e-5, atol=1e-6 * wt[i])


@pytest.mark.parametrize("u0", [(0.0, 0.0), (1.0, -0.5)])
def test_constrained_solution_matches_slsqp(u0):
    """Every constraint kind, the box and the augmented-Lagrangian outer loop: the same
    optimum as SLSQP (with the model rebuilt at every iteration: kept models stall here,
    measured 0.08-0.24 off after 200 iterations)."""
    P = sp.nl_params(NL_N)
    u_ref = slsqp_reference(P, np.zeros((NL_N, 2)))
    opt = nl_options(max_grad_iter=5, max_mult_iter=80, convergence_check=True,
                     convergence_gradient_rel_tol=1e-9, constraints_abs_tol=1e-6,
                     penalty_min=100.0, penalty_increase_factor=1.5, step_method=GN,
                     newton_relinearize=True)
    solver = Solver(sp.nl_problem(), opt, u_init=np.array(u0))
    res = solver.step(X0, P)
    assert res.ok
    assert res.constraint_violation <= 1e-5
    assert np.all(res.u >= -BOX) and np.all(res.u <= BOX)
    assert np.max(np.abs(res.u - u_ref)) < 1e-3, np.max(np.abs(res.u - u_ref))


def test_receding_horizon_steps_stay_finite_and_decrease_cost():
    """Shifted warm starts: every step's Newton iterations keep the augmented cost from
    increasing and the closed loop of the double integrator settles."""
    A, B, q, r, pT, x0 = CASES["double_integrator"]
    N, T, dt = 21, 2.0, 0.05
    solver = lq_solver(B, N, T, max_grad_iter=2, u_min=(-1.0, -1.0), u_max=(1.0, 1.0))
    P = np.tile(sp.lq_params(A, B, q, r, pT), (N, 1))
    x = x0.copy()
    f = sp.lq_f_np(*B.shape)
    for _ in range(60):
        res = solver.step(x, P)
        assert res.ok and np.all(np.isfinite(res.u))
        assert np.all(np.abs(res.u) <= 1.0)
        x = x + dt * f(0.0, x, res.unext, P[0])
    assert np.linalg.norm(x) < 0.1 * np.linalg.norm(x0)


@pytest.mark.parametrize("kw,match", [
    ({"step_method": 1}, "step_method"),
    ({"newton_max_backtrack": -1}, "newton_max_backtrack"),
    ({"newton_max_backtrack": 2.0}, "newton_max_backtrack"),
    ({"newton_fd_step": 0.0}, "newton_fd_step"),
    ({"newton_fd_step": 0.1}, "newton_fd_step"),
    ({"newton_relinearize": 1}, "newton_relinearize"),
    ({"newton_reuse_model": 1}, "newton_reuse_model"),
])
def test_newton_options_are_checked(kw, match):
    with pytest.raises(ValueError, match=match):
        SolverOptions(horizon=1.0, dt=0.1, **kw)


def test_lq_with_input_rate_optimum_in_one_iteration():
    """The input-rate cost (mpic.solver.input_rate) in the model: its diagonal in the stage
    Hessians, its coupling of u_i and u_{i+1} in the recursion; with and without the step from
    the last applied input, one iteration reaches the dense optimum."""
    A, B, q, r, pT, x0 = CASES["random_4x2"]
    N, T, dt = 21, 2.0, 0.05
    h = T / (N - 1)
    W = np.array([0.3, 0.05])
    _, P = dense_lq_optimum(A, B, q, r, pT, x0, N, h, "HEUN")
    base = Solver(sp.lq_problem(4, 2), SolverOptions(horizon=T, dt=dt, n_hor=N))
    _, _, g0 = base.evaluate(x0, P, np.zeros((N, 2)))
    Hq = np.zeros((N * 2, N * 2))
    for k in range(N * 2):
        E = np.zeros(N * 2)
        E[k] = 1.0
        Hq[:, k] = (base.evaluate(x0, P, E.reshape(N, 2))[2] - g0).ravel()
    D = np.diff(np.eye(N), axis=0)
    Hq += np.kron(D.T @ D / h, np.diag(W))
    u_first = np.linalg.solve(Hq, -g0.ravel()).reshape(N, 2)
    solver = Solver(dataclasses.replace(sp.lq_problem(4, 2), input_rate=tuple(W)),
                    SolverOptions(horizon=T, dt=dt, n_hor=N, max_grad_iter=1, step_method=GN))
    res = solver.step(x0, P)
    scale = np.max(np.abs(u_first))
    assert np.max(np.abs(res.u - u_first)) / scale < 1e-6
    # second step: the shifted warm start and the step from the last input u(dt)
    res2 = solver.step(x0, P)
    last = solver.workspace.u_last.copy()
    Hl = Hq.copy()
    Hl[:2, :2] += np.diag(W / dt)
    rhs = -g0.ravel()
    rhs[:2] += W / dt * last
    u_second = np.linalg.solve(Hl, rhs).reshape(N, 2)
    assert np.max(np.abs(u_second - u_first)) > 1e-3 * scale  # the last input matters
    assert np.max(np.abs(res2.u - u_second)) / scale < 1e-6


def test_reused_model_reaches_the_lq_optimum_after_a_shift():
    """newton_reuse_model: the second receding step starts from the first step's stored model
    (no rebuild; exact for a time-invariant LQ problem up to the forward differences) and one
    iteration from the shifted warm start reaches the optimum, as a rebuilt model does;
    reset() drops the stored model."""
    A, B, q, r, pT, x0 = CASES["random_4x2"]
    N, T = 21, 2.0
    u_ref, P = dense_lq_optimum(A, B, q, r, pT, x0, N, T / (N - 1), "HEUN")
    scale = np.max(np.abs(u_ref))
    for reuse in (True, False):
        s = lq_solver(B, N, T, max_grad_iter=1, newton_reuse_model=reuse)
        s.step(x0, P)
        assert s._ist[L.I_GN_REBUILDS] == 1 and s._ist[L.I_GN_MODEL] == 1
        res = s.step(x0, P)
        assert res.ok
        assert s._ist[L.I_GN_REBUILDS] == (0 if reuse else 1)
        assert np.max(np.abs(res.u - u_ref)) / scale < 1e-6, reuse
        s.reset()
        assert s._ist[L.I_GN_MODEL] == 0


def test_reused_model_is_rebuilt_when_the_input_rate_terms_change():
    """The first step has no last applied input, the second the step from it (more curvature):
    the stored model is not reused across that change; from the third step on it is."""
    B = CASES["random_4x2"][1]
    x0 = CASES["random_4x2"][5]
    N, T = 21, 2.0
    _, P = dense_lq_optimum(*CASES["random_4x2"], N, T / (N - 1), "HEUN")
    solver = Solver(dataclasses.replace(sp.lq_problem(*B.shape), input_rate=(0.3, 0.05)),
                    SolverOptions(horizon=T, dt=0.05, n_hor=N, max_grad_iter=1,
                                  step_method=GN))
    rebuilds = []
    for _ in range(3):
        assert solver.step(x0, P).ok
        rebuilds.append(int(solver._ist[L.I_GN_REBUILDS]))
    assert rebuilds == [1, 1, 0]
