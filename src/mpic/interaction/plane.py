r"""The contact geometry of the paper's eq. (17): a plane with a task frame, a stiffness and the
smooth contact indicator the prediction uses.

One :class:`Plane` describes a contact surface everywhere: the simulator's surfaces expose
theirs (``FoamBlock.plane``, ``RigidSurface.plane``), the MPC's contact model
(:class:`mpic.control.ContactModel`) and its OCP (:class:`mpic.ocp.InteractionOCP`) take one,
and the scenario runner builds one from ``environment.*`` and ``model.*``.

Conventions
-----------
* The object fills the half-space ``(p - point) . normal < 0``; the *penetration depth*
  ``d = -(p - point) . normal`` [m] is positive inside
  (:func:`mpic.interaction.indicator.plane_depth`, ``dd/dp = -normal``).
* The task frame ``R_world_obj`` (3, 3) has z along the outward normal and x, y by the one
  convention of :func:`mpic.so3.frame_from_normal`.
* The plane the tool point meets: a spherical tip touches a surface it is tilted against
  before its tool point does (:func:`tip_clearance`).
* ``stiffness`` is the diagonal of ``K_e`` in the task frame, [N/m, N/m, N/m, N*m/rad,
  N*m/rad, N*m/rad]; a frictionless surface has only the normal (z) entry; ``inf`` = rigid.

Contact indicator of the prediction (:func:`mpic.interaction.indicator.contact_indicator`)
------------------------------------------------------------------------------------------
A hard switch ``K_e = 0 / K_e > 0`` has no useful gradient, so the prediction uses a C1
smoothstep ``s(d)`` in [0, 1]: ``s = 1`` once the predicted tool point is within ``margin``
[m] of the surface or inside it (``d >= -margin``), ``s = 0`` farther out than ``margin +
band``, in between ``3r^2 - 2r^3`` with ``r = (d + margin + band) / band``. A negative margin
(``>= -band``) moves the ramp into the object: ``margin = -band/2`` centres it on the surface,
so that the force model's ``∫ s K dd`` equals ``K d`` once the tool is ``band/2`` inside (no
force predicted before the real contact on average, none at all above ``band/2``). The
defaults (:data:`DEFAULT_MARGIN_M`, :data:`DEFAULT_BAND_M`) are the tuned ones of the paper's
force scenarios. This module imports no numba (the scenario configuration takes its defaults
from here); the compiled kernels are in :mod:`mpic.interaction.indicator`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mpic._checks import finite_array, number
from mpic.so3 import frame_from_normal, unit_normal

__all__ = ["DEFAULT_BAND_M", "DEFAULT_MARGIN_M", "DEFAULT_STIFFNESS_N_M", "Plane", "tip_clearance"]

#: The indicator's ramp: 1 mm wide, centred on the surface (the force scenarios' tuning:
#: a 20 mm band from 1 mm outside made the prediction press before it touched).
DEFAULT_BAND_M = 1e-3
DEFAULT_MARGIN_M = -0.5e-3
#: The paper's foam [N/m].
DEFAULT_STIFFNESS_N_M = 500.0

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
        convention of :func:`~mpic.so3.frame_from_normal`.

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
        from mpic.interaction.indicator import plane_depth  # numba, imported when used

        p = finite_array("p", p, (3,))
        pt, n = self.point, self.normal
        return float(plane_depth(p[0], p[1], p[2], pt[0], pt[1], pt[2], n[0], n[1], n[2]))

    def indicator(self, p) -> tuple[float, float]:
        """The contact indicator at the point ``p`` (3,): ``(s, ds/ddepth)`` [1, 1/m]."""
        from mpic.interaction.indicator import contact_indicator  # numba, imported when used

        return contact_indicator(self.depth(p), self.margin, self.band)


def tip_clearance(tip_radius: float, tool_axis, normal) -> float:
    """How far above a plane [m], along its outward ``normal``, the tool point of a spherical
    tip lies when the sphere touches the plane: ``r (1 + z . n)``.

    The tool point sits on the sphere's surface at its far end along the tool z axis ``z``
    (:class:`mpic.robot.chain.Tool`: centre ``o = p - r z``); the sphere touches when
    ``(o - point) . n = r``, i.e. ``(p - point) . n = r (1 + z . n)``. Pointing straight into
    the plane (``z = -n``) that is exactly 0; tilted by θ against it, ``r (1 - cos θ)``
    (the force tasks' 10 mm tip on a plane tilted by 15 deg: 0.34 mm, so a contact model of the
    tool point on the plane itself meets the surface 0.34 mm late).

    Parameters
    ----------
    tip_radius : float
        Radius r of the tip sphere [m], >= 0 (0: a point tip, clearance 0).
    tool_axis : (3,) array
        The tool z axis in the world frame (normalised here).
    normal : (3,) array
        The plane's outward normal (normalised here).
    """
    r = number("tip_radius", tip_radius, lo=0.0, unit="m")
    z = unit_normal("tool_axis", tool_axis)
    n = unit_normal("normal", normal)
    return float(r * (1.0 + float(z @ n)))
