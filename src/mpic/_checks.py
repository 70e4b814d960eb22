"""Input checks shared by every layer: one wording for every "expected ..., got ..." error."""

from __future__ import annotations

import numpy as np


def finite_array(name: str, value, shape: tuple[int, ...] | None = None, *,
                 frozen: bool = False) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of ``shape`` (any if None) with finite values.

    Raises ``ValueError`` naming ``name``, the expected shape and what was given. With
    ``frozen`` the result is a read-only copy (for immutable parameter objects).
    """
    arr = np.asarray(value, dtype=np.float64)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values, got {arr!r}")
    if frozen:
        arr = np.array(arr, dtype=np.float64, order="C", copy=True)
        arr.setflags(write=False)
        return arr
    return np.ascontiguousarray(arr)
