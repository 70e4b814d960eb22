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
from mpic.ocp import layout as L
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
    start = mpc.ocp.layout.field(L.F_CONTACT).start
    return mpc.ocp.params[:, start + 1 : start + 4]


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
