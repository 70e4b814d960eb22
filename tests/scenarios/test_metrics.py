import json
import math

import numpy as np
import pytest

from mpic.robot import panda as panda_data
from mpic.scenarios.config import (
    EnvironmentConfig,
    MetricsConfig,
    MPCConfig,
    ReferenceConfig,
    ScenarioConfig,
)
from mpic.scenarios.metrics import (
    CHALK_KEYS,
    COMMON_KEYS,
    FORCE_KEYS,
    SAFETY_KEYS,
    chalk_metrics,
    check_log,
    command_rates,
    common_metrics,
    compute_metrics,
    force_metrics,
    make_log,
    plane_basis,
    safety_metrics,
)

FOAM = ScenarioConfig(name="force-foam", duration=3.0)
SINE = ScenarioConfig(name="force-sine", duration=4.0, reference=ReferenceConfig(kind="force_sine"))
DT = 1e-3  # fine sampling: sampled extremes match the analytic ones closely


def _force_log(F_z, r_z, t, F_min=None, F_max=None):
    K = t.shape[0]
    F = np.zeros((K, 6))
    F[:, 2] = F_z
    R = np.zeros((K, 6))
    R[:, 2] = r_z
    kw = {}
    if F_min is not None:
        kw["F_min"] = F_min
    if F_max is not None:
        kw["F_max"] = F_max
    return make_log(t, 2, F_true=F, F_est=F + 0.01, F_ref=R, **kw)


def _first_order(t, tc, tau, r, offset=0.0):
    s = np.clip(t - tc, 0.0, None)
    return np.where(t >= tc, r * (1 - np.exp(-s / tau)) + offset * (1 - np.exp(-s / tau)), 0.0)


def test_first_order_rise_contact_settling_no_overshoot():
    t = np.arange(0.0, 3.0, DT)
    tc, tau, r = 0.5, 0.1, -2.0
    m = force_metrics(_force_log(_first_order(t, tc, tau, r), r, t), FOAM)
    # |F| = 2 (1 - exp(-s / tau)) > 0.1 N  <=>  s > tau ln(1 / 0.95)
    t_contact = tc + tau * math.log(1 / 0.95)
    assert m["contact_time_s"] == pytest.approx(t_contact, abs=DT)
    # |F - r| = 2 exp(-s / tau) <= 5 % of 2 N  <=>  s >= tau ln 20
    assert m["settling_time_after_contact_s"] == pytest.approx(
        tc + tau * math.log(20) - t_contact, abs=2 * DT
    )
    assert m["overshoot_pct"] == 0.0
    assert m["steady_state_error_N"] < 1e-6
    assert m["force_min_N"] == pytest.approx(r, abs=1e-6) and m["force_max_N"] == 0.0
    assert m["constraint_violation_N"] == 0.0
    assert m["notes"] == []


def test_steady_state_error_is_mean_abs_error_over_last_second():
    t = np.arange(0.0, 3.0, DT)
    F = _first_order(t, 0.5, 0.05, -2.0, offset=-0.013)
    m = force_metrics(_force_log(F, -2.0, t), FOAM)
    assert m["steady_state_error_N"] == pytest.approx(0.013, rel=1e-6)
    # an error only in the first two seconds does not count
    F2 = F.copy()
    F2[t > 2.0 - 1e-9] = -2.0  # the last 1000 rows
    assert force_metrics(_force_log(F2, -2.0, t), FOAM)["steady_state_error_N"] < 1e-12


@pytest.mark.parametrize("zeta", [0.3, 0.5, 0.7])
def test_second_order_overshoot_matches_the_analytic_value(zeta):
    t = np.arange(0.0, 4.0, DT)
    tc, wn, r = 0.5, 20.0, -2.0
    s = np.clip(t - tc, 0.0, None)
    wd = wn * math.sqrt(1 - zeta**2)
    step = 1 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / math.sqrt(1 - zeta**2)
                                         * np.sin(wd * s))
    m = force_metrics(_force_log(r * step, r, t), FOAM)
    expected = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m["overshoot_pct"] == pytest.approx(expected, abs=0.05)
    assert m["force_min_N"] == pytest.approx(r * (1 + expected / 100), abs=1e-3)


def test_overshoot_sign_follows_the_reference():
    t = np.arange(0.0, 2.0, 0.01)
    F = np.where(t >= 0.5, 5.5, 0.0)  # positive reference, 10 % beyond it
    F[-50:] = 5.0
    m = force_metrics(_force_log(F, 5.0, t), FOAM)
    assert m["overshoot_pct"] == pytest.approx(10.0)
    # a force that stays short of the reference has no overshoot
    m2 = force_metrics(_force_log(np.where(t >= 0.5, 4.0, 0.0), 5.0, t), FOAM)
    assert m2["overshoot_pct"] == 0.0
    assert m2["settling_time_after_contact_s"] is None
    assert any("never settled" in n for n in m2["notes"])


def test_settling_time_counts_the_last_exit_from_the_band():
    t = np.arange(0.0, 3.0, 0.01)
    F = np.where(t >= 0.5, -2.0, 0.0)
    F[(t > 0.9) & (t < 1.2)] = -2.5  # leaves the +-5 % band and comes back at 1.2 s
    m = force_metrics(_force_log(F, -2.0, t), FOAM)
    assert m["contact_time_s"] == pytest.approx(0.5)
    assert m["settling_time_after_contact_s"] == pytest.approx(1.2 - 0.5, abs=1e-9)
    assert m["overshoot_pct"] == pytest.approx(25.0)
    # a wider band ignores the excursion
    wide = ScenarioConfig(metrics=MetricsConfig(settle_band_pct=30.0))
    assert force_metrics(_force_log(F, -2.0, t), wide)["settling_time_after_contact_s"] == 0.0


def test_a_constant_force_task_is_judged_against_its_own_setpoint():
    """The setpoint of a constant-force task is the task's final value (the log's F_setpoint),
    not the last row of a reference a guarded approach delayed: a force that followed a
    delayed ramp only to -1.5 N of a -2 N task has not settled (without F_setpoint: the
    logged reference's last row, as before)."""
    t = np.arange(0.0, 3.0, 0.01)
    r = -1.5 * np.clip((t - 2.0) / 0.5, 0.0, 1.0)  # a delayed ramp, -1.5 N at the run's end
    F = r.copy()
    log = _force_log(F, r, t)
    assert force_metrics(log, FOAM)["settling_time_after_contact_s"] is not None
    log["F_setpoint"] = np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])
    m = force_metrics(log, FOAM)
    assert m["settling_time_after_contact_s"] is None and m["steady_state_error_N"] > 0.2
    assert any("never settled" in note for note in m["notes"])


def test_never_in_contact_gives_none_and_a_note():
    t = np.arange(0.0, 2.0, 0.01)
    m = force_metrics(_force_log(np.zeros_like(t) - 0.05, -2.0, t), FOAM)
    for k in ("contact_time_s", "settling_time_after_contact_s", "overshoot_pct",
              "rms_force_error_N"):
        assert m[k] is None
    assert m["steady_state_error_N"] == pytest.approx(1.95)
    assert any("never in contact" in n and "0.1 N" in n for n in m["notes"])
    json.dumps(m, allow_nan=False)


def test_sine_constraint_violation_and_rms_inside_the_box():
    t = np.arange(0.0, 4.0, 0.01)
    r = 5 * np.sin(np.pi * t + 0.1) - 7
    lo = np.array([-np.inf, -np.inf, -8.0, -np.inf, -np.inf, -np.inf])
    hi = np.full(6, np.inf)
    wiggle = 0.2 * (-1.0) ** np.arange(t.shape[0])
    F = np.maximum(r, -8.05) + wiggle
    m = force_metrics(_force_log(F, r, t, F_min=lo, F_max=hi), SINE)
    assert m["contact_time_s"] == 0.0
    clipped = r < -8.05
    assert m["constraint_violation_N"] == pytest.approx(
        np.max(-8.0 - (-8.05 + wiggle[clipped])), abs=1e-12)
    assert m["constraint_violation_N"] == pytest.approx(0.25)
    assert m["rms_force_error_N"] == pytest.approx(0.2)  # only where -8 <= r
    assert m["force_min_N"] == pytest.approx(-8.25)
    # held inside the box: no violation
    m2 = force_metrics(_force_log(np.maximum(r, -7.9), r, t, F_min=lo, F_max=hi), SINE)
    assert m2["constraint_violation_N"] == 0.0
    # the other components count too
    F6 = np.zeros((t.shape[0], 6))
    F6[:, 2] = np.maximum(r, -8.0)
    F6[10, 0] = 3.0
    log = make_log(t, 2, F_true=F6, F_ref=np.column_stack([np.zeros((t.size, 2)), r,
                                                           np.zeros((t.size, 3))]),
                   F_min=lo, F_max=np.array([1.0, np.inf, np.inf, np.inf, np.inf, np.inf]))
    assert force_metrics(log, FOAM)["constraint_violation_N"] == pytest.approx(2.0)


def test_sine_rms_compares_the_period_mean_force_with_the_period_mean_reference():
    # F_true is the mean over the control period before t (Measurement.F_ext_true): a force
    # that follows its reference exactly has no rms error against the reference averaged over
    # the same physics steps (F_ref_period, the runner's period_mean); against r(t) it showed
    # the half period's lag, 5 N * pi * 4.5 ms * |cos| (rms 0.05 N over a whole period)
    from mpic.scenarios.runner import period_mean

    def ref(times):
        out = np.zeros((times.shape[0], 6))
        out[:, 2] = 5 * np.sin(np.pi * times + 0.1) - 7
        return out

    t = np.arange(0.0, 4.0, 0.01)
    lo = np.array([-np.inf, -np.inf, -8.0, -np.inf, -np.inf, -np.inf])
    t_1k = (np.arange(t.size * 10) - 9) * 1e-3
    F_true = ref(t_1k).reshape(t.size, 10, 6).mean(1)  # the period mean of the exact force
    log = make_log(t, 2, F_true=F_true, F_ref=ref(t), F_min=lo)
    sine = ScenarioConfig(name="force-sine", duration=4.0, metrics=MetricsConfig(
        force_rms_from_s=0.5), reference=ReferenceConfig(kind="force_sine"))  # the registry's
    lagged = force_metrics(log, sine)["rms_force_error_N"]
    assert 0.045 < lagged < 0.06
    log["F_ref_period"] = period_mean(ref, t, 10, 1e-3)
    np.testing.assert_allclose(log["F_ref_period"][1:], F_true[1:], rtol=0, atol=1e-12)
    assert force_metrics(log, sine)["rms_force_error_N"] < 1e-12
    # a setpoint task keeps its setpoint
    log_foam = _force_log(np.full(t.size, -2.1), np.full(t.size, -2.0), t)
    log_foam["F_ref_period"] = np.zeros((t.size, 6))
    assert force_metrics(log_foam, FOAM)["rms_force_error_N"] == pytest.approx(0.1)


def _chalk_log(t, offset_mm=(3.0, 4.0), F=None, spike_mm=None):
    cfg = CHALK
    K = t.shape[0]
    ref = np.zeros((K, 3))
    ref[:, 0] = 0.5
    ref[:, 1:] = cfg.reference.path_at(t)
    pos = ref.copy()
    pos[:, 1] += offset_mm[0] / 1000
    pos[:, 2] += offset_mm[1] / 1000
    pos[t < cfg.metrics.settle_s, 1] += 0.05  # initial offset: excluded
    if spike_mm is not None:
        pos[-1, 2] += spike_mm / 1000
    Fx = np.full(K, 5.0) if F is None else F
    F6 = np.zeros((K, 6))
    F6[:, 0] = Fx
    Fr = np.zeros((K, 6))
    Fr[:, 0] = 5.0
    return make_log(t, 0, F_true=F6, F_est=F6, F_ref=Fr, tool_pos=pos, pos_ref=ref,
                    contact_normal=cfg.environment.normal)


CHALK = ScenarioConfig(
    name="chalk",
    environment=EnvironmentConfig(kind="board", point=(0.5, 0.0, 0.9), normal=(-1, 0, 0)),
    reference=ReferenceConfig(kind="lissajous"),
    mpc=MPCConfig(w_p=(0, 1e4, 1e4, 10, 10, 10), w_F=(0.5, 0, 0, 0, 0, 0)),
    duration=26.7,
)


def test_chalk_position_and_force_metrics():
    t = np.arange(0.0, 10.0, 0.01)
    m = chalk_metrics(_chalk_log(t), CHALK)
    assert m["position_rms_mm"] == pytest.approx(5.0)  # |(3, 4)| mm after settle_s
    assert m["position_max_mm"] == pytest.approx(5.0)
    assert m["force_mean_N"] == pytest.approx(5.0)
    assert m["force_rms_error_N"] == pytest.approx(0.0, abs=1e-12)
    assert m["contact_lost_s"] == 0.0 and m["contact_time_s"] == 0.0
    # one 10 mm spike (on top of the 4 mm in z: |(3, 14)| mm)
    m2 = chalk_metrics(_chalk_log(t, spike_mm=10.0), CHALK)
    n = np.count_nonzero(t >= 2.0)
    assert m2["position_max_mm"] == pytest.approx(math.hypot(3, 14))
    assert m2["position_rms_mm"] == pytest.approx(math.sqrt(((n - 1) * 25 + 205) / n))
    # alternating +-0.3 N around 5 N: mean 5, rms error 0.3
    F = 5.0 + 0.3 * (-1.0) ** np.arange(t.size)
    m3 = chalk_metrics(_chalk_log(t, F=F), CHALK)
    assert m3["force_mean_N"] == pytest.approx(5.0)
    assert m3["force_rms_error_N"] == pytest.approx(0.3)


def test_chalk_contact_lost_and_first_contact():
    t = np.arange(0.0, 10.0, 0.01)
    F = np.full(t.size, 5.0)
    F[:30] = 0.0  # approaching: not yet in contact
    F[400:437] = 0.2  # 37 samples below 0.5 N
    m = chalk_metrics(_chalk_log(t, F=F), CHALK)
    assert m["contact_time_s"] == pytest.approx(0.3)
    assert m["contact_lost_s"] == pytest.approx(0.37)
    m0 = chalk_metrics(_chalk_log(t, F=np.zeros(t.size)), CHALK)
    assert m0["contact_lost_s"] is None and m0["contact_time_s"] is None
    assert any("never in contact" in n for n in m0["notes"])
    # a run shorter than settle_s
    short = chalk_metrics(_chalk_log(np.arange(0.0, 1.0, 0.01)), CHALK)
    assert short["position_rms_mm"] is None
    assert any("settle_s" in n for n in short["notes"])


def test_common_metrics_timing_and_counts():
    t = np.arange(100) * 0.01
    solve = np.arange(1, 101) / 100.0  # 0.01 .. 1.00 ms
    fb = np.zeros(100, bool)
    fb[[3, 50, 99]] = True
    log = make_log(t, 2, solve_ms=solve, step_ms=solve + 0.5, fallback=fb,
                   clamped=np.arange(100) < 7)
    m = common_metrics(log)
    assert list(m) == list(COMMON_KEYS)
    assert m["solve_ms_median"] == pytest.approx(0.505)
    assert m["solve_ms_p99"] == pytest.approx(0.99 + 0.01 * 0.01)  # linear interp. at rank 98.01
    assert m["solve_ms_max"] == 1.0
    assert m["step_ms_max"] == 1.5
    assert m["fallbacks"] == 3 and m["clamped"] == 7
    assert m["duration_s"] == pytest.approx(1.0)
    # steps without a solve (NaN) are ignored
    s2 = solve.copy()
    s2[-1] = np.nan
    assert common_metrics(dict(log, solve_ms=s2))["solve_ms_max"] == pytest.approx(0.99)


def test_compute_metrics_dispatches_on_the_reference_kind():
    t = np.arange(0.0, 3.0, 0.01)
    mf = compute_metrics(_force_log(_first_order(t, 0.5, 0.1, -2.0), -2.0, t), FOAM)
    assert set(FORCE_KEYS) | set(COMMON_KEYS) <= set(mf)
    assert "position_rms_mm" not in mf and mf["scenario"] == "force-foam"
    mc = compute_metrics(_chalk_log(t), CHALK)
    assert set(CHALK_KEYS) | set(COMMON_KEYS) <= set(mc)
    assert set(SAFETY_KEYS) <= set(mc) and set(SAFETY_KEYS) <= set(mf)
    assert mc["force_peak_N"] is None  # these logs have no 1 kHz samples
    assert any("1 kHz" in n for n in mc["notes"])
    assert "overshoot_pct" not in mc
    json.dumps(mf, allow_nan=False)
    json.dumps(mc, allow_nan=False)


def test_bad_logs_are_rejected_naming_the_entry():
    t = np.arange(0.0, 1.0, 0.01)
    log = _force_log(np.zeros_like(t), -2.0, t)
    bad = dict(log)
    del bad["F_true"]
    with pytest.raises(ValueError, match="missing entry 'F_true'"):
        compute_metrics(bad, FOAM)
    with pytest.raises(ValueError, match=r"log\['F_ref'\]: expected shape \(100, 6\)"):
        compute_metrics(dict(log, F_ref=np.zeros((100, 3))), FOAM)
    with pytest.raises(ValueError, match="contact_axis"):
        check_log(dict(log, contact_axis=5))
    with pytest.raises(ValueError, match="cfg: expected a ScenarioConfig"):
        compute_metrics(log, {"name": "x"})
    with pytest.raises(ValueError, match="unknown log entries"):
        make_log(t, 2, F_tru=np.zeros((100, 6)))


def test_constant_force_task_is_judged_against_its_setpoint_not_the_ramp():
    """A force that runs ahead of a ramped reference but never passes the setpoint has no
    overshoot; settling counts from entering +-5 % of the setpoint."""
    t = np.arange(0.0, 2.0, 0.01)
    ramp = -2.0 * np.clip((t - 0.5) / 0.5, 0.0, 1.0)
    F = np.where(t >= 0.5, -2.0 * np.clip((t - 0.5) / 0.3, 0.0, 1.0), 0.0)  # ahead of the ramp
    log = _force_log(F, -2.0, t)
    log["F_ref"][:, 2] = ramp
    m = force_metrics(log, FOAM)
    assert m["overshoot_pct"] == 0.0
    # in contact (|F| > 0.1 N) from 0.52 s, within 5 % of -2 N from 0.79 s
    assert m["settling_time_after_contact_s"] == pytest.approx(0.27, abs=1e-9)


def _ramp_log(q0, q_targets, N=10, dt=1e-3, **kw):
    """A 1 kHz log of the linear ramp between 10 ms targets (the old plant's command)."""
    q_targets = np.asarray(q_targets, dtype=float)
    K = q_targets.shape[0]
    prev = np.vstack([q0, q_targets[:-1]])
    alpha = (np.arange(N) + 1.0) / N
    q1k = (prev[:, None, :] + alpha[None, :, None] * (q_targets - prev)[:, None, :]).reshape(-1, 7)
    t = np.arange(K) * N * dt
    return make_log(t, 2, q_d_1k=q1k, t_1k=(np.arange(K * N) + 1.0) * dt, q0=q0, **kw)


def test_command_rates_are_libfrankas_finite_differences_from_rest():
    q0 = np.zeros(2)
    q = np.array([[1e-6, 0.0], [3e-6, 0.0], [6e-6, 0.0]])
    dq, ddq, dddq = command_rates(q, q0, 1e-3)
    np.testing.assert_allclose(dq[:, 0], [1e-3, 2e-3, 3e-3])
    np.testing.assert_allclose(ddq[:, 0], [1.0, 1.0, 1.0])
    np.testing.assert_allclose(dddq[:, 0], [1000.0, 0.0, 0.0], atol=1e-9)
    assert np.all(dq[:, 1] == 0)


def test_rate_violations_count_samples_beyond_the_limits():
    q0 = panda_data.Q_READY
    # 10 ms targets moving joint 2 at a steady 0.1 rad/s from rest: the linear ramp steps the
    # velocity from 0 to 0.1 rad/s in 1 ms (100 rad/s^2 > 7.5, jerk 1e5 > 3750) once, at the
    # first sample; later boundaries are smooth
    K = 20
    q_t = q0 + np.outer(np.arange(1, K + 1) * 1e-3, np.eye(7)[1])
    m = safety_metrics(_ramp_log(q0, q_t))
    assert m["velocity_violations"] == 0
    assert m["accel_violations"] == 1
    assert m["jerk_violations"] == 2  # the jump in acceleration up, then down
    # a velocity beyond 2.175 rad/s: every sample of the fast period
    q_t2 = q_t.copy()
    q_t2[10:] += np.eye(7)[1] * 0.03  # +3 mrad/ms in one period
    m2 = safety_metrics(_ramp_log(q0, q_t2))
    assert m2["velocity_violations"] == 10
    # the log's own limits are used (the Panda's by default)
    lax = _ramp_log(q0, q_t, ddq_max=np.full(7, 1e3), dddq_max=np.full(7, 1e6))
    m3 = safety_metrics(lax)
    assert m3["accel_violations"] == 0 and m3["jerk_violations"] == 0
    assert m["stream_limited"] == 0
    assert safety_metrics(_ramp_log(q0, q_t, limited=np.arange(K) < 3))["stream_limited"] == 3


def test_force_peak_is_the_largest_normal_force_at_1khz():
    K, N = 30, 10
    F = np.zeros((K * N, 6))
    F[:, 2] = -2.0
    F[137, 2] = -9.5  # a 1 ms impact the 10 ms mean (-2.75 N) hides
    F[:, 0] = 50.0  # tangential: not along the normal
    log = make_log(np.arange(K) * 0.01, 2, F_true_1k=F, q_d_1k=np.zeros((K * N, 7)))
    np.testing.assert_array_equal(log["contact_normal"], [0.0, 0.0, 1.0])
    assert log["t_1k"].shape == (K * N,)
    assert log["t_1k"][1] - log["t_1k"][0] == pytest.approx(1e-3)
    m = safety_metrics(log)
    assert m["force_peak_N"] == pytest.approx(9.5)
    # a tilted normal projects
    n = np.array([1.0, 0.0, -1.0]) / np.sqrt(2)
    assert safety_metrics(dict(log, contact_normal=n))["force_peak_N"] == pytest.approx(
        (50.0 + 9.5) / np.sqrt(2))


def test_1khz_entries_must_share_one_length():
    t = np.arange(10) * 0.01
    log = make_log(t, 2, q_d_1k=np.zeros((100, 7)))
    assert log["F_true_1k"].shape == (100, 6)
    check_log(log)
    with pytest.raises(ValueError, match=r"log\['F_true_1k'\]: expected shape \(100, 6\)"):
        check_log(dict(log, F_true_1k=np.zeros((99, 6))))
    with pytest.raises(ValueError, match="t_1k"):
        check_log({k: v for k, v in log.items() if k != "t_1k"})
    empty = make_log(t, 2)
    assert empty["t_1k"].shape == (0,) and empty["q_d_1k"].shape == (0, 7)
    np.testing.assert_array_equal(empty["ddq_max"], panda_data.DDQ_MAX)


def test_inplane_drift_counts_only_motion_in_the_plane_after_contact():
    t = np.arange(0.0, 2.0, 0.01)
    a = np.radians(15.0)
    n = np.array([0.0, -np.sin(a), np.cos(a)])
    inplane = np.array([1.0, 0.0, 0.0])
    F = np.zeros((t.size, 6))
    F[t >= 0.5, :3] = -2.0 * n
    pos = np.zeros((t.size, 3))
    pos[:, :] += np.outer(np.where(t < 0.5, 0.02 * (0.5 - t), 0.0), n)  # approach, then press
    pos[t >= 0.5] -= np.outer(0.003 * (t[t >= 0.5] - 0.5), n)  # 4.5 mm into the foam
    pos[t < 0.5] += 0.01 * inplane  # 10 mm in the plane before contact: not counted
    pos[t >= 1.0] += 0.0007 * inplane  # 0.7 mm in the plane after contact
    log = make_log(t, 2, F_true=F, F_ref=F, tool_pos=pos, contact_normal=n)
    m = force_metrics(log, FOAM)
    assert m["contact_time_s"] == pytest.approx(0.5)
    assert m["drift_inplane_mm"] == pytest.approx(0.7, abs=1e-9)


def _rotation_about(axis, angle):
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (-1.0, 0.0, 0.0),
                                    (0.3, -0.2, 0.9), (-0.8, 0.5, 0.1)])
def test_plane_basis_is_orthonormal_and_normal_to_the_normal(normal):
    n = np.asarray(normal) / np.linalg.norm(normal)
    B = plane_basis(normal)
    assert np.allclose(B @ B.T, np.eye(2), atol=1e-14)
    assert np.allclose(B @ n, 0.0, atol=1e-14)
    if np.count_nonzero(n) == 1:  # a world axis: exactly the other two world axes
        a = int(np.argmax(np.abs(n)))
        assert np.array_equal(B, np.eye(3)[[k for k in range(3) if k != a]])


@pytest.mark.parametrize("tilt_deg", [5.0, 15.0, 40.0])
def test_force_metrics_follow_the_contact_normal_not_the_nearest_axis(tilt_deg):
    """A tilted surface: the force along the normal tracks -2 N exactly, while its world z
    component is only cos(tilt) of it; the metrics are those of the normal force."""
    t = np.arange(0.0, 3.0, DT)
    n = _rotation_about((1.0, 0.0, 0.0), math.radians(tilt_deg)) @ np.array([0.0, 0.0, 1.0])
    f = _first_order(t, 0.5, 0.05, -2.0)  # along n
    log = make_log(t, 2, F_true=np.outer(f, np.r_[n, np.zeros(3)]),
                   F_ref=np.outer(np.full(t.size, -2.0), np.r_[n, np.zeros(3)]),
                   contact_normal=n)
    m = force_metrics(log, FOAM)
    axis_aligned = force_metrics(_force_log(f, np.full(t.size, -2.0), t), FOAM)
    for key in ("contact_time_s", "settling_time_after_contact_s", "overshoot_pct",
                "steady_state_error_N", "force_min_N", "rms_force_error_N"):
        assert m[key] == pytest.approx(axis_aligned[key], abs=1e-9), key
    assert m["steady_state_error_N"] < 1e-6  # the world z component would be off by 2(1-cos)
    assert 2.0 * (1 - math.cos(math.radians(tilt_deg))) > 7e-3


def test_chalk_metrics_on_a_tilted_board_measure_the_in_plane_error_and_the_force_into_it():
    t = np.arange(0.0, 10.0, 0.01)
    base = _chalk_log(t)
    R = _rotation_about((0.0, 0.0, 1.0), math.radians(20.0))
    n = R @ np.array([-1.0, 0.0, 0.0])
    c = np.array([0.5, 0.0, 0.9])
    log = dict(base, contact_normal=n, tool_pos=(base["tool_pos"] - c) @ R.T + c,
               pos_ref=(base["pos_ref"] - c) @ R.T + c)
    for key in ("F_true", "F_est", "F_ref"):
        F = np.array(base[key])
        F[:, :3] = F[:, :3] @ R.T
        log[key] = F
    # an error along the normal (the tool 2 mm off the board) is not a path error
    log["tool_pos"] = log["tool_pos"] + 0.002 * n
    m = chalk_metrics(log, CHALK)
    assert m["position_rms_mm"] == pytest.approx(5.0)
    assert m["force_mean_N"] == pytest.approx(5.0)
    assert m["force_rms_error_N"] == pytest.approx(0.0, abs=1e-12)


def test_logs_of_another_arm_have_its_number_of_joints():
    t = np.arange(0.0, 1.0, 0.01)
    q = np.zeros((t.size, 6))
    with pytest.raises(ValueError, match="dq_max: expected the robot's limits"):
        make_log(t, 2, q=q)
    log = make_log(t, 2, q=q, q_d=q, dq_max=np.ones(6), ddq_max=np.ones(6),
                   dddq_max=np.ones(6))
    assert check_log(log) == t.size and log["q0"].shape == (6,)
    with pytest.raises(ValueError, match=r"log\['q_d'\]: expected shape \(100, 6\)"):
        check_log(dict(log, q_d=np.zeros((t.size, 7))))
    with pytest.raises(ValueError, match="contact_normal"):
        check_log(dict(log, contact_normal=np.zeros(3)))
