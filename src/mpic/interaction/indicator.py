"""The geometric contact model's compiled kernels (17): the penetration depth below a plane and
the prediction's smooth contact indicator (:mod:`mpic.interaction.plane` describes both, and
:class:`~mpic.interaction.plane.Plane` holds their parameters).

Both are inlined into the OCP's dynamics (:mod:`mpic.ocp.model`) and compiled without numba's
reference counting; they take scalars so that the caller reads its constant data by index.
"""

from __future__ import annotations

from numba import njit

__all__ = ["contact_indicator", "plane_depth"]

_NB = {"cache": True, "fastmath": False, "error_model": "numpy", "_nrt": False}


@njit(inline="always", **_NB)
def contact_indicator(depth, margin, band):
    """The contact indicator ``(s, ds/ddepth)`` [1, 1/m] at penetration ``depth`` [m] (the
    module docstring); ``band`` > 0 [m], ``margin`` >= -band [m]."""
    r = (depth + margin + band) / band
    if r >= 1.0:
        return 1.0, 0.0
    if r <= 0.0:
        return 0.0, 0.0
    return r * r * (3.0 - 2.0 * r), 6.0 * r * (1.0 - r) / band


@njit(inline="always", **_NB)
def plane_depth(px, py, pz, point_x, point_y, point_z, nx, ny, nz):
    """Penetration depth [m] of the point ``(px, py, pz)`` below the plane through ``point``
    with unit outward normal ``n`` (positive inside; ``d depth / dp = -n``)."""
    return -((px - point_x) * nx + (py - point_y) * ny + (pz - point_z) * nz)
