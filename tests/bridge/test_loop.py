"""The robot-independent bridge loop, with a fake robot (no franky) and the MuJoCo plant."""

import numpy as np
import pytest

from mpic.bridge import RobotError, Sample, events_summary, run, tasks
from mpic.bridge.sim import SimRobot
from mpic.control.events import SafetyEvent
from mpic.sim.plant import Plant, PlantConfig


@pytest.fixture(scope="module")
def square():
    return tasks.square()


class FakeRobot:
    """Follows the command exactly (the last sample of each period); can raise or drop out of
    control at a given step."""

    servo_dt = 1e-3

    def __init__(self, n, fail_at=None, exc=None, leave_at=None, nan_from=None, stop_exc=None):
        self.n, self.k = n, 0
        self.fail_at, self.exc, self.leave_at, self.nan_from = fail_at, exc, leave_at, nan_from
        self.stop_exc = stop_exc
        self.stops = 0
        self.sent = []

    def _sample(self):
        q = self.q.copy()
        if self.nan_from is not None and self.k >= self.nan_from:
            q[0] = np.nan
        return Sample(0.01 * self.k, q, np.zeros(self.n), np.zeros(6))

    def start(self, q0):
        self.q = np.array(q0, dtype=float)
        return self._sample()

    def read(self):
        return self._sample()

    def send(self, samples):
        if self.k == self.fail_at:
            raise self.exc
        if self.k == self.leave_at:
            return False
        self.sent.append(np.array(samples))
        self.q = np.array(samples[-1])
        self.k += 1
        return True

    def stop(self):
        self.stops += 1
        if self.stop_exc is not None:
            raise self.stop_exc


def test_completes_and_stops(square):
    robot = FakeRobot(7)
    res = run(robot, square.mpc, square.q0, 0.5)
    assert res.ok and robot.stops == 1 and len(robot.sent) == 50
    assert np.isfinite(res.log["q_d"]).all()
    for s in robot.sent:  # one period of 1 ms samples, every one inside the limits
        assert s.shape == (10, 7)
        assert np.all(s >= square.chain.q_min) and np.all(s <= square.chain.q_max)
    np.testing.assert_array_equal(np.vstack(robot.sent), res.log["q_d_servo"])


def test_the_robot_gets_the_jerk_limited_command_stream(square):
    """What the robot is sent is :class:`CommandStream`'s output for the MPC's targets: the same
    samples a stream fed the logged targets gives, inside the chain's velocity, acceleration and
    jerk limits at every 1 ms sample from rest at q0 (a linear ramp between targets has a
    velocity step at every period boundary: an unbounded jerk)."""
    from mpic.control.stream import CommandStream
    from mpic.scenarios.metrics import command_rates

    robot = FakeRobot(7)
    res = run(robot, square.mpc, square.q0, 1.0)
    assert res.ok
    stream = CommandStream(square.chain, servo_dt=1e-3, period=square.mpc.dt)
    stream.reset(square.q0)
    for k, (target, speed) in enumerate(zip(res.log["q_d"], res.log["dq_d"], strict=True)):
        stream.set_target(target, speed)
        np.testing.assert_allclose(stream.period(), robot.sent[k], rtol=0, atol=1e-12)
    rates = command_rates(res.log["q_d_servo"], square.q0, 1e-3)
    for x, lim in zip(rates, square.chain.rate_limits(), strict=True):
        assert np.all(np.abs(x) <= lim), (np.abs(x) / lim).max()
    # the linear ramp it replaced: its jerk at the period boundaries is far beyond the limit
    ramp = np.vstack([np.linspace(a, b, 11)[1:] for a, b in
                      zip(np.vstack([square.q0, res.log["q_d"][:-1]]), res.log["q_d"],
                          strict=True)])
    assert np.max(np.abs(command_rates(ramp, square.q0, 1e-3)[2])
                  / square.chain.dddq_max) > 1.0


@pytest.mark.parametrize("exc, ended", [(KeyboardInterrupt(), "interrupted"),
                                        (RobotError("libfranka: reflex"), "robot_error"),
                                        (ZeroDivisionError("bug"), "error")])
def test_every_way_out_stops_the_robot(square, exc, ended):
    robot = FakeRobot(7, fail_at=10, exc=exc)
    res = run(robot, square.mpc, square.q0, 0.5)
    assert res.ended == ended and robot.stops == 1
    assert np.isfinite(res.log["t"]).sum() == 11


def test_robot_leaving_control_reports_libfrankas_reason(square):
    robot = FakeRobot(7, leave_at=5, stop_exc=RobotError("libfranka: "
                                                         "communication_constraints_violation"))
    res = run(robot, square.mpc, square.q0, 0.5)
    assert res.ended == "robot_error" and "communication_constraints_violation" in res.message
    assert robot.stops == 1


def test_persistent_fallback_ends_the_run(square):
    robot = FakeRobot(7, nan_from=10)
    res = run(robot, square.mpc, square.q0, 1.0, max_fallback_s=0.1)
    assert res.ended == "fallback" and "fell back for 10 steps" in res.message
    assert events_summary(res.log["events"])["NONFINITE_MEASUREMENT"] == 10
    assert robot.stops == 1
    assert res.log["events"][10] & SafetyEvent.NONFINITE_MEASUREMENT


def test_dry_run_tracks_the_square(square):
    plant = Plant(PlantConfig(chain=square.chain, kp=square.kp, kd=square.kd, q0=square.q0))
    task = tasks.square(dry_run=True)  # deadlines reported, not enforced: load-independent
    res = run(SimRobot(plant), task.mpc, task.q0, task.duration)
    err = tasks.tracking_error(task, res.log)
    assert res.ok and err["steps"] == 800
    assert err["rms_m"] < 1e-3 and err["max_m"] < 3e-3, err
    assert not res.log["fallback"].any()


def test_square_path():
    path = tasks.square_path([0, 0, 0], 0.05, 8.0)
    np.testing.assert_allclose(path(np.array([0.0, 2.0, 3.0, 4.0, 6.0, 8.0, -1.0])),
                               [[0, 0, 0], [0.05, 0, 0], [0.05, 0.025, 0], [0.05, 0.05, 0],
                                [0, 0.05, 0], [0, 0, 0], [0, 0, 0]], atol=1e-15)


def test_unknown_task():
    with pytest.raises(ValueError, match="unknown task 'squar'"):
        tasks.build("squar")


def test_tracking_error_is_against_what_the_mpc_tracked(square):
    """tracking_error compares the tool with the reference the MPC tracked: the task's at
    t - reference_delay_s, plus pos_ref_shift (a moved contact plane), when the log has them;
    the dry run logs both (zeros: no guarded approach, no contact)."""
    from dataclasses import replace

    from mpic.robot.kinematics import forward_kinematics
    p0 = forward_kinematics(square.chain, square.q0).position
    shift = np.array([0.0, 0.0, 0.004])
    task = replace(square, position_ref=lambda t: p0 + np.outer(t, [0.01, 0, 0]) - shift)
    t = 1.0 + 0.01 * np.arange(5)
    log = {"t": t, "q": np.tile(square.q0, (5, 1))}
    assert tasks.tracking_error(task, log)["rms_m"] > 1e-3  # as given: 4 mm + 1 cm/s * t off
    log.update(reference_delay_s=t.copy(), pos_ref_shift=np.tile(shift, (5, 1)))
    assert tasks.tracking_error(task, log)["max_m"] < 1e-12  # t - delay = 0, shifted back
    res = run(FakeRobot(7), square.mpc, square.q0, 0.2)
    assert not res.log["reference_delay_s"].any() and not res.log["pos_ref_shift"].any()
