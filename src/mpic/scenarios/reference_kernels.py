"""The scenarios' references on the controller's horizon grid, compiled (output first).

:func:`mpic.scenarios.runner.build_task`'s closures are evaluated every MPC step on the
``n_hor`` grid times; these kernels do their arithmetic in one call -- the same operations in
the same order as the NumPy expressions they replace (``c + a sin(2 pi f t)`` of
:meth:`~mpic.scenarios.config.ReferenceConfig.path_at`, the landing ``p0 + s (x_land - p0)``,
the force's ``outer(s, F_vec)``), so the references come out bit for bit (numba's ``sin`` is
NumPy's on this platform; ``tests/scenarios/test_reference_kernels.py`` checks all of it). The
quintic ramp ``s`` stays NumPy's (its ``r**3`` is NumPy's vectorised power, which a compiled
loop does not reproduce to the last bit); on its plateaus it is exact ones or zeros.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["lissajous_position_kernel", "scaled_rows_kernel"]


@njit(cache=True)
def lissajous_position_kernel(out, t, s, axis, i0, i1, p0_axis, dx_axis, center, amplitude,
                              omega) -> None:
    """``out`` (m, 3) [m]: along ``axis`` the landing ``p0_axis + s dx_axis``, in the plane
    (columns ``i0``, ``i1``) the Lissajous path ``center + amplitude sin(omega t)``.

    ``t`` (m,) [s], ``s`` (m,) the landing ramp; ``center``, ``amplitude`` (2,) [m], ``omega``
    (2,) ``2 pi f`` [rad/s] (computed as ``2.0 * np.pi * f``)."""
    for k in range(t.shape[0]):
        out[k, axis] = p0_axis + s[k] * dx_axis
        out[k, i0] = center[0] + amplitude[0] * math.sin(omega[0] * t[k])
        out[k, i1] = center[1] + amplitude[1] * math.sin(omega[1] * t[k])


@njit(cache=True)
def scaled_rows_kernel(out, s, v) -> None:
    """``out`` (m, d) = ``np.outer(s, v)``: the row vector ``v`` (d,) scaled by ``s`` (m,)."""
    for k in range(s.shape[0]):
        for j in range(v.shape[0]):
            out[k, j] = s[k] * v[j]
