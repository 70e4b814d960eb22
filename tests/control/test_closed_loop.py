"""Closed-loop force control of the simulated Panda by the InteractionMPC (slow: MuJoCo runs).

Every run is a registered force scenario built by :func:`mpic.scenarios.runner.simulate` (the
plant, controller, safety layer and 1 kHz command stream the CLI runs), shortened to 1.5 s and
changed by ``--set``-style overrides only, so a test exercises the same loop ``mpic run`` does.
Assertions use the TRUE contact force of the simulator; the MPC is fed the plant's
momentum-observer estimate and the measured joint velocities. The configuration is the tuned
one of the force scenarios (lagged robot model, force rate of the actual motion, geometric
contact model centred on the surface, an approach landing at zero speed at ``approach_time``,
a force reference that ramps in over ``force_ramp_s``).
"""

import numpy as np
import pytest

from mpic.control.events import SafetyEvent
from mpic.scenarios.config import apply_overrides
from mpic.scenarios.metrics import compute_metrics
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import build, model_lag, simulate

pytestmark = pytest.mark.slow

DURATION_S = 1.5


def run(name: str, *overrides: str):
    """One closed-loop run of scenario ``name``; returns (t, F_true_z, dz_tool, fallbacks):
    times [s], the true force along z [N], the tool's z velocity over each MPC step [m/s] and
    the number of fallback steps."""
    cfg = apply_overrides(SCENARIOS[name](), [f"duration={DURATION_S}", *overrides])
    log = simulate(cfg)
    t = log["t"]
    dz = np.gradient(log["tool_pos"][:, 2], t)
    return t, log["F_true"][:, 2], dz, int(np.sum(log["fallback"]))


def test_the_model_lag_is_the_pd_loops_inertial_lag_along_the_normal():
    """The force scenarios' robot-model lag (model.lag_s = none): the PD loop's inertial lag
    along the contact normal from the plant's M(q0), against the formula by hand."""
    cfg = SCENARIOS["force-foam"]()
    setup = build(cfg)
    plant, q0 = setup.plant, setup.q0
    M = plant.mass_matrix(q0)
    kd = plant.config.kd
    Jz = plant.tool_jacobian(q0)[2]  # the foam's normal is world z
    lag = model_lag(cfg, plant, q0)
    assert lag == pytest.approx((Jz @ (Jz / kd)) / (Jz @ np.linalg.solve(M, Jz)), rel=1e-12)
    assert 0.02 < lag < 0.035  # measured 26.6 ms


def _contact(F):
    idx = np.flatnonzero(np.abs(F) > 0.1)
    assert idx.size, "never in contact"
    return int(idx[0])


def test_foam_force_settles_without_overshoot():
    t, F, _, fb = run("force-foam")
    c = _contact(F)
    assert fb == 0
    assert 0.4 <= t[c] <= 0.6  # measured 0.51 s
    # measured: peak |F| 2.049 N (2.5 % over the target), final error 0.0013 N, settled 0.26 s
    assert np.max(-F) <= 2.0 * 1.05
    assert np.mean(np.abs(F[-30:] + 2.0)) <= 0.01 * 2.0
    # settled within 5 % by 0.6 s after contact and staying
    outside = np.flatnonzero(np.abs(F + 2.0) > 0.1)
    assert t[outside[-1]] - t[c] <= 0.6


def test_rigid_force_reaches_the_target():
    t, F, _, fb = run("force-rigid")
    c = _contact(F)
    assert fb == 0
    assert 0.4 <= t[c] <= 0.7  # measured 0.59 s
    # measured: peak |F| 2.010 N (0.5 %; 2.98 N when this test ran the MPC on the plant without
    # the command stream), final mean error 0.0006 N
    assert np.max(-F) <= 2.0 * 1.75
    assert abs(np.mean(F[-30:]) + 2.0) <= 0.02 * 2.0


def test_wrong_stiffness_on_rigid_overshoots():
    """The paper's third case: the table, modelled as 500 N/m foam: a large overshoot."""
    _, F_right, _, _ = run("force-rigid")
    _, F_wrong, _, fb = run("force-rigid-wrong")
    assert fb == 0
    over_right = np.max(-F_right) / 2.0 - 1.0
    over_wrong = np.max(-F_wrong) / 2.0 - 1.0
    assert over_wrong >= 0.5  # measured 1.28 (128 %) against 0.005
    assert over_wrong >= 3.0 * over_right


def test_force_box_holds_while_the_reference_asks_more():
    """F_z >= -8 N in the MPC while the reference asks a constant -12 N on foam, from the
    surface (force-sine's start, box and penalty)."""
    t, F, _, fb = run("force-sine", "reference.kind=force", "reference.force=-12",
                      "reference.force_ramp_s=0")
    assert fb == 0
    # measured: min F_z = -8.071 N (excess 0.071 N), final mean -7.998 N
    assert np.min(F) >= -8.0 - 0.1
    assert np.mean(F[-30:]) <= -7.5  # and it does press up to the bound


def test_geometric_model_anticipates_the_contact():
    """Same approach reference (ending 1 cm inside the foam, force reference 0, the z position
    weighted in contact too): the geometric model predicts the force and slows the tool before
    the contact, lowering the peak; the threshold model sees nothing until the force is
    measured. The safety layer's force limit is raised to 20 N: with a zero force reference its
    default (3 N) would stop the threshold model's impact (4.4 N) by backing off, and the
    comparison is of the two models."""
    kw = ("reference.force=0", "reference.approach_depth=0.01", "reference.force_ramp_s=0",
          "mpc.w_p[2]=1e4", "mpc.w_p_free[2]=0", "safety.force_limit_N=20")
    _, F_g, dz_g, fb_g = run("force-foam", *kw)
    _, F_t, dz_t, fb_t = run("force-foam", *kw, "model.contact=threshold")
    assert fb_g == fb_t == 0
    cg, ct = _contact(F_g), _contact(F_t)
    v_g, v_t = abs(dz_g[cg - 1]), abs(dz_t[ct - 1])
    # measured: 28 mm/s vs 150 mm/s; peaks 0.45 N vs 4.43 N
    assert v_g < 0.5 * v_t
    assert np.max(-F_g) < 0.5 * np.max(-F_t)


@pytest.mark.parametrize("offset_m", [-0.01, 0.01])
def test_a_surface_found_away_from_the_model_becomes_the_mpcs_plane(offset_m):
    """The foam 10 mm earlier (-) or later (+) than modelled, declared uncertain by 10 mm, no
    estimator: at the first touch the contact model's plane moves to the touch, so the MPC
    plans the force on the surface it met. Before, on the early surface, it planned out of
    contact and drove on towards its modelled plane against the force cap: 1 kHz peak 5.40 N
    against the 5 N limit, overshoot 170 %, never settled, 104 fallback steps. A reset puts
    the modelled plane back."""
    over = [f"model.surface_offset_m={offset_m}", "safety.surface_uncertainty_m=0.01",
            f"duration={2.0 if offset_m < 0 else 2.6}"]
    cfg = apply_overrides(SCENARIOS["force-foam"](), over)
    setup = build(cfg)
    modelled = setup.mpc.ocp.plane_point.copy()
    log = simulate(cfg)
    m = compute_metrics(log, cfg)
    F1k = -np.asarray(log["F_true_1k"])[:, 2]
    assert F1k.max() <= 0.9 * setup.mpc.force_limit_N, F1k.max()  # 0.9 x the 5 N limit
    assert m["overshoot_pct"] <= 2.0 and m["settling_time_after_contact_s"] <= 0.6, m
    assert not np.any(np.asarray(log["fallback"]))
    assert not np.any(np.asarray(log["events"]) & int(SafetyEvent.CONTACT_LOST))
    # the same controller stepped through the run's measurements moves its plane to within
    # the 1 mm indicator band of the real surface (the tool point's plane: the model's shifted
    # back by the offset), and back at a reset
    mpc = setup.mpc
    mpc.reset(setup.q0, 0.0)
    for k in range(len(log["t"])):
        mpc.step(log["t"][k], log["q"][k], log["F_est"][k], dq=None, q_d=log["q_d"][k - 1]
                 if k else setup.q0)
        if mpc.supervisor.surface_found_m is not None:  # the touch confirmed (force growing)
            break
    real = modelled - offset_m * np.array([0.0, 0.0, 1.0])
    assert abs(mpc.ocp.plane_point[2] - real[2]) <= 1e-3, (mpc.ocp.plane_point, real)
    assert np.array_equal(mpc.contact.point, mpc.ocp.plane_point)
    mpc.reset(setup.q0, 0.0)
    assert np.array_equal(mpc.ocp.plane_point, modelled)
    assert np.array_equal(mpc.contact.point, modelled)


def test_an_undeclared_early_surface_is_reported_and_the_model_trusted():
    """The surface 10 mm before the model and nothing declared: the touch (at the approach's
    speed) is reported once as UNEXPECTED_CONTACT, after every reset anew; the plane stays the
    model's (an undeclared model is trusted: at the contact threshold a noisy reading looks
    like an early touch, and moving the plane there pressed past the force limit). A surface
    10 mm beyond the model undeclared is not searched for: the tool stops as a loss."""
    cfg = apply_overrides(SCENARIOS["force-foam"](), ["model.surface_offset_m=-0.01"])
    setup = build(cfg)
    modelled = setup.mpc.ocp.plane_point.copy()
    log = simulate(cfg)
    unexpected = np.flatnonzero(log["events"] & int(SafetyEvent.UNEXPECTED_CONTACT))
    assert unexpected.size == 1 and abs(log["t"][unexpected[0]] - 0.26) <= 0.03
    assert abs(log["F_true"][unexpected[0], 2]) > 0.3  # at a touch (the table's normal: z)
    mpc = setup.mpc
    for _run in range(2):
        seen = 0
        for k in range(len(log["t"])):
            cmd = mpc.step(log["t"][k], log["q"][k], log["F_est"][k], q_d=log["q_d"][k - 1]
                           if k else setup.q0)
            seen += bool(cmd.events & SafetyEvent.UNEXPECTED_CONTACT)
        assert seen == 1
        assert np.array_equal(mpc.ocp.plane_point, modelled)
        mpc.reset(setup.q0, 0.0)
    late = apply_overrides(SCENARIOS["force-foam"](), ["model.surface_offset_m=0.01",
                                                       "duration=1.0"])
    log = simulate(late)
    assert not np.any(log["events"] & int(SafetyEvent.UNEXPECTED_CONTACT))
    assert np.any(log["events"] & int(SafetyEvent.CONTACT_LOST))
    assert np.abs(log["F_true"]).max() == 0.0  # never reached: stopped, not searching


def test_a_noisy_reading_is_not_taken_for_an_early_surface():
    """A 0.3 N noise std on the wrench, at the contact threshold, nothing declared: the
    plane stays the model's and the force within its limit (when a "touch" confirmed by the
    noise moved the plane 7.3 mm into the air, the 1 kHz peak was 5.12 N against 5 N)."""
    cfg = apply_overrides(SCENARIOS["force-foam"](), ["sensor.force_noise_std=0.3"])
    setup = build(cfg)
    log = simulate(cfg)
    F1k = -np.asarray(log["F_true_1k"])[:, 2]
    assert F1k.max() <= setup.mpc.force_limit_N, F1k.max()


def test_with_an_estimator_its_estimate_moves_the_plane_not_the_touch():
    """The surface 10 mm early and uncertain, with the online estimate: the estimate, not the
    guarded approach's touch, places the MPC's plane at every step."""
    cfg = apply_overrides(SCENARIOS["force-foam"](), [
        "model.surface_offset_m=-0.01", "safety.surface_uncertainty_m=0.01",
        "model.estimate=true", "duration=0.8"])
    setup = build(cfg)
    mpc, plant, meas = setup.mpc, setup.plant, setup.meas
    for _ in range(80):
        cmd = mpc.step(meas.t, meas.q, meas.F_ext, dq=meas.dq)
        meas = plant.step(cmd.q_d)
        assert mpc._contact_at_touch is None
        assert np.array_equal(mpc.ocp.plane_point, mpc.estimate.point)
    assert mpc.supervisor.surface_found_m is not None  # the touch was away from the model
