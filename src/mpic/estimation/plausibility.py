"""Measurement plausibility: what a measurement must satisfy before it reaches the OCP.

A real robot's measurements fail in a few typical ways: a value that is not a number, a joint
reading outside the joint range or one that moved faster than the joint can, a wrench reading
beyond the sensor's range, a spike or a dropout to zero, and a driver that hands over the same
sample twice. :class:`MeasurementGuard` checks every sample against the last one it accepted
and says, with a reason, whether the controller may use it.

A wrench that *jumps* -- its force part changes by more than ``wrench_rate_N_per_s`` times the
sample interval from the last accepted sample -- is rejected until the new level has held for
``reacquire_s`` (each raw sample within the rate of the one before): a spike of one or two
samples never reaches the OCP, a real step of the contact force (an impact, a surface that gives
way) is accepted a few samples late. A reading of exactly zero on all six axes while the last
accepted one was in contact is a dropout (a live sensor or observer never reads exact zeros) and
is rejected for as long as it lasts: passed on, it would make the MPC push twice as hard.

What it does not detect: frozen values with an advancing timestamp (encoders at rest legitimately
repeat), a slow drift or bias of the wrench, a dropout to a noisy near-zero value (accepted once
it has held for ``reacquire_s``; the contact supervisor then stops the tool if it advances into
the surface, which it cannot do on a rigid one), and a wrong measurement that is physically
plausible.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from mpic._checks import number

__all__ = ["PlausibilityLimits", "MeasurementGuard", "MeasurementFault", "Verdict"]


class MeasurementFault(enum.Enum):
    """Why a sample was rejected."""

    NONFINITE = "non-finite"  #: NaN or inf in t, q, dq or F_ext
    STALE = "stale"  #: the timestamp does not advance
    JOINTS = "joints"  #: q outside the range, moving too fast, or dq beyond the joint's reach
    WRENCH = "wrench"  #: beyond the sensor range, an unconfirmed jump, or a dropout


def _positive(name: str, value, allow_inf: bool = False) -> float:
    return number(name, value, lo=0.0, lo_open=True, allow_inf=allow_inf)


@dataclass(frozen=True)
class PlausibilityLimits:
    """What a plausible measurement is.

    Parameters
    ----------
    q_tolerance_rad : float
        How far outside the joint limits a measured q may be [rad] (encoder and model offsets).
    joint_speed_factor : float
        A joint may move at most this multiple of its velocity limit between two samples
        (the velocity limit bounds the command, not the physics), > 0.
    q_step_tolerance_rad : float
        Absolute allowance on each joint step between samples [rad] (noise), > 0.
    wrench_range_N : float
        Sensor range: |F| (force part) above it is implausible [N].
    moment_range_Nm : float
        Sensor range of the moment part [N*m].
    wrench_rate_N_per_s : float
        A force part changing faster than this from the last accepted sample is a jump [N/s]
        (module docstring); inf disables the check.
    reacquire_s : float
        How long a jumped wrench must hold steady before it is accepted [s], > 0.
    contact_force_N : float
        |F| above which the last accepted wrench counts as "in contact" for the dropout check
        [N].
    """

    q_tolerance_rad: float = 0.02
    joint_speed_factor: float = 1.5
    q_step_tolerance_rad: float = 1e-3
    wrench_range_N: float = 100.0
    moment_range_Nm: float = 30.0
    wrench_rate_N_per_s: float = 1000.0
    reacquire_s: float = 0.03
    contact_force_N: float = 0.3

    def __post_init__(self):
        for name in ("q_tolerance_rad", "q_step_tolerance_rad", "joint_speed_factor",
                     "reacquire_s", "contact_force_N"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        for name in ("wrench_range_N", "moment_range_Nm", "wrench_rate_N_per_s"):
            object.__setattr__(self, name, _positive(name, getattr(self, name), allow_inf=True))


@dataclass(frozen=True)
class Verdict:
    """The guard's answer for one sample: ``accepted``, the :class:`MeasurementFault` and a
    sentence naming the bad value (both None when accepted)."""

    accepted: bool
    fault: MeasurementFault | None
    reason: str | None


_OK = Verdict(True, None, None)


class MeasurementGuard:
    """Checks each measurement against the physics and the last accepted one.

    Parameters
    ----------
    q_min, q_max, dq_max : (n,) arrays
        The robot's joint limits [rad] and velocity limits [rad/s].
    limits : PlausibilityLimits
    """

    def __init__(self, q_min, q_max, dq_max, limits: PlausibilityLimits | None = None):
        self.limits = PlausibilityLimits() if limits is None else limits
        if not isinstance(self.limits, PlausibilityLimits):
            raise ValueError(f"limits: expected PlausibilityLimits, got "
                             f"{type(self.limits).__name__}")
        tol = self.limits.q_tolerance_rad
        self._q_lo = np.asarray(q_min, dtype=float) - tol
        self._q_hi = np.asarray(q_max, dtype=float) + tol
        self._dq_max = np.asarray(dq_max, dtype=float) * self.limits.joint_speed_factor
        self.reset()

    def reset(self) -> None:
        """Forget the history: the next finite sample inside the limits is accepted."""
        self.t: float | None = None  # last sample's time (accepted or not)
        self.t_accepted: float | None = None
        self.t_prev_accepted: float | None = None  # the one before (for rates)
        self.q: np.ndarray | None = None  # last accepted
        self.F: np.ndarray | None = None
        self._F_raw: np.ndarray | None = None  # last finite wrench sample, accepted or not
        self._steady_since: float | None = None  # the raw wrench has held steady since then

    def check(self, t: float, q: np.ndarray, F: np.ndarray, dq: np.ndarray | None) -> Verdict:
        """Judge one sample: time [s], q (n,) [rad], F_ext (6,) [N, N*m], dq (n,) [rad/s] or
        None (shapes already checked by the caller)."""
        lim = self.limits
        t = float(t)
        if not (math.isfinite(t) and np.isfinite(q).all() and np.isfinite(F).all()
                and (dq is None or np.isfinite(dq).all())):
            return Verdict(False, MeasurementFault.NONFINITE,
                           "non-finite measurement (NaN or inf in t, q, dq or F_ext)")
        t_prev, self.t = self.t, t
        if t_prev is not None and t <= t_prev:
            return Verdict(False, MeasurementFault.STALE,
                           f"stale measurement: t = {t:.6f} s does not advance past "
                           f"{t_prev:.6f} s")
        out = np.flatnonzero((q < self._q_lo) | (q > self._q_hi))
        if out.size:
            i = int(out[0])
            return Verdict(False, MeasurementFault.JOINTS,
                           f"q[{i}] = {q[i]:.4f} rad outside the joint range "
                           f"[{self._q_lo[i]:.4f}, {self._q_hi[i]:.4f}] rad")
        if dq is not None:
            fast = np.flatnonzero(np.abs(dq) > self._dq_max)
            if fast.size:
                i = int(fast[0])
                return Verdict(False, MeasurementFault.JOINTS,
                               f"dq[{i}] = {dq[i]:.3f} rad/s beyond what the joint can do "
                               f"(+-{self._dq_max[i]:.3f} rad/s)")
        if self.q is not None:
            elapsed = t - self.t_accepted
            allowed = self._dq_max * elapsed + lim.q_step_tolerance_rad
            jump = np.flatnonzero(np.abs(q - self.q) > allowed)
            if jump.size:
                i = int(jump[0])
                return Verdict(False, MeasurementFault.JOINTS,
                               f"q[{i}] moved {q[i] - self.q[i]:+.4f} rad in {elapsed * 1e3:.1f} "
                               f"ms, more than the joint can ({allowed[i]:.4f} rad)")
        self._track_steadiness(t, t_prev, F)
        f_norm = float(np.linalg.norm(F[:3]))
        m_norm = float(np.linalg.norm(F[3:]))
        if f_norm > lim.wrench_range_N or m_norm > lim.moment_range_Nm:
            return Verdict(False, MeasurementFault.WRENCH,
                           f"|F_ext| = {f_norm:.1f} N, {m_norm:.1f} N*m beyond the sensor range "
                           f"({lim.wrench_range_N:g} N, {lim.moment_range_Nm:g} N*m)")
        if self.F is not None:
            in_contact = float(np.linalg.norm(self.F[:3])) > lim.contact_force_N
            if in_contact and not F.any():
                return Verdict(False, MeasurementFault.WRENCH,
                               "F_ext reads exactly 0 on all axes while in contact (dropout)")
            elapsed = t - self.t_accepted
            step = float(np.linalg.norm(F[:3] - self.F[:3]))
            steady = self._steady_since is not None and t - self._steady_since >= (
                lim.reacquire_s - 1e-9)
            if step > lim.wrench_rate_N_per_s * elapsed and not steady:
                return Verdict(False, MeasurementFault.WRENCH,
                               f"F_ext jumped by {step:.2f} N in {elapsed * 1e3:.1f} ms "
                               f"(> {lim.wrench_rate_N_per_s:g} N/s): held back until it "
                               f"holds for {lim.reacquire_s * 1e3:.0f} ms")
        self.t_prev_accepted = self.t_accepted
        self.q, self.F, self.t_accepted = q.copy(), F.copy(), t
        return _OK

    def _track_steadiness(self, t: float, t_prev: float | None, F: np.ndarray) -> None:
        """Since when the raw wrench has changed by no more than the rate limit per sample."""
        prev, self._F_raw = self._F_raw, F.copy()
        if prev is None or t_prev is None:
            self._steady_since = t
            return
        rate = float(np.linalg.norm(F[:3] - prev[:3])) / (t - t_prev)
        if rate > self.limits.wrench_rate_N_per_s:
            self._steady_since = t
