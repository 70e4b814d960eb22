"""The safety layer's settings: force limit, contact supervision, plausibility, deadline policy.

:class:`SafetyConfig` is what :class:`~mpic.control.controller.InteractionMPC` enforces around
the solver every step (see the controller's module docstring for the order of the checks).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from mpic._checks import member, number
from mpic.estimation.plausibility import PlausibilityLimits

__all__ = ["DeadlinePolicy", "SafetyConfig", "default_force_limit"]


class DeadlinePolicy(enum.Enum):
    """What a solve slower than the deadline means.

    ``ENFORCE`` (the default, for a real robot): the late solution is not used; the controller
    falls back (``SafetyEvent.DEADLINE_MISSED``). ``REPORT`` (the simulator's default): the
    overrun is measured and reported (``SafetyEvent.DEADLINE_OVERRUN``) but the solution is
    used, so simulated physics does not depend on the machine's load. To enforce deadlines in
    simulation deterministically, keep ``ENFORCE`` and give the controller a simulated clock.
    """

    ENFORCE = "enforce"
    REPORT = "report"


def default_force_limit(pressing_ref_max_N: float) -> float:
    """The force limit a task gets by default [N]: ``max(2 |F_ref|, |F_ref| + 3 N)`` for the
    largest pressing force ``pressing_ref_max_N`` its reference asks for."""
    f = abs(number("pressing_ref_max_N", pressing_ref_max_N, unit="N"))
    return max(2.0 * f, f + 3.0)


@dataclass(frozen=True)
class SafetyConfig:
    """Settings of the safety layer.

    Parameters
    ----------
    force_limit_N : float or None
        Limit on the pressing force along the contact normal (the force magnitude without a
        contact model) that the controller enforces from its measurement [N], > 0: above it the
        command backs off (``SafetyEvent.FORCE_LIMIT``). None: :func:`default_force_limit` of
        the largest pressing force the force reference asks for over the first horizon. A
        reference beyond the limit is refused (at construction, and at run time by holding).
    trip_ratio : float
        The command starts backing off when the pressing force exceeds this fraction of the
        limit, or will exceed the limit ``force_lookahead_s`` ahead at its current rate, in
        (0, 1]: a margin for the sensing lag and the command stream's ramp.
    force_lookahead_s : float
        How far ahead the pressing force is extrapolated for the trip [s], >= 0 (default 0,
        off: at 20 ms it tripped on every nominal touch of the rigid table, whose force rises
        at ~230 N/s for a moment).
    backoff_ratio : float
        Backing off ends once the pressing force has stayed below this fraction of the limit
        for ``release_s``, in (0, trip_ratio); then the MPC restarts cold.
    release_s : float
        See ``backoff_ratio`` [s], >= 0.
    retract_m : float
        While backing off, the command holds the tool this far out along the normal from where
        it is [m], > 0.
    coast_s : float
        A rejected measurement (non-finite, stale, implausible) is bridged by solving from the
        MPC's own prediction of the state for at most this long [s] (consecutive), >= 0;
        beyond it (or without a prediction) the previous plan, then a hold.
    approach_zone_m : float
        Out of contact but within this distance of the surface (the last contact pose or the
        modelled surface) a rejected measurement stops the tool instead (no coasting, no plan
        replayed into a blind touch) [m], >= 0.
    contact_force_N : float
        Pressing force above which the tool counts as in measured contact [N], > 0; also the
        rise that confirms a touch as the surface. It must lie well above the force reading's
        noise (about 3 sigma): noise at this level confirms false touches (force-foam with
        ``sensor.force_noise_std=0.3`` reports one 7.3 mm in the air; 0.2: none). The
        controller estimates the noise over the first 30 samples after a reset
        (``InteractionMPC.force_noise_std_N``) and warns, naming the threshold it needs, when
        it is above a third of this.
    contact_travel_m : float
        Without measured contact, the tool may go at most this far beyond the last contact
        pose (or, before any contact, beyond the modelled surface) along the inward normal
        [m], > 0; beyond it contact counts as lost: the tool is stopped and held
        (``SafetyEvent.CONTACT_LOST``) until contact returns or
        :meth:`~mpic.control.controller.InteractionMPC.reset`.
    loss_speed_m_s : float
        After a contact, advancing faster than this [m/s] beyond a quarter of
        ``contact_travel_m`` without contact force is a loss too (detects a surface that gave
        way sooner), > 0.
    surface_uncertainty_m : float
        How far from the modelled surface the real one may be, either side [m], >= 0 (0, the
        default: where it is modelled, the paper's assumption). Before the first measured
        contact, within this distance of the modelled surface, the approach is *guarded*: the
        command's tool point advances along the inward normal at most ``guard_speed_m_s``
        (a touch there comes at a bounded speed; the task's references wait for it:
        ``InteractionMPC.reference_delay_s``), and beyond the modelled surface plus
        ``contact_travel_m`` at most ``search_speed_m_s`` -- a search for a surface that lies
        deeper than modelled, in place of the contact-lost stop, up to this distance plus
        ``contact_travel_m`` beyond the modelled surface (then the stop). After the first
        touch contact supervision is as without it (a lost contact is a stop, never a
        search). ``SafetyEvent.GUARDED_APPROACH`` reports the capped steps. With it declared,
        a touch (a contact after free motion whose force grows within ``contact_travel_m``: not
        an offset of the force reading) more than ``contact_travel_m`` from the modelled surface
        moves the contact plane and the force-depth limit's surface to it. A touch more than
        this distance plus ``contact_travel_m`` *before* it (with the default 0: any early
        touch) is reported as ``SafetyEvent.UNEXPECTED_CONTACT`` (it came at the approach's
        speed); with nothing declared the model is still trusted (a noisy reading can look like
        an early touch).
    guard_speed_m_s, search_speed_m_s : float
        See ``surface_uncertainty_m`` [m/s], > 0.
    deadline : DeadlinePolicy
        What a solve slower than the deadline means.
    plausibility : PlausibilityLimits
        What a plausible measurement is (:mod:`mpic.estimation.plausibility`).
    """

    force_limit_N: float | None = None
    trip_ratio: float = 0.9
    force_lookahead_s: float = 0.0
    backoff_ratio: float = 0.6
    release_s: float = 0.05
    retract_m: float = 0.001
    coast_s: float = 0.5
    approach_zone_m: float = 0.005
    contact_force_N: float = 0.3
    contact_travel_m: float = 0.002
    loss_speed_m_s: float = 0.005
    surface_uncertainty_m: float = 0.0
    guard_speed_m_s: float = 0.02
    search_speed_m_s: float = 0.01
    deadline: DeadlinePolicy = DeadlinePolicy.ENFORCE
    plausibility: PlausibilityLimits = field(default_factory=PlausibilityLimits)

    def __post_init__(self):
        def positive(name: str, unit: str) -> None:
            object.__setattr__(self, name, number(name, getattr(self, name), lo=0.0,
                                                  lo_open=True, unit=unit))

        if self.force_limit_N is not None:
            positive("force_limit_N", "N")
        trip = number("trip_ratio", self.trip_ratio, lo=0.0, lo_open=True, hi=1.0)
        object.__setattr__(self, "trip_ratio", trip)
        object.__setattr__(self, "backoff_ratio", number(
            "backoff_ratio", self.backoff_ratio, lo=0.0, lo_open=True, hi=trip, hi_open=True,
            why="below trip_ratio"))
        for name, unit in (("force_lookahead_s", "s"), ("release_s", "s"), ("coast_s", "s"),
                           ("approach_zone_m", "m"), ("surface_uncertainty_m", "m")):
            object.__setattr__(self, name, number(name, getattr(self, name), lo=0.0, unit=unit))
        for name, unit in (("retract_m", "m"), ("contact_force_N", "N"),
                           ("contact_travel_m", "m"), ("loss_speed_m_s", "m/s"),
                           ("guard_speed_m_s", "m/s"), ("search_speed_m_s", "m/s")):
            positive(name, unit)
        object.__setattr__(self, "deadline", member("deadline", self.deadline, DeadlinePolicy))
        if not isinstance(self.plausibility, PlausibilityLimits):
            raise ValueError(f"plausibility: expected PlausibilityLimits, got "
                             f"{type(self.plausibility).__name__}")
