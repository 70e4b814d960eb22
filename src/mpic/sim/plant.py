"""The simulated robot: a MuJoCo plant torque-controlled at 1 kHz, sensed like the real Panda.

The controller above talks to :class:`Plant` as it would to the real robot: ``reset(q0)``, then
``step(q_d)`` once per control period, reading a :class:`Measurement` back. ``q_d`` is either
one command per physics step, an (N, n) array (N = ``substeps``: what a 1 kHz command stream
such as :class:`mpic.control.stream.CommandStream` sends, libfranka's ``q_d`` every
millisecond), or the (n,) command at the end of the period, which the plant ramps to
linearly (a velocity step at every period boundary, beyond a real Panda's acceleration and
jerk limits; kept for tests and simple users).

Per physics step (1 ms by default) the plant

1. evaluates the state (``mj_step1``: kinematics, M(q), C(q, dq) dq + g(q), contacts);
2. updates the momentum observer (:mod:`mpic.sim.observer`) with the previous step's torque;
3. applies this step's command q_d (the stream's sample, or the linear ramp from the previous
   period's end command to the new one), computes eq. (5) ``tau = K_P (q_d - q) - D dq + g(q)``
   (or the
   inverse-dynamics law (2)-(3)), saturated at +-tau_max; g(q) from a scratch MjData with
   qvel = 0 (``mj_kinematics``, ``mj_comPos``, ``mj_rne(model, data, 0, out)``), never MuJoCo's
   gravcomp, so it counts against the torque limits;
4. integrates (``mj_step2``).

Torque interface (for torque-level controllers): ``step(q_d, tau_ff)`` adds a feed-forward
torque ``tau_ff`` (n,) [N*m], held over the period, to the law's torque before the saturation:
``tau = K_P (q_d - q) - D dq + g(q) + tau_ff``. ``step(None, tau_ff)`` sends no position command
for the period: the PD part is off (K_P = D = 0), ``tau = g(q) + tau_ff`` (inverse-dynamics law:
``C dq + g + tau_ff``), so the controller's torque is all that acts besides the gravity
compensation a torque-controlled Panda applies itself. Without ``tau_ff`` the laws are unchanged
(bit for bit).

Sign convention (project-wide): ``F_ext`` is the wrench the robot exerts on the environment,
world frame, at the tool point; pressing down on a table gives F_z < 0.

Default gains (Panda): K_P = (300, 300, 300, 300, 50, 50, 50) N*m/rad, D = (80, 80, 80, 80, 10,
10, 10) N*m*s/rad. Why: the MPC's model (7) q' = D^-1 K_P (q_d - q) neglects inertia, which needs
a well-damped PD, D^2 >> 4 K_P M: at the ready pose (M_ii <= 1.56 kg*m^2 with armature 0.1)
D^2 / (4 K_P M_ii) >= 3.4 on joints 1-4 and >= 3.6 on 5-7; the time constants D / K_P are
0.27 s and 0.2 s; D stays small enough that joint speeds of ~0.5 rad/s (1 rad/s on the wrist)
fit the 87 / 12 N*m limits, and D dt / M_ii << 2 keeps the explicit 1 kHz damping stable.
The default armature 0.1 kg*m^2 stands in for the reflected rotor inertia (the order used by
MuJoCo Menagerie's Panda; Franka publishes none); it is part of M(q) and the observer knows it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from mpic._checks import finite_array, flag, integer, number
from mpic.robot.chain import SerialChain, panda
from mpic.sim import contact as _contact
from mpic.sim import observer as _obs
from mpic.sim.environments import FoamBlock, RigidSurface
from mpic.sim.mjcf import LinkInertia, build_mjcf

_LAWS = {"pd_gravity": 0, "inverse_dynamics": 1}


class SimulationError(RuntimeError):
    """MuJoCo reported a warning (instability, contact or constraint buffer full, ...)."""


def _vec(name, value, shape, positive=False, nonneg=False):
    return finite_array(name, value, shape, frozen=True, positive=positive, nonnegative=nonneg)


@dataclass(frozen=True)
class ObserverConfig:
    """Generalized momentum observer and sensor noise.

    Parameters
    ----------
    gain : float
        Observer gain K_O [1/s] (> 0, K_O * physics_dt < 1); the estimate follows tau_ext with
        time constant 1 / K_O. Default 100 (10 ms, one MPC period).
    force_noise_std : float
        Standard deviation of white noise added to each component of the wrench estimate at every
        measurement [N, N*m for the moment components].
    torque_noise_std : float
        Standard deviation of white noise on each measured joint torque, every physics step
        [N*m]; it enters the observer (filtered by it) and ``tau_measured``.
    force_bias : (6,) array
        Constant bias added to the wrench estimate [N, N*m].
    rcond : float
        Cut-off of the pseudo-inverse of J^T.
    """

    gain: float = 100.0
    force_noise_std: float = 0.0
    torque_noise_std: float = 0.0
    force_bias: np.ndarray = field(default_factory=lambda: np.zeros(6))
    rcond: float = 1e-6

    def __post_init__(self):
        for name in ("gain", "force_noise_std", "torque_noise_std", "rcond"):
            number(name, getattr(self, name), lo=0.0, real_only=True)
        number("gain", self.gain, lo=0.0, lo_open=True, unit="1/s")
        object.__setattr__(self, "force_bias", _vec("force_bias", self.force_bias, (6,)))


@dataclass(frozen=True)
class PlantConfig:
    """Everything that defines a :class:`Plant`.

    Parameters
    ----------
    chain : SerialChain
        Robot kinematics, limits and tool (default: the Panda with the pushing tip).
    kp : (n,) array or None
        Joint stiffness K_P [N*m/rad] (for ``inverse_dynamics``: [1/s^2]); None: the chain's
        default gains (:meth:`~mpic.robot.chain.SerialChain.default_gains`).
    kd : (n,) array or None
        Joint damping D [N*m*s/rad] (for ``inverse_dynamics``: [1/s]); None: the chain's.
    physics_dt : float
        MuJoCo step [s] (default 1e-3: the 1 kHz torque loop).
    control_dt : float
        Period of :meth:`Plant.step` [s], an integer multiple of ``physics_dt``.
    control_law : str
        ``"pd_gravity"`` (eq. (5)) or ``"inverse_dynamics"`` (eqs. (2)-(4)).
    environment : FoamBlock | RigidSurface | tuple of them | None
        Objects in the world (None: free space).
    observer : ObserverConfig
        Observer gain, noise and bias.
    ft_sensor : bool
        Simulate a wrist force/torque sensor (``Measurement.F_ft``).
    seed : int
        Seed of the sensor-noise generator (reset by :meth:`Plant.reset`).
    inertia : LinkInertia or None
        Link inertias (None: ``chain.inertia``, required then).
    armature : (n,) array
        Reflected rotor inertia per joint [kg*m^2].
    joint_damping : (n,) array
        Viscous friction in the joints [N*m*s/rad] (default 0).
    q0 : (n,) array or None
        Configuration used by the constructor's reset (None: the chain's ready configuration,
        :meth:`~mpic.robot.chain.SerialChain.ready_configuration`) [rad].
    """

    chain: SerialChain = field(default_factory=panda)
    kp: np.ndarray | None = None
    kd: np.ndarray | None = None
    physics_dt: float = 1e-3
    control_dt: float = 1e-2
    control_law: str = "pd_gravity"
    environment: object = None
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    ft_sensor: bool = False
    seed: int = 0
    inertia: LinkInertia | None = None
    armature: np.ndarray | None = None
    joint_damping: np.ndarray | None = None
    q0: np.ndarray | None = None

    def __post_init__(self):
        if not isinstance(self.chain, SerialChain):
            raise ValueError(f"chain: expected a SerialChain, got {type(self.chain).__name__}")
        n = self.chain.n
        if self.kp is None or self.kd is None:
            kp, kd = self.chain.default_gains()
            object.__setattr__(self, "kp", kp if self.kp is None else self.kp)
            object.__setattr__(self, "kd", kd if self.kd is None else self.kd)
        object.__setattr__(self, "kp", _vec("kp", self.kp, (n,), positive=True))
        object.__setattr__(self, "kd", _vec("kd", self.kd, (n,), positive=True))
        for name in ("physics_dt", "control_dt"):
            number(name, getattr(self, name), lo=0.0, lo_open=True, unit="s", real_only=True)
        ratio = self.control_dt / self.physics_dt
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0):
            raise ValueError(
                f"control_dt: expected an integer multiple of physics_dt = {self.physics_dt} s, "
                f"got {self.control_dt} s (ratio {ratio})"
            )
        if self.control_law not in _LAWS:
            raise ValueError(
                f"control_law: expected one of {sorted(_LAWS)}, got {self.control_law!r}"
            )
        env = self.environment
        if env is None:
            env = ()
        elif isinstance(env, FoamBlock | RigidSurface):
            env = (env,)
        else:
            env = tuple(env)
        for i, e in enumerate(env):
            if not isinstance(e, FoamBlock | RigidSurface):
                raise ValueError(
                    f"environment[{i}]: expected a FoamBlock or RigidSurface, got "
                    f"{type(e).__name__}"
                )
        names = [e.name for e in env]
        if len(set(names)) != len(names):
            raise ValueError(f"environment: expected unique names, got {names}")
        object.__setattr__(self, "environment", env)
        if not isinstance(self.observer, ObserverConfig):
            raise ValueError(
                f"observer: expected an ObserverConfig, got {type(self.observer).__name__}"
            )
        if self.observer.gain * self.physics_dt >= 1:
            raise ValueError(
                f"observer.gain: expected gain * physics_dt < 1, got {self.observer.gain} 1/s"
            )
        flag("ft_sensor", self.ft_sensor)
        integer("seed", self.seed)
        inertia = self.inertia
        if inertia is None:
            inertia = self.chain.inertia
        if inertia is None:
            raise ValueError(
                f"inertia: expected a LinkInertia of {n} links (chain {self.chain.name!r} has "
                "none: build it with inertia= or pass one here)"
            )
        if not isinstance(inertia, LinkInertia) or inertia.n != n:
            raise ValueError(f"inertia: expected a LinkInertia of {n} links, got {inertia!r}")
        object.__setattr__(self, "inertia", inertia)
        arm = np.full(n, 0.1) if self.armature is None else self.armature
        object.__setattr__(self, "armature", _vec("armature", arm, (n,), nonneg=True))
        jd = np.zeros(n) if self.joint_damping is None else self.joint_damping
        object.__setattr__(self, "joint_damping", _vec("joint_damping", jd, (n,), nonneg=True))
        q0 = self.chain.ready_configuration() if self.q0 is None else self.q0
        object.__setattr__(self, "q0", _vec("q0", self.chain.check_q(q0, "q0"), (n,)))

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return int(round(self.control_dt / self.physics_dt))


@dataclass(frozen=True)
class Measurement:
    """What the robot reports after a control period.

    Attributes
    ----------
    t : float
        Time [s].
    q, dq : (n,) arrays
        Joint positions [rad] and velocities [rad/s].
    q_d : (n,) array
        The command in force [rad].
    tau_measured : (n,) array
        Measured joint torques (commanded, saturated, plus sensor noise) [N*m].
    F_ext : (6,) array
        Observer estimate of the wrench the robot exerts on the environment, world frame, at
        the tool point [N, N*m].
    F_ext_true : (6,) array
        The simulator's contact wrench of the tool tip on the environment, same convention,
        averaged over the last control period (the impulse divided by ``control_dt``): the mean
        of ``F_ext_true_1k``. MuJoCo's soft contacts make a *sliding* contact hover at the
        micrometre scale at a 1 ms step: the instantaneous force is then a train of 1-3 ms
        pulses whose average is the physical force (its ratio tangential / normal is exactly mu
        in every pulse).
    F_ft : (6,) array or None
        Wrist F/T sensor reading, tool weight compensated, same convention (None if off).
    p_tool : (3,) array
        True tool-frame position, world frame [m].
    R_tool : (3, 3) array
        True tool-frame orientation, world frame.
    q_d_1k : (N, n) array or None
        The command applied at each of the last period's N physics steps [rad] (row k during
        step k; the last row is ``q_d``); (0, n) after a reset; None in a Measurement that does
        not come from :class:`Plant`.
    F_ext_true_1k : (N, 6) array or None
        The simulator's instantaneous contact wrench after each of the last period's physics
        steps (row k at ``t - (N - 1 - k) physics_dt``), same convention as ``F_ext_true`` --
        ground truth for peaks and transients, e.g. an impact, that the period mean hides;
        (0, 6) after a reset; None as for ``q_d_1k``.
    """

    t: float
    q: np.ndarray
    dq: np.ndarray
    q_d: np.ndarray
    tau_measured: np.ndarray
    F_ext: np.ndarray
    F_ext_true: np.ndarray
    F_ft: np.ndarray | None
    p_tool: np.ndarray
    R_tool: np.ndarray
    q_d_1k: np.ndarray | None = None
    F_ext_true_1k: np.ndarray | None = None


_WARNINGS = (
    mujoco.mjtWarning.mjWARN_INERTIA,
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


class Plant:
    """MuJoCo stand-in for the torque-controlled robot.

    Parameters
    ----------
    config : PlantConfig
        The plant's definition. The constructor builds the model and calls
        ``reset(config.q0)``.
    """

    def __init__(self, config: PlantConfig):
        if not isinstance(config, PlantConfig):
            raise ValueError(f"config: expected a PlantConfig, got {type(config).__name__}")
        self.config = config
        chain = config.chain
        n = chain.n
        self.n = n
        self.xml = build_mjcf(
            chain,
            config.inertia,
            environments=config.environment,
            armature=config.armature,
            joint_damping=config.joint_damping,
            physics_dt=config.physics_dt,
            ft_sensor=config.ft_sensor,
        )
        m = mujoco.MjModel.from_xml_string(self.xml)
        self._model = m
        self._data = mujoco.MjData(m)
        self._scratch = mujoco.MjData(m)
        d, s = self._data, self._scratch
        self._site = m.site("tool").id
        self._ft_site = m.site("ft").id
        self._tool_body = m.body("tool").id
        self._tip = m.geom("tool_tip").id if chain.tool.tip_radius > 0 else -1
        # Views into MuJoCo's buffers (stable for the life of the MjData).
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._bias, self._passive = d.qfrc_bias, d.qfrc_passive
        self._sqpos, self._sqvel = s.qpos, s.qvel
        self._site_xpos = d.site_xpos
        nv = m.nv
        self._M = np.zeros((nv, nv))
        self._g = np.zeros(nv)
        self._q_d = np.zeros(n)
        self._q_to = np.zeros(n)  # the last period's end command: where a linear ramp starts
        self._q_cmd = np.zeros((config.substeps, n))  # this period's command per physics step
        self._F_1k = np.zeros((config.substeps, 6))  # true wrench after each physics step
        self._n_1k = 0  # rows of _q_cmd / _F_1k that belong to the last period (0 after reset)
        self._tau_meas = np.zeros(n)
        self._r = np.zeros(n)
        self._phat = np.zeros(n)
        self._M_prev = np.zeros((n, n))
        self._drive = np.zeros(n)
        self._y = np.zeros(n)
        self._noise = np.zeros((config.substeps, n))
        self._jacp = np.zeros((3, nv))
        self._jacr = np.zeros((3, nv))
        self._cf = np.zeros(6)
        self._F_true = np.zeros(6)
        self._kp = np.ascontiguousarray(config.kp)
        self._kd = np.ascontiguousarray(config.kd)
        self._gains_off = np.zeros(n)  # torque mode: no PD
        self._tau_ff = np.zeros(n)
        self._work = np.zeros(n)
        self._tau_max = np.ascontiguousarray(chain.tau_max)
        self._law = _LAWS[config.control_law]
        self._steps = 0
        self._renderer = None
        self._renderer_key = None
        self._warn_count = np.zeros(len(_WARNINGS), dtype=np.int64)
        if config.ft_sensor:
            self._ft_adr = (
                m.sensor_adr[m.sensor("ft_force").id],
                m.sensor_adr[m.sensor("ft_torque").id],
            )
        self.reset(config.q0)

    # ------------------------------------------------------------------ properties
    @property
    def model(self) -> mujoco.MjModel:
        """The MuJoCo model."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo data (live state; do not modify during a run)."""
        return self._data

    @property
    def time(self) -> float:
        """Simulated time since the last reset [s]."""
        return self._steps * self.config.physics_dt

    @property
    def q_d(self) -> np.ndarray:
        """The command in force (n,) [rad] (a copy)."""
        return self._q_d.copy()

    # ------------------------------------------------------------------ dynamics helpers
    def gravity_torque(self, q) -> np.ndarray:
        """g(q) (n,) [N*m] from the scratch MjData (qvel = 0, mj_kinematics, mj_comPos,
        mj_rne without acceleration)."""
        q = self.config.chain.check_q(q, limits=False)
        self._sqpos[: self.n] = q
        self._sqvel[:] = 0.0
        self._gravity_into(self._g)
        return self._g[: self.n].copy()

    def _gravity_into(self, out):
        m, s = self._model, self._scratch
        mujoco.mj_kinematics(m, s)
        mujoco.mj_comPos(m, s)
        mujoco.mj_rne(m, s, 0, out)

    def tool_jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian of the tool frame (6, n), rows [linear; angular], world frame."""
        q = self.config.chain.check_q(q, limits=False)
        self._kinematics_scratch(q)
        return np.vstack([self._jacp[:, : self.n], self._jacr[:, : self.n]])

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia M(q) (n, n) [kg*m^2] of the robot, reflected rotor inertia
        (armature) included, from MuJoCo's composite rigid body algorithm."""
        q = self.config.chain.check_q(q, limits=False)
        m, s = self._model, self._scratch
        self._kinematics_scratch(q)
        mujoco.mj_crb(m, s)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, s, full)
        return full[: self.n, : self.n].copy()

    def tool_pose(self, q):
        """Tool-frame position (3,) [m] and rotation (3, 3), world frame, from MuJoCo's
        kinematics at ``q`` (n,) [rad]."""
        q = self.config.chain.check_q(q, limits=False)
        self._kinematics_scratch(q)
        s = self._scratch
        return s.site_xpos[self._site].copy(), s.site_xmat[self._site].reshape(3, 3).copy()

    def _kinematics_scratch(self, q):
        m, s = self._model, self._scratch
        self._sqpos[: self.n] = q
        mujoco.mj_kinematics(m, s)
        mujoco.mj_comPos(m, s)
        mujoco.mj_jacSite(m, s, self._jacp, self._jacr, self._site)

    # ------------------------------------------------------------------ interface
    def reset(self, q0=None) -> Measurement:
        """Put the robot at rest at ``q0`` (n,) [rad] (default ``config.q0``), q_d := q0,
        environment springs relaxed, observer and noise generator initialised, time 0."""
        cfg = self.config
        q0 = cfg.q0 if q0 is None else cfg.chain.check_q(q0, "q0")
        m, d = self._model, self._data
        mujoco.mj_resetData(m, d)
        mujoco.mj_resetData(m, self._scratch)
        self._qpos[: self.n] = q0
        self._q_d[:] = q0
        self._q_to[:] = q0
        self._n_1k = 0
        self._steps = 0
        self._rng = np.random.default_rng(cfg.seed)
        self._force_noise = np.zeros(6)
        self._draw_force_noise()
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, self._M)
        self._M_prev[:] = self._M[: self.n, : self.n]
        self._phat[:] = 0.0
        self._r[:] = 0.0
        # Torque the controller applies at rest, for the first observer update.
        self._sqpos[:] = self._qpos
        self._sqvel[:] = 0.0
        self._gravity_into(self._g)
        self._tau_meas[:] = np.clip(self._g[: self.n], -self._tau_max, self._tau_max)
        self._drive[:] = self._tau_meas + self._passive[: self.n] - self._bias[: self.n]
        self._warn_count[:] = [d.warning[w].number for w in _WARNINGS]
        self._F_true[:] = 0.0
        self._accumulate_contact(self._F_true)
        return self.measure()

    def step(self, q_d, tau_ff=None) -> Measurement:
        """Advance one control period.

        Parameters
        ----------
        q_d : (N, n) or (n,) array, or None
            (N, n), N = ``config.substeps``: the command for each physics step, row k applied
            during step k (a 1 kHz command stream's samples). (n,): the command at the end of
            the period; the plant ramps linearly to it from the previous period's end command.
            None: torque mode, no position command (the PD part is off for the period; the
            logged ``q_d`` is the measured q at its start). [rad]
        tau_ff : (n,) array, optional
            Feed-forward torque added to the law's over the period (module docstring) [N*m].

        Raises
        ------
        ValueError
            ``q_d`` of the wrong shape, not finite, or outside the joint limits, or ``tau_ff``
            not a finite (n,) array (checked before anything reaches MuJoCo).
        SimulationError
            MuJoCo reported a warning during the period.
        """
        if tau_ff is None:
            self._tau_ff[:] = 0.0
        else:
            self._tau_ff[:] = finite_array("tau_ff", tau_ff, (self.n,), unit="N*m")
        torque_mode = q_d is None
        if torque_mode:  # no ramp: the PD is off; the command in force is where the robot is
            q_d = self._qpos[: self.n].copy()
            self._q_to[:] = q_d
        kp, kd = (self._gains_off, self._gains_off) if torque_mode else (self._kp, self._kd)
        cfg = self.config
        N = cfg.substeps
        chain = cfg.chain
        arr = np.asarray(q_d, dtype=float)
        if arr.ndim == 2:
            if arr.shape != (N, self.n):
                raise ValueError(f"q_d: expected shape ({self.n},) or ({N}, {self.n}) (one "
                                 f"command per physics step), got {arr.shape}")
            for k in range(N):
                chain.check_q(arr[k], f"q_d[{k}]")
            self._q_cmd[:] = arr
            self._q_to[:] = arr[-1]
        else:
            q_next = chain.check_q(q_d, "q_d", limits=not torque_mode)
            _obs.linear_ramp(self._q_cmd, self._q_to, q_next)
            self._q_to[:] = q_next
        m, d = self._model, self._data
        std = cfg.observer.torque_noise_std
        if std > 0:
            self._rng.standard_normal(out=self._noise)
            self._noise *= std
        gain, dt, law = cfg.observer.gain, cfg.physics_dt, self._law
        qpos, qvel, sq, M, g = self._qpos, self._qvel, self._sqpos, self._M, self._g
        step1, step2, fullM = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_fullM
        kin, com, rne = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_rne
        s = self._scratch
        kernel = _obs.control_step
        F_1k = self._F_1k
        F_1k[:] = 0.0
        for k in range(N):
            step1(m, d)
            fullM(m, d, M)
            sq[:] = qpos
            kin(m, s)
            com(m, s)
            rne(m, s, 0, g)
            kernel(
                self._ctrl, self._tau_meas, self._r, self._phat, self._M_prev, self._drive,
                self._q_d, self._q_cmd[k], qpos, qvel, kp, kd, g, self._bias,
                self._passive, M, self._tau_max, self._noise[k], gain, dt, law, self._y,
                self._tau_ff, self._work,
            )
            step2(m, d)
            if d.ncon:
                self._accumulate_contact(F_1k[k])
        self._n_1k = N
        np.sum(F_1k, axis=0, out=self._F_true)
        self._F_true /= N
        self._steps += N
        self._draw_force_noise()
        self._check_warnings()
        return self.measure()

    def _draw_force_noise(self):
        # one draw per control period, so that measure() may be called any number of times
        std = self.config.observer.force_noise_std
        if std > 0:
            self._rng.standard_normal(out=self._force_noise)
            self._force_noise *= std

    def _check_warnings(self):
        d = self._data
        for i, w in enumerate(_WARNINGS):
            num = d.warning[w].number
            if num != self._warn_count[i]:
                self._warn_count[i] = num
                raise SimulationError(
                    f"MuJoCo warning {w.name} at t = {self.time:.4f} s "
                    f"(info {d.warning[w].lastinfo}); the simulation is not trustworthy"
                )

    def contact_wrench(self) -> np.ndarray:
        """Instantaneous true wrench (6,) the tool tip exerts on the environment in the last
        physics step, world frame, about the tool point [N, N*m], from MuJoCo's contact forces.

        ``Measurement.F_ext_true`` is this averaged over the control period (see
        :meth:`measure`)."""
        out = np.zeros(6)
        self._accumulate_contact(out)
        return out

    def _accumulate_contact(self, out):
        if self._tip < 0:
            return
        d = self._data
        c = d.contact
        _contact.accumulate_contact_wrench(
            out, c.geom, c.efc_address, c.dim, c.frame, c.pos, d.efc_force, self._site_xpos,
            self._site, self._tip,
        )

    def _ft_wrench(self) -> np.ndarray:
        d = self._data
        a_f, a_t = self._ft_adr
        R = d.site_xmat[self._ft_site].reshape(3, 3)
        # MuJoCo: force/torque the child subtree (the tool) receives from its parent, in the
        # site frame, about the site. The tool's own weight is compensated (static), as a real
        # F/T driver does with the tool's known load.
        f_parent_on_tool = R @ d.sensordata[a_f : a_f + 3]
        t_parent_on_tool = R @ d.sensordata[a_t : a_t + 3]
        mtool = self._model.body_subtreemass[self._tool_body]
        grav = self._model.opt.gravity * mtool
        com = d.xipos[self._tool_body]
        p_ft = d.site_xpos[self._ft_site]
        # Static balance of the tool: f_parent + weight + f_env_on_tool = 0
        f_env_on_tool = -f_parent_on_tool - grav
        t_env_on_tool_ft = -t_parent_on_tool - np.cross(com - p_ft, grav)
        f = -f_env_on_tool
        p_tool = d.site_xpos[self._site]
        t_tool = -t_env_on_tool_ft - np.cross(p_tool - p_ft, f)
        return np.concatenate([f, t_tool])

    def measure(self) -> Measurement:
        """The robot's sensors now (no physics step; repeated calls within a control period
        return the same values, the sensor noise is drawn once per period)."""
        n = self.n
        cfg = self.config
        q = self._qpos[:n].copy()
        self._kinematics_scratch(q)
        s = self._scratch
        J = np.vstack([self._jacp[:, :n], self._jacr[:, :n]])
        F = _obs.wrench_from_joint_torque(J, self._r, cfg.observer.rcond)
        F += cfg.observer.force_bias
        F += self._force_noise
        F_ft = self._ft_wrench() if cfg.ft_sensor else None
        return Measurement(
            t=self.time,
            q=q,
            dq=self._qvel[:n].copy(),
            q_d=self._q_d.copy(),
            tau_measured=self._tau_meas.copy(),
            F_ext=F,
            F_ext_true=self._F_true.copy(),
            F_ft=F_ft,
            p_tool=s.site_xpos[self._site].copy(),
            R_tool=s.site_xmat[self._site].reshape(3, 3).copy(),
            q_d_1k=self._q_cmd[: self._n_1k].copy(),
            F_ext_true_1k=self._F_1k[: self._n_1k].copy(),
        )

    @property
    def tau_ext_estimate(self) -> np.ndarray:
        """The observer's joint-space estimate r of tau_ext = J^T F_ext (n,) [N*m] (a copy)."""
        return self._r.copy()

    def render(self, width: int = 640, height: int = 480, camera=None, *, trace=(),
               trace_rgba=(1.0, 0.85, 0.1, 1.0), trace_width: float = 4.0,
               fast: bool = False) -> np.ndarray:
        """An RGB frame (height, width, 3) uint8 of the current state (offscreen; set
        ``MUJOCO_GL=egl`` on a headless machine). Reads the state only: rendering never changes
        the simulation.

        Parameters
        ----------
        width, height : int
            Frame size [px], at most the model's offscreen buffer (1280 x 960).
        camera : mujoco.MjvCamera, mapping or None
            The view: a camera, a mapping of a free camera's ``lookat`` (3,) [m], ``distance``
            [m], ``azimuth`` and ``elevation`` [deg], or None for a default view of the
            workspace.
        trace : sequence of (m, 3) arrays
            Polylines in the world frame [m] drawn as lines ``trace_width`` pixels wide in
            colour ``trace_rgba`` (e.g. what a tool has drawn), as many segments as the scene
            has room for (lines, not capsules: a software renderer draws 2000 capsules in
            ~0.6 s, 2000 lines in ~0.05 s).
        fast : bool
            No shadows or reflections and 2x instead of 4x multisampling: 5-10x faster with a
            software renderer (shadows cost most), for videos.
        """
        key = (width, height, bool(fast))
        if self._renderer is None or self._renderer_key != key:
            if self._renderer is not None:
                self._renderer.close()
            vq = self._model.vis.quality
            samples = vq.offsamples
            if fast:
                vq.offsamples = min(samples, 2)  # read when the GL context is made
            try:
                self._renderer = mujoco.Renderer(self._model, height=height, width=width)
            finally:
                vq.offsamples = samples
            self._renderer_key = key
        cam = camera
        if cam is None or not isinstance(cam, mujoco.MjvCamera):
            view = {"lookat": (0.3, 0.0, 0.45), "distance": 2.0, "azimuth": -60.0,
                    "elevation": -20.0}
            view.update(cam or {})
            cam = mujoco.MjvCamera()
            cam.lookat[:] = view["lookat"]
            cam.distance = float(view["distance"])
            cam.azimuth = float(view["azimuth"])
            cam.elevation = float(view["elevation"])
        r = self._renderer
        r.update_scene(self._data, camera=cam)
        scene = r.scene
        if fast:
            scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        rgba = np.asarray(trace_rgba, dtype=np.float32)
        zero3, eye9 = np.zeros(3), np.eye(3).reshape(-1)
        kind, line_px = mujoco.mjtGeom.mjGEOM_LINE, float(trace_width)
        for line in trace:
            pts = np.asarray(line, dtype=np.float64).reshape(-1, 3)
            for a, b in zip(pts[:-1], pts[1:]):
                if scene.ngeom >= scene.maxgeom:
                    break
                g = scene.geoms[scene.ngeom]
                mujoco.mjv_initGeom(g, kind, zero3, zero3, eye9, rgba)
                mujoco.mjv_connector(g, kind, line_px, a, b)
                scene.ngeom += 1
        return r.render()
