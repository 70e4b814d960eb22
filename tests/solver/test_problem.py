"""Problem(): every function's signature is checked when the problem is built."""

import numba as nb
import numpy as np
import pytest
import solver_problems as sp

from mpic.solver import FUNCTION_NAMES, Problem


def _lq_kwargs() -> dict:
    pb = sp.lq_problem(2, 1)
    return {name: getattr(pb, name) for name in ("f", "dfdx_vec", "dfdu_vec", "l", "dldx",
                                                  "dldu")} | {"nx": 2, "nu": 1, "np": pb.np}


@nb.njit
def f_missing_w(out, t, x, u, p):
    out[:] = 0.0


@nb.njit
def f_without_constants(out, t, x, u, p, w):  # the signature before the constant data
    out[:] = 0.0


@nb.njit
def f_extra(out, t, x, u, p, c, ci, w, vec):
    out[:] = 0.0


@nb.njit
def f_star(out, t, x, *rest):
    out[:] = 0.0


@nb.njit
def f_with_default(out, t, x, u, p, c, ci, w, gain=2.0):
    out[:] = gain


def test_signature_table_covers_every_function():
    from mpic.solver.problem import SIGNATURES

    assert tuple(SIGNATURES) == FUNCTION_NAMES
    assert SIGNATURES["f"] == ("out", "t", "x", "u", "p", "c", "ci", "w")
    assert SIGNATURES["l"] == ("t", "x", "u", "p", "c", "ci", "w")
    assert SIGNATURES["dhTdx_vec"] == ("out", "t", "x", "p", "c", "ci", "w", "vec")


@pytest.mark.parametrize("bad", [f_missing_w, f_without_constants, f_extra, f_star])
def test_wrong_signature_is_a_clear_error_at_problem(bad):
    with pytest.raises(ValueError) as err:
        Problem(**(_lq_kwargs() | {"f": bad}))
    msg = str(err.value)
    assert "f: expected f(out, t, x, u, p, c, ci, w)" in msg
    assert bad.py_func.__qualname__ in msg


def test_wrong_signature_of_an_optional_function_is_caught():
    @nb.njit
    def V(t, x, p):
        return 0.0

    with pytest.raises(ValueError, match=r"V: expected V\(t, x, p, c, ci, w\)"):
        Problem(**(_lq_kwargs() | {"V": V}))


def test_extra_arguments_with_defaults_are_accepted():
    pb = Problem(**(_lq_kwargs() | {"f": f_with_default}))
    assert pb.f is f_with_default


def test_argument_names_are_free():
    @nb.njit
    def l(time, state, inp, row, const, iconst, scratch):
        return 0.0

    assert Problem(**(_lq_kwargs() | {"l": l})).l is l


def test_constant_data_is_held_by_reference():
    c, ci = np.arange(3.0), np.array([1, 2], dtype=np.int64)
    pb = Problem(**(_lq_kwargs() | {"constants": c, "int_constants": ci}))
    assert pb.constants is c and pb.int_constants is ci
    bare = Problem(**_lq_kwargs())
    assert bare.constants.shape == (0,) and bare.constants.dtype == np.float64
    assert bare.int_constants.shape == (0,) and bare.int_constants.dtype == np.int64


@pytest.mark.parametrize("name,value", [
    ("constants", [1.0, 2.0]),                                  # a list: would be copied
    ("constants", np.zeros(4, dtype="float32")),
    ("constants", np.zeros((2, 2))),
    ("constants", np.zeros(8)[::2]),           # not contiguous
    ("int_constants", np.zeros(2)),            # float, not int64
])
def test_bad_constant_data_is_named(name, value):
    with pytest.raises(ValueError, match=f"{name}: expected None or a 1-D C-contiguous"):
        Problem(**(_lq_kwargs() | {name: value}))
