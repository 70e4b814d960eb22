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
from numba import njit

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


# The compiled check's answer codes (0: accepted); the index names the joint where one does.
_OK_CODE, _NONFINITE, _STALE, _Q_RANGE, _DQ_FAST, _Q_JUMP, _F_RANGE, _DROPOUT, _F_JUMP = range(9)
_FAULT_OF = {_NONFINITE: MeasurementFault.NONFINITE, _STALE: MeasurementFault.STALE,
             _Q_RANGE: MeasurementFault.JOINTS, _DQ_FAST: MeasurementFault.JOINTS,
             _Q_JUMP: MeasurementFault.JOINTS, _F_RANGE: MeasurementFault.WRENCH,
             _DROPOUT: MeasurementFault.WRENCH, _F_JUMP: MeasurementFault.WRENCH}

# The guard's memory (one float64 array; NaN = none yet): the scalars, then the last accepted q
# (n), the last accepted wrench (6), the last finite raw wrench (6) and 3 of scratch.
_M_T, _M_T_ACC, _M_T_PREV_ACC, _M_STEADY, _M_HAS_RAW, _M_SCALARS = range(6)
# The limits (one float64 array): the scalars, then q_lo (n), q_hi (n), dq_max (n).
(_L_STEP_TOL, _L_F_RANGE, _L_M_RANGE, _L_F_RATE, _L_REACQUIRE, _L_CONTACT,
 _L_SCALARS) = range(7)


@njit(cache=True)
def _norm3(v, a, b, c) -> float:
    """``np.linalg.norm([a, b, c])`` bit for bit (its ``sqrt(x.dot(x))``, BLAS dot included);
    ``v`` (3,) is scratch."""
    v[0], v[1], v[2] = a, b, c
    return math.sqrt(np.dot(v, v))


@njit(cache=True)
def check_kernel(mem, lim, t, q, F, dq, has_dq):
    """The guard's per-sample check, compiled: ``(code, i)`` with ``code`` 0 (accepted; ``mem``
    then holds the sample) or the fault's code and ``i`` the joint it names (-1 for none).

    ``mem`` and ``lim`` are :class:`MeasurementGuard`'s memory and limits (their layouts
    ``_M_*``, ``_L_*``); ``q`` (n,) [rad], ``F`` (6,) [N, N*m], ``dq`` (n,) [rad/s] (read only
    with ``has_dq``). The same tests in the same order as the documented rules; the sentence
    naming the bad value is built in Python, only for a rejected sample."""
    n = q.shape[0]
    S = _M_SCALARS
    q_acc = mem[S:S + n]
    F_acc = mem[S + n:S + n + 6]
    F_raw = mem[S + n + 6:S + n + 12]
    v = mem[S + n + 12:S + n + 15]
    L = _L_SCALARS
    q_lo, q_hi, dq_max = lim[L:L + n], lim[L + n:L + 2 * n], lim[L + 2 * n:L + 3 * n]
    finite = math.isfinite(t)
    for i in range(n):
        finite = finite and math.isfinite(q[i]) and (not has_dq or math.isfinite(dq[i]))
    for i in range(6):
        finite = finite and math.isfinite(F[i])
    if not finite:
        return _NONFINITE, -1
    t_prev = mem[_M_T]
    mem[_M_T] = t
    if not math.isnan(t_prev) and t <= t_prev:
        return _STALE, -1
    for i in range(n):
        if q[i] < q_lo[i] or q[i] > q_hi[i]:
            return _Q_RANGE, i
    if has_dq:
        for i in range(n):
            if abs(dq[i]) > dq_max[i]:
                return _DQ_FAST, i
    t_acc = mem[_M_T_ACC]
    accepted_before = not math.isnan(t_acc)
    if accepted_before:
        elapsed = t - t_acc
        for i in range(n):
            if abs(q[i] - q_acc[i]) > dq_max[i] * elapsed + lim[_L_STEP_TOL]:
                return _Q_JUMP, i
    # since when the raw wrench has changed by no more than the rate limit per sample
    if mem[_M_HAS_RAW] == 0.0 or math.isnan(t_prev):
        mem[_M_STEADY] = t
    else:
        rate = _norm3(v, F[0] - F_raw[0], F[1] - F_raw[1], F[2] - F_raw[2]) / (t - t_prev)
        if rate > lim[_L_F_RATE]:
            mem[_M_STEADY] = t
    F_raw[:] = F
    mem[_M_HAS_RAW] = 1.0
    if (_norm3(v, F[0], F[1], F[2]) > lim[_L_F_RANGE]
            or _norm3(v, F[3], F[4], F[5]) > lim[_L_M_RANGE]):
        return _F_RANGE, -1
    if accepted_before:
        if _norm3(v, F_acc[0], F_acc[1], F_acc[2]) > lim[_L_CONTACT]:
            zero = True
            for i in range(6):
                zero = zero and F[i] == 0.0
            if zero:
                return _DROPOUT, -1
        elapsed = t - t_acc
        step = _norm3(v, F[0] - F_acc[0], F[1] - F_acc[1], F[2] - F_acc[2])
        steady = (not math.isnan(mem[_M_STEADY])
                  and t - mem[_M_STEADY] >= lim[_L_REACQUIRE] - 1e-9)
        if step > lim[_L_F_RATE] * elapsed and not steady:
            return _F_JUMP, -1
    mem[_M_T_PREV_ACC] = t_acc
    q_acc[:] = q
    F_acc[:] = F
    mem[_M_T_ACC] = t
    return _OK_CODE, -1


def _none_if_nan(v: float) -> float | None:
    return None if math.isnan(v) else float(v)


class MeasurementGuard:
    """Checks each measurement against the physics and the last accepted one.

    The checks run compiled (:func:`check_kernel`, no allocation); a rejected sample's
    :class:`Verdict` names the bad value as before.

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
        lim = self.limits
        tol = lim.q_tolerance_rad
        self._q_lo = np.asarray(q_min, dtype=float) - tol
        self._q_hi = np.asarray(q_max, dtype=float) + tol
        self._dq_max = np.asarray(dq_max, dtype=float) * lim.joint_speed_factor
        n = self.n = self._q_lo.shape[0]
        self._lim = np.concatenate([[lim.q_step_tolerance_rad, lim.wrench_range_N,
                                     lim.moment_range_Nm, lim.wrench_rate_N_per_s,
                                     lim.reacquire_s, lim.contact_force_N],
                                    self._q_lo, self._q_hi, self._dq_max])
        self._mem = np.empty(_M_SCALARS + n + 15)
        S = _M_SCALARS
        self._q_acc = self._mem[S:S + n]
        self._F_acc = self._mem[S + n:S + n + 6]
        self._no_dq = np.zeros(n)
        self.reset()

    def reset(self) -> None:
        """Forget the history: the next finite sample inside the limits is accepted."""
        self._mem[:] = np.nan
        self._mem[_M_HAS_RAW] = 0.0

    @property
    def t(self) -> float | None:
        """The last sample's time [s] (accepted or not; None before any finite one)."""
        return _none_if_nan(self._mem[_M_T])

    @property
    def t_accepted(self) -> float | None:
        """The last accepted sample's time [s] (None before any)."""
        return _none_if_nan(self._mem[_M_T_ACC])

    @property
    def t_prev_accepted(self) -> float | None:
        """The time of the accepted sample before the last one [s] (for rates; None before)."""
        return _none_if_nan(self._mem[_M_T_PREV_ACC])

    @property
    def q(self) -> np.ndarray | None:
        """The last accepted joint positions (n,) [rad] (a copy; None before any)."""
        return None if math.isnan(self._mem[_M_T_ACC]) else self._q_acc.copy()

    @property
    def F(self) -> np.ndarray | None:
        """The last accepted wrench (6,) [N, N*m] (a copy; None before any)."""
        return None if math.isnan(self._mem[_M_T_ACC]) else self._F_acc.copy()

    def check(self, t: float, q: np.ndarray, F: np.ndarray, dq: np.ndarray | None) -> Verdict:
        """Judge one sample: time [s], q (n,) [rad], F_ext (6,) [N, N*m], dq (n,) [rad/s] or
        None (shapes already checked by the caller)."""
        t = float(t)
        q, F = np.asarray(q, dtype=float), np.asarray(F, dtype=float)
        dq = None if dq is None else np.asarray(dq, dtype=float)
        # the memory before the check, for the sentence of a rejected sample
        t_prev, t_acc = self._mem[_M_T], self._mem[_M_T_ACC]
        has_dq = dq is not None
        code, i = check_kernel(self._mem, self._lim, t, q, F, dq if has_dq else self._no_dq,
                               has_dq)
        if code == _OK_CODE:
            return _OK
        return Verdict(False, _FAULT_OF[code], self._reason(code, i, t, t_prev, t_acc, q, F,
                                                            dq))

    def _reason(self, code: int, i: int, t: float, t_prev: float, t_acc: float,
                q: np.ndarray, F: np.ndarray, dq: np.ndarray | None) -> str:
        """The sentence naming the bad value of a sample the compiled check rejected with
        ``code`` (joint ``i``); ``t_prev``, ``t_acc``: the memory's times before the check
        (the accepted q and F are unchanged by a rejection)."""
        lim = self.limits
        if code == _NONFINITE:
            return "non-finite measurement (NaN or inf in t, q, dq or F_ext)"
        if code == _STALE:
            return f"stale measurement: t = {t:.6f} s does not advance past {t_prev:.6f} s"
        if code == _Q_RANGE:
            return (f"q[{i}] = {q[i]:.4f} rad outside the joint range "
                    f"[{self._q_lo[i]:.4f}, {self._q_hi[i]:.4f}] rad")
        if code == _DQ_FAST:
            return (f"dq[{i}] = {dq[i]:.3f} rad/s beyond what the joint can do "
                    f"(+-{self._dq_max[i]:.3f} rad/s)")
        elapsed = t - t_acc
        if code == _Q_JUMP:
            allowed = self._dq_max[i] * elapsed + lim.q_step_tolerance_rad
            return (f"q[{i}] moved {q[i] - self._q_acc[i]:+.4f} rad in {elapsed * 1e3:.1f} "
                    f"ms, more than the joint can ({allowed:.4f} rad)")
        if code == _F_RANGE:
            f_norm = float(np.linalg.norm(F[:3]))
            m_norm = float(np.linalg.norm(F[3:]))
            return (f"|F_ext| = {f_norm:.1f} N, {m_norm:.1f} N*m beyond the sensor range "
                    f"({lim.wrench_range_N:g} N, {lim.moment_range_Nm:g} N*m)")
        if code == _DROPOUT:
            return "F_ext reads exactly 0 on all axes while in contact (dropout)"
        step = float(np.linalg.norm(F[:3] - self._F_acc[:3]))
        return (f"F_ext jumped by {step:.2f} N in {elapsed * 1e3:.1f} ms "
                f"(> {lim.wrench_rate_N_per_s:g} N/s): held back until it "
                f"holds for {lim.reacquire_s * 1e3:.0f} ms")
