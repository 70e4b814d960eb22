"""Reference trajectories, evaluated on the MPC's horizon grid at every step.

A reference maps an array of times ``t`` (m,) [s] to values (m, dim). Four kinds:

* :class:`Constant` -- one value for all times;
* :class:`Function` -- a Python callable ``fn(t) -> (m, dim)`` (vectorised over ``t``);
* :class:`Sampled` -- samples ``(t_i, y_i)``, linearly interpolated, held beyond the ends;
* :class:`Kernel` -- a :class:`Function` with a compiled fast path (``kernel(out, t, *args)``)
  that may decline a call and leave it to the function.

Every step the OCP writes each reference on its horizon grid with :meth:`Reference.write`
into a preallocated array: :class:`Constant`, :class:`Sampled` and :class:`Kernel` do that in
compiled code without allocating; a :class:`Function` (any Python callable) keeps working on
the slower path -- its call, its result checked for shape, then copied.

:class:`PoseReference` pairs a position reference (3,) [m] with an orientation reference given
as rotation matrices; :class:`References` groups the joint, pose and force references of a task.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from mpic._checks import finite_array as _finite
from mpic._checks import rotation_matrix


@njit(cache=True)
def fill_rows_kernel(out, value) -> None:
    """``out`` (m, d) = ``value`` (d,) in every row."""
    for k in range(out.shape[0]):
        for j in range(value.shape[0]):
            out[k, j] = value[j]


@njit(cache=True)
def interp_rows_kernel(out, t, times, values) -> None:
    """``out[:, j] = np.interp(t, times, values[:, j])`` for every column j, with NumPy's
    arithmetic (``slope * (x - x_i) + y_i``, the slope ``(y_i+1 - y_i) / (x_i+1 - x_i)``; the
    sample itself at ``x == x_i``; held beyond the ends; NaN times give NaN).

    ``out`` (m, d), ``t`` (m,) [s], ``times`` (k,) strictly increasing [s], ``values`` (k, d)."""
    k_last = times.shape[0] - 1
    for i in range(t.shape[0]):
        x = t[i]
        if k_last == 0:  # NumPy's one-sample case: that sample everywhere (NaN times too)
            for j in range(values.shape[1]):
                out[i, j] = values[0, j]
            continue
        if math.isnan(x):
            for j in range(values.shape[1]):
                out[i, j] = x
            continue
        if x >= times[k_last]:
            for j in range(values.shape[1]):
                out[i, j] = values[k_last, j]
            continue
        if x < times[0]:
            for j in range(values.shape[1]):
                out[i, j] = values[0, j]
            continue
        lo, hi = 0, k_last  # times[lo] <= x < times[hi]
        while hi - lo > 1:
            mid = (lo + hi) >> 1
            if times[mid] <= x:
                lo = mid
            else:
                hi = mid
        if x == times[lo]:
            for j in range(values.shape[1]):
                out[i, j] = values[lo, j]
            continue
        dx = times[lo + 1] - times[lo]
        for j in range(values.shape[1]):
            slope = (values[lo + 1, j] - values[lo, j]) / dx
            y = slope * (x - times[lo]) + values[lo, j]
            if math.isnan(y):  # NumPy: try from the other end, then the flat value
                y = slope * (x - times[lo + 1]) + values[lo + 1, j]
                if math.isnan(y) and values[lo, j] == values[lo + 1, j]:
                    y = values[lo, j]
            out[i, j] = y


class Reference:
    """Base class: ``dim`` and ``__call__(t) -> (m, dim)``."""

    dim: int

    def __call__(self, t) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def write(self, out: np.ndarray, t: np.ndarray) -> None:
        """Write the values at ``t`` (m,) float64 [s] into ``out`` (m, dim) float64, C-contiguous
        (the OCP's per-step path: the compiled kinds allocate nothing). By default
        ``out[:] = self(t)``."""
        out[:] = self(t)


class Constant(Reference):
    """A constant reference ``value`` (dim,)."""

    def __init__(self, value):
        self.value = _finite("value", value).reshape(-1)
        self.dim = self.value.shape[0]

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.broadcast_to(self.value, (t.shape[0], self.dim))

    def write(self, out: np.ndarray, t: np.ndarray) -> None:
        fill_rows_kernel(out, self.value)

    def __repr__(self) -> str:
        return f"Constant({self.value.tolist()})"


class Function(Reference):
    """A reference given by a vectorised callable ``fn(t (m,)) -> (m, dim)``; checked on use."""

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray], dim: int, name: str = "fn"):
        if not callable(fn):
            raise ValueError(f"fn: expected a callable t -> (m, {dim}), got {type(fn).__name__}")
        if not isinstance(dim, int) or dim < 1:
            raise ValueError(f"dim: expected an int >= 1, got {dim!r}")
        self.fn, self.dim, self.name = fn, dim, name
        self(np.zeros(2))  # fail at construction, not in the control loop

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        y = np.asarray(self.fn(t), dtype=float)
        if y.shape != (t.shape[0], self.dim):
            raise ValueError(
                f"reference {self.name}: expected shape {(t.shape[0], self.dim)} for "
                f"{t.shape[0]} times, got {y.shape}"
            )
        return y

    def __repr__(self) -> str:
        return f"Function({self.name}, dim={self.dim})"


class Sampled(Reference):
    """Samples ``values`` (m, dim) at increasing ``times`` (m,) [s], linearly interpolated."""

    def __init__(self, times, values):
        t = _finite("times", times).reshape(-1)
        y = _finite("values", values)
        if y.ndim == 1:
            y = y[:, None]
        if y.ndim != 2 or y.shape[0] != t.shape[0]:
            raise ValueError(
                f"values: expected shape ({t.shape[0]}, dim) to match times, got {y.shape}"
            )
        if t.shape[0] < 1 or np.any(np.diff(t) <= 0):
            raise ValueError("times: expected at least one strictly increasing time [s]")
        self.times, self.values, self.dim = t, y, y.shape[1]

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.empty((t.shape[0], self.dim))
        for j in range(self.dim):
            out[:, j] = np.interp(t, self.times, self.values[:, j])
        return out

    def write(self, out: np.ndarray, t: np.ndarray) -> None:
        interp_rows_kernel(out, t, self.times, self._values)

    @property
    def _values(self) -> np.ndarray:
        v = self.__dict__.get("_values_c")
        if v is None:
            v = self.__dict__["_values_c"] = np.ascontiguousarray(self.values, dtype=np.float64)
        return v


class Kernel(Function):
    """A :class:`Function` ``fn`` with a compiled fast path: ``kernel(out, t, *args) -> bool``
    (a numba function) writes the values at ``t`` (m,) into ``out`` (m, dim) and returns True,
    or returns False to leave that call to ``fn`` (e.g. where it would not reproduce ``fn`` to
    the last bit). ``fn`` stays the definition: calling the reference calls it, and the kernel
    must give its values exactly wherever it accepts (its tests check that)."""

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray], dim: int, kernel, args=(),
                 name: str = "fn"):
        super().__init__(fn, dim, name)
        if not callable(kernel):
            raise ValueError(f"kernel: expected a compiled function (out, t, *args) -> bool, "
                             f"got {type(kernel).__name__}")
        self.kernel, self.args = kernel, tuple(args)
        probe = np.zeros(2)
        self.write(np.empty((2, dim)), probe)  # compile (or load) it now, not in the loop

    def write(self, out: np.ndarray, t: np.ndarray) -> None:
        if not self.kernel(out, t, *self.args):
            out[:] = self(t)

    def __repr__(self) -> str:
        return f"Kernel({self.name}, dim={self.dim})"


def as_reference(value, dim: int, name: str) -> Reference:
    """A Reference from a Reference, a callable or a constant array of length ``dim``."""
    if isinstance(value, Reference):
        ref = value
    elif callable(value):
        ref = Function(value, dim, name)
    else:
        arr = np.asarray(value, dtype=float)
        if arr.shape != (dim,):
            raise ValueError(f"{name}: expected shape ({dim},) or a reference, got {arr.shape}")
        ref = Constant(arr)
    if ref.dim != dim:
        raise ValueError(f"{name}: expected a reference of dimension {dim}, got {ref.dim}")
    return ref


@dataclass(frozen=True)
class PoseReference:
    """Tool pose reference: ``position`` (3,) [m] (a reference or constant) and ``rotation``
    (3, 3) (a constant rotation matrix or a callable ``t (m,) -> (m, 3, 3)``)."""

    position: Reference
    rotation: np.ndarray | Callable = field(default_factory=lambda: np.eye(3))

    def __post_init__(self):
        object.__setattr__(self, "position", as_reference(self.position, 3, "position"))
        if not callable(self.rotation):
            R = rotation_matrix("rotation", self.rotation)
            object.__setattr__(self, "rotation", R)

    def rotations(self, t) -> np.ndarray:
        """Rotation matrices (m, 3, 3) at times ``t``."""
        t = np.asarray(t, dtype=float)
        if callable(self.rotation):
            R = np.asarray(self.rotation(t), dtype=float)
            if R.shape != (t.shape[0], 3, 3):
                raise ValueError(f"rotation: expected shape {(t.shape[0], 3, 3)}, got {R.shape}")
            return R
        return np.broadcast_to(self.rotation, (t.shape[0], 3, 3))


@dataclass(frozen=True)
class References:
    """The task's references: joint ``q`` (n,) [rad], ``pose``, wrench ``F`` (6,) [N, N*m].

    Any may be None: its value is then irrelevant (give it zero weight); the OCP fills the
    measured value so a stray weight pulls nowhere. :class:`~mpic.ocp.InteractionOCP`
    evaluates each once on its horizon grid (shape, finite values) when it is built.
    """

    q: Reference | None = None
    pose: PoseReference | None = None
    F: Reference | None = None

    def __post_init__(self):
        for name, cls in (("q", Reference), ("pose", PoseReference), ("F", Reference)):
            v = getattr(self, name)
            if v is not None and not isinstance(v, cls):
                what = ("a Reference (Constant, Function or Sampled)" if cls is Reference
                        else "a PoseReference")
                raise ValueError(f"{name}: expected {what} or None, got {type(v).__name__}")
