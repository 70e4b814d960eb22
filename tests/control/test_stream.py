"""CommandStream: the 1 kHz command stream inside the robot's rate limits, for any targets."""

import numpy as np
import pytest
import ruckig

from mpic.control.events import SafetyEvent
from mpic.control.stream import CommandStream, position_range, stoppable_speed, stopping_distance
from mpic.robot.chain import SerialChain, Tool, homogeneous, panda
from mpic.robot.panda import Q_READY

CHAIN = panda()
DT = 1e-3


def finite_differences(Q, q0, dt=DT):
    """libfranka's view of a command stream (K, n) that starts at rest at q0: dq = Δq/dt,
    ddq = Δdq/dt, dddq = Δddq/dt per sample (K, n) each."""
    X = np.vstack([np.tile(q0, (3, 1)), Q])
    v = np.diff(X, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    return v[2:], a[1:], j


def assert_within_limits(q, q0, chain=CHAIN, scale=1.0):
    assert np.all((q >= chain.q_min) & (q <= chain.q_max)), "position limits"
    v, a, j = finite_differences(q, q0)
    for name, x, lim in (("velocity", v, chain.dq_max), ("acceleration", a, chain.ddq_max),
                         ("jerk", j, chain.dddq_max)):
        worst = np.max(np.abs(x) / lim) if x.size else 0.0
        assert worst <= scale, f"{name}: {worst:.6f} of the limit"


def _random_targets(rng, stream, kind, K):
    """MPC-like and hostile target sequences: yields (q_d, dq_d, samples this period)."""
    qt, vt = stream.position, np.zeros(7)
    for _ in range(K):
        N = 10
        if kind == "mpc":  # a random walk in velocity, targets along it
            vt = np.clip(vt + rng.normal(0, 0.05, 7), -2.5, 2.5)
            qt = (stream.position if rng.random() < 0.5 else qt) + vt * 0.01
        elif kind == "jumps":  # anywhere, also outside the limits, any velocity
            qt = rng.uniform(CHAIN.q_min - 0.5, CHAIN.q_max + 0.5)
            vt = rng.normal(0, 2.0, 7)
        elif kind == "limits":  # at and beyond the limits, heading out
            at_max = rng.random(7) < 0.5
            qt = np.where(at_max, CHAIN.q_max, CHAIN.q_min) + rng.normal(0, 0.02, 7)
            vt = np.where(at_max, 1.0, -1.0) * rng.uniform(0, 3, 7)
        else:  # reversals, irregular periods (late and early MPC), zero-length periods
            vt = -vt if rng.random() < 0.3 else rng.normal(0, 1.0, 7)
            qt = stream.position + vt * rng.uniform(0, 0.05)
            N = int(rng.integers(0, 25))
        yield qt, vt, N


@pytest.mark.parametrize("kind", ["mpc", "jumps", "limits", "reversals"])
@pytest.mark.parametrize("seed", range(6))
def test_every_sample_is_inside_the_limits_for_any_targets(kind, seed):
    rng = np.random.default_rng(1000 * seed + hash(kind) % 997)
    stream = CommandStream(CHAIN)
    q0 = rng.uniform(CHAIN.q_min, CHAIN.q_max)
    stream.reset(q0)
    out = []
    for qt, vt, N in _random_targets(rng, stream, kind, 150):
        stream.set_target(qt, vt)
        out.append(stream.period(N))
    Q = np.vstack(out)
    assert Q.shape[1] == 7 and np.all(np.isfinite(Q))
    # inside the margin-scaled limits up to rounding, hence inside the robot's
    assert_within_limits(Q, q0, scale=stream.margin * (1 + 1e-6))
    assert_within_limits(Q, q0)


def test_a_feasible_target_is_reached_exactly_at_the_period_end():
    stream = CommandStream(CHAIN)
    stream.reset(Q_READY)
    q, v = Q_READY.copy(), np.zeros(7)
    Q = []
    for _ in range(50):  # a smooth 0.2 rad/s ramp-up, as the MPC commands it
        v_next = np.minimum(v + 0.02, 0.2)
        q = q + 0.5 * (v + v_next) * 0.01
        v = v_next
        stream.set_target(q, v)
        P = stream.period(10)
        Q.append(P)
        assert not stream.limited and stream.events == SafetyEvent(0) and stream.reason is None
        np.testing.assert_allclose(P[-1], q, atol=1e-12)
        np.testing.assert_allclose(stream.position, q, atol=1e-12)
        np.testing.assert_allclose(stream.velocity, v, atol=1e-9)
        assert stream.duration == pytest.approx(0.01)
    assert_within_limits(np.vstack(Q), Q_READY)


def test_a_huge_jump_is_stretched_reported_and_reached_later():
    stream = CommandStream(CHAIN)
    stream.reset(Q_READY)
    target = np.clip(Q_READY + 1.0, CHAIN.q_min + 0.1, CHAIN.q_max - 0.1)
    stream.set_target(target, np.zeros(7))
    assert stream.limited and stream.events & SafetyEvent.RATE_LIMIT
    assert "reached after" in stream.reason and stream.duration > 0.3
    Q = [stream.period(10)]
    for _ in range(int(stream.duration / 0.01) + 1):
        stream.set_target(target, np.zeros(7))  # the MPC insists
        Q.append(stream.period(10))
    np.testing.assert_allclose(stream.position, target, atol=1e-9)
    assert not stream.limited
    assert_within_limits(np.vstack(Q), Q_READY)


def test_a_target_outside_the_joint_limits_is_clipped_and_reported():
    stream = CommandStream(CHAIN)
    q0 = CHAIN.q_max - 0.01
    stream.reset(q0)
    stream.set_target(CHAIN.q_max + 0.5, np.full(7, 2.0))
    assert stream.events & SafetyEvent.JOINT_LIMIT
    assert "outside the joint limits on joints [0, 1, 2, 3, 4, 5, 6]" in stream.reason
    Q = np.vstack([stream.period(10) for _ in range(40)])
    assert_within_limits(Q, q0)
    np.testing.assert_allclose(stream.position, CHAIN.q_max, atol=1e-8)
    assert np.all(stream.velocity == 0)


def test_velocity_towards_a_near_limit_is_reduced_to_what_can_stop():
    stream = CommandStream(CHAIN)
    q0 = Q_READY.copy()
    stream.reset(q0)
    q_t = q0.copy()
    q_t[0] = CHAIN.q_max[0] - 1e-3  # 1 mm-rad from the limit, asked to arrive at 1 rad/s
    v_t = np.zeros(7)
    v_t[0] = 1.0
    stream.set_target(q_t, v_t)
    assert stream.events & SafetyEvent.JOINT_LIMIT
    assert "stop before the joint limit" in stream.reason
    Q = np.vstack([stream.period(10) for _ in range(200)])  # not fed again: it must stop
    assert_within_limits(Q, q0)
    assert np.all(stream.velocity == 0)


def test_zero_length_period_and_default_period():
    stream = CommandStream(CHAIN)
    stream.reset(Q_READY)
    stream.set_target(Q_READY + 1e-4)
    P = stream.period(0)
    assert P.shape == (0, 7)
    np.testing.assert_array_equal(stream.position, Q_READY)
    assert stream.period().shape == (stream.samples_per_period, 7) == (10, 7)
    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match="N"):
            stream.period(bad)


@pytest.mark.parametrize(("q_d", "dq_d", "name"), [
    (np.zeros(6), None, "q_d"),
    (np.zeros((7, 1)), None, "q_d"),
    (np.full(7, np.nan), None, "q_d"),
    (Q_READY, np.zeros(8), "dq_d"),
    (Q_READY, np.r_[np.zeros(6), np.inf], "dq_d"),
    ("garbage", None, "q_d"),
])
def test_bad_targets_raise_and_change_nothing(q_d, dq_d, name):
    stream = CommandStream(CHAIN)
    stream.reset(Q_READY)
    stream.set_target(Q_READY + 1e-3)
    stream.period(3)
    before = (stream.position, stream.velocity, stream.acceleration)
    with pytest.raises(ValueError, match=name):
        stream.set_target(q_d, dq_d)
    for x, y in zip(before, (stream.position, stream.velocity, stream.acceleration)):
        np.testing.assert_array_equal(x, y)
    # the motion under way goes on undisturbed
    ref = CommandStream(CHAIN)
    ref.reset(Q_READY)
    ref.set_target(Q_READY + 1e-3)
    np.testing.assert_array_equal(ref.period(10)[3:], stream.period(7))


def test_a_stream_that_is_not_fed_brakes_to_rest_smoothly():
    stream = CommandStream(CHAIN)
    stream.reset(Q_READY)
    Q = []
    v = np.zeros(7)
    q = Q_READY.copy()
    for _ in range(20):
        v_next = np.minimum(v + 0.05, 0.5)
        q = q + 0.5 * (v + v_next) * 0.01
        v = v_next
        stream.set_target(q, v)
        Q.append(stream.period())
    assert np.all(stream.velocity > 0.4)
    Q.append(stream.period(300))  # the MPC stops sending
    assert np.all(stream.velocity == 0) and np.all(stream.acceleration == 0)
    Q = np.vstack(Q)
    assert_within_limits(Q, Q_READY)
    assert np.all(np.diff(Q[-100:], axis=0) == 0)


class _FailingRuckig:
    """Ruckig whose position-interface calculation fails (as an internal error would)."""

    def __init__(self, otg):
        self._otg = otg

    def calculate(self, inp, traj):
        if inp.control_interface == ruckig.ControlInterface.Position:
            return ruckig.Result.ErrorSynchronizationCalculation
        return self._otg.calculate(inp, traj)


def test_a_ruckig_error_falls_back_to_a_limited_stop_and_is_reported():
    stream = CommandStream(CHAIN)
    stream.reset(Q_READY)
    Q, v, q = [], np.zeros(7), Q_READY.copy()
    for _ in range(20):
        v_next = np.minimum(v + 0.05, 0.5)
        q = q + 0.5 * (v + v_next) * 0.01
        v = v_next
        stream.set_target(q, v)
        Q.append(stream.period())
    stream._otg = _FailingRuckig(stream._otg)
    stream.set_target(q + 0.005, v)
    assert stream.limited and stream.events & SafetyEvent.RATE_LIMIT
    assert "fallback: stop" in stream.reason and "ErrorSynchronizationCalculation" in stream.reason
    for _ in range(30):
        Q.append(stream.period())
    assert np.all(stream.velocity == 0)
    assert_within_limits(np.vstack(Q), Q_READY)


def test_chain_without_rate_limits_is_refused_by_name():
    c = SerialChain.from_joint_origins(
        "two", [[0, 0, 0], [0.3, 0, 0]], [[0, 0, 0], [0, 0, 0]], [[0, 0, 1], [0, 0, 1]],
        flange_transform=homogeneous(t=[0.3, 0, 0]), tool=Tool.flange(), q_min=[-2, -2],
        q_max=[2, 2], dq_max=[1, 1], tau_max=[10, 10])
    with pytest.raises(ValueError, match="ddq_max"):
        CommandStream(c)
    c2 = SerialChain(c.name, c.joint_transforms, c.flange_transform, c.tool, c.q_min, c.q_max,
                     c.dq_max, c.tau_max, ddq_max=[5, 5], dddq_max=[500, 500])
    s = CommandStream(c2)
    s.reset([0.0, 0.0])
    s.set_target([1.0, -1.0])
    Q = np.vstack([s.period() for _ in range(300)])
    np.testing.assert_allclose(s.position, [1.0, -1.0], atol=1e-9)
    assert_within_limits(Q, np.zeros(2), chain=c2)


@pytest.mark.parametrize(("kw", "match"), [
    ({"servo_dt": 0.0}, "servo_dt"), ({"period": -1.0}, "period"),
    ({"period": 0.0105}, "multiple"), ({"margin": 0.0}, "margin"), ({"margin": 1.5}, "margin"),
])
def test_bad_construction_raises(kw, match):
    with pytest.raises(ValueError, match=match):
        CommandStream(CHAIN, **kw)
    with pytest.raises(ValueError, match="chain"):
        CommandStream("panda")


@pytest.mark.parametrize(("kw", "message"), [
    ({"servo_dt": np.nan}, r"^servo_dt: expected a finite value > 0 s, got nan$"),
    ({"period": "0.01"}, r"^period: expected a number, got '0.01'$"),
    ({"period": 0.0105}, r"^period: expected an integer multiple of servo_dt = 0.001 s, "
                         r"got 0.0105 s$"),
    ({"margin": 1.5}, r"^margin: expected a finite value in \(0, 1\] \(of the joint rate "
                      r"limits\), got 1.5$"),
    ({"margin": True}, r"^margin: expected a number .*, got True$"),
])
def test_bad_construction_names_the_value_and_what_was_expected(kw, message):
    with pytest.raises(ValueError, match=message):
        CommandStream(CHAIN, **kw)


def test_bad_period_length_and_target_messages():
    stream = CommandStream(CHAIN)
    stream.reset(Q_READY)
    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match=rf"^N: expected an int >= 0, got {bad!r}$"):
            stream.period(bad)
    assert stream.period(np.int64(2)).shape == (2, 7)
    with pytest.raises(ValueError, match=r"^q_d: expected shape \(7,\), got \(6,\)$"):
        stream.set_target(np.zeros(6))
    with pytest.raises(ValueError, match=r"^q_d: expected an array of numbers, got 'garbage'$"):
        stream.set_target("garbage")
    with pytest.raises(ValueError, match=r"^dq_d: expected finite values, got "):
        stream.set_target(Q_READY, np.r_[np.zeros(6), np.inf])


def test_use_before_reset_and_reset_outside_limits():
    stream = CommandStream(CHAIN)
    with pytest.raises(RuntimeError, match="reset"):
        stream.set_target(Q_READY)
    with pytest.raises(RuntimeError, match="reset"):
        stream.next()
    with pytest.raises(ValueError, match="joint limits"):
        stream.reset(CHAIN.q_max + 0.1)


def test_same_targets_same_samples():
    def run():
        rng = np.random.default_rng(7)
        s = CommandStream(CHAIN)
        s.reset(Q_READY)
        return np.vstack([(s.set_target(qt, vt), s.period(N))[1]
                          for qt, vt, N in _random_targets(rng, s, "reversals", 60)])
    np.testing.assert_array_equal(run(), run())


def test_position_range_is_exact_where_ruckigs_extrema_miss_a_turn():
    # braking at constant deceleration through v = 0 (a j = 0 phase): Ruckig 0.19's
    # Trajectory.position_extrema misses the turning point, position_range does not
    rng = np.random.default_rng(3)
    otg = ruckig.Ruckig(3, DT)
    missed = 0
    for _ in range(150):
        inp = ruckig.InputParameter(3)
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [2.0] * 3, [7.0] * 3, [3000.0] * 3
        inp.current_position = rng.normal(0, 0.1, 3).tolist()
        inp.current_velocity = rng.uniform(-2.5, 2.5, 3).tolist()  # also beyond the limit
        inp.current_acceleration = rng.uniform(-8, 8, 3).tolist()
        inp.target_position = rng.normal(0, 0.1, 3).tolist()
        inp.target_velocity = rng.uniform(-2, 2, 3).tolist()
        inp.minimum_duration = 0.01
        traj = ruckig.Trajectory(3)
        assert otg.calculate(inp, traj) == ruckig.Result.Working
        ts = np.linspace(0, traj.duration, 3001)
        P = np.array([traj.at_time(t)[0] for t in ts])
        lo, hi = position_range(traj)
        assert np.all(lo <= P.min(axis=0) + 1e-12) and np.all(hi >= P.max(axis=0) - 1e-12)
        np.testing.assert_allclose(lo, P.min(axis=0), atol=1e-5)
        np.testing.assert_allclose(hi, P.max(axis=0), atol=1e-5)
        theirs = np.array([e.min for e in traj.position_extrema])
        missed += bool(np.any(theirs > P.min(axis=0) + 1e-6))
    assert missed > 0  # the case this guards against occurs in this sample


def test_stopping_distance_and_stoppable_speed_are_inverse():
    v = np.array([0.0, 1e-4, 0.01, 0.015, 0.1, 1.0, 2.0])
    a, j = 7.5, 3750.0
    d = stopping_distance(v, a, j)
    np.testing.assert_allclose(stoppable_speed(d, a, j), v, rtol=1e-12, atol=1e-15)
    # the closed form against a Ruckig stop
    otg = ruckig.Ruckig(1, DT)
    for vi, di in zip(v[1:], d[1:]):
        inp = ruckig.InputParameter(1)
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [2.5], [a], [j]
        inp.current_velocity = [vi]
        traj = ruckig.Trajectory(1)
        otg.calculate(inp, traj)
        assert traj.at_time(traj.duration)[0][0] == pytest.approx(di, rel=1e-9)


def test_position_range_of_a_velocity_interface_stop():
    # Profile.pf is the target *position* (0 here): the range must come from the profile itself
    otg = ruckig.Ruckig(2, DT)
    inp = ruckig.InputParameter(2)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.synchronization = ruckig.Synchronization.No
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [2.0] * 2, [7.0] * 2, [3000.0] * 2
    inp.current_position, inp.current_velocity = [-2.3, 1.2], [0.5, -1.5]
    inp.current_acceleration = [1.0, 3.0]
    traj = ruckig.Trajectory(2)
    assert otg.calculate(inp, traj) == ruckig.Result.Working
    P = np.array([traj.at_time(t)[0] for t in np.linspace(0, traj.duration, 3001)])
    lo, hi = position_range(traj)
    np.testing.assert_allclose(lo, P.min(axis=0), atol=1e-7)
    np.testing.assert_allclose(hi, P.max(axis=0), atol=1e-7)


def test_a_moving_target_out_of_reach_is_joined_not_chased_backwards():
    # from rest, the MPC's first target: 2.5 mrad ahead, already at 0.25 rad/s -- arriving
    # there in 10 ms is impossible (joint 2: 7.5 rad/s^2), and arriving there later with that
    # speed needs a run-up: Ruckig's time-optimal answer first moves backwards. The stream
    # joins the target's motion (q_d + dq_d s, dq_d) instead: forwards only.
    stream = CommandStream(CHAIN)
    stream.reset(Q_READY)
    dq = np.zeros(7)
    dq[1] = 0.25
    q_t = Q_READY + 0.01 * dq
    stream.set_target(q_t, dq)
    assert stream.limited and "joins the target's motion" in stream.reason
    P = stream.period()
    assert np.all(np.diff(np.vstack([Q_READY, P])[:, 1]) >= 0)
    # followed period by period, the stream catches the motion up and then moves with it
    Q = [P]
    for k in range(1, 40):
        stream.set_target(q_t + k * 0.01 * dq, dq)
        Q.append(stream.period())
    assert not stream.limited
    np.testing.assert_allclose(stream.position, q_t + 39 * 0.01 * dq, atol=1e-12)
    np.testing.assert_allclose(stream.velocity, dq, atol=1e-9)
    assert_within_limits(np.vstack(Q), Q_READY)
