"""InteractionMPC: construction errors, and the run-time safety layer (fallbacks, limits)."""

import logging
from dataclasses import replace

import numpy as np
import pytest

from mpic.control.controller import ContactModel, InteractionMPC
from mpic.control.events import SafetyEvent
from mpic.control.safety import DeadlinePolicy, SafetyConfig
from mpic.control.workspace import TOL_M
from mpic.interaction.plane import Plane
from mpic.ocp.problem import Constraints, Weights
from mpic.ocp.references import Constant, PoseReference, References
from mpic.robot.chain import panda
from mpic.robot.kinematics import forward_kinematics
from mpic.robot.panda import Q_READY
from mpic.solver.options import Integrator, SolverOptions

KP = np.array([300.0, 300, 300, 300, 50, 50, 50])
KD = np.array([80.0, 80, 80, 80, 10, 10, 10])


@pytest.fixture(scope="module")
def mpc():
    chain = panda()
    pose = forward_kinematics(chain, Q_READY)
    refs = References(pose=PoseReference(Constant(pose.position + [0.05, 0.0, 0.0]),
                                         pose.rotation))
    # deadlines reported, not enforced: a loaded test machine must not change what is asserted
    return InteractionMPC(chain, KP, KD, Weights(7, p=[1e4, 1e4, 1e4, 10, 10, 10], u=0.1),
                          Constraints(), refs, ContactModel(kind="none"),
                          safety=SafetyConfig(deadline=DeadlinePolicy.REPORT))


def test_tracks_a_pose_and_commands_stay_smooth(mpc):
    """Free motion towards a pose 5 cm away: the command moves, is finite, rate-limited."""
    mpc.reset(Q_READY)
    q, prev = Q_READY.copy(), Q_READY.copy()
    for k in range(30):
        cmd = mpc.step(0.01 * k, q, np.zeros(6))
        assert cmd.fallback is None
        assert np.all(np.isfinite(cmd.q_d))
        assert np.all(np.abs(cmd.q_d - prev) <= mpc.chain.dq_max * mpc.dt + 1e-12)
        prev = cmd.q_d
        q = q + 0.5 * (cmd.q_d - q)  # a crude lagging robot
    p = forward_kinematics(mpc.chain, cmd.q_d).position
    p0 = forward_kinematics(mpc.chain, Q_READY).position
    assert p[0] - p0[0] > 0.01  # moved towards the target in x


def test_nan_measurement_falls_back_and_stays_continuous(mpc, caplog):
    mpc.reset(Q_READY)
    q = Q_READY.copy()
    good = [mpc.step(0.01 * k, q, np.zeros(6)) for k in range(5)]
    bad_q = q.copy()
    bad_q[3] = np.nan
    with caplog.at_level(logging.WARNING, logger="mpic.control"):
        cmd = mpc.step(0.05, bad_q, np.zeros(6))
    assert cmd.fallback.startswith("non-finite measurement")
    assert cmd.events & SafetyEvent.NONFINITE_MEASUREMENT
    assert "fallback" in caplog.text
    assert np.all(np.isfinite(cmd.q_d))
    # the previous solution carries on: no jump, within the rate limit
    assert np.all(np.abs(cmd.q_d - good[-1].q_d) <= mpc.chain.dq_max * mpc.dt + 1e-12)
    cmd2 = mpc.step(0.06, q, np.array([0, 0, np.inf, 0, 0, 0]))
    assert cmd2.fallback.startswith("non-finite measurement") and np.all(np.isfinite(cmd2.q_d))
    cmd3 = mpc.step(0.07, q, np.zeros(6))
    assert cmd3.fallback is None


def test_hold_when_no_previous_solution(mpc):
    mpc.reset(Q_READY)
    cmd = mpc.step(0.0, np.full(7, np.nan), np.zeros(6))
    assert cmd.fallback is not None
    np.testing.assert_array_equal(cmd.q_d, Q_READY)
    np.testing.assert_array_equal(cmd.dq_d, np.zeros(7))


def test_deadline_overrun_is_a_fallback():
    chain = panda()
    m = InteractionMPC(chain, KP, KD, Weights(7), Constraints(), References(),
                       ContactModel(kind="none"), deadline_s=1e-9)
    m.reset(Q_READY)
    cmd = m.step(0.0, Q_READY, np.zeros(6))
    assert cmd.fallback.startswith("deadline overrun")
    np.testing.assert_array_equal(cmd.q_d, Q_READY)


def test_joint_limit_clamp_is_reported(mpc):
    q = mpc.chain.q_max - 1e-4  # at the limits: any move outward is clamped
    mpc.reset(np.clip(q, mpc.chain.q_min, mpc.chain.q_max))
    mpc.q_d = mpc.chain.q_max.copy()
    cmd = mpc.step(0.0, q, np.zeros(6))
    assert np.all(cmd.q_d <= mpc.chain.q_max - 1e-3 + 1e-12)
    assert cmd.clamped is not None and "joint limit" in cmd.clamped


def test_bad_construction_and_calls(mpc):
    chain = panda()
    with pytest.raises(ValueError, match="positive semi-definite"):
        Weights(7, F=[0, 0, -1, 0, 0, 0])
    with pytest.raises(ValueError, match="F_min"):
        InteractionMPC(chain, KP, KD, Weights(7),
                       Constraints(F_min=[0, 0, 1, 0, 0, 0], F_max=[0, 0, -1, 0, 0, 0]),
                       References())
    with pytest.raises(ValueError, match="dimension 6"):
        InteractionMPC(chain, KP, KD, Weights(7), Constraints(),
                       References(F=Constant(np.zeros(3))))
    with pytest.raises(ValueError, match="kind: expected one of 'geometric', 'threshold'"):
        ContactModel(kind="magic")
    with pytest.raises(ValueError, match="plane: the geometric contact model needs a Plane"):
        ContactModel(kind="geometric")
    with pytest.raises(ValueError, match="plane: the threshold contact model needs a Plane"):
        ContactModel(kind="threshold")
    with pytest.raises(ValueError, match="plane: expected a Plane or None, got tuple"):
        ContactModel(kind="geometric", plane=([0, 0, 0], [0, 0, 1]))
    with pytest.raises(ValueError, match="force_rate: expected one of 'desired', 'actual'"):
        ContactModel(kind="none", force_rate="fast")
    mpc.reset(Q_READY)
    with pytest.raises(ValueError, match=r"q: expected shape \(7,\)"):
        mpc.step(0.0, np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError, match=r"F_ext: expected shape \(6,\)"):
        mpc.step(0.0, Q_READY, np.zeros(3))
    with pytest.raises(ValueError, match="outside the joint limits"):
        mpc.reset(Q_READY + 10.0)


def _pose_task(chain):
    pose = forward_kinematics(chain, Q_READY)
    return (Weights(7, p=[1e4, 1e4, 1e4, 10, 10, 10], u=0.1),
            References(pose=PoseReference(Constant(pose.position + [0.05, 0.0, 0.0]),
                                          pose.rotation)))


def test_the_constraints_input_box_holds_with_the_users_own_options():
    """Constraints(u_scale=0.1) with SolverOptions that leave the box open: the commands stay
    within 0.1 dq_max (they used to reach 1.0 dq_max); a looser explicit box is refused, a
    tighter one is used."""
    chain = panda()
    w, refs = _pose_task(chain)
    opts = SolverOptions(horizon=0.3, dt=0.01, n_hor=30, max_grad_iter=4)
    box = 0.1 * chain.dq_max
    mpc = InteractionMPC(chain, KP, KD, w, Constraints(u_scale=0.1), refs,
                         ContactModel(kind="none"), options=opts,
                         safety=SafetyConfig(deadline=DeadlinePolicy.REPORT))
    np.testing.assert_array_equal(mpc.options.u_max, box)
    np.testing.assert_array_equal(mpc.options.u_min, -box)
    mpc.reset(Q_READY)
    q, peak = Q_READY.copy(), 0.0
    for k in range(30):
        cmd = mpc.step(0.01 * k, q, np.zeros(6))
        assert cmd.fallback is None
        peak = max(peak, float(np.max(np.abs(cmd.q_d - q) / (0.01 * chain.dq_max))))
        q = cmd.q_d
    assert 0.05 < peak <= 0.1 * (1 + 1e-9)
    loose = replace(opts, u_min=tuple(-chain.dq_max), u_max=tuple(chain.dq_max))
    with pytest.raises(ValueError, match=r"options.u_min: expected an input box inside the "
                                         r"constraints' \|u\| <= u_max = \[0.2175, .* got "
                                         r"options.u_min\[0\] = -2.175"):
        InteractionMPC(chain, KP, KD, w, Constraints(u_scale=0.1), refs,
                       ContactModel(kind="none"), options=loose)
    tight = replace(opts, u_min=tuple(-0.5 * box), u_max=tuple(0.5 * box))
    m2 = InteractionMPC(chain, KP, KD, w, Constraints(u_scale=0.1), refs,
                        ContactModel(kind="none"), options=tight)
    np.testing.assert_array_equal(m2.options.u_max, 0.5 * box)
    with pytest.raises(ValueError, match=r"^options.u_max: expected shape \(7,\) \[rad/s\] \(one "
                                         r"per joint\), got \(2,\)$"):
        InteractionMPC(chain, KP, KD, w, Constraints(), refs, ContactModel(kind="none"),
                       options=replace(opts, u_min=None, u_max=(1.0, 1.0)))


def test_grid_step_gains_and_lag_are_checked_naming_the_options():
    chain = panda()
    w, refs = _pose_task(chain)
    free = ContactModel(kind="none")
    spring = ContactModel(kind="geometric", plane=Plane([0.5, 0.0, 0.2], [0.0, 0.0, 1.0],
                                                        margin=1e-3, band=0.02),
                          force_rate="actual")

    def mpc(contact=free, kd=KD, lag_s=0.0, deadline_s=None, **opt):
        o = SolverOptions(**{"horizon": 0.3, "dt": 0.01, "n_hor": 30, **opt})
        return InteractionMPC(chain, KP, kd, w, Constraints(), refs, contact, options=o,
                              lag_s=lag_s, deadline_s=deadline_s)

    with pytest.raises(ValueError, match=r"options.horizon, options.n_hor: expected a grid "
                                         r"step options.horizon / \(options.n_hor - 1\) <= "
                                         r"0.4 s .*kd / kp = 0.2 s.*got 100 / 29 = 3.448 s"):
        mpc(horizon=100.0)
    with pytest.raises(ValueError, match=r"<= 0.2 s .*the contact spring at its grid cap"):
        mpc(spring, horizon=3.0, n_hor=11)
    with pytest.raises(ValueError, match=r"options.horizon, options.n_hor, lag_s: .*"
                                         r"lag_s = 0.005 s"):
        mpc(lag_s=0.005)
    with pytest.raises(ValueError, match=r"kp, kd, lag_s: expected a prediction model that "
                                         r"some grid step keeps stable, got none with Euler "
                                         r".*use Heun or RK4, or lag_s = 0"):
        mpc(spring, lag_s=0.03, integrator=Integrator.EULER)
    with pytest.raises(ValueError, match=r"options.n_hor: expected an int >= 3"):
        mpc(n_hor=2)
    with pytest.raises(ValueError, match=r"kd: expected values > 0"):
        mpc(kd=np.where(np.arange(7) == 0, 0.0, KD))
    with pytest.raises(ValueError, match=r"lag_s: expected a finite value >= 0 s .* got nan"):
        mpc(lag_s=np.nan)
    with pytest.raises(ValueError, match=r"^options.dt: expected a finite value > 0 s \(the MPC "
                                         r"period\), got 0.0$"):
        mpc(dt=0.0)
    for bad in (0.0, np.nan, "soon"):
        with pytest.raises(ValueError, match=r"^deadline_s: expected (a value > 0 s \(inf "
                                             r"allowed\)|a number), got "):
            mpc(deadline_s=bad)
    mpc(spring, horizon=2.0, n_hor=11)  # 0.2 s: at the limit, accepted


def test_a_force_weight_needs_a_contact_stiffness():
    chain = panda()
    w = Weights(7, F=[0, 0, 1.0, 0, 0, 0])
    refs = References(F=Constant([0, 0, -2.0, 0, 0, 0]))
    for contact in (ContactModel(kind="none"),
                    ContactModel(kind="geometric",
                                 plane=Plane([0.5, 0, 0.2], [0, 0, 1.0], stiffness=0.0))):
        with pytest.raises(ValueError, match=r"weights.F, contact: a force weight needs a "
                                             r"contact model with a stiffness > 0"):
            InteractionMPC(chain, KP, KD, w, Constraints(), refs, contact)


def test_force_lag_advances_the_measured_wrench_along_the_models_force_rate():
    # a measurement lagging the true wrench by force_lag_s (first order): the prediction starts
    # from F + lag s K̄ J dq (lagged model, force rate of the actual motion), K̄ the step's
    chain = panda()
    pose = forward_kinematics(chain, Q_READY)
    plane = Plane(pose.position + [0.0, 0.0, 0.001], [0.0, 0.0, 1.0], stiffness=500.0)  # 1 mm in
    contact = ContactModel(kind="geometric", plane=plane, force_rate="actual")
    refs = References(F=Constant([0.0, 0.0, -2.0, 0.0, 0.0, 0.0]),
                      pose=PoseReference(Constant(pose.position), pose.rotation))
    weights = Weights(7, p=[1e4, 1e4, 0, 10, 10, 10], F=[0, 0, 1, 0, 0, 0], u=0.1)
    F = np.array([0.0, 0.0, -0.5, 0.0, 0.0, 0.0])
    dq = np.array([0.0, 0.02, 0.0, -0.03, 0.0, 0.01, 0.0])
    x0 = {}
    for lag in (0.0, 0.01):
        mpc = InteractionMPC(chain, KP, KD, weights, Constraints(), refs, contact, lag_s=0.03,
                             safety=SafetyConfig(deadline=DeadlinePolicy.REPORT),
                             force_lag_s=lag)
        assert mpc.force_lag_s == lag
        mpc.reset(Q_READY)
        cmd = mpc.step(0.0, Q_READY, F, dq=dq)
        assert cmd.fallback is None
        x0[lag] = mpc.solver.workspace.x[0].copy()
        K = mpc._stiffness(Q_READY, F)
    lay = mpc.ocp.layout
    J = mpc._kin.J
    s, _ = plane.indicator(pose.position)
    assert s == 1.0
    np.testing.assert_allclose(x0[0.0][lay.F], F, atol=0)
    np.testing.assert_allclose(x0[0.01][lay.F], F + 0.01 * s * (K @ (J @ dq)), rtol=1e-12,
                               atol=1e-15)
    assert abs(x0[0.01][lay.F][2] - F[2]) > 1e-4  # the lead is real
    for bad in (-0.01, np.nan, np.inf):
        with pytest.raises(ValueError, match="force_lag_s"):
            InteractionMPC(chain, KP, KD, weights, Constraints(), refs, contact,
                           force_lag_s=bad)


def test_force_lag_with_the_desired_force_rate_leads_along_the_previous_plans_input():
    # the paper's force rate (14) Ḟ = K̄ J q̇_d: the lead takes the input at t of the previous
    # plan (first step: none, no lead from the input), K̄ the equivalent stiffness (12)
    chain = panda()
    pose = forward_kinematics(chain, Q_READY)
    plane = Plane(pose.position + [0.0, 0.0, 0.001], [0.0, 0.0, 1.0], stiffness=500.0)
    contact = ContactModel(kind="geometric", plane=plane, force_rate="desired")
    refs = References(F=Constant([0.0, 0.0, -2.0, 0.0, 0.0, 0.0]),
                      pose=PoseReference(Constant(pose.position + [0.02, 0.0, 0.0]),
                                         pose.rotation))
    weights = Weights(7, p=[1e4, 1e4, 0, 10, 10, 10], F=[0, 0, 1, 0, 0, 0], u=0.1)
    F = np.array([0.0, 0.0, -0.5, 0.0, 0.0, 0.0])
    lag = 0.01
    mpc = InteractionMPC(chain, KP, KD, weights, Constraints(), refs, contact,
                         safety=SafetyConfig(deadline=DeadlinePolicy.REPORT), force_lag_s=lag)
    mpc.reset(Q_READY)
    lay = mpc.ocp.layout
    assert mpc.step(0.0, Q_READY, F).fallback is None
    np.testing.assert_array_equal(mpc.solver.workspace.x[0][lay.F], F)  # u(0) unknown: 0
    u_prev, q_d = mpc._prev_u.copy(), mpc.q_d.copy()
    assert np.abs(u_prev).max() > 1e-3  # the plan moves: the lead below is not zero
    cmd = mpc.step(0.004, Q_READY, F)
    assert cmd.fallback is None
    tau = mpc.ocp.tau
    w = 0.004 / tau[1]
    u_now = (1.0 - w) * u_prev[0] + w * u_prev[1]  # the previous plan's input at t
    K = mpc._stiffness(Q_READY, F)
    s, _ = plane.indicator(pose.position)
    want = F + lag * s * (K @ (mpc._kin.J @ u_now))
    x0 = mpc.solver.workspace.x[0]
    np.testing.assert_allclose(x0[lay.F], want, rtol=1e-12, atol=1e-15)
    assert abs(x0[lay.F][2] - F[2]) > 1e-5
    np.testing.assert_array_equal(x0[lay.q_d], q_d)


def _pushed_against_a_face(depth_m, ref_offset_m):
    """An MPC at Q_READY with a workspace face ``depth_m`` below the tool and a constant pose
    reference ``ref_offset_m`` (3,) from the tool; returns (chain, mpc, z_max)."""
    chain = panda()
    pose = forward_kinematics(chain, Q_READY)
    inf = np.inf
    z_max = pose.position[2] - depth_m
    cons = Constraints(p_max=[inf, inf, z_max, inf, inf, inf])
    refs = References(pose=PoseReference(Constant(pose.position + np.asarray(ref_offset_m)),
                                         pose.rotation))
    mpc = InteractionMPC(chain, KP, KD, Weights(7, p=[1e4, 1e4, 1e4, 10, 10, 10], u=0.1),
                         cons, refs, ContactModel(kind="none"),
                         safety=SafetyConfig(deadline=DeadlinePolicy.REPORT))
    mpc.reset(Q_READY)
    return chain, mpc, z_max


def test_a_projected_command_is_rate_limited_again():
    # a workspace face 3 cm below the tool: its projection would move the command there in
    # one period; rate-limited again it approaches the face at the rate limit, never jumps
    chain, mpc, z_max = _pushed_against_a_face(0.03, (0.0, 0.0, 0.0))
    rate = chain.dq_max * mpc.dt
    prev, q = Q_READY.copy(), Q_READY.copy()
    for k in range(60):
        cmd = mpc.step(0.01 * k, q, np.zeros(6))
        assert np.all(np.abs(cmd.q_d - prev) <= rate * (1 + 1e-12)), k
        if k == 0:
            assert cmd.events & SafetyEvent.WORKSPACE_LIMIT and cmd.events & SafetyEvent.RATE_LIMIT
            assert "rate limit after the projection" in cmd.clamped
        prev, q = cmd.q_d, cmd.q_d
    assert forward_kinematics(chain, cmd.q_d).position[2] <= z_max + 1e-4  # reached the face


def test_the_input_rate_cost_starts_from_the_command_actually_sent():
    # with w_du > 0 the step from the last input is costed: after a hold, a clamp or a cold
    # restart that input is the dq_d sent, not the solver's own (shifted) plan
    from mpic.solver import _layout as SL

    chain = panda()
    pose = forward_kinematics(chain, Q_READY)
    refs = References(pose=PoseReference(Constant(pose.position + [0.05, 0.0, 0.0]),
                                         pose.rotation))
    m = InteractionMPC(chain, KP, KD, Weights(7, p=[1e4, 1e4, 1e4, 10, 10, 10], u=0.1,
                                              du=1e-2),
                       Constraints(), refs, ContactModel(kind="none"),
                       safety=SafetyConfig(deadline=DeadlinePolicy.REPORT))
    ws, ist = m.solver.workspace, m.solver._ist
    # a hold before any solution sends dq_d = 0: the next solve's rate cost starts from it
    m.reset(Q_READY)
    held = m.step(0.0, np.full(7, np.nan), np.zeros(6))
    np.testing.assert_array_equal(held.dq_d, np.zeros(7))
    m.step(0.01, Q_READY, np.zeros(6))
    assert ist[SL.I_HAS_LAST] == 1
    np.testing.assert_array_equal(ws.u_last, held.dq_d)
    # a clamped command at the joint limits
    qm = chain.q_max - 1e-4
    m.reset(qm)
    m.q_d = chain.q_max.copy()
    cl = m.step(0.0, qm, np.zeros(6))
    assert cl.clamped is not None and not np.array_equal(cl.dq_d, m.solver.workspace.u[0])
    assert ist[SL.I_LAST_GIVEN] == 1  # for the next step's solve
    np.testing.assert_array_equal(ws.u_last, cl.dq_d)
    # a cold restart (the safety layer's) keeps the last command sent as the last input
    m.reset(Q_READY)
    sent = m.step(0.0, Q_READY, np.zeros(6))
    m._cold_restart()
    m.step(0.01, Q_READY, np.zeros(6))
    assert ist[SL.I_HAS_LAST] == 1
    np.testing.assert_array_equal(ws.u_last, sent.dq_d)


def test_a_projected_command_settles_on_a_face_it_is_pushed_against():
    # the reference lies beyond a workspace face 8 cm below the tool: the command is projected
    # onto the face every period, and the re-limited step (shortened along its own direction,
    # not clipped joint by joint, which turned it off the face) settles there instead of
    # cycling around it at the full joint rate
    chain, mpc, z_max = _pushed_against_a_face(0.08, (0.1, 0.1, 0.0))
    rate = chain.dq_max * mpc.dt
    prev, q = Q_READY.copy(), Q_READY.copy()
    ratio, z = [], []
    for k in range(400):
        cmd = mpc.step(0.01 * k, q, np.zeros(6))
        ratio.append(np.max(np.abs(cmd.q_d - prev) / rate))
        z.append(forward_kinematics(chain, cmd.q_d).position[2])
        prev, q = cmd.q_d, cmd.q_d
    assert max(ratio) <= 1 + 1e-12  # never a jump
    assert max(z[200:]) <= z_max + TOL_M  # inside the box from 2 s on
    assert max(ratio[300:]) < 0.1, max(ratio[300:])  # settled, not cycling at the rate limit


#: Run in a fresh interpreter by the test below (a dispatcher keeps what an earlier test in this
#: process compiled or loaded): each scenario's closed loop for 1 s, through the landing ramp's
#: end (the reference kernels take over from the closures), the first touch and the force
#: ramp's end, recording every specialisation a numba dispatcher adds inside the controller's
#: steps (a compile or a load from the cache both add one) and whether each reference's kernel
#: both declined and accepted there.
_LOADS_AFTER_WARM_UP = """
import json, sys
from dataclasses import replace
from numba.core.dispatcher import Dispatcher
from mpic.ocp.references import Kernel
from mpic.scenarios.config import apply_overrides
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import simulate

added, accepted, on = [], {}, [False]
add = Dispatcher.add_overload
def recording(self, cres):
    if on[0]:
        added.append(self.py_func.__module__ + "." + self.py_func.__qualname__)
    return add(self, cres)
Dispatcher.add_overload = recording
write = Kernel.write
def write_seen(self, out, t):
    if on[0]:
        accepted.setdefault(self.name, set()).add(bool(self.kernel(out, t, *self.args)))
    write(self, out, t)
Kernel.write = write_seen

def recorded(step):
    def wrapped(*args, **kw):
        on[0] = True
        try:
            return step(*args, **kw)
        finally:
            on[0] = False
    return wrapped

import numpy as np

class Probe:
    def __init__(self, odd): self.odd = odd
    def controller_kw(self): return {}
    def attach(self, setup): setup.mpc.step = recorded(setup.mpc.step)
    def sense(self, k, t, q, dq, F):
        if not self.odd:
            return t, q, dq, F
        q = q.copy()
        q.setflags(write=False)  # read-only, a float32 time and velocity, a strided wrench
        return np.float32(t), q, dq.astype(np.float32), np.repeat(F, 2)[::2]
    def act(self, k, plant): pass

result = {}
for case in sys.argv[1:]:  # [odd:]NAME[@KEY=VALUE...]
    added.clear(); accepted.clear()
    odd = case.startswith("odd:")
    name, *overrides = case.removeprefix("odd:").split("@")
    cfg = replace(apply_overrides(SCENARIOS[name](), overrides), duration=1.0)
    log = simulate(cfg, faults=Probe(odd))
    touched = bool((log["F_true"][:, :3] ** 2).sum(axis=1).max() > 0.0)
    result[case] = {"added": added[:], "touched": touched,
                    "accepted": {k: sorted(v) for k, v in accepted.items()}}
print(json.dumps(result))
"""


def test_no_compiled_path_loads_after_the_warm_up():
    # construction's warm-up runs every compiled path a step takes later too: the first step
    # after the landing ramp (reference kernels instead of closures), the first touch (the
    # supervisor's depth of the held command: a ~4-12 ms load of its kernel at step 46-58,
    # bench's step max) and a touch 10 mm early, declared or not (the command projected onto
    # the force cap, then rate-limited again: a 4.5 ms load at the touch) add no
    # specialisation in the control loop; neither do a float32 time and velocity, a read-only
    # q or a strided wrench ("odd:": step() works on its own float64 copies)
    import json
    import subprocess
    import sys

    early = "force-foam@model.surface_offset_m=-0.01"
    out = subprocess.run([sys.executable, "-c", _LOADS_AFTER_WARM_UP, "chalk", "force-foam",
                          early, early + "@safety.surface_uncertainty_m=0.01",
                          "odd:chalk"],
                         capture_output=True, text=True, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    for name, r in result.items():
        assert r["touched"], name
        assert r["accepted"] == {"force": [False, True], "position": [False, True]}, (name, r)
        assert r["added"] == [], (name, r["added"])


def test_the_first_step_compiles_nothing():
    # construction's warm-up calls every per-step kernel with the argument types step()
    # passes (the anchor's array layout, the force lead): the first control period loads no
    # new specialisation from numba's cache (it did: 15 ms for the first force-foam step)
    from mpic.ocp.state_kernels import initial_state_kernel, lead_kernel
    from mpic.scenarios.config import apply_overrides
    from mpic.scenarios.registry import SCENARIOS
    from mpic.scenarios.runner import build

    setup = build(apply_overrides(SCENARIOS["force-foam"](), ["duration=0.1"]))
    assert setup.mpc.force_lag_s > 0.0
    setup.mpc.reset(setup.q0)
    before = (len(initial_state_kernel.signatures), len(lead_kernel.signatures))
    setup.mpc.step(0.0, setup.q0, np.zeros(6))
    assert (len(initial_state_kernel.signatures), len(lead_kernel.signatures)) == before
