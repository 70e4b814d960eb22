"""A Franka Research 3 through franky (``pip install 'mpic[franka]'``, PyPI ``franky-control``).

franky-control bundles libfranka 0.21, which speaks to the FR3 only; a Panda (FER) needs
libfranka < 0.10 and therefore a franky build against it (not on PyPI): this backend is tested
with the FR3 and franka-sim's simulated FR3 only.

How mpic drives it: franky's :class:`franky.JointImpedanceTracker` runs a joint impedance law in
libfranka's 1 kHz torque loop, ``tau = K (q_ref - q) + D (dq_ref - dq) + coriolis`` with the
robot adding gravity -- exactly eq. (5), the PD loop mpic's model (7) assumes, with K, D = the
MPC's ``kp``, ``kd``. The bridge streams ``q_ref`` as the samples of mpic's jerk-limited command
stream (:class:`mpic.control.stream.CommandStream`, the component the simulated scenarios use;
:func:`mpic.bridge.loop.run` owns it), ``substeps`` per control period, each held for
``servo_dt = dt / substeps`` of the robot's clock (``dq_ref = 0``, as in eq. (5)).

Measurements: ``q``, ``dq`` and the robot's clock from ``RobotState``; the external wrench from
``O_F_ext_hat_K``. libfranka documents it as the wrench on the stiffness frame K, in the base
frame, with "forces applied by the robot to the environment positive": mpic's convention (the
wrench the robot exerts on the environment), so its sign is kept (``WRENCH_SIGN = +1``); the
moment is moved from K to mpic's tool point. Check the sign once on a new setup: push the
flange by hand along +z and the reported F_z must go negative. Franka's estimate carries
offsets of the order of 1 N (model and friction): ``zero_wrench=True`` subtracts the estimate
at rest at the start (do not start in contact then).

Errors: a libfranka error (a reflex, a communication violation) ends franky's motion; the next
``send`` returns False and ``stop`` raises :class:`~mpic.bridge.loop.RobotError` with
libfranka's message. ``stop`` brings the arm to rest with franky's ``TorqueStopMotion``.
"""

from __future__ import annotations

import contextlib
import importlib
import time

import numpy as np

from mpic._checks import integer, number
from mpic.bridge.loop import RobotError, Sample
from mpic.robot.chain import SerialChain
from mpic.robot.kinematics import KinematicsData

#: libfranka's O_F_ext_hat_K is robot-on-environment positive, mpic's F_ext too (module doc).
WRENCH_SIGN = 1.0


def _franky():
    try:
        return importlib.import_module("franky")
    except ModuleNotFoundError:
        raise RobotError("franky is not installed: pip install 'mpic[franka]' "
                         "(PyPI franky-control, FR3 only)") from None


class FrankaRobot:
    """A real (or franka-sim) FR3 as a bridge robot.

    Parameters
    ----------
    host : str
        The robot's FCI address (franka-sim: ``127.0.0.1``; libfranka always uses port 1337).
    chain : SerialChain
        mpic's model of the arm with the tool (for the tool point of the wrench; 7 joints).
    kp, kd : (7,) arrays
        Joint stiffness and damping of the impedance law [N*m/rad, N*m*s/rad]: the MPC's.
    dt : float
        The control period [s] (the MPC's).
    substeps : int
        Reference updates per period (the command stream's samples; 5 = every 2 ms at
        dt = 10 ms): ``servo_dt = dt / substeps``.
    realtime : bool
        libfranka's real-time enforcement (``RealtimeConfig.Enforce``; needs a PREEMPT_RT
        kernel). False (``Ignore``) for a VM or franka-sim, where scheduling stalls would trip
        ``communication_constraints_violation``.
    approach_speed : float
        franky's relative dynamics factor (0-1] of the joint motion to q0 in :meth:`start`.
    zero_wrench : bool
        Subtract the wrench estimate at rest after reaching q0.
    """

    def __init__(self, host: str, chain: SerialChain, kp, kd, *, dt: float = 0.01,
                 substeps: int = 5, realtime: bool = True, approach_speed: float = 0.1,
                 zero_wrench: bool = False):
        if chain.n != 7:
            raise ValueError(f"chain: a Franka has 7 joints, got {chain.n}")
        self.host, self.chain = host, chain
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self.dt = number("dt", dt, lo=0.0, lo_open=True, unit="s")
        self.substeps = integer("substeps", substeps, lo=1)
        #: the period of the references send() plays [s]
        self.servo_dt = self.dt / self.substeps
        self.realtime, self.approach_speed = realtime, float(approach_speed)
        self.zero_wrench = zero_wrench
        self._kin = KinematicsData(chain)
        self.robot = self.tracker = None
        self._t0 = 0.0
        self._bias = np.zeros(6)
        self._t_read = 0.0
        #: wall time without the robot's clock advancing before send() gives up [s]
        self.stall_s = 0.5
        #: polling interval of the robot's clock in send() [s]
        self.poll_s = 2e-4

    # ------------------------------------------------------------------------------------
    def _wrench(self, s, q) -> np.ndarray:
        F = WRENCH_SIGN * np.array(s.O_F_ext_hat_K, dtype=float).reshape(6)
        p_K = (np.asarray(s.O_T_EE.matrix) @ np.asarray(s.EE_T_K.matrix))[:3, 3]
        self._kin.update(q)
        p_tool = self._kin.T[:3, 3]
        F[3:] += np.cross(p_K - p_tool, F[:3])  # moment about the tool point
        return F - self._bias

    def read(self) -> Sample:
        fr = self._franky
        try:
            s = self.robot.state
        except fr.Exception as e:
            raise RobotError(f"libfranka: {e}") from None
        q = np.array(s.q, dtype=float).reshape(7)
        dq = np.array(s.dq, dtype=float).reshape(7)
        self._t_read = s.time.to_sec() - self._t0
        return Sample(self._t_read, q, dq, self._wrench(s, q))

    def start(self, q0) -> Sample:
        fr = self._franky = _franky()
        cfg = fr.RealtimeConfig.Enforce if self.realtime else fr.RealtimeConfig.Ignore
        try:
            self.robot = fr.Robot(self.host, realtime_config=cfg)
            self.robot.recover_from_errors()
            self.robot.relative_dynamics_factor = self.approach_speed
            self.robot.move(fr.JointMotion(np.asarray(q0, dtype=float)))
            self._t0 = self.robot.state.time.to_sec()
            if self.zero_wrench:
                s = self.robot.state
                self._bias = self._wrench(s, np.asarray(s.q, dtype=float).reshape(7))
            self.tracker = fr.JointImpedanceTracker(self.robot, stiffness=self.kp,
                                                    damping=self.kd)
        except fr.Exception as e:
            self.stop_quietly()
            raise RobotError(f"libfranka: {e}") from None
        return self.read()

    def _robot_time(self) -> float:
        return self.robot.state.time.to_sec() - self._t0

    def send(self, samples) -> bool:
        """Play the command stream's ``samples`` (substeps, 7) [rad], each for ``servo_dt`` of
        the *robot's* clock (``RobotState.time``), then return. Paced by the robot's clock
        rather than the wall clock: on a real FR3 they are the same; a simulator running slower
        than real time (franka-sim: 0.4-0.95x on a loaded machine) then still sees one period
        of samples per 10 ms of its own time, the period the MPC's prediction assumes."""
        fr, tr, robot = self._franky, self.tracker, self.robot
        samples = np.asarray(samples, dtype=float)
        if samples.shape != (self.substeps, 7) or not np.all(np.isfinite(samples)):
            raise RobotError(f"samples: expected ({self.substeps}, 7) finite joint references "
                             f"[rad], got shape {samples.shape}")
        t_start = self._t_read
        h = self.servo_dt
        try:
            for j in range(1, self.substeps + 1):
                tr.set_target(samples[j - 1])
                t_end = t_start + j * h - 1e-4
                wall_limit = time.perf_counter() + self.stall_s
                while True:
                    if not robot.is_in_control:
                        return False
                    if self._robot_time() >= t_end:
                        break
                    if time.perf_counter() > wall_limit:
                        raise RobotError(f"the robot's clock stalled at t = "
                                         f"{self._robot_time():.3f} s for {self.stall_s} s")
                    time.sleep(self.poll_s)
        except fr.Exception as e:
            raise RobotError(f"libfranka: {e}") from None
        return True

    def stop(self) -> None:
        """Ramp the torque down and wait for the arm to rest (franky's TorqueStopMotion);
        raises RobotError with libfranka's reason if the motion had ended in an error."""
        tr, self.tracker = self.tracker, None
        if tr is None:
            return
        fr = self._franky
        try:
            tr.stop()
        except fr.Exception as e:
            raise RobotError(f"libfranka: {e}") from None

    def stop_quietly(self) -> None:
        with contextlib.suppress(RobotError):
            self.stop()
