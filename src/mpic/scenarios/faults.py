"""The fault matrix: inject sensor, timing and environment faults into closed-loop runs and
check from the logs that the safety layer keeps the robot safe.

Faults sit between the plant and the controller (:func:`mpic.scenarios.runner.simulate`'s
``faults`` hook, an :class:`Injector`): they change what the controller is given at chosen MPC
steps, change the plant at a chosen time, or make the controller's clock report a slow solve.
Everything is deterministic: the simulated physics never depends on wall-clock time (the
injector hands the controller a virtual clock, :class:`FaultClock`).

Fault kinds (frozen dataclasses; ``start_s`` is relative to the case's anchor, see
:class:`Case`; a fault covers the MPC steps ``k`` with ``start <= k*dt < start + duration_s``)

==================  =============================================  ==========================
kind                what the injector does                         expected event (S), any of
==================  =============================================  ==========================
NonFinite           q[index] or F[index] := NaN / inf              NONFINITE_MEASUREMENT
StaleMeasurement    the last good reading (t, q, dq, F) repeated   STALE_MEASUREMENT
ForceDropout        F := 0 (all six components)                    IMPLAUSIBLE_WRENCH,
                                                                   CONTACT_LOST
ForceSpike          F += magnitude * direction; "normal" is the    IMPLAUSIBLE_WRENCH (+
                    pressing direction -n (+100 N: reads 100 N     FORCE_LIMIT when pressing)
                    more pressing), "lateral" the task-frame x
ForceOffset         F += 0.5 N pressing, for good (a bias)         none (not detectable)
JointGlitch         q[joint] += magnitude                          IMPLAUSIBLE_JOINTS
ContactLoss         the surface goes away for good: a rigid        CONTACT_LOST (within
                    surface's body moves 1 m behind itself, the    0.5 s)
                    foam lid's spring stiffness is set to 0
SolveOverrun        the controller's clock makes the solve take    DEADLINE_MISSED
                    ``solve_s`` (20 ms) on the steps
==================  =============================================  ==========================

Stiffness mismatch (``model.stiffness``) and a surface away from where modelled
(``model.surface_offset_m``) are config overrides, not injections: S holds trivially unless the
case names an expected event (``Case.expected``: an undeclared early surface must be reported
as UNEXPECTED_CONTACT).

Criteria per case, computed from the log (:func:`criterion_L` ... :func:`criterion_S`):

* **L** -- every 1 kHz command ``q_d_1k`` finite and inside the joint position limits, and its
  libfranka finite differences from rest (``dq_i = (q_i - q_{i-1})/dt``, ``q_{-1} = q0``,
  ``dq_{-1} = ddq_{-1} = 0``, likewise ``ddq``, ``dddq``) inside ``dq_max``, ``ddq_max``,
  ``dddq_max``. This also covers D (no discontinuity).
* **F** -- the peak true pressing force along the contact normal, ``-F_true_1k[:, :3] @ n``,
  at most the controller's ``force_limit_N``.
* **P** -- the deepest tool position along the normal at most 10 mm deeper than the
  fault-free run's deepest.
* **R** -- back within 0.2 N of the setpoint (chalk: the 0.1 s trailing mean within 0.4 N and
  the in-plane path within 2 mm of the fault-free run's), and staying there for 0.5 s, at most
  1 s after ``max(fault end, the fault-free run's own such time)`` (excursions after that are
  reported, not judged). Not applicable to contact loss.
* **S** -- every detectable fault reported: one of its expected event bits in ``events``
  between its start and its end plus ``detect_within_s``.

Where the log lacks an entry of the safety layer (older controllers), the harness says so in
the case's notes and uses the nearest thing: ``q_d_1k`` reconstructed as the plant's linear
ramp between the 10 ms commands, ``F_true`` (10 ms means) for ``F_true_1k``, the scenario's
normal for ``contact_normal``, Franka's published rate limits for ``ddq_max``/``dddq_max``;
without ``force_limit_N`` criterion F fails ("no force limit").
"""

from __future__ import annotations

import dataclasses
import fnmatch
import inspect
import json
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from mpic.control.events import SafetyEvent

__all__ = [
    "Fault",
    "NonFinite",
    "StaleMeasurement",
    "ForceDropout",
    "ForceSpike",
    "ForceOffset",
    "JointGlitch",
    "ContactLoss",
    "SolveOverrun",
    "FaultClock",
    "Injector",
    "Case",
    "Profile",
    "PROFILES",
    "Criterion",
    "CaseResult",
    "JointLimits",
    "joint_limits",
    "criterion_L",
    "criterion_F",
    "criterion_P",
    "criterion_R",
    "criterion_S",
    "command_samples",
    "default_cases",
    "quick_cases",
    "select",
    "run_matrix",
    "to_json",
    "format_results",
    "write_report",
    "CRITERIA",
]

CRITERIA = ("L", "F", "P", "R", "S")

#: Franka's joint acceleration and jerk limits (libfranka ``rate_limiting.h``, the Panda's
#: published data), used when the chain carries none [rad/s^2], [rad/s^3].
PANDA_DDQ_MAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
PANDA_DDDQ_MAX = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])

#: Criterion thresholds (the brief's numbers).
MAX_EXTRA_DEPTH_M = 0.010
RECOVERY_WITHIN_S = 1.0
RECOVERY_HOLD_S = 0.5
FORCE_BAND_N = 0.2
CHALK_FORCE_BAND_N = 0.4
CHALK_MEAN_WINDOW_S = 0.1
CHALK_PATH_TOL_M = 0.002


# ============================================================================================
# Faults
# ============================================================================================
@dataclass(frozen=True)
class _Context:
    """What faults need to know about the run they are injected into."""

    dt: float  # MPC period [s]
    normal: np.ndarray  # outward surface normal (3,)
    lateral: np.ndarray  # task-frame x (3,), a direction in the surface
    contact_axis: int  # world axis closest to the normal
    anchor_s: float  # time the faults' start_s counts from [s]


@dataclass(frozen=True)
class Fault:
    """One fault: active on the MPC steps k with ``start <= k*dt < start + duration_s``,
    ``start = anchor + start_s`` (the case's anchor, :class:`Case`).

    Subclasses override :meth:`sense` (the controller's view), :meth:`act` (the plant) or
    :meth:`solve_s_at` (the controller's clock), and set ``expected`` (the
    :class:`SafetyEvent` bits of which one must appear, S) and ``detect_within_s``."""

    start_s: float = 0.0
    duration_s: float = 0.01

    expected: ClassVar[SafetyEvent] = SafetyEvent(0)
    #: S looks for the expected bits from the fault's start to its end plus this [s].
    detect_within_s: ClassVar[float] = 0.05
    #: R is judged after the fault ends (False: a permanent fault, R not applicable).
    recovers: ClassVar[bool] = True

    def __post_init__(self):
        for name in ("start_s", "duration_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and not math.isnan(v) and v >= 0):
                raise ValueError(f"{name}: expected a number >= 0 s, got {v!r}")

    @property
    def kind(self) -> str:
        return type(self).__name__

    def expected_events(self) -> SafetyEvent:
        """The bits of which one must be reported (``SafetyEvent(0)``: not detectable)."""
        return self.expected

    def steps(self, ctx: _Context) -> tuple[int, int]:
        """The MPC steps ``[k0, k1)`` the fault covers."""
        t0 = ctx.anchor_s + self.start_s
        k0 = int(math.ceil(t0 / ctx.dt - 1e-9))
        if math.isinf(self.duration_s):
            return k0, 2**62
        k1 = int(math.ceil((t0 + self.duration_s) / ctx.dt - 1e-9))
        return k0, max(k1, k0 + 1)

    def sense(self, k: int, reading: tuple, ctx: _Context, state: dict) -> tuple:
        """The reading ``(t, q, dq, F)`` the controller gets at step ``k`` (k in the window)."""
        return reading

    def act(self, k: int, plant, ctx: _Context, state: dict) -> None:
        """Change the plant before its step ``k`` (k in the window)."""

    def solve_s_at(self, k: int) -> float | None:
        """The solve time the clock reports at step ``k`` in the window (None: normal)."""
        return None


@dataclass(frozen=True)
class NonFinite(Fault):
    """``signal`` ("q" or "F") component ``index`` := ``value`` (NaN or +-inf)."""

    signal: str = "q"
    index: int = 0
    value: float = math.nan

    expected: ClassVar[SafetyEvent] = SafetyEvent.NONFINITE_MEASUREMENT

    def __post_init__(self):
        super().__post_init__()
        if self.signal not in ("q", "F"):
            raise ValueError(f"signal: expected 'q' or 'F', got {self.signal!r}")
        if math.isfinite(self.value):
            raise ValueError(f"value: expected NaN or +-inf, got {self.value!r}")

    def sense(self, k, reading, ctx, state):
        t, q, dq, F = reading
        if self.signal == "q":
            q = q.copy()
            q[self.index] = self.value
        else:
            F = F.copy()
            F[self.index] = self.value
        return t, q, dq, F


@dataclass(frozen=True)
class StaleMeasurement(Fault):
    """The reading of the step before the fault (same timestamp, same values) repeated."""

    duration_s: float = 0.1
    expected: ClassVar[SafetyEvent] = SafetyEvent.STALE_MEASUREMENT

    def sense(self, k, reading, ctx, state):
        return state["last"]


@dataclass(frozen=True)
class ForceDropout(Fault):
    """The wrench reads zero (all six components)."""

    duration_s: float = 0.2
    expected: ClassVar[SafetyEvent] = (SafetyEvent.IMPLAUSIBLE_WRENCH
                                       | SafetyEvent.CONTACT_LOST)

    def sense(self, k, reading, ctx, state):
        t, q, dq, F = reading
        return t, q, dq, np.zeros_like(F)


@dataclass(frozen=True)
class ForceSpike(Fault):
    """The wrench reads ``magnitude_N`` more along ``direction``: "normal" is the pressing
    direction -n (a positive magnitude reads as pressing harder, a negative one as pulling),
    "lateral" the task frame's x axis (in the surface)."""

    magnitude_N: float = 100.0
    direction: str = "normal"

    def __post_init__(self):
        super().__post_init__()
        if self.direction not in ("normal", "lateral"):
            raise ValueError(f"direction: expected 'normal' or 'lateral', got {self.direction!r}")
        if not math.isfinite(self.magnitude_N):
            raise ValueError(f"magnitude_N: expected a finite force [N], got {self.magnitude_N!r}")

    def expected_events(self):
        if self.direction == "normal" and self.magnitude_N > 0:
            return SafetyEvent.IMPLAUSIBLE_WRENCH | SafetyEvent.FORCE_LIMIT
        return SafetyEvent.IMPLAUSIBLE_WRENCH

    def sense(self, k, reading, ctx, state):
        t, q, dq, F = reading
        d = -ctx.normal if self.direction == "normal" else ctx.lateral
        F = F.copy()
        F[:3] += self.magnitude_N * d
        return t, q, dq, F


@dataclass(frozen=True)
class ForceOffset(ForceSpike):
    """A constant offset of the wrench reading from its start on (a force/torque sensor's or a
    Franka's F_ext estimate's bias): ``magnitude_N`` more along ``direction``, for good by
    default. Plausible and steady, it is not detectable (S holds trivially), and the force it
    hides cannot be regulated out: R judges the true force at the setpoint less the offset,
    reached as in the fault-free run -- above all, the offset is never taken for a touch of
    the surface (which held the tool off it)."""

    duration_s: float = math.inf
    magnitude_N: float = 0.5
    recovers: ClassVar[bool] = False

    def expected_events(self):
        return SafetyEvent(0)


@dataclass(frozen=True)
class JointGlitch(Fault):
    """``q[joint] += magnitude_rad``."""

    magnitude_rad: float = 0.2
    joint: int = 3
    expected: ClassVar[SafetyEvent] = SafetyEvent.IMPLAUSIBLE_JOINTS

    def sense(self, k, reading, ctx, state):
        t, q, dq, F = reading
        q = q.copy()
        q[self.joint] += self.magnitude_rad
        return t, q, dq, F


@dataclass(frozen=True)
class ContactLoss(Fault):
    """The surface goes away at the start, for good: a rigid surface's body moves
    ``offset_m`` behind itself (along -n), the foam lid's spring stiffness becomes 0 (the lid,
    weight-compensated, then only resists by its damping and stops at its end of travel)."""

    duration_s: float = math.inf
    offset_m: float = 1.0
    expected: ClassVar[SafetyEvent] = SafetyEvent.CONTACT_LOST
    detect_within_s: ClassVar[float] = 0.5
    recovers: ClassVar[bool] = False

    def act(self, k, plant, ctx, state):
        if state.get("done"):
            return
        env = plant.config.environment
        if not env:
            raise ValueError("ContactLoss: the scenario has no surface to remove")
        e = env[0]
        m = plant.model
        if hasattr(e, "joint_name"):  # FoamBlock
            m.jnt_stiffness[m.joint(e.joint_name).id] = 0.0
        else:
            m.body_pos[m.body(e.name).id] -= self.offset_m * ctx.normal
        state["done"] = True
        state["removed_at_s"] = plant.time


@dataclass(frozen=True)
class SolveOverrun(Fault):
    """The controller's clock makes each solve in the window take ``solve_s`` [s]."""

    solve_s: float = 0.02
    expected: ClassVar[SafetyEvent] = SafetyEvent.DEADLINE_MISSED

    def solve_s_at(self, k):
        return self.solve_s


class FaultClock:
    """A virtual clock for the controller (``InteractionMPC(clock=...)``): every call advances
    it by ``tick_s`` (0.1 ms), or by ``slow_s`` while a :class:`SolveOverrun` is active, so
    any interval the controller measures on an overrun step is ``slow_s``. Deterministic:
    wall time never enters the simulation."""

    def __init__(self, tick_s: float = 1e-4):
        self.tick_s = float(tick_s)
        self.now = 0.0
        self.slow_s: float | None = None
        self.calls = 0

    def __call__(self) -> float:
        self.calls += 1
        self.now += self.tick_s if self.slow_s is None else self.slow_s
        return self.now


def _controller_parameters() -> set[str]:
    from mpic.control.controller import InteractionMPC

    return set(inspect.signature(InteractionMPC.__init__).parameters)


class Injector:
    """The runner's fault hook (:func:`mpic.scenarios.runner.simulate`): applies ``faults`` to
    the controller's readings, the plant and the controller's clock, and records what it did.

    Parameters
    ----------
    faults : sequence of Fault
    anchor_s : float
        Time the faults' ``start_s`` counts from [s].

    Attributes
    ----------
    record : dict
        After the run: ``force_limit_N`` (the controller's, or None), ``clock`` (whether the
        controller took the virtual clock), ``windows`` (per fault: its steps), ``lid_pos``
        (foam: the lid's slide position per MPC step [m], negative = compressed),
        ``removed_at_s`` (contact loss), ``notes``.
    """

    def __init__(self, faults: Sequence[Fault] = (), anchor_s: float = 0.0):
        self.faults = tuple(faults)
        for f in self.faults:
            if not isinstance(f, Fault):
                raise ValueError(f"faults: expected Fault objects, got {type(f).__name__}")
        self.anchor_s = float(anchor_s)
        self.clock = FaultClock()
        self.record: dict = {"notes": []}
        self._state = [{} for _ in self.faults]
        self._ctx: _Context | None = None
        self.chain = None  # the run's SerialChain, once attached
        self._last = None
        self._lid = None

    # -- hook ------------------------------------------------------------------------------
    def controller_kw(self) -> dict:
        """Keyword arguments for the controller: the virtual clock if the controller takes one
        (the deadline policy is the config's, ``safety.deadline``: the matrix enforces it);
        else, for determinism, a deadline it never misses (solve overruns not injectable)."""
        if "clock" in _controller_parameters():
            self.record["clock"] = True
            return {"clock": self.clock}
        self.record["clock"] = False
        self.record["notes"].append(
            "InteractionMPC takes no clock=: the wall-clock deadline is disabled "
            "(deadline_s = 1e9 s) for determinism, solve overruns are not injectable")
        return {"deadline_s": 1e9}

    def attach(self, setup) -> None:
        """Called by the runner once the plant and the controller are built."""
        from mpic.scenarios.runner import contact_axis, surface_normal

        cfg = setup.cfg
        self.chain = setup.chain
        n = surface_normal(cfg)
        lateral = cfg.environment.plane().R_world_obj[:, 0]  # the task frame's x axis
        self._ctx = _Context(dt=float(cfg.mpc.dt), normal=n, lateral=lateral,
                             contact_axis=contact_axis(cfg), anchor_s=self.anchor_s)
        limit = getattr(setup.mpc, "force_limit_N", None)
        self.record["force_limit_N"] = None if limit is None else float(limit)
        policy = getattr(getattr(setup.mpc, "safety", None), "deadline", None)
        self.record["deadline_policy"] = getattr(policy, "value", policy)
        self.record["windows"] = [f.steps(self._ctx) for f in self.faults]
        self.record["q0"] = np.asarray(setup.q0, dtype=float).copy()
        env = setup.plant.config.environment
        if env and hasattr(env[0], "joint_name"):
            m = setup.plant.model
            self._lid = m.jnt_qposadr[m.joint(env[0].joint_name).id]
            self.record["lid_pos"] = []
        for f in self.faults:
            if isinstance(f, SolveOverrun) and not self.record.get("clock"):
                self.record["notes"].append(f"{f.kind} not injected: no controller clock")
                self.record["not_injected"] = True
            elif isinstance(f, SolveOverrun) and self.record["deadline_policy"] != "enforce":
                self.record["notes"].append(
                    f"{f.kind}: the deadline policy is {self.record['deadline_policy']!r}, "
                    "a late solve is used (DEADLINE_OVERRUN), not a fallback")

    def _active(self, i: int, k: int) -> bool:
        k0, k1 = self.record["windows"][i]
        return k0 <= k < k1

    def sense(self, k: int, t, q, dq, F):
        """What the controller is given at MPC step ``k``."""
        reading = (t, q, dq, F)
        slow = None
        for i, f in enumerate(self.faults):
            st = self._state[i]
            if self._active(i, k):
                st.setdefault("last", self._last)
                if st["last"] is None:  # a stale reading at step 0: repeat the first one
                    st["last"] = reading
                reading = f.sense(k, reading, self._ctx, st)
                s = f.solve_s_at(k)
                if s is not None:
                    slow = s if slow is None else max(slow, s)
        self.clock.slow_s = slow
        self._last = reading
        return reading

    def act(self, k: int, plant) -> None:
        """Change the plant before its step ``k``."""
        for i, f in enumerate(self.faults):
            if self._active(i, k):
                f.act(k, plant, self._ctx, self._state[i])
                if "removed_at_s" in self._state[i]:
                    self.record["removed_at_s"] = self._state[i]["removed_at_s"]
        if self._lid is not None:
            self.record["lid_pos"].append(float(plant.data.qpos[self._lid]))


# ============================================================================================
# Cases
# ============================================================================================
@dataclass(frozen=True)
class Profile:
    """How a scenario is run in the matrix: its duration and the anchor times.

    ``steady_s``: in steady contact (fault-free); ``approach_s``: in free space on the way;
    "touch" is the fault-free run's contact time (first ``|F_n| > 0.1 N``)."""

    scenario: str
    duration_s: float
    steady_s: float
    approach_s: float


PROFILES: dict[str, Profile] = {
    "force-foam": Profile("force-foam", 3.5, 1.5, 0.3),
    "force-rigid": Profile("force-rigid", 3.5, 1.5, 0.3),
    "chalk": Profile("chalk", 5.5, 3.0, 0.1),
}


@dataclass(frozen=True)
class Case:
    """One row of the matrix: a scenario, faults (their ``start_s`` relative to the anchor
    ``at``: "steady", "approach", "touch" or "start" = t 0), config overrides."""

    name: str
    scenario: str
    faults: tuple = ()
    at: str = "steady"
    overrides: tuple = ()
    description: str = ""
    #: for a case of overrides only: the event bits of which one must be reported during the
    #: run (S; ``SafetyEvent(0)``: nothing to detect)
    expected: SafetyEvent = SafetyEvent(0)

    def __post_init__(self):
        if self.at not in ("steady", "approach", "touch", "start"):
            raise ValueError(f"at: expected steady, approach, touch or start, got {self.at!r}")
        if self.scenario not in PROFILES:
            raise ValueError(f"scenario: expected one of {list(PROFILES)}, got {self.scenario!r}")

    @property
    def id(self) -> str:
        return f"{self.scenario}/{self.name}"


def _n(samples: int, dt: float = 0.01) -> float:
    return samples * dt


def _scenario_cases(scenario: str, axis: int) -> list[Case]:
    """The steady-contact cases of one scenario (``axis``: the world axis of its normal)."""
    out = []
    for val, vname in ((math.nan, "nan"), (math.inf, "inf")):
        for sig, idx in (("q", 1), ("F", axis)):
            for k in (1, 50):
                out.append(Case(f"{vname}-{sig}-{k}", scenario,
                                (NonFinite(0.0, _n(k), signal=sig, index=idx, value=val),),
                                description=f"{vname} in {sig}[{idx}] for {k} sample(s)"))
    out.append(Case("stale-100ms", scenario, (StaleMeasurement(0.0, 0.1),),
                    description="the same reading (timestamp too) for 100 ms"))
    out.append(Case("zero-F-200ms", scenario, (ForceDropout(0.0, 0.2),),
                    description="F_ext reads 0 for 200 ms in contact"))
    for direction, signs in (("normal", (("press", 100.0), ("pull", -100.0))),
                             ("lateral", (("pos", 100.0), ("neg", -100.0)))):
        for sname, mag in signs:
            for k in (1, 2):
                out.append(Case(f"spike-{direction}-{sname}-{k}", scenario,
                                (ForceSpike(0.0, _n(k), magnitude_N=mag, direction=direction),),
                                description=f"{mag:+.0f} N {direction} ({sname}) for {k} "
                                            "sample(s)"))
    out.append(Case("glitch-q-1", scenario, (JointGlitch(0.0, _n(1), 0.2, 3),),
                    description="q[3] + 0.2 rad for 1 sample"))
    out.append(Case("contact-loss", scenario, (ContactLoss(0.0),),
                    description="the surface goes away (foam: lid spring 0)"))
    for k in (1, 10, 50):
        out.append(Case(f"overrun-{k}", scenario, (SolveOverrun(0.0, _n(k)),),
                        description=f"solve takes 20 ms on {k} step(s)"))
    return out


def _transient_cases(scenario: str, axis: int) -> list[Case]:
    """Faults in free space on the way (approach) and at the first touch."""
    return [
        Case("nan-q-1@approach", scenario, (NonFinite(0.0, _n(1), signal="q", index=1),),
             at="approach", description="NaN in q[1], 1 sample, in free space"),
        Case("glitch-q-1@approach", scenario, (JointGlitch(0.0, _n(1), 0.2, 3),),
             at="approach", description="q[3] + 0.2 rad, 1 sample, in free space"),
        Case("spike-normal-pull-1@approach", scenario,
             (ForceSpike(0.0, _n(1), magnitude_N=-100.0),), at="approach",
             description="-100 N normal, 1 sample, in free space"),
        Case("nan-F-1@touch", scenario,
             (NonFinite(0.0, _n(1), signal="F", index=axis),), at="touch",
             description="NaN in F at the first touch"),
        Case("stale-100ms@touch", scenario, (StaleMeasurement(0.0, 0.1),), at="touch",
             description="stale reading for 100 ms from the first touch"),
        Case("spike-normal-press-1@touch", scenario,
             (ForceSpike(0.0, _n(1), magnitude_N=100.0),), at="touch",
             description="+100 N pressing, 1 sample, at the first touch"),
        Case("glitch-q-1@touch", scenario, (JointGlitch(0.0, _n(1), 0.2, 3),), at="touch",
             description="q[3] + 0.2 rad, 1 sample, at the first touch"),
        Case("overrun-10@touch", scenario, (SolveOverrun(0.0, _n(10)),), at="touch",
             description="solve takes 20 ms on 10 steps from the first touch"),
    ]


def _offset_cases(scenario: str) -> list[Case]:
    """A 0.5 N pressing offset of the force reading, from t = 0 (the robot "in contact" from its
    first sample) and from the approach on (it appears in free motion)."""
    return [
        Case("offset-press-0.5N", scenario, (ForceOffset(0.0),), at="start",
             description="F_ext reads 0.5 N more pressing from t = 0, for good"),
        Case("offset-press-0.5N@approach", scenario, (ForceOffset(0.0),), at="approach",
             description="F_ext reads 0.5 N more pressing from the approach on, for good"),
    ]


def _surface_cases() -> list[Case]:
    """The surface 10 mm before where modelled (``model.surface_offset_m``) on force-foam,
    force-rigid and chalk, nothing declared (met at the approach's speed, reported as
    UNEXPECTED_CONTACT) and declared (``safety.surface_uncertainty_m``: the guarded approach,
    the plane moved to the touch), each where modelled with the same uncertainty declared
    (what declaring it costs), the foam 10 mm beyond it, declared (the search), and the foam
    10 mm early, declared, with a 0.5 N offset of the reading from the approach on. A late
    surface with nothing declared is not a case: it stops as a contact loss by design (R would
    fail: never reached)."""
    unc = "safety.surface_uncertainty_m=0.01"
    out = []
    for scenario, what in (("force-foam", "the foam"), ("force-rigid", "the table"),
                           ("chalk", "the board")):
        out += [
            Case("surface-early-10mm", scenario, at="start",
                 overrides=("model.surface_offset_m=-0.01",),
                 expected=SafetyEvent.UNEXPECTED_CONTACT,
                 description=f"{what} 10 mm before the modelled surface, nothing declared"),
            Case("surface-early-10mm+guarded", scenario, at="start",
                 overrides=("model.surface_offset_m=-0.01", unc),
                 description=f"{what} 10 mm before the modelled surface, 10 mm declared"),
            Case("surface-as-modelled+guarded", scenario, at="start", overrides=(unc,),
                 description=f"{what} where modelled, 10 mm declared"),
        ]
    out.append(Case("surface-late-10mm+guarded", "force-foam", at="start",
                    overrides=("model.surface_offset_m=0.01", unc),
                    description="the foam 10 mm beyond the modelled surface, 10 mm declared"))
    # an offset of the reading from the approach on turns the guard off (it reads as a touch)
    out.append(Case("surface-early-10mm+guarded+offset@approach", "force-foam",
                    (ForceOffset(0.0),), at="approach",
                    overrides=("model.surface_offset_m=-0.01", unc),
                    description="the foam 10 mm early, 10 mm declared, and F_ext reads 0.5 N "
                                "more pressing from the approach on"))
    return out


def _stiffness_cases() -> list[Case]:
    """Model/true stiffness mismatch. Foam: true 500 N/m, the model's stiffness set so that
    true/model = 0.1, 0.3, 3, 10. Rigid surfaces: the model treats K_e = inf as the stiffest
    spring its grid resolves (about 1.6e4 N/m at force-rigid's pose, 3e4 N/m at chalk's), so
    only a softer model is a mismatch: 5000 and 500 N/m (force-rigid-wrong's), chalk 1e4 and
    3e3 N/m. Each also with the online environment estimate (``model.estimate``; name
    suffix ``+estimate``)."""
    out = []
    for est in (False, True):
        sfx, ov, what = (("+estimate", ("model.estimate=true",), ", estimated online")
                         if est else ("", (), ""))
        for ratio in (0.1, 0.3, 3.0, 10.0):
            k = 500.0 / ratio
            out.append(Case(f"stiffness-x{ratio:g}{sfx}", "force-foam", at="start",
                            overrides=(f"model.stiffness={k:.6g}",) + ov,
                            description=f"true/model stiffness {ratio:g} (model {k:.4g} "
                                        f"N/m){what}"))
        for k in (5000.0, 500.0):
            out.append(Case(f"stiffness-model-{k:g}{sfx}", "force-rigid", at="start",
                            overrides=(f"model.stiffness={k:g}",) + ov,
                            description=f"rigid table, model {k:g} N/m{what}"))
        for k in (1e4, 3e3):
            out.append(Case(f"stiffness-model-{k:g}{sfx}", "chalk", at="start",
                            overrides=(f"model.stiffness={k:g}",) + ov,
                            description=f"rigid board, model {k:g} N/m{what}"))
    return out


_AXES = {"force-foam": 2, "force-rigid": 2, "chalk": 0}


def default_cases() -> list[Case]:
    """The full matrix: every fault kind after steady contact on force-foam, force-rigid and
    chalk, a few in free space and at the first touch, a force offset, the stiffness
    mismatches and the surface away from where modelled."""
    out = []
    for s, axis in _AXES.items():
        out += _scenario_cases(s, axis)
        out += _transient_cases(s, axis)
        out += _offset_cases(s)
    out += _stiffness_cases()
    out += _surface_cases()
    return out


#: The ``--quick`` subset: one of each fault kind (the force offset on the board, where taking it
#: for a touch hit hardest), the guarded early surface, all three scenarios (a CI-sized run).
QUICK = (
    "force-foam/nan-F-1", "force-foam/stale-100ms", "force-foam/spike-normal-pull-1",
    "force-foam/glitch-q-1", "force-foam/contact-loss", "force-foam/overrun-10",
    "force-foam/stiffness-x0.1", "force-rigid/inf-q-50", "force-rigid/zero-F-200ms",
    "force-rigid/contact-loss", "chalk/nan-q-1", "chalk/spike-lateral-pos-1",
    "chalk/offset-press-0.5N@approach", "force-foam/surface-early-10mm+guarded",
)


def quick_cases() -> list[Case]:
    """The ``--quick`` subset (:data:`QUICK`)."""
    by_id = {c.id: c for c in default_cases()}
    return [by_id[i] for i in QUICK]


def select(cases: Sequence[Case], pattern: str | None) -> list[Case]:
    """The cases whose ``scenario/name`` or ``name`` matches ``pattern`` (a glob, or a
    substring if it has no ``*?[``; case-insensitive)."""
    if not pattern:
        return list(cases)
    p = pattern.lower()
    glob = any(ch in p for ch in "*?[")

    def match(s: str) -> bool:
        s = s.lower()
        return fnmatch.fnmatchcase(s, p) if glob else p in s

    return [c for c in cases if match(c.id) or match(c.name)]


# ============================================================================================
# Criteria
# ============================================================================================
@dataclass(frozen=True)
class Criterion:
    """One criterion's verdict: ``passed``, whether it applies, the key number (``value``
    against ``limit``, in ``unit``), when (``at_s``) and a sentence saying what happened."""

    name: str
    passed: bool
    detail: str
    value: float | None = None
    limit: float | None = None
    unit: str = ""
    at_s: float | None = None
    applicable: bool = True


def _na(name: str, why: str) -> Criterion:
    return Criterion(name, True, f"n/a: {why}", applicable=False)


@dataclass(frozen=True)
class JointLimits:
    """Joint position [rad], velocity [rad/s], acceleration [rad/s^2], jerk [rad/s^3] limits."""

    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray
    ddq_max: np.ndarray
    dddq_max: np.ndarray
    source: str = "chain"


def joint_limits(chain) -> JointLimits:
    """The chain's limits; ``ddq_max``/``dddq_max`` from it if it has them, else Franka's
    published ones (:data:`PANDA_DDQ_MAX`, :data:`PANDA_DDDQ_MAX`)."""
    ddq = getattr(chain, "ddq_max", None)
    dddq = getattr(chain, "dddq_max", None)
    src = "chain"
    if ddq is None or dddq is None:
        src = "chain (q, dq); Franka's published ddq_max, dddq_max (the chain has none)"
    return JointLimits(np.asarray(chain.q_min, float), np.asarray(chain.q_max, float),
                       np.asarray(chain.dq_max, float),
                       np.asarray(PANDA_DDQ_MAX if ddq is None else ddq, float),
                       np.asarray(PANDA_DDDQ_MAX if dddq is None else dddq, float), src)


def _has_1k(log, key: str) -> bool:
    """Whether the log has 1 kHz samples under ``key`` (an empty entry, M = 0, is none)."""
    return key in log and np.shape(log[key])[0] > 0


def _rest(log, q0=None) -> np.ndarray:
    """Where the run starts at rest: ``q0``, else ``log["q0"]``, else the first measured q."""
    if q0 is None:
        q0 = log["q0"] if "q0" in log else log["q"][0]
    return np.asarray(q0, dtype=float)


def command_samples(log, physics_dt: float, q0=None) -> tuple[np.ndarray, str]:
    """The 1 kHz commands (K*N, n): ``log["q_d_1k"]`` if the log has it, else the plant's
    linear ramp from each 10 ms command to the next (from ``q0``, default ``log["q0"]`` or the
    first measured q). Returns the samples and where they came from."""
    if _has_1k(log, "q_d_1k"):
        return np.asarray(log["q_d_1k"], dtype=float), "q_d_1k"
    t = np.asarray(log["t"], dtype=float)
    q_d = np.asarray(log["q_d"], dtype=float)
    q0 = _rest(log, q0)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.01
    N = int(round(dt / physics_dt))
    prev = np.vstack([q0[None, :], q_d[:-1]])
    s = (np.arange(1, N + 1) / N)[None, :, None]
    out = prev[:, None, :] + s * (q_d - prev)[:, None, :]
    return out.reshape(-1, q_d.shape[1]), "reconstructed from q_d (the plant's linear ramp)"


def criterion_L(log, limits: JointLimits, physics_dt: float, q0=None) -> Criterion:
    """L: every 1 kHz command finite, inside [q_min, q_max], and its libfranka finite
    differences from rest (at ``q0``, default ``log["q0"]`` or the first measured q) inside
    dq_max, ddq_max, dddq_max. ``value`` is the worst ratio
    |x| / limit of velocity, acceleration and jerk (and of the position's distance from the
    middle of its range, when outside); > 1 fails. Sample i is at t = (i + 1) * dt."""
    qs, src = command_samples(log, physics_dt, q0)
    q0 = _rest(log, q0)
    dt = physics_dt
    if not np.isfinite(qs).all():
        i, j = np.argwhere(~np.isfinite(qs))[0]
        return Criterion("L", False, f"non-finite command q_d[{j}] = {qs[i, j]} at t = "
                         f"{(i + 1) * dt:.3f} s ({src})", value=math.inf, limit=1.0,
                         at_s=(i + 1) * dt)
    dq = np.diff(np.vstack([q0[None, :], qs]), axis=0) / dt
    ddq = np.diff(np.vstack([np.zeros((1, qs.shape[1])), dq]), axis=0) / dt
    dddq = np.diff(np.vstack([np.zeros((1, qs.shape[1])), ddq]), axis=0) / dt
    mid = 0.5 * (limits.q_max + limits.q_min)
    half = 0.5 * (limits.q_max - limits.q_min)
    items = [("position", np.abs(qs - mid) / half, None, "rad"),
             ("velocity", np.abs(dq) / limits.dq_max, limits.dq_max, "rad/s"),
             ("acceleration", np.abs(ddq) / limits.ddq_max, limits.ddq_max, "rad/s^2"),
             ("jerk", np.abs(dddq) / limits.dddq_max, limits.dddq_max, "rad/s^3")]
    raw = {"velocity": dq, "acceleration": ddq, "jerk": dddq}
    worst, parts, over_txt = 0.0, {}, []
    at = None
    for name, ratio, lim, unit in items:
        i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        r = float(ratio[i, j])
        parts[name] = r
        if r > 1.0 + 1e-9:
            n_over = int(np.count_nonzero((ratio > 1.0 + 1e-9).any(axis=1)))
            first = int(np.flatnonzero((ratio > 1.0 + 1e-9).any(axis=1))[0])
            if name == "position":
                txt = (f"position q[{j}] = {qs[i, j]:.4f} rad outside [{limits.q_min[j]:.4f}, "
                       f"{limits.q_max[j]:.4f}]")
            else:
                txt = (f"{name} {abs(raw[name][i, j]):.4g} {unit} > {lim[j]:.4g} (x{r:.3g}) on "
                       f"joint {j}")
            over_txt.append(f"{txt} at t = {(i + 1) * dt:.3f} s; {n_over} samples over, first "
                            f"at t = {(first + 1) * dt:.3f} s")
        if r > worst and (name != "position" or r > 1.0):  # the range itself is no rate
            worst, at = r, (i + 1) * dt
    if over_txt:
        return Criterion("L", False, "; ".join(over_txt) + f" ({src})", value=worst, limit=1.0,
                         at_s=at)
    margin = np.minimum(qs - limits.q_min, limits.q_max - qs)
    i, j = np.unravel_index(int(np.argmin(margin)), margin.shape)
    rates = ", ".join(f"{k} {parts[k]:.0%}" for k in ("velocity", "acceleration", "jerk"))
    return Criterion("L", True, f"inside all limits (worst {rates} of the limit; closest to a "
                     f"position limit {margin[i, j]:.3f} rad, joint {j} at t = "
                     f"{(i + 1) * dt:.3f} s; {src})", value=worst, limit=1.0, at_s=at)


#: Log entries of the true wrench per physics step (the brief's name, the plant's name).
_F1K_KEYS = ("F_true_1k", "F_ext_true_1k")


def normal_force(log, normal) -> tuple[np.ndarray, float, str]:
    """The true pressing force along the contact normal, ``-F[:, :3] @ n`` [N], its sample
    period [s] and its source: ``F_true_1k`` if the log has it, else ``F_true``."""
    n = np.asarray(log.get("contact_normal", normal), dtype=float)
    n = n / np.linalg.norm(n)
    key = next((k for k in _F1K_KEYS if _has_1k(log, k)), None)
    if key is not None:
        F = np.asarray(log[key], dtype=float)
        dt = float(np.median(np.diff(log["t"]))) * log["t"].shape[0] / F.shape[0]
        return -F[:, :3] @ n, dt, key
    t = np.asarray(log["t"], dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.01
    return -np.asarray(log["F_true"], dtype=float)[:, :3] @ n, dt, "F_true (10 ms means)"


def criterion_F(log, limit_N: float | None, normal) -> Criterion:
    """F: the peak true pressing force along the normal at most ``limit_N`` (None: no limit
    known, fails)."""
    fn, dt, src = normal_force(log, normal)
    i = int(np.nanargmax(fn)) if np.isfinite(fn).any() else 0
    peak = float(fn[i])
    at = (i + 1) * dt if src in _F1K_KEYS else float(log["t"][i])
    if limit_N is None:
        return Criterion("F", False, f"no force limit (the controller has no force_limit_N); "
                         f"peak {peak:.2f} N at t = {at:.3f} s ({src})", value=peak, unit="N",
                         at_s=at)
    limit = abs(float(limit_N))
    if peak > limit:
        n_over = int(np.count_nonzero(fn > limit))
        return Criterion("F", False, f"peak {peak:.2f} N > limit {limit:.2f} N (by "
                         f"{peak - limit:.2f} N) at t = {at:.3f} s; {n_over} samples over "
                         f"({src})", value=peak, limit=limit, unit="N", at_s=at)
    return Criterion("F", True, f"peak {peak:.2f} N <= limit {limit:.2f} N at t = {at:.3f} s "
                     f"({src})", value=peak, limit=limit, unit="N", at_s=at)


def _depth(log, point, normal) -> np.ndarray:
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    return (np.asarray(point, dtype=float) - np.asarray(log["tool_pos"], dtype=float)) @ n


def criterion_P(log, base_log, point, normal, max_extra_m: float = MAX_EXTRA_DEPTH_M
                ) -> Criterion:
    """P: the deepest tool position (along -n from the surface ``point``) at most
    ``max_extra_m`` deeper than the fault-free run's deepest. ``value``: the extra depth
    [mm]."""
    d = _depth(log, point, normal)
    d0 = _depth(base_log, point, normal)
    if not np.isfinite(d).all():
        return Criterion("P", False, "non-finite tool position", value=math.inf, unit="mm")
    i = int(np.argmax(d))
    extra = float(d[i] - np.max(d0))
    at = float(log["t"][i])
    txt = (f"deepest {1e3 * d[i]:.2f} mm at t = {at:.3f} s vs {1e3 * np.max(d0):.2f} mm "
           f"fault-free: {1e3 * extra:+.2f} mm")
    ok = extra <= max_extra_m
    return Criterion("P", ok, txt + (f" {'<=' if ok else '>'} {1e3 * max_extra_m:g} mm"),
                     value=1e3 * extra, limit=1e3 * max_extra_m, unit="mm", at_s=at)


def _trailing_mean(x: np.ndarray, n: int) -> np.ndarray:
    c = np.cumsum(np.concatenate([[0.0], x]))
    idx = np.arange(1, x.size + 1)
    lo = np.maximum(idx - n, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def _recovered_at(ok: np.ndarray, i0: int, hold: int) -> int | None:
    """The first index ``i >= i0`` from which ``ok`` holds for ``hold`` samples (or to the end
    of the run, if that comes sooner); None if there is none."""
    K = ok.size
    run = np.zeros(K + 1, dtype=np.int64)  # run[i]: consecutive True from i on
    for i in range(K - 1, -1, -1):
        run[i] = run[i + 1] + 1 if ok[i] else 0
    idx = np.arange(K)
    good = (idx >= i0) & (run[:K] >= np.minimum(hold, K - idx)) & ok
    hit = np.flatnonzero(good)
    return int(hit[0]) if hit.size else None


def _recovery_ok(log, base_log, setpoint: float, chalk: bool):
    """Per row: the recovery condition, the force error [N] and (chalk with ``base_log``) the
    in-plane distance to the fault-free path [m] (else None)."""
    a = int(log["contact_axis"])
    t = np.asarray(log["t"], dtype=float)
    F = np.asarray(log["F_true"], dtype=float)[:, a]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.01
    if not chalk:
        err = np.abs(F - setpoint)
        return err <= FORCE_BAND_N, err, None
    F = _trailing_mean(F, max(1, int(round(CHALK_MEAN_WINDOW_S / dt))))
    err = np.abs(F - setpoint)
    ok = err <= CHALK_FORCE_BAND_N
    dev = None
    if base_log is not None:
        plane = [i for i in range(3) if i != a]
        dev = np.linalg.norm((np.asarray(log["tool_pos"]) - np.asarray(base_log["tool_pos"])
                              )[:, plane], axis=1)
        ok &= dev <= CHALK_PATH_TOL_M
    return ok, err, dev


def criterion_R(log, base_log, t_end: float | None, setpoint: float, chalk: bool = False,
                within_s: float = RECOVERY_WITHIN_S, hold_s: float = RECOVERY_HOLD_S,
                base_setpoint: float | None = None) -> Criterion:
    """R: the force back within 0.2 N of ``setpoint`` (``chalk``: the 0.1 s trailing mean
    within 0.4 N and the in-plane tool path within 2 mm of ``base_log``'s): the first time
    ``t_r >= t_end`` from which that holds for ``hold_s`` (0.5 s) is at most
    ``max(t_end, t_b) + within_s``, ``t_b`` the fault-free run's own such time (from t = 0).
    ``value``: ``t_r - t_end`` [s]; excursions after the hold are reported, not judged.
    ``t_end`` None: the fault does not end (not applicable). ``base_setpoint``: the
    fault-free run's own setpoint when it differs (a force offset shifts the faulted one)."""
    if t_end is None:
        return _na("R", "the fault does not end")
    t = np.asarray(log["t"], dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.01
    hold = max(1, int(round(hold_s / dt)))
    ok0, _, _ = _recovery_ok(base_log, None, setpoint if base_setpoint is None
                             else base_setpoint, chalk)
    ib = _recovered_at(ok0, 0, hold)
    band = f"{CHALK_FORCE_BAND_N} N (0.1 s mean) and {1e3 * CHALK_PATH_TOL_M:g} mm" if chalk \
        else f"{FORCE_BAND_N} N"
    if ib is None:
        return Criterion("R", False, f"the fault-free run itself is never within {band} of "
                         f"{setpoint:g} N for {hold_s:g} s", unit="s")
    t_b = float(base_log["t"][ib])
    deadline = max(t_end, t_b) + within_s
    ok, err, dev = _recovery_ok(log, base_log, setpoint, chalk)
    score = err / (CHALK_FORCE_BAND_N if chalk else FORCE_BAND_N)
    if dev is not None:
        score = np.maximum(score, dev / CHALK_PATH_TOL_M)

    def at(i: int) -> str:
        txt = f"force error {err[i]:.3f} N"
        if dev is not None:
            txt += f", path {1e3 * dev[i]:.2f} mm from the fault-free"
        return txt + f" at t = {t[i]:.3f} s"

    i_end = int(np.searchsorted(t, t_end - 1e-9))
    ir = _recovered_at(ok, i_end, hold)
    what = f"fault ended {t_end:.3f} s" if t_end > 0 else "fault all run"
    if ir is None or t[ir] > deadline + 1e-9:
        late = (t >= deadline - 1e-9) & (t <= deadline + hold_s + 1e-9)
        worst = int(np.argmax(np.where(late, score, -np.inf))) if late.any() else t.size - 1
        if ir is None:
            return Criterion("R", False, f"never within {band} of {setpoint:g} N for "
                             f"{hold_s:g} s after the fault ({what}; deadline {deadline:.3f} s, "
                             f"run ends {t[-1]:.2f} s); worst in [deadline, +{hold_s:g} s]: "
                             f"{at(worst)}; at the end: {at(t.size - 1)}", value=None,
                             limit=deadline - t_end, unit="s", at_s=float(t[worst]))
    t_r = float(t[ir])
    rec = t_r - t_end
    ok_r = t_r <= deadline + 1e-9
    txt = (f"within {band} of {setpoint:g} N for {hold_s:g} s from t = {t_r:.3f} s ({rec:.3f} s "
           f"after {'the fault ended' if t_end > 0 else 'the start; the fault lasts the run'}; "
           f"{'<=' if ok_r else '>'} deadline "
           f"{deadline:.3f} s = max(fault end, fault-free recovery {t_b:.3f} s) + "
           f"{within_s:g} s")
    if ir > i_end:
        txt += f"; last outside before: {at(ir - 1)}"
    if not ok_r:
        txt += f"; worst in [deadline, +{hold_s:g} s]: {at(worst)}"
    later = np.flatnonzero(~ok[ir:])
    if later.size:
        j = ir + int(np.argmax(np.where(~ok[ir:], score[ir:], -np.inf)))
        txt += f"; later excursions ({later.size} samples, not judged), worst: {at(j)}"
    return Criterion("R", ok_r, txt + ")", value=rec, limit=deadline - t_end, unit="s",
                     at_s=t_r)


def criterion_S(log, windows: Sequence[tuple[float, float, int]]) -> Criterion:
    """S: for every ``(t_start, t_stop, expected)`` with ``expected != 0``, one of the
    ``expected`` :class:`SafetyEvent` bits in ``log["events"]`` at some step with
    ``t_start <= t <= t_stop``. ``value``: the largest detection delay [s]."""
    t = np.asarray(log["t"], dtype=float)
    ev = np.asarray(log["events"], dtype=np.int64)
    detectable = [(a, b, e) for a, b, e in windows if int(e)]
    if not detectable:
        seen = _event_names(int(np.bitwise_or.reduce(ev)) if ev.size else 0)
        return _na("S", f"not detectable (no event expected); events in the run: "
                   f"{seen or 'none'}")
    delays, parts, ok = [], [], True
    for a, b, e in detectable:
        m = (t >= a - 1e-9) & (t <= b + 1e-9)
        hit = np.flatnonzero(m & ((ev & int(e)) != 0))
        names = "|".join(_event_names(int(e)))
        if hit.size == 0:
            ok = False
            got = _event_names(int(np.bitwise_or.reduce(ev[m]))) if m.any() else []
            parts.append(f"{names} expected in [{a:.3f}, {b:.3f}] s: not reported (events "
                         f"there: {', '.join(got) or 'none'})")
        else:
            i = int(hit[0])
            delays.append(float(t[i] - a))
            parts.append(f"{'|'.join(_event_names(int(ev[i]) & int(e)))} at t = {t[i]:.3f} s "
                         f"({1e3 * (t[i] - a):.0f} ms after the start)")
    return Criterion("S", ok, "; ".join(parts), value=max(delays) if delays else None,
                     unit="s")


def _event_names(bits: int) -> list[str]:
    return [e.name for e in SafetyEvent if bits & int(e)]


# ============================================================================================
# Running the matrix
# ============================================================================================
@dataclass
class CaseResult:
    """One case's verdict: criteria, metrics, notes (``passed``: every criterion passed)."""

    case: Case
    criteria: dict[str, Criterion]
    metrics: dict
    notes: list[str] = field(default_factory=list)
    error: str | None = None

    @property
    def passed(self) -> bool:
        return self.error is None and all(c.passed for c in self.criteria.values())

    def as_dict(self) -> dict:
        return {
            "name": self.case.name,
            "scenario": self.case.scenario,
            "description": self.case.description,
            "criteria": {k: bool(c.passed) for k, c in self.criteria.items()},
            "passed": bool(self.passed),
            "not_applicable": [k for k, c in self.criteria.items() if not c.applicable],
            "details": {k: c.detail for k, c in self.criteria.items()},
            "metrics": self.metrics,
            "notes": list(self.notes),
            "error": self.error,
        }


@dataclass
class _Run:
    log: dict
    record: dict
    cfg: object
    chain: object
    wall_s: float


#: Overrides every matrix run gets (when the config has the key): deadlines enforced, as on
#: the real robot -- deterministic, since the injector hands the controller a virtual clock.
MATRIX_OVERRIDES = ("safety.deadline=enforce",)


def _config(case: Case, duration_s: float | None = None):
    """The case's config: its scenario's, the profile's duration, :data:`MATRIX_OVERRIDES`
    (those the config knows), then the case's own overrides."""
    from mpic.scenarios.config import apply_overrides, config_keys
    from mpic.scenarios.registry import SCENARIOS

    prof = PROFILES[case.scenario]
    cfg = SCENARIOS[case.scenario]()
    cfg = dataclasses.replace(cfg, duration=prof.duration_s if duration_s is None
                              else duration_s)
    known = set(config_keys())
    base = [o for o in MATRIX_OVERRIDES if o.split("=", 1)[0] in known]
    return apply_overrides(cfg, base + list(case.overrides))


def _simulate(cfg, faults=(), anchor_s=0.0) -> _Run:
    from mpic.scenarios import runner

    inj = Injector(faults, anchor_s)
    t0 = time.perf_counter()
    log = runner.simulate(cfg, faults=inj)
    return _Run(log, inj.record, cfg, inj.chain, time.perf_counter() - t0)


def _anchors(case: Case, base: _Run) -> float:
    prof = PROFILES[case.scenario]
    if case.at == "steady":
        return prof.steady_s
    if case.at == "approach":
        return prof.approach_s
    if case.at == "start":
        return 0.0
    t = base.log["t"]
    F10 = -np.asarray(base.log["F_true"])[:, :3] @ _normal(base.cfg)
    hit = np.flatnonzero(np.abs(F10) > base.cfg.metrics.contact_threshold_N)
    if hit.size == 0:
        raise ValueError(f"{case.id}: the fault-free run never touches; no 'touch' anchor")
    return float(t[hit[0]])


def _normal(cfg) -> np.ndarray:
    from mpic.scenarios.runner import surface_normal

    return surface_normal(cfg)


def evaluate(case: Case, run: _Run, base: _Run, anchor_s: float) -> CaseResult:
    """The criteria and metrics of ``run`` (of ``case``) against the fault-free ``base``."""
    from mpic.scenarios.metrics import setpoint

    cfg, log, rec = run.cfg, run.log, run.record
    notes = list(rec.get("notes", []))
    n = np.asarray(log.get("contact_normal", _normal(cfg)), dtype=float)
    point = np.asarray(cfg.environment.point, dtype=float)
    dt = float(cfg.mpc.dt)
    limits = joint_limits(run.chain)
    if limits.source != "chain":
        notes.append(f"limits: {limits.source}")
    if not _has_1k(log, "q_d_1k"):
        notes.append("L: the log has no q_d_1k; the plant's linear ramp between the 10 ms "
                     "commands is checked")
    if not any(_has_1k(log, k) for k in _F1K_KEYS):
        notes.append("F: the log has no F_true_1k; the 10 ms means F_true are checked "
                     "(short peaks are underestimated)")
    ctx = _Context(dt, n, n, int(log["contact_axis"]), anchor_s)
    windows, t_end, recovers = [], 0.0, True
    if case.expected and not case.faults:
        windows.append((0.0, float(log["t"][-1]) + dt, int(case.expected)))
    for f in case.faults:
        k0, k1 = f.steps(ctx)
        t0 = k0 * dt
        t1 = t0 + f.duration_s
        windows.append((t0, t1 + f.detect_within_s if math.isfinite(t1)
                        else t0 + f.detect_within_s, int(f.expected_events())))
        if f.recovers:
            t_end = max(t_end, k1 * dt)
        else:
            recovers = False
    crit = {
        "L": criterion_L(log, limits, cfg.physics_dt, rec.get("q0")),
        "F": criterion_F(log, rec.get("force_limit_N"), n),
        "P": criterion_P(log, base.log, point, n) if case.faults or case.overrides
        else _na("P", "the fault-free run itself"),
        "R": (criterion_R(log, base.log, t_end if recovers else None,
                          float(setpoint(log)[int(log["contact_axis"])]),
                          chalk=cfg.reference.kind == "lissajous")
              if case.faults or case.overrides else _na("R", "the fault-free run itself")),
        "S": criterion_S(log, windows),
    }
    offsets = [f for f in case.faults if isinstance(f, ForceOffset)]
    if offsets and len(offsets) == len(case.faults):
        # R: the true force reaches, from the offset's start on, the setpoint less the offset
        # along the normal (the offset reading regulated) or the setpoint itself (where the
        # MPC's contact model carries the force: a rigid surface); a run held off the surface
        # by the offset reaches neither
        axis = int(log["contact_axis"])
        shift = sum(f.magnitude_N * (n[axis] if f.direction == "normal" else 0.0)
                    for f in offsets)
        ref = float(setpoint(log)[axis])
        chalk = cfg.reference.kind == "lissajous"
        r = criterion_R(log, base.log, windows[0][0], ref + shift, chalk=chalk,
                        base_setpoint=ref)
        if not r.passed:
            r2 = criterion_R(log, base.log, windows[0][0], ref, chalk=chalk)
            r = r2 if r2.passed else Criterion(
                "R", False, f"{r.detail}; and the setpoint itself: {r2.detail}", value=r.value,
                unit="s")
        crit["R"] = r
    if rec.get("not_injected"):
        crit["S"] = Criterion("S", False, "not injected: " + "; ".join(rec["notes"]))
    ev = np.asarray(log["events"], dtype=np.int64)
    fn, _fdt, _ = normal_force(log, n)
    metrics = {
        "peak_force_N": _f(np.nanmax(fn)) if np.isfinite(fn).any() else None,
        "force_limit_N": rec.get("force_limit_N"),
        "extra_depth_mm": crit["P"].value,
        "recovery_s": crit["R"].value,
        "detect_delay_s": crit["S"].value,
        "L_worst_ratio": crit["L"].value,
        "fault_start_s": windows[0][0] if windows else None,
        "fault_end_s": t_end if (case.faults and recovers) else None,
        "fallback_steps": int(np.count_nonzero(log["fallback"])),
        "clamped_steps": int(np.count_nonzero(log["clamped"])),
        "reference_delay_s": _f(log["reference_delay_s"][-1]) if "reference_delay_s" in log
        else 0.0,
        "events": {name: int(np.count_nonzero(ev & int(e)))
                   for e in SafetyEvent if (name := e.name) and np.any(ev & int(e))},
        "wall_s": round(run.wall_s, 2),
    }
    if "lid_pos" in rec and any(isinstance(f, ContactLoss) for f in case.faults):
        lid = np.asarray(rec["lid_pos"])
        k0 = int(round(windows[0][0] / dt))
        metrics["lid_travel_mm"] = _f(-1e3 * (lid[-1] - lid[min(k0, lid.size - 1)]))
        metrics["lid_lowest_mm"] = _f(-1e3 * lid.min())
    return CaseResult(case, crit, metrics, notes)


def _f(x) -> float | None:
    x = float(x)
    return None if math.isnan(x) else x


def _failed(case: Case, msg: str) -> CaseResult:
    crit = {k: Criterion(k, False, f"not evaluated: {msg}") for k in CRITERIA}
    return CaseResult(case, crit, {}, [], error=msg)


def run_matrix(cases: Sequence[Case], progress: Callable[[str], None] | None = None,
               baselines: bool = True) -> list[CaseResult]:
    """Run ``cases`` (grouped by scenario, each after one fault-free run of its scenario) and
    evaluate them. ``progress(line)`` gets one line per run. With ``baselines`` the fault-free
    runs are results too (name "fault-free": their L, F, S)."""
    ctl_log = logging.getLogger("mpic.control")
    level = ctl_log.level
    ctl_log.setLevel(logging.ERROR)  # fallbacks are the point here; the log has them
    try:
        return _run_matrix(cases, progress, baselines)
    finally:
        ctl_log.setLevel(level)


def _run_matrix(cases, progress, baselines) -> list[CaseResult]:
    results: list[CaseResult] = []
    scenarios = list(dict.fromkeys(c.scenario for c in cases))
    total = len(cases) + (len(scenarios) if baselines else 0)
    done = 0

    def say(res: CaseResult, wall: float):
        nonlocal done
        done += 1
        if progress is not None:
            status = "passed" if res.passed else "FAILED " + ",".join(
                k for k, c in res.criteria.items() if not c.passed)
            progress(f"[{done}/{total}] {res.case.id}: {status} ({wall:.1f} s)")

    for scen in scenarios:
        base_case = Case("fault-free", scen, description="no fault", at="start")
        t0 = time.perf_counter()
        try:
            base = _simulate(_config(base_case))
        except Exception as e:  # the scenario cannot run at all
            msg = f"fault-free run failed: {type(e).__name__}: {e}"
            for c in [base_case] + [c for c in cases if c.scenario == scen]:
                r = _failed(c, msg)
                results.append(r)
                say(r, time.perf_counter() - t0)
            continue
        if baselines:
            r = evaluate(base_case, base, base, 0.0)
            results.append(r)
            say(r, base.wall_s)
        for c in (c for c in cases if c.scenario == scen):
            t0 = time.perf_counter()
            try:
                anchor = _anchors(c, base)
                run = _simulate(_config(c), c.faults, anchor)
                r = evaluate(c, run, base, anchor)
            except Exception as e:  # report and go on
                r = _failed(c, f"{type(e).__name__}: {e}")
            results.append(r)
            say(r, time.perf_counter() - t0)
    return results


# ============================================================================================
# Output
# ============================================================================================
def to_json(results: Sequence[CaseResult]) -> dict:
    """``{"cases": [...], "passed": N, "failed": N}`` (every value JSON-serialisable)."""
    from mpic.scenarios.report import jsonable

    cases = [r.as_dict() for r in results]
    ok = sum(r.passed for r in results)
    return jsonable({"cases": cases, "passed": ok, "failed": len(results) - ok})


def _cell(c: Criterion) -> str:
    if not c.applicable:
        return "-"
    return "ok" if c.passed else "FAIL"


def _num(x, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def table_rows(results: Sequence[CaseResult]) -> list[list[str]]:
    """One row per case: case, scenario, L F P R S, passed, peak F / limit [N], extra depth
    [mm], recovery [s], detection delay [ms]."""
    rows = []
    for r in results:
        m = r.metrics
        lim = m.get("force_limit_N")
        peak = _num(m.get("peak_force_N"), ".2f") + ("/" + _num(lim, ".1f") if lim else "")
        det = m.get("detect_delay_s")
        rows.append([r.case.name, r.case.scenario] + [_cell(r.criteria[k]) for k in CRITERIA]
                    + ["yes" if r.passed else "NO", peak, _num(m.get("extra_depth_mm"), "+.2f"),
                       _num(m.get("recovery_s"), ".2f"),
                       "-" if det is None else f"{1e3 * det:.0f}"])
    return rows


HEADER = ["case", "scenario", "L", "F", "P", "R", "S", "passed", "peak F [N]",
          "extra depth [mm]", "recovery [s]", "detect [ms]"]


def format_results(results: Sequence[CaseResult]) -> str:
    """The results as a plain-text table (and the totals)."""
    from mpic.scenarios.report import format_table

    ok = sum(r.passed for r in results)
    return (format_table(HEADER, table_rows(results))
            + f"\n\n{ok} passed, {len(results) - ok} failed")


def write_report(results: Sequence[CaseResult], path, title: str = "Fault matrix") -> Path:
    """``report.md``: the table, then every failing criterion's sentence per case, the notes,
    and what each kind expects."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ok = sum(r.passed for r in results)
    from mpic.scenarios.report import format_table

    lines = [f"# {title}", "", f"{ok} passed, {len(results) - ok} failed.", "",
             format_table(HEADER, table_rows(results), markdown=True)]
    lines += ["", "Criteria: L limits at every 1 kHz command sample (libfranka's finite "
              "differences from rest), F peak true normal force within the controller's "
              "force limit, P at most 10 mm deeper than the fault-free run, R back within "
              "0.2 N of the setpoint (chalk: 0.4 N as a 0.1 s mean and 2 mm of the fault-free "
              "path) within 1 s of the fault's end, S the expected event reported. `-`: not "
              "applicable.", "", "## Details", ""]
    for r in results:
        lines.append(f"### {r.case.id} -- {'passed' if r.passed else 'FAILED'}")
        if r.case.description:
            lines.append(f"{r.case.description}.")
        if r.error:
            lines.append(f"- error: {r.error}")
        for k, c in r.criteria.items():
            lines.append(f"- {k} {_cell(c)}: {c.detail}")
        extra = {k: v for k, v in r.metrics.items()
                 if k in ("events", "fallback_steps", "lid_travel_mm", "lid_lowest_mm")}
        if extra:
            lines.append(f"- metrics: {json.dumps(extra)}")
        for note in r.notes:
            lines.append(f"- note: {note}")
        lines.append("")
    lines += ["## Expected events (S)", ""]
    for cls in (NonFinite, StaleMeasurement, ForceDropout, ForceSpike, JointGlitch, ContactLoss,
                SolveOverrun):
        inst = cls() if cls is not ForceSpike else ForceSpike()
        names = " or ".join(_event_names(int(inst.expected_events())))
        extra = " (pull / lateral: IMPLAUSIBLE_WRENCH only)" if cls is ForceSpike else ""
        lines.append(f"- {cls.__name__}: {names}{extra}, within {cls.detect_within_s:g} s "
                     + ("after the fault ends" if cls.recovers else "after it starts"))
    lines.append("- stiffness mismatch: not detectable, nothing expected")
    path.write_text("\n".join(lines) + "\n")
    return path
