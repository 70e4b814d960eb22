"""The online environment estimate in the MPC's loop (slow: MuJoCo runs): the hook writes the
estimate into the contact model and the OCP's plane, a wrong model stops overshooting, and a
surface that gives way still stops the tool (the estimate never moves the plane past where force
was felt)."""

import mujoco
import numpy as np
import pytest

from mpic.control.controller import ContactModel, InteractionMPC
from mpic.control.events import SafetyEvent
from mpic.estimation.environment import EnvironmentEstimator
from mpic.interaction.plane import Plane
from mpic.ocp.problem import Constraints, Weights
from mpic.ocp.references import Constant, PoseReference, References
from mpic.robot.chain import panda
from mpic.robot.kinematics import forward_kinematics
from mpic.robot.panda import Q_READY
from mpic.scenarios.config import apply_overrides
from mpic.scenarios.metrics import compute_metrics
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import build, simulate

pytestmark = pytest.mark.slow

KP = np.array([300.0, 300, 300, 300, 50, 50, 50])
KD = np.array([80.0, 80, 80, 80, 10, 10, 10])


def _plane_point(mpc):
    return mpc.ocp.plane_point


def test_the_hook_feeds_the_contact_model_and_resets():
    cfg = apply_overrides(SCENARIOS["force-foam"](), [
        "environment.stiffness=1500", "model.stiffness=500", "model.estimate=true",
        "duration=1.2"])
    setup = build(cfg)
    mpc, plant, meas = setup.mpc, setup.plant, setup.meas
    assert isinstance(mpc.estimator, EnvironmentEstimator)
    for _ in range(120):
        cmd = mpc.step(meas.t, meas.q, meas.F_ext, dq=meas.dq)
        meas = plant.step(cmd.q_d)
        est = mpc.estimate
        assert mpc.contact.stiffness[2] == est.planning_stiffness
        assert np.allclose(_plane_point(mpc), est.point)
    assert est.identified and abs(est.stiffness - 1500.0) / 1500.0 < 0.1
    assert mpc.contact.stiffness[2] == pytest.approx(est.stiffness)  # blended in by now
    mpc.reset(setup.q0)
    assert mpc.estimate.samples == 0 and not mpc.estimate.identified
    assert np.allclose(_plane_point(mpc), cfg.environment.point)
    assert mpc.contact.stiffness[2] == mpc.estimator.config.k_max  # cautious again


def test_estimation_off_leaves_the_contact_model_alone():
    cfg = apply_overrides(SCENARIOS["force-foam"](), ["duration=0.1"])
    setup = build(cfg)
    assert setup.mpc.estimator is None and setup.mpc.estimate is None
    assert setup.mpc.contact.stiffness[2] == 500.0


def test_rigid_table_with_a_soft_model_no_longer_overshoots():
    cfg = apply_overrides(SCENARIOS["force-rigid-wrong"](), ["model.estimate=true"])
    log = simulate(cfg)
    m = compute_metrics(log, cfg)
    assert m["overshoot_pct"] <= 10.0, m  # 128 % without the estimate
    assert m["settling_time_after_contact_s"] <= 1.0
    assert np.nanmax(log["k_est"]) >= 5e4  # beyond the grid's rigid limit


def test_a_surface_that_gives_way_still_stops_the_tool():
    cfg = apply_overrides(SCENARIOS["force-foam"](), ["model.estimate=true", "duration=3.0"])
    setup = build(cfg)
    mpc, plant, meas = setup.mpc, setup.plant, setup.meas
    n = np.array([0.0, 0.0, 1.0])
    c = np.asarray(cfg.environment.point)
    depth, events, d0, felt = [], [], [], []
    for _ in range(300):
        if abs(meas.t - 1.5) < 1e-9:  # the foam's spring goes to 0
            j = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_JOINT, "foam_slide")
            plant.model.jnt_stiffness[j] = 0.0
        cmd = mpc.step(meas.t, meas.q, meas.F_ext, dq=meas.dq)
        depth.append((c - meas.p_tool) @ n)
        events.append(int(cmd.events))
        d0.append(mpc.estimate.d0)
        felt.append(-meas.F_ext[:3] @ n >= cfg.model.estimate_contact_N)
        meas = plant.step(cmd.q_d)
    depth, events, d0, felt = map(np.array, (depth, events, d0, felt))
    assert np.any(events & int(SafetyEvent.CONTACT_LOST))
    assert depth[150:].max() - depth[149] <= 0.010
    # the plane never went deeper than where force was felt (the lid's damping still pushes
    # back while it gives way), and not at all once the force is gone
    assert d0.max() <= depth[felt].max() + 1e-9
    gone = np.flatnonzero(felt)[-1] + 1
    assert np.ptp(d0[gone:]) == 0.0


def test_estimator_needs_the_geometric_model():
    chain = panda()
    pose = forward_kinematics(chain, Q_READY)
    refs = References(pose=PoseReference(Constant(pose.position), pose.rotation))
    est = EnvironmentEstimator([0, 0, 1.0], pose.position, 500.0)
    with pytest.raises(ValueError, match="geometric"):
        InteractionMPC(chain, KP, KD, Weights(7, p=1e3), Constraints(), refs,
                       ContactModel(kind="none"), estimator=est)
    with pytest.raises(ValueError, match="EnvironmentEstimator"):
        InteractionMPC(chain, KP, KD, Weights(7, p=1e3), Constraints(), refs,
                       ContactModel(kind="none"), estimator=object())
    geo = ContactModel(kind="geometric", plane=Plane(pose.position, [1.0, 0, 0], margin=1e-3,
                                                     band=0.02))
    with pytest.raises(ValueError, match="normal"):
        InteractionMPC(chain, KP, KD, Weights(7, p=1e3), Constraints(), refs, geo,
                       estimator=est)


# ------------------------------------------------------------------------------------------
# The cases of benchmarks/estimation_cases.py that the supervisor used to stop (quick runs)
# ------------------------------------------------------------------------------------------
def _force_case(overrides, duration):
    cfg = apply_overrides(SCENARIOS["force-foam"](), ["model.estimate=true",
                                                      f"duration={duration}"] + overrides)
    log = simulate(cfg)
    m = compute_metrics(log, cfg)
    F = -np.asarray(log["F_true"])[:, 2]
    limit = float(build(cfg).mpc.force_limit_N)
    return log, m, F, limit


def test_soft_foam_one_tenth_of_the_model_is_felt_not_stopped():
    """50 N/m foam, model 500 N/m: 2 mm beyond the surface it presses 0.1 N, below the
    supervisor's own 0.3 N; with the estimator the supervisor shares its contact threshold
    (0.1 N), so the approach goes on, the estimate converges and the force settles."""
    setup = build(apply_overrides(SCENARIOS["force-foam"](), [
        "model.estimate=true", "environment.stiffness=50", "duration=0.1"]))
    assert setup.mpc.supervisor.contact_force_N == pytest.approx(0.1)
    log, m, F, _ = _force_case(["environment.stiffness=50", "model.stiffness=500"], 2.6)
    ev = np.asarray(log["events"])
    assert not np.any(ev & int(SafetyEvent.CONTACT_LOST))  # stopped at 0.2 N before
    assert m["overshoot_pct"] <= 10.0
    assert m["settling_time_after_contact_s"] <= 1.0, m
    assert abs(log["k_est"][-1] - 50.0) <= 0.2 * 50.0


def test_without_the_estimator_the_supervisor_keeps_its_threshold():
    setup = build(apply_overrides(SCENARIOS["force-foam"](), ["duration=0.1"]))
    assert setup.mpc.supervisor.contact_force_N == pytest.approx(0.3)


@pytest.mark.parametrize("offset_m, duration", [(-0.01, 1.6), (0.01, 3.0)])
def test_a_surface_10mm_from_the_model_guarded_approach(offset_m, duration):
    """The surface 10 mm earlier (-) or later (+) than modelled, declared uncertain by 10 mm:
    the early one is met at the guard's speed (the 1 kHz peak was 12.4 N, limit 5 N), the
    late one found by the search (it used to stop 2 mm beyond the model). Both settle."""
    log, m, F, limit = _force_case([f"model.surface_offset_m={offset_m}",
                                    "safety.surface_uncertainty_m=0.01"], duration)
    F1k = -np.asarray(log["F_true_1k"])[:, 2]
    ev = np.asarray(log["events"])
    assert F1k.max() <= limit, F1k.max()
    assert m["contact_time_s"] is not None and m["overshoot_pct"] <= 10.0
    assert m["settling_time_after_contact_s"] <= 1.0, m
    assert np.any(ev & int(SafetyEvent.GUARDED_APPROACH))
    assert not np.any(ev & int(SafetyEvent.CONTACT_LOST))
    # the capped commands reach the robot through the stream within its limits
    assert m["velocity_violations"] == m["accel_violations"] == m["jerk_violations"] == 0
    if offset_m > 0:  # searched for: the tool crossed the modelled surface slowly
        n = np.array([0.0, 0.0, 1.0])
        depth = (np.asarray(cfg_point(offset_m)) - np.asarray(log["tool_pos"])) @ n
        v = np.diff(depth) / 0.01
        beyond = (depth[1:] > 0.003) & (F[1:] < 0.1)
        assert beyond.any() and v[beyond].max() <= 0.0125  # search speed 10 mm/s (+25 %)


def cfg_point(offset_m):
    from mpic.scenarios.runner import model_surface_point

    return model_surface_point(apply_overrides(SCENARIOS["force-foam"](),
                                               [f"model.surface_offset_m={offset_m}"]))


def test_a_late_surface_without_declared_uncertainty_still_stops():
    """No uncertainty declared: 2 mm beyond the modelled surface without force is a loss, as
    in the safety issue (the estimator does not talk the supervisor into a search)."""
    log, m, F, _ = _force_case(["model.surface_offset_m=0.01"], 1.2)
    ev = np.asarray(log["events"])
    assert np.any(ev & int(SafetyEvent.CONTACT_LOST)) and m["contact_time_s"] is None


@pytest.fixture(scope="module")
def nominal_with_estimate():
    return _force_case([], 1.0)


#: Ceiling of the known-unmet touch below: at most 1.25x today's value (0.66 s), so it cannot
#: silently get later while it stays unmet. Lower it when the touch gets earlier.
NOMINAL_CONTACT_TIME_CEILING_S = 0.80


def test_nominal_foam_with_the_estimate_touches_no_later_than_its_ceiling(
        nominal_with_estimate):
    _, m, _, _ = nominal_with_estimate
    assert m["contact_time_s"] is not None
    assert m["contact_time_s"] <= NOMINAL_CONTACT_TIME_CEILING_S, m


@pytest.mark.xfail(strict=True, reason="known unmet: until identified the MPC plans with the "
                   "stiffest environment, whose force the indicator ramp predicts 0.5 mm before "
                   "the surface, so the approach creeps (touch 0.61 s, 0.1 N at 0.66 s); the "
                   "same approach keeps force-rigid-wrong at 2 % (README: Online environment "
                   "estimation)")
def test_nominal_foam_with_the_estimate_touches_within_the_paper_window(nominal_with_estimate):
    _, m, _, _ = nominal_with_estimate
    assert m["contact_time_s"] is not None and 0.4 <= m["contact_time_s"] <= 0.6, m


@pytest.mark.parametrize("estimate", [False, True])
def test_the_position_reference_follows_a_moved_plane(estimate):
    """The table 10 mm before the modelled surface, declared uncertain by 10 mm: the plane
    moves to the touch (or to the estimator's surface), and the approach's position reference,
    which lands on the modelled surface, moves with it along the normal. Before, out of
    contact, it pulled the tool back towards the modelled surface: a press-and-back-off cycle
    that never settled (1 kHz at the force limit every 180 ms; 2.13 N / 0.71 N steady-state
    error without / with the estimator). A reset takes the shift back."""
    over = ["model.surface_offset_m=-0.01", "safety.surface_uncertainty_m=0.01",
            f"model.estimate={'true' if estimate else 'false'}"]
    cfg = apply_overrides(SCENARIOS["force-rigid"](), over)
    log = simulate(cfg)
    m = compute_metrics(log, cfg)
    assert m["settling_time_after_contact_s"] is not None, m  # within 5 % to the end
    assert m["steady_state_error_N"] <= 0.15, m
    # the same controller stepped through the run's measurements: the shift is the plane's
    # offset from the model along the normal, and a reset takes it back
    setup = build(cfg)
    mpc, n = setup.mpc, np.asarray(log["contact_normal"])
    modelled = mpc.ocp.plane_point.copy()
    for k in range(len(log["t"])):
        mpc.step(log["t"][k], log["q"][k], log["F_est"][k], q_d=log["q_d"][k - 1] if k else None)
    offset = float(n @ (mpc.ocp.plane_point - modelled))
    assert offset == pytest.approx(0.01, abs=1.5e-3)  # the table is 10 mm out along n
    np.testing.assert_allclose(mpc.ocp.position_shift_m, offset * n, rtol=0, atol=1e-12)
    # the run log's pos_ref is what the MPC tracked: the task's reference plus the shift
    given = setup.task.position_ref(np.asarray(log["t"])[-1:])[0]
    np.testing.assert_allclose(np.asarray(log["pos_ref"])[-1] - given, offset * n, rtol=0,
                               atol=1e-12)
    mpc.reset(setup.q0)
    np.testing.assert_array_equal(mpc.ocp.position_shift_m, np.zeros(3))


def test_the_task_waits_for_the_guarded_approach():
    """With an uncertainty declared, a command the guard's cap shortens slows the references'
    clock by the part of the advance it cut (InteractionMPC.reference_delay_s): the task waits
    for the guarded tool instead of running ahead of it. The run log's references are on that
    clock; a reset puts it back in step; with nothing declared it never moves."""
    cfg = apply_overrides(SCENARIOS["force-rigid"](), ["safety.surface_uncertainty_m=0.01"])
    log = simulate(cfg)
    delay = np.asarray(log["reference_delay_s"])
    ev = np.asarray(log["events"])
    assert np.all(np.diff(delay) >= 0.0) and delay[0] == 0.0
    capped = (ev & int(SafetyEvent.GUARDED_APPROACH)) != 0
    assert capped.any() and delay[-1] > 0.05  # measured 0.30 s
    grew = np.diff(delay) > 0.0  # delay[k] is the clock step k solved with
    assert not np.any(grew & ~capped[:-1])  # only a capped step slows it
    # the references the solve wrote are the task's at t - delay: the same controller stepped
    # through the run's measurements, its OCP's update watched
    setup = build(cfg)
    mpc = setup.mpc
    seen = []
    update = mpc.ocp.update
    mpc.ocp.update = lambda t_k, *a: (seen.append(t_k), update(t_k, *a))[1]
    checked = 0
    for k in range(60):
        before, n_seen = mpc.reference_delay_s, len(seen)
        mpc.step(log["t"][k], log["q"][k], log["F_est"][k], q_d=log["q_d"][k - 1] if k else None)
        if len(seen) > n_seen:
            assert seen[-1] == log["t"][k] - before
            checked += 1
    assert checked > 50 and mpc.reference_delay_s > 0.0
    mpc.reset(setup.q0)
    assert mpc.reference_delay_s == 0.0
    plain = simulate(apply_overrides(SCENARIOS["force-rigid"](), ["duration=1.0"]))
    assert not np.any(np.asarray(plain["reference_delay_s"]))


@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_a_noisy_force_reading_is_named(noise, caplog):
    """The force reading's noise is estimated over the first 30 accepted samples after a reset
    (InteractionMPC.force_noise_std_N) and, above a third of the contact threshold, named in a
    warning with the threshold it needs (0.3 N noise against the 0.3 N threshold confirms a
    touch 7.3 mm in the air)."""
    import logging
    cfg = apply_overrides(SCENARIOS["force-foam"](), [f"sensor.force_noise_std={noise}",
                                                      "duration=0.5"])
    with caplog.at_level(logging.WARNING, logger="mpic.control"):
        simulate(cfg)
    named = "the force reading's noise" in caplog.text
    assert named == (noise > 0.0), caplog.text
    if noise:
        assert "safety.contact_force_N" in caplog.text and "at least 0.9" in caplog.text
    setup = build(cfg)
    mpc = setup.mpc
    assert mpc.force_noise_std_N is None  # nothing seen yet
    log = simulate(cfg)
    for k in range(30):
        mpc.step(log["t"][k], log["q"][k], log["F_est"][k], q_d=log["q_d"][k - 1] if k else None)
    assert mpc.force_noise_std_N == pytest.approx(noise, rel=0.2, abs=1e-12)
    mpc.reset(setup.q0)
    assert mpc.force_noise_std_N is None
