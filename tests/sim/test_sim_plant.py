"""Plant: PD law, interpolation, holding, step response, determinism, input checks, warnings."""

import importlib
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from sim_helpers import ik  # noqa: E402

from mpic.robot.chain import panda
from mpic.robot.panda import KD as PANDA_KD
from mpic.robot.panda import KP as PANDA_KP
from mpic.sim import (
    FoamBlock,
    ObserverConfig,
    Plant,
    PlantConfig,
    RigidSurface,
    SimulationError,
)

P = importlib.import_module("mpic.robot.panda")  # the parameter module, not chain.panda()


def _full_M(plant):
    M = np.zeros((plant.model.nv, plant.model.nv))
    mujoco.mj_fullM(plant.model, plant.data, M)
    return M[: plant.n, : plant.n]


def test_default_gains_are_well_damped_at_the_ready_pose():
    plant = Plant(PlantConfig())
    M = np.diag(_full_M(plant))
    ratio = PANDA_KD**2 / (4 * PANDA_KP * M)
    assert np.all(ratio > 3.0)  # D^2 >> 4 K_P M, the premise of model (7)
    assert np.all(PANDA_KD * 1e-3 / M < 0.2)  # explicit 1 kHz damping far from unstable


def test_gravity_compensation_equals_mujoco_bias_at_rest():
    plant = Plant(PlantConfig())
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(P.Q_MIN, P.Q_MAX)
        d = mujoco.MjData(plant.model)
        d.qpos[:7] = q
        mujoco.mj_forward(plant.model, d)
        assert np.allclose(plant.gravity_torque(q), d.qfrc_bias[:7], atol=1e-12)


def test_free_space_hold_drifts_less_than_1e_4_rad_in_5_s():
    plant = Plant(PlantConfig())
    q0 = plant.config.q0
    for _ in range(500):
        m = plant.step(q0)
    assert m.t == pytest.approx(5.0)
    assert np.max(np.abs(m.q - q0)) < 1e-4
    assert np.max(np.abs(m.F_ext_true)) == 0.0


@pytest.mark.parametrize("joint", [1, 3, 5])
def test_step_response_matches_second_order_and_first_order_models(joint):
    plant = Plant(PlantConfig(control_dt=1e-3))
    q0 = plant.config.q0.copy()
    step = 0.05
    q_d = q0.copy()
    q_d[joint] += step
    m_jj = _full_M(plant)[joint, joint]
    k, d = plant.config.kp[joint], plant.config.kd[joint]
    t, q = [], []
    for _ in range(1500):
        m = plant.step(q_d)
        t.append(m.t)
        q.append(m.q[joint] - q0[joint])
    t, q = np.array(t), np.array(q)
    s1, s2 = np.roots([m_jj, d, k])
    second = step * (1 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2))
    first = step * (1 - np.exp(-k / d * t))  # model (7)
    err2 = np.max(np.abs(q - second)) / step
    err1 = np.max(np.abs(q - first)) / step
    print(f"joint {joint + 1}: max mismatch 2nd-order {err2:.4f}, first-order (7) {err1:.4f}")
    assert err2 < 0.03  # coupling to the other joints and the 1 ms command ramp
    assert err1 < 0.06
    assert q[-1] == pytest.approx(step, rel=5e-3)


def test_inverse_dynamics_law_decouples_the_joints():
    kp, kd = np.full(7, 100.0), np.full(7, 25.0)
    plant = Plant(PlantConfig(control_law="inverse_dynamics", kp=kp, kd=kd, control_dt=1e-3))
    q0 = plant.config.q0.copy()
    q_d = q0 + np.array([0.05, -0.04, 0.03, 0.05, -0.05, 0.05, 0.1])
    t, q = [], []
    for _ in range(800):
        m = plant.step(q_d)
        t.append(m.t)
        q.append(m.q - q0)
    t, q = np.array(t), np.array(q)
    s1, s2 = np.roots([1.0, 25.0, 100.0])
    shape = 1 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2)
    ref = shape[:, None] * (q_d - q0)[None, :]
    assert np.max(np.abs(q - ref)) < 0.01 * np.max(np.abs(q_d - q0))


def test_command_is_interpolated_linearly_over_the_period():
    """One 5 ms period ramping q0 -> q1 equals five 1 ms periods with the ramp's points."""
    plant = Plant(PlantConfig(control_dt=5e-3))
    q0 = plant.config.q0
    q1 = q0 + 0.01
    m = plant.step(q1)
    assert np.allclose(m.q_d, q1)  # the ramp ends on the new command
    by_hand = Plant(PlantConfig(control_dt=1e-3))
    for k in range(5):
        m_hand = by_hand.step(q0 + (k + 1) / 5 * (q1 - q0))
    assert np.array_equal(m_hand.q, m.q)
    held = Plant(PlantConfig(control_dt=1e-3))
    for _ in range(5):
        m_step = held.step(q1)  # a step instead of a ramp: a different motion
    assert not np.allclose(m_step.q, m.q, atol=1e-9)


def test_per_step_commands_are_applied_as_given():
    """An (N, n) command applies row k during physics step k: the linear ramp's rows reproduce
    the (n,) step bit for bit, and the applied commands come back in Measurement.q_d_1k."""
    a = Plant(PlantConfig())
    b = Plant(PlantConfig())
    q0 = a.config.q0
    N = a.config.substeps
    q1, q2 = q0 + 0.01, q0 - 0.005
    ramp1 = q0 + np.arange(1, N + 1)[:, None] / N * (q1 - q0)
    ramp2 = q1 + np.arange(1, N + 1)[:, None] / N * (q2 - q1)
    ma1, mb1 = a.step(q1), b.step(ramp1)
    ma2, mb2 = a.step(q2), b.step(ramp2)
    np.testing.assert_array_equal(ma2.q_d_1k, ramp2)
    np.testing.assert_array_equal(mb2.q_d_1k, ramp2)
    for x, y in ((ma1, mb1), (ma2, mb2)):
        assert np.array_equal(x.q, y.q) and np.array_equal(x.dq, y.dq)
        assert np.array_equal(x.q_d, y.q_d)
    # an (n,) command after (N, n) ones ramps from the last applied row
    m = b.step(q0)
    np.testing.assert_allclose(m.q_d_1k[0], ramp2[-1] + (q0 - ramp2[-1]) / N)
    # a held command is not the ramp: a different motion
    c = Plant(PlantConfig())
    mc = c.step(np.tile(q1, (N, 1)))
    assert not np.allclose(mc.q, ma1.q, atol=1e-9)


def test_true_wrench_per_physics_step_and_its_mean():
    table = RigidSurface.table(height=0.47, center=(0.31, 0.0))
    plant = Plant(PlantConfig(environment=table))
    q0 = plant.config.q0
    assert plant.measure().F_ext_true_1k.shape == (0, 6)
    assert plant.measure().q_d_1k.shape == (0, 7)
    q_d = ik(plant, [0.31, 0.0, 0.46], q0)
    peaks = []
    for _ in range(40):
        m = plant.step(q_d)
        assert m.F_ext_true_1k.shape == (plant.config.substeps, 6)
        np.testing.assert_allclose(m.F_ext_true, m.F_ext_true_1k.mean(axis=0), atol=1e-12)
        np.testing.assert_allclose(m.F_ext_true_1k[-1], plant.contact_wrench(), atol=1e-12)
        peaks.append(np.max(np.abs(m.F_ext_true_1k[:, 2])))
    assert max(peaks) > 1.0  # the touch is in there


@pytest.mark.parametrize(
    "shape, match", [((9, 7), r"\(10, 7\)"), ((10, 6), r"\(10, 7\)"), ((1, 10, 7), "shape")])
def test_per_step_commands_of_the_wrong_shape_are_rejected(shape, match):
    plant = Plant(PlantConfig())
    with pytest.raises(ValueError, match=match):
        plant.step(np.broadcast_to(plant.config.q0[: shape[-1]], shape))
    assert plant.time == 0.0


def test_a_bad_row_of_per_step_commands_is_named():
    plant = Plant(PlantConfig())
    q = np.tile(plant.config.q0, (10, 1))
    q[4, 3] = 0.5  # beyond joint 4's upper limit
    with pytest.raises(ValueError, match=r"q_d\[4\]\[3\].*joint limits"):
        plant.step(q)
    q[4, 3] = np.nan
    with pytest.raises(ValueError, match=r"q_d\[4\].*finite"):
        plant.step(q)
    assert plant.time == 0.0


def test_torque_saturates_at_the_limits():
    plant = Plant(PlantConfig())
    q0 = plant.config.q0
    q_d = np.clip(q0 + np.array([1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0]), P.Q_MIN, P.Q_MAX)
    m = plant.step(q_d)
    assert np.all(np.abs(m.tau_measured) <= P.TAU_MAX + 1e-12)
    assert np.any(np.isclose(np.abs(m.tau_measured), P.TAU_MAX))


def test_same_seed_same_trajectory_and_other_seed_differs():
    obs = ObserverConfig(force_noise_std=0.2, torque_noise_std=0.05)
    env = FoamBlock(surface_point=(0.31, 0.0, 0.47))

    def run(seed):
        plant = Plant(PlantConfig(environment=env, observer=obs, seed=seed))
        q_d = plant.config.q0 + np.array([0.0, 0.05, 0.0, -0.05, 0.0, 0.05, 0.0])
        out = [np.concatenate([m.q, m.F_ext, m.F_ext_true]) for m in
               (plant.step(q_d) for _ in range(60))]
        return np.array(out)

    a, b, c = run(3), run(3), run(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, 7:13], c[:, 7:13])


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.full(7, np.nan), "finite"),
        (np.array([0.0, 0.0, 0.0, -1.0, 0.0, np.inf, 0.0]), "finite"),
        (np.zeros(6), "shape"),
        (np.zeros((7, 1)), "shape"),
        (np.array([0.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0]), "joint limits"),
    ],
)
def test_bad_commands_are_rejected_before_mujoco(bad, match):
    plant = Plant(PlantConfig())
    state = plant.data.qpos.copy()
    with pytest.raises(ValueError, match=match):
        plant.step(bad)
    assert plant.time == 0.0
    assert np.array_equal(plant.data.qpos, state)


def test_config_validation():
    with pytest.raises(ValueError, match="integer multiple"):
        PlantConfig(control_dt=2.5e-3)
    with pytest.raises(ValueError, match=r"^ft_sensor: expected a bool, got 1$"):
        PlantConfig(ft_sensor=1)
    for bad in (1.0, True, "3"):
        with pytest.raises(ValueError, match=rf"^seed: expected an int, got {bad!r}$"):
            PlantConfig(seed=bad)
    with pytest.raises(ValueError, match="kp"):
        PlantConfig(kp=np.ones(6))
    with pytest.raises(ValueError, match="kd"):
        PlantConfig(kd=-np.ones(7))
    with pytest.raises(ValueError, match="control_law"):
        PlantConfig(control_law="pid")
    with pytest.raises(ValueError, match="environment"):
        PlantConfig(environment=("table",))
    with pytest.raises(ValueError, match="gain"):
        PlantConfig(observer=ObserverConfig(gain=2000.0))
    with pytest.raises(ValueError, match=r"gain: expected a finite value > 0 1/s, got 0.0"):
        ObserverConfig(gain=0.0)
    with pytest.raises(ValueError, match=r"rcond: expected a finite value >= 0, got -1.0"):
        ObserverConfig(rcond=-1.0)
    with pytest.raises(ValueError, match=r"force_noise_std: expected a number, got '0.1'"):
        ObserverConfig(force_noise_std="0.1")
    with pytest.raises(ValueError, match=r"physics_dt: expected a finite value > 0 s, got -0.001"):
        PlantConfig(physics_dt=-1e-3)
    with pytest.raises(ValueError, match="q0"):
        PlantConfig(q0=np.zeros(7))  # joint 4 must be negative
    with pytest.raises(ValueError, match="force_bias"):
        ObserverConfig(force_bias=np.zeros(3))
    assert PlantConfig(control_dt=0.01).substeps == 10


def test_mujoco_warnings_become_errors():
    plant = Plant(PlantConfig())
    plant.data.qvel[0] = 1e12  # MuJoCo flags this as a bad velocity
    with pytest.raises(SimulationError, match="BADQVEL"):
        plant.step(plant.config.q0)


def test_reset_restores_time_and_state():
    plant = Plant(PlantConfig())
    q0 = plant.config.q0
    a = [plant.step(q0 + 0.02).q for _ in range(10)]
    plant.reset()
    assert plant.time == 0.0
    assert np.array_equal(plant.measure().q, q0)
    b = [plant.step(q0 + 0.02).q for _ in range(10)]
    assert np.array_equal(np.array(a), np.array(b))


def test_ft_sensor_reads_the_contact_wrench_at_static_contact():
    table = RigidSurface.table(height=0.47, center=(0.31, 0.0))
    plant = Plant(PlantConfig(environment=table, ft_sensor=True))
    q0 = plant.config.q0
    q_d = ik(plant, [0.31, 0.0, 0.46], q0)
    for _ in range(150):
        m = plant.step(q_d)
    assert m.F_ext_true[2] < -2.0
    assert np.allclose(m.F_ft, m.F_ext_true, atol=1e-3 * np.linalg.norm(m.F_ext_true))


def test_render_gives_an_rgb_frame():
    code = (
        "import numpy as np\n"
        "from mpic.sim import Plant, PlantConfig, RigidSurface\n"
        "img = Plant(PlantConfig(environment=RigidSurface.table(height=0.3))).render(160, 120)\n"
        "print(img.shape, img.dtype, float(img.std()))\n"
    )
    env = dict(os.environ, MUJOCO_GL="egl")
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120)
    if res.returncode != 0:
        pytest.skip(f"offscreen rendering unavailable: {res.stderr.strip()[-200:]}")
    shape, dtype, std = res.stdout.strip().rsplit(" ", 1)[0], None, float(res.stdout.split()[-1])
    assert "(120, 160, 3) uint8" in res.stdout, (shape, dtype)
    assert std > 5  # not a blank frame


def test_non_panda_chain_runs():
    from mpic.robot.chain import SerialChain, Tool, homogeneous
    from mpic.sim import LinkInertia

    chain = SerialChain.from_joint_origins(
        "two", xyz=[[0, 0, 0.3], [0.3, 0, 0]], rpy=[[0, 0, 0], [0, 0, 0]],
        axis=[[0, 0, 1], [0, 1, 0]], flange_transform=homogeneous(t=[0.3, 0, 0]),
        tool=Tool.pushing_tip(), q_min=[-2, -2], q_max=[2, 2], dq_max=[1, 1], tau_max=[50, 50],
    )
    inertia = LinkInertia(
        [2.0, 1.0], [[0.1, 0, 0], [0.15, 0, 0]], [[0.01, 0.02, 0.02, 0, 0, 0]] * 2
    )
    plant = Plant(PlantConfig(chain=chain, inertia=inertia, kp=[100, 50], kd=[30, 15],
                              q0=[0.0, 0.3]))
    for _ in range(500):
        m = plant.step([0.2, 0.5])
    assert np.allclose(m.q, [0.2, 0.5], atol=1e-4)
    assert panda().n == 7


def test_measure_is_repeatable_within_a_period():
    plant = Plant(PlantConfig(observer=ObserverConfig(force_noise_std=0.5)))
    a = plant.step(plant.config.q0)
    b = plant.measure()
    assert np.array_equal(a.F_ext, b.F_ext) and np.array_equal(a.q, b.q)
    c = plant.step(plant.config.q0)
    assert not np.array_equal(a.F_ext, c.F_ext)


def test_mass_matrix_is_symmetric_positive_and_matches_the_dynamics():
    """M(q) from the plant equals MuJoCo's own (mj_step1) M at the same state."""
    import mujoco

    from mpic.robot.panda import Q_READY
    from mpic.sim.plant import Plant, PlantConfig

    plant = Plant(PlantConfig())
    M = plant.mass_matrix(Q_READY)
    assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)
    plant.reset(Q_READY)
    full = np.zeros((plant.model.nv, plant.model.nv))
    mujoco.mj_forward(plant.model, plant.data)
    mujoco.mj_fullM(plant.model, plant.data, full)
    np.testing.assert_allclose(M, full[:7, :7], rtol=1e-12, atol=1e-12)


def test_render_view_and_trace_read_the_state_only():
    plant = Plant(PlantConfig(environment=RigidSurface.table(height=0.3)))
    view = {"lookat": (0.5, 0.0, 0.3), "distance": 0.8, "azimuth": 90.0, "elevation": -30.0}
    try:
        plain = plant.render(160, 120, view, fast=True)
    except Exception as e:  # noqa: BLE001
        pytest.skip(f"offscreen rendering unavailable: {type(e).__name__}: {e}")
    q, qvel, t = plant.data.qpos.copy(), plant.data.qvel.copy(), plant.time
    square = np.array([[0.45, -0.05, 0.301], [0.55, -0.05, 0.301], [0.55, 0.05, 0.301],
                       [0.45, 0.05, 0.301], [0.45, -0.05, 0.301]])
    traced = plant.render(160, 120, view, trace=[square], trace_rgba=(1, 0, 0, 1), fast=True)
    assert traced.shape == plain.shape == (120, 160, 3)
    changed = np.any(traced != plain, axis=2)
    assert changed.sum() > 50  # the square is drawn
    assert np.all(traced[changed][:, 0] >= traced[changed][:, 1])  # in red
    assert np.array_equal(plant.data.qpos, q) and np.array_equal(plant.data.qvel, qvel)
    assert plant.time == t
    assert np.array_equal(plant.render(160, 120, view, fast=True), plain)
