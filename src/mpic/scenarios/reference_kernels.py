"""The scenarios' references on the controller's horizon grid, compiled (output first).

The ``*_reference_kernel`` functions are :class:`~mpic.ocp.references.Kernel` fast paths of
:func:`mpic.scenarios.runner.build_task`'s closures: off the quintic ramps (where ``s`` is
exactly 0 or 1) they write the whole reference in one call and return True; on a ramp they
return False and the closure (NumPy's power) computes it.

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

__all__ = ["axis_force_reference_kernel", "landing_reference_kernel",
           "lissajous_position_kernel", "lissajous_reference_kernel",
           "ramped_rows_reference_kernel", "scaled_rows_kernel"]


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


@njit(cache=True)
def _plateau(s, t, t0, duration) -> bool:
    """``s`` (m,) = the quintic ramp of ``r = (t - t0) / duration`` where it is on a plateau at
    every grid time -- all ``r >= 1`` (ones) or all ``r <= 0`` (zeros), as the ramp's own
    shortcut returns them; False (``s`` unset) otherwise, NaN included, and when ``s`` is
    shorter than ``t``."""
    if s.shape[0] < t.shape[0]:
        return False
    up = down = True
    for k in range(t.shape[0]):
        r = (t[k] - t0) / duration
        if not r >= 1.0:
            up = False
        if not r <= 0.0:
            down = False
    if not (up or down):
        return False
    v = 1.0 if up else 0.0
    for k in range(t.shape[0]):
        s[k] = v
    return True


@njit(cache=True)
def lissajous_reference_kernel(out, t, s, t_land, axis, i0, i1, p0_axis, dx_axis, center,
                               amplitude, omega) -> bool:
    """The chalk position reference: :func:`lissajous_position_kernel` with the landing ramp
    ``s = quintic(t / t_land)`` on its plateau; False on the ramp. ``s`` (m,) scratch."""
    if not _plateau(s, t, 0.0, t_land):
        return False
    lissajous_position_kernel(out, t, s[:t.shape[0]], axis, i0, i1, p0_axis, dx_axis, center,
                              amplitude, omega)
    return True


@njit(cache=True)
def ramped_rows_reference_kernel(out, t, s, t0, duration, v) -> bool:
    """``out`` = ``outer(s, v)`` with ``s`` the quintic ramp of ``(t - t0) / duration`` on its
    plateau, ones for ``duration <= 0`` (no ramp); False on the ramp. ``s`` (m,) scratch."""
    if duration > 0.0:
        if not _plateau(s, t, t0, duration):
            return False
    else:
        if s.shape[0] < t.shape[0]:
            return False
        for k in range(t.shape[0]):
            s[k] = 1.0
    scaled_rows_kernel(out, s[:t.shape[0]], v)
    return True


@njit(cache=True)
def landing_reference_kernel(out, t, s, t_land, p0, dp) -> bool:
    """The force scenarios' position reference ``p0 + s dp`` (m, 3) [m] with the landing ramp
    ``s = quintic(t / t_land)`` on its plateau; False on the ramp. ``s`` (m,) scratch."""
    if not _plateau(s, t, 0.0, t_land):
        return False
    for k in range(t.shape[0]):
        for j in range(3):
            out[k, j] = p0[j] + s[k] * dp[j]
    return True


@njit(cache=True)
def axis_force_reference_kernel(out, t, s, sine, amplitude, omega, phase, offset, t0, duration,
                                v) -> bool:
    """The force scenarios' wrench reference ``outer(F, v)``: ``F = amplitude sin(omega t +
    phase) + offset`` (``sine``) or ``offset``, times the quintic ramp of ``(t - t0) /
    duration`` on its plateau when ``duration > 0``; False on the ramp. ``s`` (m,) scratch."""
    ramp = duration > 0.0
    if s.shape[0] < t.shape[0] or (ramp and not _plateau(s, t, t0, duration)):
        return False
    for k in range(t.shape[0]):
        F = amplitude * math.sin(omega * t[k] + phase) + offset if sine else offset
        if ramp:
            F = F * s[k]
        s[k] = F
    scaled_rows_kernel(out, s[:t.shape[0]], v)
    return True
