r"""The contact geometry of the paper's eq. (17): a plane with a task frame, a stiffness and the
smooth contact indicator the prediction uses.

One :class:`Plane` describes a contact surface everywhere: the simulator's surfaces expose
theirs (``FoamBlock.plane``, ``RigidSurface.plane``), the MPC's contact model
(:class:`mpic.control.ContactModel`) and its OCP (:class:`mpic.ocp.InteractionOCP`) take one,
and the scenario runner builds one from ``environment.*`` and ``model.*``.

Conventions
-----------
* The object fills the half-space ``(p - point) . normal < 0``; the *penetration depth*
  ``d = -(p - point) . normal`` [m] is positive inside (:func:`plane_depth`,
  ``dd/dp = -normal``).
* The task frame ``R_world_obj`` (3, 3) has z along the outward normal and x, y by the one
  convention of :func:`mpic.robot.so3.frame_from_normal`.
* ``stiffness`` is the diagonal of ``K_e`` in the task frame, [N/m, N/m, N/m, N*m/rad,
  N*m/rad, N*m/rad]; a frictionless surface has only the normal (z) entry; ``inf`` = rigid.

Contact indicator of the prediction (:func:`contact_indicator`)
---------------------------------------------------------------
A hard switch ``K_e = 0 / K_e > 0`` has no useful gradient, so the prediction uses a C1
smoothstep ``s(d)`` in [0, 1]: ``s = 1`` once the predicted tool point is within ``margin``
[m] of the surface or inside it (``d >= -margin``), ``s = 0`` farther out than ``margin +
band``, in between ``3r^2 - 2r^3`` with ``r = (d + margin + band) / band``. A negative margin
(``>= -band``) moves the ramp into the object: ``margin = -band/2`` centres it on the surface,
so that the force model's ``∫ s K dd`` equals ``K d`` once the tool is ``band/2`` inside (no
force predicted before the real contact on average, none at all above ``band/2``). The
defaults (:data:`DEFAULT_MARGIN_M`, :data:`DEFAULT_BAND_M`) are the tuned ones of the paper's
force scenarios.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from mpic._checks import finite_array, number
from mpic.robot.so3 import frame_from_normal, unit_normal

__all__ = [
    "DEFAULT_BAND_M",
    "DEFAULT_MARGIN_M",
    "DEFAULT_STIFFNESS_N_M",
    "Plane",
    "contact_indicator",
    "plane_depth",
]

#: The indicator's ramp: 1 mm wide, centred on the surface (the force scenarios' tuning:
#: a 20 mm band from 1 mm outside made the prediction press before it touched).
DEFAULT_BAND_M = 1e-3
DEFAULT_MARGIN_M = -0.5e-3
#: The paper's foam [N/m].
DEFAULT_STIFFNESS_N_M = 500.0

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


def _stiffness(value) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == ():
        k = number("stiffness", float(arr), lo=0.0, allow_inf=True, unit="N/m")
        arr = np.array([0.0, 0.0, k, 0.0, 0.0, 0.0])
    if arr.shape != (6,) or np.any(np.isnan(arr)) or np.any(arr < 0):
        raise ValueError(f"stiffness: expected the normal stiffness >= 0 N/m or the task-frame "
                         f"diagonal (6,) >= 0 [N/m, N*m/rad] (inf = rigid), got {value!r}")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Plane:
    """A contact plane (17): geometry, task frame, stiffness and the prediction's indicator.

    Parameters
    ----------
    point : (3,) array
        A point on the surface, world frame [m].
    normal : (3,) array
        Outward normal, world frame (normalised here).
    stiffness : float or (6,) array
        The normal stiffness [N/m] (task-frame z; the other entries 0), or the task-frame
        diagonal of K_e (6,) [N/m, N*m/rad]; ``>= 0``, ``inf`` = rigid. Default 500 N/m.
    margin, band : float
        The contact indicator (module docstring) [m]: ``band > 0``, ``margin >= -band``.
    x_axis : (3,) array, optional
        A hint for the task frame's x axis (projected onto the plane) instead of the
        convention of :func:`~mpic.robot.so3.frame_from_normal`.

    Attributes
    ----------
    R_world_obj : (3, 3) array
        The task frame in the world frame, z = ``normal``.
    """

    point: np.ndarray
    normal: np.ndarray
    stiffness: np.ndarray = DEFAULT_STIFFNESS_N_M
    margin: float = DEFAULT_MARGIN_M
    band: float = DEFAULT_BAND_M
    x_axis: np.ndarray | None = None
    R_world_obj: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "point", finite_array("point", self.point, (3,), frozen=True))
        n = unit_normal("normal", self.normal)
        object.__setattr__(self, "normal", n)
        object.__setattr__(self, "stiffness", _stiffness(self.stiffness))
        band = number("band", self.band, lo=0.0, lo_open=True, unit="m")
        margin = float(self.margin)
        if not (np.isfinite(margin) and margin >= -band):
            raise ValueError(f"margin: expected a finite value >= -band = {-band:.6g} m, "
                             f"got {self.margin!r}")
        object.__setattr__(self, "band", band)
        object.__setattr__(self, "margin", margin)
        if self.x_axis is not None:
            object.__setattr__(self, "x_axis", finite_array("x_axis", self.x_axis, (3,),
                                                            frozen=True))
        R = frame_from_normal(n, self.x_axis)
        R.setflags(write=False)
        object.__setattr__(self, "R_world_obj", R)

    @property
    def normal_stiffness(self) -> float:
        """The stiffness along the normal [N/m] (``inf`` = rigid)."""
        return float(self.stiffness[2])

    @property
    def K_e(self) -> np.ndarray:
        """The stiffness matrix (6, 6) in the task frame [N/m, N*m/rad]."""
        return np.diag(self.stiffness)

    def depth(self, p) -> float:
        """Penetration depth [m] of the point ``p`` (3,) (world frame), positive inside."""
        p = finite_array("p", p, (3,))
        pt, n = self.point, self.normal
        return float(plane_depth(p[0], p[1], p[2], pt[0], pt[1], pt[2], n[0], n[1], n[2]))

    def indicator(self, p) -> tuple[float, float]:
        """The contact indicator at the point ``p`` (3,): ``(s, ds/ddepth)`` [1, 1/m]."""
        return contact_indicator(self.depth(p), self.margin, self.band)

    def moved_to(self, point) -> Plane:
        """The same plane through another ``point`` (3,) [m] (e.g. an estimated surface)."""
        return Plane(point, self.normal, self.stiffness, self.margin, self.band, self.x_axis)

    def with_stiffness(self, stiffness) -> Plane:
        """The same plane with another ``stiffness`` (a float: the normal one, or (6,))."""
        return Plane(self.point, self.normal, stiffness, self.margin, self.band, self.x_axis)
