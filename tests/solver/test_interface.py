"""Options, validation, status reporting, line-search variants and the kernel signature."""

import inspect

import numba as nb
import numpy as np
import pytest
import solver_problems as sp

from mpic.solver import (
    FUNCTION_NAMES,
    Integrator,
    LineSearchType,
    Problem,
    Solver,
    SolverOptions,
    Status,
)
from mpic.solver import problem as problem_mod

N = 21


X0 = np.array([1.0, -0.5, 0.3, 0.0])


def lq_setup(**kw):
    """Planar double integrator (nx = 4, nu = 2)."""
    A = np.kron(np.eye(2), [[0.0, 1.0], [0.0, 0.0]])
    B = np.kron(np.eye(2), [[0.0], [1.0]])
    P = np.tile(sp.lq_params(A, B, [1.0, 0.1, 1.0, 0.1], [0.1, 0.1], [2.0, 1.0, 2.0, 1.0]),
                (N, 1))
    opt = SolverOptions(horizon=2.0, dt=0.05, n_hor=N, **kw)
    return Solver(sp.lq_problem(4, 2), opt), P


def test_grampc_defaults():
    o = SolverOptions(horizon=0.3, dt=0.01)
    assert (o.n_hor, o.max_grad_iter, o.max_mult_iter) == (30, 2, 1)
    assert o.shift_control and not o.convergence_check
    assert o.integrator is Integrator.HEUN and o.line_search_type is LineSearchType.EXPLICIT2
    assert (o.line_search_max, o.line_search_min, o.line_search_init) == (0.75, 1e-10, 1e-4)
    assert (o.line_search_adapt_abs_tol, o.line_search_adapt_factor) == (1e-6, 1.5)
    assert (o.line_search_interval_tol, o.line_search_interval_factor) == (0.1, 0.85)
    assert (o.constraints_abs_tol, o.penalty_min, o.penalty_max) == (1e-4, 1.0, 1e6)
    assert (o.penalty_increase_factor, o.penalty_decrease_factor,
            o.penalty_increase_threshold) == (1.05, 0.95, 1.0)
    assert (o.multiplier_max, o.multiplier_damping_factor) == (1e6, 0.0)
    assert o.aug_lag_update_gradient_rel_tol == 1e-2
    assert o.convergence_gradient_rel_tol == 1e-6
    assert o.grid_step == pytest.approx(0.3 / 29)


@pytest.mark.parametrize("kw,match", [
    ({"n_hor": 1}, "n_hor"),
    ({"horizon": 0.0}, "horizon"),
    ({"horizon": -1.0}, "horizon"),
    ({"dt": -0.01}, "dt"),
    ({"u_min": (1.0,), "u_max": (0.0,)}, "u_min"),
    ({"constraints_abs_tol": -1e-4}, "constraints_abs_tol"),
    ({"convergence_gradient_rel_tol": -1.0}, "convergence_gradient_rel_tol"),
    ({"line_search_min": 1.0}, "line_search"),
    ({"max_grad_iter": 0}, "max_grad_iter"),
    ({"integrator": "heun"}, "integrator"),
    ({"penalty_min": 0.0}, "penalty_min"),
    ({"multiplier_damping_factor": 1.0}, "multiplier_damping_factor"),
])
def test_inconsistent_options_raise(kw, match):
    base = {"horizon": 0.3, "dt": 0.01}
    base.update(kw)
    with pytest.raises(ValueError, match=match):
        SolverOptions(**base)


def test_bad_problem_and_bounds_raise():
    with pytest.raises(ValueError, match="nx"):
        Problem(nx=0, nu=1, f=sp.lq_f, dfdx_vec=sp.lq_dfdx_vec, dfdu_vec=sp.lq_dfdu_vec,
                l=sp.lq_l, dldx=sp.lq_dldx, dldu=sp.lq_dldu)
    with pytest.raises(ValueError, match="dldu: expected a numba.njit dispatcher"):
        Problem(nx=1, nu=1, f=sp.lq_f, dfdx_vec=sp.lq_dfdx_vec, dfdu_vec=sp.lq_dfdu_vec,
                l=sp.lq_l, dldx=sp.lq_dldx, dldu=lambda out, t, x, u, p, c, ci, w: None)
    with pytest.raises(ValueError, match=r"^options.u_min: expected shape \(2,\) \(one per input, "
                                         r"nu = 2\), got \(1,\)$"):
        Solver(sp.lq_problem(4, 2), SolverOptions(horizon=1.0, dt=0.1, u_min=(0,),
                                                  u_max=(1,)))
    with pytest.raises(ValueError, match=r"^options.input_scale: expected shape \(2,\) "):
        Solver(sp.lq_problem(4, 2), SolverOptions(horizon=1.0, dt=0.1, input_scale=(1.0,)))


def test_bad_step_input_raises():
    solver, P = lq_setup()
    with pytest.raises(ValueError, match=r"x_k: expected shape \(4,\)"):
        solver.step(np.zeros(3), P)
    with pytest.raises(ValueError, match="x_k: expected finite"):
        solver.step(np.array([np.nan, 0.0, 0.0, 0.0]), P)
    with pytest.raises(ValueError, match="params: expected shape"):
        solver.step(np.zeros(4), P[:-1])
    with pytest.raises(ValueError, match="params: expected shape"):
        solver.step(np.zeros(4), None)
    with pytest.raises(ValueError, match="u_grid: expected shape"):
        solver.set_u(np.zeros((N, 3)))


def test_bad_evaluate_input_raises_naming_the_value():
    solver, P = lq_setup()
    with pytest.raises(ValueError, match=r"^x_k: expected shape \(4,\), got \(3,\)$"):
        solver.evaluate(np.zeros(3), P)
    with pytest.raises(ValueError, match=r"^x_k: expected finite values, got array\(\[nan"):
        solver.evaluate(np.array([np.nan, 0.0, 0.0, 0.0]), P)
    with pytest.raises(ValueError, match=r"^params: expected shape \(21, \d+\), got None$"):
        solver.evaluate(X0, None)
    with pytest.raises(ValueError, match=r"^params: expected shape \(21, \d+\), got \(20, "):
        solver.evaluate(X0, P[:-1])
    P_nan = P.copy()
    P_nan[3, 0] = np.nan
    with pytest.raises(ValueError, match=r"^params: expected no NaN \(\+-inf allowed\)"):
        solver.evaluate(X0, P_nan)
    with pytest.raises(ValueError, match=r"^u: expected shape \(21, 2\), got \(21, 3\)$"):
        solver.evaluate(X0, P, np.zeros((N, 3)))
    with pytest.raises(ValueError, match=r"^u: expected finite values, got "):
        solver.evaluate(X0, P, np.full((N, 2), np.inf))


def test_nan_inside_solve_is_reported_not_returned():
    solver, P = lq_setup()
    P_bad = P.copy()
    P_bad[5, 0] = np.nan  # NaN in A at grid point 5 poisons the rollout
    res = solver.step(X0, P_bad)
    assert Status.NONFINITE in res.status
    assert not res.ok
    assert np.all(np.isnan(res.unext)) and np.all(np.isnan(res.u))
    # the workspace was cold-started: the next good step is finite again
    res = solver.step(X0, P)
    assert res.ok and np.all(np.isfinite(res.u))


@pytest.mark.parametrize("ls", list(LineSearchType))
def test_every_line_search_converges(ls):
    x0 = X0.copy()
    ref, P = lq_setup(max_grad_iter=3000, line_search_max=10.0)
    j_opt = ref.step(x0, P).cost
    solver, P = lq_setup(line_search_type=ls, max_grad_iter=1, shift_control=False)
    j_init = solver.evaluate(x0, P, np.zeros((N, 2)), gradient=False)[0]
    solver.reset()
    costs = [solver.step(x0, P).cost for _ in range(150)]
    assert j_opt < j_init
    assert costs[-1] - j_opt < 1e-3 * (j_init - j_opt), (ls, costs[-1], j_opt, j_init)


def test_input_box_is_respected_and_status_flags():
    solver, P = lq_setup(u_min=(-0.2, -0.2), u_max=(0.2, 0.2), max_grad_iter=20)
    res = solver.step(X0, P)
    assert np.all(np.abs(res.u) <= 0.2 + 1e-15)
    assert np.any(np.abs(res.u) == 0.2)
    assert res.grad_iterations == 20 and res.mult_iterations == 1
    assert res.solve_time_s > 0
    assert isinstance(res.status, Status)
    assert res.xnext.shape == (4,) and res.u.shape == (N, 2)


def test_convergence_check_stops_early():
    solver, P = lq_setup(max_grad_iter=5000, convergence_check=True, line_search_max=10.0)
    res = solver.step(X0, P)
    assert res.grad_iterations < 5000
    assert Status.GRADIENT_CONVERGED in res.status


def test_xnext_interpolates_predicted_trajectory():
    solver, P = lq_setup(max_grad_iter=3)
    res = solver.step(X0, P)
    h = 2.0 / (N - 1)
    expected = [np.interp(0.05, np.arange(N) * h, res.x[:, j]) for j in range(4)]
    np.testing.assert_allclose(res.xnext, expected, rtol=1e-12)


def test_kernel_signatures_are_pinned():
    expected = {
        "f": ["out", "t", "x", "u", "p", "c", "ci", "w"],
        "dfdx_vec": ["out", "t", "x", "u", "p", "c", "ci", "w", "vec"],
        "l": ["t", "x", "u", "p", "c", "ci", "w"],
        "V": ["t", "x", "p", "c", "ci", "w"],
        "dVdx": ["out", "t", "x", "p", "c", "ci", "w"],
        "gT": ["out", "t", "x", "p", "c", "ci", "w"],
        "dhTdx_vec": ["out", "t", "x", "p", "c", "ci", "w", "vec"],
    }
    pb = sp.nl_problem()
    for name, args in expected.items():
        assert list(inspect.signature(getattr(pb, name).py_func).parameters) == args
    assert len(FUNCTION_NAMES) == 18
    for default in (problem_mod.zero_path, problem_mod.zero_terminal_vec):
        assert isinstance(default, nb.core.registry.CPUDispatcher)


@pytest.mark.parametrize("kw, message", [
    ({"n_hor": 1}, r"^n_hor: expected an int >= 2, got 1$"),
    ({"max_mult_iter": 2.0}, r"^max_mult_iter: expected an int >= 1, got 2.0$"),
    ({"convergence_check": 1}, r"^convergence_check: expected a bool, got 1$"),
    ({"penalty_max": True}, r"^penalty_max: expected a number, got True$"),
    ({"dt": 0.5}, r"^dt: expected a finite value in \[0, 0.3\] s \(at most the horizon\), "
                  r"got 0.5$"),
    ({"horizon": float("inf")},
     r"^horizon: expected a finite value > 0 s \(the horizon T\), got inf$"),
    # a scalar is not a box of one value per input (finite_array once made it a 1-tuple)
    ({"u_min": -1.0}, r"^u_min: expected a non-empty sequence of numbers or None, got -1.0$"),
    ({"input_scale": 2.0},
     r"^input_scale: expected a non-empty sequence of numbers or None, got 2.0$"),
    ({"line_search_interval_tol": 0.5},
     r"^line_search_interval_tol: expected a finite value in \[0, 0.5\), got 0.5$"),
    ({"u_max": (1.0, float("nan"))}, r"^u_max: expected no NaN \(\+-inf allowed\)"),
    ({"u_max": ()}, r"^u_max: expected a non-empty sequence of numbers or None, got \(\)$"),
    ({"input_scale": (1.0, float("inf"))}, r"^input_scale: expected finite values \(one per "),
])
def test_option_errors_name_the_value_and_the_expected_range(kw, message):
    with pytest.raises(ValueError, match=message):
        SolverOptions(**{"horizon": 0.3, "dt": 0.01, **kw})
