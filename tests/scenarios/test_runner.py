"""The runner: the checks that need the robot name the config keys (runner.check / build), and
the pieces the paper-bounds runs do not isolate: the chalk task's approach and force ramp, the
environment's contact parameters, the command stream in the loop."""

from dataclasses import replace

import numpy as np
import pytest

from mpic.scenarios import runner
from mpic.scenarios import runner as R
from mpic.scenarios.config import apply_overrides
from mpic.scenarios.metrics import safety_metrics
from mpic.scenarios.registry import (
    BOARD_FRICTION_SOLREF,
    SCENARIOS,
    TABLE_SOLREF,
    chalk,
    force_foam,
    force_rigid,
    force_sine,
)


def _refused(cfg, *words):
    with pytest.raises(ValueError) as e:
        runner.check(cfg)
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)
    return msg


def test_the_paper_scenarios_pass():
    for factory in SCENARIOS.values():
        runner.check(factory())


def test_the_grid_step_is_checked_against_the_models_time_constants_naming_the_keys():
    # n_hor = 3: the lag computed from the inertia (0.0266 s) limits the step to 0.0599 s
    _refused(apply_overrides(force_foam(), ["mpc.n_hor=3"]),
             "mpc.horizon, mpc.n_hor, model.lag_s: expected a grid step mpc.horizon / "
             "(mpc.n_hor - 1) <= 0.05993 s", "model.lag_s = 0.0266 s", "got 0.3 / 2 = 0.15 s",
             "use mpc.n_hor >= 7", "model.lag_s = none: 0.0266 s from the robot's inertia")
    # first-order model in contact: min D/K_P = 0.2 s (it used to run, every step a fallback)
    _refused(apply_overrides(force_foam(), ["mpc.horizon=100", "model.lag_s=0"]),
             "mpc.horizon, mpc.n_hor: expected a grid step mpc.horizon / (mpc.n_hor - 1) <= "
             "0.2 s", "robot.kd / robot.kp = 0.2 s", "contact spring",
             "got 100 / 29 = 3.448 s", "use mpc.n_hor >= 501 or mpc.horizon <= 5.8 s")
    _refused(apply_overrides(force_foam(), ["robot.kp=[300, 300, 300, 300, 50, 50, 1e6]"]),
             "mpc.horizon, mpc.n_hor", "robot.kd / robot.kp = 1e-05 s")
    # n_hor = 2 never moves the lagged model: refused by the config itself
    with pytest.raises(ValueError, match=r"mpc.n_hor: expected an integer >= 3"):
        apply_overrides(force_foam(), ["mpc.n_hor=2", "model.lag_s=0.2"])
    # at the limit (0.2 s) and with a slower lag the grid passes
    runner.check(apply_overrides(force_foam(), ["mpc.horizon=2", "mpc.n_hor=11",
                                                "model.lag_s=0"]))
    runner.check(apply_overrides(force_foam(), ["mpc.n_hor=3", "model.lag_s=0.2"]))


def test_the_force_reference_is_one_the_robot_can_exert():
    _refused(apply_overrides(force_foam(), ["reference.force=-1000"]),
             "reference.force: expected a force in [-25, 0] N", "foam's travel 0.05 m",
             "environment.stiffness = 500 N/m allows 25 N", "joint torque limits",
             "got -1000.0 N")
    _refused(apply_overrides(force_rigid(), ["reference.force=-300"]),
             "reference.force: expected a force in [-156.6, 0] N",
             "allow 156.6 N at the start configuration, gravity included", "got -300.0 N")
    _refused(apply_overrides(force_sine(), ["reference.sine_offset=-20",
                                            "reference.sine_amplitude=10"]),
             "reference.sine_amplitude, reference.sine_offset", ">= -25 N",
             "got -20.0 - 10.0 = -30.0 N")
    _refused(apply_overrides(chalk(), ["reference.board_force=500"]),
             "reference.board_force: expected a force into the board in [0, 144.3] N",
             "got 500.0 N")
    runner.check(apply_overrides(force_foam(), ["reference.force=-20"]))


def test_the_start_and_the_surface():
    _refused(apply_overrides(force_foam(), ["environment.point=[0.8, 0, 0.2]"]),
             "environment.point, environment.size: expected the tool's start position over "
             "the surface", "[0.1, 0.1] m", "[-0.3, 0.0] m")
    _refused(apply_overrides(force_foam(), ["robot.start_position=[0.5, 0, 0.1]"]),
             "robot.start_position: expected the tool to start on the outer side of the "
             "surface", "100 mm inside it")
    _refused(apply_overrides(chalk(), ["reference.lissajous_amplitude=[0.5, 0.1]"]),
             "environment.point, environment.size", "the Lissajous path", "[0.4, 0.4] m")
    _refused(apply_overrides(force_foam(), ["robot.start_position=[2, 0, 0.3]"]),
             "robot.start_position, robot.start_rotation: expected a start pose the robot "
             "reaches", "(2.0, 0.0, 0.3) m")
    _refused(apply_overrides(force_foam(), ["robot.q0=[0, 0, 0, -0.1, 0, 1.5, 0.7]"]),
             "robot.q0: expected a start configuration inside the prediction's joint limits",
             "q_margin = 0.05 rad", "q0[3] = -0.1 rad", "mpc.joint_limits = false")
    runner.check(apply_overrides(force_foam(), ["robot.q0=[0, 0, 0, -0.1, 0, 1.5, 0.7]",
                                                "mpc.joint_limits=false",
                                                "environment.point=[0.29, 0, 0.2]",
                                                "environment.size=[0.3, 0.3]"]))
    _refused(apply_overrides(force_foam(), ["robot.q0=[0, 0, 0, -0.1, 0, 1.5, 9]"]),
             "robot.q0[6] = 9 rad is outside the joint limits")
    _refused(apply_overrides(force_foam(), ["mpc.p_max[2]=0.1"]),
             "mpc.p_min, mpc.p_max: expected the start pose inside the workspace box",
             "p[2] = 0.22 outside [-inf, 0.1]")


def test_build_runs_the_same_checks():
    with pytest.raises(ValueError, match=r"reference.force: expected a force in \[-25, 0\] N"):
        runner.build(apply_overrides(force_foam(), ["reference.force=-1000",
                                                    "duration=0.1"]))


def test_chalk_task_lands_on_the_board_then_ramps_the_force_in():
    cfg = chalk()
    ref = cfg.reference
    p0 = np.array([0.547, 0.0, 0.88])
    task = R.build_task(cfg, p0, np.eye(3))
    t = np.array([0.0, ref.approach_time / 2, ref.approach_time, 1.0, 2.0])
    pos = task.position_ref(t)
    assert pos[0, 0] == pytest.approx(p0[0])
    assert p0[0] < pos[1, 0] < 0.55
    np.testing.assert_allclose(pos[2:, 0], 0.55)  # on the board from approach_time on
    np.testing.assert_allclose(pos[:, 1:], ref.path_at(t))  # the path from t = 0
    F = task.force_ref(t)
    np.testing.assert_allclose(F[:3, 0], 0.0)  # nothing asked for before landing
    np.testing.assert_allclose(F[3:, 0], ref.board_force)  # into the board (+x), ramped in
    assert np.all(F[:, 1:] == 0)
    # without a ramp the force is asked for from the start (the paper's task)
    flat = R.build_task(replace(cfg, reference=replace(ref, force_ramp_s=0.0)), p0, np.eye(3))
    np.testing.assert_allclose(flat.force_ref(t)[:, 0], ref.board_force)


def test_environment_contact_parameters_reach_the_simulator():
    board = R.build_environment(chalk())
    assert board.solref == TABLE_SOLREF and board.solreffriction == BOARD_FRICTION_SOLREF
    table = R.build_environment(force_rigid())
    assert table.solref == TABLE_SOLREF and table.solreffriction == (0.1, 1.0)


def test_the_loop_sends_stream_samples_and_logs_them_at_1khz():
    cfg = replace(force_rigid(), duration=0.2)
    log = R.simulate(cfg)
    K, N = 20, 10
    assert log["q_d_1k"].shape == (K * N, 7) and log["F_true_1k"].shape == (K * N, 6)
    np.testing.assert_allclose(log["t_1k"], (np.arange(K * N) + 1) * 1e-3)
    np.testing.assert_array_equal(log["q0"], log["q"][0])
    np.testing.assert_array_equal(log["contact_normal"], [0.0, 0.0, 1.0])
    # what the plant received is the stream: inside the limits, reaching each feasible target
    reached = ~log["limited"]
    np.testing.assert_allclose(log["q_d_1k"][N - 1::N][reached], log["q_d"][reached],
                               atol=1e-12)
    m = safety_metrics(log, cfg)
    assert m["velocity_violations"] == m["accel_violations"] == m["jerk_violations"] == 0


@pytest.mark.parametrize("model, n", [("panda", 7), ("iiwa14", 7), ("ur5e", 6), ("fr3", 7)])
def test_robot_model_builds_its_arm_with_its_gains_and_seed(model, n):
    cfg = apply_overrides(force_foam(), [f"robot.model={model}"])
    chain = R.build_chain(cfg)
    assert chain.name == model and chain.n == n
    kp, kd = R.joint_gains(cfg, chain)
    assert np.array_equal(kp, chain.default_kp) and np.array_equal(kd, chain.default_kd)
    q0 = R.start_configuration(cfg, chain)  # IK from the arm's own ready configuration
    assert q0.shape == (n,)
    plant = R.build_plant(cfg, chain, q0)
    assert plant.config.chain is chain and np.array_equal(plant.config.kp, kp)
    # the plant is built from the same chain: its inertia, its tool position at q0
    assert plant.model.nu == n  # one motor per joint (the foam adds a slide joint)
    meas = plant.reset(q0)
    assert np.allclose(meas.p_tool, cfg.robot.start_position, atol=1e-6)


def test_per_joint_keys_follow_the_robot_and_name_a_wrong_length():
    ur = apply_overrides(force_foam(), ["robot.model=ur5e"])
    for key in ("robot.kp", "robot.kd", "robot.q0", "robot.ik_seed", "mpc.w_q", "mpc.w_u",
                "mpc.w_du", "mpc.w_q_T"):
        cfg = apply_overrides(ur, [f"{key}=[1, 1, 1, 1, 1, 1, 1]"])
        with pytest.raises(ValueError, match=rf"{key}: expected 6 values, one per joint of "
                                             r"robot.model = 'ur5e' \('ur5e'\), got 7"):
            R.build_chain(cfg)
    # the Panda's chalk seed does not fit the UR5e: named, not silently used
    with pytest.raises(ValueError, match="robot.ik_seed: expected 6 values"):
        runner.check(apply_overrides(chalk(), ["robot.model=ur5e"]))
    # six values are taken as they are
    cfg = apply_overrides(ur, ["robot.kp=[400, 400, 300, 50, 50, 60]"])
    kp, kd = R.joint_gains(cfg, R.build_chain(cfg))
    assert kp[-1] == 60.0 and kd[-1] == R.build_chain(cfg).default_kd[-1]


def test_robot_urdf_builds_the_chain_from_the_file(tmp_path):
    from mpic.robot.chain import DATA_DIR, iiwa14

    keys = [f"robot.urdf={DATA_DIR / 'iiwa14.urdf'}", "robot.base_link=iiwa_link_0",
            "robot.tip_link=iiwa_link_ee", "robot.kp=[600, 600, 300, 300, 50, 50, 50]",
            "robot.kd=[180, 180, 80, 80, 10, 10, 10]"]
    cfg = apply_overrides(force_foam(), keys)
    chain = R.build_chain(cfg)
    ref = iiwa14(chain.tool)
    assert np.allclose(chain.joint_transforms, ref.joint_transforms, atol=1e-15)
    # a URDF names no base, tip or gains: each is required with it
    with pytest.raises(ValueError, match=r"robot.base_link: expected a value with robot.urdf"):
        R.build_chain(apply_overrides(force_foam(), keys[:1]))
    with pytest.raises(ValueError, match=r"robot.kp: expected a value with robot.urdf"):
        runner.check(apply_overrides(force_foam(), keys[:3]))
    # a missing link is named with the file
    bad = apply_overrides(cfg, ["robot.tip_link=iiwa_link_9"])
    with pytest.raises(ValueError, match=r"robot.urdf: expected a URDF file .*iiwa_link_9"):
        R.build_chain(bad)
    with pytest.raises(ValueError, match=r"robot.urdf: .*nope.urdf"):
        R.build_chain(apply_overrides(cfg, [f"robot.urdf={tmp_path / 'nope.urdf'}"]))


def test_a_lissajous_on_an_oblique_board_is_refused_naming_the_normal():
    _refused(apply_overrides(chalk(), ["environment.normal=[-0.9, 0.1, 0.0]"]),
             "environment.normal: a 'lissajous' reference lays its path out in the two world "
             "axes", "got (-0.9, 0.1, 0.0)")


def test_the_model_plane_is_where_the_tip_sphere_touches_the_tilted_surface():
    # the pushing tip (10 mm sphere, pointing down) meets a plane tilted by 15 deg while its tool
    # point is r (1 - cos 15 deg) = 0.34 mm out: the MPC's plane, and the approach's landing
    # point, are that far out along the normal; the paper's scenarios point straight into
    # their surfaces, so their model plane is the surface itself, exactly
    cfg = apply_overrides(SCENARIOS["force-tilted"](), ["environment.tilt_deg=15"])
    n = R.surface_normal(cfg)
    out = (R.model_surface_point(cfg) - np.asarray(cfg.environment.point)) @ n
    assert out == pytest.approx(0.01 * (1.0 - np.cos(np.radians(15.0))), rel=1e-12)
    assert np.allclose(R.model_plane(cfg).point, R.model_surface_point(cfg), atol=0)
    p0 = np.asarray(cfg.robot.start_position, dtype=float)
    task = R.build_task(cfg, p0, R.start_rotation(cfg))
    landing = task.position_ref(np.array([cfg.reference.approach_time]))[0]
    assert (landing - np.asarray(cfg.environment.point)) @ n == pytest.approx(out, rel=1e-9)
    shifted = apply_overrides(cfg, ["model.surface_offset_m=0.001"])
    assert ((R.model_surface_point(shifted) - R.model_surface_point(cfg)) @ n
            == pytest.approx(0.001, rel=1e-9))
    for name in ("force-foam", "force-rigid", "force-sine", "chalk", "force-foam-iiwa14"):
        c = SCENARIOS[name]()
        assert np.array_equal(R.model_surface_point(c), np.asarray(c.environment.point)), name


def test_quintic_plateaus_are_the_polynomials_values_bit_for_bit():
    """The ramp returns its plateaus without evaluating the polynomial: exactly what the
    polynomial gives there (the closed loop is sensitive to the last bit), NaN still NaN."""
    from mpic.scenarios.runner import _quintic

    for r in (np.ones(30), np.full(30, 3.0), np.zeros(30), np.full(30, -2.0),
              np.linspace(-1.0, 2.0, 30), np.array([5.0]), np.array([np.nan, 2.0]),
              np.array([-0.5, 1.0])):
        c = np.clip(r, 0.0, 1.0)
        want = c**3 * (10.0 - 15.0 * c + 6.0 * c**2)
        got = _quintic(r)
        assert np.array_equal(got, want, equal_nan=True)
        assert np.array_equal(np.signbit(got), np.signbit(want))


def test_the_mpc_makes_up_for_the_sensings_lag_unless_told_otherwise():
    cfg = force_foam()
    assert R.force_lag(cfg) == pytest.approx(1.0 / cfg.sensor.observer_gain) == 0.01
    assert R.force_lag(apply_overrides(cfg, ["sensor.observer_gain=400"])) == 1.0 / 400
    assert R.force_lag(apply_overrides(cfg, ["sensor.use_ft_sensor=true"])) == 0.0
    assert R.force_lag(apply_overrides(cfg, ["model.force_lag_s=0.002"])) == 0.002
    assert R.force_lag(apply_overrides(cfg, ["model.force_lag_s=0"])) == 0.0
    with pytest.raises(ValueError, match="model.force_lag_s"):
        apply_overrides(cfg, ["model.force_lag_s=-0.01"])
    assert R.build(cfg).mpc.force_lag_s == 0.01


def test_the_estimator_keeps_the_sensings_own_lag():
    # model.force_lag_s sets only the MPC's lead, not the lag the estimator undoes
    cfg = apply_overrides(force_foam(), ["model.estimate=true"])
    for over, mpc_lag, est_lag in ((), 0.01, 0.01), (("model.force_lag_s=0",), 0.0, 0.01), \
            (("model.force_lag_s=0.002", "sensor.observer_gain=400"), 0.002, 1.0 / 400), \
            (("sensor.use_ft_sensor=true", "model.force_lag_s=0.003"), 0.003, 0.0):
        c = apply_overrides(cfg, list(over))
        assert R.force_lag(c) == pytest.approx(mpc_lag)
        assert R.sensing_lag(c) == pytest.approx(est_lag)
    mpc = R.build(apply_overrides(cfg, ["model.force_lag_s=0"])).mpc
    assert mpc.force_lag_s == 0.0
    assert mpc.estimator.config.force_lag_s == pytest.approx(0.01)
