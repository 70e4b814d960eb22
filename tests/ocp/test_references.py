"""The references' per-step writes (:meth:`Reference.write`) against their calls, bit for bit:
the compiled kinds must give exactly what NumPy gives (the closed loop is sensitive to the
last bit), and a kernel that declines leaves the call to the function."""

import numpy as np
import pytest
from numba import njit

from mpic.ocp.references import Constant, Function, Kernel, Sampled, interp_rows_kernel


def test_constant_write_fills_every_row():
    ref = Constant([1.0, -2.5, 3e-17])
    out = np.full((30, 3), np.nan)
    ref.write(out, np.linspace(0.0, 0.3, 30))
    assert np.array_equal(out, ref(np.linspace(0.0, 0.3, 30)))


@pytest.mark.parametrize("seed", range(4))
def test_sampled_write_is_np_interp(seed):
    rng = np.random.default_rng(seed)
    for it in range(200):
        k = int(rng.integers(1, 40))
        times = np.cumsum(rng.uniform(1e-3, 0.5, k)) - rng.uniform(0.0, 2.0)
        values = rng.normal(size=(k, int(rng.integers(1, 8))))
        if it % 9 == 0 and k > 2:
            values[1] = np.inf  # NumPy's NaN fallbacks
            values[2] = values[1]
        ref = Sampled(times, values) if np.isfinite(values).all() else None
        t = rng.uniform(times[0] - 1.0, times[-1] + 1.0, 30)
        t[: min(k, 30)] = times[: min(k, 30)]  # exactly on the samples too
        t[-1] = times[-1]
        out = np.empty((30, values.shape[1]))
        interp_rows_kernel(out, t, times, values)
        want = np.stack([np.interp(t, times, values[:, j]) for j in range(values.shape[1])],
                        axis=1)
        assert np.array_equal(out, want, equal_nan=True)
        if ref is not None:
            ref.write(out, t)
            assert np.array_equal(out, ref(t))


def test_interp_of_nan_times_is_numpys():
    times, values = np.array([0.0, 1.0, 2.0]), np.array([[1.0], [2.0], [0.0]])
    t = np.array([np.nan, 0.5, np.nan])
    out = np.empty((3, 1))
    interp_rows_kernel(out, t, times, values)
    assert np.array_equal(out[:, 0], np.interp(t, times, values[:, 0]), equal_nan=True)
    one = np.empty((3, 1))
    interp_rows_kernel(one, t, times[:1], values[:1])  # one sample: held everywhere
    assert np.array_equal(one[:, 0], np.interp(t, times[:1], values[:1, 0]), equal_nan=True)


def test_function_write_is_its_checked_call():
    ref = Function(lambda t: np.stack([t, 2 * t], axis=1), 2, "line")
    out = np.empty((5, 2))
    t = np.linspace(0.0, 1.0, 5)
    ref.write(out, t)
    assert np.array_equal(out, ref(t))
    bad = Function(lambda t: np.zeros((t.shape[0], 2)) if t.shape[0] == 2 else np.zeros(3), 2)
    with pytest.raises(ValueError, match="expected shape"):
        bad.write(out, t)


@njit(cache=True)
def _doubled_below_one(out, t, scale):
    """2 t scale where every t < 1 (else declines)."""
    for k in range(t.shape[0]):
        if not t[k] < 1.0:
            return False
    for k in range(t.shape[0]):
        out[k, 0] = 2.0 * t[k] * scale
    return True


def test_kernel_fast_path_and_its_fallback():
    calls = []

    def fn(t):
        calls.append(t.shape[0])
        return (2.0 * t * 3.0)[:, None]

    ref = Kernel(fn, 1, _doubled_below_one, (3.0,), name="doubled")
    calls.clear()
    out = np.empty((4, 1))
    t = np.array([0.0, 0.25, 0.5, 0.75])
    ref.write(out, t)
    assert calls == [] and np.array_equal(out, fn(t))  # the kernel wrote it
    calls.clear()
    t = np.array([0.5, 1.0, 1.5, 2.0])
    ref.write(out, t)
    assert calls == [4] and np.array_equal(out, 6.0 * t[:, None])  # declined: the function
    assert np.array_equal(ref(t), 6.0 * t[:, None])
    with pytest.raises(ValueError, match="kernel"):
        Kernel(fn, 1, None)
