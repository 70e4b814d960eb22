"""The derivative checker on the test problems, and that it catches a wrong product."""

import numba as nb
import numpy as np
import pytest
import solver_problems as sp

from mpic.solver import Problem, check_derivatives


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nl_problem_passes_checker(seed):
    rng = np.random.default_rng(seed)
    pb = sp.nl_problem()
    rep = check_derivatives(pb, rng.standard_normal(2), rng.standard_normal(2),
                            sp.nl_params(1)[0], t=0.3, seed=seed)
    expected = {"dfdx_vec", "dfdu_vec", "dldx", "dldu", "dVdx", "dgdx_vec", "dgdu_vec",
                "dhdx_vec", "dhdu_vec", "dgTdx_vec", "dhTdx_vec"}
    assert set(rep.errors) == expected
    assert rep.ok(1e-7), str(rep)


@pytest.mark.parametrize("nx,nu", [(2, 1), (4, 2)])
def test_lq_problem_passes_checker(nx, nu):
    rng = np.random.default_rng(nx)
    row = sp.lq_params(rng.standard_normal((nx, nx)), rng.standard_normal((nx, nu)),
                       rng.uniform(0.1, 2, nx), rng.uniform(0.1, 2, nu), rng.uniform(0.1, 2, nx))
    rep = check_derivatives(sp.lq_problem(nx, nu), rng.standard_normal(nx),
                            rng.standard_normal(nu), row)
    assert set(rep.errors) == {"dfdx_vec", "dfdu_vec", "dldx", "dldu", "dVdx"}
    assert rep.ok(1e-7), str(rep)


@nb.njit(cache=True)
def wrong_dhdu_vec(out, t, x, u, p, c, ci, w, vec):
    out[0] = 2.0 * u[0] * vec[1]
    out[1] = 2.1 * u[1] * vec[1]  # wrong factor


def test_checker_reports_a_wrong_product():
    pb = sp.nl_problem()
    bad = Problem(**{**{k: getattr(pb, k) for k in pb.__dataclass_fields__},
                     "dhdu_vec": wrong_dhdu_vec})
    rep = check_derivatives(bad, np.array([0.3, 0.2]), np.array([0.5, -0.7]),
                            sp.nl_params(1)[0])
    assert rep.errors["dhdu_vec"] > 1e-2
    assert max(v for k, v in rep.errors.items() if k != "dhdu_vec") < 1e-7
    assert not rep.ok(1e-6)
    assert "dhdu_vec" in str(rep)


def test_checker_validates_input():
    pb = sp.nl_problem()
    with pytest.raises(ValueError, match="x: expected shape"):
        check_derivatives(pb, np.zeros(3), np.zeros(2), np.zeros(5))
    with pytest.raises(ValueError, match="p: expected no NaN"):
        check_derivatives(pb, np.zeros(2), np.zeros(2), np.full(5, np.nan))


def test_checker_input_errors_name_the_value_and_what_was_expected():
    pb = sp.nl_problem()
    x, u, p = np.zeros(2), np.zeros(2), np.zeros(5)
    with pytest.raises(ValueError, match=r"^u: expected finite values, got array\(\[nan"):
        check_derivatives(pb, x, np.array([np.nan, 0.0]), p)
    with pytest.raises(ValueError, match=r"^p: expected shape \(5,\) \(\+-inf: no bound\), "
                                         r"got \(4,\)$"):
        check_derivatives(pb, x, u, np.zeros(4))
    with pytest.raises(ValueError, match=r"^n_directions: expected an int >= 1, got 0$"):
        check_derivatives(pb, x, u, p, n_directions=0)
    with pytest.raises(ValueError, match=r"^n_directions: expected an int >= 1, got 2.0$"):
        check_derivatives(pb, x, u, p, n_directions=2.0)
    with pytest.raises(ValueError, match=r"^step: expected a finite value > 0 .*, got -1e-06$"):
        check_derivatives(pb, x, u, p, step=-1e-6)
    with pytest.raises(ValueError, match=r"^t: expected a finite value \[s\], got nan$"):
        check_derivatives(pb, x, u, p, t=float("nan"))
