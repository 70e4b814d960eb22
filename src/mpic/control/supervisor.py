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

import numpy as np

from mpic.control.workspace import HalfSpaces

__all__ = ["ContactSupervisor"]


class ContactSupervisor:
    """Measured-contact state and the limits derived from it.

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

    def __init__(self, normal, point, contact_force_N: float, contact_travel_m: float,
                 loss_speed_m_s: float, uncertainty_m: float = 0.0,
                 guard_speed_m_s: float = 0.02, search_speed_m_s: float = 0.01):
        self.normal = None if normal is None else np.asarray(normal, dtype=float)
        self.point = None if point is None or normal is None else np.asarray(point, dtype=float)
        self.contact_force_N = float(contact_force_N)
        self.travel_m = float(contact_travel_m)
        self.loss_speed_m_s = float(loss_speed_m_s)
        # the guarded approach needs a modelled surface to be uncertain about
        self.uncertainty_m = float(uncertainty_m) if self.point is not None else 0.0
        self.guard_speed_m_s = float(guard_speed_m_s)
        self.search_speed_m_s = float(search_speed_m_s)
        if self.normal is not None:  # the depth limit's row, normalised once as HalfSpaces does
            A = -self.normal.reshape(-1, 3)
            self._depth_norms = np.linalg.norm(A, axis=1)
            self._depth_row = A / self._depth_norms[:, None]
            c = self.point if self.point is not None else np.zeros(3)
            self._n_c = self.normal @ c
        self.reset()

    def reset(self) -> None:
        """Forget the contact history (back to the modelled surface)."""
        self.in_contact = False
        self.d_ref: float | None = 0.0 if self.point is not None else None
        self.touched = False
        self._d_prev: float | None = None
        self._d_first: float | None = None  # depth at the first measured contact
        self.depth_last: float | None = None  # the tool's depth at the last accepted sample

    def depth(self, p: np.ndarray) -> float:
        """Depth of ``p`` (3,) [m] along the inward normal, from the modelled surface (or from
        the world origin's plane when there is none; only differences matter then)."""
        if self.point is None:
            return float(-(p @ self.normal))
        return float((self.point - p) @ self.normal)

    def observe(self, p_tool: np.ndarray, pressing: float) -> None:
        """Update the contact state with an accepted measurement: the tool position (3,) [m]
        and the pressing force along the inward normal [N]."""
        self.in_contact = pressing >= self.contact_force_N
        if self.normal is not None:
            self.depth_last = self.depth(p_tool)
        if self.in_contact and self.normal is not None:
            self.d_ref = self.depth(p_tool)
            self.touched = True
            if self._d_first is None:
                self._d_first = self.d_ref

    def lost(self, p_tool: np.ndarray, dt: float) -> str | None:
        """Why contact counts as lost at the tool position ``p_tool`` (3,) [m] (None if it
        does not); ``dt`` [s] is the time since the previous accepted sample."""
        d = None if self.normal is None else self.depth(p_tool)
        d_prev, self._d_prev = self._d_prev, d
        if self.in_contact or d is None or self.d_ref is None:
            return None
        beyond = d - self.d_ref
        if not self.touched and self.uncertainty_m > self.travel_m:
            # searching (the command's advance is capped by guard()): lost only beyond the
            # uncertainty
            if beyond > self.uncertainty_m + self.travel_m:
                return (f"no contact force {beyond * 1e3:.1f} mm beyond the modelled surface "
                        f"(searched to {(self.uncertainty_m + self.travel_m) * 1e3:.1f} mm)")
            return None
        if beyond > self.travel_m:
            return (f"no contact force {beyond * 1e3:.1f} mm beyond {self.where()} "
                    f"(> {self.travel_m * 1e3:.1f} mm)")
        if self.touched and d_prev is not None and dt > 0 and beyond > 0.25 * self.travel_m:
            speed = (d - d_prev) / dt
            if speed > self.loss_speed_m_s:
                return (f"no contact force while advancing at {speed * 1e3:.0f} mm/s "
                        f"{beyond * 1e3:.1f} mm beyond the last contact pose")
        return None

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
        """In measured contact: the half-space of command tool points whose equilibrium
        pressing force stays within ``force_N`` [N] (None out of contact or without a normal).

        At equilibrium the environment (stiffness k from the surface at d0) and the PD loop
        (compliance c along the normal, the joint stiffness seen at the tool) form a series
        spring, so a command at depth d_cmd presses with (d_cmd - d0) / (1/k + c). k is the
        stiffer of the model's and the measured secant stiffness pressing / (d - d0), so a
        surface stiffer than modelled is not pushed into harder than the limit allows.
        d0: ``surface_m`` [m] when given (an identified estimate of the surface's depth); else
        the modelled surface (0) -- unless, with a guarded approach (``uncertainty_m`` > 0),
        the first contact came more than ``contact_travel_m`` away from it (the surface is not
        where modelled; the touch is where it is) -- or, without a modelled surface, the depth
        of the first contact."""
        if not self.in_contact or self.normal is None:
            return None
        d0 = self._d_first
        if surface_m is not None:
            d0 = float(surface_m)
        elif self.point is not None and (d0 is None or abs(d0) <= self.travel_m
                                         or self.uncertainty_m <= 0.0):
            d0 = 0.0
        if d0 is None:
            return None
        pen = self.depth(p_tool) - d0
        k = max(float(k_model_N_per_m), pressing / pen) if pen > 1e-7 else np.inf
        d_max = d0 + force_N * ((1.0 / k if k > 0 else np.inf) + compliance_m_per_N)
        return self.no_deeper_than(d_max) if np.isfinite(d_max) else None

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
        # HalfSpaces(-n, [depth_m - n.c]) without re-checking the normal every step
        return HalfSpaces.of_unit_rows(self._depth_row,
                                       np.array([depth_m - self._n_c]) / self._depth_norms)

    def where(self) -> str:
        """'the last contact pose' or 'the modelled surface' (for messages)."""
        return "the last contact pose" if self.touched else "the modelled surface"
