"""The compiled-step cache: what its key covers and that no stale inner cache is loaded."""

import os
import subprocess
import sys
from pathlib import Path

import numba as nb
import numpy as np
import pytest

from mpic.solver import Integrator, Problem, Solver, SolverOptions
from mpic.solver._build import build_key, is_cached

N = 11
DT = 0.02


def _scalar_problem(f, dfdx_vec) -> Problem:
    """ẋ = f(x) + u with l = ½(x² + u²), nx = nu = 1: only f and its product vary."""

    @nb.njit
    def dfdu_vec(out, t, x, u, p, c, ci, w, vec):
        out[0] = vec[0]

    @nb.njit
    def l(t, x, u, p, c, ci, w):
        return 0.5 * (x[0] * x[0] + u[0] * u[0])

    @nb.njit
    def dldx(out, t, x, u, p, c, ci, w):
        out[0] = x[0]

    @nb.njit
    def dldu(out, t, x, u, p, c, ci, w):
        out[0] = u[0]

    return Problem(nx=1, nu=1, f=f, dfdx_vec=dfdx_vec, dfdu_vec=dfdu_vec, l=l, dldx=dldx,
                   dldu=dldu, name="scalar")


def linear_problem(a: float) -> Problem:
    """ẋ = a x + u, with ``a`` a closure constant (frozen into the compiled code)."""

    @nb.njit
    def f(out, t, x, u, p, c, ci, w):
        out[0] = a * x[0] + u[0]

    @nb.njit
    def dfdx_vec(out, t, x, u, p, c, ci, w, vec):
        out[0] = a * vec[0]

    return _scalar_problem(f, dfdx_vec)


def _heun_free_response(a: float, h: float, n: int) -> np.ndarray:
    """x_i of Heun's scheme for ẋ = a x, x_0 = 1, u = 0."""
    return (1.0 + a * h + 0.5 * (a * h) ** 2) ** np.arange(n)


def test_closure_constants_give_distinct_compiled_steps():
    problems = {a: linear_problem(a) for a in (-1.0, 5.0)}
    opt = SolverOptions(horizon=DT * (N - 1), dt=DT, n_hor=N, integrator=Integrator.HEUN)
    for a, pb in problems.items():
        solver = Solver(pb, opt)
        solver.evaluate(np.array([1.0]), u=np.zeros((N, 1)), gradient=False)
        np.testing.assert_allclose(solver.workspace.x[:, 0],
                                   _heun_free_response(a, opt.grid_step, N), rtol=1e-12)
    assert build_key(problems[-1.0], Integrator.HEUN) != build_key(problems[5.0], Integrator.HEUN)


def test_a_gradient_solver_never_compiles_the_gauss_newton_step():
    """Each step method is its own compiled entry: the gradient one prunes the Gauss-Newton
    code before typing (half of a step's compile time), so it is compiled only where used."""
    pb = linear_problem(-3.0)  # a kernel of this test's own
    opt = SolverOptions(horizon=DT * (N - 1), dt=DT, n_hor=N, integrator=Integrator.HEUN)
    solver = Solver(pb, opt)
    solver.step(np.array([1.0]))
    key = build_key(pb, Integrator.HEUN)
    assert is_cached(key, "gradient")
    assert not is_cached(key, "gauss_newton")
    assert solver._kern.step_gauss_newton.signatures == []
    assert solver._kern._newton_iterations.signatures == []  # pruned, not merely not called
    assert solver._kern.step.signatures != []
    with pytest.raises(ValueError, match="step_method: expected one of gradient, "
                       "gauss_newton, got 'newton'"):
        is_cached(key, "newton")


def _with_defaults(a: float) -> Problem:
    @nb.njit
    def f(out, t, x, u, p, c, ci, w, gain=a):
        out[0] = gain * x[0] + u[0]

    @nb.njit
    def dfdx_vec(out, t, x, u, p, c, ci, w, vec, gain=a):
        out[0] = gain * vec[0]

    return _scalar_problem(f, dfdx_vec)


def _with_kwdefaults(a: float) -> Problem:
    @nb.njit
    def f(out, t, x, u, p, c, ci, w, *, gain=a):
        out[0] = gain * x[0] + u[0]

    @nb.njit
    def dfdx_vec(out, t, x, u, p, c, ci, w, vec, *, gain=a):
        out[0] = gain * vec[0]

    return _scalar_problem(f, dfdx_vec)


@pytest.mark.parametrize("factory", [_with_defaults, _with_kwdefaults])
def test_default_values_are_in_the_key(factory):
    keys = {build_key(factory(a), Integrator.HEUN) for a in (-1.0, 5.0, 5.0)}
    assert len(keys) == 2


def test_closure_arrays_and_functions_are_in_the_key():
    def make(vec, inner):
        @nb.njit
        def f(out, t, x, u, p, c, ci, w):
            out[0] = vec[0] * inner(x[0]) + u[0]

        @nb.njit
        def dfdx_vec(out, t, x, u, p, c, ci, w, vec_):
            out[0] = vec[0] * vec_[0]

        return _scalar_problem(f, dfdx_vec)

    @nb.njit
    def ident(z):
        return z

    @nb.njit
    def double(z):
        return 2.0 * z

    keys = [build_key(make(np.array([c]), fn), Integrator.HEUN)
            for c, fn in ((1.0, ident), (2.0, ident), (1.0, double), (1.0, ident))]
    assert len(set(keys[:3])) == 3
    assert keys[3] == keys[0]


# -------------------------------------------------------- edited kernel source (two runs) ---

_HELPERS = """
from numba import njit

GAIN = {gain}


@njit(cache=True)
def gain():
    return GAIN
"""

_KERNELS = """
import numba as nb

import mpic_test_helpers as helpers
from mpic.solver import Problem


@nb.njit(cache=True)
def f(out, t, x, u, p, c, ci, w):
    out[0] = helpers.gain() * u[0]


@nb.njit(cache=True)
def dfdx_vec(out, t, x, u, p, c, ci, w, vec):
    out[0] = 0.0


@nb.njit(cache=True)
def dfdu_vec(out, t, x, u, p, c, ci, w, vec):
    out[0] = helpers.gain() * vec[0]


@nb.njit(cache=True)
def l(t, x, u, p, c, ci, w):
    return x[0]


@nb.njit(cache=True)
def dldx(out, t, x, u, p, c, ci, w):
    out[0] = 1.0


@nb.njit(cache=True)
def dldu(out, t, x, u, p, c, ci, w):
    out[0] = 0.0


def problem():
    return Problem(nx=1, nu=1, f=f, dfdx_vec=dfdx_vec, dfdu_vec=dfdu_vec, l=l, dldx=dldx,
                   dldu=dldu, name="edited")
"""

_RUN = """
import sys
import numpy as np
from mpic.solver import Integrator, Solver, SolverOptions
sys.path.insert(0, sys.argv[1])
import mpic_test_kernels as k

out = np.zeros(1)
k.f(out, 0.0, np.zeros(1), np.ones(1), np.zeros(0), np.zeros(0), np.zeros(0, np.int64),
    np.zeros(1))  # compiled (or loaded) here
opt = SolverOptions(horizon=0.1, dt=0.01, n_hor=11, integrator=Integrator.EULER)
solver = Solver(k.problem(), opt)
solver.evaluate(np.zeros(1), u=np.ones((11, 1)), gradient=False)
print(out[0], solver.workspace.x[-1, 0])
"""


def _run(module_dir: Path) -> tuple[float, float]:
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)  # the in-tree __pycache__ next to the edited modules
    res = subprocess.run([sys.executable, "-c", _RUN, str(module_dir)], env=env,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    direct, x_end = res.stdout.split()
    return float(direct), float(x_end)


def test_an_edited_kernel_in_another_module_is_picked_up(tmp_path):
    """Run 1 fills numba's cache of both modules; the helper module is then edited. Run 2 must
    compile against the new helper: neither the kernel module's own numba cache (whose source
    did not change) nor the compiled step may keep the old code. (The steps of both versions
    stay in the shared solver cache: after the first session they are loaded, not compiled.)"""
    (tmp_path / "mpic_test_kernels.py").write_text(_KERNELS)
    helpers = tmp_path / "mpic_test_helpers.py"
    for gain in (1.0, 3.0):
        helpers.write_text(_HELPERS.format(gain=gain))
        direct, x_end = _run(tmp_path)
        assert direct == gain
        # explicit Euler, x_0 = 0, ẋ = gain·1 over 10 steps of 0.01 s
        assert x_end == pytest.approx(gain * 0.1, rel=1e-12)
