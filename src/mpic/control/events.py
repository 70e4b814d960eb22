"""Why the safety layer stepped in: one flag per detector, reported with every command.

Every :class:`~mpic.control.controller.Command` carries ``events`` (a :class:`SafetyEvent`
bitmask, ``SafetyEvent(0)`` when nothing happened) beside its human-readable ``fallback`` and
``clamped`` sentences; the run log stores the integer per MPC step, so a fault matrix can check
that every detectable fault was reported.
"""

from __future__ import annotations

import enum


class SafetyEvent(enum.IntFlag):
    """What the controller detected or enforced in one MPC step."""

    NONFINITE_MEASUREMENT = 1 << 0  #: NaN/inf in t, q, dq or F_ext: not passed on
    IMPLAUSIBLE_JOINTS = 1 << 1  #: q outside the limits or moved faster than physically possible
    IMPLAUSIBLE_WRENCH = 1 << 2  #: F_ext beyond the sensor range or changing faster than allowed
    STALE_MEASUREMENT = 1 << 3  #: timestamp not advancing, or values frozen
    SOLVER_FAILED = 1 << 4  #: non-finite or infeasible solver output
    DEADLINE_MISSED = 1 << 5  #: the solve took longer than the deadline (enforced policy)
    DEADLINE_OVERRUN = 1 << 6  #: the solve took longer than the deadline (report-only policy)
    CONTACT_LOST = 1 << 7  #: no contact force beyond where the surface should be: stop, hold
    FORCE_LIMIT = 1 << 8  #: measured contact force beyond the force limit: back off
    WORKSPACE_LIMIT = 1 << 9  #: the command would leave the workspace box: held at its edge
    RATE_LIMIT = 1 << 10  #: the command was rate-limited (velocity/acceleration/jerk)
    JOINT_LIMIT = 1 << 11  #: the command was clamped to the joint limits
    REFERENCE_ERROR = 1 << 12  #: a reference function raised or returned a bad value
    GUARDED_APPROACH = 1 << 13  #: near an uncertain surface the command's approach speed capped
    #: a confirmed touch came before the modelled surface, beyond its declared uncertainty (met
    #: at the approach's speed; with an uncertainty declared the contact plane moves to it)
    UNEXPECTED_CONTACT = 1 << 14


#: Events that mean the solver's answer was not used this step.
FALLBACK_EVENTS = (SafetyEvent.NONFINITE_MEASUREMENT | SafetyEvent.IMPLAUSIBLE_JOINTS
                   | SafetyEvent.IMPLAUSIBLE_WRENCH | SafetyEvent.STALE_MEASUREMENT
                   | SafetyEvent.SOLVER_FAILED | SafetyEvent.DEADLINE_MISSED
                   | SafetyEvent.CONTACT_LOST | SafetyEvent.FORCE_LIMIT
                   | SafetyEvent.REFERENCE_ERROR)
