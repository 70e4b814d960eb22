"""Environments the simulated robot touches: a spring-loaded foam block and rigid surfaces.

Every environment is a frozen dataclass in SI units that knows

* its task frame ``R_world_obj`` (3, 3): the columns are the object's x, y, z axes in the world
  frame, z along the outward surface normal (the frame of the paper's eq. (13));
* ``task_stiffness`` (6,): the diagonal stiffness the MPC would model in that frame,
  [N/m, N/m, N/m, N*m/rad, N*m/rad, N*m/rad] (``inf`` along the normal of a rigid surface);
* its MJCF fragment (:meth:`mjcf`), written into the world body by :mod:`mpic.sim.mjcf`.

Contacts: the only contacts in the model are explicit MJCF ``<pair>`` elements between the tool
tip and each environment geom (:meth:`contact_pairs`), carrying the environment's friction,
``solref``/``solimp`` and a separate ``solreffriction``. The friction cone is elliptic (set
model-wide in :mod:`mpic.sim.mjcf`).

Why a separate friction reference: with MuJoCo's soft contacts at a 1 ms step, a *sliding*
contact whose friction rows use the same stiff reference as the normal row is repulsive: the
solver raises the normal force so that friction can stop the slip in one step, and the tip
bounces (measured: a sphere sliding at 0.12 m/s was in contact 37 % of the steps; the Panda's
chalk tip saw 1 ms pulses of 110 N between 10-30 ms gaps). A friction time constant of 0.1 s
keeps the sliding contact closed (100 % of the steps) with tangential / normal = mu exactly; the
price is MuJoCo's regularised stiction: under a tangential load below the limit the contact
creeps (about 9 mm/s for a 3 kg body at a third of the limit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpic._checks import finite_array, number
from mpic.interaction.plane import Plane
from mpic.so3 import frame_from_normal, matrix_to_quat, unit_normal

#: Stiff contact: time constant 4 ms, critically damped, impedance 0.9 -> 0.95 over 1 mm of
#: penetration. A 2 ms time constant (MuJoCo's minimum at a 1 ms step) with impedance 0.99
#: made a sliding frictional contact chatter (contact on/off, force std ~ 4 N at 7 N mean);
#: this setting is smooth (std 0.01 N) and still penetrates < 0.05 mm at 10 N (tested).
STIFF_SOLREF = (0.004, 1.0)
STIFF_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
#: Friction rows' reference (module docstring): time constant 0.1 s, critically damped.
FRICTION_SOLREF = (0.1, 1.0)


def _vec(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    return finite_array(name, value, shape, frozen=True)


def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    return number(name, value, lo=0.0, lo_open=not allow_zero)


def _fmt(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.ravel(v))


def _pair_xml(geom: str, friction: float, solref, solimp, solreffriction) -> str:
    """An explicit contact pair tool tip <-> ``geom`` (the only contacts in the model)."""
    condim = 3 if friction > 0 else 1
    mu = max(friction, 1e-6)
    return (
        f'    <pair geom1="tool_tip" geom2="{geom}" condim="{condim}" '
        f'friction="{mu:.17g} {mu:.17g} 0.005 0.0001 0.0001" solref="{_fmt(solref)}" '
        f'solimp="{_fmt(solimp)}" solreffriction="{_fmt(solreffriction)}"/>\n'
    )


@dataclass(frozen=True)
class FoamBlock:
    """A foam block modelled as a rigid lid on a spring-loaded slide joint.

    The lid slides along the block's normal; the joint spring gives exactly the configured linear
    force law F = stiffness * x for a compression x [m] (MuJoCo's soft contact alone does not give
    a linear spring of a chosen stiffness). The lid's weight is compensated (``gravcomp``), so at
    rest it sits at the surface with zero force; the tool-lid contact itself is stiff.

    Parameters
    ----------
    surface_point : (3,) array
        Centre of the uncompressed top surface, world frame [m].
    normal : (3,) array
        Outward surface normal, world frame (normalised here); default +z.
    half_size : (2,) array
        Half extents of the lid along the task-frame x and y axes [m].
    stiffness : float
        Spring stiffness along the normal [N/m] (paper: 500).
    damping : float
        Viscous damping of the slide joint [N*s/m] (small: 0.25 of critical for the default lid
        at 500 N/m; it only keeps the free lid from ringing).
    travel : float
        Maximum compression before the slide joint's end stop [m].
    friction : float
        Coulomb friction coefficient of the lid surface (>= 0).
    lid_mass : float
        Mass of the lid [kg] (weight compensated). MuJoCo's soft contact penetrates in
        proportion to force over effective mass: with 0.05 kg the tip sank 1e-5 m/N into the
        lid (2 % of the compression at 2000 N/m), with 0.2 kg 2.5e-6 m/N (0.5 %).
    lid_thickness : float
        Thickness of the lid [m].
    solreffriction : tuple
        MuJoCo reference of the friction rows (default :data:`FRICTION_SOLREF`).
    name : str
        MJCF name prefix (unique within a plant).
    """

    surface_point: np.ndarray = (0.5, 0.0, 0.1)
    normal: np.ndarray = (0.0, 0.0, 1.0)
    half_size: np.ndarray = (0.1, 0.1)
    stiffness: float = 500.0
    damping: float = 5.0
    travel: float = 0.05
    friction: float = 0.5
    lid_mass: float = 0.2
    lid_thickness: float = 0.01
    solreffriction: tuple = FRICTION_SOLREF
    name: str = "foam"

    def __post_init__(self):
        object.__setattr__(self, "surface_point", _vec("surface_point", self.surface_point, (3,)))
        object.__setattr__(self, "normal", unit_normal("normal", self.normal))
        hs = _vec("half_size", self.half_size, (2,))
        if np.any(hs <= 0):
            raise ValueError(f"half_size: expected values > 0 m, got {hs!r}")
        object.__setattr__(self, "half_size", hs)
        object.__setattr__(self, "stiffness", _positive("stiffness", self.stiffness))
        object.__setattr__(self, "damping", _positive("damping", self.damping, allow_zero=True))
        object.__setattr__(self, "travel", _positive("travel", self.travel))
        object.__setattr__(self, "friction", _positive("friction", self.friction, True))
        object.__setattr__(self, "lid_mass", _positive("lid_mass", self.lid_mass))
        object.__setattr__(self, "lid_thickness", _positive("lid_thickness", self.lid_thickness))
        srf = _vec("solreffriction", self.solreffriction, (2,))
        object.__setattr__(self, "solreffriction", tuple(float(x) for x in srf))
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise ValueError(f"name: expected an identifier string, got {self.name!r}")

    @property
    def R_world_obj(self) -> np.ndarray:
        """Task frame (3, 3), z along the outward normal
        (:func:`mpic.so3.frame_from_normal`)."""
        return frame_from_normal(self.normal)

    @property
    def plane(self) -> Plane:
        """The contact plane (17): the uncompressed surface, ``stiffness`` along the normal."""
        return Plane(self.surface_point, self.normal, stiffness=self.stiffness)

    @property
    def task_stiffness(self) -> np.ndarray:
        """Diagonal stiffness in the task frame (6,): (0, 0, k, 0, 0, 0) [N/m, N*m/rad]."""
        return self.plane.stiffness.copy()

    @property
    def contact_geoms(self) -> tuple[str, ...]:
        """Names of the geoms the tool can touch."""
        return (f"{self.name}_lid_geom",)

    def contact_pairs(self) -> str:
        """MJCF ``<pair>`` elements of the tool tip with the lid."""
        return _pair_xml(self.contact_geoms[0], self.friction, STIFF_SOLREF, STIFF_SOLIMP,
                         self.solreffriction)

    @property
    def joint_name(self) -> str:
        """Name of the lid's slide joint (its position is minus the compression [m])."""
        return f"{self.name}_slide"

    def mjcf(self) -> str:
        """MJCF fragment for the world body."""
        R = self.R_world_obj
        hx, hy = self.half_size
        t = self.lid_thickness
        base_h = max(self.travel, 0.02) / 2
        # Lid inertia: a thin box of mass lid_mass.
        m = self.lid_mass
        ixx, iyy, izz = (
            m * (hy**2 * 4 + t**2) / 12,
            m * (hx**2 * 4 + t**2) / 12,
            m * (hx**2 + hy**2) * 4 / 12,
        )
        return f"""
    <body name="{self.name}" pos="{_fmt(self.surface_point)}" quat="{_fmt(matrix_to_quat(R))}">
      <geom name="{self.name}_base" type="box" size="{hx:.17g} {hy:.17g} {base_h:.17g}"
            pos="0 0 {-(t + self.travel + base_h):.17g}" contype="0" conaffinity="0"
            rgba="0.9 0.8 0.3 0.6" group="1"/>
      <body name="{self.name}_lid" gravcomp="1">
        <joint name="{self.joint_name}" type="slide" axis="0 0 1" stiffness="{self.stiffness:.17g}"
               damping="{self.damping:.17g}" springref="0" limited="true"
               range="{-self.travel:.17g} {self.travel:.17g}"/>
        <inertial pos="0 0 {-t / 2:.17g}" mass="{m:.17g}"
                  diaginertia="{ixx:.17g} {iyy:.17g} {izz:.17g}"/>
        <geom name="{self.name}_lid_geom" type="box" size="{hx:.17g} {hy:.17g} {t / 2:.17g}"
              pos="0 0 {-t / 2:.17g}" contype="0" conaffinity="0" rgba="1.0 0.9 0.4 1"/>
      </body>
    </body>"""


@dataclass(frozen=True)
class RigidSurface:
    """A rigid flat surface (table, board, tilted plane): a static box with a stiff contact.

    Parameters
    ----------
    point : (3,) array
        Centre of the surface, world frame [m].
    normal : (3,) array
        Outward surface normal, world frame (normalised here).
    friction : float
        Coulomb friction coefficient mu (>= 0; elliptic cone).
    half_size : (2,) array
        Half extents along the task-frame x and y axes [m].
    thickness : float
        Thickness of the box behind the surface [m].
    solref, solimp, solreffriction : tuples
        MuJoCo contact parameters (default: :data:`STIFF_SOLREF`, :data:`STIFF_SOLIMP`,
        :data:`FRICTION_SOLREF`).
    name : str
        MJCF name prefix (unique within a plant).
    """

    point: np.ndarray = (0.5, 0.0, 0.0)
    normal: np.ndarray = (0.0, 0.0, 1.0)
    friction: float = 0.4
    half_size: np.ndarray = (0.4, 0.5)
    thickness: float = 0.05
    solref: tuple = STIFF_SOLREF
    solimp: tuple = STIFF_SOLIMP
    solreffriction: tuple = FRICTION_SOLREF
    name: str = "surface"

    def __post_init__(self):
        object.__setattr__(self, "point", _vec("point", self.point, (3,)))
        object.__setattr__(self, "normal", unit_normal("normal", self.normal))
        object.__setattr__(self, "friction", _positive("friction", self.friction, True))
        hs = _vec("half_size", self.half_size, (2,))
        if np.any(hs <= 0):
            raise ValueError(f"half_size: expected values > 0 m, got {hs!r}")
        object.__setattr__(self, "half_size", hs)
        object.__setattr__(self, "thickness", _positive("thickness", self.thickness))
        sr = _vec("solref", self.solref, (2,))
        si = _vec("solimp", self.solimp, (5,))
        object.__setattr__(self, "solref", tuple(float(x) for x in sr))
        object.__setattr__(self, "solimp", tuple(float(x) for x in si))
        srf = _vec("solreffriction", self.solreffriction, (2,))
        object.__setattr__(self, "solreffriction", tuple(float(x) for x in srf))
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise ValueError(f"name: expected an identifier string, got {self.name!r}")

    @classmethod
    def table(cls, height: float = 0.0, center=(0.5, 0.0), friction: float = 0.4, **kw):
        """A horizontal table top at ``height`` [m], normal +z."""
        return cls(point=(center[0], center[1], height), normal=(0, 0, 1), friction=friction,
                   name=kw.pop("name", "table"), **kw)

    @classmethod
    def board(cls, x: float = 0.5, center=(0.0, 0.9), friction: float = 0.4, **kw):
        """A vertical board in the plane x = ``x`` [m] facing the robot (normal -x); ``center``
        is its (y, z) centre [m]."""
        return cls(point=(x, center[0], center[1]), normal=(-1, 0, 0), friction=friction,
                   half_size=kw.pop("half_size", (0.4, 0.4)), name=kw.pop("name", "board"), **kw)

    @property
    def R_world_obj(self) -> np.ndarray:
        """Task frame (3, 3), z along the outward normal
        (:func:`mpic.so3.frame_from_normal`)."""
        return frame_from_normal(self.normal)

    @property
    def plane(self) -> Plane:
        """The contact plane (17): rigid (``inf`` along the normal)."""
        return Plane(self.point, self.normal, stiffness=np.inf)

    @property
    def task_stiffness(self) -> np.ndarray:
        """Diagonal stiffness in the task frame (6,): (0, 0, inf, 0, 0, 0)."""
        return self.plane.stiffness.copy()

    @property
    def contact_geoms(self) -> tuple[str, ...]:
        """Names of the geoms the tool can touch."""
        return (f"{self.name}_geom",)

    def contact_pairs(self) -> str:
        """MJCF ``<pair>`` elements of the tool tip with the surface."""
        return _pair_xml(self.contact_geoms[0], self.friction, self.solref, self.solimp,
                         self.solreffriction)

    def mjcf(self) -> str:
        """MJCF fragment for the world body."""
        R = self.R_world_obj
        hx, hy = self.half_size
        h = self.thickness / 2
        return f"""
    <body name="{self.name}" pos="{_fmt(self.point)}" quat="{_fmt(matrix_to_quat(R))}">
      <geom name="{self.name}_geom" type="box" size="{hx:.17g} {hy:.17g} {h:.17g}"
            pos="0 0 {-h:.17g}" contype="0" conaffinity="0" rgba="0.55 0.45 0.35 1"/>
    </body>"""


Environment = FoamBlock | RigidSurface
