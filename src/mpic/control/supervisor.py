"""Contact supervision: where the surface is, and whether the tool feels it.

The supervisor watches the accepted measurements along the contact normal n (outward, world
frame) and keeps

* whether the tool is in *measured* contact (pressing force ``-F·n >= contact_force_N``);
* the last contact pose: the tool's depth ``d = (c - p)·n`` along the inward normal at the
  last sample in measured contact (before any contact: the modelled surface, d = 0, for the
  geometric model; unknown for the threshold model until the first contact).

**Contact lost** (:meth:`ContactSupervisor.lost`): out of measured contact, the tool is more
than ``contact_travel_m`` beyond the last contact pose (or the modelled surface), or -- after a
contact -- it advances into where the surface was (beyond a quarter of that distance, faster
than ``loss_speed_m_s``). The controller then stops the tool where it is and holds it there,
reporting ``CONTACT_LOST`` every step, until contact returns or the user resets. A bounce off
the surface (the tool moving outward) is not a loss.

**Guarded approach** (``uncertainty_m`` > 0: the real surface may lie up to that far from the
modelled one, either side). Before the first measured contact, :meth:`ContactSupervisor.guard`
caps how deep the next command's tool point may go: within the uncertainty of the modelled
surface it advances at most ``guard_speed`` per second (an early surface is met at a bounded
speed), and beyond the modelled surface plus ``contact_travel_m`` at most ``search_speed`` per
second, up to ``uncertainty_m + contact_travel_m`` beyond it: a search for a late surface
instead of the contact-lost stop (beyond that: lost). The tool never goes on without knowing
where the surface is: it knows it is not within the depth it has reached without force, and it
moves on only at the searching speed. After the first touch (the surface found) contact
supervision is the unguarded one: a lost contact is a stop, never a search.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mpic._checks import number
from mpic.control.workspace import HalfSpaces

__all__ = ["ContactSupervisor", "braking_depth", "noise_std"]

# The supervisor's state: its flags (one bool array): in measured contact, touched since the
# reset, out of contact at an accepted sample since the reset, the touch confirmed as the
# surface (see observe_kernel); its values (one float64 array; NaN = none): the last contact
# pose's depth, the previous sample's depth, the first contact's depth, the depth at the last
# accepted sample [m], the stiffest secant pressing / penetration of the last contact [N/m]
# (the force-depth limit's stiffness out of contact), the touch's depth [m] and pressing
# force there [N].
_F_CONTACT, _F_TOUCHED, _F_FREE, _F_FOUND, _N_FLAGS = range(5)
(_S_D_REF, _S_D_PREV, _S_D_FIRST, _S_DEPTH_LAST, _S_K_CONTACT, _S_D_TOUCH, _S_P_TOUCH,
 _N_STATE) = range(8)
# Its constants (one float64 array): contact force [N], travel [m], loss speed [m/s],
# uncertainty [m], has a normal, has a point (0/1), the normal (3), the point (3), scratch (3).
_C_FORCE, _C_TRAVEL, _C_LOSS, _C_UNC, _C_HAS_N, _C_HAS_P, _C_N, _C_P, _C_TMP = (
    0, 1, 2, 3, 4, 5, 6, 9, 12)
_N_CONST = 15
# Why contact counts as lost (lost_kernel's codes)
_KEPT, _SEARCHED, _BEYOND, _ADVANCING = range(4)


@njit(cache=True)
def depth_kernel(c, p) -> float:
    """``(point - p)·n`` (or ``-p·n`` without a point) [m], NumPy's dot bit for bit, with the
    supervisor's constants ``c`` (its normal and point) and a tool point ``p`` (3,) [m]."""
    n = c[_C_N:_C_N + 3]
    if c[_C_HAS_P] == 0.0:
        return -np.dot(p, n)
    d = c[_C_TMP:_C_TMP + 3]
    for i in range(3):
        d[i] = c[_C_P + i] - p[i]
    return np.dot(d, n)


@njit(cache=True)
def surface_found_kernel(f, s, c) -> float:
    """The depth [m] of a confirmed touch that showed the modelled surface elsewhere
    (:attr:`ContactSupervisor.surface_found_m`; NaN: none) from the flags ``f``, state ``s``
    and constants ``c``: with a guarded approach (a declared uncertainty), more than the
    travel from the modelled surface, before or beyond it. The one rule for the plane move and
    the depth limit's d0. Without a declared uncertainty the model is trusted: a reading that
    looks like an early touch may be the sensor's noise (force-foam with a 0.3 N noise std, at
    the contact threshold, "found" a surface 7.3 mm in the air and then pressed 5.12 N against
    the 5 N limit when such a touch moved the plane)."""
    d = s[_S_D_TOUCH]
    if (c[_C_HAS_P] == 0.0 or c[_C_UNC] <= 0.0 or not f[_F_FOUND]
            or abs(d) <= c[_C_TRAVEL]):
        return math.nan
    return d


def _surface_found(f, s, c) -> float | None:
    """:func:`surface_found_kernel`, None for NaN."""
    d = surface_found_kernel(f, s, c)
    return None if math.isnan(d) else float(d)


@njit(cache=True)
def observe_kernel(f, s, c, p, pressing) -> None:
    """:meth:`ContactSupervisor.observe` on the flags ``f``, state ``s`` and constants ``c``."""
    was = f[_F_CONTACT]
    f[_F_CONTACT] = pressing >= c[_C_FORCE]
    if f[_F_CONTACT] and not was:  # a new contact: the last one's stiffness forgotten
        s[_S_K_CONTACT] = math.nan
    if c[_C_HAS_N] != 0.0:
        s[_S_DEPTH_LAST] = depth_kernel(c, p)
        if not f[_F_CONTACT]:
            f[_F_FREE] = True
            if not f[_F_FOUND]:
                s[_S_D_TOUCH] = math.nan  # a touch's rise comes within one contact
        else:
            d = depth_kernel(c, p)
            s[_S_D_REF] = d
            f[_F_TOUCHED] = True
            if math.isnan(s[_S_D_FIRST]):
                s[_S_D_FIRST] = d
            # The touch is the surface once the force grows as the tool goes on: a contact
            # after free motion is a candidate, confirmed when pressing has risen by
            # contact_force_N over its lowest reading since (an impact's first sample is its
            # peak, the force falls first), within the travel and the one contact; deeper by
            # the travel without that rise it was an offset of the force reading, not a
            # surface (the candidate moves on). A reading in "contact" from the reset on (an
            # offset) is never a touch.
            if f[_F_FREE] and not f[_F_FOUND]:
                if math.isnan(s[_S_D_TOUCH]) or d > s[_S_D_TOUCH] + c[_C_TRAVEL]:
                    s[_S_D_TOUCH] = d
                    s[_S_P_TOUCH] = pressing
                elif pressing >= s[_S_P_TOUCH] + c[_C_FORCE]:
                    f[_F_FOUND] = True
                elif pressing < s[_S_P_TOUCH]:
                    s[_S_P_TOUCH] = pressing


@njit(cache=True)
def lost_kernel(f, s, c, p, dt):
    """:meth:`ContactSupervisor.lost` as ``(code, beyond_m, speed_m_s)`` (code ``_KEPT``: not
    lost; the others name the rule that fired, Python builds the sentence)."""
    has_n = c[_C_HAS_N] != 0.0
    d = depth_kernel(c, p) if has_n else math.nan
    d_prev = s[_S_D_PREV]
    s[_S_D_PREV] = d
    d_ref = s[_S_D_REF]
    if f[_F_CONTACT] or not has_n or math.isnan(d_ref):
        return _KEPT, 0.0, 0.0
    beyond = d - d_ref
    travel, unc = c[_C_TRAVEL], c[_C_UNC]
    touched = f[_F_TOUCHED]
    if not touched and unc > travel:
        if beyond > unc + travel:
            return _SEARCHED, beyond, 0.0
        return _KEPT, 0.0, 0.0
    if beyond > travel:
        return _BEYOND, beyond, 0.0
    if touched and not math.isnan(d_prev) and dt > 0 and beyond > 0.25 * travel:
        speed = (d - d_prev) / dt
        if speed > c[_C_LOSS]:
            return _ADVANCING, beyond, speed
    return _KEPT, 0.0, 0.0


@njit(cache=True)
def depth_limit_kernel(f, s, c, p, pressing, compliance, k_model, force_N, surface) -> float:
    """:meth:`ContactSupervisor.force_depth_limit`'s largest command depth [m] (NaN: none);
    ``surface`` NaN when there is no identified one. Keeps ``s[_S_K_CONTACT]``: reset at the
    first sample of a contact (:func:`observe_kernel`), then the stiffest secant of that
    contact."""
    in_contact = f[_F_CONTACT]
    if c[_C_HAS_N] == 0.0 or not (in_contact or f[_F_TOUCHED]):
        return math.nan
    d0 = s[_S_D_FIRST]  # without a modelled surface: the first contact
    if not math.isnan(surface):
        d0 = surface
    elif c[_C_HAS_P] != 0.0:  # the modelled surface, or the touch that showed it elsewhere
        d0 = surface_found_kernel(f, s, c)
        if math.isnan(d0):
            d0 = 0.0
    if math.isnan(d0):
        return math.nan
    if in_contact:
        pen = depth_kernel(c, p) - d0
        k = math.inf
        if pen > 1e-7:  # max(k_model, pressing / pen)
            k = pressing / pen
            if not k > k_model:
                k = k_model
        if not k <= s[_S_K_CONTACT]:  # (NaN: none yet)
            s[_S_K_CONTACT] = k
    else:
        # bounced off, not (yet) lost: the surface is where it was, as stiff as last felt;
        # a command beyond the limit's depth would press harder than the limit on the way back
        k = s[_S_K_CONTACT]
        if math.isnan(k) or not k > k_model:
            k = k_model
    d_max = d0 + force_N * ((1.0 / k if k > 0 else math.inf) + compliance)
    return d_max if math.isfinite(d_max) else math.nan


def braking_depth(d_max: float, d_from: float, brake_m_s2: float, period_s: float) -> float:
    """The deepest next command [m] from a command ``d_from`` [m] deep towards a depth limit
    ``d_max`` [m], such that the command stream can still stop at the limit.

    A jerk-limited stream (:class:`~mpic.control.stream.CommandStream`) lags its targets and
    then catches up: a target at the limit reached at speed is overshot by the stream's
    stopping distance (on a foam ten times stiffer than modelled: 40 mm past a 16 mm limit,
    11 N against 5 N). So the command advances by at most ``2 * period_s * sqrt(a * gap)``,
    ``gap = d_max - d_from``, ``a = brake_m_s2`` the deceleration along the normal that the
    stream's weakest joint allows [m/s²]: the speed of that advance over one period has a
    stopping distance of twice the gap at ``a``. The factor is measured, not derived: the
    stream brakes harder along the normal than its weakest joint's bound (with ``a`` itself,
    half the gap, the 10x foam stays at 2.8 N, but a yielding lid is followed 16 mm deep
    instead of stopped within 4 mm; with 2 ``sqrt``: 3.0 N and 3.4 mm). At or beyond the
    limit: the limit itself."""
    return braking_depth_kernel(float(d_max), float(d_from), float(brake_m_s2), float(period_s))


@njit(cache=True)
def braking_depth_kernel(d_max, d_from, brake_m_s2, period_s) -> float:
    """:func:`braking_depth` on floats, compiled (the supervision's kernels call it)."""
    gap = d_max - d_from
    if not (gap > 0.0 and math.isfinite(brake_m_s2) and period_s > 0.0):
        return d_max
    return min(d_max, d_from + 2.0 * period_s * math.sqrt(brake_m_s2 * gap))


@njit(cache=True)
def supervise_kernel(f, s, c, p, pressing, dt, compliance, k_model, force_N, surface, from_m,
                     brake, period):
    """One accepted sample in one call: observe, lost, the force-depth limit (with ``from_m``
    finite also :func:`braking_depth`'s, ``brake`` [m/s²], ``period`` [s]; NaN: not).
    Returns ``(lost_code, beyond_m, speed_m_s, d_max_m)`` (d_max NaN: no limit)."""
    observe_kernel(f, s, c, p, pressing)
    code, beyond, speed = lost_kernel(f, s, c, p, dt)
    d_max = depth_limit_kernel(f, s, c, p, pressing, compliance, k_model, force_N, surface)
    if not math.isnan(d_max) and not math.isnan(from_m):
        d_max = braking_depth_kernel(d_max, from_m, brake, period)
    return code, beyond, speed, d_max


@njit(cache=True)
def wants_braking(f, c, pressing) -> bool:
    """Whether this sample's depth limit will be one to brake for: touched since the reset, or
    ``pressing`` [N] a contact (the flags before the sample's :func:`observe_kernel`)."""
    return f[_F_TOUCHED] or pressing >= c[_C_FORCE]


def noise_std(x) -> float:
    """A robust estimate of the white noise's standard deviation in the samples ``x`` (m,)
    (m >= 3), insensitive to a smooth trend and to a few steps: the median absolute second
    difference over its value for unit white noise (``0.6745 * sqrt(6)``). A ramp (a force
    building up) or an offset does not count as noise, a contact's onset only once."""
    d2 = np.diff(np.asarray(x, dtype=float), n=2)
    if d2.size == 0:
        raise ValueError(f"x: expected at least 3 samples, got {np.asarray(x).size}")
    return float(np.median(np.abs(d2)) / (0.6744897501960817 * math.sqrt(6.0)))


def _state_flag(index: int, doc: str):
    return property(lambda self: bool(self._f[index]), doc=doc)


def _state_depth(index: int, doc: str):
    return property(lambda self: None if math.isnan(self._s[index]) else float(self._s[index]),
                    doc=doc)


class ContactSupervisor:
    """Measured-contact state and the limits derived from it.

    The per-sample logic runs compiled (:func:`supervise_kernel`); a contact loss's sentence is
    built in Python when it fires.

    Parameters
    ----------
    normal : (3,) array or None
        Outward contact normal, world frame (None: no contact model; the force limit then
        applies to |F| and there is no depth limit).
    point : (3,) array or None
        A point of the modelled surface [m] (None: the surface is unknown until touched).
    contact_force_N, contact_travel_m, loss_speed_m_s : float
        See :class:`mpic.control.safety.SafetyConfig`.
    uncertainty_m, guard_speed_m_s, search_speed_m_s : float
        The guarded approach (module docstring; ``SafetyConfig.surface_uncertainty_m`` ...;
        0: none).
    """

    in_contact = _state_flag(_F_CONTACT, "In measured contact at the last accepted sample.")
    touched = _state_flag(_F_TOUCHED, "Any measured contact since the last reset.")
    d_ref = _state_depth(_S_D_REF, "The last contact pose's depth [m] (before any contact: "
                                   "the modelled surface's, 0; None without one).")
    depth_last = _state_depth(_S_DEPTH_LAST, "The tool's depth at the last accepted sample "
                                             "[m] (None before any, or without a normal).")

    def __init__(self, normal, point, contact_force_N: float, contact_travel_m: float,
                 loss_speed_m_s: float, uncertainty_m: float = 0.0,
                 guard_speed_m_s: float = 0.02, search_speed_m_s: float = 0.01):
        self.normal = None if normal is None else np.asarray(normal, dtype=float)
        self._c = c = np.zeros(_N_CONST)
        self.point = None if point is None or normal is None else np.asarray(point, dtype=float)
        c[_C_FORCE] = float(contact_force_N)
        self.travel_m = contact_travel_m
        self.loss_speed_m_s = loss_speed_m_s
        # the guarded approach needs a modelled surface to be uncertain about
        self.uncertainty_m = uncertainty_m if self.point is not None else 0.0
        c[_C_HAS_N] = float(self.normal is not None)
        if self.normal is not None:
            c[_C_N:_C_N + 3] = self.normal
        self.guard_speed_m_s = float(guard_speed_m_s)
        self.search_speed_m_s = float(search_speed_m_s)
        if self.normal is not None:  # the depth limit's row, normalised once as HalfSpaces does
            A = -self.normal.reshape(-1, 3)
            self._depth_norms = np.linalg.norm(A, axis=1)
            self._depth_row = A / self._depth_norms[:, None]
            self._depth_norm = float(self._depth_norms[0])
        self._f = np.zeros(_N_FLAGS, dtype=np.bool_)
        self._s = np.empty(_N_STATE)
        self.reset()

    @property
    def point(self) -> np.ndarray | None:
        """The modelled surface's point [m] (None: unknown until touched)."""
        return self._point

    @point.setter
    def point(self, value) -> None:
        self._point = None if value is None else np.asarray(value, dtype=float)
        c = self._c
        c[_C_HAS_P] = float(self._point is not None)
        c[_C_P:_C_P + 3] = 0.0 if self._point is None else self._point
        if self.normal is not None:
            cp = self._point if self._point is not None else np.zeros(3)
            self._n_c = self.normal @ cp

    @property
    def contact_force_N(self) -> float:
        """Pressing force from which the tool counts as in measured contact [N]."""
        return float(self._c[_C_FORCE])

    @contact_force_N.setter
    def contact_force_N(self, value: float) -> None:
        self._c[_C_FORCE] = float(value)

    # the kernels read these from ``_c``: properties over it, so an assignment after
    # construction takes effect (written in place, validated)
    @property
    def travel_m(self) -> float:
        """Travel beyond the modelled surface (or past the last contact pose) without contact
        force that counts as a contact loss [m], > 0."""
        return float(self._c[_C_TRAVEL])

    @travel_m.setter
    def travel_m(self, value: float) -> None:
        self._c[_C_TRAVEL] = number("travel_m", value, lo=0.0, lo_open=True, unit="m")

    @property
    def loss_speed_m_s(self) -> float:
        """Speed away from the surface without contact force that counts as a contact loss
        [m/s], > 0."""
        return float(self._c[_C_LOSS])

    @loss_speed_m_s.setter
    def loss_speed_m_s(self, value: float) -> None:
        self._c[_C_LOSS] = number("loss_speed_m_s", value, lo=0.0, lo_open=True, unit="m/s")

    @property
    def uncertainty_m(self) -> float:
        """The modelled surface's uncertainty for the guarded approach [m], >= 0 (0: none;
        only with a modelled surface point)."""
        return float(self._c[_C_UNC])

    @uncertainty_m.setter
    def uncertainty_m(self, value: float) -> None:
        v = number("uncertainty_m", value, lo=0.0, unit="m")
        if v > 0 and self.point is None:
            raise ValueError(f"uncertainty_m: expected 0 without a modelled surface point "
                             f"(point is None), got {value!r}")
        self._c[_C_UNC] = v

    @property
    def _d_first(self) -> float | None:
        v = self._s[_S_D_FIRST]
        return None if math.isnan(v) else float(v)

    @property
    def surface_found_m(self) -> float | None:
        """The depth [m] of the touch since the reset -- the first contact after free motion
        whose pressing force then rose by ``contact_force_N`` within ``travel_m`` (a surface,
        not an offset of the force reading) -- when, with a guarded approach
        (``uncertainty_m`` > 0), it showed that the surface is not where modelled: more than
        ``travel_m`` before it (negative: the surface came early) or beyond it (found by the
        search). The force-depth limit then measures from there (:func:`depth_limit_kernel`'s
        d0); None otherwise (no touch yet, a touch where modelled, no modelled surface, no
        declared uncertainty: see :func:`surface_found_kernel`)."""
        return _surface_found(self._f, self._s, self._c)

    @property
    def touch_depth_m(self) -> float | None:
        """The confirmed touch's depth [m] from the modelled surface (None: none yet)."""
        if not self._f[_F_FOUND]:
            return None
        return float(self._s[_S_D_TOUCH])

    @property
    def touch_confirmed(self) -> bool:
        """Whether a touch since the reset was confirmed as a surface (its force grew within
        ``travel_m``; :attr:`surface_found_m` says whether away from the modelled one)."""
        return bool(self._f[_F_FOUND])

    @property
    def unexpected_touch(self) -> bool:
        """Whether a confirmed touch came earlier than the modelled surface's declared
        uncertainty allows: more than ``uncertainty_m + travel_m`` before it (reached at the
        approach's speed, not the guard's; with no uncertainty declared, any touch more than
        ``travel_m`` early)."""
        d = self.touch_depth_m
        return bool(d is not None and self._c[_C_HAS_P] != 0.0
                    and d < -(self._c[_C_UNC] + self._c[_C_TRAVEL]))

    def reset(self) -> None:
        """Forget the contact history (back to the modelled surface)."""
        self._f[:] = False
        s = self._s
        s[:] = np.nan
        if self.point is not None:
            s[_S_D_REF] = 0.0

    def depth(self, p: np.ndarray) -> float:
        """Depth of ``p`` (3,) [m] along the inward normal, from the modelled surface (or from
        the world origin's plane when there is none; only differences matter then)."""
        if self.normal is None:
            raise ValueError("depth: the supervisor has no contact normal")
        return float(depth_kernel(self._c, _vec3(p)))

    def observe(self, p_tool: np.ndarray, pressing: float) -> None:
        """Update the contact state with an accepted measurement: the tool position (3,) [m]
        and the pressing force along the inward normal [N]."""
        observe_kernel(self._f, self._s, self._c, _vec3(p_tool), float(pressing))

    def lost(self, p_tool: np.ndarray, dt: float) -> str | None:
        """Why contact counts as lost at the tool position ``p_tool`` (3,) [m] (None if it
        does not); ``dt`` [s] is the time since the previous accepted sample."""
        return self._why(*lost_kernel(self._f, self._s, self._c, _vec3(p_tool), float(dt)))

    def step(self, p_tool: np.ndarray, pressing: float, dt: float, compliance_m_per_N: float,
             k_model_N_per_m: float, force_N: float, surface_m: float | None = None,
             from_m: float | None = None, brake_m_s2: float = math.inf,
             period_s: float = 0.0) -> tuple[str | None, HalfSpaces | None]:
        """An accepted sample in one compiled call: :meth:`observe`, then :meth:`lost` and
        :meth:`force_depth_limit` (same arguments); returns ``(lost, depth_limit)``. With
        ``from_m`` (the depth [m] of the command the robot holds now) the depth limit is also
        :func:`braking_depth`'s (``brake_m_s2``, ``period_s``): the command approaches it no
        faster than the robot's command stream can stop at it."""
        code, beyond, speed, d_max = supervise_kernel(
            self._f, self._s, self._c, p_tool, float(pressing), float(dt),
            float(compliance_m_per_N),
            float(k_model_N_per_m), float(force_N),
            math.nan if surface_m is None else float(surface_m),
            math.nan if from_m is None else float(from_m), float(brake_m_s2), float(period_s))
        return self.verdict(code, beyond, speed, d_max)

    def verdict(self, code: int, beyond: float, speed: float,
                d_max: float) -> tuple[str | None, HalfSpaces | None]:
        """:meth:`step`'s ``(lost, depth_limit)`` from :func:`supervise_kernel`'s results."""
        why = None if code == _KEPT else self._why(code, beyond, speed)
        return why, (None if math.isnan(d_max) else self.no_deeper_than(d_max))

    @property
    def kernel_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The arrays the compiled supervision reads and writes: flags, state, constants
        (:func:`supervise_kernel`; a caller fusing it into its own compiled step)."""
        return self._f, self._s, self._c

    def _why(self, code: int, beyond: float, speed: float) -> str | None:
        """The sentence of :func:`lost_kernel`'s ``code``."""
        if code == _KEPT:
            return None
        if code == _SEARCHED:
            return (f"no contact force {beyond * 1e3:.1f} mm beyond the modelled surface "
                    f"(searched to {(self.uncertainty_m + self.travel_m) * 1e3:.1f} mm)")
        if code == _BEYOND:
            return (f"no contact force {beyond * 1e3:.1f} mm beyond {self.where()} "
                    f"(> {self.travel_m * 1e3:.1f} mm)")
        return (f"no contact force while advancing at {speed * 1e3:.0f} mm/s "
                f"{beyond * 1e3:.1f} mm beyond the last contact pose")

    def guard(self, lag_s: float) -> HalfSpaces | None:
        """The guarded approach's cap on the next command (module docstring): the half-space
        of tool points at most ``max(d, -uncertainty_m) + v * lag_s`` deep, with ``d`` the
        tool's depth at the last accepted sample, ``v`` the guard speed (the search speed
        beyond the modelled surface plus ``contact_travel_m``) and ``lag_s`` [s] the PD loop's
        time constant along the normal (its compliance over its mobility there): a command
        leading the tool by ``v * lag_s`` moves it at about ``v``. Outside the uncertain band
        the command may not lead into it by more, so the tool slows down before it. None when
        the approach is not guarded (no uncertainty, after the first touch, in contact)."""
        u = self.uncertainty_m
        if u <= 0.0 or self.touched or self.in_contact or self.depth_last is None:
            return None
        d = self.depth_last
        v = self.search_speed_m_s if d >= self.travel_m else self.guard_speed_m_s
        return self.no_deeper_than(min(max(d, -u) + v * max(float(lag_s), 0.0),
                                       u + self.travel_m))

    def force_depth_limit(self, p_tool: np.ndarray, pressing: float, compliance_m_per_N: float,
                          k_model_N_per_m: float, force_N: float,
                          surface_m: float | None = None) -> HalfSpaces | None:
        """In measured contact, and off the surface after a touch: the half-space of command
        tool points whose equilibrium pressing force stays within ``force_N`` [N] (None before
        any touch or without a normal).

        At equilibrium the environment (stiffness k from the surface at d0) and the PD loop
        (compliance c along the normal, the joint stiffness seen at the tool) form a series
        spring, so a command at depth d_cmd presses with (d_cmd - d0) / (1/k + c). k is the
        stiffer of the model's and the measured secant stiffness pressing / (d - d0), so a
        surface stiffer than modelled is not pushed into harder than the limit allows.
        d0: ``surface_m`` [m] when given (an identified estimate of the surface's depth); else
        the modelled surface (0) -- unless, with a guarded approach, a confirmed touch showed
        the surface elsewhere (:attr:`surface_found_m`; the touch is where it is) -- or,
        without a modelled surface, the depth of the first contact.

        Off the surface after a touch (a bounce; a loss is :meth:`lost`'s) the surface is where
        it was and k the stiffest secant of the last contact (the model's if stiffer): a
        command that ran deep while the tool is off would press harder than the limit when it
        comes back."""
        d_max = depth_limit_kernel(self._f, self._s, self._c, _vec3(p_tool), float(pressing),
                                   float(compliance_m_per_N), float(k_model_N_per_m),
                                   float(force_N),
                                   math.nan if surface_m is None else float(surface_m))
        return None if math.isnan(d_max) else self.no_deeper_than(d_max)

    def approaching(self, zone_m: float) -> bool:
        """Out of measured contact, the tool (at the last accepted sample) within ``zone_m``
        [m] of the last contact pose or the modelled surface: a touch may come any moment."""
        if self.in_contact or self.d_ref is None or self.depth_last is None:
            return False
        if not self.touched:  # a guarded approach: the surface may come that much earlier
            zone_m = max(zone_m, self.uncertainty_m)
        return self.depth_last > self.d_ref - zone_m

    def no_deeper_than(self, depth_m: float) -> HalfSpaces | None:
        """The half-space of tool points at most ``depth_m`` [m] deep (None without a normal)."""
        if self.normal is None:
            return None
        # HalfSpaces(-n, [depth_m - n.c]) without re-checking the normal every step (the same
        # division of the same numbers as its constructor's)
        return HalfSpaces.of_unit_rows(self._depth_row,
                                       np.array([(depth_m - self._n_c) / self._depth_norm]))

    def where(self) -> str:
        """'the last contact pose' or 'the modelled surface' (for messages)."""
        return "the last contact pose" if self.touched else "the modelled surface"


def _vec3(p) -> np.ndarray:
    """``p`` as a contiguous float64 (3,) array for the kernels."""
    return np.ascontiguousarray(p, dtype=np.float64).reshape(3)
