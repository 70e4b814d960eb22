"""Declarative scenario configs: frozen dataclasses that round-trip exactly through TOML.

A :class:`ScenarioConfig` holds everything that defines one closed-loop run: the robot and its
PD gains, the environment the simulator builds, the sensing, what the MPC assumes about the
contact, the MPC's weights, constraints and options, the reference, the metrics' settings, the
duration and the seed. Every value is a plain scalar, string, bool or tuple, so a config is
hashable, printable and writes to TOML (:func:`to_toml`) and back (:func:`from_toml`) without
loss, ``inf`` included.

Every field is addressable by a dotted key -- ``environment.stiffness``, ``model.stiffness``,
``reference.force``, ``sensor.force_noise_std``, ``duration``, ``seed``, ... -- and can be
overridden from the command line (:func:`apply_overrides`, values written as TOML literals).
Each field carries its own spec (kind, length, range, unit) in its dataclass metadata; the
``__post_init__`` of every section checks and normalises its fields against it, so a config
that exists is a valid one (:func:`validate` adds the cross-field checks).

Units are SI throughout: m, rad, s, N, N/m, N*m, N*s/m.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from mpic.interaction.modes import (
    DEFAULT_CONTACT_KIND,
    DEFAULT_FORCE_RATE,
    THRESHOLD_N,
    ContactKind,
    ForceRate,
)
from mpic.interaction.plane import Plane

__all__ = [
    "RobotConfig",
    "EnvironmentConfig",
    "SensorConfig",
    "ModelConfig",
    "MPCConfig",
    "ReferenceConfig",
    "MetricsConfig",
    "SafetySection",
    "ControllerConfig",
    "ScenarioConfig",
    "SECTIONS",
    "to_toml",
    "from_toml",
    "from_dict",
    "to_dict",
    "load",
    "read_toml",
    "missing_keys",
    "field_note",
    "save",
    "apply_overrides",
    "validate",
    "config_keys",
    "describe_key",
]

#: Tool-down orientation (flange z along world -z): rotation by pi about x, row-major (9,).
TOOL_DOWN = (1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
_INF = math.inf
# Limits of the layers below, as literals so that this module imports no numba (a test pins
# each to its source):
#: mpic.ocp.problem.W_MAX: the largest cost weight (only the weights' ratios matter).
_W_MAX = 1e6
#: mpic.ocp.problem.N_HOR_MIN: at least two grid intervals on the horizon.
_N_HOR_MIN = 3
#: SolverOptions' penalty_max and line_search_min (the runner keeps the solver's defaults).
_PENALTY_MAX = 1e6
_LINE_SEARCH_MIN = 1e-10


def _default(cls, name: str):
    """The default of the dataclass ``cls``'s field ``name``: a configuration default that is a
    library default is read from its one source (numba-free modules only)."""
    return cls.__dataclass_fields__[name].default


#: mpic.sim.environments.FoamBlock.travel: the foam's largest compression [m].
_FOAM_TRAVEL = 0.05


# --------------------------------------------------------------------------------------------
# Field specs
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Spec:
    """How one field is checked: its kind, length, range and unit (for messages)."""

    kind: str  # "float" | "int" | "bool" | "str" | "vec"
    unit: str = ""
    lo: float | None = None  # lower bound
    hi: float | None = None  # upper bound
    lo_open: bool = False  # lo itself excluded
    hi_open: bool = False
    allow_inf: bool = False  # +-inf accepted (within the bounds)
    length: int | None = None  # for "vec" (None: one value per joint of the robot, any length)
    optional: bool = False  # None accepted (written to TOML by omitting the key)
    choices: tuple[str, ...] | None = None  # for "str"

    def expected(self) -> str:
        """Human-readable description of the accepted values."""
        if self.kind == "bool":
            text = "a bool (true or false)"
        elif self.kind == "str":
            text = (
                "one of " + ", ".join(repr(c) for c in self.choices)
                if self.choices
                else "a string"
            )
        else:
            rng = []
            if self.lo is not None:
                rng.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
            if self.hi is not None:
                rng.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
            what = "an integer" if self.kind == "int" else "a number"
            if rng:
                what += " " + " and ".join(rng)
            if self.unit:
                what += f" [{self.unit}]"
            if self.kind != "int":
                what += " (inf allowed)" if self.allow_inf else " (finite)"
            count = (f"{self.length} values" if self.length is not None
                     else "values, one per joint of the robot")
            text = f"a list of {count}, each {what}" if self.kind == "vec" else what
        if self.optional:
            text += ", or none"
        return text


def _fld(default, kind: str, unit: str = "", doc: str = "", **kw):
    """A dataclass field with its :class:`_Spec` (and a one-line doc) in the metadata."""
    return field(default=default, metadata={"spec": _Spec(kind, unit, **kw), "doc": doc})


def _bad(name: str, spec: _Spec, value) -> ValueError:
    return ValueError(f"{name}: expected {spec.expected()}, got {value!r}")


def _check_number(name: str, spec: _Spec, value, integer: bool) -> float | int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise _bad(name, spec, value)
    given = value
    if integer:
        if not isinstance(value, numbers.Integral):
            fv = float(value)
            if not (math.isfinite(fv) and fv == int(fv)):
                raise _bad(name, spec, value)
        value = int(value)
    else:
        value = float(value)
        if math.isnan(value) or (math.isinf(value) and not spec.allow_inf):
            raise _bad(name, spec, value)
    if spec.lo is not None and (value < spec.lo or (spec.lo_open and value == spec.lo)):
        raise _bad(name, spec, given)
    if spec.hi is not None and (value > spec.hi or (spec.hi_open and value == spec.hi)):
        raise _bad(name, spec, given)
    return value


def _check_value(name: str, spec: _Spec, value):
    """Check ``value`` against ``spec``; return it normalised (floats, tuples)."""
    if value is None:
        if spec.optional:
            return None
        raise _bad(name, spec, value)
    if spec.kind == "float":
        return _check_number(name, spec, value, integer=False)
    if spec.kind == "int":
        return _check_number(name, spec, value, integer=True)
    if spec.kind == "bool":
        if not isinstance(value, bool | np.bool_):
            raise _bad(name, spec, value)
        return bool(value)
    if spec.kind == "str":
        if not isinstance(value, str) or (spec.choices and value not in spec.choices):
            raise _bad(name, spec, value)
        return value
    if spec.kind == "vec":
        if isinstance(value, str | bytes) or not hasattr(value, "__len__"):
            raise _bad(name, spec, value)
        items = list(value)
        if spec.length is None and not items:
            raise ValueError(f"{name}: expected {spec.expected()}, got an empty list")
        if spec.length is not None and len(items) != spec.length:
            raise ValueError(
                f"{name}: expected {spec.expected()}, got {len(items)} values: {value!r}"
            )
        out = []
        elem = dataclasses.replace(spec, kind="float", optional=False)
        for i, v in enumerate(items):
            try:
                out.append(_check_number(f"{name}[{i}]", elem, v, integer=False))
            except ValueError:
                raise ValueError(
                    f"{name}[{i}]: expected {elem.expected()}, got {v!r} (in {list(items)!r})"
                ) from None
        return tuple(out)
    raise AssertionError(f"unknown spec kind {spec.kind!r}")  # pragma: no cover


class _Section:
    """Mixin: check and normalise every field against its spec after construction."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            spec = f.metadata.get("spec")
            if spec is None:
                continue
            object.__setattr__(self, f.name, _check_value(f.name, spec, getattr(self, f.name)))
        self._check()

    def _check(self) -> None:
        """Cross-field checks of the section (override)."""


def _vec_norm(v) -> float:
    return math.sqrt(sum(x * x for x in v))


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------
#: The in-tree arms ``robot.model`` names (:data:`mpic.robot.chain.MODELS`; a test pins the two).
ROBOT_MODELS = ("panda", "iiwa14", "ur5e", "fr3")


@dataclass(frozen=True)
class RobotConfig(_Section):
    """The robot, its tool, its joint PD gains (eq. (5)) and where it starts.

    The per-joint fields (``kp``, ``kd``, ``q0``, ``ik_seed``) have one value per joint of the
    robot (7 for the Panda, the iiwa 14 and the FR3, 6 for the UR5e); their length is checked
    against the robot by :func:`mpic.scenarios.runner.build_chain`.

    Parameters
    ----------
    model : {"panda", "iiwa14", "ur5e", "fr3"}
        The in-tree arm (:data:`mpic.robot.chain.MODELS`), ignored when ``urdf`` is given.
    urdf : str or None
        A URDF file of another arm (:meth:`mpic.robot.chain.SerialChain.from_urdf`), from
        ``base_link`` to ``tip_link``; a relative path is taken from the working directory.
        It must give link inertias (the simulator builds the plant from them); it gives no
        gains, so ``kp`` and ``kd`` are required with it.
    base_link, tip_link : str or None
        The URDF's base and tip (flange) links; required with ``urdf``.
    tool : {"pushing_tip", "chalk"}
        Tool on the flange (:class:`mpic.robot.chain.Tool` factories).
    tool_length : float
        Flange to the tool's contact point along the flange z axis [m], in (0, 1].
    kp : (n,) tuple or None
        Joint stiffness K_P [N*m/rad], > 0; None: the robot's default gains
        (:meth:`mpic.robot.chain.SerialChain.default_gains`).
    kd : (n,) tuple or None
        Joint damping D [N*m*s/rad], > 0 (the prediction model (7) divides by it); None: the
        robot's default.
    q0 : (n,) tuple or None
        Initial joint configuration [rad]; None: solve the inverse kinematics for
        ``start_position`` / ``start_rotation``.
    ik_seed : (n,) tuple or None
        Where that inverse kinematics starts [rad]; None: the robot's ready configuration
        (:meth:`mpic.robot.chain.SerialChain.ready_configuration`).
    start_position : (3,) tuple
        Initial tool position, world frame [m] (used when ``q0`` is None).
    start_rotation : (9,) tuple
        Initial tool orientation R_world_tool, row-major; a rotation matrix (default: tool down).
    """

    model: str = _fld("panda", "str", doc="in-tree arm (ignored with robot.urdf)",
                      choices=ROBOT_MODELS)
    urdf: str | None = _fld(None, "str", doc="URDF file of another arm (none: robot.model)",
                            optional=True)
    base_link: str | None = _fld(None, "str", doc="URDF base link (with robot.urdf)",
                                 optional=True)
    tip_link: str | None = _fld(None, "str", doc="URDF tip (flange) link (with robot.urdf)",
                                optional=True)
    tool: str = _fld("pushing_tip", "str", doc="tool on the flange",
                     choices=("pushing_tip", "chalk"))
    tool_length: float = _fld(0.10, "float", "m", "flange to contact point", lo=0.0, lo_open=True,
                              hi=1.0)
    kp: tuple | None = _fld(None, "vec", "N*m/rad", "joint stiffness K_P (none: the robot's "
                            "default)", lo=0.0, lo_open=True, optional=True)
    kd: tuple | None = _fld(None, "vec", "N*m*s/rad", "joint damping D (none: the robot's "
                            "default)", lo=0.0, lo_open=True, optional=True)
    q0: tuple | None = _fld(None, "vec", "rad", "initial joints (none: IK of start pose)",
                            optional=True)
    ik_seed: tuple | None = _fld(None, "vec", "rad", "IK seed of the start pose (none: the "
                                 "robot's ready configuration)", optional=True)
    start_position: tuple = _fld((0.5, 0.0, 0.3), "vec", "m", "initial tool position",
                                 length=3)
    start_rotation: tuple = _fld(TOOL_DOWN, "vec", "", "initial tool rotation, row-major",
                                 length=9)

    def _check(self):
        R = self.start_rotation
        rows = [R[0:3], R[3:6], R[6:9]]
        for i in range(3):
            for j in range(3):
                dot = sum(rows[i][k] * rows[j][k] for k in range(3))
                if abs(dot - (1.0 if i == j else 0.0)) > 1e-6:
                    raise ValueError(
                        f"start_rotation: expected a row-major rotation matrix (orthonormal, "
                        f"det +1), got {R!r}"
                    )
        det = (
            R[0] * (R[4] * R[8] - R[5] * R[7])
            - R[1] * (R[3] * R[8] - R[5] * R[6])
            + R[2] * (R[3] * R[7] - R[4] * R[6])
        )
        if det < 0:
            raise ValueError(f"start_rotation: expected det +1 (a rotation), got det {det:.3g}")


@dataclass(frozen=True)
class EnvironmentConfig(_Section):
    """What the simulator builds: a foam block, a rigid table, board or plane, or nothing.

    Parameters
    ----------
    kind : {"foam", "table", "board", "plane", "none"}
        ``foam``: spring-loaded lid of stiffness ``stiffness``; ``table`` / ``board`` /
        ``plane``: rigid flat surfaces; ``none``: free space.
    point : (3,) tuple
        Centre of the (uncompressed) surface, world frame [m].
    normal : (3,) tuple
        Outward surface normal, world frame (non-zero; normalised by the builder).
    stiffness : float
        Foam spring stiffness along the normal [N/m], >= 0 (ignored for rigid kinds).
    damping : float
        Foam damping along the normal [N*s/m], >= 0.
    friction : float
        Coulomb friction coefficient of the surface, >= 0.
    solref : (2,) tuple
        Rigid kinds: MuJoCo's contact time constant [s] (>= 2 physics_dt: MuJoCo silently
        raises a smaller one to that) and damping ratio of the normal row, > 0.
    solreffriction : (2,) tuple
        MuJoCo time constant [s] and damping ratio of the friction rows
        (:mod:`mpic.sim.environments`: softer than the normal row so that a sliding contact
        stays closed at a 1 ms step).
    size : (2,) tuple
        Half extents of the surface along the task-frame x and y axes [m], in (0, 10].
    tilt_deg : float
        Tilt of the surface about the world x axis [deg], in [-60, 60]: the outward normal is
        ``normal`` rotated by it (right-handed; 0: ``normal`` as given). The simulator builds
        the tilted surface and the MPC's contact model, references and task frame use it.
    """

    kind: str = _fld("foam", "str", doc="environment type",
                     choices=("foam", "table", "board", "plane", "none"))
    point: tuple = _fld((0.5, 0.0, 0.1), "vec", "m", "surface centre", length=3)
    normal: tuple = _fld((0.0, 0.0, 1.0), "vec", "", "outward surface normal", length=3)
    stiffness: float = _fld(500.0, "float", "N/m", "foam stiffness", lo=0.0, allow_inf=True)
    damping: float = _fld(2.0, "float", "N*s/m", "foam damping", lo=0.0)
    friction: float = _fld(0.4, "float", "", "Coulomb friction coefficient", lo=0.0)
    solref: tuple = _fld((0.004, 1.0), "vec", "s, 1", "rigid kinds: MuJoCo contact time "
                         "constant and damping ratio", length=2, lo=0.0, lo_open=True)
    solreffriction: tuple = _fld((0.1, 1.0), "vec", "s, 1", "MuJoCo friction-row time "
                                 "constant and damping ratio", length=2, lo=0.0, lo_open=True)
    size: tuple = _fld((0.1, 0.1), "vec", "m", "surface half extents", length=2, lo=0.0,
                       lo_open=True, hi=10.0)
    tilt_deg: float = _fld(0.0, "float", "deg", "surface tilt about world x", lo=-60.0,
                           hi=60.0)

    def _check(self):
        norm = _vec_norm(self.normal)
        if not (1e-9 <= norm < 1e150):
            raise ValueError(f"normal: expected a non-zero vector of finite length, got "
                             f"{self.normal!r}")

    def plane(self) -> Plane:
        """The real surface as a :class:`~mpic.interaction.plane.Plane`: through ``point`` with
        the unit ``normal`` (rotated by ``tilt_deg`` about the world x axis) and its task
        frame; along the normal the foam's ``stiffness``, inf for the rigid kinds, 0 for
        ``none`` (free space: the plane only names a direction)."""
        k = {"foam": self.stiffness, "none": 0.0}.get(self.kind, math.inf)
        n = np.asarray(self.normal, dtype=float)
        if self.tilt_deg != 0.0:  # rotated about the world x axis
            c, s = math.cos(math.radians(self.tilt_deg)), math.sin(math.radians(self.tilt_deg))
            n = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]) @ (n / np.linalg.norm(n))
        return Plane(self.point, n, stiffness=k)


@dataclass(frozen=True)
class SensorConfig(_Section):
    """How the external wrench is measured: momentum observer (or F/T sensor), noise, bias.

    Parameters
    ----------
    observer_gain : float
        Momentum-observer gain K_O [1/s], > 0 (time constant 1 / K_O), K_O physics_dt < 1.
    force_noise_std : float
        White noise on each wrench-estimate component [N], >= 0.
    torque_noise_std : float
        White noise on each measured joint torque [N*m], >= 0.
    force_bias : (6,) tuple
        Constant bias added to the wrench estimate [N, N*m].
    use_ft_sensor : bool
        Feed the MPC from a wrist force/torque sensor instead of the observer.
    """

    observer_gain: float = _fld(100.0, "float", "1/s", "momentum observer gain", lo=0.0,
                                lo_open=True)
    force_noise_std: float = _fld(0.0, "float", "N", "wrench noise std", lo=0.0)
    torque_noise_std: float = _fld(0.0, "float", "N*m", "joint torque noise std", lo=0.0)
    force_bias: tuple = _fld((0.0,) * 6, "vec", "N", "wrench estimate bias", length=6)
    use_ft_sensor: bool = _fld(False, "bool", doc="use a wrist F/T sensor")


@dataclass(frozen=True)
class ModelConfig(_Section):
    """What the MPC's prediction assumes about the contact (eqs. (12), (16), (17)).

    The defaults of ``contact``, ``stiffness``, ``margin``, ``band`` and ``force_rate`` are the
    library's (:class:`mpic.interaction.plane.Plane`, :mod:`mpic.interaction.modes`), read
    from there: the tuned values of the paper's force scenarios; ``epsilon`` is
    :data:`mpic.interaction.modes.THRESHOLD_N`, spread over the six directions and their
    hysteresis by :func:`mpic.control.controller.threshold_levels` as the library does. The
    robot- and sensor-dependent ones default to None, derived by the library's own rules from
    the domain sections: ``lag_s`` is
    :func:`mpic.control.controller.velocity_lag` of the plant's M(q0) along the contact
    normal, ``force_lag_s`` :func:`mpic.control.controller.observer_lag` of
    ``sensor.observer_gain``. :class:`mpic.control.InteractionMPC` takes both explicitly
    (default 0: the paper's model (7), the measurement as it is), since the controller has
    neither the inertia nor the sensing; 0 here is that default
    (``tests/scenarios/test_config.py`` checks that config and API agree).

    Parameters
    ----------
    contact : {"geometric", "threshold", "none"}
        Contact model: geometric plane model (17), force threshold (16) or free motion.
    stiffness : float
        Environment stiffness the MPC assumes along the surface normal [N/m], >= 0;
        ``inf`` = rigid (K̄ = K_P,cart).
    margin : float
        Geometric model: distance to the surface within which contact is full [m]; negative
        (>= -band) moves the indicator's ramp into the object.
    band : float
        Geometric model: decay distance of the contact indicator outside ``margin`` [m], > 0.
    epsilon : float
        Threshold model: force magnitude that switches contact on [N], > 0.
    force_rate : {"desired", "actual"}
        Force model: the paper's Ḟ = K̄ J q̇_d (14) ("desired") or Ḟ = K J q̇ with q̇ the
        predicted joint velocity of (7) ("actual"), see :class:`mpic.control.ContactModel`.
    lag_s : float or None
        Robot model: 0 is the paper's first-order model (7); > 0 adds the joint velocity as a
        state with this inertial lag [s] (:func:`mpic.control.controller.velocity_lag`);
        None computes it from the robot's inertia at the start configuration.
    force_lag_s : float or None
        The lag [s] of the measured wrench behind the true one that the MPC's initial wrench
        makes up for (:class:`mpic.control.InteractionMPC`'s ``force_lag_s``: the measurement
        advanced along the model's force rate); None: the sensing's own, the momentum
        observer's ``1 / sensor.observer_gain`` (0 with ``sensor.use_ft_sensor``); 0: none.
    surface_offset_m : float
        Where the model puts the surface: ``environment.point + surface_offset_m * normal``
        [m], for the contact model and the task's landing point (a model error: > 0 the real
        surface lies farther than modelled, < 0 it comes sooner).
    estimate : bool
        Estimate the normal stiffness and the surface online from the force and the tool pose
        in contact (:mod:`mpic.estimation.environment`); ``stiffness`` and the environment's
        point are then the prior. Geometric contact model only.
    estimate_k_min, estimate_k_max : float
        Bounds of the stiffness estimate [N/m] (k_max may be inf).
    estimate_window_m : float
        The estimated surface stays within this distance of the modelled one [m], > 0.
    estimate_forgetting : float
        The estimator's forgetting factor per MPC step, in (0, 1].
    estimate_contact_N : float
        Pressing force from which a sample carries contact information for the estimator [N],
        > 0 (above the force noise; independent of ``safety.contact_force_N``).
    """

    contact: str = _fld(DEFAULT_CONTACT_KIND.value, "str", doc="MPC contact model",
                        choices=tuple(k.value for k in ContactKind))
    stiffness: float = _fld(_default(Plane, "stiffness"), "float", "N/m",
                            "assumed environment stiffness", lo=0.0, allow_inf=True)
    margin: float = _fld(_default(Plane, "margin"), "float", "m",
                         "geometric contact margin (>= -band)")
    band: float = _fld(_default(Plane, "band"), "float", "m", "geometric contact band", lo=0.0,
                       lo_open=True)
    epsilon: float = _fld(THRESHOLD_N, "float", "N", "threshold model switch force", lo=0.0,
                          lo_open=True)
    force_rate: str = _fld(DEFAULT_FORCE_RATE.value, "str",
                           doc="force model driven by q_d or by q",
                           choices=tuple(r.value for r in ForceRate))
    lag_s: float | None = _fld(None, "float", "s", "second-order lag of the robot model "
                               "(none: from the robot's inertia at the start)", lo=0.0,
                               optional=True)
    force_lag_s: float | None = _fld(None, "float", "s", "lag of the measured wrench the "
                                     "prediction's initial wrench makes up for (none: the "
                                     "sensor's)", lo=0.0, optional=True)
    surface_offset_m: float = _fld(0.0, "float", "m", "modelled surface along the normal from "
                                   "the real one")
    estimate: bool = _fld(False, "bool", doc="estimate stiffness and surface online")
    estimate_k_min: float = _fld(10.0, "float", "N/m", "lower bound of the stiffness estimate",
                                 lo=0.0, lo_open=True)
    estimate_k_max: float = _fld(1e6, "float", "N/m", "upper bound of the stiffness estimate",
                                 lo=0.0, lo_open=True, allow_inf=True)
    estimate_window_m: float = _fld(0.02, "float", "m", "estimated surface within this of the "
                                    "modelled one", lo=0.0, lo_open=True)
    estimate_forgetting: float = _fld(0.97, "float", "", "estimator forgetting factor per step",
                                      lo=0.0, hi=1.0, lo_open=True)
    estimate_contact_N: float = _fld(0.1, "float", "N", "force from which the estimator has "
                                     "contact data", lo=0.0, lo_open=True)

    def _check(self):
        if self.estimate_k_min >= self.estimate_k_max:
            raise ValueError(f"estimate_k_min, estimate_k_max: expected k_min < k_max, got "
                             f"{self.estimate_k_min!r} >= {self.estimate_k_max!r}")


_POS_INF6 = (_INF,) * 6
_NEG_INF6 = (-_INF,) * 6


@dataclass(frozen=True)
class MPCConfig(_Section):
    """MPC options (Table I), cost weights (20) and constraints (21)-(22).

    Parameters
    ----------
    horizon : float
        Prediction horizon T [s], > 0. The grid step T / (N_hor - 1) must keep the prediction
        stable (:func:`mpic.ocp.problem.grid_step_limit`, checked by
        :func:`mpic.scenarios.runner.check`: Heun, default gains, first-order model with a
        contact spring: <= min D/K_P = 0.2 s).
    n_hor : int
        Number of sampling points on the horizon N_hor, in [3, 10000].
    max_grad_iter, max_mult_iter : int
        Gradient and multiplier iterations per MPC step, in [1, 1000].
    dt : float
        MPC sampling time [s], > 0 (an integer multiple of ``ScenarioConfig.physics_dt``).
    line_search_type, line_search_init, line_search_max
        The solver's step-size rule and bounds (GRAMPC's LineSearchType, LineSearchInit,
        LineSearchMax; defaults GRAMPC's); 1e-10 (LineSearchMin) <= init <= max.
    step_method : {"gradient", "gauss_newton"}
        The solver's iteration (:class:`mpic.solver.StepMethod`): GRAMPC's projected gradient
        step, or the Gauss-Newton step by a Riccati recursion (``max_grad_iter`` then counts
        its iterations).
    penalty_min : float
        The augmented Lagrangian's initial and smallest penalty (GRAMPC's PenaltyMin, 1),
        <= 1e6 (PenaltyMax).
    w_q : (n,) tuple or None
        Joint position weights Q_q [1/rad^2], >= 0, one per joint; None: 0.
    w_p : (6,) tuple
        Pose weights Q_p (position [1/m^2], orientation [1/rad^2]), >= 0.
    w_F : (6,) tuple
        Wrench weights Q_F [1/N^2, 1/(N*m)^2], >= 0.
    w_u : (n,) tuple or None
        Control weights R on u = dq_d/dt [s^2/rad^2], >= 0, one per joint; None: 0.1 each
        (:class:`mpic.ocp.problem.Weights`' default).
    w_du : (n,) tuple or None
        Input-rate weights on du/dt, the command's acceleration [rad/s^2], over the horizon
        and the step from the last applied input [s^3/rad^2], >= 0, one per joint; None: 0
        (:class:`mpic.ocp.terms.InputRate`).
    du_free_scale : float
        The input rate's free band as a fraction of the chain's acceleration limits
        (``ddq_max``), in [0, 1]: ``w_du`` penalises only the part of |du/dt| beyond it (a soft
        acceleration bound); 0: the whole rate.
    w_p_free : (6,) tuple
        Pose weights that act only out of contact (scaled by 1 - s, s the geometric contact
        indicator): how a force task approaches its surface along the pose reference, >= 0.
    w_q_T, w_p_T, w_F_T : tuples (n,) or None, (6,), (6,)
        Terminal weights, >= 0 (``w_q_T`` None: 0).

        Every weight is in [0, 1e6] (:data:`mpic.ocp.problem.W_MAX`): only their ratios
        matter, larger ones outrun the solver's step-size bounds.
    weight_frame : {"world", "task"}
        The frame of the pose and wrench weights (w_p, w_F, w_p_free, w_p_T, w_F_T): the world
        axes, or the contact's task frame (z along the surface's outward normal, x and y in
        its plane), e.g. "free along the normal, stiff in the plane" on a tilted surface.
    F_min, F_max : (6,) tuples
        Wrench box (22b) [N, N*m]; -inf / inf = no bound; F_min <= 0 <= F_max (the run
        starts without contact).
    p_min, p_max : (6,) tuples
        Workspace box (22a) [m, rad]; +-inf = no bound.
    joint_limits : bool
        Enforce the joint limits (21a) in the prediction.
    u_scale : float
        Input box as a fraction of the joint velocity limits, in (0, 1].
    """

    horizon: float = _fld(0.3, "float", "s", "prediction horizon T", lo=0.0, lo_open=True)
    n_hor: int = _fld(30, "int", "", "sampling points on the horizon", lo=_N_HOR_MIN,
                      hi=10_000)
    max_grad_iter: int = _fld(4, "int", "", "gradient iterations", lo=1, hi=1000)
    max_mult_iter: int = _fld(1, "int", "", "multiplier iterations", lo=1, hi=1000)
    dt: float = _fld(0.01, "float", "s", "MPC sampling time", lo=0.0, lo_open=True)
    line_search_type: str = _fld("explicit2", "str", doc="solver step-size rule (GRAMPC)",
                                 choices=("explicit1", "explicit2", "adaptive"))
    step_method: str = _fld("gradient", "str", doc="solver iteration",
                            choices=("gradient", "gauss_newton"))
    line_search_init: float = _fld(1e-4, "float", "", "initial / fallback step size",
                                   lo=_LINE_SEARCH_MIN)
    line_search_max: float = _fld(0.75, "float", "", "largest step size", lo=0.0, lo_open=True)
    penalty_min: float = _fld(1.0, "float", "", "smallest augmented-Lagrangian penalty", lo=0.0,
                              lo_open=True, hi=_PENALTY_MAX)
    w_q: tuple | None = _fld(None, "vec", "1/rad^2", "joint weights (none: 0)", lo=0.0,
                             hi=_W_MAX, optional=True)
    w_p: tuple = _fld((0.0,) * 6, "vec", "1/m^2", "pose weights", length=6, lo=0.0, hi=_W_MAX)
    w_F: tuple = _fld((0.0, 0.0, 1.0, 0.0, 0.0, 0.0), "vec", "1/N^2", "wrench weights",
                      length=6, lo=0.0, hi=_W_MAX)
    w_u: tuple | None = _fld(None, "vec", "s^2/rad^2", "control weights (none: 0.1 each)",
                             lo=0.0, hi=_W_MAX, optional=True)
    w_du: tuple | None = _fld(None, "vec", "s^3/rad^2", "input-rate weights (none: 0)",
                              lo=0.0, hi=_W_MAX, optional=True)
    du_free_scale: float = _fld(0.0, "float", "", "input-rate free band, fraction of ddq_max",
                                lo=0.0, hi=1.0)
    w_p_free: tuple = _fld((0.0,) * 6, "vec", "1/m^2", "pose weights out of contact only",
                           length=6, lo=0.0, hi=_W_MAX)
    w_q_T: tuple | None = _fld(None, "vec", "1/rad^2", "terminal joint weights (none: 0)",
                               lo=0.0, hi=_W_MAX, optional=True)
    w_p_T: tuple = _fld((0.0,) * 6, "vec", "1/m^2", "terminal pose weights", length=6, lo=0.0,
                        hi=_W_MAX)
    w_F_T: tuple = _fld((0.0,) * 6, "vec", "1/N^2", "terminal wrench weights", length=6,
                        lo=0.0, hi=_W_MAX)
    F_min: tuple = _fld(_NEG_INF6, "vec", "N", "wrench lower bound", length=6, allow_inf=True)
    F_max: tuple = _fld(_POS_INF6, "vec", "N", "wrench upper bound", length=6, allow_inf=True)
    p_min: tuple = _fld(_NEG_INF6, "vec", "m", "workspace lower bound", length=6,
                        allow_inf=True)
    p_max: tuple = _fld(_POS_INF6, "vec", "m", "workspace upper bound", length=6,
                        allow_inf=True)
    weight_frame: str = _fld("world", "str", doc="frame of the pose and wrench weights",
                             choices=("world", "task"))
    joint_limits: bool = _fld(True, "bool", doc="enforce joint limits (21a)")
    u_scale: float = _fld(0.5, "float", "", "input box fraction of velocity limits", lo=0.0,
                          hi=1.0, lo_open=True)

    def _check(self):
        if self.line_search_init > self.line_search_max:
            raise ValueError(f"line_search_init: expected <= line_search_max = "
                             f"{self.line_search_max!r}, got {self.line_search_init!r}")
        for lo, hi in (("F_min", "F_max"), ("p_min", "p_max")):
            a, b = getattr(self, lo), getattr(self, hi)
            for i in range(6):
                # an infinite bound on the wrong side is an infeasible bound, not "no bound"
                if a[i] == _INF:
                    raise ValueError(f"{lo}[{i}]: expected a lower bound < inf (-inf = no "
                                     f"bound), got {a[i]!r}")
                if b[i] == -_INF:
                    raise ValueError(f"{hi}[{i}]: expected an upper bound > -inf (inf = no "
                                     f"bound), got {b[i]!r}")
                if a[i] > b[i]:
                    raise ValueError(
                        f"{lo}, {hi}: expected {lo}[{i}] <= {hi}[{i}], got {a[i]!r} > {b[i]!r}"
                    )
        for i in range(6):  # the run starts out of contact: the zero wrench must be feasible
            if not self.F_min[i] <= 0.0 <= self.F_max[i]:
                raise ValueError(
                    f"F_min, F_max: expected F_min[{i}] <= 0 <= F_max[{i}] (every run starts "
                    f"without contact, F = 0), got [{self.F_min[i]!r}, {self.F_max[i]!r}]")


@dataclass(frozen=True)
class ReferenceConfig(_Section):
    """The task's reference trajectories.

    Parameters
    ----------
    kind : {"force", "force_sine", "lissajous"}
        ``force``: constant force ``force`` along the contact axis; ``force_sine``:
        F(t) = sine_amplitude * sin(sine_omega * t + sine_phase) + sine_offset (eq. (23));
        ``lissajous``: the chalk path (eq. (24)) with ``board_force`` into the board.
    force : float
        Constant force target along the surface normal [N], <= 0: the wrench the robot exerts,
        -2 means pressing 2 N into the surface (a contact cannot pull). Its magnitude must be
        within what the robot can exert (:func:`mpic.scenarios.runner.check`).
    sine_amplitude, sine_offset : float
        Sine force reference amplitude and offset [N]; sine_offset + |sine_amplitude| <= 0.
    sine_omega : float
        Sine angular frequency [rad/s], >= 0, below the Nyquist limit pi / max(mpc.dt, grid
        step) of what the MPC samples.
    sine_phase : float
        Sine phase [rad].
    lissajous_amplitude : (2,) tuple
        Amplitudes of the two in-plane coordinates (y, z for the board) [m].
    lissajous_freq : (2,) tuple
        Frequencies of the two coordinates [Hz], >= 0, below the Nyquist limit
        1 / (2 max(mpc.dt, grid step)).
    lissajous_center : (2,) tuple
        Centre of the figure (y, z) [m].
    board_force : float
        Force into the board along the inward normal [N], >= 0 (paper: 5).
    approach_time : float
        Time at which the pose reference lands on the surface [s] (a C2 quintic from the start
        pose to the surface point below it, then held), > 0.
    approach_depth : float
        How far beyond the surface the landing point lies, along the inward normal [m], in
        [0, 0.05] (the foam's travel: deeper lies in its base).
    force_ramp_s : float
        Constant-force tasks: the force reference rises from 0 to ``force`` over this time
        [s] after ``approach_time`` (a quintic); 0 = a step at t = 0. Metrics measure against
        the setpoint ``force``, not the ramp.
    """

    kind: str = _fld("force", "str", doc="reference type",
                     choices=("force", "force_sine", "lissajous"))
    force: float = _fld(-2.0, "float", "N", "constant force target")
    sine_amplitude: float = _fld(5.0, "float", "N", "sine amplitude")
    sine_omega: float = _fld(math.pi, "float", "rad/s", "sine angular frequency", lo=0.0)
    sine_phase: float = _fld(0.1, "float", "rad", "sine phase")
    sine_offset: float = _fld(-7.0, "float", "N", "sine offset")
    lissajous_amplitude: tuple = _fld((0.1, 0.1), "vec", "m", "Lissajous amplitudes",
                                      length=2)
    lissajous_freq: tuple = _fld((0.15, 0.075), "vec", "Hz", "Lissajous frequencies",
                                 length=2, lo=0.0)
    lissajous_center: tuple = _fld((0.0, 0.9), "vec", "m", "Lissajous centre", length=2)
    board_force: float = _fld(5.0, "float", "N", "force into the board")
    approach_time: float = _fld(0.5, "float", "s", "pose reference lands on the surface",
                                lo=0.0, lo_open=True)
    approach_depth: float = _fld(0.002, "float", "m", "landing point beyond the surface",
                                 lo=0.0, hi=_FOAM_TRAVEL)
    force_ramp_s: float = _fld(0.0, "float", "s", "force reference ramp after landing", lo=0.0)

    def force_at(self, t):
        """The force reference along the contact axis at times ``t`` (array or float) [N]."""
        t = np.asarray(t, dtype=float)
        if self.kind == "force":
            return np.full(t.shape, self.force)
        if self.kind == "force_sine":
            return self.sine_amplitude * np.sin(self.sine_omega * t + self.sine_phase) + (
                self.sine_offset
            )
        return np.full(t.shape, self.board_force)

    def pressing_max(self) -> float:
        """The largest force the reference presses with over the run [N] (the force along the
        inward normal: ``-force`` for ``force``, ``|amplitude| - offset`` for ``force_sine``,
        ``board_force`` for ``lissajous``)."""
        if self.kind == "force":
            return -self.force
        if self.kind == "force_sine":
            return abs(self.sine_amplitude) - self.sine_offset
        return self.board_force

    def path_at(self, t):
        """The Lissajous path's two in-plane coordinates at times ``t`` (m,) -> (m, 2) [m]."""
        t = np.asarray(t, dtype=float)
        a, f, c = (np.asarray(v) for v in (self.lissajous_amplitude, self.lissajous_freq,
                                           self.lissajous_center))
        return c + a * np.sin(2.0 * np.pi * f * t[..., None])


@dataclass(frozen=True)
class MetricsConfig(_Section):
    """Settings of the metrics (:mod:`mpic.scenarios.metrics`).

    Parameters
    ----------
    settle_s : float
        Chalk: position and force metrics are taken from this time on [s], >= 0 (after the
        initial offset is corrected).
    settle_band_pct : float
        Force scenarios: settling band around the reference, in % of |reference|, in (0, 100).
    contact_threshold_N : float
        |F| along the contact axis above which the tool is in contact [N], > 0.
    contact_lost_N : float
        Chalk: |F| below which contact counts as lost after first contact [N], > 0.
    steady_window_s : float
        Force scenarios: the steady-state error is the mean |error| over the last
        ``steady_window_s`` of the run [s], > 0.
    force_rms_from_s : float
        Force scenarios: ``rms_force_error_N`` counts rows from this time on [s] (the whole run
        is in ``rms_force_error_all_N``), >= 0.
    """

    settle_s: float = _fld(2.0, "float", "s", "chalk metrics start time", lo=0.0)
    settle_band_pct: float = _fld(5.0, "float", "%", "settling band", lo=0.0, hi=100.0,
                                  lo_open=True, hi_open=True)
    contact_threshold_N: float = _fld(0.1, "float", "N", "contact detection threshold",
                                      lo=0.0, lo_open=True)
    contact_lost_N: float = _fld(0.5, "float", "N", "chalk contact-lost threshold", lo=0.0,
                                 lo_open=True)
    force_rms_from_s: float = _fld(0.0, "float", "s", "force rms error measured from", lo=0.0)
    steady_window_s: float = _fld(1.0, "float", "s", "steady-state window", lo=0.0,
                                  lo_open=True)


@dataclass(frozen=True)
class SafetySection(_Section):
    """The safety layer (:class:`mpic.control.safety.SafetyConfig`) as configured for a run.

    Parameters
    ----------
    force_limit_N : float or None
        Limit on the pressing force along the contact normal [N], > 0; none: max(2 |F|,
        |F| + 3 N) for the largest pressing force the reference asks for over the run.
    contact_force_N : float
        Pressing force that counts as measured contact [N], > 0.
    contact_travel_m : float
        How far beyond the last contact pose (or the modelled surface) the tool may go without
        contact force before it is stopped [m], > 0.
    surface_uncertainty_m : float
        How far from the modelled surface the real one may be, either side [m], >= 0: the
        approach within it is guarded, and a surface deeper than modelled is searched for
        (:class:`mpic.control.safety.SafetyConfig`); 0: it is where it is modelled.
    guard_speed_m_s, search_speed_m_s : float
        The guarded approach's speed within the uncertainty, and the search's beyond the
        modelled surface [m/s], > 0.
    deadline : {"report", "enforce"}
        A solve slower than the MPC period: reported only (simulated physics independent of the
        machine's load), or a fallback as on a real robot.
    wrench_range_N : float
        Sensor range: a measured force beyond it is implausible [N], > 0.
    wrench_rate_N_per_s : float
        A measured force changing faster than this is held back until it holds steady [N/s].
    """

    force_limit_N: float | None = _fld(None, "float", "N", "force limit along the normal "
                                       "(none: from the reference)", lo=0.0, lo_open=True,
                                       optional=True)
    contact_force_N: float = _fld(0.3, "float", "N", "force that counts as measured contact",
                                  lo=0.0, lo_open=True)
    contact_travel_m: float = _fld(0.002, "float", "m", "travel without contact force before "
                                   "a stop", lo=0.0, lo_open=True)
    surface_uncertainty_m: float = _fld(0.0, "float", "m", "real surface within this of the "
                                        "modelled one (0: where modelled)", lo=0.0)
    guard_speed_m_s: float = _fld(0.02, "float", "m/s", "guarded approach speed near an "
                                  "uncertain surface", lo=0.0, lo_open=True)
    search_speed_m_s: float = _fld(0.01, "float", "m/s", "search speed beyond the modelled "
                                   "surface", lo=0.0, lo_open=True)
    deadline: str = _fld("report", "str", doc="solve slower than the period: report or "
                         "fall back", choices=("report", "enforce"))
    wrench_range_N: float = _fld(100.0, "float", "N", "force sensor range", lo=0.0,
                                 lo_open=True, allow_inf=True)
    wrench_rate_N_per_s: float = _fld(1000.0, "float", "N/s", "largest plausible force rate",
                                      lo=0.0, lo_open=True, allow_inf=True)


@dataclass(frozen=True)
class ControllerConfig(_Section):
    """Which controller runs the scenario, and the baselines' gains
    (:mod:`mpic.control.baselines`). The defaults are untuned starting points (libfranka's PI
    gains); the registered scenarios carry the tuned ones
    (:data:`mpic.scenarios.registry.BASELINE_GAINS`, :mod:`mpic.scenarios.tuning`).

    Parameters
    ----------
    kind : {"mpc", "pi", "admittance", "impedance"}
        ``mpc``: :class:`~mpic.control.InteractionMPC` (the other sections configure it);
        ``pi``: PI force control on the joint impedance (libfranka's force_control example);
        ``admittance``: Cartesian admittance generating q_d for the PD loop; ``impedance``:
        Cartesian impedance with a force feed-forward (torque level).
    pi_k_p, pi_k_i : float
        PI force gains [1], [1/s] (libfranka: 5, 10).
    pi_integral_limit_N : float
        Clamp of the PI's integral term [N].
    adm_mass, adm_damping : float
        Admittance mass [kg] and damping [N*s/m].
    imp_k_t, imp_k_n, imp_d_t, imp_d_n : float
        Impedance: tangential and (approach) normal stiffness [N/m], damping [N*s/m].
    imp_k_r, imp_d_r : float
        Impedance: rotational stiffness [N*m/rad] and damping [N*m*s/rad].
    imp_k_ns, imp_d_ns : float
        Impedance: null-space stiffness [N*m/rad] and damping [N*m*s/rad].
    """

    kind: str = _fld("mpc", "str", doc="controller", choices=("mpc", "pi", "admittance",
                                                            "impedance"))
    pi_k_p: float = _fld(5.0, "float", "", "PI force proportional gain", lo=0.0)
    pi_k_i: float = _fld(10.0, "float", "1/s", "PI force integral gain", lo=0.0)
    pi_integral_limit_N: float = _fld(20.0, "float", "N", "PI integral clamp", lo=0.0)
    adm_mass: float = _fld(2.0, "float", "kg", "admittance mass", lo=0.0, lo_open=True)
    adm_damping: float = _fld(400.0, "float", "N*s/m", "admittance damping", lo=0.0,
                              lo_open=True)
    imp_k_t: float = _fld(2000.0, "float", "N/m", "impedance tangential stiffness", lo=0.0)
    imp_k_n: float = _fld(1000.0, "float", "N/m", "impedance normal stiffness (approach)",
                          lo=0.0)
    imp_d_t: float = _fld(100.0, "float", "N*s/m", "impedance tangential damping", lo=0.0)
    imp_d_n: float = _fld(100.0, "float", "N*s/m", "impedance normal damping", lo=0.0)
    imp_k_r: float = _fld(50.0, "float", "N*m/rad", "impedance rotational stiffness", lo=0.0)
    imp_d_r: float = _fld(5.0, "float", "N*m*s/rad", "impedance rotational damping", lo=0.0)
    imp_k_ns: float = _fld(10.0, "float", "N*m/rad", "impedance null-space stiffness", lo=0.0)
    imp_d_ns: float = _fld(2.0, "float", "N*m*s/rad", "impedance null-space damping", lo=0.0)


#: Section name -> its dataclass, in TOML order.
SECTIONS: dict[str, type] = {
    "robot": RobotConfig,
    "environment": EnvironmentConfig,
    "sensor": SensorConfig,
    "model": ModelConfig,
    "mpc": MPCConfig,
    "reference": ReferenceConfig,
    "metrics": MetricsConfig,
    "safety": SafetySection,
    "controller": ControllerConfig,
}


@dataclass(frozen=True)
class ScenarioConfig(_Section):
    """One closed-loop scenario: every section plus duration, seed and physics step.

    Parameters
    ----------
    name : str
        Scenario id (e.g. ``"force-foam"``), non-empty.
    description : str
        One line for ``mpic list``.
    robot, environment, sensor, model, mpc, reference, metrics, safety, controller
        The sections (:class:`RobotConfig`, ...).
    duration : float
        Simulated time [s], at least one MPC step and <= 3600 (the run's log is kept in memory,
        about 0.1 GB per simulated hour).
    seed : int
        Seed of the sensor noise, >= 0.
    physics_dt : float
        Simulator step [s], > 0; ``mpc.dt`` must be an integer multiple of it.
    """

    name: str = _fld("scenario", "str", doc="scenario id")
    description: str = _fld("", "str", doc="one-line description")
    robot: RobotConfig = field(default_factory=RobotConfig)
    environment: EnvironmentConfig = field(default_factory=EnvironmentConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    mpc: MPCConfig = field(default_factory=MPCConfig)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    safety: SafetySection = field(default_factory=SafetySection)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    duration: float = _fld(2.0, "float", "s", "simulated time", lo=0.0, lo_open=True,
                           hi=3600.0)
    seed: int = _fld(0, "int", "", "noise seed", lo=0)
    physics_dt: float = _fld(1e-3, "float", "s", "simulator step", lo=0.0, lo_open=True)

    def _check(self):
        if not self.name.strip():
            raise ValueError(f"name: expected a non-empty string, got {self.name!r}")
        for sec, cls in SECTIONS.items():
            v = getattr(self, sec)
            if not isinstance(v, cls):
                raise ValueError(f"{sec}: expected a {cls.__name__}, got {type(v).__name__}")
        validate(self)


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------
def validate(cfg: ScenarioConfig) -> ScenarioConfig:
    """Cross-field checks of a whole config; return it unchanged or raise ValueError.

    Per-field types and ranges are checked when each section is built; this adds: ``mpc.dt``
    an integer multiple of ``physics_dt``; ``duration`` >= ``mpc.dt``; ``mpc.horizon`` >=
    ``mpc.dt``; a ``foam`` environment needs a finite stiffness > 0 (use a rigid kind such as
    ``table`` for K_e -> inf; rigid kinds ignore ``environment.stiffness``); every reference
    kind is a force task, so it needs a surface (``environment.kind`` not ``none``), a contact
    model (``model.contact`` not ``none``) with a stiffness > 0 (``model.stiffness``; inf =
    rigid), and a force that presses into the surface (``reference.force`` <= 0, the sine's
    ``sine_offset + |sine_amplitude|`` <= 0, ``board_force`` >= 0) at frequencies the MPC
    samples (below pi / max(``mpc.dt``, grid step)); a rigid kind's ``environment.solref[0]``
    >= 2 ``physics_dt`` (MuJoCo raises a smaller one to that silently); ``sensor.observer_gain``
    * ``physics_dt`` < 1 (the discrete observer's stability); ``model.estimate`` needs the
    geometric contact model.

    What needs the robot itself -- the grid step's stability for the model's time constants
    and lag, the start configuration, the force the joints can exert -- is checked by
    :func:`mpic.scenarios.runner.check`.

    Raises
    ------
    ValueError
        Naming the dotted key(s), the expectation and the value found.
    """
    if not isinstance(cfg, ScenarioConfig):
        raise ValueError(f"cfg: expected a ScenarioConfig, got {type(cfg).__name__}")
    ratio = cfg.mpc.dt / cfg.physics_dt
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
        raise ValueError(
            f"mpc.dt: expected an integer multiple of physics_dt = {cfg.physics_dt!r} s, "
            f"got {cfg.mpc.dt!r} s"
        )
    if cfg.duration < cfg.mpc.dt:
        raise ValueError(
            f"duration: expected at least one MPC step (>= mpc.dt = {cfg.mpc.dt!r} s), "
            f"got {cfg.duration!r} s"
        )
    if cfg.mpc.horizon < cfg.mpc.dt:
        raise ValueError(
            f"mpc.horizon: expected >= mpc.dt = {cfg.mpc.dt!r} s, got {cfg.mpc.horizon!r} s"
        )
    k_e = cfg.environment.stiffness
    if cfg.environment.kind == "foam" and not (0 < k_e < math.inf):
        raise ValueError(
            f"environment.stiffness: a 'foam' environment needs a finite stiffness > 0 N/m "
            f"(for a rigid surface set environment.kind to 'table', 'board' or 'plane'), "
            f"got {k_e!r}"
        )
    if not (-cfg.model.band <= cfg.model.margin < math.inf):
        raise ValueError(
            f"model.margin: expected a finite value >= -model.band = {-cfg.model.band!r} m, "
            f"got {cfg.model.margin!r}"
        )
    if cfg.model.estimate and cfg.model.contact != "geometric":
        raise ValueError(
            f"model.estimate: online estimation needs the geometric contact model "
            f"(model.contact = 'geometric'), got {cfg.model.contact!r}"
        )
    _validate_task(cfg)
    e = cfg.environment
    if e.kind in ("table", "board", "plane") and e.solref[0] < 2.0 * cfg.physics_dt:
        raise ValueError(
            f"environment.solref[0]: expected a contact time constant >= 2 physics_dt = "
            f"{2.0 * cfg.physics_dt!r} s (MuJoCo silently raises a smaller one to that), got "
            f"{e.solref[0]!r} s"
        )
    if cfg.sensor.observer_gain * cfg.physics_dt >= 1.0:
        raise ValueError(
            f"sensor.observer_gain: expected observer_gain * physics_dt < 1 (the discrete "
            f"momentum observer's stability), i.e. < {1.0 / cfg.physics_dt!r} 1/s, got "
            f"{cfg.sensor.observer_gain!r} 1/s"
        )
    return cfg


def _validate_task(cfg: ScenarioConfig) -> None:
    """The reference (every kind is a force task) against the environment, the contact model
    and the MPC's sampling (see :func:`validate`)."""
    ref, kind = cfg.reference, cfg.reference.kind
    if cfg.environment.kind == "none":
        raise ValueError(
            f"environment.kind: a {kind!r} reference presses on a surface and needs one, got "
            f"'none'"
        )
    if cfg.model.contact == "none":
        raise ValueError(
            f"model.contact: a {kind!r} reference needs a contact model that predicts the "
            f"force ('geometric' or 'threshold'), got 'none'"
        )
    if not cfg.model.stiffness > 0:
        raise ValueError(
            f"model.stiffness: a {kind!r} reference needs a modelled contact stiffness > 0 N/m "
            f"(inf = rigid; with 0 the prediction sees no force, which is never tracked), got "
            f"{cfg.model.stiffness!r}"
        )
    if kind == "force" and ref.force > 0:
        raise ValueError(
            f"reference.force: expected a force <= 0 N along the outward surface normal (the "
            f"wrench the robot exerts: pressing into the surface; a contact cannot pull), got "
            f"{ref.force!r}"
        )
    if kind == "force_sine" and ref.sine_offset + abs(ref.sine_amplitude) > 0:
        raise ValueError(
            f"reference.sine_amplitude, reference.sine_offset: expected sine_offset + "
            f"|sine_amplitude| <= 0 N (the force presses into the surface at every time; a "
            f"contact cannot pull), got {ref.sine_offset!r} + {abs(ref.sine_amplitude)!r}"
        )
    if kind == "lissajous" and ref.board_force < 0:
        raise ValueError(
            f"reference.board_force: expected a force >= 0 N into the board (a contact cannot "
            f"pull), got {ref.board_force!r}"
        )
    # the MPC sees the reference at its period and on its horizon grid: Nyquist on the coarser
    step = max(cfg.mpc.dt, cfg.mpc.horizon / (cfg.mpc.n_hor - 1))
    if kind == "force_sine" and ref.sine_omega * step >= math.pi:
        raise ValueError(
            f"reference.sine_omega: expected < pi / max(mpc.dt, mpc.horizon / (mpc.n_hor - 1)) "
            f"= {math.pi / step:.6g} rad/s (the MPC samples the reference every "
            f"{step:.6g} s), got {ref.sine_omega!r} rad/s"
        )
    if kind == "lissajous":
        for i, f in enumerate(ref.lissajous_freq):
            if 2.0 * f * step >= 1.0:
                raise ValueError(
                    f"reference.lissajous_freq[{i}]: expected < 1 / (2 max(mpc.dt, mpc.horizon "
                    f"/ (mpc.n_hor - 1))) = {0.5 / step:.6g} Hz (the MPC samples the path "
                    f"every {step:.6g} s), got {f!r} Hz"
                )


# --------------------------------------------------------------------------------------------
# Dotted keys
# --------------------------------------------------------------------------------------------
def _specs(cls) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls) if "spec" in f.metadata}


def config_keys() -> list[str]:
    """Every dotted key a config has, in TOML order (``name``, ..., ``robot.tool``, ...)."""
    out = list(_specs(ScenarioConfig))
    for sec, cls in SECTIONS.items():
        out.extend(f"{sec}.{k}" for k in _specs(cls))
    return out


def _field_of(key: str) -> tuple[str | None, dataclasses.Field]:
    parts = key.split(".")
    if len(parts) == 1 and parts[0] in _specs(ScenarioConfig):
        return None, _specs(ScenarioConfig)[parts[0]]
    if len(parts) == 2 and parts[0] in SECTIONS and parts[1] in _specs(SECTIONS[parts[0]]):
        return parts[0], _specs(SECTIONS[parts[0]])[parts[1]]
    raise ValueError(_unknown_key_message(key))


def _unknown_key_message(key: str) -> str:
    """'unknown config key ...; did you mean ...?' with the closest known dotted keys: close as
    whole keys, or with the same or a similar last component (``stiffness`` ->
    ``environment.stiffness``, ``model.stiffness``)."""
    last = key.split(".")[-1]

    def score(k: str) -> float:
        whole = difflib.SequenceMatcher(None, key, k).ratio()
        tail = difflib.SequenceMatcher(None, last, k.split(".")[-1]).ratio()
        return max(whole, 0.98 * tail)

    scored = sorted(((score(k), k) for k in config_keys()), key=lambda x: -x[0])
    close = [k for sc, k in scored if sc >= 0.6][:5]
    hint = (f"; did you mean {', '.join(close)}?" if close
            else "; `mpic run NAME --show-config` lists every key")
    return f"unknown config key {key!r}{hint}"


def describe_key(key: str) -> str:
    """One line on a dotted key: its meaning, expected values and unit."""
    _, f = _field_of(key)
    return f"{key}: {f.metadata['doc']}; expected {f.metadata['spec'].expected()}"


# --------------------------------------------------------------------------------------------
# TOML
# --------------------------------------------------------------------------------------------
def _toml_value(v) -> str:
    """One value as an inline TOML literal: scalars by tomli-w (quoting and escapes, ``inf``,
    Python's shortest round-trip float repr), lists inline as ``[a, b, c]``."""
    if isinstance(v, tuple | list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, bool | int | float | str):
        return tomli_w.dumps({"v": v})[len("v = "):].rstrip("\n")
    raise ValueError(f"cannot write {v!r} ({type(v).__name__}) to TOML")  # pragma: no cover


#: reference.kind -> the reference fields it reads (the others are ignored).
_REFERENCE_USES = {
    "force": {"force", "approach_time", "approach_depth", "force_ramp_s"},
    "force_sine": {"sine_amplitude", "sine_omega", "sine_phase", "sine_offset", "approach_time",
                   "approach_depth"},
    "lissajous": {"lissajous_amplitude", "lissajous_freq", "lissajous_center", "board_force",
                  "approach_depth"},
}
_CHALK_METRICS = {"settle_s", "contact_lost_N"}
_FORCE_METRICS = {"settle_band_pct", "steady_window_s", "force_rms_from_s"}


def field_note(cfg: ScenarioConfig, section: str | None, name: str) -> str | None:
    """Why a field does not apply to ``cfg`` (``None`` if it does), e.g. the foam stiffness of a
    rigid board: written beside the field in the TOML so the file never misleads."""
    env, mo, ref = cfg.environment, cfg.model, cfg.reference
    if section == "environment" and name != "kind":  # (kind 'none' does not validate)
        if name in ("stiffness", "damping") and env.kind != "foam":
            return f"not used: foam only, this {env.kind!r} is rigid"
        if name == "solref" and env.kind == "foam":
            return "not used: rigid kinds only, this is 'foam'"
    if section == "model":
        if name == "stiffness" and math.isinf(mo.stiffness):
            return "inf: rigid (K_bar = K_P,cart)"
        if name in ("margin", "band") and mo.contact == "threshold":
            return "not used: geometric model only, contact = 'threshold'"
        if name == "epsilon" and mo.contact == "geometric":
            return "not used: threshold model only, contact = 'geometric'"
    if section == "reference" and name != "kind" and name not in _REFERENCE_USES[ref.kind]:
        return f"not used by kind = {ref.kind!r}"
    if section == "metrics":
        if ref.kind == "lissajous" and name in _FORCE_METRICS:
            return "not used: force scenarios only"
        if ref.kind != "lissajous" and name in _CHALK_METRICS:
            return "not used: chalk (lissajous) scenarios only"
    return None


def to_dict(cfg: ScenarioConfig) -> dict[str, Any]:
    """The config as nested plain dicts (None fields left out, as in TOML)."""
    out: dict[str, Any] = {}
    for k in _specs(ScenarioConfig):
        out[k] = getattr(cfg, k)
    for sec in SECTIONS:
        obj = getattr(cfg, sec)
        out[sec] = {k: getattr(obj, k) for k in _specs(type(obj)) if getattr(obj, k) is not None}
    return out


def _comment(f: dataclasses.Field, note: str | None) -> str:
    unit = f.metadata["spec"].unit
    text = f"  # {f.metadata['doc']}" + (f" [{unit}]" if unit else "")
    return text + (f" -- {note}" if note else "")


def to_toml(cfg: ScenarioConfig) -> str:
    """Write ``cfg`` as TOML text; :func:`from_toml` reads it back to an equal config.

    Every key gets a comment: its meaning and unit, and (:func:`field_note`) whether this
    config uses it. Floats use Python's shortest round-trip repr; ``inf``/``-inf`` are TOML's;
    a None field (``robot.q0``) is written as a comment and read back as None.
    """
    validate(cfg)
    lines = ["# mpic scenario config (SI units: m, rad, s, N, N/m). A file may leave keys out:",
             "# they take the values of the registered scenario its `name` names (`mpic list`)."]
    for k, f in _specs(ScenarioConfig).items():
        lines.append(f"{k} = {_toml_value(getattr(cfg, k))}" + _comment(f, None))
    for sec in SECTIONS:
        obj = getattr(cfg, sec)
        lines.append("")
        lines.append(f"[{sec}]")
        for k, f in _specs(type(obj)).items():
            v = getattr(obj, k)
            note = _comment(f, field_note(cfg, sec, k))
            if v is None:
                lines.append(f"# {k} = none{note}")
            else:
                lines.append(f"{k} = {_toml_value(v)}{note}")
    return "\n".join(lines) + "\n"


def _build(cls, data: dict, prefix: str, base=None):
    specs = _specs(cls)
    kwargs = {} if base is None else {k: getattr(base, k) for k in specs}
    for k, v in data.items():
        if k not in specs:
            raise ValueError(_unknown_key_message(f"{prefix}{k}"))
        kwargs[k] = v
    try:
        return cls(**kwargs)
    except ValueError as e:
        raise ValueError(f"{prefix}{e}") from None


def from_dict(data: dict[str, Any], base: ScenarioConfig | None = None) -> ScenarioConfig:
    """Build a config from nested dicts. Missing keys take ``base``'s values (default: the
    generic defaults of the dataclasses); unknown keys and bad values raise ValueError naming
    the dotted key."""
    if not isinstance(data, dict):
        raise ValueError(f"config: expected a table, got {type(data).__name__}")
    top = _specs(ScenarioConfig)
    kwargs: dict[str, Any] = {}
    if base is not None:
        kwargs = {k: getattr(base, k) for k in top}
        kwargs.update({sec: getattr(base, sec) for sec in SECTIONS})
    for k, v in data.items():
        if k in SECTIONS:
            if not isinstance(v, dict):
                raise ValueError(f"{k}: expected a table [{k}], got {v!r}")
            kwargs[k] = _build(SECTIONS[k], v, f"{k}.",
                               None if base is None else getattr(base, k))
        elif k in top:
            kwargs[k] = v
        else:
            raise ValueError(_unknown_key_message(k))
    try:
        return ScenarioConfig(**kwargs)
    except ValueError as e:
        raise ValueError(str(e)) from None


def missing_keys(data: dict[str, Any]) -> list[str]:
    """The dotted keys a config table leaves out (optional keys, which may be none, excepted)."""
    out = []
    for key in config_keys():
        sec, f = _field_of(key)
        table = data if sec is None else data.get(sec, {})
        if f.metadata["spec"].optional or not isinstance(table, dict):
            continue
        if f.name not in table:
            out.append(key)
    return out


_TOML_POS = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")


def _parse_toml(text: str, where: str = "config TOML") -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        msg = str(e)
        m = _TOML_POS.search(msg)
        if m:
            raise ValueError(f"{where}:{m.group(1)}:{m.group(2)}: TOML syntax error: "
                             f"{msg[:m.start()]}") from None
        raise ValueError(f"{where}: TOML syntax error: {msg}") from None


def from_toml(text: str, base: ScenarioConfig | None = None) -> ScenarioConfig:
    """Read a config from TOML text (the inverse of :func:`to_toml`); missing keys from
    ``base`` (:func:`from_dict`).

    Raises
    ------
    ValueError
        On a TOML syntax error (with its line and column), an unknown key (with close matches)
        or a bad value.
    """
    return from_dict(_parse_toml(text), base)


_KEY_IN_ERROR = re.compile(r"^(?:unknown config key ')?([A-Za-z_][A-Za-z0-9_]*"
                           r"(?:\.[A-Za-z_][A-Za-z0-9_]*)?)")
_TABLE_LINE = re.compile(r"^\s*\[\s*([A-Za-z0-9_.\-]+)\s*\]")


def _line_of(text: str, key: str) -> int | None:
    """The 1-based line where the dotted ``key`` is set in TOML ``text`` (or its table), or
    None."""
    sec, _, name = key.rpartition(".")
    table = ""
    found_table = None
    for i, line in enumerate(text.splitlines(), start=1):
        m = _TABLE_LINE.match(line)
        if m:
            table = m.group(1)
            if table == key:
                found_table = i
            continue
        stripped = line.split("#", 1)[0]
        k, eq, _ = stripped.partition("=")
        if not eq:
            continue
        k = k.strip().strip('"').strip("'")
        if (table == sec and k == name) or (not table and k == key):
            return i
    return found_table


def read_toml(path: str | Path) -> tuple[dict[str, Any], str]:
    """Read a TOML file: ``(table, text)``. Errors name the file (and the line of a syntax
    error); a file that is not UTF-8 text is named with the line of its first bad byte."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise ValueError(f"config file {str(path)!r}: {e.strerror or e}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw[:e.start].count(b"\n") + 1
        raise ValueError(f"{path}:{line}: not UTF-8 text (byte 0x{raw[e.start]:02x}); save the "
                         "config as UTF-8") from None
    return _parse_toml(text, str(path)), text


def load(path: str | Path, base=None) -> ScenarioConfig:
    """Read a config from a TOML file; errors name the file and, where they can, the line
    (``FILE:LINE: message``).

    ``base``: where the keys the file leaves out come from -- a ScenarioConfig, a callable
    ``base(table) -> ScenarioConfig | None`` given the parsed file, or None (the generic
    defaults). :func:`mpic.scenarios.registry.load_config` passes the registered scenario the
    file's ``name`` names.
    """
    path = Path(path)
    data, text = read_toml(path)
    try:
        b = base(data) if callable(base) else base
        return from_dict(data, b)
    except ValueError as e:
        msg = str(e)
        m = _KEY_IN_ERROR.match(msg)
        line = _line_of(text, m.group(1)) if m else None
        raise ValueError(f"{path}:{line}: {msg}" if line else f"{path}: {msg}") from None


def save(cfg: ScenarioConfig, path: str | Path) -> Path:
    """Write ``cfg`` to ``path`` as TOML; return the path."""
    path = Path(path)
    path.write_text(to_toml(cfg), encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------------
# Overrides
# --------------------------------------------------------------------------------------------
def _parse_literal(key: str, text: str, spec: _Spec):
    text = text.strip()
    if spec.optional and text.lower() in ("none", "null"):
        return None
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if spec.kind == "str" and text and "\n" not in text:
            return text  # bare word: robot.tool=chalk
        raise ValueError(
            f"{key}: cannot parse {text!r} as a TOML value (numbers like 1e3 or inf, lists like "
            f"[0, 0, 1], true/false, quoted strings); expected {spec.expected()}"
        ) from None


_INDEXED = re.compile(r"^(.+)\[(\d+)\]$")


def apply_overrides(cfg: ScenarioConfig, overrides) -> ScenarioConfig:
    """Return a copy of ``cfg`` with ``"dotted.key=value"`` overrides applied in order.

    Values are TOML literals (``1e3``, ``inf``, ``[0, 0, 1]``, ``true``, ``"chalk"``; a bare word
    is accepted for string fields, ``none`` for optional ones) and are type- and range-checked
    like the config itself, e.g. ``environment.stiffness=-1`` or ``robot.kp=[1, 2]`` fail. One
    element of a list is set with an index: ``mpc.F_min[2]=-8``.

    Raises
    ------
    ValueError
        One line naming the key, the expected type/range and what was given; for an unknown key
        it lists the closest known keys.
    """
    if isinstance(overrides, str):
        overrides = [overrides]
    for item in overrides:
        if not isinstance(item, str) or "=" not in item:
            raise ValueError(f"override {item!r}: expected KEY=VALUE, e.g. duration=3.0")
        key, _, text = item.partition("=")
        key = key.strip()
        if not key:
            raise ValueError(f"override {item!r}: expected KEY=VALUE with a non-empty key")
        m = _INDEXED.match(key)
        if m:  # one element of a vector: mpc.F_min[2]=-8
            key, index = m.group(1), int(m.group(2))
        sec, f = _field_of(key)
        spec = f.metadata["spec"]
        if m:
            if spec.kind != "vec":
                raise ValueError(f"{key}: not a list, cannot index it with [{index}]")
            current = getattr(cfg if sec is None else getattr(cfg, sec), f.name)
            if current is None:
                raise ValueError(f"{key}: is none, set the whole list first")
            if index >= len(current):
                raise ValueError(f"{key}[{index}]: index out of range, {key} has "
                                 f"{len(current)} values (0..{len(current) - 1})")
            elem = _parse_literal(f"{key}[{index}]", text, dataclasses.replace(
                spec, optional=False))
            value = list(current)
            value[index] = elem
        else:
            value = _parse_literal(key, text, spec)
        if sec is None:
            cfg = dataclasses.replace(cfg, **{f.name: value})
            continue
        try:
            new_sec = dataclasses.replace(getattr(cfg, sec), **{f.name: value})
        except ValueError as e:
            raise ValueError(f"{sec}.{e}") from None
        cfg = dataclasses.replace(cfg, **{sec: new_sec})
    return cfg
