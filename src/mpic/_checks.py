"""Input checks shared by every layer: one wording for every "expected ..., got ..." error."""

from __future__ import annotations

import numbers

import numpy as np


def finite_array(name: str, value, shape: tuple[int, ...] | None = None, *,
                 frozen: bool = False, positive: bool = False,
                 nonnegative: bool = False, unit: str = "") -> np.ndarray:
    """``value`` as a C-contiguous float64 array of ``shape`` (any if None) with finite values
    (and all > 0 with ``positive``, all >= 0 with ``nonnegative``).

    Raises ``ValueError`` naming ``name``, the expected shape (with ``unit``), finiteness or
    range (with ``unit``) and what was given. With
    ``frozen`` the result is a read-only copy (for immutable parameter objects).
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected an array of numbers, got {value!r}") from None
    in_unit = f" [{unit}]" if unit else ""
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}{in_unit}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values{in_unit}, got {arr!r}")
    unit = f" {unit}" if unit else ""
    if positive and not np.all(arr > 0):
        raise ValueError(f"{name}: expected values > 0{unit}, got {arr!r}")
    if nonnegative and not np.all(arr >= 0):
        raise ValueError(f"{name}: expected values >= 0{unit}, got {arr!r}")
    if frozen:
        arr = np.array(arr, dtype=np.float64, order="C", copy=True)
        arr.setflags(write=False)
        return arr
    return np.ascontiguousarray(arr)


def rotation_matrix(name: str, value, tol: float = 1e-6) -> np.ndarray:
    """``value`` as a finite (3, 3) rotation matrix (orthonormal within ``tol``, det +1).

    Raises ``ValueError`` naming ``name`` and what was given.
    """
    R = finite_array(name, value, (3, 3))
    if np.max(np.abs(R.T @ R - np.eye(3))) > tol or np.linalg.det(R) < 0:
        raise ValueError(f"{name}: expected a rotation matrix (orthonormal, det +1), got {R!r}")
    return R


def number(name: str, value, *, lo: float | None = None, lo_open: bool = False,
           allow_inf: bool = False, unit: str = "", real_only: bool = False) -> float:
    """``value`` as a float, not NaN, finite unless ``allow_inf``, and ``>= lo`` (``> lo``
    with ``lo_open``) when ``lo`` is given. With ``real_only`` only a real number (int, float,
    numpy scalar) is accepted, not a string or an array that would convert.

    Raises ``ValueError`` naming ``name``, the expected range (with ``unit``) and the value.
    """
    if real_only and not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    ok = not np.isnan(v) and (allow_inf or np.isfinite(v))
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if not ok:
        what = "a value" if allow_inf else "a finite value"
        if lo is not None:
            what += f" {'>' if lo_open else '>='} {lo:g}"
        if unit:
            what += f" {unit}"
        if allow_inf:
            what += " (inf allowed)"
        raise ValueError(f"{name}: expected {what}, got {value!r}")
    return v
