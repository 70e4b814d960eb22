"""Receding-horizon use with the paper's budget (4 gradient, 1 multiplier iteration)."""

import numpy as np
import pytest
import solver_problems as sp

from mpic.solver import LineSearchType, Solver, SolverOptions
from mpic.solver import _layout as L

N, T, DT = 30, 1.5, 0.05


def plant_step(x, u, dt, substeps=20):
    """The true system, RK4 with a zero-order-hold input."""
    h = dt / substeps
    p = np.zeros(5)
    for _ in range(substeps):
        k1 = sp.nl_f_np(0, x, u, p)
        k2 = sp.nl_f_np(0, x + 0.5 * h * k1, u, p)
        k3 = sp.nl_f_np(0, x + 0.5 * h * k2, u, p)
        k4 = sp.nl_f_np(0, x + h * k3, u, p)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def options(**kw):
    base = dict(horizon=T, dt=DT, n_hor=N, max_grad_iter=4, max_mult_iter=1,
                u_min=(-1.2, -1.2), u_max=(1.2, 1.2), line_search_max=10.0)
    base.update(kw)
    return SolverOptions(**base)


def test_closed_loop_reaches_setpoint_and_warm_start_beats_cold():
    P = sp.nl_params(N, theta_ref=1.0, omega_max=0.6, gate_T=0.0)
    warm = Solver(sp.nl_problem(), options())
    cold = Solver(sp.nl_problem(), options())
    ref = Solver(sp.nl_problem(), options(max_grad_iter=400, convergence_check=True,
                                          convergence_gradient_rel_tol=1e-10))
    x = np.array([0.0, 0.0])
    gap_warm, gap_cold, omegas = [], [], []
    for k in range(100):
        snapshot, ist = warm._ws.copy(), warm._ist.copy()
        res = warm.step(x, P)
        assert res.ok
        if k % 5 == 4:
            # cold start: the same state, multipliers and penalties, but u from the initial
            # guess and no previous iterate; reference: the same, run to convergence
            for other in (cold, ref):
                other._ws[:] = snapshot
                other._ist[:] = ist
                other.workspace.u[:] = 0.0
                other.workspace.u_prev[:] = 0.0
                other.workspace.d_prev[:] = 0.0
                other._ist[L.I_HAS_PREV] = 0
            j_cold = cold.step(x, P).cost_augmented
            j_ref = ref.step(x, P).cost_augmented
            gap_warm.append(res.cost_augmented - j_ref)
            gap_cold.append(j_cold - j_ref)
        x = plant_step(x, res.unext, DT)
        omegas.append(x[1])
    assert abs(x[0] - 1.0) < 0.02, x
    assert abs(x[1]) < 0.02, x
    # the velocity bound (ω <= 0.6) acts, softly with a single multiplier iteration per step
    assert 0.5 < max(omegas) < 0.6 * 1.25
    gap_warm, gap_cold = np.array(gap_warm), np.array(gap_cold)
    assert np.all(gap_cold > -1e-9) and np.all(gap_warm > -1e-9)
    assert np.mean(gap_warm) < 0.2 * np.mean(gap_cold), (gap_warm, gap_cold)
    assert np.mean(gap_warm < gap_cold) >= 0.9


def test_shift_kernel_matches_numpy_interpolation():
    """Every shifted array (inputs, previous iterate and gradient, path μ, c and previous
    values) is interpolated at t_i + Δt in the one sweep; inequality columns beyond the active
    count stay as they were."""
    solver = Solver(sp.nl_problem(), options())
    pb = solver.problem
    h = T / (N - 1)
    rng = np.random.default_rng(3)
    widths = [pb.nu] * 3 + [pb.ng] * 3 + [pb.nh] * 3
    arrays = [rng.standard_normal((N, m)) for m in widths]
    arrays[0][:, 0] = np.linspace(-1, 1, N) ** 2
    nha = max(pb.nh - 1, 0)
    tq = np.arange(N) * h + DT
    shifted = [A.copy() for A in arrays]
    solver._kern._shift_grid(DT / h, *shifted, nha)
    for k, (A, B) in enumerate(zip(arrays, shifted, strict=True)):
        m = nha if k >= 6 else A.shape[1]
        expected = np.stack([np.interp(tq, np.arange(N) * h, A[:, j]) for j in range(m)],
                            axis=1).reshape(N, m)
        np.testing.assert_allclose(B[:, :m], expected, atol=1e-14)
        assert np.all(B[-1, :m] == A[-1, :m])
        assert np.array_equal(B[:, m:], A[:, m:])
    assert pb.nu > 0 and pb.nh > 1  # the test covers inputs and (partly active) inequalities


def test_adaptive_line_search_on_nonlinear_problem():
    """Trial rollouts use their own scratch row (the pendulum's h and V read it)."""
    P = sp.nl_params(N, gate_T=0.0)
    x0 = np.array([0.2, 0.0])
    costs = {}
    for ls in (LineSearchType.EXPLICIT2, LineSearchType.ADAPTIVE):
        solver = Solver(sp.nl_problem(), options(max_grad_iter=300, line_search_type=ls,
                                                 line_search_max=10.0))
        res = solver.step(x0, P)
        assert res.ok
        costs[ls] = res.cost_augmented
        j0 = solver.evaluate(x0, P, np.zeros((N, 2)), gradient=False)[1]
        assert res.cost_augmented < j0
    assert costs[LineSearchType.ADAPTIVE] == pytest.approx(costs[LineSearchType.EXPLICIT2],
                                                           rel=1e-3)
