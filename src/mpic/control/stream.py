"""The 1 kHz joint command stream between the MPC (every 10 ms) and the robot's servo loop.

The MPC returns, every period ``T`` (10 ms), a target ``(q_d, dq_d)`` for ``t + T``. A robot
like the Panda takes one joint position command per millisecond and checks its finite
differences -- libfranka computes ``dq = Δq/dt``, ``ddq = Δdq/dt``, ``dddq = Δddq/dt`` from
consecutive commands, ``dt`` = 1 ms -- against its velocity, acceleration and jerk limits
(``include/franka/rate_limiting.h``); a linear ramp between 10 ms targets steps the velocity at
every boundary and trips them. :class:`CommandStream` turns the targets into a jerk-limited
1 kHz stream with Ruckig (Berscheid & Kröger, RSS 2021) in its online sense: at every new
target the trajectory is recalculated from the stream's current position, velocity and
acceleration, with ``minimum_duration = T`` so that a feasible target is reached exactly at
``t + T`` (what the MPC predicted the robot would hold then), and sampled once per servo tick.
(``Ruckig.calculate`` + ``Trajectory.at_time`` rather than ``Ruckig.update``, which does the
same two steps in one call: that way every candidate trajectory is checked whole before its
first sample goes out.)

Guarantee. Every sample's libfranka-style finite differences (from rest at the ``reset``
position) lie inside ``margin`` times the chain's ``dq_max``, ``ddq_max``, ``dddq_max``, for any
sequence of finite targets: the stream is one C² curve whose jerk is bounded by the scaled
limit, and the finite differences of its samples are weighted means (B-spline kernels) of its
velocity, acceleration and jerk (``margin`` < 1 keeps rounding from tripping an exact check).
Every sample lies inside ``[q_min, q_max]``: a motion is accepted only if it stays inside and
ends where every joint can still stop inside (see below), so the motion under way is always a
safe way on.

How a target is handled (:meth:`CommandStream.set_target`):

1. validated (shape, finite: ``ValueError`` naming the value); ``q_d`` is clipped into the joint
   limits and ``dq_d`` to the velocity limit and to a speed from which the joint can still stop
   before the limit it moves towards (:func:`stoppable_speed`) -- each reported (:attr:`events`,
   :attr:`reason`);
2. the trajectory to ``(q_d, dq_d, ddq = 0)`` is computed and checked *before* any sample of it
   goes out: Ruckig's result, and its position range (:func:`position_range`) inside the joint
   limits. If that fails (Ruckig error, or the motion would leave the limits): the same
   position at rest; else a jerk-limited stop (each joint braking as hard as its limits
   allow); else, if even that would leave the limits, the target is rejected and the motion
   under way continues -- each reported, never a jump;
3. :attr:`limited` is True when the limits stretch the motion beyond the period (the target
   is reached later; the MPC reports that as a rate limit) or a fallback was used.

A stream that is not fed a new target reaches the last one and, if it arrives there with
non-zero velocity, brakes to rest within the limits (never holds a position at speed).

Units: rad, rad/s, rad/s², rad/s³, s.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import ruckig
from numba import njit

from mpic._checks import finite_array, integer, number
from mpic.control.events import SafetyEvent
from mpic.robot.chain import SerialChain

log = logging.getLogger("mpic.control.stream")

__all__ = ["CommandStream", "position_range", "stopping_distance", "stoppable_speed"]

#: Targets are kept this far inside the joint limits [rad], so the trajectory to a target on
#: the limit does not leave it by rounding.
POSITION_EPS = 1e-9
#: Tolerance of "the trajectory ends within the period" [s].
_TIME_EPS = 1e-9
#: A segment ending below these speeds [rad/s] and accelerations [rad/s²] ends at rest (Ruckig's
#: final states carry ~1e-16 residues; holding from there is a step of < 1e-6 rad/s² in ddq).
_REST_V = 1e-9
_REST_A = 1e-6
#: Iterations of the intercept of a moving target the period is too short for.
_INTERCEPT_ITER = 8


def stopping_distance(v, a_max, j_max):
    """Distance [rad] a joint at speed ``|v|`` [rad/s] with zero acceleration needs to stop with
    acceleration limit ``a_max`` [rad/s²] and jerk limit ``j_max`` [rad/s³] (elementwise).

    ``|v| <= a²/j``: two jerk phases, ``d = |v| sqrt(|v|/j)``; else a trapezoidal deceleration,
    ``d = v²/(2a) + |v| a/(2j)``."""
    v = np.abs(np.asarray(v, dtype=float))
    a, j = np.asarray(a_max, dtype=float), np.asarray(j_max, dtype=float)
    short = v <= a * a / j
    return np.where(short, v * np.sqrt(v / j), v * v / (2 * a) + v * a / (2 * j))


def stoppable_speed(d, a_max, j_max):
    """The largest speed [rad/s] from which a joint at zero acceleration stops within distance
    ``d`` >= 0 [rad] (the inverse of :func:`stopping_distance`, elementwise)."""
    d = np.maximum(np.asarray(d, dtype=float), 0.0)
    a, j = np.asarray(a_max, dtype=float), np.asarray(j_max, dtype=float)
    v_short = np.cbrt(d * d * j)
    v_long = 0.5 * (-a * a / j + np.sqrt((a * a / j) ** 2 + 8.0 * a * d))
    return np.where(v_short <= a * a / j, v_short, v_long)


class CommandStream:
    """Jerk-limited 1 kHz joint command stream towards the MPC's targets.

    Parameters
    ----------
    chain : SerialChain
        Joint position limits and rate limits (``chain.rate_limits()``: ``dq_max`` [rad/s],
        ``ddq_max`` [rad/s²], ``dddq_max`` [rad/s³]; a missing one raises ``ValueError``).
    servo_dt : float
        Sample period of the stream [s] (the robot's 1 ms).
    period : float
        The MPC period [s], a multiple of ``servo_dt``: a feasible target is reached exactly
        this long after :meth:`set_target`.
    margin : float
        Scale in (0, 1] applied to the velocity, acceleration and jerk limits (default 0.95).

    Attributes
    ----------
    max_velocity, max_acceleration, max_jerk : (n,) arrays
        The limits the stream keeps (the chain's times ``margin``).
    limited : bool
        The last target was not reached within the period (the limits stretched the motion or a
        fallback stopped it).
    events : SafetyEvent
        What acted on the last target: ``RATE_LIMIT`` (stretched, velocity clipped, fallback
        stop), ``JOINT_LIMIT`` (position clipped, speed reduced to stop before a limit).
    reason : str or None
        The same in words (None when the target was taken as given and reached in time).
    duration : float
        Duration of the motion to the last target [s] (``period`` unless ``limited``).
    """

    def __init__(self, chain: SerialChain, servo_dt: float = 1e-3, period: float = 0.01,
                 margin: float = 0.95):
        if not isinstance(chain, SerialChain):
            raise ValueError(f"chain: expected a SerialChain, got {type(chain).__name__}")
        servo_dt, period = (number(name, v, lo=0.0, lo_open=True, unit="s", real_only=True)
                            for name, v in (("servo_dt", servo_dt), ("period", period)))
        ratio = period / servo_dt
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:  # inline: a relation
            raise ValueError(f"period: expected an integer multiple of servo_dt = {servo_dt} s, "
                             f"got {period} s")
        margin = number("margin", margin, lo=0.0, lo_open=True, hi=1.0, real_only=True,
                        why="of the joint rate limits")
        dq_max, ddq_max, dddq_max = chain.rate_limits()
        self.chain = chain
        self.n = n = chain.n
        self.servo_dt = float(servo_dt)
        self.period_s = float(period)
        self.samples_per_period = int(round(ratio))
        self.margin = float(margin)
        self.max_velocity = dq_max * margin
        self.max_acceleration = ddq_max * margin
        self.max_jerk = dddq_max * margin
        for a in (self.max_velocity, self.max_acceleration, self.max_jerk):
            a.setflags(write=False)
        self._lo = chain.q_min + POSITION_EPS
        self._hi = chain.q_max - POSITION_EPS
        self._otg = ruckig.Ruckig(n, self.servo_dt)
        self._inp = inp = ruckig.InputParameter(n)
        inp.max_velocity = self.max_velocity.tolist()
        inp.max_acceleration = self.max_acceleration.tolist()
        inp.max_jerk = self.max_jerk.tolist()
        self._p = np.zeros(n)
        self._v = np.zeros(n)
        self._a = np.zeros(n)
        self._initialised = False

    # ------------------------------------------------------------------------------ state
    @property
    def position(self) -> np.ndarray:
        """The last sample (the command the robot holds) (n,) [rad] (a copy)."""
        return self._p.copy()

    @property
    def velocity(self) -> np.ndarray:
        """The stream's velocity at the last sample (n,) [rad/s] (a copy)."""
        return self._v.copy()

    @property
    def acceleration(self) -> np.ndarray:
        """The stream's acceleration at the last sample (n,) [rad/s²] (a copy)."""
        return self._a.copy()

    def reset(self, q) -> None:
        """Start at rest at ``q`` (n,) [rad] (inside the joint limits)."""
        q = self.chain.check_q(q, "q")
        self._p[:] = q
        self._v[:] = 0.0
        self._a[:] = 0.0
        # the motion under way: (Ruckig trajectory, sample index k0, offset [s]) -- its time at
        # sample k is (k - k0) servo_dt - offset -- or None at rest
        self._segment = None
        self._k = 0  # samples since reset
        self.limited = False
        self.events = SafetyEvent(0)
        self.reason = None
        self.duration = 0.0
        self._intercepting = False
        self._initialised = True

    # ------------------------------------------------------------------------------ targets
    def set_target(self, q_d, dq_d=None) -> None:
        """Head for ``q_d`` (n,) [rad] with velocity ``dq_d`` (n,) [rad/s] (default 0) and zero
        acceleration, to arrive one ``period`` from now (later if the limits require it).

        Raises
        ------
        ValueError
            ``q_d`` or ``dq_d`` of the wrong shape or not finite (nothing changes then).
        RuntimeError
            Before :meth:`reset`.
        """
        if not self._initialised:
            raise RuntimeError("CommandStream.set_target: call reset(q) first")
        n = self.n
        q_t = _vector("q_d", q_d, n)
        v_t = np.zeros(n) if dq_d is None else _vector("dq_d", dq_d, n)
        self._intercepting = False
        q_t, v_t, reasons, events = self._admissible(q_t, v_t)
        traj, why = self._plan(q_t, v_t, self.period_s)
        if traj is not None and traj.duration > self.period_s + _TIME_EPS and np.any(v_t):
            traj = self._intercept(q_t, v_t, traj)
        fallback = traj is None
        if fallback:
            events |= SafetyEvent.RATE_LIMIT
            traj, why2 = self._plan(q_t, np.zeros(n), self.period_s)
            if traj is not None:
                reasons.append(f"fallback: target velocity dropped ({why})")
            else:
                traj, why3 = self._plan_stop(self._p, self._v, self._a)
                if why3 is None:
                    reasons.append(f"fallback: stop ({why}; at rest: {why2})")
                elif self._segment is not None:
                    # the motion under way was checked inside the limits when it was planned
                    # and ends where the joints can stop: keep it
                    traj = None
                    reasons.append(f"fallback: target rejected, the previous motion continues "
                                   f"({why}; at rest: {why2}; {why3})")
                else:
                    reasons.append(f"fallback: stop ({why}; at rest: {why2}; {why3})")
                    log.warning("command stream: %s", why3)
        if traj is not None:
            self._segment = (traj, self._k, 0.0)
            self.duration = float(traj.duration)
        else:
            seg, k0, off = self._segment
            self.duration = max(0.0, (k0 - self._k) * self.servo_dt + off + seg.duration)
        stretched = self.duration > self.period_s + _TIME_EPS
        if stretched and not fallback:
            events |= SafetyEvent.RATE_LIMIT
            what = "joins the target's motion" if self._intercepting else "reached"
            reasons.append(f"{what} after {self.duration * 1e3:.2f} ms > "
                           f"{self.period_s * 1e3:.2f} ms (rate limits)")
        self.limited = bool(fallback or stretched)
        self.events = events
        self.reason = "; ".join(reasons) or None
        if self.reason is not None:
            log.debug("command stream: %s", self.reason)

    def _inside(self, traj) -> str | None:
        """None if ``traj`` stays inside the joint limits, else which joints leave them."""
        lo, hi = position_range(traj)
        bad = np.flatnonzero((lo < self.chain.q_min) | (hi > self.chain.q_max))
        return f"would leave the joint limits on joints {bad.tolist()}" if bad.size else None

    def _admissible(self, q_t, v_t):
        """The target made reachable: ``q_t`` clipped into the joint limits, ``v_t`` to the
        velocity limit and to a speed from which the joint can still stop before the limit it
        moves towards. Returns (q_t, v_t, reasons, events)."""
        reasons = []
        events = SafetyEvent(0)
        out = (q_t < self._lo) | (q_t > self._hi)
        if out.any():
            q_t = np.clip(q_t, self._lo, self._hi)
            reasons.append(f"q_d outside the joint limits on joints {_idx(out)}: clipped")
            events |= SafetyEvent.JOINT_LIMIT
        fast = np.abs(v_t) > self.max_velocity
        if fast.any():
            v_t = np.clip(v_t, -self.max_velocity, self.max_velocity)
            reasons.append(f"dq_d beyond the velocity limit on joints {_idx(fast)}: clipped")
            events |= SafetyEvent.RATE_LIMIT
        room = np.where(v_t > 0, self._hi - q_t, q_t - self._lo)
        v_ok = stoppable_speed(room, self.max_acceleration, self.max_jerk)
        brake = np.abs(v_t) > v_ok
        if brake.any():
            v_t = np.clip(v_t, -v_ok, v_ok)
            reasons.append(f"dq_d reduced to stop before the joint limit on joints {_idx(brake)}")
            events |= SafetyEvent.JOINT_LIMIT
        return q_t, v_t, reasons, events

    def _intercept(self, q_t, v_t, traj):
        """A moving target (``v_t`` != 0) the limits cannot reach within the period: join its
        motion instead, continued at constant velocity -- the state ``(q_t + v_t s, v_t)`` at
        time ``period + s`` for the earliest ``s`` the limits allow (fixed-point iteration
        ``s <- duration(s) - period``). Arriving at ``q_t`` late with ``v_t`` would put the
        stream behind the motion it was asked for (and, from rest, first move backwards to
        gain the run-up); returns the best admissible plan, ``traj`` if none is better."""
        T = self.period_s
        s = traj.duration - T
        best = traj
        self._intercepting = False
        for _ in range(_INTERCEPT_ITER):
            q_i, v_i, _, _ = self._admissible(q_t + v_t * s, v_t)
            cand, _why = self._plan(q_i, v_i, T + s)
            if cand is None:
                break
            best = cand
            self._intercepting = True
            if cand.duration <= T + s + _TIME_EPS:
                break
            s = cand.duration - T
        return best

    def _plan(self, q_t, v_t, duration):
        """Ruckig from the current state to (q_t, v_t, 0) in at least ``duration`` [s]:
        (trajectory, None), or (None, why) if Ruckig fails or the motion leaves the joint
        limits."""
        inp = self._inp
        inp.control_interface = ruckig.ControlInterface.Position
        inp.synchronization = ruckig.Synchronization.Time
        inp.current_position = self._p.tolist()
        inp.current_velocity = self._v.tolist()
        inp.current_acceleration = self._a.tolist()
        inp.target_position = q_t.tolist()
        inp.target_velocity = v_t.tolist()
        inp.target_acceleration = [0.0] * self.n
        inp.minimum_duration = duration
        traj = ruckig.Trajectory(self.n)
        try:
            res = self._otg.calculate(inp, traj)
        except ruckig.RuckigError as e:  # raised for invalid input
            return None, f"Ruckig: {str(e).strip().splitlines()[0]}"
        if res not in (ruckig.Result.Working, ruckig.Result.Finished):
            return None, f"Ruckig {res.name}"
        why = self._inside(traj)
        return (None, why) if why else (traj, None)

    def _plan_stop(self, p, v, a):
        """Every joint brakes to rest as hard as its limits allow, independently (the shortest
        stop): (trajectory, None or a warning that it leaves the joint limits)."""
        inp = self._inp
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.synchronization = ruckig.Synchronization.No
        inp.current_position = p.tolist()
        inp.current_velocity = v.tolist()
        inp.current_acceleration = a.tolist()
        inp.target_velocity = [0.0] * self.n
        inp.target_acceleration = [0.0] * self.n
        inp.minimum_duration = None
        traj = ruckig.Trajectory(self.n)
        try:
            res = self._otg.calculate(inp, traj)
        except ruckig.RuckigError as e:
            res = e
        if res not in (ruckig.Result.Working, ruckig.Result.Finished):
            # a velocity-interface stop exists from every state; should Ruckig still fail,
            # refuse loudly rather than emit a jump
            raise RuntimeError(f"CommandStream: Ruckig failed to plan a stop ({res}) from "
                               f"p={p!r}, v={v!r}, a={a!r}")
        why = self._inside(traj)
        return traj, (f"the stop {why}" if why else None)

    # ------------------------------------------------------------------------------ samples
    def next(self) -> np.ndarray:
        """Advance one ``servo_dt`` and return the new sample (n,) [rad] (a copy)."""
        if not self._initialised:
            raise RuntimeError("CommandStream.next: call reset(q) first")
        self._k += 1
        while self._segment is not None:
            traj, k0, off = self._segment
            t = (self._k - k0) * self.servo_dt - off  # time on the segment [s]
            if t <= traj.duration + 1e-12:
                p, v, a = traj.at_time(t)
                self._p[:] = p
                self._v[:] = v
                self._a[:] = a
                return self._p.copy()
            # the segment ended before this sample: continue from its final state
            p, v, a = (np.asarray(x, dtype=float) for x in traj.at_time(traj.duration))
            if np.max(np.abs(v)) < _REST_V and np.max(np.abs(a)) < _REST_A:
                self._segment = None
                self._p[:] = p
                break
            stop, why = self._plan_stop(p, v, a)
            if why:
                log.warning("command stream: %s", why)
            self._segment = (stop, k0, off + traj.duration)
        self._v[:] = 0.0
        self._a[:] = 0.0
        return self._p.copy()

    def period(self, N: int | None = None) -> np.ndarray:
        """The next ``N`` samples (N, n) [rad] (default: one MPC period,
        ``samples_per_period``), the command for each servo tick; ``N = 0`` gives (0, n)."""
        N = self.samples_per_period if N is None else integer("N", N, lo=0)
        out = np.empty((N, self.n))
        for k in range(N):
            out[k] = self.next()
        return out


def position_range(traj) -> tuple[np.ndarray, np.ndarray]:
    """The smallest and largest position (n,), (n,) [rad] of a Ruckig trajectory over its whole
    duration, each joint's brake pre-phase included, from its piecewise-cubic profiles.

    Not Ruckig's ``Trajectory.position_extrema``: up to at least 0.19 that skips the interior
    extremum of a constant-acceleration phase (``j = 0``, velocity crossing zero), which is
    exactly how a time-optimal profile brakes and turns back; a turn-around near a joint
    limit would then go unseen."""
    profiles = list(traj.profiles[0])  # one section (no intermediate waypoints)
    P = np.array([pr.p[:7] for pr in profiles])  # (n, 7) phase start positions [rad]
    V = np.array([pr.v[:7] for pr in profiles])
    A = np.array([pr.a[:7] for pr in profiles])
    J = np.array([pr.j for pr in profiles])  # (n, 7) [rad/s^3]
    T = np.array([pr.t for pr in profiles])  # (n, 7) phase durations [s]
    # the end position: the last integrated point (``Profile.pf`` is the *target* position,
    # 0 for the velocity interface)
    pf = np.array([pr.p[7] for pr in profiles])
    brakes = [pr.brake for pr in profiles]
    if any(b.duration > 0 for b in brakes):
        # up to two brake phases before the profile (joints without one: zero length)
        rows = [(b.p[:2], b.v[:2], b.a[:2], b.j[:2], b.t[:2]) if b.duration > 0 else
                ([0.0] * 2,) * 5 for b in brakes]
        P, V, A, J, T = (np.hstack([X, np.array([r[f] for r in rows])])
                         for f, X in enumerate((P, V, A, J, T)))
    lo = np.empty(P.shape[0])
    hi = np.empty(P.shape[0])
    _range_kernel(P, V, A, J, T, pf, lo, hi)
    return lo, hi


@njit(cache=True)
def _range_kernel(P, V, A, J, T, pf, lo, hi):
    """lo, hi (n,) out: extremes of p + v s + a s^2/2 + j s^3/6 over 0 <= s <= t per phase
    (rows: joints, columns: phases of duration t > 0) and the end positions pf."""
    for i in range(P.shape[0]):
        mn = pf[i]
        mx = pf[i]
        for k in range(P.shape[1]):
            t = T[i, k]
            if not t > 0:
                continue
            p, v, a, j = P[i, k], V[i, k], A[i, k], J[i, k]
            mn = min(mn, p)
            mx = max(mx, p)
            # interior turning points: v + a s + j s^2 / 2 = 0
            if j != 0.0:
                d = a * a - 2.0 * j * v
                if d < 0.0:
                    continue
                r = math.sqrt(d)
                s1 = (-a - r) / j
                s2 = (-a + r) / j
            elif a != 0.0:
                s1 = -v / a
                s2 = -1.0
            else:
                continue
            for s in (s1, s2):
                if 0.0 < s < t:
                    pe = p + s * (v + s * (0.5 * a + s * j / 6.0))
                    mn = min(mn, pe)
                    mx = max(mx, pe)
        lo[i] = mn
        hi[i] = mx


def _vector(name: str, value, n: int) -> np.ndarray:
    """``value`` as a finite float (n,) array (a copy), or ValueError naming ``name``."""
    return finite_array(name, value, (n,)).copy()


def _idx(mask: np.ndarray) -> list[int]:
    return np.flatnonzero(mask).tolist()
