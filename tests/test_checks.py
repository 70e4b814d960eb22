"""The shared input checks (mpic._checks): one wording, the value's name, shape, unit, range."""

import numpy as np
import pytest

from mpic._checks import finite_array, flag, integer, number


def test_finite_array_names_the_unit_in_shape_and_finiteness_errors():
    with pytest.raises(ValueError, match=r"^tau_ff: expected shape \(7,\) \[N\*m\], got \(6,\)$"):
        finite_array("tau_ff", np.zeros(6), (7,), unit="N*m")
    with pytest.raises(ValueError, match=r"^tau_ff: expected finite values \[N\*m\], got "):
        finite_array("tau_ff", [0.0, np.nan], (2,), unit="N*m")
    with pytest.raises(ValueError, match=r"^kd: expected values > 0 N\*m\*s/rad, got "):
        finite_array("kd", [1.0, 0.0], (2,), positive=True, unit="N*m*s/rad")
    with pytest.raises(ValueError, match=r"^x: expected shape \(2,\), got \(3,\)$"):
        finite_array("x", np.zeros(3), (2,))  # no unit: no brackets
    out = finite_array("x", [1, 2], (2,), unit="m")
    assert out.dtype == np.float64 and out.tolist() == [1.0, 2.0]
    assert finite_array("x", 2.0).shape == () and finite_array("x", 2.0, ()).shape == ()
    out = finite_array("x", np.zeros((3, 4))[:, 1])  # a strided view: a contiguous copy
    assert out.flags.c_contiguous and out.shape == (3,)


@pytest.mark.parametrize("bad", ["1.0", np.array([1.0]), None, [1.0]])
def test_number_real_only_rejects_what_only_converts(bad):
    with pytest.raises(ValueError, match=r"^gain: expected a number, got "):
        number("gain", bad, lo=0.0, real_only=True)


def test_number_real_only_accepts_real_scalars():
    assert number("dt", 1, lo=0.0, lo_open=True, real_only=True) == 1.0
    assert number("dt", np.float64(2e-3), lo=0.0, lo_open=True, real_only=True) == 2e-3
    assert number("dt", "2e-3", lo=0.0) == 2e-3  # without real_only a string converts
    with pytest.raises(ValueError, match=r"^dt: expected a finite value > 0 s, got 0.0$"):
        number("dt", 0.0, lo=0.0, lo_open=True, unit="s", real_only=True)


def test_number_range_with_an_upper_bound_names_the_interval_unit_and_reason():
    assert number("r", 1.0, lo=0.0, lo_open=True, hi=1.0) == 1.0
    with pytest.raises(ValueError, match=r"^r: expected a finite value in \(0, 1\], got 1.5$"):
        number("r", 1.5, lo=0.0, lo_open=True, hi=1.0)
    with pytest.raises(ValueError, match=r"^r: expected a finite value in \[0, 0.5\) m, got 0.5$"):
        number("r", 0.5, lo=0.0, hi=0.5, hi_open=True, unit="m")
    with pytest.raises(ValueError, match=r"^r: expected a finite value <= 2 \(why\), got nan$"):
        number("r", float("nan"), hi=2.0, why="why")


def test_number_and_finite_array_raise_the_given_exception_class():
    class FileError(ValueError):
        pass

    with pytest.raises(FileError, match=r"^f <mass>: expected a finite value, got 'inf'$"):
        number("f <mass>", "inf", error=FileError)
    with pytest.raises(FileError, match=r"^f <xyz>: expected shape \(3,\), got \(2,\)$"):
        finite_array("f <xyz>", [1.0, 2.0], (3,), error=FileError)
    with pytest.raises(FileError, match=r"^f: expected an array of numbers, got 'a b'$"):
        finite_array("f", "a b", error=FileError)


def test_finite_array_allow_inf_accepts_inf_but_never_nan():
    out = finite_array("b", [-np.inf, 0.0, np.inf], (3,), allow_inf=True)
    assert out.tolist() == [-np.inf, 0.0, np.inf]
    with pytest.raises(ValueError, match=r"^b: expected no NaN \[m\] \(\+-inf allowed\), got "):
        finite_array("b", [np.nan, np.inf], (2,), allow_inf=True, unit="m")
    with pytest.raises(ValueError, match=r"^b: expected finite values, got "):
        finite_array("b", [0.0, np.inf], (2,))  # the default stays finite


@pytest.mark.parametrize("good", [3, np.int64(3)])
def test_integer_accepts_python_and_numpy_ints(good):
    out = integer("n", good, lo=3)
    assert out == 3 and type(out) is int


@pytest.mark.parametrize("bad", [2, 3.0, True, "3", None, 11])
def test_integer_rejects_floats_bools_strings_and_out_of_range(bad):
    with pytest.raises(ValueError, match=r"^n: expected an int in \[3, 10\] \(a reason\), got "):
        integer("n", bad, lo=3, hi=10, why="a reason")


def test_flag_accepts_only_bools():
    assert flag("b", True) is True
    for bad in (1, 0, "True", None):
        with pytest.raises(ValueError, match=r"^b: expected a bool, got "):
            flag("b", bad)
