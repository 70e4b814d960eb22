"""The measurement plausibility guard: each detector fires on its fault, names the bad value, and
lets a plausible measurement through."""

import numpy as np
import pytest

from mpic.estimation.plausibility import MeasurementFault, MeasurementGuard, PlausibilityLimits
from mpic.robot.chain import panda
from mpic.robot.panda import Q_READY

CHAIN = panda()
DT = 0.01
F_CONTACT = np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])


def guard(**kw) -> MeasurementGuard:
    return MeasurementGuard(CHAIN.q_min, CHAIN.q_max, CHAIN.dq_max, PlausibilityLimits(**kw))


def settle(g: MeasurementGuard, F=F_CONTACT, k: int = 5) -> float:
    for i in range(k):
        assert g.check(i * DT, Q_READY, F, np.zeros(7)).accepted
    return (k - 1) * DT


def test_plausible_samples_pass():
    g = guard()
    t = settle(g)
    q = Q_READY + 0.01  # 1 rad/s on every joint: within the velocity limits
    v = g.check(t + DT, q, F_CONTACT + 0.5, np.full(7, 1.0))
    assert v.accepted and v.fault is None and v.reason is None


@pytest.mark.parametrize("where", ["t", "q", "F", "dq"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite(where, bad):
    g = guard()
    t = settle(g)
    args = {"t": t + DT, "q": Q_READY.copy(), "F": F_CONTACT.copy(), "dq": np.zeros(7)}
    if where == "t":
        args["t"] = bad
    else:
        args[where][1 if where != "F" else 2] = bad
    v = g.check(args["t"], args["q"], args["F"], args["dq"])
    assert not v.accepted and v.fault is MeasurementFault.NONFINITE


def test_stale_timestamp():
    g = guard()
    t = settle(g)
    v = g.check(t, Q_READY, F_CONTACT, None)
    assert not v.accepted and v.fault is MeasurementFault.STALE and f"{t:.6f}" in v.reason
    assert g.check(t + DT, Q_READY, F_CONTACT, None).accepted


def test_joint_outside_range_names_the_joint():
    g = guard()
    q = Q_READY.copy()
    q[3] = CHAIN.q_max[3] + 0.05
    v = g.check(0.0, q, F_CONTACT, None)
    assert not v.accepted and v.fault is MeasurementFault.JOINTS and "q[3]" in v.reason


def test_joint_glitch_rejected_then_next_good_sample_accepted():
    g = guard()
    t = settle(g)
    q = Q_READY.copy()
    q[1] += 0.2  # in 10 ms: 20 rad/s
    v = g.check(t + DT, q, F_CONTACT, None)
    assert not v.accepted and v.fault is MeasurementFault.JOINTS and "q[1]" in v.reason
    assert g.check(t + 2 * DT, Q_READY, F_CONTACT, None).accepted


def test_joint_velocity_beyond_the_joint():
    g = guard()
    dq = np.zeros(7)
    dq[5] = 2.0 * CHAIN.dq_max[5]
    v = g.check(0.0, Q_READY, F_CONTACT, dq)
    assert not v.accepted and "dq[5]" in v.reason


@pytest.mark.parametrize("axis", [0, 2])
@pytest.mark.parametrize("samples", [1, 2])
def test_force_spike_never_passes(axis, samples):
    g = guard()
    t = settle(g)
    for k in range(samples):
        F = F_CONTACT.copy()
        F[axis] += 100.0
        v = g.check(t + (k + 1) * DT, Q_READY, F, None)
        assert not v.accepted and v.fault is MeasurementFault.WRENCH
    assert g.check(t + (samples + 1) * DT, Q_READY, F_CONTACT, None).accepted


def test_range_check_names_the_range():
    g = guard(wrench_range_N=50.0)
    v = g.check(0.0, Q_READY, np.array([0, 0, -60.0, 0, 0, 0]), None)
    assert not v.accepted and "50 N" in v.reason


def test_moderate_jump_is_accepted_once_it_holds():
    """A real step of the contact force (an impact) is held back, then accepted after
    reacquire_s of steady readings."""
    g = guard(wrench_rate_N_per_s=100.0, reacquire_s=0.03)
    t = settle(g)
    F = np.array([0, 0, -10.0, 0, 0, 0])
    verdicts = [g.check(t + (k + 1) * DT, Q_READY, F, None).accepted for k in range(6)]
    assert verdicts == [False, False, False, True, True, True]


def test_exact_zero_dropout_in_contact_rejected_for_its_whole_length():
    g = guard()
    t = settle(g)
    for k in range(20):  # 200 ms
        v = g.check(t + (k + 1) * DT, Q_READY, np.zeros(6), None)
        assert not v.accepted and "dropout" in v.reason
    assert g.check(t + 21 * DT, Q_READY, F_CONTACT, None).accepted


def test_zero_wrench_out_of_contact_is_fine():
    """Without a force sensor a user may pass zeros: never a fault out of contact."""
    g = guard()
    for k in range(10):
        assert g.check(k * DT, Q_READY, np.zeros(6), None).accepted


def test_contact_that_really_vanishes_is_accepted():
    """2 N -> 0.05 N (a surface that gave way, read with noise): within the rate, accepted."""
    g = guard()
    t = settle(g)
    assert g.check(t + DT, Q_READY, np.array([0, 0, -0.05, 0, 0, 0]), None).accepted


def test_reset_forgets_history():
    g = guard()
    settle(g)
    g.reset()
    q = Q_READY + 0.3
    assert g.check(0.0, q, F_CONTACT, None).accepted


@pytest.mark.parametrize("kw", [{"q_tolerance_rad": -1}, {"wrench_range_N": 0},
                                {"reacquire_s": float("nan")}, {"joint_speed_factor": 0}])
def test_bad_limits_rejected(kw):
    name = next(iter(kw))
    with pytest.raises(ValueError, match=name):
        PlausibilityLimits(**kw)


class _PythonGuard:
    """The guard's rules as plain NumPy (the pre-compiled implementation, kept as the
    reference of the compiled check): the same verdict and sentence for every sample."""

    def __init__(self, limits: PlausibilityLimits):
        self.limits = lim = limits
        self._q_lo = CHAIN.q_min - lim.q_tolerance_rad
        self._q_hi = CHAIN.q_max + lim.q_tolerance_rad
        self._dq_max = CHAIN.dq_max * lim.joint_speed_factor
        self.t = self.t_accepted = self.q = self.F = self._F_raw = self._steady_since = None

    def check(self, t, q, F, dq):
        lim = self.limits
        if not (np.isfinite(t) and np.isfinite(q).all() and np.isfinite(F).all()
                and (dq is None or np.isfinite(dq).all())):
            return MeasurementFault.NONFINITE, None
        t_prev, self.t = self.t, t
        if t_prev is not None and t <= t_prev:
            return MeasurementFault.STALE, f"{t:.6f} s does not advance past {t_prev:.6f}"
        out = np.flatnonzero((q < self._q_lo) | (q > self._q_hi))
        if out.size:
            return MeasurementFault.JOINTS, f"q[{out[0]}] = {q[out[0]]:.4f} rad outside"
        if dq is not None:
            fast = np.flatnonzero(np.abs(dq) > self._dq_max)
            if fast.size:
                return MeasurementFault.JOINTS, f"dq[{fast[0]}] = {dq[fast[0]]:.3f} rad/s"
        if self.q is not None:
            elapsed = t - self.t_accepted
            allowed = self._dq_max * elapsed + lim.q_step_tolerance_rad
            jump = np.flatnonzero(np.abs(q - self.q) > allowed)
            if jump.size:
                i = jump[0]
                return MeasurementFault.JOINTS, (f"q[{i}] moved {q[i] - self.q[i]:+.4f} rad in "
                                                 f"{elapsed * 1e3:.1f} ms, more than the joint "
                                                 f"can ({allowed[i]:.4f} rad)")
        prev, self._F_raw = self._F_raw, F.copy()
        if prev is None or t_prev is None or (np.linalg.norm(F[:3] - prev[:3]) / (t - t_prev)
                                              > lim.wrench_rate_N_per_s):
            self._steady_since = t
        f_norm, m_norm = np.linalg.norm(F[:3]), np.linalg.norm(F[3:])
        if f_norm > lim.wrench_range_N or m_norm > lim.moment_range_Nm:
            return MeasurementFault.WRENCH, f"|F_ext| = {f_norm:.1f} N, {m_norm:.1f} N*m"
        if self.F is not None:
            if np.linalg.norm(self.F[:3]) > lim.contact_force_N and not F.any():
                return MeasurementFault.WRENCH, "dropout"
            elapsed = t - self.t_accepted
            step = np.linalg.norm(F[:3] - self.F[:3])
            steady = t - self._steady_since >= lim.reacquire_s - 1e-9
            if step > lim.wrench_rate_N_per_s * elapsed and not steady:
                return MeasurementFault.WRENCH, (f"F_ext jumped by {step:.2f} N in "
                                                 f"{elapsed * 1e3:.1f} ms")
        self.q, self.F, self.t_accepted = q.copy(), F.copy(), t
        return None, None


@pytest.mark.parametrize("seed", range(4))
def test_compiled_check_matches_the_rules_on_a_faulty_stream(seed):
    """A random stream with every kind of fault (NaN, stale and backward times, joints out of
    range, too fast or jumping, wrench spikes, steps, out-of-range values and exact-zero
    dropouts): the compiled guard gives the reference's verdict and sentence at every
    sample, and remembers the same accepted sample."""
    rng = np.random.default_rng(seed)
    limits = PlausibilityLimits(wrench_rate_N_per_s=300.0, reacquire_s=0.03)
    g, ref = guard(wrench_rate_N_per_s=300.0, reacquire_s=0.03), _PythonGuard(limits)
    t, q, F = 0.0, Q_READY.copy(), F_CONTACT.copy()
    seen = set()
    for _ in range(3000):
        t += DT * rng.choice([1.0, 1.0, 1.0, 0.0, -1.0, 0.5])
        q = np.clip(q + rng.normal(0.0, 0.003, 7), CHAIN.q_min, CHAIN.q_max)
        F = F + rng.normal(0.0, 0.3, 6) * (rng.random() < 0.8)
        ts, qs, Fs = t, q.copy(), F.copy()
        dq = rng.normal(0.0, 0.5, 7) if rng.random() < 0.5 else None
        fault = rng.integers(0, 12)
        if fault == 0:
            qs[rng.integers(7)] = np.nan
        elif fault == 1:
            Fs[rng.integers(6)] = np.inf
        elif fault == 2:
            qs[rng.integers(7)] += rng.choice([-1.0, 1.0]) * 0.3
        elif fault == 3:
            Fs[rng.integers(3)] += rng.normal(0.0, 30.0)
        elif fault == 4:
            Fs[:] = 0.0
        elif fault == 5:
            Fs[rng.integers(6)] = 200.0
        elif fault == 6 and dq is not None:
            dq[rng.integers(7)] = 5.0
        elif fault == 7:
            ts = np.nan
        if rng.random() < 0.01:
            F = F_CONTACT.copy()
        want_fault, want_text = ref.check(ts, qs, Fs, dq)
        v = g.check(ts, qs, Fs, dq)
        assert v.accepted == (want_fault is None)
        assert v.fault is want_fault
        if want_text is not None:
            assert want_text in v.reason
        seen.add(want_fault)
        if ref.q is not None:
            assert np.array_equal(g.q, ref.q) and np.array_equal(g.F, ref.F)
            assert g.t_accepted == ref.t_accepted
    assert seen == {None, *MeasurementFault}  # every verdict came up
