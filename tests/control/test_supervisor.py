"""Contact supervision: measured contact, the last contact pose, and when contact counts as lost."""

import math

import numpy as np
import pytest

from mpic.control.supervisor import ContactSupervisor, braking_depth, noise_std

N = np.array([0.0, 0.0, 1.0])  # outward normal of a table top at z = 0.2
C = np.array([0.5, 0.0, 0.2])


def sup(point=C, **kw) -> ContactSupervisor:
    args = {"contact_force_N": 0.3, "contact_travel_m": 0.002, "loss_speed_m_s": 0.005}
    args.update(kw)
    return ContactSupervisor(N, point, **args)


def at(depth_m: float) -> np.ndarray:
    return C - depth_m * N


def test_depth_and_contact_state():
    s = sup()
    assert s.depth(at(0.004)) == pytest.approx(0.004)
    s.observe(at(0.004), 2.0)
    assert s.in_contact and s.d_ref == pytest.approx(0.004) and s.touched
    s.observe(at(0.004), 0.1)
    assert not s.in_contact


def test_approach_within_travel_is_not_a_loss():
    s = sup()
    for d in (-0.01, -0.001, 0.0, 0.0015):
        s.observe(at(d), 0.0)
        assert s.lost(at(d), 0.01) is None


def test_beyond_the_modelled_surface_without_force_is_a_loss():
    s = sup()
    s.observe(at(0.0025), 0.0)
    why = s.lost(at(0.0025), 0.01)
    assert why is not None and "modelled surface" in why and "2.5 mm" in why


def test_advancing_into_where_the_surface_was():
    s = sup()
    s.observe(at(0.004), 2.0)
    assert s.lost(at(0.004), 0.01) is None
    s.observe(at(0.0046), 0.0)  # force gone, 0.6 mm further in at 60 mm/s
    why = s.lost(at(0.0046), 0.01)
    assert why is not None and "advancing" in why


def test_bounce_off_is_not_a_loss():
    s = sup()
    s.observe(at(0.0001), 3.0)
    s.lost(at(0.0001), 0.01)
    for d in (-0.0005, -0.001, -0.0002):  # off the surface and back
        s.observe(at(d), 0.0)
        assert s.lost(at(d), 0.01) is None


def test_threshold_model_supervises_only_after_a_contact():
    s = sup(point=None)
    s.observe(np.array([0, 0, -1.0]), 0.0)
    assert s.lost(np.array([0, 0, -1.0]), 0.01) is None  # surface unknown
    s.observe(np.array([0, 0, 0.1]), 1.0)
    p = np.array([0, 0, 0.1 - 0.003])
    s.observe(p, 0.0)
    assert "last contact pose" in s.lost(p, 0.01)


def test_reset_returns_to_the_modelled_surface():
    s = sup()
    s.observe(at(0.01), 5.0)
    s.reset()
    assert s.d_ref == 0.0 and not s.touched and not s.in_contact


def test_no_normal_no_supervision():
    s = ContactSupervisor(None, None, 0.3, 0.002, 0.005)
    s.observe(np.zeros(3), 0.0)
    assert s.lost(np.zeros(3), 0.01) is None


def test_force_depth_limit_is_the_series_spring_equilibrium():
    """In contact 4 mm deep at 2 N (secant 500 N/m), PD compliance 1/4000 m/N: a command may go
    as deep as d0 + F (1/k + c); a stiffer model wins over the measured secant."""
    s = sup()
    s.observe(at(0.004), 2.0)
    hs = s.force_depth_limit(at(0.004), 2.0, 1 / 4000, 100.0, 4.5)
    d_max = 4.5 * (1 / 500 + 1 / 4000)
    assert hs.violation(at(d_max)) == pytest.approx(0.0, abs=1e-12)
    stiff = s.force_depth_limit(at(0.004), 2.0, 1 / 4000, 5000.0, 4.5)
    assert stiff.violation(at(4.5 * (1 / 5000 + 1 / 4000))) == pytest.approx(0.0, abs=1e-12)
    assert sup().force_depth_limit(at(0.004), 0.0, 1 / 4000, 500.0, 4.5) is None  # untouched


def test_force_depth_limit_holds_after_a_bounce():
    """Off the surface after a touch (not lost), the cap stays: the surface as stiff as the
    stiffest secant of the last contact (500 N/m, not the model's softer 50 N/m), so a command
    cannot run deep while the tool is briefly off it. A new contact forgets the old stiffness."""
    s = sup()
    s.observe(at(0.002), 1.0)
    s.force_depth_limit(at(0.002), 1.0, 1 / 4000, 50.0, 4.5)  # secant 500 N/m
    s.observe(at(0.004), 1.2)
    s.force_depth_limit(at(0.004), 1.2, 1 / 4000, 50.0, 4.5)  # secant 300 N/m
    s.observe(at(-0.001), 0.0)  # bounced off
    hs = s.force_depth_limit(at(-0.001), 0.0, 1 / 4000, 50.0, 4.5)
    assert hs is not None and _cap(hs) == pytest.approx(4.5 * (1 / 500 + 1 / 4000), abs=1e-9)
    s.observe(at(0.004), 1.2)  # a new contact: its own secant only
    hs = s.force_depth_limit(at(0.004), 1.2, 1 / 4000, 50.0, 4.5)
    assert _cap(hs) == pytest.approx(4.5 * (1 / 300 + 1 / 4000), abs=1e-9)
    s.observe(at(-0.001), 0.0)
    hs = s.force_depth_limit(at(-0.001), 0.0, 1 / 4000, 50.0, 4.5)
    assert _cap(hs) == pytest.approx(4.5 * (1 / 300 + 1 / 4000), abs=1e-9)
    s.reset()  # forgotten with the contact history
    assert s.force_depth_limit(at(-0.001), 0.0, 1 / 4000, 50.0, 4.5) is None


def test_braking_depth_is_the_stoppable_advance():
    """From 6 mm towards a 16 mm cap with 2 m/s² of braking over 10 ms: at most
    2 * 0.01 * sqrt(2 * 0.01) m further (a speed that stops within twice the 10 mm gap at
    2 m/s²); never beyond the cap; at or past the cap, the cap; without braking data, the cap."""
    d = braking_depth(0.016, 0.006, 2.0, 0.01)
    assert d == pytest.approx(0.006 + 2 * 0.01 * math.sqrt(2.0 * 0.010), rel=1e-12)
    v = (d - 0.006) / 0.01
    assert v**2 / (2 * 2.0) == pytest.approx(2 * 0.010)
    assert braking_depth(0.016, 0.0159, 1e6, 0.01) == 0.016  # fast braking: the cap binds
    assert braking_depth(0.016, 0.020, 2.0, 0.01) == 0.016  # past it: pulled back to it
    assert braking_depth(0.016, 0.006, math.inf, 0.01) == 0.016
    assert braking_depth(0.016, 0.006, 2.0, 0.0) == 0.016


def test_step_applies_the_braking_depth():
    s = sup()
    _, hs = s.step(at(0.002), 1.0, 0.01, 1 / 4000, 50.0, 4.5, from_m=0.003,
                   brake_m_s2=2.0, period_s=0.01)
    cap = 4.5 * (1 / 500 + 1 / 4000)
    assert _cap(hs) == pytest.approx(braking_depth(cap, 0.003, 2.0, 0.01), abs=1e-9)
    _, hs = sup().step(at(0.002), 1.0, 0.01, 1 / 4000, 50.0, 4.5)
    assert _cap(hs) == pytest.approx(cap, abs=1e-9)


def test_approaching_zone():
    s = sup()
    s.observe(at(-0.003), 0.0)
    assert s.approaching(0.005) and not s.approaching(0.002)
    s.observe(at(0.001), 1.0)
    assert not s.approaching(0.005)  # in contact


# ------------------------------------------------------------------------------------------
# The guarded approach (an uncertain surface): bounded speed near it, a search beyond it
# ------------------------------------------------------------------------------------------
U, LAG = 0.01, 0.25  # 10 mm uncertainty, the PD loop's 0.25 s along the normal


def guarded(**kw) -> ContactSupervisor:
    return sup(uncertainty_m=U, guard_speed_m_s=0.02, search_speed_m_s=0.01, **kw)


def _cap(hs) -> float:
    lo, hi = -0.1, 0.1  # bisection on the depth (violation 0 inside)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if hs.violation(at(mid)) <= 0.0 else (lo, mid)
    return lo


def test_no_uncertainty_no_guard():
    s = sup()
    s.observe(at(-0.005), 0.0)
    assert s.guard(LAG) is None and s.uncertainty_m == 0.0
    assert sup(point=None, uncertainty_m=U).uncertainty_m == 0.0  # nothing to be unsure of


def test_guard_caps_the_lead_near_the_uncertain_surface():
    s = guarded()
    s.observe(at(-0.03), 0.0)  # far out: the command may lead only into the band's edge
    assert _cap(s.guard(LAG)) == pytest.approx(-U + 0.02 * LAG, abs=1e-9)
    s.observe(at(-0.004), 0.0)  # in the band: a lead of v * lag from the tool
    assert _cap(s.guard(LAG)) == pytest.approx(-0.004 + 0.02 * LAG, abs=1e-9)
    s.observe(at(0.003), 0.0)  # beyond the modelled surface + travel: the search speed
    assert _cap(s.guard(LAG)) == pytest.approx(0.003 + 0.01 * LAG, abs=1e-9)
    s.observe(at(0.0115), 0.0)  # never beyond the uncertainty + travel
    assert _cap(s.guard(LAG)) == pytest.approx(U + 0.002, abs=1e-9)


def test_search_instead_of_a_stop_until_the_uncertainty_is_searched():
    s = guarded()
    for d in (0.0025, 0.006, 0.0115):  # beyond the travel: searching, not lost
        s.observe(at(d), 0.0)
        assert s.lost(at(d), 0.01) is None
    s.observe(at(0.0125), 0.0)
    why = s.lost(at(0.0125), 0.01)
    assert why is not None and "searched" in why


def test_after_the_first_touch_a_loss_is_a_stop_not_a_search():
    s = guarded()
    s.observe(at(0.008), 1.0)  # found 8 mm deeper than modelled
    assert s.touched and s.guard(LAG) is None  # in contact: no cap
    s.observe(at(0.0105), 0.0)  # force gone, 2.5 mm on: lost as without the guard
    assert s.guard(LAG) is None
    why = s.lost(at(0.0105), 0.01)
    assert why is not None and "last contact pose" in why


def touch(s: ContactSupervisor, depth_m: float, rise_N: float = 0.5) -> None:
    """Free motion 1 mm before ``depth_m``, contact there at 0.5 N, then 0.5 mm deeper at
    0.5 N + ``rise_N`` (a surface's force grows as the tool goes on)."""
    s.observe(at(depth_m - 0.001), 0.0)
    s.observe(at(depth_m), 0.5)
    s.observe(at(depth_m + 0.0005), 0.5 + rise_N)


def test_force_depth_limit_from_the_found_surface():
    """A guarded approach that found the surface 8 mm deep takes the touch as the surface;
    an identified estimate (surface_m) wins over both. Pressing 1 N 1 mm beyond the surface
    (secant 1000 N/m) against a 5000 N/m model: the model's stiffness."""
    s = guarded()
    touch(s, 0.008)
    s.observe(at(0.009), 1.0)
    hs = s.force_depth_limit(at(0.009), 1.0, 1 / 4000, 5000.0, 4.5)
    assert _cap(hs) == pytest.approx(0.008 + 4.5 * (1 / 5000 + 1 / 4000), abs=1e-9)
    hs = s.force_depth_limit(at(0.009), 1.0, 1 / 4000, 5000.0, 4.5, surface_m=0.0078)
    assert _cap(hs) == pytest.approx(0.0078 + 4.5 * (1 / 5000 + 1 / 4000), abs=1e-9)
    near = guarded()
    touch(near, 0.001)  # within the travel of the model: the modelled surface
    hs = near.force_depth_limit(at(0.0015), 1.0, 1 / 4000, 500.0, 4.5)
    assert _cap(hs) == pytest.approx(4.5 * (0.0015 + 1 / 4000), abs=1e-9)  # secant 667 N/m
    plain = sup()  # without the guard the modelled surface, however deep the first touch
    touch(plain, 0.008)
    hs = plain.force_depth_limit(at(0.0085), 1.0, 1 / 4000, 5000.0, 4.5)
    assert _cap(hs) == pytest.approx(4.5 * (1 / 5000 + 1 / 4000), abs=1e-9)
    early = sup()  # ... and before it: an undeclared model is trusted (noise may look early;
    touch(early, -0.008)  # pressing above the modelled surface: an infinite secant)
    early.observe(at(-0.007), 1.0)
    hs = early.force_depth_limit(at(-0.007), 1.0, 1 / 4000, 5000.0, 4.5)
    assert _cap(hs) == pytest.approx(4.5 * (1 / 4000), abs=1e-9)
    early = guarded()  # declared: a touch 8 mm before it is where the surface is
    touch(early, -0.008)
    early.observe(at(-0.007), 1.0)
    hs = early.force_depth_limit(at(-0.007), 1.0, 1 / 4000, 5000.0, 4.5)
    assert _cap(hs) == pytest.approx(-0.008 + 4.5 * (1 / 5000 + 1 / 4000), abs=1e-9)


def test_surface_found_is_the_first_touch_away_from_the_model():
    """surface_found_m: the touch's depth when it met the surface more than the travel before
    the model (or, with a guarded approach, beyond it), else None; the reset forgets it, a
    later contact does not replace it."""
    s = guarded()
    assert s.surface_found_m is None  # no touch yet
    s.observe(at(-0.008), 0.0)
    assert s.surface_found_m is None  # out of contact
    s.observe(at(-0.0078), 1.0)  # met 7.8 mm early
    assert s.surface_found_m is None  # not yet: a contact, not yet a surface
    s.observe(at(-0.0075), 1.5)  # the force grows as the tool goes on
    assert s.surface_found_m == pytest.approx(-0.0078, abs=1e-15)
    s.observe(at(-0.001), 2.0)  # pressed on: still the first touch
    assert s.surface_found_m == pytest.approx(-0.0078, abs=1e-15)
    s.reset()
    assert s.surface_found_m is None
    near = guarded()
    touch(near, 0.0015)  # within the travel: where modelled
    assert near.surface_found_m is None
    plain = sup()  # no guarded approach: a deep touch is not a find (past the travel the
    touch(plain, 0.008)  # tool is stopped as a loss, it does not search)
    assert plain.surface_found_m is None and not plain.unexpected_touch
    early = sup()  # nor an early one (the model is trusted), but it is reported
    touch(early, -0.0078)
    assert early.surface_found_m is None
    assert early.unexpected_touch and early.touch_depth_m == pytest.approx(-0.0078, abs=1e-15)


def test_an_offset_of_the_force_reading_is_not_a_touch():
    """A pressing reading that does not grow as the tool goes on is an offset (a Franka's
    F_ext estimate carries some), not a surface: from the reset on it is never a touch; met in
    free motion it is a candidate until the tool has gone the travel deeper without the force
    rising, then the candidate moves on with the tool, and the real surface below is found."""
    biased = sup()
    for d in np.arange(-0.03, 0.0, 0.001):  # "in contact" from the first sample on
        biased.observe(at(d), 0.5)
    biased.observe(at(0.0005), 1.5)
    assert biased.touched and biased.surface_found_m is None
    hs = biased.force_depth_limit(at(0.0005), 1.5, 1 / 4000, 5000.0, 4.5)
    assert _cap(hs) == pytest.approx(4.5 * (1 / 5000 + 1 / 4000), abs=1e-9)  # the model's
    step = guarded()
    step.observe(at(-0.03), 0.0)
    for d in np.arange(-0.029, -0.0099, 0.001):  # the offset appears mid-approach
        step.observe(at(d), 0.5)
        assert step.surface_found_m is None
    step.observe(at(-0.0095), 1.0)  # the surface 10 mm early: the force grows
    assert step.surface_found_m == pytest.approx(-0.01, abs=1.5e-3)
    assert not step.unexpected_touch  # within the declared 10 mm + travel


def test_an_impact_is_confirmed_by_the_rise_after_it():
    """A rigid surface 10 mm early: the first contact sample is the impact's peak, the force
    falls, then rises as the tool presses -- confirmed from the lowest reading, at the touch;
    a bounce off (out of contact) starts a fresh candidate."""
    s = guarded()
    s.observe(at(-0.011), 0.0)
    for d, f in ((-0.010, 9.4), (-0.0099, 3.0), (-0.0099, 0.7)):
        s.observe(at(d), f)
        assert s.surface_found_m is None
    s.observe(at(-0.0098), 5.0)
    assert s.surface_found_m == pytest.approx(-0.010, abs=1e-15) and not s.unexpected_touch
    hs = s.force_depth_limit(at(-0.0098), 5.0, 1 / 4000, 5000.0, 4.5)
    assert _cap(hs) < -0.005  # from the touch, not from the modelled surface (+2.0 mm)
    bounce = guarded()
    bounce.observe(at(-0.011), 0.0)
    bounce.observe(at(-0.010), 9.4)
    bounce.observe(at(-0.0105), 0.0)  # off again
    bounce.observe(at(-0.0101), 0.5)  # a fresh candidate here
    bounce.observe(at(-0.0100), 1.0)
    assert bounce.surface_found_m == pytest.approx(-0.0101, abs=1e-15)


def test_an_unexpected_touch_is_one_beyond_the_declared_uncertainty():
    """unexpected_touch: a touch more than uncertainty + travel before the modelled surface
    (met at the approach's speed, not the guard's)."""
    for depth, unexpected in ((-(U + 0.002) + 1e-4, False), (-(U + 0.002) - 1e-4, True),
                              (-0.004, False), (0.008, False)):
        s = guarded()
        touch(s, depth)
        assert s.surface_found_m == pytest.approx(depth, abs=1e-15)
        assert s.unexpected_touch is unexpected, depth
    s = guarded()
    assert not s.unexpected_touch  # no touch yet
    s.observe(at(-0.02), 0.1)
    assert not s.unexpected_touch  # not a contact (under contact_force_N)


def test_approaching_zone_covers_the_uncertainty_before_a_touch():
    s = guarded()
    s.observe(at(-0.008), 0.0)
    assert s.approaching(0.005)  # the surface may be 10 mm early
    s.observe(at(0.0), 1.0)
    s.observe(at(-0.008), 0.0)
    assert not s.approaching(0.005)  # found: the last contact pose is what counts


def test_depth_limit_half_space_is_the_constructors_bit_for_bit():
    """no_deeper_than builds its half-space without re-checking the normal every step: the
    same rows and offsets as HalfSpaces(-n, [depth - n.c]) would have."""
    from mpic.control.workspace import HalfSpaces

    n = np.array([0.3, -0.2, 0.9])
    n = n / np.linalg.norm(n)
    s = ContactSupervisor(n, C, 0.3, 0.002, 0.005)
    for depth in (-0.01, 0.0, 0.00123, 0.05):
        got = s.no_deeper_than(depth)
        want = HalfSpaces(-n, [depth - n @ C])
        assert np.array_equal(got.A, want.A) and np.array_equal(got.b, want.b)
    with pytest.raises(ValueError, match="NaN"):
        s.no_deeper_than(np.nan)


@pytest.mark.parametrize("uncertainty", [0.0, 0.01])
def test_one_call_step_is_observe_lost_and_the_depth_limit(uncertainty):
    """The controller's one compiled call per sample gives what the three methods give, in
    state, sentence and limit, over a random approach, touch, press and loss."""
    rng = np.random.default_rng(3)
    a, b = sup(uncertainty_m=uncertainty), sup(uncertainty_m=uncertainty)
    d, kinds = -0.004, set()
    for _ in range(2000):
        d += rng.normal(0.0002, 0.0008)
        pressing = max(0.0, 800.0 * d + rng.normal(0.0, 0.2)) * (rng.random() < 0.9)
        p, dt = at(d), 0.01 * rng.choice([1.0, 2.0])
        args = (1e-4 * rng.random(), rng.choice([500.0, np.inf]), 10.0,
                None if rng.random() < 0.7 else 0.0005)
        why, cap = a.step(p, pressing, dt, *args)
        b.observe(p, pressing)
        why_b = b.lost(p, dt)
        cap_b = b.force_depth_limit(p, pressing, *args)
        assert why == why_b
        assert (cap is None) == (cap_b is None)
        if cap is not None:
            assert np.array_equal(cap.A, cap_b.A) and np.array_equal(cap.b, cap_b.b)
        assert (a.in_contact, a.touched, a.d_ref, a.depth_last) == (
            b.in_contact, b.touched, b.d_ref, b.depth_last)
        kinds.add((why or "kept").split(" ")[3] if why else "kept")
        kinds.add("capped" if cap is not None else "free")
        if why is not None and rng.random() < 0.2:
            a.reset(), b.reset()
            d = -0.004
    assert {"kept", "capped", "free"} <= kinds and len(kinds) >= 4  # a loss came up too


def test_limits_assigned_after_construction_reach_the_kernels():
    s = sup()
    s.travel_m = 0.003  # 2.5 mm beyond the surface is now within the travel
    s.observe(at(0.0025), 0.0)
    assert s.lost(at(0.0025), 0.01) is None
    assert s.travel_m == 0.003
    s = sup()
    s.loss_speed_m_s = 0.1  # 60 mm/s into where the surface was is now below the loss speed
    s.observe(at(0.004), 2.0)
    s.lost(at(0.004), 0.01)
    s.observe(at(0.0046), 0.0)
    assert s.lost(at(0.0046), 0.01) is None
    s = sup()
    s.uncertainty_m = 0.01
    assert s.uncertainty_m == 0.01 and s._c[3] == 0.01


@pytest.mark.parametrize("name, value, match", [
    ("travel_m", 0.0, "travel_m: expected a finite value > 0 m, got 0.0"),
    ("travel_m", float("nan"), "travel_m: expected a finite value > 0 m"),
    ("loss_speed_m_s", -1.0, "loss_speed_m_s: expected a finite value > 0 m/s, got -1.0"),
    ("uncertainty_m", float("inf"), "uncertainty_m: expected a finite value >= 0 m"),
])
def test_limit_setters_reject_bad_values(name, value, match):
    s = sup()
    with pytest.raises(ValueError, match=match.replace("(", r"\(")):
        setattr(s, name, value)


def test_uncertainty_needs_a_modelled_surface():
    s = sup(point=None)
    assert s.uncertainty_m == 0.0
    with pytest.raises(ValueError, match="uncertainty_m: expected 0 without a modelled surface"):
        s.uncertainty_m = 0.01


class _PythonSupervisor:
    """The supervisor's rules (module docstring; observe, lost, force-depth limit) in plain
    Python: the reference the one compiled call is checked against."""

    def __init__(self, normal, point, force, travel, loss_speed, uncertainty):
        self.n, self.c = normal, point
        self.force, self.travel, self.loss, self.unc = force, travel, loss_speed, uncertainty
        self.reset()

    def reset(self):
        self.contact = self.touched = self.free = self.found = False
        self.d_ref = 0.0 if self.c is not None else None
        self.d_prev = self.d_first = self.depth_last = self.k_contact = None
        self.d_touch = self.p_touch = None

    def depth(self, p):
        return sum((self.c[i] - p[i]) * self.n[i] for i in range(3))

    def step(self, p, pressing, dt, compliance, k_model, force_N, surface):
        was, self.contact = self.contact, pressing >= self.force
        if self.contact and not was:
            self.k_contact = None
        d = self.depth(p)
        self.depth_last = d
        if not self.contact:
            self.free = True
            if not self.found:
                self.d_touch = None
        else:
            self.d_ref, self.touched = d, True
            if self.d_first is None:
                self.d_first = d
            # the touch: a contact after free motion whose force then grows within the travel
            if self.free and not self.found:
                if self.d_touch is None or d > self.d_touch + self.travel:
                    self.d_touch, self.p_touch = d, pressing
                elif pressing >= self.p_touch + self.force:
                    self.found = True
                else:
                    self.p_touch = min(self.p_touch, pressing)
        # lost
        why, d_prev, self.d_prev = "kept", self.d_prev, d
        if not self.contact and self.d_ref is not None:
            beyond = d - self.d_ref
            if not self.touched and self.unc > self.travel:
                if beyond > self.unc + self.travel:
                    why = "searched"
            elif beyond > self.travel:
                why = "beyond"
            elif (self.touched and d_prev is not None and dt > 0 and beyond > 0.25 * self.travel
                  and (d - d_prev) / dt > self.loss):
                why = "advancing"
        # the force-depth limit: the series spring's equilibrium from the surface at d0
        if not (self.contact or self.touched):
            return why, None
        if surface is not None:
            d0 = surface
        elif not self.found or abs(self.d_touch) <= self.travel or self.unc <= 0.0:
            d0 = 0.0
        else:
            d0 = self.d_touch
        if self.contact:
            pen = d - d0
            k = max(k_model, pressing / pen) if pen > 1e-7 else math.inf
            self.k_contact = k if self.k_contact is None else max(self.k_contact, k)
        else:
            k = k_model if self.k_contact is None else max(self.k_contact, k_model)
        d_max = d0 + force_N * ((1.0 / k if k > 0 else math.inf) + compliance)
        return why, (d_max if math.isfinite(d_max) else None)


@pytest.mark.parametrize("surface_m", [0.0, -0.008])  # where modelled, or 8 mm early
@pytest.mark.parametrize("uncertainty", [0.0, 0.01])
def test_one_call_step_is_the_python_reference(uncertainty, surface_m):
    """The compiled per-sample call against the plain-Python rules: the same contact state,
    the same loss (which rule), the same depth limit (to rounding), over a random approach,
    touch, press, bounce and loss, with and without an identified surface."""
    rng = np.random.default_rng(7)
    a = sup(uncertainty_m=uncertainty)
    ref = _PythonSupervisor(N, C, 0.3, 0.002, 0.005, uncertainty)

    def rule(why):  # which rule a sentence names
        if why is None:
            return "kept"
        return ("searched" if "searched to" in why else "advancing" if "while advancing" in why
                else "beyond")

    d, seen = surface_m - 0.004, set()
    for _ in range(3000):
        d += rng.normal(0.0002, 0.0008)
        pressing = max(0.0, 800.0 * (d - surface_m) + rng.normal(0.0, 0.2)) * (
            rng.random() < 0.9)
        p, dt = at(d), 0.01 * rng.choice([1.0, 2.0])
        args = (1e-4 * rng.random(), float(rng.choice([500.0, np.inf])), 10.0,
                None if rng.random() < 0.7 else 0.0005)
        why, cap = a.step(p, pressing, dt, *args)
        why_ref, d_max = ref.step(p, pressing, dt, *args)
        assert rule(why) == why_ref
        assert (a.in_contact, a.touched) == (ref.contact, ref.touched)
        assert a.depth_last == pytest.approx(ref.depth_last, rel=1e-12, abs=1e-15)
        assert (a.d_ref is None) == (ref.d_ref is None)
        assert (cap is None) == (d_max is None)
        if cap is not None:
            want = a.no_deeper_than(d_max)
            np.testing.assert_allclose(cap.b, want.b, rtol=1e-12, atol=1e-15)
        seen.add(why_ref)
        seen.add("capped" if cap is not None else "free")
        assert a.touch_confirmed == ref.found
        if why is not None and rng.random() < 0.2:
            a.reset(), ref.reset()
            d = surface_m - 0.004
    assert {"kept", "capped", "free"} <= seen and len(seen) >= 4, seen


def test_state_flags_are_booleans_not_floats():
    """Contact, touched, free motion seen and the touch confirmed live in a bool array (the
    depths in the float one): a flag is never a float compared with 0.0."""
    s = sup()
    assert s._f.dtype == np.bool_ and s._f.shape == (4,)
    assert not s.in_contact and not s.touched
    s.observe(at(0.001), 2.0)
    assert s._f.tolist() == [True, True, False, False]
    assert s.in_contact is True and s.touched is True
    s.observe(at(0.001), 0.0)
    assert s._f.tolist() == [False, True, True, False]
    s.reset()
    assert s._f.tolist() == [False] * 4 and s.d_ref == 0.0


def test_noise_std_sees_noise_not_a_ramp_an_offset_or_a_contact_onset():
    """noise_std: the white noise's std from the median absolute second difference; a force
    ramp, an offset and one step (a contact's onset) leave it where the noise alone puts it."""
    rng = np.random.default_rng(7)
    noise = 0.2 * rng.standard_normal(3000)
    assert noise_std(noise) == pytest.approx(0.2, rel=0.05)
    t = np.arange(3000) * 0.01
    ramp = np.clip(13.0 * (t - 5.0), 0.0, 6.5)  # 0 -> 6.5 N at 13 N/s, with a kink each end
    assert noise_std(noise + ramp + 0.5) == pytest.approx(noise_std(noise), rel=0.02)
    step = np.where(t > 10.0, 2.0, 0.0)
    assert noise_std(noise + step) == pytest.approx(noise_std(noise), rel=0.02)
    assert noise_std(np.zeros(30)) == 0.0
    with pytest.raises(ValueError, match="at least 3 samples"):
        noise_std([0.0, 1.0])
