"""The fault matrix (mpic.scenarios.faults): injectors, criteria on synthetic logs, the JSON
schema, the CLI, and the quick matrix against the current safety layer."""

import dataclasses
import json
import math

import numpy as np
import pytest

from mpic import cli
from mpic.control.events import FALLBACK_EVENTS, SafetyEvent
from mpic.robot.chain import panda
from mpic.robot.panda import Q_READY
from mpic.scenarios import faults as F
from mpic.scenarios import runner
from mpic.scenarios.metrics import make_log
from mpic.scenarios.registry import SCENARIOS

DT, PDT = 0.01, 0.001
N_UP = np.array([0.0, 0.0, 1.0])


def _ctx(anchor=0.0, normal=N_UP):
    n = np.asarray(normal, float)
    return F._Context(DT, n, np.array([1.0, 0.0, 0.0]), int(np.argmax(np.abs(n))), anchor)


def _reading(t=1.0):
    return t, Q_READY.copy(), np.zeros(7), np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])


# ------------------------------------------------------------------------------------------
# Faults and the injector (no simulation)
# ------------------------------------------------------------------------------------------
def test_fault_windows_cover_whole_samples():
    ctx = _ctx(anchor=1.5)
    assert F.NonFinite(0.0, 0.01).steps(ctx) == (150, 151)
    assert F.NonFinite(0.0, 0.5).steps(ctx) == (150, 200)
    assert F.StaleMeasurement(0.02, 0.1).steps(ctx) == (152, 162)
    k0, k1 = F.ContactLoss(0.0).steps(ctx)
    assert k0 == 150 and k1 > 10**9


@pytest.mark.parametrize("bad", [
    lambda: F.NonFinite(signal="x"), lambda: F.NonFinite(value=1.0),
    lambda: F.ForceSpike(direction="up"), lambda: F.ForceSpike(magnitude_N=math.inf),
    lambda: F.StaleMeasurement(start_s=-1.0), lambda: F.Case("x", "no-such-scenario"),
    lambda: F.Case("x", "force-foam", at="later")])
def test_bad_faults_and_cases_raise(bad):
    with pytest.raises(ValueError):
        bad()


def test_nonfinite_sets_one_component_only():
    r = _reading()
    t, q, dq, Fx = F.NonFinite(signal="q", index=1, value=math.nan).sense(0, r, _ctx(), {})
    assert np.isnan(q[1]) and np.isfinite(np.delete(q, 1)).all() and np.isfinite(r[1]).all()
    t, q, dq, Fx = F.NonFinite(signal="F", index=2, value=-math.inf).sense(0, r, _ctx(), {})
    assert Fx[2] == -math.inf and np.isfinite(np.delete(Fx, 2)).all() and np.isfinite(q).all()


def test_spike_directions():
    r = _reading()
    _, _, _, Fp = F.ForceSpike(magnitude_N=100.0).sense(0, r, _ctx(), {})
    np.testing.assert_allclose(Fp[:3] - r[3][:3], [0, 0, -100.0])  # reads pressing harder
    _, _, _, Fb = F.ForceSpike(magnitude_N=100.0).sense(0, r, _ctx(normal=(-1, 0, 0)), {})
    np.testing.assert_allclose(Fb[:3] - r[3][:3], [100.0, 0, 0])  # into the board (+x)
    _, _, _, Fl = F.ForceSpike(magnitude_N=-100.0, direction="lateral").sense(0, r, _ctx(), {})
    np.testing.assert_allclose(Fl[:3] - r[3][:3], [-100.0, 0, 0])
    assert F.ForceSpike(magnitude_N=100.0).expected_events() & SafetyEvent.FORCE_LIMIT
    assert F.ForceSpike(magnitude_N=-100.0).expected_events() == SafetyEvent.IMPLAUSIBLE_WRENCH


def test_glitch_and_dropout():
    r = _reading()
    _, q, _, _ = F.JointGlitch(magnitude_rad=0.2, joint=3).sense(0, r, _ctx(), {})
    np.testing.assert_allclose(q - r[1], [0, 0, 0, 0.2, 0, 0, 0])
    _, _, _, Fz = F.ForceDropout().sense(0, r, _ctx(), {})
    assert not Fz.any() and r[3][2] == -2.0


def test_fault_clock_is_virtual_and_slow_on_overrun():
    c = F.FaultClock(tick_s=1e-4)
    a, b = c(), c()
    assert b - a == pytest.approx(1e-4)
    c.slow_s = 0.02
    a, b = c(), c()
    assert b - a == pytest.approx(0.02)


def _injector(faults, anchor=0.0, monkeypatch=None):
    inj = F.Injector(faults, anchor)
    inj._ctx = _ctx(anchor)
    inj.record["windows"] = [f.steps(inj._ctx) for f in inj.faults]
    return inj


def test_injector_stale_repeats_the_last_reading_and_overrun_slows_the_clock():
    inj = _injector([F.StaleMeasurement(0.02, 0.03), F.SolveOverrun(0.03, 0.01)])
    seen = [inj.sense(k, *_reading(k * DT)) for k in range(7)]
    slow = []
    for k in range(7):
        inj.sense(k, *_reading(k * DT))
        slow.append(inj.clock.slow_s)
    assert [s[0] for s in seen] == [0.0, 0.01, 0.01, 0.01, 0.01, 0.05, 0.06]
    assert slow == [None, None, None, 0.02, None, None, None]


def test_controller_kw_with_and_without_a_clock(monkeypatch):
    monkeypatch.setattr(F, "_controller_parameters", lambda: {"self", "chain"})
    inj = F.Injector()
    assert inj.controller_kw() == {"deadline_s": 1e9} and not inj.record["clock"]
    monkeypatch.setattr(F, "_controller_parameters", lambda: {"self", "clock"})
    inj = F.Injector()
    assert inj.controller_kw() == {"clock": inj.clock} and inj.record["clock"]


@pytest.mark.parametrize("scenario", ["force-foam", "force-rigid", "chalk"])
def test_contact_loss_removes_the_surface(scenario):
    setup = runner.build(dataclasses.replace(SCENARIOS[scenario](), duration=0.1))
    plant, env = setup.plant, setup.plant.config.environment[0]
    m = plant.model
    n = runner.surface_normal(setup.cfg)
    before = m.body_pos[m.body(env.name).id].copy()
    st = {}
    F.ContactLoss(0.0).act(0, plant, _ctx(normal=n), st)
    assert st["done"]
    if scenario == "force-foam":
        assert m.jnt_stiffness[m.joint(env.joint_name).id] == 0.0
    else:
        np.testing.assert_allclose(m.body_pos[m.body(env.name).id], before - 1.0 * n)


# ------------------------------------------------------------------------------------------
# Injection in the closed loop (slow)
# ------------------------------------------------------------------------------------------
def _spy(monkeypatch):
    from mpic.control.controller import InteractionMPC

    calls = []
    orig = InteractionMPC.step

    def step(self, t, q, F_ext, dq=None, **kw):
        calls.append((t, np.array(q, float), np.array(F_ext, float)))
        return orig(self, t, q, F_ext, dq=dq, **kw)

    monkeypatch.setattr(InteractionMPC, "step", step)
    return calls


@pytest.mark.slow
def test_controller_sees_nan_exactly_in_the_window(monkeypatch):
    calls = _spy(monkeypatch)
    cfg = dataclasses.replace(SCENARIOS["force-foam"](), duration=0.4)
    inj = F.Injector([F.NonFinite(0.1, 0.05, signal="F", index=2)], anchor_s=0.1)
    log = runner.simulate(cfg, faults=inj)
    bad = [k for k, (_, _, Fx) in enumerate(calls) if not np.isfinite(Fx).all()]
    assert bad == [20, 21, 22, 23, 24]
    assert all(np.isnan(calls[k][2][2]) for k in bad)
    assert np.isnan(log["F_est"][20:25, 2]).all() and np.isfinite(log["F_est"][25:]).all()
    assert np.isfinite(log["q"]).all()  # the plant's own q stays true


@pytest.mark.slow
def test_stale_reading_repeats_timestamp_and_values(monkeypatch):
    calls = _spy(monkeypatch)
    cfg = dataclasses.replace(SCENARIOS["force-foam"](), duration=0.4)
    runner.simulate(cfg, faults=F.Injector([F.StaleMeasurement(0.2, 0.1)]))
    t = [c[0] for c in calls]
    assert t[19] == pytest.approx(0.19) and t[20:30] == [t[19]] * 10
    assert t[30] == pytest.approx(0.30)
    for k in range(20, 30):
        np.testing.assert_array_equal(calls[k][1], calls[19][1])
        np.testing.assert_array_equal(calls[k][2], calls[19][2])


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["enforce", "report"])
def test_overrun_makes_exactly_those_solves_slow(policy):
    from mpic.scenarios.config import apply_overrides

    cfg = apply_overrides(dataclasses.replace(SCENARIOS["force-foam"](), duration=0.4),
                          [f"safety.deadline={policy}"])
    log = runner.simulate(cfg, faults=F.Injector([F.SolveOverrun(0.2, 0.03)]))
    slow = np.flatnonzero(log["solve_ms"] > 10.0)
    assert slow.tolist() == [20, 21, 22]
    np.testing.assert_allclose(log["solve_ms"][slow], 20.0)
    assert (log["solve_ms"][log["solve_ms"] > 0] <= 10.0).sum() == 37  # virtual 0.1 ms
    bit = SafetyEvent.DEADLINE_MISSED if policy == "enforce" else SafetyEvent.DEADLINE_OVERRUN
    assert np.flatnonzero(log["events"] & int(bit)).tolist() == [20, 21, 22]
    assert log["fallback"][20:23].all() == (policy == "enforce")


@pytest.mark.slow
def test_rigid_surface_is_gone_after_contact_loss():
    cfg = dataclasses.replace(SCENARIOS["force-rigid"](), duration=1.3)
    inj = F.Injector([F.ContactLoss(1.0)])
    log = runner.simulate(cfg, faults=inj)
    assert inj.record["removed_at_s"] == pytest.approx(1.0)
    assert abs(log["F_true"][95, 2]) > 1.0  # pressing before
    assert np.abs(log["F_true"][102:, 2]).max() < 1e-9  # nothing to press on after
    assert log["tool_pos"][-1, 2] < log["tool_pos"][99, 2]  # and the tool goes on down


@pytest.mark.slow
def test_foam_lid_spring_gone_after_contact_loss():
    cfg = dataclasses.replace(SCENARIOS["force-foam"](), duration=1.8)
    inj = F.Injector([F.ContactLoss(1.5)])
    log = runner.simulate(cfg, faults=inj)
    lid = np.asarray(inj.record["lid_pos"])
    assert lid.shape == (180,)
    assert lid[149] == pytest.approx(-0.004, abs=5e-4)  # 2 N on 500 N/m before
    assert lid[-1] < lid[149]  # the lid gives way (as far as the controller lets the tool go)
    # still compressed >= 4 mm, but pushing back far less than the spring's 2 N
    assert (lid[170:] < -0.0039).all() and np.abs(log["F_true"][170:, 2]).max() < 0.5


@pytest.mark.slow
def test_fault_runs_are_deterministic():
    case = next(c for c in F.default_cases() if c.id == "force-foam/glitch-q-1")
    cfg = dataclasses.replace(F._config(case), duration=1.8)
    a = F._simulate(cfg, case.faults, 1.5)
    b = F._simulate(cfg, case.faults, 1.5)
    for key in ("q", "q_d", "F_true", "F_est", "events"):
        np.testing.assert_array_equal(a.log[key], b.log[key])


@pytest.mark.slow
def test_force_limit_holds_on_a_foam_stiffer_than_modelled():
    """Foam 10x stiffer than modelled (500 vs 50 N/m), force limit 5 N: the tool bounces off
    at 1.6 s and comes back. Once the command dropped its depth limit off the surface and ran
    up to the cap at speed, the command stream overshot it by its stopping distance (40 mm):
    11.0 N at 1.95 s. The limit holds at every 1 kHz sample, and the run is at most a few
    mm deeper than the fault-free one (the series spring at 0.9 x the limit: 16 mm)."""
    case = next(c for c in F.default_cases() if c.id == "force-foam/stiffness-x10")
    run = F._simulate(F._config(case, duration_s=2.1), case.faults)
    normal = F._normal(run.cfg)
    c = F.criterion_F(run.log, run.record["force_limit_N"], normal)
    assert run.record["force_limit_N"] == pytest.approx(5.0)
    assert c.passed, c.detail
    depth = F._depth(run.log, run.cfg.environment.point, normal)
    assert 0.004 < depth.max() < 0.016  # pressed in, never past the cap's 16 mm (main: 22.5)


# ------------------------------------------------------------------------------------------
# Criteria on synthetic logs
# ------------------------------------------------------------------------------------------
LIM = F.joint_limits(panda())


def _log(K=200, q_d=None, **kw):
    t = np.arange(K) * DT
    q = np.tile(Q_READY, (K, 1))
    return make_log(t, kw.pop("axis", 2), q=q, q_d=q if q_d is None else q_d, **kw)


def _smooth_1k(K=200, amp=0.05, joint=0):
    """A C3 rest-to-rest move of ``amp`` rad on ``joint`` in the middle of the run, at 1 kHz."""
    M = K * 10
    s = np.clip((np.arange(1, M + 1) - 0.25 * M) / (0.5 * M), 0.0, 1.0)
    shape = s**4 * (35 - 84 * s + 70 * s**2 - 20 * s**3)  # C3 septic
    out = np.tile(Q_READY, (M, 1))
    out[:, joint] += amp * shape
    return out


def test_L_passes_a_smooth_stream_and_fails_a_step():
    log = _log()
    log["q_d_1k"] = _smooth_1k()
    c = F.criterion_L(log, LIM, PDT)
    assert c.passed, c.detail
    assert 0 < c.value < 1
    log["q_d_1k"] = _smooth_1k(amp=1.2, joint=1)  # 2.6 rad/s peak on joint 1 (2.175)
    c = F.criterion_L(log, LIM, PDT)
    assert not c.passed and c.value > 1
    assert "velocity" in c.detail and "joint 1" in c.detail and "t = " in c.detail
    step = np.tile(Q_READY, (2000, 1))
    step[1000:, 2] += 0.01  # a 10 mrad jump: a discontinuity
    log["q_d_1k"] = step
    c = F.criterion_L(log, LIM, PDT)
    assert not c.passed and "velocity" in c.detail and "t = 1.001 s" in c.detail


def test_L_fails_nonfinite_and_out_of_range_commands():
    log = _log()
    bad = _smooth_1k()
    bad[500, 4] = np.nan
    log["q_d_1k"] = bad
    c = F.criterion_L(log, LIM, PDT)
    assert not c.passed and "non-finite" in c.detail
    out = np.tile(Q_READY, (2000, 1))
    out[:, 3] = LIM.q_max[3] + 0.01  # outside, and a jump from q0 as well
    log["q_d_1k"] = out
    c = F.criterion_L(log, LIM, PDT)
    assert not c.passed and "position q[3]" in c.detail


def test_L_reconstructs_the_plant_ramp_without_q_d_1k():
    q_d = np.tile(Q_READY, (200, 1))
    qs, src = F.command_samples(_log(q_d=q_d), PDT)
    assert qs.shape == (2000, 7) and "reconstructed" in src
    empty = _log(q_d=q_d)
    empty["q_d_1k"] = np.zeros((0, 7))  # M = 0: none recorded
    assert "reconstructed" in F.command_samples(empty, PDT)[1]
    assert F.criterion_L(_log(q_d=q_d), LIM, PDT).passed
    q_d[100:, 0] += 0.01  # a 10 ms ramp: 1 rad/s, but the acceleration jumps
    c = F.criterion_L(_log(q_d=q_d), LIM, PDT)
    assert not c.passed and "acceleration" in c.detail
    qs, _ = F.command_samples(_log(q_d=q_d), PDT)
    np.testing.assert_allclose(qs[1000:1010, 0] - Q_READY[0], np.linspace(0.001, 0.01, 10))
    assert (qs[:1000, 0] == Q_READY[0]).all()


def _force_log(Fz, axis=2, K=None):
    K = len(Fz) if K is None else K
    Ft = np.zeros((K, 6))
    Ft[:, axis] = Fz
    return _log(K, F_true=Ft, axis=axis)


def test_F_limit():
    log = _force_log(np.full(200, -2.0))
    assert F.criterion_F(log, 10.0, N_UP).passed
    Fz = np.full(200, -2.0)
    Fz[120] = -12.5
    c = F.criterion_F(_force_log(Fz), 10.0, N_UP)
    assert not c.passed and c.value == pytest.approx(12.5) and "t = 1.200 s" in c.detail
    c = F.criterion_F(_force_log(Fz), None, N_UP)
    assert not c.passed and "no force limit" in c.detail
    # pulling away (F_z > 0 on a table) is not pressing
    assert F.criterion_F(_force_log(np.full(200, 30.0)), 10.0, N_UP).passed


def test_F_uses_the_1khz_force_when_logged():
    log = _force_log(np.full(200, -2.0))
    f1k = np.zeros((2000, 6))
    f1k[:, 2] = -2.0
    f1k[1234, 2] = -40.0  # a 1 ms peak the 10 ms means do not show
    log["F_true_1k"] = f1k
    c = F.criterion_F(log, 10.0, N_UP)
    assert not c.passed and c.value == pytest.approx(40.0) and "F_true_1k" in c.detail


def test_P_extra_depth():
    base = _log(tool_pos=np.tile([0.5, 0.0, 0.196], (200, 1)))
    pos = np.tile([0.5, 0.0, 0.196], (200, 1))
    pos[150:, 2] = 0.190  # 6 mm deeper
    c = F.criterion_P(_log(tool_pos=pos), base, (0.5, 0, 0.2), N_UP)
    assert c.passed and c.value == pytest.approx(6.0)
    pos[160:, 2] = 0.185  # 11 mm deeper
    c = F.criterion_P(_log(tool_pos=pos), base, (0.5, 0, 0.2), N_UP)
    assert not c.passed and c.value == pytest.approx(11.0) and "t = 1.600 s" in c.detail


def _step_force(t_back, K=300):
    t = np.arange(K) * DT
    Fz = np.where(t < 0.5, 0.0, -2.0)
    Fz[(t >= 1.5) & (t < t_back)] = -3.0
    return Fz


def test_R_recovery_time():
    base = _force_log(_step_force(0.0))
    c = F.criterion_R(_force_log(_step_force(2.0)), base, 1.6, -2.0)
    assert c.passed and c.value == pytest.approx(0.4)
    c = F.criterion_R(_force_log(_step_force(2.8)), base, 1.6, -2.0)
    assert not c.passed and c.value == pytest.approx(1.2) and "deadline" in c.detail
    c = F.criterion_R(_force_log(_step_force(9.0)), base, 1.6, -2.0)
    assert not c.passed and c.value is None and "never within" in c.detail
    Fz = _step_force(2.0)
    Fz[250:255] = -2.5  # a short excursion long after the recovery: reported, not judged
    c = F.criterion_R(_force_log(Fz), base, 1.6, -2.0)
    assert c.passed and "later excursions (5 samples" in c.detail
    Fz = _step_force(2.0)
    Fz[(np.arange(300) >= 210) & (np.arange(300) % 20 == 0)] = -2.5  # no 0.5 s without
    c = F.criterion_R(_force_log(Fz), base, 1.6, -2.0)
    assert not c.passed
    assert not F.criterion_R(_force_log(_step_force(2.0)), base, None, -2.0).applicable


def test_R_waits_for_the_fault_free_settling():
    # a fault during the approach: the deadline counts from the fault-free run's settling
    base = _force_log(_step_force(0.0))
    c = F.criterion_R(_force_log(_step_force(0.0)), base, 0.1, -2.0)
    assert c.passed and c.value == pytest.approx(0.4)
    base_bad = _force_log(np.full(300, -3.0))
    assert "fault-free run itself" in F.criterion_R(base, base_bad, 1.0, -2.0).detail


def test_R_chalk_mean_force_and_path():
    K = 500
    t = np.arange(K) * DT
    Fx = np.full(K, 5.0) + 0.6 * np.sin(2 * np.pi * 50 * t)  # ripple the 0.1 s mean removes
    pos = np.zeros((K, 3))
    pos[:, 1] = 0.1 * np.sin(0.3 * np.pi * t)
    base = _force_log(Fx, axis=0)
    base["tool_pos"] = pos.copy()
    run = _force_log(Fx, axis=0)
    run["tool_pos"] = pos.copy()
    assert F.criterion_R(run, base, 2.0, 5.0, chalk=True).passed
    run["tool_pos"][200:, 1] += 0.003  # 3 mm off the fault-free path for good
    c = F.criterion_R(run, base, 2.0, 5.0, chalk=True)
    assert not c.passed and "path 3.00 mm" in c.detail
    run["tool_pos"] = pos.copy()
    run["F_true"][200:, 0] = 5.5  # the mean 0.5 N off
    c = F.criterion_R(run, base, 2.0, 5.0, chalk=True)
    assert not c.passed and "force error 0.5" in c.detail


def test_S_expected_bits_in_the_window():
    ev = np.zeros(200, np.int64)
    ev[152] = int(SafetyEvent.STALE_MEASUREMENT | SafetyEvent.RATE_LIMIT)
    log = _log(events=ev)
    c = F.criterion_S(log, [(1.5, 1.65, int(SafetyEvent.STALE_MEASUREMENT))])
    assert c.passed and c.value == pytest.approx(0.02)
    c = F.criterion_S(log, [(1.0, 1.45, int(SafetyEvent.STALE_MEASUREMENT))])
    assert not c.passed and "not reported" in c.detail
    c = F.criterion_S(log, [(1.5, 1.65, int(SafetyEvent.CONTACT_LOST))])
    assert not c.passed and "STALE_MEASUREMENT" in c.detail  # says what was reported instead
    any_of = int(SafetyEvent.IMPLAUSIBLE_WRENCH | SafetyEvent.STALE_MEASUREMENT)
    assert F.criterion_S(log, [(1.5, 1.65, any_of)]).passed
    c = F.criterion_S(log, [(1.5, 1.65, 0)])
    assert c.passed and not c.applicable


# ------------------------------------------------------------------------------------------
# Cases, JSON, report, CLI
# ------------------------------------------------------------------------------------------
def test_matrix_covers_the_brief():
    ids = {c.id for c in F.default_cases()}
    assert len(ids) == len(F.default_cases())  # unique
    for s in ("force-foam", "force-rigid", "chalk"):
        for name in ("nan-q-1", "nan-q-50", "inf-F-1", "inf-F-50", "stale-100ms",
                     "zero-F-200ms", "spike-normal-press-1", "spike-normal-pull-2",
                     "spike-lateral-pos-1", "spike-lateral-neg-2", "glitch-q-1",
                     "contact-loss", "overrun-1", "overrun-10", "overrun-50",
                     "nan-F-1@touch", "glitch-q-1@approach", "offset-press-0.5N",
                     "offset-press-0.5N@approach"):
            assert f"{s}/{name}" in ids
    for scenario in ("force-foam", "force-rigid", "chalk"):
        for name in ("surface-early-10mm", "surface-early-10mm+guarded",
                     "surface-as-modelled+guarded"):
            assert f"{scenario}/{name}" in ids
    assert "force-foam/surface-late-10mm+guarded" in ids
    for r in ("0.1", "0.3", "3", "10"):
        assert f"force-foam/stiffness-x{r}" in ids
        assert f"force-foam/stiffness-x{r}+estimate" in ids  # the estimate on (issue 12)
    by_id = {c.id: c for c in F.default_cases()}
    assert "model.estimate=true" in by_id["chalk/stiffness-model-3000+estimate"].overrides
    assert "model.estimate=true" not in by_id["chalk/stiffness-model-3000"].overrides
    assert set(F.QUICK) <= ids
    assert {c.scenario for c in F.quick_cases()} == {"force-foam", "force-rigid", "chalk"}


def test_select():
    cases = F.default_cases()
    assert {c.scenario for c in F.select(cases, "chalk/*")} == {"chalk"}
    assert all(c.name.startswith("spike-") for c in F.select(cases, "spike-*"))
    assert len(F.select(cases, "FORCE-FOAM/NAN-Q-1")) == 2  # substring: nan-q-1, @approach
    assert F.select(cases, "nothing-like-this") == []


def _result(passed=True):
    crit = {k: F.Criterion(k, passed or k != "P", f"{k} detail", value=1.0)
            for k in F.CRITERIA}
    crit["R"] = F._na("R", "the fault does not end")
    case = F.Case("contact-loss", "force-foam", (F.ContactLoss(),))
    return F.CaseResult(case, crit, {"peak_force_N": 2.0, "extra_depth_mm": np.float64(1.5),
                                     "recovery_s": None, "events": {"CONTACT_LOST": 3}})


def test_json_schema():
    data = F.to_json([_result(True), _result(False)])
    text = json.dumps(data)  # serialisable
    data = json.loads(text)
    assert data["passed"] == 1 and data["failed"] == 1
    for c in data["cases"]:
        assert {"name", "scenario", "criteria", "passed", "metrics"} <= set(c)
        assert set(c["criteria"]) == set(F.CRITERIA)
        assert all(isinstance(v, bool) for v in c["criteria"].values())
        assert isinstance(c["passed"], bool) and isinstance(c["metrics"], dict)
        assert c["not_applicable"] == ["R"]
    assert data["cases"][1]["criteria"]["P"] is False


def test_report_and_table(tmp_path):
    res = [_result(True), _result(False)]
    txt = F.format_results(res)
    assert "contact-loss" in txt and "1 passed, 1 failed" in txt
    path = F.write_report(res, tmp_path / "r" / "report.md")
    md = path.read_text()
    assert "| contact-loss | force-foam |" in md and "P FAIL: P detail" in md and "R -: n/a" in md
    assert "CONTACT_LOST" in md


def test_cli_faults_user_errors(capsys):
    assert cli.main(["faults", "--only", "no-such-case"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mpic: error: --only")


def test_cli_faults_list(capsys):
    assert cli.main(["faults", "--quick", "--list"]) == 0
    out = capsys.readouterr().out
    assert all(i in out for i in F.QUICK)


def test_cli_faults_outputs(tmp_path, monkeypatch, capsys):
    seen = {}

    def fake(cases, progress=None, baselines=True):
        seen["cases"] = list(cases)
        progress("[1/1] fake")
        return [_result(True), _result(False)]

    monkeypatch.setattr(F, "run_matrix", fake)
    out, js = tmp_path / "o", tmp_path / "f.json"
    assert cli.main(["faults", "--quick", "--only", "force-foam/*", "--out", str(out),
                     "--json", str(js)]) == 1
    cap = capsys.readouterr()
    assert "[1/1] fake" in cap.err and "passed" in cap.out
    assert {c.scenario for c in seen["cases"]} == {"force-foam"}
    assert json.loads(js.read_text())["failed"] == 1
    assert (out / "report.md").exists() and (out / "faults.json").exists()
    monkeypatch.setattr(F, "run_matrix", lambda c, progress=None: [_result(True)])
    assert cli.main(["faults", "--quick", "--out", str(out)]) == 0


# ------------------------------------------------------------------------------------------
# The quick matrix against the current safety layer (slow)
# ------------------------------------------------------------------------------------------
#: (case, criterion) -> what the safety layer does not do yet. Strict xfails: when the layer
#: delivers, the XPASS fails this test -- remove the entry (that is the proof). Empty today:
#: the quick subset passes L F P S (the full matrix's open cases: ``mpic faults``).
KNOWN_GAPS: dict[tuple[str, str], str] = {}
#: Fault-free runs that report fallback events (false alarms) today: none.
FALSE_ALARMS: dict[str, str] = {}


@pytest.fixture(scope="module")
def quick_results():
    return {r.case.id: r for r in F.run_matrix(F.quick_cases())}


@pytest.mark.slow
@pytest.mark.parametrize("crit", ["L", "F", "P", "S"])
@pytest.mark.parametrize("case_id", F.QUICK)
def test_quick_matrix(quick_results, case_id, crit, request):
    gap = KNOWN_GAPS.get((case_id, crit)) or KNOWN_GAPS.get(("*", crit))
    if gap:
        request.applymarker(pytest.mark.xfail(strict=True, reason=gap))
    r = quick_results[case_id]
    assert r.error is None, r.error
    c = r.criteria[crit]
    assert c.passed, f"{case_id} {crit}: {c.detail}"


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["force-foam", "force-rigid", "chalk"])
def test_quick_matrix_fault_free_runs_report_nothing(quick_results, scenario, request):
    if scenario in FALSE_ALARMS:
        request.applymarker(pytest.mark.xfail(strict=True, reason=FALSE_ALARMS[scenario]))
    r = quick_results[f"{scenario}/fault-free"]
    assert not r.criteria["S"].applicable
    alarms = {k: v for k, v in r.metrics["events"].items() if SafetyEvent[k] & FALLBACK_EVENTS}
    assert r.metrics["fallback_steps"] == 0 and not alarms, alarms


@pytest.mark.slow
@pytest.mark.parametrize("case_id", ["force-foam/stiffness-x0.1+estimate",
                                     "force-foam/stiffness-x10+estimate",
                                     "force-rigid/stiffness-model-500+estimate"])
def test_stiffness_mismatch_with_the_estimate_passes_every_criterion(case_id):
    """Issue 12: the stiffness-mismatch cases pass L, F, P, R (S: nothing to detect) with the
    online estimate (the whole set: ``mpic faults --only '*+estimate'``)."""
    case = next(c for c in F.default_cases() if c.id == case_id)
    res = F.run_matrix([case], baselines=False)
    assert len(res) == 1 and res[0].passed, {k: c.detail for k, c in res[0].criteria.items()}


@pytest.mark.slow
@pytest.mark.parametrize("case_id", ["force-foam/offset-press-0.5N",
                                     "force-rigid/offset-press-0.5N@approach",
                                     "chalk/offset-press-0.5N", "chalk/offset-press-0.5N@approach",
                                     "force-foam/surface-early-10mm+guarded",
                                     "force-foam/surface-late-10mm+guarded",
                                     "force-foam/surface-as-modelled+guarded",
                                     "force-rigid/surface-as-modelled+guarded"])
def test_an_offset_reading_and_a_declared_surface_error_pass(case_id):
    """A 0.5 N offset of the force reading is never taken for the surface (taken for it,
    chalk hit the board at 19.6-20.3 N against 10 N); a surface 10 mm early or late within its
    declared uncertainty is met and found within every criterion; so is the table where
    modelled with 10 mm declared, now that the task waits for the guarded approach (before:
    7.60 N against 5 N, R failed)."""
    case = next(c for c in F.default_cases() if c.id == case_id)
    res = F.run_matrix([case], baselines=False)
    assert len(res) == 1 and res[0].passed, {k: c.detail for k, c in res[0].criteria.items()}


@pytest.mark.slow
@pytest.mark.parametrize("scenario,failing,peak_N", [("force-foam", {"F", "R"}, 15.55),
                                                     ("force-rigid", {"F", "R"}, 93.88),
                                                     ("chalk", {"F", "R"}, 98.26)])
def test_an_undeclared_early_surface_is_reported_and_fails_on_the_impact(scenario, failing,
                                                                        peak_N):
    """Known limit (README): a surface 10 mm early with nothing declared is met at the
    approach's speed, an impact beyond the force limit (F), and the MPC, which trusts its
    model, does not settle at the setpoint (R); the touch is reported (S: UNEXPECTED_CONTACT).
    The peaks have a ceiling: not silently worse."""
    case = next(c for c in F.default_cases() if c.id == f"{scenario}/surface-early-10mm")
    (res,) = F.run_matrix([case], baselines=False)
    failed = {k for k, c in res.criteria.items() if c.applicable and not c.passed}
    assert failed == failing, {k: c.detail for k, c in res.criteria.items()}
    assert res.criteria["S"].applicable and res.criteria["S"].passed
    assert res.metrics["events"].get("UNEXPECTED_CONTACT") == 1
    assert res.metrics["peak_force_N"] <= 1.25 * peak_N


@pytest.mark.slow
@pytest.mark.parametrize("case_id,peak_N", [
    ("force-rigid/surface-early-10mm+guarded", 23.58),
    ("force-foam/surface-early-10mm+guarded+offset@approach", 5.90)])
def test_a_declared_early_surface_fails_only_on_the_impact(case_id, peak_N):
    """Known limits (README), F failing and every other criterion passing, the peaks with a
    ceiling (not silently worse):

    * the table 10 mm early, 10 mm declared, is met at the guard's speed, an impact beyond the
      force limit (23.6 N against 5 N; 21.7 N before the task waited for the guarded
      approach); the MPC then settles at the setpoint (R), as the approach's position
      reference moved with the plane to the touch -- before, it pulled the tool back to the
      modelled surface: a press-and-back-off cycle every 180 ms, never settled;
    * a 0.5 N offset of the reading from the approach on reads as a touch and turns the
      guarded approach off, so the foam 10 mm early, declared, is met at the landing's speed,
      which the task's waiting has made faster there (5.90 N against 5 N for one 1 kHz sample;
      3.29 N before the task waited)."""
    case = next(c for c in F.default_cases() if c.id == case_id)
    (res,) = F.run_matrix([case], baselines=False)
    failed = {k for k, c in res.criteria.items() if c.applicable and not c.passed}
    assert failed == {"F"}, {k: c.detail for k, c in res.criteria.items()}
    assert res.metrics["peak_force_N"] <= 1.25 * peak_N
