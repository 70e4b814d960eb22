"""The acceptance bounds of the paper's experiments, the paper's stated results, and why a
bound this version does not meet is not met -- the one copy that ``report.md``,
``metrics.json``, ``mpic reproduce --strict`` and ``tests/scenarios/test_paper_bounds.py`` read.

:data:`SCENARIO_BOUNDS` is the one registry: scenario -> its :class:`Bound` s (the paper's,
the other arms', force-tilted); :data:`BOUNDS` the part ``mpic reproduce`` checks;
:data:`VARIANTS` the configs a scenario's bounds are checked at (force-tilted's tilts;
:func:`cases`). :data:`KNOWN_UNMET` is the one list of bounds this version does not meet,
each with its cause and its ceiling (:class:`KnownUnmet`), scenario-wide or for one variant;
:func:`bounds_of` gives a scenario's bounds with them resolved at a config.
:func:`evaluate_bounds` checks bounds against the runs' metrics; :func:`cause` says in one line
why a bound is not met: the bound's ``known_cause`` (a limitation of this version, measured
and explained), a timing bound's machine load, or that it is not a known limitation.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

__all__ = [
    "Bound",
    "BoundResult",
    "BOUNDS",
    "SCENARIO_BOUNDS",
    "KNOWN_UNMET",
    "KnownUnmet",
    "VARIANTS",
    "bounds_of",
    "cases",
    "known_unmet",
    "resolve",
    "PAPER",
    "PAPER_TIMING",
    "PAPER_SCENARIOS",
    "EXTRA_SCENARIOS",
    "TILT_DEGREES",
    "ARM_SCENARIOS",
    "evaluate_bounds",
    "cause",
    "bound_records",
]

#: The paper's five scenarios, in the order of Section IV.
PAPER_SCENARIOS = ("force-foam", "force-rigid", "force-rigid-wrong", "force-sine", "chalk")
#: The paper's tasks on the other in-tree arms (the robots issue's bounds).
ARM_SCENARIOS = ("force-foam-iiwa14", "force-foam-ur5e", "chalk-iiwa14")

#: The paper's stated results: scenario -> metric -> statement ("*" = the scenario as a whole).
PAPER: dict[str, dict[str, str]] = {
    "force-foam": {
        "*": "contact ~0.5 s, reference reached 0.6 s later, no overshoot",
        "contact_time_s": "~0.5 s",
        "settling_time_after_contact_s": "0.6 s",
        "overshoot_pct": "none",
    },
    "force-rigid": {
        "*": "contact shortly before 0.5 s, reference reached 0.6 s later, no overshoot",
        "contact_time_s": "shortly before 0.5 s",
        "settling_time_after_contact_s": "0.6 s",
        "overshoot_pct": "none",
    },
    "force-rigid-wrong": {
        "*": "significant overshoot (MPC assumes 500 N/m on the rigid table)",
        "overshoot_pct": "significant",
    },
    "force-sine": {
        "*": "-8 N bound held throughout; reference followed well inside it",
        "constraint_violation_N": "-8 N bound held (0)",
        "force_min_N": ">= -8 N",
        "rms_force_error_N": "followed sufficiently well",
    },
    "chalk": {
        "*": "Lissajous path drawn with a force of about 5 N",
        "position_rms_mm": "path drawn (Fig. 6)",
        "force_mean_N": "~5 N",
    },
}
#: The paper's computation time with the Table I settings.
PAPER_TIMING = "3.0 ms average, 4 ms worst case (C, Intel i5-8250U)"


@dataclass(frozen=True)
class Bound:
    """One acceptance bound.

    Attributes
    ----------
    scenario : str
        Scenario whose metric is checked.
    metric : str
        The metrics.json key shown as the measured value.
    text : str
        The bound as written in the report, e.g. ``"overshoot_pct <= 2 %"``.
    check : callable
        ``check(value, metrics_by_scenario) -> bool``: ``value`` is the metric (never None
        here), ``metrics_by_scenario`` every run's metrics (for bounds relative to another run).
    needs : tuple of str
        Other scenarios the check reads (it is "not run" without them).
    known_cause : str or None
        Why this version does not meet the bound (what limits it, as measured), or None if it
        is expected to be met. The paper-bounds test keeps such a bound as a strict known
        failure, so the day it is met the cause must go; the bound itself is never loosened.
    ceiling : float or None
        For a bound with a ``known_cause``: the worst value tolerated meanwhile (at most 1.25x
        the value measured when it was set), so a known-unmet bound cannot silently get worse;
        the paper-bounds test asserts ``value <= ceiling``. None for the other bounds.
    """

    scenario: str
    metric: str
    text: str
    check: Callable[[float, Mapping[str, Mapping]], bool]
    needs: tuple[str, ...] = ()
    known_cause: str | None = None
    ceiling: float | None = None

    @property
    def timing(self) -> bool:
        """A wall-clock bound (depends on the machine and its load, not only on the code)."""
        return self.metric.startswith(("solve_ms", "step_ms"))


@dataclass(frozen=True)
class BoundResult:
    """A :class:`Bound` evaluated: ``status`` is ``"met"``, ``"not met"`` or ``"not run"``
    (the scenario, or one it needs, is missing); ``value`` the measured metric (None if it could
    not be computed, which counts as not met)."""

    bound: Bound
    status: str
    value: float | int | None

    @property
    def met(self) -> bool:
        return self.status == "met"


def _le(x):
    return lambda v, _m: v <= x


def _ge(x):
    return lambda v, _m: v >= x


def _within(lo, hi):
    return lambda v, _m: lo <= v <= hi


@dataclass(frozen=True)
class KnownUnmet:
    """Why this version does not meet a bound, and the worst value tolerated meanwhile.

    Attributes
    ----------
    cause : str
        What limits it, as measured and explained (one line).
    ceiling : float
        At most 1.25x ``measured`` (to 3 significant digits): the paper-bounds test asserts
        ``value <= ceiling``, so a known-unmet bound cannot silently get worse. Lower it when
        the value improves; never raise it to get a test green.
    measured : float
        The value measured when the ceiling was set (default settings, the commit in
        :data:`KNOWN_UNMET`'s comment).
    """

    cause: str
    ceiling: float
    measured: float

    def __post_init__(self):
        if not (len(self.cause) > 30 and "\n" not in self.cause):
            raise ValueError(f"cause: expected one line that says why, got {self.cause!r}")
        top = float(f"{1.25 * self.measured:.3g}")
        if not (0 < self.measured <= self.ceiling <= top):
            raise ValueError(f"ceiling: expected measured <= ceiling <= 1.25 x measured = "
                             f"{top:g} (3 digits), got {self.ceiling!r} (measured "
                             f"{self.measured!r})")


#: A variant of a scenario its bounds are checked at: (dotted config key, value) pairs, e.g.
#: ``(("environment.tilt_deg", 15.0),)``; ``()`` is the registry's config as it is.
Variant = tuple[tuple[str, float], ...]

#: The tilts force-tilted is checked at (``environment.tilt_deg``) [deg].
TILT_DEGREES = (5.0, 10.0, 15.0)

#: scenario -> the variants its bounds are checked at (the tests, :func:`cases`); a scenario not
#: listed is checked at its registry config only.
VARIANTS: dict[str, tuple[Variant, ...]] = {
    "force-tilted": tuple((("environment.tilt_deg", d),) for d in TILT_DEGREES),
}

#: (scenario, bound text, variant) -> why this version does not meet the bound there, and its
#: ceiling: the one list of known-unmet bounds. The variant ``()`` means every config of the
#: scenario; a non-empty one only a config with those values (and it wins over ``()``).
#: Ceilings as measured on main d86da8a, default settings.
KNOWN_UNMET: dict[tuple[str, str, Variant], KnownUnmet] = {
    ("force-rigid", "steady_state_error_N <= 0.02 N", ()): KnownUnmet(
        "on the rigid table the tool barely penetrates, so the contact indicator rests at "
        "s ~ 0.5 and the out-of-contact z weight pulls against the force term; 4 gradient "
        "iterations per step do not reach that balance (0.028 N; 20 iterations: 0.012 N, "
        "benchmarks/convergence_study.md); the Gauss-Newton step with mpc.w_du = 0.01 per "
        "joint meets it at 4 (0.0135 N) but is not the default: its model rebuilds put "
        "solve_ms_p99 over 1 ms and it loses contact on chalk-iiwa14 "
        "(benchmarks/gn_default_study.md)",
        ceiling=0.0355, measured=0.02848),
    ("chalk", "position_rms_mm <= 2 mm", ()): KnownUnmet(
        "with Table I's 4 gradient iterations the solve lags the Lissajous (3.4 mm; the "
        "reduced Hessian's condition number is 6e4-2e5 and no step rule, input scaling or "
        "block preconditioner measured converges faster at 4, benchmarks/convergence_study.md); "
        "more iterations track closer but then plan faster than the robot's acceleration "
        "limits allow: the touch peaks at 43-69 N and contact is lost (8: 1.1 mm, 0.21 s lost; "
        "20: 0.66 mm, 0.03 s lost); with the input-rate term mpc.w_du = 0.01 per joint 8 and "
        "20 iterations track at 1.04 and 0.39 mm with no contact loss and an 8 N touch, but at "
        "4 iterations the same weight slows the solve (4.5 mm, touch peak 10.8 N), so it is "
        "not the default (benchmarks/input_rate_study.md); the Gauss-Newton step with that "
        "weight meets it at 4 (0.38 mm) but is not the default: its model rebuilds put "
        "solve_ms_p99 over 1 ms and it loses contact on chalk-iiwa14 "
        "(benchmarks/gn_default_study.md)",
        ceiling=4.23, measured=3.384),  # force lag made up for
}
# Met since (kept here as the record): the foam overshoot, 2.46 % along the normal on
# force-foam and 2.40-2.47 % on force-tilted, since the MPC makes up for the momentum
# observer's 10 ms lag (InteractionMPC's force_lag_s, model.force_lag_s): 0.78 % and
# 0.76-0.79 % at 5-20 deg; force-tilted's 15 deg in-plane drift, 1.14 mm, since the MPC's
# contact plane is where the tip sphere touches the tilted surface
# (mpic.interaction.plane.tip_clearance): now 0.37 / 0.38 / 0.38 mm at 5 / 10 / 15 deg.


def _value(cfg, dotted: str):
    obj = cfg
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def known_unmet(bound: Bound, cfg=None) -> KnownUnmet | None:
    """The :data:`KNOWN_UNMET` entry of ``bound`` for the scenario config ``cfg`` (None: the
    registry's): that of a variant whose values ``cfg`` has, else the scenario-wide one, else
    None (the bound is expected met)."""
    scenario_wide = None
    for (name, text, variant), known in KNOWN_UNMET.items():
        if name != bound.scenario or text != bound.text:
            continue
        if not variant:
            scenario_wide = known
        elif cfg is not None and all(_value(cfg, k) == v for k, v in variant):
            return known
    return scenario_wide


def resolve(bound: Bound, cfg=None) -> Bound:
    """``bound`` with the ``known_cause`` and ``ceiling`` of :func:`known_unmet` at ``cfg``."""
    known = known_unmet(bound, cfg)
    return replace(bound, known_cause=None if known is None else known.cause,
                   ceiling=None if known is None else known.ceiling)


def _force_step_bounds(name: str, overshoot_max: float, sse_max: float = 0.02) -> list[Bound]:
    return [
        Bound(name, "contact_time_s", "0.4 s <= contact_time_s <= 0.6 s", _within(0.4, 0.6)),
        Bound(name, "settling_time_after_contact_s", "settling_time_after_contact_s <= 0.6 s",
              _le(0.6)),
        Bound(name, "overshoot_pct", f"overshoot_pct <= {overshoot_max:g} %", _le(overshoot_max)),
        Bound(name, "steady_state_error_N", f"steady_state_error_N <= {sse_max:g} N",
              _le(sse_max)),
    ]


def _wrong_vs_rigid(v, m):
    ref = m["force-rigid"].get("overshoot_pct")
    return ref is not None and v >= 3.0 * ref


def _common_bounds(name: str) -> list[Bound]:
    return [
        Bound(name, "fallbacks", "fallbacks = 0", lambda v, _m: v == 0),
        Bound(name, "solve_ms_p99", "solve_ms_p99 <= 1 ms", _le(1.0)),
        # the 1 kHz command as a real Panda would check it (libfranka rate_limiting.h)
        Bound(name, "velocity_violations", "velocity_violations = 0", lambda v, _m: v == 0),
        Bound(name, "accel_violations", "accel_violations = 0", lambda v, _m: v == 0),
        Bound(name, "jerk_violations", "jerk_violations = 0", lambda v, _m: v == 0),
    ]


def _force_peak(name: str, peak_max: float) -> Bound:
    return Bound(name, "force_peak_N", f"force_peak_N <= {peak_max:g} N", _le(peak_max))


_OWN_BOUNDS: dict[str, list[Bound]] = {
    "force-foam": _force_step_bounds("force-foam", 2.0) + [_force_peak("force-foam", 4.0)],
    "force-rigid": _force_step_bounds("force-rigid", 5.0) + [_force_peak("force-rigid", 4.0)],
    "force-rigid-wrong": [
        Bound("force-rigid-wrong", "overshoot_pct", "overshoot_pct >= 20 %", _ge(20.0)),
        Bound("force-rigid-wrong", "overshoot_pct", "overshoot_pct >= 3 x force-rigid's",
              _wrong_vs_rigid, needs=("force-rigid",)),
    ],
    "force-sine": [
        Bound("force-sine", "constraint_violation_N", "constraint_violation_N <= 0.1 N",
              _le(0.1)),
        Bound("force-sine", "rms_force_error_N", "rms_force_error_N <= 0.3 N", _le(0.3)),
    ],
    # as force-foam, on the tilted foam, plus the tool held in the plane after contact
    "force-tilted": _force_step_bounds("force-tilted", 2.0) + [
        Bound("force-tilted", "drift_inplane_mm", "drift_inplane_mm <= 1 mm", _le(1.0))],
    "chalk": [
        Bound("chalk", "position_rms_mm", "position_rms_mm <= 2 mm", _le(2.0)),
        Bound("chalk", "force_mean_N", "4.5 N <= force_mean_N <= 5.5 N", _within(4.5, 5.5)),
        Bound("chalk", "contact_lost_s", "contact_lost_s = 0", lambda v, _m: v == 0),
        _force_peak("chalk", 10.0),
    ],
    # the robots issue: the foam task on the iiwa 14 and the UR5e, the chalk on the iiwa
    "force-foam-iiwa14": _force_step_bounds("force-foam-iiwa14", 5.0, 0.05)
    + [_force_peak("force-foam-iiwa14", 4.0)],
    "force-foam-ur5e": _force_step_bounds("force-foam-ur5e", 5.0, 0.05)
    + [_force_peak("force-foam-ur5e", 4.0)],
    "chalk-iiwa14": [
        Bound("chalk-iiwa14", "position_rms_mm", "position_rms_mm <= 5 mm", _le(5.0)),
        Bound("chalk-iiwa14", "force_mean_N", "4.5 N <= force_mean_N <= 5.5 N",
              _within(4.5, 5.5)),
        Bound("chalk-iiwa14", "contact_lost_s", "contact_lost_s = 0", lambda v, _m: v == 0),
        _force_peak("chalk-iiwa14", 10.0),
    ],
}


#: Every scenario's acceptance bounds, keyed by scenario (the paper's, the other arms',
#: force-tilted): the one registry. The issue's "all: fallbacks = 0; solve_ms_p99 <= 1" and
#: the safety issue's "every scenario 0 velocity, acceleration and jerk violations" are one
#: entry per scenario. ``known_cause`` and ``ceiling`` are the scenario-wide ones
#: (:func:`bounds_of` with a config for a variant's).
SCENARIO_BOUNDS: dict[str, tuple[Bound, ...]] = {
    name: tuple(resolve(b) for b in own + _common_bounds(name))
    for name, own in _OWN_BOUNDS.items()
}
#: The bounds ``mpic reproduce`` checks and ``report.md`` lists: those of the paper's and the
#: other arms' scenarios, in that order.
BOUNDS: tuple[Bound, ...] = tuple(
    b for name in PAPER_SCENARIOS + ARM_SCENARIOS for b in SCENARIO_BOUNDS[name])
#: Scenarios beyond the paper with acceptance bounds of their own, not run by ``mpic
#: reproduce`` (by name: ``mpic run force-tilted``).
EXTRA_SCENARIOS = tuple(n for n in SCENARIO_BOUNDS if n not in PAPER_SCENARIOS + ARM_SCENARIOS)


def bounds_of(scenario: str, cfg=None) -> tuple[Bound, ...]:
    """The acceptance bounds of ``scenario`` (none for a scenario without), their known causes
    and ceilings resolved at its config ``cfg`` (:func:`resolve`; None: the registry's)."""
    own = SCENARIO_BOUNDS.get(scenario, ())
    return own if cfg is None else tuple(resolve(b, cfg) for b in own)


def cases() -> list[tuple[str, Variant]]:
    """Every (scenario, variant) the acceptance bounds are checked at: each scenario of
    :data:`SCENARIO_BOUNDS` at each of its :data:`VARIANTS` (its registry config if none)."""
    return [(name, v) for name in SCENARIO_BOUNDS for v in VARIANTS.get(name, ((),))]


def evaluate_bounds(metrics_by_scenario: Mapping[str, Mapping],
                    bounds=BOUNDS) -> list[BoundResult]:
    """Evaluate ``bounds`` against the runs' metrics (scenario name -> metrics dict).

    A bound whose scenario (or a scenario it ``needs``) was not run is ``"not run"``; a metric
    that is None (could not be computed) is ``"not met"``.
    """
    out = []
    for b in bounds:
        if b.scenario not in metrics_by_scenario or any(
            n not in metrics_by_scenario for n in b.needs
        ):
            out.append(BoundResult(b, "not run", None))
            continue
        v = metrics_by_scenario[b.scenario].get(b.metric)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            out.append(BoundResult(b, "not met", None))
            continue
        out.append(BoundResult(b, "met" if b.check(v, metrics_by_scenario) else "not met", v))
    return out


def _load() -> str:
    try:
        one, _five, _fifteen = os.getloadavg()
    except OSError:  # pragma: no cover - not on every platform
        return "an unknown load"
    return f"load average {one:.1f} on {os.cpu_count() or '?'} cores"


def cause(result: BoundResult, notes=()) -> str:
    """One line on why ``result`` is not met ("" if it is met).

    The bound's ``known_cause``; for a timing bound the machine's load (wall-clock times on a
    shared machine say little about the controller: ``mpic bench`` on an idle machine does);
    for a metric that could not be computed, the run's note about it; otherwise that it is not
    a known limitation of this version.
    """
    if result.status == "met":
        return ""
    b = result.bound
    if result.status == "not run":
        missing = ", ".join((b.scenario,) + b.needs)
        return f"not run: needs the {missing} run(s)"
    if b.known_cause:
        return f"known limitation: {b.known_cause}"
    if result.value is None:
        why = [n for n in notes if b.metric in n] or [n for n in notes if "never" in n]
        return "could not be computed" + (f": {why[0]}" if why else "")
    if b.timing:
        return (f"wall-clock timing on a shared machine ({_load()} at the end); judge by "
                "`mpic bench` on an idle machine")
    return ("not a known limitation of this version: compare with the README's results (a "
            "regression, or a changed config)")


def bound_records(results: list[BoundResult], notes_by_scenario=None) -> list[dict]:
    """The bounds as JSON-ready records: ``bound``, ``metric``, ``value``, ``status``, ``cause``
    (for ``metrics.json``)."""
    notes_by_scenario = notes_by_scenario or {}
    return [
        {"bound": r.bound.text, "metric": r.bound.metric, "value": r.value, "status": r.status,
         "cause": cause(r, notes_by_scenario.get(r.bound.scenario, ())) or None}
        for r in results
    ]
