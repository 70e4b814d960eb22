"""The controller's safety layer around the solver: force limit, references, deadline policy,
plausibility and contact supervision as the controller applies them (unit level; the closed
loop is in test_contact_loss.py)."""

import numpy as np
import pytest

from mpic.control.controller import ContactModel, InteractionMPC
from mpic.control.events import SafetyEvent
from mpic.control.safety import DeadlinePolicy, SafetyConfig, default_force_limit
from mpic.interaction.plane import Plane
from mpic.ocp.problem import Constraints, Weights
from mpic.ocp.references import Constant, Function, PoseReference, References
from mpic.robot.chain import Tool, panda
from mpic.robot.kinematics import forward_kinematics
from mpic.robot.panda import Q_READY

KP = np.array([300.0, 300, 300, 300, 50, 50, 50])
KD = np.array([80.0, 80, 80, 80, 10, 10, 10])
CHAIN = panda(Tool.pushing_tip())
POSE = forward_kinematics(CHAIN, Q_READY)
SURFACE = POSE.position - [0.0, 0.0, 0.004]  # the tool 4 mm inside a foam below it
F_DOWN = np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])


def make(F_ref=F_DOWN, safety=None, clock=None, deadline_s=None):
    refs = References(F=F_ref if callable(F_ref) else Constant(F_ref),
                      pose=PoseReference(Constant(POSE.position), POSE.rotation))
    contact = ContactModel(kind="geometric", force_rate="actual",
                           plane=Plane(SURFACE, [0, 0, 1.0], stiffness=500.0, margin=1e-3,
                                       band=0.02))
    kw = {} if clock is None else {"clock": clock}
    if safety is None:  # deadlines reported only: the machine's load must not change a test
        safety = SafetyConfig(deadline=DeadlinePolicy.REPORT)
    return InteractionMPC(CHAIN, KP, KD, Weights(7, p=[1e4, 1e4, 0, 10, 10, 10],
                                                 F=[0, 0, 1, 0, 0, 0], u=0.1),
                          Constraints(), refs, contact, safety=safety, deadline_s=deadline_s,
                          **kw)


@pytest.fixture(scope="module")
def mpc():
    return make()


def test_default_force_limit():
    assert default_force_limit(2.0) == 5.0
    assert default_force_limit(8.0) == 16.0
    assert default_force_limit(0.0) == 3.0
    with pytest.raises(ValueError, match="pressing_ref_max_N"):
        default_force_limit(float("nan"))


@pytest.mark.parametrize("kw, name", [({"force_limit_N": 0.0}, "force_limit_N"),
                                      ({"backoff_ratio": 1.0}, "backoff_ratio"),
                                      ({"contact_travel_m": -1e-3}, "contact_travel_m"),
                                      ({"deadline": "sometimes"}, "deadline"),
                                      ({"surface_uncertainty_m": -0.01},
                                       "surface_uncertainty_m"),
                                      ({"guard_speed_m_s": 0.0}, "guard_speed_m_s"),
                                      ({"search_speed_m_s": float("nan")},
                                       "search_speed_m_s"),
                                      ({"plausibility": 3}, "plausibility")])
def test_bad_safety_config(kw, name):
    with pytest.raises(ValueError, match=name):
        SafetyConfig(**kw)


@pytest.mark.parametrize("kw, message", [
    ({"force_limit_N": np.inf}, r"^force_limit_N: expected a finite value > 0 N, got inf$"),
    ({"trip_ratio": 0.0}, r"^trip_ratio: expected a finite value in \(0, 1\], got 0.0$"),
    ({"backoff_ratio": 0.9}, r"^backoff_ratio: expected a finite value in \(0, 0.9\) \(below "
                             r"trip_ratio\), got 0.9$"),
    ({"coast_s": -0.1}, r"^coast_s: expected a finite value >= 0 s, got -0.1$"),
    ({"retract_m": 0.0}, r"^retract_m: expected a finite value > 0 m, got 0.0$"),
    ({"loss_speed_m_s": "fast"}, r"^loss_speed_m_s: expected a number, got 'fast'$"),
    ({"deadline": "sometimes"}, r"^deadline: expected one of 'enforce', 'report', got "
                                r"'sometimes'$"),
])
def test_bad_safety_config_names_the_value_and_what_was_expected(kw, message):
    with pytest.raises(ValueError, match=message):
        SafetyConfig(**kw)


def test_safety_config_stores_floats_and_the_policy_member():
    cfg = SafetyConfig(force_limit_N=5, trip_ratio=1, deadline="report")
    assert type(cfg.force_limit_N) is float and type(cfg.trip_ratio) is float
    assert cfg.deadline is DeadlinePolicy.REPORT
    with pytest.raises(ValueError, match=r"^pressing_ref_max_N: expected a finite value \[N\], "
                                         r"got nan$"):
        default_force_limit(float("nan"))


def test_reference_beyond_an_explicit_limit_refused_at_construction():
    with pytest.raises(ValueError, match=r"references.F.*safety.force_limit_N = 5"):
        make(F_ref=np.array([0, 0, -8.0, 0, 0, 0]), safety=SafetyConfig(force_limit_N=5.0))


def test_default_limit_follows_the_reference(mpc):
    assert mpc.force_limit_N == pytest.approx(5.0)  # max(2 * 2, 2 + 3)


def test_limit_from_the_reference_grows_with_its_asks_and_reset_restores_it():
    """The default limit follows the largest ask seen since the reset (a later, larger ask
    raises it); reset starts a new task from the construction's limit again."""
    def later_more(t):
        out = np.zeros((t.shape[0], 6))
        out[:, 2] = -np.where(t > 1.0, 6.0, 2.0)
        return out

    m = make(F_ref=Function(later_more, 6))
    assert m.force_limit_N == pytest.approx(5.0)  # -2 N over the first horizon
    m.reset(Q_READY)
    for k in range(3):
        m.step(0.9 + 0.01 * k, Q_READY, np.array([0, 0, -1.0, 0, 0, 0]))
    assert m.force_limit_N == pytest.approx(default_force_limit(6.0))  # 12 N: the -6 N ahead
    m.reset(Q_READY)
    assert m.force_limit_N == pytest.approx(5.0)


def test_reference_beyond_the_limit_at_run_time_holds():
    def ramp(t):
        out = np.zeros((t.shape[0], 6))
        out[:, 2] = -np.where(t > 1.0, 20.0, 1.0)
        return out

    m = make(F_ref=Function(ramp, 6), safety=SafetyConfig(force_limit_N=5.0))
    m.reset(Q_READY)
    cmds = [m.step(0.8 + 0.01 * k, Q_READY, np.array([0, 0, -1.0, 0, 0, 0])) for k in range(3)]
    assert all(c.events & SafetyEvent.REFERENCE_ERROR for c in cmds)  # the horizon sees -20 N
    assert "force limit" in cmds[-1].fallback


def test_reference_that_raises_is_a_fallback_not_an_exception():
    down = {"now": False}

    def flaky(t):
        if down["now"]:
            raise RuntimeError("reference server down")
        out = np.zeros((t.shape[0], 6))
        out[:, 2] = -2.0
        return out

    m = make(F_ref=Function(flaky, 6))
    m.reset(Q_READY)
    cmds = [m.step(0.01 * k, Q_READY, F_DOWN) for k in range(2)]
    down["now"] = True
    cmds += [m.step(0.01 * k, Q_READY, F_DOWN) for k in range(2, 4)]
    bad = [c for c in cmds if c.events & SafetyEvent.REFERENCE_ERROR]
    assert bad and "reference server down" in bad[-1].fallback
    assert all(np.isfinite(c.q_d).all() for c in cmds)


def test_force_limit_backs_off(mpc):
    mpc.reset(Q_READY)
    mpc.step(0.0, Q_READY, F_DOWN)
    q = Q_READY.copy()
    mpc.q_d = Q_READY + np.array([0, 0.02, 0, 0.02, 0, 0, 0])  # the PD loop pushing down
    cmd = mpc.step(0.01, q, np.array([0, 0, -9.0, 0, 0, 0]))
    assert cmd.events & SafetyEvent.FORCE_LIMIT and "force limit" in cmd.fallback
    push_before = np.linalg.norm(mpc.q_d - q)
    assert push_before < 0.8 * np.linalg.norm([0.02, 0.02])  # scaled down towards q


def test_measured_q_outside_the_limits_is_not_used(mpc):
    mpc.reset(Q_READY)
    mpc.step(0.0, Q_READY, F_DOWN)
    q = Q_READY.copy()
    q[3] = CHAIN.q_max[3] + 0.1
    cmd = mpc.step(0.01, q, F_DOWN)
    assert cmd.events & SafetyEvent.IMPLAUSIBLE_JOINTS and "q[3]" in cmd.fallback
    assert np.all(cmd.q_d <= CHAIN.q_max)


class FakeClock:
    """Each call advances 1 us, or ``slow_s`` inside the solve on the chosen step numbers."""

    def __init__(self, slow_steps=(), slow_s=0.02):
        self.now, self.calls, self.slow_steps, self.slow_s = 0.0, 0, set(slow_steps), slow_s

    def __call__(self):
        step, second = divmod(self.calls, 2)
        self.calls += 1
        self.now += self.slow_s if (second and step in self.slow_steps) else 1e-6
        return self.now


@pytest.mark.parametrize("policy", [DeadlinePolicy.ENFORCE, DeadlinePolicy.REPORT])
def test_deadline_policy_with_a_simulated_clock(policy):
    m = make(safety=SafetyConfig(deadline=policy), clock=FakeClock(slow_steps={2}))
    m.reset(Q_READY)
    cmds = [m.step(0.01 * k, Q_READY, F_DOWN) for k in range(4)]
    late = cmds[2]
    assert late.solve_time_s >= 0.02
    if policy is DeadlinePolicy.ENFORCE:
        assert late.events & SafetyEvent.DEADLINE_MISSED and late.fallback.startswith("deadline")
    else:
        assert late.events & SafetyEvent.DEADLINE_OVERRUN and late.fallback is None
    assert all(not (c.events & (SafetyEvent.DEADLINE_MISSED | SafetyEvent.DEADLINE_OVERRUN))
               for i, c in enumerate(cmds) if i != 2)


def test_clock_must_be_callable():
    with pytest.raises(ValueError, match="clock"):
        make(clock=3.0)


def test_contact_loss_stops_and_holds_until_contact_returns(mpc):
    """In contact 4 mm deep; the force vanishes and the tool advances: stop, hold, resume."""
    mpc.reset(Q_READY)
    for k in range(3):
        mpc.step(0.01 * k, Q_READY, F_DOWN)
    # the tool 4 mm further in, no force: the surface gave way
    q_in = Q_READY + np.linalg.pinv(_J())[:, 2] * -0.004
    cmd = mpc.step(0.03, q_in, np.zeros(6) + 1e-3)
    assert cmd.events & SafetyEvent.CONTACT_LOST
    np.testing.assert_allclose(cmd.q_d, np.clip(q_in, CHAIN.q_min + 1e-3, CHAIN.q_max - 1e-3))
    held = mpc.step(0.04, q_in, np.zeros(6) + 1e-3)
    assert held.events & SafetyEvent.CONTACT_LOST
    np.testing.assert_array_equal(held.q_d, cmd.q_d)
    back = mpc.step(0.05, q_in, F_DOWN)  # contact returns
    assert not back.events & SafetyEvent.CONTACT_LOST


def _J():
    from mpic.robot.kinematics import jacobian

    return jacobian(CHAIN, Q_READY)


def test_rejected_sample_is_bridged_by_the_prediction(mpc):
    """Out of contact and far from the surface, a NaN sample: the MPC solves from its own
    prediction (the command keeps moving smoothly), reported as a fallback with the reason."""
    far = Q_READY.copy()
    mpc.reset(far)
    F0 = np.zeros(6)
    mpc.supervisor.point = SURFACE - [0, 0, 0.5]  # the surface far below for this test
    mpc.supervisor.reset()
    cmds = [mpc.step(0.01 * k, far, F0) for k in range(3)]
    bad = far.copy()
    bad[2] = np.nan
    cmd = mpc.step(0.03, bad, F0)
    assert cmd.events & SafetyEvent.NONFINITE_MEASUREMENT
    assert "coasting on the prediction" in cmd.fallback and np.isfinite(cmd.q_d).all()
    assert np.all(np.abs(cmd.q_d - cmds[-1].q_d) <= CHAIN.dq_max * mpc.dt + 1e-12)
    mpc.supervisor.point = SURFACE
    mpc.supervisor.reset()


def test_force_limit_backs_off_with_hysteresis(mpc):
    """Tripped at 0.9 x the limit; backing off (retract) until the force has stayed below
    0.6 x the limit for release_s, then the MPC again."""
    mpc.reset(Q_READY)
    lim = mpc.force_limit_N
    seq = [0.95, 0.8, 0.7, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
    backing = []
    for k, f in enumerate(seq):
        cmd = mpc.step(0.01 * (k + 1), Q_READY, np.array([0, 0, -f * lim, 0, 0, 0]))
        backing.append(bool(cmd.events & SafetyEvent.FORCE_LIMIT and cmd.fallback
                            and "backing off" in cmd.fallback))
    assert backing[:3] == [True, True, True]  # 0.8 and 0.7 x are above the release level
    assert not backing[-1]  # 0.5 x held for >= 50 ms: released
