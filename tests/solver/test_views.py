"""Workspace views (mpic.solver._views): the same arrays as slicing and ``reshape``, and
unreachable from Python (they do not own their memory)."""

import ast
from pathlib import Path

import numba as nb
import numpy as np
import pytest
import solver_problems as sp

from mpic.solver import Solver, SolverOptions
from mpic.solver import _views as V

TEMPLATE = Path(V.__file__).with_name("_kernels_template.py")


@nb.njit(cache=False)
def _scale_field(ws, offs, k, a, b, s):
    """Field k as an (a, b) view, scaled in place; its transpose's sum (the view reads back)."""
    m = V.v2(ws, offs, k, a, b)
    for i in range(a):
        for j in range(b):
            m[i, j] *= s
    return m.T.sum()


@nb.njit(cache=False)
def _bad_shape(ws, offs):
    return V.v2(ws, offs, 0, 2, 2)[0, 0]


def test_a_view_is_the_field_in_compiled_code():
    ws = np.arange(12.0)
    offs = np.array([0, 2, 8, 12])
    total = _scale_field(ws, offs, 1, 2, 3, 10.0)
    assert np.array_equal(ws, np.r_[0.0, 1.0, 10.0 * np.arange(2.0, 8.0), 8.0, 9.0, 10.0, 11.0])
    assert total == 10.0 * np.arange(2.0, 8.0).sum()


def test_a_view_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="shape does not match"):
        _bad_shape(np.zeros(6), np.array([0, 3, 6]))


def test_views_cannot_be_made_from_python():
    ws, offs = np.zeros(6), np.array([0, 3, 6])
    kern = Solver(sp.nl_problem(), SolverOptions(horizon=0.3, dt=0.01, n_hor=30))._kern
    calls = [(V.view, (ws, offs, 0, (3,))), (V.v1, (ws, offs, 0)), (V.v2, (ws, offs, 0, 3, 1)),
             (V.v3, (ws, offs, 0, 3, 1, 1)), (kern._v1, (ws, offs, 0)),
             (kern._rate_args, (ws, offs, np.zeros(4, np.int64), np.zeros(4), np.zeros(4)))]
    for fn, args in calls:
        with pytest.raises(TypeError, match="compiled code only"):
            fn(*args)


def _calls(node, names):
    return any(isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in names
               for n in ast.walk(node))


def test_no_kernel_returns_a_view_to_python():
    """A dispatcher (``nb.njit``) of the template that returns a view could hand it to Python:
    only ``compiled_only`` functions may return one."""
    views = {"_v1", "_v2", "_v3", "_view", "view"}
    offenders = []
    for fn in ast.parse(TEMPLATE.read_text()).body:
        if not isinstance(fn, ast.FunctionDef):
            continue
        if any(isinstance(d, ast.Name) and d.id == "compiled_only" for d in fn.decorator_list):
            continue
        if any(isinstance(r, ast.Return) and r.value is not None and _calls(r.value, views)
               for r in ast.walk(fn)):
            offenders.append(fn.name)
    assert offenders == []
    assert _calls(ast.parse(TEMPLATE.read_text()), {"_v1"})  # the test looks at the real names
