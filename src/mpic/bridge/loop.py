"""The robot-independent control loop: measure -> InteractionMPC.step -> command, every period.

A :class:`Robot` is anything with a servo period and four methods (a real Franka through
franky, :class:`~mpic.bridge.franka.FrankaRobot`; the MuJoCo plant,
:class:`~mpic.bridge.sim.SimRobot`; a fake in the tests)::

    servo_dt                  the period [s] at which the robot takes joint references
    start(q0) -> Sample       go to q0 (slowly, on a real robot), start the joint PD loop there
    read() -> Sample          the state now: t, q, dq, F_ext in mpic's convention
    send(samples) -> bool     play the (N, n) joint references, one per servo_dt, over the next
                              period, blocking until it is over; False once the robot stopped
    stop() -> None            end the PD loop and bring the arm to rest; idempotent

:func:`run` drives them with the controller, and between the two the same jerk-limited command
stream the simulated scenarios use (:class:`mpic.control.stream.CommandStream`, built from the
controller's chain: its joint, velocity, acceleration and jerk limits): every period the MPC's
target goes to the stream, the stream's next period of samples to the robot, and the MPC is told
the command the robot holds (the stream's position), as in
:func:`mpic.scenarios.runner.simulate`.

Safety in the loop: the controller's own layer
(fallbacks, limits, force and contact supervision, reported in ``Command.events`` and
``Command.fallback``) is logged every step; a fallback lasting longer than ``max_fallback_s``,
a robot error, an exception anywhere, or Ctrl-C (``KeyboardInterrupt``) ends the run, and
``robot.stop()`` runs on every way out. The result says how it ended.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from mpic.control.events import SafetyEvent
from mpic.control.protocol import joint_command
from mpic.control.stream import CommandStream

log = logging.getLogger("mpic.bridge")

__all__ = ["BridgeResult", "Robot", "RobotError", "Sample", "run"]


class RobotError(RuntimeError):
    """The robot (or its driver) reported an error; the message is the robot's."""


@dataclass(frozen=True)
class Sample:
    """What the robot reports at the start of a control period.

    Attributes
    ----------
    t : float
        Robot time [s] (the robot's own clock where it has one).
    q, dq : (n,) arrays
        Joint positions [rad] and velocities [rad/s].
    F_ext : (6,) array
        Wrench the robot exerts on the environment, world (= robot base) frame, at the tool
        point [N, N*m] (mpic's sign convention; zeros where the robot has no estimate).
    """

    t: float
    q: np.ndarray
    dq: np.ndarray
    F_ext: np.ndarray


class Robot(Protocol):
    """The servo period and the four calls the loop makes (module docstring)."""

    servo_dt: float

    def start(self, q0: np.ndarray) -> Sample: ...

    def read(self) -> Sample: ...

    def send(self, samples: np.ndarray) -> bool: ...

    def stop(self) -> None: ...


@dataclass
class BridgeResult:
    """How a run went.

    Attributes
    ----------
    ended : str
        ``"completed"``, ``"interrupted"`` (Ctrl-C), ``"robot_error"``, ``"robot_stopped"``
        (the robot left control without an error), ``"fallback"`` (the controller fell back for
        longer than allowed) or ``"error"`` (an exception in mpic).
    message : str
        The reason, for anything but ``"completed"``.
    log : dict of arrays
        Per MPC step: ``t``, ``q``, ``dq``, ``q_d``, ``dq_d`` (the MPC's target), ``F_ext``,
        ``events``
        (SafetyEvent ints, the controller's and the command stream's), ``fallback`` (bool),
        ``limited`` (bool: the stream could not reach the target within the period),
        ``step_ms`` (controller step), ``loop_ms`` (whole period, wall); per servo sample:
        ``q_d_servo`` (K * N, n), the references the robot was sent.
    wall_s : float
        Wall time of the loop [s].
    """

    ended: str = "completed"
    message: str = ""
    log: dict = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.ended == "completed"


def run(robot: Robot, mpc, q0, duration: float, *, max_fallback_s: float = 0.5,
        on_step: Callable[[Sample, object], None] | None = None) -> BridgeResult:
    """Run ``mpc`` (an :class:`~mpic.control.InteractionMPC`) on ``robot`` for ``duration`` [s].

    ``robot.start(q0)`` first; the controller is reset at the start sample (time, measured q),
    the command stream at rest at the measured q. Every period (``mpc.dt``): ``read`` ->
    ``mpc.step(t, q, F_ext, dq=dq, q_d=stream.position)`` -> ``stream.set_target(q_d, dq_d)``
    -> ``send(stream.period())``. ``on_step(sample, command)`` is called after each step
    (progress, plots).
    ``robot.stop()`` is called however the loop ends; Ctrl-C during the run is caught, stops
    the robot and is reported as ``ended = "interrupted"``.
    """
    dt = float(mpc.dt)
    steps = int(round(duration / dt))
    n = mpc.chain.n
    stream = CommandStream(mpc.chain, servo_dt=float(robot.servo_dt), period=dt)
    N = stream.samples_per_period
    lg = {"t": np.full(steps, np.nan), "q": np.full((steps, n), np.nan),
          "dq": np.full((steps, n), np.nan), "q_d": np.full((steps, n), np.nan),
          "dq_d": np.full((steps, n), np.nan), "F_ext": np.full((steps, 6), np.nan),
          "events": np.zeros(steps, np.int64),
          "fallback": np.zeros(steps, bool), "limited": np.zeros(steps, bool),
          "step_ms": np.full(steps, np.nan), "loop_ms": np.full(steps, np.nan),
          "q_d_servo": np.full((steps * N, n), np.nan),
          # what the MPC tracked: its references' clock behind t [s] and the position
          # reference's shift with a moved contact plane [m] (InteractionMPC; 0 otherwise)
          "reference_delay_s": np.zeros(steps), "pos_ref_shift": np.zeros((steps, 3))}
    result = BridgeResult(log=lg)
    max_fallbacks = max(1, int(round(max_fallback_s / dt)))
    fallbacks = 0
    k = 0
    t_wall = time.perf_counter()
    try:
        q0 = np.asarray(q0, dtype=float)
        # one throw-away step with the loop's argument types before the robot's clock starts:
        # every per-step kernel compiles (or loads numba's cache) here, not in the first periods
        mpc.reset(q0, 0.0)
        mpc.step(0.0, q0, np.zeros(6), dq=np.zeros_like(q0), q_d=q0.copy())
        stream.reset(q0)
        stream.set_target(q0, np.zeros_like(q0))
        stream.period()
        sample = robot.start(q0)
        off = np.abs(sample.q - q0)
        if not np.all(off < 0.05):
            raise RobotError(f"the robot is not at the start configuration (joint "
                             f"{int(np.argmax(off)) + 1} off by {off.max():.3f} rad)")
        mpc.reset(sample.q, sample.t)
        stream.reset(sample.q)
        t_loop = time.perf_counter()
        for k in range(steps):
            if k > 0:
                sample = robot.read()
            lg["reference_delay_s"][k] = getattr(mpc, "reference_delay_s", 0.0)
            cmd = mpc.step(sample.t, sample.q, sample.F_ext, dq=sample.dq, q_d=stream.position)
            shift = getattr(getattr(mpc, "ocp", None), "position_shift_m", None)
            if shift is not None:
                lg["pos_ref_shift"][k] = shift
            if joint_command(cmd) is not None:
                stream.set_target(cmd.q_d, cmd.dq_d)
            else:  # a torque-level command: no joint reference, the stream rests at q
                stream.reset(sample.q)
            lg["t"][k], lg["q"][k], lg["dq"][k] = sample.t, sample.q, sample.dq
            lg["q_d"][k], lg["dq_d"][k], lg["F_ext"][k] = cmd.q_d, cmd.dq_d, sample.F_ext
            lg["events"][k] = int(cmd.events | stream.events)
            lg["fallback"][k], lg["limited"][k] = cmd.fallback is not None, stream.limited
            lg["step_ms"][k] = cmd.step_time_s * 1e3
            if cmd.fallback is not None:
                fallbacks += 1
                if fallbacks >= max_fallbacks:
                    result.ended, result.message = "fallback", (
                        f"t = {sample.t:.3f} s: the controller fell back for {fallbacks} steps "
                        f"({fallbacks * dt:.2f} s): {cmd.fallback}")
                    break
            else:
                fallbacks = 0
            if on_step is not None:
                on_step(sample, cmd)
            samples = stream.period()
            lg["q_d_servo"][k * N:(k + 1) * N] = samples
            if not robot.send(samples):
                result.ended, result.message = "robot_stopped", (
                    f"t = {sample.t:.3f} s: the robot is no longer in control")
                break
            now = time.perf_counter()
            lg["loop_ms"][k] = (now - t_loop) * 1e3
            t_loop = now
    except KeyboardInterrupt:
        result.ended, result.message = "interrupted", f"Ctrl-C at step {k}"
    except RobotError as e:
        result.ended, result.message = "robot_error", str(e)
    except Exception as e:  # never leave the robot running on an mpic bug
        result.ended, result.message = "error", f"{type(e).__name__}: {e}"
        log.exception("bridge loop failed")
    finally:
        try:
            robot.stop()
        except RobotError as e:  # e.g. libfranka's reason for leaving control
            if result.ended in ("completed", "robot_stopped"):
                result.ended = "robot_error"
                result.message = f"{result.message}: {e}" if result.message else str(e)
            else:
                result.message += f"; while stopping: {e}"
        except KeyboardInterrupt:  # a second Ctrl-C while stopping: report, do not mask
            result.message += "; interrupted again while stopping"
    result.wall_s = time.perf_counter() - t_wall
    if result.ended != "completed":
        log.warning("bridge run ended: %s (%s)", result.ended, result.message)
    return result


def events_summary(events: np.ndarray) -> dict[str, int]:
    """How many MPC steps raised each :class:`SafetyEvent` (only those that occurred)."""
    out = {}
    for flag in SafetyEvent:
        c = int(np.count_nonzero(np.asarray(events) & int(flag)))
        if c:
            out[flag.name] = c
    return out
