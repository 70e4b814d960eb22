"""The shared input checks (mpic._checks): one wording, the value's name, shape, unit, range."""

import numpy as np
import pytest

from mpic._checks import finite_array, number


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
