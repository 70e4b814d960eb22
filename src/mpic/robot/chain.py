"""Serial chains of revolute joints: the immutable description the kinematic kernels read.

A chain is stored the way the kernels want it: for every joint i a constant homogeneous
transform ``joint_transforms[i]`` from the previous joint's frame (the base frame for i = 0) to
joint i's frame *before* its rotation, then a rotation by q_i about that frame's local z axis.
Both modified Denavit-Hartenberg tables and URDF-style joint origins/axes reduce to this form
(:meth:`SerialChain.from_modified_dh`, :meth:`SerialChain.from_joint_origins`). The tool frame is
``flange_transform @ tool.transform`` after the last joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from mpic._checks import finite_array as _as_array
from mpic._checks import number, rotation_matrix
from mpic.robot import panda as _panda
from mpic.robot.inertia import LinkInertia
from mpic.so3 import rot_x, rot_z, rpy_to_matrix


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(arr, dtype=np.float64).copy()
    arr.setflags(write=False)
    return arr


def homogeneous(R=None, t=None) -> np.ndarray:
    """4x4 homogeneous transform from a rotation (3,3) and a translation (3,) [m]."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


@dataclass(frozen=True)
class Tool:
    """A rigid tool on the flange: its frame (the point controlled and in contact) and inertia.

    Parameters
    ----------
    name : str
        Label, e.g. ``"pushing_tip"``.
    translation : (3,) array
        Tool-frame origin in the flange frame [m].
    rotation : (3, 3) array
        Orientation of the tool frame in the flange frame.
    mass : float
        Tool mass [kg] (0 for none).
    com : (3,) array
        Tool centre of mass in the flange frame [m].
    tip_radius : float
        Radius of the spherical contact tip [m]; the tool frame sits on the sphere's surface,
        at its far end along the tool z axis (0 for no collision tip).
    """

    name: str
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tip_radius: float = 0.0

    def __post_init__(self):
        object.__setattr__(
            self, "translation", _frozen(_as_array("translation", self.translation, (3,)))
        )
        R = _as_array("rotation", self.rotation, (3, 3))
        rotation_matrix("rotation", R, tol=1e-9)
        object.__setattr__(self, "rotation", _frozen(R))
        object.__setattr__(self, "com", _frozen(_as_array("com", self.com, (3,))))
        number("mass", self.mass, lo=0.0, unit="kg")
        number("tip_radius", self.tip_radius, lo=0.0, unit="m")

    @property
    def transform(self) -> np.ndarray:
        """Flange -> tool homogeneous transform (4, 4)."""
        return homogeneous(self.rotation, self.translation)

    @classmethod
    def flange(cls) -> Tool:
        """No tool: the tool frame is the flange frame."""
        return cls("flange")

    @classmethod
    def pushing_tip(cls, length: float = 0.10, tip_radius: float = 0.01, mass: float = 0.1) -> Tool:
        """A rod along the flange z axis ending in a sphere: the force scenarios' tool.

        ``length`` [m] is flange to the outermost point of the tip sphere (the tool frame).
        """
        return cls(
            "pushing_tip",
            translation=[0.0, 0.0, length],
            mass=mass,
            com=[0.0, 0.0, length / 2],
            tip_radius=tip_radius,
        )

    @classmethod
    def chalk(cls, length: float = 0.12, tip_radius: float = 0.005, mass: float = 0.15) -> Tool:
        """A chalk holder along the flange z axis: the chalk scenario's tool."""
        return cls(
            "chalk",
            translation=[0.0, 0.0, length],
            mass=mass,
            com=[0.0, 0.0, length / 2],
            tip_radius=tip_radius,
        )


@dataclass(frozen=True)
class SerialChain:
    """An n-joint revolute serial chain with limits and a tool.

    Parameters
    ----------
    name : str
        Label.
    joint_transforms : (n, 4, 4) array
        Constant transform from frame i-1 (base for i = 0) to joint i's frame before its
        rotation about the local z axis by q_i.
    flange_transform : (4, 4) array
        Constant transform from the last joint's frame to the flange.
    tool : Tool
        The tool on the flange.
    q_min, q_max : (n,) arrays
        Joint position limits [rad], q_min < q_max.
    dq_max : (n,) array
        Joint velocity limits [rad/s], > 0.
    tau_max : (n,) array
        Joint torque limits [N*m], > 0.
    base_transform : (4, 4) array
        World -> chain base transform (identity by default).
    ddq_max : (n,) array or None
        Joint acceleration limits [rad/s^2], > 0; None = unknown.
    dddq_max : (n,) array or None
        Joint jerk limits [rad/s^3], > 0; None = unknown.
    inertia : LinkInertia or None
        The n moving links' masses, centres of mass and inertia tensors in the link frames
        (joint i's frame after its rotation); None = unknown. The simulator builds its plant
        from it (:func:`mpic.sim.build_mjcf`).
    default_kp, default_kd : (n,) arrays or None
        Default joint PD gains of eq. (5) for this arm [N*m/rad, N*m*s/rad], > 0; None = none
        given. The plant and the robot bridge use them unless told otherwise.
    q_ready : (n,) array or None
        A comfortable configuration of this arm inside its limits (elbow bent, away from
        singularities) [rad]: where the simulator rests by default and where the scenarios'
        inverse kinematics starts (:meth:`ready_configuration`); None: the middle of the joint
        range.

    The rate limits (``dq_max``, ``ddq_max``, ``dddq_max``) are those a command stream must
    respect at every sample (libfranka checks finite differences of consecutive commands);
    :meth:`rate_limits` returns all three or names the missing one.
    """

    name: str
    joint_transforms: np.ndarray
    flange_transform: np.ndarray
    tool: Tool
    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray
    tau_max: np.ndarray
    base_transform: np.ndarray = field(default_factory=lambda: np.eye(4))
    ddq_max: np.ndarray | None = None
    dddq_max: np.ndarray | None = None
    inertia: LinkInertia | None = None
    default_kp: np.ndarray | None = None
    default_kd: np.ndarray | None = None
    q_ready: np.ndarray | None = None

    def __post_init__(self):
        Tj = np.asarray(self.joint_transforms, dtype=float)
        if Tj.ndim != 3 or Tj.shape[1:] != (4, 4) or Tj.shape[0] < 1:
            raise ValueError(
                f"joint_transforms: expected shape (n, 4, 4) with n >= 1, got {Tj.shape}"
            )
        n = Tj.shape[0]
        _as_array("joint_transforms", Tj, (n, 4, 4))
        for i in range(n):
            rotation_matrix(f"joint_transforms[{i}][:3, :3]", Tj[i, :3, :3], tol=1e-9)
        object.__setattr__(self, "joint_transforms", _frozen(Tj))
        for name in ("flange_transform", "base_transform"):
            T = _as_array(name, getattr(self, name), (4, 4))
            rotation_matrix(f"{name}[:3, :3]", T[:3, :3], tol=1e-9)
            object.__setattr__(self, name, _frozen(T))
        if not isinstance(self.tool, Tool):
            raise ValueError(f"tool: expected a Tool, got {type(self.tool).__name__}")
        for name, unit in (("q_min", "rad"), ("q_max", "rad")):
            object.__setattr__(self, name, _frozen(_as_array(name, getattr(self, name), (n,),
                                                             unit=unit)))
        if np.any(self.q_min >= self.q_max):  # inline: cross-field
            raise ValueError(
                f"q_min, q_max: expected q_min < q_max, got {self.q_min} and {self.q_max}"
            )
        for name, unit in (("dq_max", "rad/s"), ("tau_max", "N*m"), ("ddq_max", "rad/s^2"),
                           ("dddq_max", "rad/s^3"), ("default_kp", "N*m/rad"),
                           ("default_kd", "N*m*s/rad")):
            if getattr(self, name) is not None or name in ("dq_max", "tau_max"):  # required
                object.__setattr__(self, name, _frozen(_as_array(
                    name, getattr(self, name), (n,), positive=True, unit=unit)))
        if (self.default_kp is None) != (self.default_kd is None):
            raise ValueError("default_kp, default_kd: expected both or neither")
        if self.inertia is not None:
            if not isinstance(self.inertia, LinkInertia):
                raise ValueError(
                    f"inertia: expected a LinkInertia or None, got {type(self.inertia).__name__}"
                )
            if self.inertia.n != n:
                raise ValueError(f"inertia: expected {n} links, got {self.inertia.n}")
        if self.q_ready is not None:
            object.__setattr__(self, "q_ready", _frozen(self.check_q(self.q_ready, "q_ready")))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.joint_transforms.shape[0]

    @property
    def tool_transform(self) -> np.ndarray:
        """Last joint frame -> tool frame (4, 4): flange transform then the tool's."""
        return self.flange_transform @ self.tool.transform

    def with_tool(self, tool: Tool) -> SerialChain:
        """The same chain (limits, inertia, gains) with another tool."""
        return replace(self, tool=tool)

    def default_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """``(kp [N*m/rad], kd [N*m*s/rad])``, each (n,): this arm's default PD gains.

        Raises
        ------
        ValueError
            If the chain has none (built without ``default_kp``/``default_kd``).
        """
        if self.default_kp is None:
            raise ValueError(
                f"default_kp, default_kd: chain {self.name!r} has no default PD gains; give "
                "them when building it or pass kp, kd explicitly"
            )
        return self.default_kp, self.default_kd

    def ready_configuration(self) -> np.ndarray:
        """``q_ready`` (n,) [rad], or the middle of the joint range if the chain has none."""
        if self.q_ready is not None:
            return self.q_ready.copy()
        return 0.5 * (self.q_min + self.q_max)

    def rate_limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(dq_max [rad/s], ddq_max [rad/s^2], dddq_max [rad/s^3])``, each (n,).

        Raises
        ------
        ValueError
            Naming the limit that is unknown (None) for this chain.
        """
        for name, what in (("ddq_max", "acceleration [rad/s^2]"), ("dddq_max", "jerk [rad/s^3]")):
            if getattr(self, name) is None:
                raise ValueError(
                    f"{name}: chain {self.name!r} has no joint {what} limits (None = unknown); "
                    f"give {name}= when building it"
                )
        return self.dq_max, self.ddq_max, self.dddq_max

    def check_q(self, q, name: str = "q", limits: bool = True) -> np.ndarray:
        """Validate a joint vector: shape (n,), finite, inside [q_min, q_max] if ``limits``."""
        arr = _as_array(name, q, (self.n,))
        if limits:
            bad = np.flatnonzero((arr < self.q_min) | (arr > self.q_max))
            if bad.size:
                i = int(bad[0])
                raise ValueError(
                    f"{name}[{i}] = {arr[i]:.6g} rad is outside the joint limits "
                    f"[{self.q_min[i]:.6g}, {self.q_max[i]:.6g}] rad"
                )
        return arr

    @classmethod
    def from_modified_dh(
        cls,
        name,
        a,
        d,
        alpha,
        theta_offset,
        *,
        flange_transform,
        tool,
        q_min,
        q_max,
        dq_max,
        tau_max,
        base_transform=None,
        ddq_max=None,
        dddq_max=None,
        inertia=None,
        default_kp=None,
        default_kd=None,
    ) -> SerialChain:
        """Build from a modified DH table (Craig): T_i = RotX(alpha_{i-1}) TransX(a_{i-1})
        RotZ(theta_i) TransZ(d_i), theta_i = q_i + theta_offset_i. Lengths in m, angles in rad.
        ``ddq_max`` [rad/s^2] and ``dddq_max`` [rad/s^3] (n,), ``inertia`` (in the
        modified-DH link frames, which are the chain's) and the default gains are optional."""
        a, d, alpha, off = (np.asarray(v, dtype=float) for v in (a, d, alpha, theta_offset))
        n = a.shape[0]
        for nm, v in (("a", a), ("d", d), ("alpha", alpha), ("theta_offset", off)):
            _as_array(nm, v, (n,))
        Tj = np.empty((n, 4, 4))
        for i in range(n):
            # RotZ(q) commutes with TransZ(d) and RotZ(offset): fold both into the constant part.
            Tj[i] = homogeneous(rot_x(alpha[i]), [a[i], 0.0, 0.0]) @ homogeneous(
                rot_z(off[i]), [0.0, 0.0, d[i]]
            )
        return cls(
            name,
            Tj,
            flange_transform,
            tool,
            q_min,
            q_max,
            dq_max,
            tau_max,
            np.eye(4) if base_transform is None else base_transform,
            ddq_max=ddq_max,
            dddq_max=dddq_max,
            inertia=inertia,
            default_kp=default_kp,
            default_kd=default_kd,
        )

    @classmethod
    def from_joint_origins(
        cls,
        name,
        xyz,
        rpy,
        axis,
        *,
        flange_transform,
        tool,
        q_min,
        q_max,
        dq_max,
        tau_max,
        base_transform=None,
        ddq_max=None,
        dddq_max=None,
        inertia=None,
        default_kp=None,
        default_kd=None,
    ) -> SerialChain:
        """Build from URDF-style joints: origin ``xyz`` [m] and ``rpy`` [rad] in the parent
        link frame, rotation ``axis`` (unit, in the joint frame). The axis is aligned with z by a
        constant rotation that is undone in the next joint's constant transform.
        ``ddq_max`` [rad/s^2] and ``dddq_max`` [rad/s^3] (n,), ``inertia`` (already in the
        chain's link frames, i.e. after the axis alignment) and the default gains are optional."""
        xyz, rpy, axis = (np.asarray(v, dtype=float) for v in (xyz, rpy, axis))
        n = xyz.shape[0]
        _as_array("xyz", xyz, (n, 3))
        _as_array("rpy", rpy, (n, 3))
        _as_array("axis", axis, (n, 3))
        Tj = np.empty((n, 4, 4))
        undo = np.eye(4)
        for i in range(n):
            k = axis[i] / np.linalg.norm(axis[i])
            A = _align_z_to(k)
            Tj[i] = undo @ homogeneous(rpy_to_matrix(rpy[i]), xyz[i]) @ homogeneous(A)
            undo = homogeneous(A.T)
        return cls(
            name,
            Tj,
            undo @ np.asarray(flange_transform, dtype=float),
            tool,
            q_min,
            q_max,
            dq_max,
            tau_max,
            np.eye(4) if base_transform is None else base_transform,
            ddq_max=ddq_max,
            dddq_max=dddq_max,
            inertia=inertia,
            default_kp=default_kp,
            default_kd=default_kd,
        )

    @classmethod
    def from_urdf(cls, path, base_link: str, tip_link: str, *, tool: Tool | None = None,
                  name: str | None = None, require_inertia: bool = True, **limits
                  ) -> SerialChain:
        """The chain from ``base_link`` to ``tip_link`` of a URDF file (parsed with the standard
        library's XML parser; see :func:`mpic.robot.loaders.chain_from_urdf` for what is read,
        what is refused and the keyword overrides ``limits``)."""
        from mpic.robot.loaders import chain_from_urdf

        return chain_from_urdf(path, base_link, tip_link, tool=tool, name=name,
                               require_inertia=require_inertia, **limits)

    @classmethod
    def from_mjcf(cls, path, base_body: str, tip_body: str, *, tool: Tool | None = None,
                  name: str | None = None, require_inertia: bool = True, **limits
                  ) -> SerialChain:
        """The chain from ``base_body`` to ``tip_body`` of an MJCF file (compiled by MuJoCo,
        imported only inside this call; see :func:`mpic.robot.loaders.chain_from_mjcf`)."""
        from mpic.robot.loaders import chain_from_mjcf

        return chain_from_mjcf(path, base_body, tip_body, tool=tool, name=name,
                               require_inertia=require_inertia, **limits)


def _align_z_to(k: np.ndarray) -> np.ndarray:
    """A rotation A with A @ e_z = k (unit vector k)."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, k)
    s, c = np.linalg.norm(v), float(z @ k)
    if s < 1e-12:
        return np.eye(3) if c > 0 else rot_x(np.pi)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx * ((1 - c) / s**2)


def panda(tool: Tool | None = None) -> SerialChain:
    """The Franka Emika Panda (parameters in :mod:`mpic.robot.panda`) with ``tool`` on its flange
    (default: :meth:`Tool.pushing_tip`)."""
    return _franka_dh(
        "panda", Tool.pushing_tip() if tool is None else tool, _panda.Q_MIN, _panda.Q_MAX,
        _panda.DQ_MAX, _panda.DDQ_MAX, _panda.DDDQ_MAX, _panda.KP, _panda.KD)


def fr3(tool: Tool | None = None) -> SerialChain:
    """The Franka Research 3: the Panda's kinematics (Franka publishes the same DH table for
    both) with the FR3's own limits (:mod:`mpic.robot.panda`, ``FR3_*``), the Panda's link
    inertias (Franka publishes none for the FR3; see the module) and gains for a real 1 kHz
    torque loop with its delay (``FR3_KP``, ``FR3_KD``). Default tool: the flange."""
    return _franka_dh(
        "fr3", Tool.flange() if tool is None else tool, _panda.FR3_Q_MIN, _panda.FR3_Q_MAX,
        _panda.FR3_DQ_MAX, _panda.FR3_DDQ_MAX, _panda.FR3_DDDQ_MAX, _panda.FR3_KP,
        _panda.FR3_KD)


def _franka_dh(name, tool, q_min, q_max, dq_max, ddq_max, dddq_max, kp, kd) -> SerialChain:
    """Franka's DH table (one for the Panda and the FR3), the Panda's link inertias, the given
    limits and default gains, and Franka's ready pose."""
    chain = SerialChain.from_modified_dh(
        name,
        _panda.DH_A,
        _panda.DH_D,
        _panda.DH_ALPHA,
        _panda.DH_THETA_OFFSET,
        flange_transform=homogeneous(t=[0.0, 0.0, _panda.FLANGE_D]),
        tool=tool,
        q_min=q_min,
        q_max=q_max,
        dq_max=dq_max,
        tau_max=_panda.TAU_MAX,
        ddq_max=ddq_max,
        dddq_max=dddq_max,
        inertia=LinkInertia(_panda.LINK_MASS, _panda.LINK_COM, _panda.LINK_INERTIA),
        default_kp=kp,
        default_kd=kd,
    )
    return replace(chain, q_ready=_panda.Q_READY)


#: The in-tree robot description files (package data).
DATA_DIR = Path(__file__).resolve().parent / "data"

#: iiwa 14 joint acceleration limits [rad/s^2]: KUKA publishes none; these are the measured
#: maxima (C. Larsen, "Including a Collaborative Robot in Digital Twin Manufacturing Systems",
#: MSc thesis, Chalmers 2019, Table 4) that Drake's iiwa model also uses. Jerk: unknown (None).
IIWA14_DDQ_MAX = np.array([8.57, 8.57, 8.74, 11.36, 12.23, 15.72, 15.72])
#: iiwa 14 joint jerk limits [rad/s^3]: KUKA publishes none. ASSUMED, not the maker's: 500 times
#: the acceleration limits, the ratio of every joint of Franka's published limits
#: (:mod:`mpic.robot.panda`: 7500 / 15, ...), so that the 1 kHz command stream
#: (:class:`mpic.control.stream.CommandStream`) has a jerk bound to shape the commands with.
IIWA14_DDDQ_MAX = 500.0 * IIWA14_DDQ_MAX
#: UR5e joint acceleration [rad/s^2] and jerk [rad/s^3] limits: Universal Robots publishes
#: neither (only the joint speeds, in the URDF). ASSUMED, not the maker's: the FR3's published
#: 10 rad/s^2 and 5000 rad/s^3 for every joint (:mod:`mpic.robot.panda`, ``FR3_*``), a
#: collaborative arm of the same class, so that the command stream has bounds to shape with.
UR5E_DDQ_MAX = np.full(6, 10.0)
UR5E_DDDQ_MAX = np.full(6, 5000.0)
#: Default PD gains [N*m/rad], [N*m*s/rad] for the iiwa 14 and the UR5e, by the rule the Panda's
#: follow (:mod:`mpic.sim.plant`): D / K_P ~ 0.27-0.3 s, D^2 / (4 K_P M_ii) >= 3.3 at a
#: reference pose with the simulator's 0.1 kg*m^2 armature (tests/robot/test_loaders.py), and
#: D * 0.5 rad/s well inside the torque limits. Makers' controllers are not joint PD loops: these
#: are starting points for mpic's model (7), not the makers' numbers.
IIWA14_KP = np.array([600.0, 600.0, 300.0, 300.0, 50.0, 50.0, 50.0])
IIWA14_KD = np.array([180.0, 180.0, 80.0, 80.0, 10.0, 10.0, 10.0])
UR5E_KP = np.array([400.0, 400.0, 300.0, 50.0, 50.0, 50.0])
UR5E_KD = np.array([120.0, 120.0, 80.0, 10.0, 10.0, 10.0])
#: Reference poses of the gain rule [rad] (elbow bent, away from singularities), also the arms'
#: ready configurations (``q_ready``).
IIWA14_Q_REF = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])
UR5E_Q_REF = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])


def iiwa14(tool: Tool | None = None) -> SerialChain:
    """The KUKA LBR iiwa 14 R820 from ``data/iiwa14.urdf`` (sources cited in the file), base
    ``iiwa_link_0`` to the media-flange-less flange ``iiwa_link_ee``. Default tool: the flange."""
    from mpic.robot.loaders import chain_from_urdf

    chain = chain_from_urdf(DATA_DIR / "iiwa14.urdf", "iiwa_link_0", "iiwa_link_ee",
                            tool=Tool.flange() if tool is None else tool, name="iiwa14",
                            ddq_max=IIWA14_DDQ_MAX, dddq_max=IIWA14_DDDQ_MAX,
                            default_kp=IIWA14_KP, default_kd=IIWA14_KD)
    return replace(chain, q_ready=IIWA14_Q_REF)


def ur5e(tool: Tool | None = None) -> SerialChain:
    """The Universal Robots UR5e from ``data/ur5e.urdf`` (UR's published DH parameters, masses
    and centres of mass, cited in the file), ``base_link`` to the tool flange ``tool0``.
    Default tool: the flange."""
    from mpic.robot.loaders import chain_from_urdf

    chain = chain_from_urdf(DATA_DIR / "ur5e.urdf", "base_link", "tool0",
                            tool=Tool.flange() if tool is None else tool, name="ur5e",
                            ddq_max=UR5E_DDQ_MAX, dddq_max=UR5E_DDDQ_MAX,
                            default_kp=UR5E_KP, default_kd=UR5E_KD)
    return replace(chain, q_ready=UR5E_Q_REF)


#: The in-tree arms by the name ``robot.model`` gives them: ``factory(tool) -> SerialChain``.
MODELS = {"panda": panda, "iiwa14": iiwa14, "ur5e": ur5e, "fr3": fr3}
