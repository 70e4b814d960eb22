"""Input checks shared by every layer: one wording for every "expected ..., got ..." error.

Every check names the parameter, what was expected (shape, range, unit) and what was given.
Options, the same in each function where they apply:

``unit``
    The SI unit, named in the message (``[m]`` beside a shape, ``m`` after a range).
``allow_inf``
    ±inf is accepted ("no bound"); NaN never is.
``why``
    A short reason appended to the expectation, e.g. ``"at least two grid intervals"``.
``error``
    The exception class raised (default ``ValueError``; e.g. a loader's file error, a
    ``ValueError`` subclass, so that callers catching ``ValueError`` still catch it).
"""

from __future__ import annotations

import enum
import numbers
from typing import TypeVar

import numpy as np

E = TypeVar("E", bound=enum.Enum)


def _why(why: str) -> str:
    return f" ({why})" if why else ""


def finite_array(name: str, value, shape: tuple[int, ...] | None = None, *,
                 frozen: bool = False, positive: bool = False,
                 nonnegative: bool = False, unit: str = "", allow_inf: bool = False,
                 why: str = "", error: type[Exception] = ValueError) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of ``shape`` (any if None) with finite values
    (no NaN but ±inf with ``allow_inf``; all > 0 with ``positive``, all >= 0 with
    ``nonnegative``).

    Raises ``error`` (``ValueError``) naming ``name``, the expected shape (with ``unit``),
    finiteness or range (with ``unit``) and what was given. With ``frozen`` the result is a
    read-only copy (for immutable parameter objects).
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise error(f"{name}: expected an array of numbers{_why(why)}, got {value!r}") from None
    in_unit = f" [{unit}]" if unit else ""
    if shape is not None and arr.shape != shape:
        raise error(f"{name}: expected shape {shape}{in_unit}{_why(why)}, got {arr.shape}")
    if allow_inf:
        if np.any(np.isnan(arr)):
            raise error(f"{name}: expected no NaN{in_unit} (+-inf allowed){_why(why)}, "
                        f"got {arr!r}")
    elif not np.all(np.isfinite(arr)):
        raise error(f"{name}: expected finite values{in_unit}{_why(why)}, got {arr!r}")
    unit = f" {unit}" if unit else ""
    if positive and not np.all(arr > 0):
        raise error(f"{name}: expected values > 0{unit}{_why(why)}, got {arr!r}")
    if nonnegative and not np.all(arr >= 0):
        raise error(f"{name}: expected values >= 0{unit}{_why(why)}, got {arr!r}")
    if frozen:
        arr = np.array(arr, dtype=np.float64, order="C", copy=True)
        arr.setflags(write=False)
        return arr
    return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)  # keeps a 0-d shape


def rotation_matrix(name: str, value, tol: float = 1e-6) -> np.ndarray:
    """``value`` as a finite (3, 3) rotation matrix (orthonormal within ``tol``, det +1).

    Raises ``ValueError`` naming ``name`` and what was given.
    """
    R = finite_array(name, value, (3, 3))
    if np.max(np.abs(R.T @ R - np.eye(3))) > tol or np.linalg.det(R) < 0:
        raise ValueError(f"{name}: expected a rotation matrix (orthonormal, det +1), got {R!r}")
    return R


def _range(lo, lo_open: bool, hi, hi_open: bool) -> str:
    """" >= lo", " < hi" or " in (lo, hi]" (empty without bounds)."""
    if lo is not None and hi is not None:
        return f" in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f" {'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f" {'<' if hi_open else '<='} {hi:g}"
    return ""


def number(name: str, value, *, lo: float | None = None, lo_open: bool = False,
           hi: float | None = None, hi_open: bool = False, allow_inf: bool = False,
           unit: str = "", real_only: bool = False, why: str = "",
           error: type[Exception] = ValueError) -> float:
    """``value`` as a float, not NaN, finite unless ``allow_inf``, ``>= lo`` (``> lo`` with
    ``lo_open``) when ``lo`` is given and ``<= hi`` (``< hi`` with ``hi_open``) when ``hi`` is
    given. With ``real_only`` only a real number (int, float, numpy scalar) is accepted, not
    a bool, a string or an array that would convert.

    Raises ``error`` (``ValueError``) naming ``name``, the expected range (with ``unit``) and
    the value.
    """
    if real_only and (not isinstance(value, numbers.Real) or isinstance(value, bool)):
        raise error(f"{name}: expected a number{_why(why)}, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise error(f"{name}: expected a number{_why(why)}, got {value!r}") from None
    ok = not np.isnan(v) and (allow_inf or np.isfinite(v))
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v < hi if hi_open else v <= hi
    if not ok:
        rng = _range(lo, lo_open, hi, hi_open)
        what = ("a value" if allow_inf else "a finite value") + rng
        if unit:  # after a range its unit ("> 0 s"), alone in brackets ("a finite value [s]")
            what += f" {unit}" if rng else f" [{unit}]"
        if allow_inf:
            what += " (inf allowed)"
        raise error(f"{name}: expected {what}{_why(why)}, got {value!r}")
    return v


def integer(name: str, value, *, lo: int | None = None, hi: int | None = None, why: str = "",
            error: type[Exception] = ValueError) -> int:
    """``value`` as an int: a Python or numpy integer (not a bool, not a float, however
    round), ``>= lo`` and ``<= hi`` when given.

    Raises ``error`` (``ValueError``) naming ``name``, the expected range and the value.
    """
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)
    if ok:
        value = int(value)
        ok = (lo is None or value >= lo) and (hi is None or value <= hi)
    if not ok:
        raise error(f"{name}: expected an int{_range(lo, False, hi, False)}{_why(why)}, "
                    f"got {value!r}")
    return value


def flag(name: str, value, *, error: type[Exception] = ValueError) -> bool:
    """``value`` if it is a bool (``True``/``False``, not 0/1), else ``error`` naming ``name``."""
    if not isinstance(value, bool):
        raise error(f"{name}: expected a bool, got {value!r}")
    return bool(value)


def member(name: str, value, enum: type[E], *, error: type[Exception] = ValueError) -> E:
    """``value`` as a member of ``enum``: a member itself or its value (e.g. the string of a
    string enum); else ``error`` naming ``name`` and the choices."""
    try:
        return enum(value)
    except ValueError:
        choices = ", ".join(repr(m.value) for m in enum)
        raise error(f"{name}: expected one of {choices}, got {value!r}") from None
