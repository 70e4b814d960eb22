"""InteractionMPC: the paper's MPC as the setpoint generator of a PD-controlled arm.

Every MPC period (10 ms by default) :meth:`InteractionMPC.step` takes a measurement (time,
joint positions, the external wrench), forms the initial state ``x_k = [q, q_d, F_ext, p(q)]``
(``q_d`` is the controller's own last command, not a measurement), evaluates the equivalent
stiffness K̄ at the measured configuration, solves the OCP, and returns the joint command for
the next period: ``q_d`` at the end of the period and ``dq_d`` so a 1 kHz loop can interpolate.

Safety (this drives a robot). A measurement with NaN/inf, a solve that fails, returns non-finite
values or overruns its deadline never reaches the robot: the controller falls back -- to the
previous solution's input at the matching time (shifted), or, with none left, to holding q_d --
and reports the reason in :attr:`Command.fallback` and the ``mpic.control`` log. Every command,
fallback or not, is rate-limited (``|Δq_d| <= dq_max·dt``) and kept inside the joint limits;
a clamp is reported in :attr:`Command.clamped`, never silent.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from mpic._checks import finite_array, integer, number
from mpic.control.events import SafetyEvent
from mpic.control.limits import (
    joint_limit_kernel,
    joints_of,
    rate_limit_kernel,
    scale_step_kernel,
)
from mpic.control.safety import DeadlinePolicy, SafetyConfig, default_force_limit
from mpic.control.step_kernels import (
    REF_F,
    REF_OK,
    REF_POSE,
    REF_Q,
    all_finite_kernel,
    along_normal_kernel,
    blend_rows_kernel,
    capped_stiffness_kernel,
    limit_probe_kernel,
    reference_check_kernel,
    supervise_step_kernel,
)
from mpic.control.supervisor import ContactSupervisor, noise_std
from mpic.control.workspace import (
    TOL_M,
    HalfSpaces,
    all_inside,
    project_command,
    step_inside,
)
from mpic.estimation.environment import EnvironmentEstimate, EnvironmentEstimator
from mpic.estimation.plausibility import MeasurementFault, MeasurementGuard
from mpic.interaction.contact import ThresholdContact
from mpic.interaction.modes import (
    DEFAULT_CONTACT_KIND,
    DEFAULT_FORCE_RATE,
    THRESHOLD_N,
    ContactKind,
    ForceRate,
    contact_kind,
)
from mpic.interaction.modes import force_rate as as_force_rate
from mpic.interaction.plane import Plane
from mpic.interaction.stiffness import cartesian_stiffness, equivalent_stiffness
from mpic.ocp.problem import (
    N_HOR_MIN,
    Constraints,
    InteractionOCP,
    Weights,
    check_grid_step,
    lag_time,
)
from mpic.ocp.references import References
from mpic.robot.chain import SerialChain
from mpic.robot.kinematics import KinematicsData
from mpic.robot.pseudo_inverse import damped_pinv
from mpic.so3 import unit_normal
from mpic.solver.options import SolverOptions, Status
from mpic.solver.solver import Solver

log = logging.getLogger("mpic.control")

_FAULT_EVENT = {
    MeasurementFault.NONFINITE: SafetyEvent.NONFINITE_MEASUREMENT,
    MeasurementFault.STALE: SafetyEvent.STALE_MEASUREMENT,
    MeasurementFault.JOINTS: SafetyEvent.IMPLAUSIBLE_JOINTS,
    MeasurementFault.WRENCH: SafetyEvent.IMPLAUSIBLE_WRENCH,
}

_NO_EVENTS = SafetyEvent(0)
#: Accepted samples after a reset from which the force reading's noise is estimated (0.3 s at
#: the paper's 10 ms).
NOISE_SAMPLES = 30
_NO_STATUS = Status(0)
_STATUS: dict[int, Status] = {}  # the solver's status bits as flags, built once per value

#: Table I of the paper: T = 0.3 s, N_hor = 30, 4 gradient and 1 multiplier iteration, 10 ms.
TABLE_I = {"horizon": 0.3, "n_hor": 30, "max_grad_iter": 4, "max_mult_iter": 1, "dt": 0.01}


def threshold_levels(epsilon_N: float) -> tuple[np.ndarray, np.ndarray]:
    """The threshold model's (6,) task-frame switch levels and hysteresis widths from one force
    level: ``epsilon_N`` [N] on the forces, a fifth of it [N*m] on the torques, the hysteresis
    0.4 of each -- :class:`ContactModel`'s defaults (0.5 N) and the scenario config's
    ``model.epsilon``."""
    e = number("epsilon_N", epsilon_N, lo=0.0, lo_open=True, unit="N")
    eps = np.array([e, e, e, e / 5.0, e / 5.0, e / 5.0])
    return eps, 0.4 * eps



#: No half-spaces (a limit that is off this step), for :meth:`InteractionMPC._limit`'s probe.
_NO_SET = HalfSpaces.of_unit_rows(np.empty((0, 3)), np.empty(0))


@dataclass(frozen=True)
class ContactModel:
    """What the MPC assumes about the environment.

    Parameters
    ----------
    kind : ContactKind
        ``GEOMETRIC`` (17): the prediction switches K_e on (the plane's smooth indicator) as
        the predicted tool reaches ``plane``. ``THRESHOLD`` (16): K_e per task-frame direction
        of ``plane`` switched by the measured force (``epsilon``, ``hysteresis``) and held
        over the horizon. ``NONE``: free motion (K̄ = 0; ``plane`` may be None). A string
        (``"geometric"``, ...) is taken as its member.
    plane : Plane
        The contact surface: point, outward normal, task frame ``R_world_obj`` (z = normal),
        the stiffness K_e's task-frame diagonal [N/m, N*m/rad] (``np.inf`` = rigid, K̄ =
        K_P,cart, eq. (12)) and the geometric indicator's margin and band.
    epsilon, hysteresis : (6,) arrays
        Threshold model thresholds [N, N*m] and hysteresis widths (task frame); default
        :func:`threshold_levels` of :data:`~mpic.interaction.modes.THRESHOLD_N`.
    force_rate : ForceRate
        Force model: ``ACTUAL`` (default, tuned on the paper's scenarios) Ḟ = K̄ J q̇ with q̇
        the prediction's joint velocity (7), which includes the PD loop's lag; ``DESIRED`` the
        paper's Ḟ = K̄ J q̇_d (14) (:class:`~mpic.ocp.InteractionOCP`). A string is taken as
        its member.
    """

    kind: ContactKind = DEFAULT_CONTACT_KIND
    plane: Plane | None = None
    epsilon: np.ndarray = field(default_factory=lambda: threshold_levels(THRESHOLD_N)[0])
    hysteresis: np.ndarray = field(default_factory=lambda: threshold_levels(THRESHOLD_N)[1])
    force_rate: ForceRate = DEFAULT_FORCE_RATE

    def __post_init__(self):
        object.__setattr__(self, "kind", contact_kind(self.kind, "kind"))
        object.__setattr__(self, "force_rate", as_force_rate(self.force_rate))
        if self.plane is not None and not isinstance(self.plane, Plane):
            raise ValueError(f"plane: expected a Plane or None, got {type(self.plane).__name__}")
        if self.kind is not ContactKind.NONE and self.plane is None:
            raise ValueError(f"plane: the {self.kind.value} contact model needs a Plane, got None")
        if self.kind is ContactKind.THRESHOLD:
            ThresholdContact(self.epsilon, self.hysteresis)  # validates

    @property
    def stiffness(self) -> np.ndarray:
        """K_e's task-frame diagonal (6,) [N/m, N*m/rad] (zeros without a plane)."""
        return np.zeros(6) if self.plane is None else self.plane.stiffness

    @property
    def R_world_obj(self) -> np.ndarray:
        """The task frame (3, 3) (identity without a plane)."""
        return np.eye(3) if self.plane is None else self.plane.R_world_obj

    @property
    def point(self) -> np.ndarray | None:
        """A point of the contact plane [m] (None without one)."""
        return None if self.plane is None else self.plane.point

    @property
    def normal(self) -> np.ndarray | None:
        """The plane's outward unit normal (None without one)."""
        return None if self.plane is None else self.plane.normal

    def geometric(self) -> Plane | None:
        """The plane of the geometric model (17) for the OCP (None for the other kinds)."""
        return self.plane if self.kind is ContactKind.GEOMETRIC else None


def velocity_lag(J, M, kd, direction=(0.0, 0.0, 1.0)) -> float:
    """The PD loop's inertial lag along a Cartesian ``direction``, for ``lag_s`` [s].

    ``tau_v = (e^T J D^-1 J^T e) / (e^T J M^-1 J^T e)``: the Cartesian mass along the unit
    vector e times the Cartesian mobility of the damped robot (7), i.e. the time constant
    m_e / d_e of the real second-order response that the first-order model neglects.

    Parameters
    ----------
    J : (6, n) array
        Tool Jacobian at the configuration of interest (world frame).
    M : (n, n) array
        Joint-space inertia at that configuration, incl. reflected rotor inertia [kg*m^2].
    kd : (n,) array
        PD damping D [N*m*s/rad].
    direction : (3,) array
        Translational direction (normalised here), e.g. the contact normal.
    """
    J = np.asarray(J, dtype=float)
    n = J.shape[1] if J.ndim == 2 else -1
    if J.ndim != 2 or J.shape[0] != 6:
        raise ValueError(f"J: expected shape (6, n), got {J.shape}")
    M = finite_array("M", M, (n, n))
    kd = finite_array("kd", kd, (n,), positive=True)
    Je = unit_normal("direction", direction) @ J[:3]
    return float((Je @ (Je / kd)) / (Je @ np.linalg.solve(M, Je)))


def observer_lag(observer_gain: float | None) -> float:
    """The lag [s] of a measured wrench behind the true one, for ``force_lag_s``: a momentum
    observer's first-order lag ``1 / K_O`` (``observer_gain`` K_O [1/s], > 0); None (a wrist
    force/torque sensor, no observer): 0. The scenario config's ``model.force_lag_s = none``
    is this of its ``sensor.observer_gain`` (or of None with ``sensor.use_ft_sensor``)."""
    if observer_gain is None:
        return 0.0
    return 1.0 / number("observer_gain", observer_gain, lo=0.0, lo_open=True, unit="1/s")


def _with_input_box(options: SolverOptions, u_lo: np.ndarray, u_hi: np.ndarray
                    ) -> SolverOptions:
    """``options`` with the OCP's input box ``u_lo <= u <= u_hi`` (n,) [rad/s]
    (:attr:`~mpic.ocp.InteractionOCP.input_box`, its InputBox terms): a None ``u_min`` /
    ``u_max`` takes it, a given one must lie inside it (ValueError otherwise)."""
    n = u_hi.shape[0]
    box = {}
    for name, given, limit, sign in (("u_min", options.u_min, u_lo, -1.0),
                                     ("u_max", options.u_max, u_hi, 1.0)):
        if given is None:
            box[name] = tuple(float(v) for v in limit)
            continue
        arr = finite_array(f"options.{name}", given, (n,), allow_inf=True, unit="rad/s",
                           why="one per joint")
        bad = np.flatnonzero(sign * arr > sign * limit + 1e-12 * np.abs(limit))
        if bad.size:
            i = int(bad[0])
            sym = np.array_equal(-u_lo, u_hi)
            what = (f"|u| <= u_max = {np.round(u_hi, 6).tolist()}" if sym else
                    f"{np.round(u_lo, 6).tolist()} <= u <= {np.round(u_hi, 6).tolist()}")
            raise ValueError(
                f"options.{name}: expected an input box inside the constraints' {what} rad/s "
                f"(the OCP's InputBox terms: Constraints.u_max, by default the chain's "
                f"velocity limits times Constraints.u_scale, and any in terms), got "
                f"options.{name}[{i}] = {float(arr[i])!r} rad/s; leave options.u_min/u_max "
                f"None to use the constraints' box"
            )
        box[name] = tuple(float(v) for v in arr)
    return replace(options, **box)


@dataclass(frozen=True)
class Command:
    """One MPC step's output.

    Attributes
    ----------
    t : float
        Measurement time [s]; the command is for [t, t + dt].
    q_d : (n,) array
        Joint command at t + dt [rad] (finite, inside the joint limits).
    dq_d : (n,) array
        The command's velocity at t + dt [rad/s]: the solution's u = q̇_d there (0 when the
        command holds). A 1 kHz command stream (:mod:`mpic.control.stream`) reaches
        ``(q_d, dq_d)`` at the end of the period within the robot's rate limits.
    fallback : str or None
        Why the solver's answer was not used (None when it was).
    clamped : str or None
        Which safety limit changed the command (None when none did).
    events : SafetyEvent
        Every detector that fired or limit that acted this step (``SafetyEvent(0)``: none).
    status : Status
        The solver's status bits (0 when it did not run).
    cost : float
        The solver's cost (NaN when it did not run).
    solve_time_s, step_time_s : float
        Wall time of the solver call and of the whole step [s].
    K_bar_zz : float
        K̄'s world-z diagonal entry this step [N/m] (diagnostics).
    """

    t: float
    q_d: np.ndarray
    dq_d: np.ndarray
    fallback: str | None
    clamped: str | None
    events: SafetyEvent
    status: Status
    cost: float
    solve_time_s: float
    step_time_s: float
    K_bar_zz: float


class InteractionMPC:
    """Model predictive interaction control for one robot.

    Parameters
    ----------
    chain : SerialChain
        Kinematics and limits.
    kp, kd : (n,) arrays
        The PD gains of the robot's joint controller eq. (5) [N*m/rad, N*m*s/rad] (the model
        (7) assumes them).
    weights : Weights
    constraints : Constraints
    references : References
    contact : ContactModel
    options : SolverOptions, optional
        Solver options; default Table I (T = 0.3 s, N_hor = 30, 4 + 1 iterations, dt = 10 ms).
        The input box is the OCP's (its :class:`~mpic.ocp.InputBox` terms: the constraints'
        ``|u| <= u_max``, :meth:`Constraints.resolve`, and any in ``terms``):
        ``options.u_min`` / ``options.u_max`` left None take it; given, they must lie inside it
        (a tighter box is used as given, a looser one raises -- a limit is never dropped).
        The grid step ``options.horizon / (options.n_hor - 1)`` must keep the prediction
        stable (:func:`mpic.ocp.problem.grid_step_limit`: the robot model's time constants
        ``kd / kp``, ``lag_s``, and with a contact spring fed by the predicted motion
        (``force_rate="actual"``, stiffness > 0) that spring at its grid cap); ``n_hor >= 3``.
    deadline_s : float, optional
        A solve slower than this misses its deadline; default ``dt``. What that means is
        ``safety.deadline`` (:class:`~mpic.control.safety.DeadlinePolicy`).
    safety : SafetyConfig, optional
        Force limit, contact supervision, measurement plausibility and deadline policy
        (default :class:`~mpic.control.safety.SafetyConfig()`: deadlines enforced, the force
        limit from the force reference).
    clock : callable, optional
        Returns the time in seconds for timing the solve (default ``time.perf_counter``); a
        simulated clock makes enforced deadlines deterministic.
    lag_s : float, optional
        Velocity lag τ_v [s] of the prediction's robot model (:class:`~mpic.ocp.InteractionOCP`):
        0 (default) is the paper's first-order model (7); τ_v > 0 the second-order model with
        the joint velocities as states (``M = τ_v D``), initialised from the measured ``dq``
        passed to :meth:`step`. The tuned value of the force tasks is the robot's own,
        ``velocity_lag(J, M, kd, normal)`` (:func:`velocity_lag`) from its joint-space inertia
        M at the start -- which the controller does not have (the chain carries kinematics,
        not a mass matrix), so, as in Pinocchio or Crocoddyl, it is computed by the caller from
        its dynamics model and passed; the scenario config's ``model.lag_s = none`` is exactly
        that call with the simulator's M(q0) along the contact normal.
    estimator : EnvironmentEstimator, optional
        Online estimate of the normal stiffness and the surface
        (:mod:`mpic.estimation.environment`; needs the geometric contact model): every accepted
        measurement updates it, and the contact model takes its stiffness (K_e along the
        task-frame normal) and plane point before the solve (:meth:`_use_estimate`).
    terms : sequence of Term or ConstraintTerm, optional
        Cost and constraint terms added to those of ``weights`` and ``constraints``
        (:class:`~mpic.ocp.InteractionOCP`, :mod:`mpic.ocp.terms`, :mod:`mpic.ocp.constraints`).
    force_lag_s : float, optional
        The lag [s] of the measured wrench ``F_ext`` behind the true one, as a first-order lag;
        default 0, the measurement as it is (the controller does not know how ``F_ext`` was
        measured). The tuned value is the sensing's own lag, ``observer_lag(K_O)``
        (:func:`observer_lag`: a momentum observer's ``1/K_O``, 0 for an F/T sensor), which the
        scenario config's ``model.force_lag_s = none`` passes. The
        prediction then starts from the measurement advanced by it along the model's own force
        rate (:meth:`~mpic.ocp.InteractionOCP.lead_wrench`): a lagging estimate otherwise
        shows the MPC less force than it already exerts, by ``lag * Ḟ`` -- on the paper's foam
        ramp (10 ms, 5 N/s) 0.05 N, found only as the ramp ends: 2.5 % overshoot.
    """

    def __init__(self, chain: SerialChain, kp, kd, weights: Weights, constraints: Constraints,
                 references: References, contact: ContactModel | None = None,
                 options: SolverOptions | None = None, deadline_s: float | None = None,
                 lag_s: float = 0.0, safety: SafetyConfig | None = None,
                 clock: Callable[[], float] = time.perf_counter,
                 estimator: EnvironmentEstimator | None = None, terms: Sequence = (),
                 force_lag_s: float = 0.0):
        if not isinstance(chain, SerialChain):
            raise ValueError(f"chain: expected a SerialChain, got {type(chain).__name__}")
        contact = ContactModel(kind=ContactKind.NONE) if contact is None else contact
        if not isinstance(contact, ContactModel):
            raise ValueError(f"contact: expected a ContactModel, got {type(contact).__name__}")
        if not isinstance(constraints, Constraints):
            raise ValueError(f"constraints: expected Constraints, got {type(constraints).__name__}")
        if options is None:
            options = SolverOptions(**TABLE_I)
        if not isinstance(options, SolverOptions):
            raise ValueError(f"options: expected SolverOptions, got {type(options).__name__}")
        n = chain.n
        kp = finite_array("kp", kp, (n,), positive=True)
        kd = finite_array("kd", kd, (n,), positive=True)
        integer("options.n_hor", options.n_hor, lo=N_HOR_MIN, why="at least two grid intervals")
        lag_s = lag_time(lag_s)
        #: The measured wrench's lag [s] the initial state compensates (``force_lag_s``).
        self.force_lag_s = number("force_lag_s", force_lag_s, lo=0.0, unit="s")
        stiff = contact.kind is not ContactKind.NONE and bool(np.any(contact.stiffness > 0))
        if isinstance(weights, Weights) and not stiff and (np.any(weights.F > 0)
                                                           or np.any(weights.F_T > 0)):
            raise ValueError(
                f"weights.F, contact: a force weight needs a contact model with a stiffness "
                f"> 0 (contact.stiffness, inf = rigid; without one the prediction sees no "
                f"force), got kind {contact.kind.value!r}, stiffness {contact.stiffness.tolist()}")
        spring = stiff and contact.force_rate is ForceRate.ACTUAL
        check_grid_step(kp, kd, lag_s, options.integrator, spring, options.horizon,
                        options.n_hor,
                        ("options.horizon", "options.n_hor", "kp", "kd", "lag_s"))
        self.ocp = InteractionOCP(chain, kp, kd, weights, constraints, references,
                                  horizon=options.horizon, n_hor=options.n_hor,
                                  contact=contact.geometric(), force_rate=contact.force_rate,
                                  lag_s=lag_s, integrator=options.integrator, terms=terms)
        # the input box is a constraint term of the OCP; the solver projects onto it
        options = _with_input_box(options, *self.ocp.input_box)
        self.chain, self.contact, self.options = chain, contact, options
        self.dt = number("options.dt", options.dt, lo=0.0, lo_open=True, unit="s",
                         why="the MPC period")
        self.deadline_s = self.dt if deadline_s is None else number(
            "deadline_s", deadline_s, lo=0.0, lo_open=True, allow_inf=True, unit="s")
        self.solver = Solver(self.ocp.problem, options)
        self._kin = KinematicsData(chain)
        self._threshold = (ThresholdContact(contact.epsilon, contact.hysteresis)
                           if contact.kind is ContactKind.THRESHOLD else None)
        self._q_lo = chain.q_min + 1e-3
        self._q_hi = chain.q_max - 1e-3
        self._rate = chain.dq_max * self.dt
        lay = self.ocp.layout
        self._sq_d = lay.q_d
        # constants of the per-step path
        self._R6 = np.zeros((6, 6))
        self._R6[:3, :3] = self._R6[3:, 3:] = self.contact.R_world_obj
        self._R6T = np.ascontiguousarray(self._R6.T)
        self._k = np.empty(6)  # scratch of _stiffness
        self._K_bar = np.empty((6, 6))
        self._K_scaled = np.empty((6, 6))
        self._Jt = np.empty((6, n))
        self._Jn, self._Jn_scaled = np.empty(n), np.empty(n)  # scratch of _along_normal
        self._at_dt = self._grid_weight(self.dt)  # where the next period's command is
        N = self.ocp.n_hor  # scratch of _check_references
        self._ref_cols = tuple((sl.start, sl.stop) for sl in (
            self.ocp._s_qref, self.ocp._s_pref, self.ocp._s_fref))
        self._ref_F3, self._ref_pressing = np.empty((N, 3)), np.empty(N)
        self._x_k = np.empty(lay.nx)  # the initial state, written every step
        self._limited = np.empty(n)  # _limit's re-limited command after a projection
        self._viol = np.empty(3)  # _limit's violations of its three sets at the command [m]
        self._no_dq = np.empty(0)
        self._brake_A, self._brake_y = np.empty((6, 6)), np.empty(6)  # _supervise's scratch
        self._ddq_max_or_none = (np.empty(0) if chain.ddq_max is None  # for _supervise
                                 else np.ascontiguousarray(chain.ddq_max, dtype=np.float64))
        self._inv_kd = 1.0 / self.ocp.kd
        self._dtau = self.ocp.horizon / (self.ocp.n_hor - 1)
        self._bad_bits = int(Status.NONFINITE | Status.INFEASIBLE)
        self.q_d: np.ndarray | None = None
        self._dq_sent: np.ndarray | None = None  # the last command's dq_d [rad/s]
        self._prev_u: np.ndarray | None = None  # last good input trajectory (n_hor, nu)
        self._u_zero = np.zeros(n)
        self._prev_t = 0.0
        self._contact_at_touch: ContactModel | None = None
        #: The modelled surface's point [m] (geometric contact; None without one): a plane
        #: moved away from it moves the position reference with it (:meth:`_set_plane`).
        self._point_modelled = (None if contact.kind is not ContactKind.GEOMETRIC
                                else np.array(contact.point, dtype=float))
        self._init_safety(SafetyConfig() if safety is None else safety, clock, constraints)
        self._init_estimator(estimator)  # [estimation]
        self._warm_up()

    # [estimation] ------------------------------------------------------------------------------
    def _init_estimator(self, estimator: EnvironmentEstimator | None) -> None:
        """[estimation] Check and keep the optional environment estimator."""
        self.estimator, self.estimate = estimator, None
        if estimator is None:
            return
        if not isinstance(estimator, EnvironmentEstimator):
            raise ValueError(f"estimator: expected an EnvironmentEstimator, got "
                             f"{type(estimator).__name__}")
        c = self.contact
        if c.kind is not ContactKind.GEOMETRIC:
            raise ValueError(f"estimator: needs the geometric contact model, got "
                             f"{c.kind.value!r}")
        if (abs(float(c.normal @ estimator.normal) - 1.0) > 1e-9
                or abs(float(c.R_world_obj[:, 2] @ c.normal) - 1.0) > 1e-9):
            raise ValueError("estimator: its normal must be the contact model's (and the task "
                             "frame's z)")
        # one notion of contact: a sample the estimator learns from as contact (pressing at
        # least its contact_force_N, a force it trusts above the sensing noise) is contact for
        # the supervisor too -- not "no contact force, stop" (a soft surface presses less over
        # the supervisor's contact_travel_m than its own, task-independent threshold)
        sup = self.supervisor
        sup.contact_force_N = min(sup.contact_force_N, estimator.config.contact_force_N)

    def _use_estimate(self, est: EnvironmentEstimate) -> None:
        """[estimation] The contact model takes the estimate: its planning stiffness as K_e
        along the task-frame normal (read by :meth:`_stiffness`, which caps it at the grid's
        rigid limit) and the plane point (the OCP's constant data)."""
        k = self.contact.stiffness.copy()
        k[2] = est.planning_stiffness
        self._set_plane(replace(self.contact.plane, stiffness=k, point=est.point))
        self.estimate = est

    def _set_plane(self, plane: Plane) -> None:
        """The contact model's plane, and the OCP's plane point (its constant data) with it;
        the position reference moves with the plane along its normal (:meth:`_follow_plane`)."""
        self.contact = replace(self.contact, plane=plane)
        self.ocp.set_plane_point(plane.point)
        self._follow_plane(plane.point)

    def _follow_plane(self, point: np.ndarray) -> None:
        """Shift the OCP's position reference by the plane's offset from the modelled surface
        along its normal (:meth:`InteractionOCP.shift_position_reference`; zero at the
        modelled plane): the approach's reference lands on the modelled surface, and with the
        plane moved elsewhere (a touch away from the model, an estimated surface) it would,
        out of contact, pull the tool to where the surface was modelled -- on the table met
        10 mm early, declared, a 5 N press-and-back-off cycle every 180 ms, never settled."""
        if self._point_modelled is None or self._normal is None:
            return
        offset = float(self._normal @ (np.asarray(point, dtype=float) - self._point_modelled))
        self.ocp.shift_position_reference(offset * self._normal)

    def _judge_touch(self, t: float) -> SafetyEvent:
        """The confirmed touch, judged once per reset. With a guarded approach, away from the
        modelled surface (:attr:`ContactSupervisor.surface_found_m`: before it, or found by the
        search beyond it) the surface is where it was touched, so the contact model's plane
        (the OCP's constant data, as an estimate would move it) goes there. The force-depth
        limit already measures from the touch; without this the MPC would go on planning with
        its plane, which on a surface met early means out of contact: it drives on towards the
        modelled surface against the depth limit, backs off and comes back (force-foam 10 mm
        early: 1 kHz peak 5.40 N against the 5 N limit, never settled). With an estimator the
        estimate moves the plane instead. A touch earlier than the declared uncertainty allows
        (with none declared, any touch more than the travel early) returns
        ``UNEXPECTED_CONTACT``, with a warning; the plane then moves only if an uncertainty
        was declared (an undeclared model is trusted: see
        :func:`~mpic.control.supervisor.surface_found_kernel`)."""
        sup = self.supervisor
        if not sup.touch_confirmed:
            return _NO_EVENTS
        self._touch_judged = True  # a confirmed touch is judged once, where modelled or not
        unexpected = sup.unexpected_touch
        d = sup.surface_found_m
        if unexpected:
            log.warning("t = %.3f s: a touch %.1f mm before the modelled surface, beyond its "
                        "declared uncertainty safety.surface_uncertainty_m = %.1f mm", t,
                        abs(sup.touch_depth_m) * 1e3, sup.uncertainty_m * 1e3)
        if d is not None and self.estimator is None:
            point = self.contact.point - d * self._normal  # the touch's depth is 0 there
            self._contact_at_touch = self.contact
            self._set_plane(replace(self.contact.plane, point=point))
            log.warning("t = %.3f s: first contact %.1f mm %s the modelled surface: the "
                        "contact model's plane moved to the touch", t, abs(d) * 1e3,
                        "before" if d < 0 else "beyond")
        return SafetyEvent.UNEXPECTED_CONTACT if unexpected else _NO_EVENTS

    def _init_safety(self, safety: SafetyConfig, clock, constraints: Constraints) -> None:
        if not isinstance(safety, SafetyConfig):
            raise ValueError(f"safety: expected SafetyConfig, got {type(safety).__name__}")
        if not callable(clock):
            raise ValueError(f"clock: expected a callable returning seconds, got {clock!r}")
        self.safety, self._clock = safety, clock
        c, ocp = self.contact, self.ocp
        normal = None if c.kind is ContactKind.NONE else c.normal
        self._normal = normal
        self._normal_or_none = np.empty(0) if normal is None else np.ascontiguousarray(
            normal, dtype=np.float64)  # for the compiled checks: empty = no normal
        # the largest pressing force the force reference asks for over the first horizon
        pressing = 0.0
        if ocp.references.F is not None:
            F_ref = np.asarray(ocp.references.F(ocp.tau), dtype=float)
            pressing = float(np.max(self._pressing_of(F_ref)))
        self._limit_from_reference = safety.force_limit_N is None
        if self._limit_from_reference:
            self.force_limit_N = default_force_limit(max(pressing, 0.0))
        else:
            self.force_limit_N = safety.force_limit_N
            if pressing > self.force_limit_N:
                raise ValueError(
                    f"references.F: asks for a pressing force of {pressing:.3g} N, beyond the "
                    f"force limit safety.force_limit_N = {self.force_limit_N:.3g} N")
        #: The force limit at construction [N]: :meth:`reset` returns to it (the limit from
        #: the reference grows with the largest ask seen since the reset).
        self._force_limit_initial = self.force_limit_N
        point = c.point if c.kind is ContactKind.GEOMETRIC else None
        self.supervisor = ContactSupervisor(normal, point, safety.contact_force_N,
                                            safety.contact_travel_m, safety.loss_speed_m_s,
                                            safety.surface_uncertainty_m,
                                            safety.guard_speed_m_s, safety.search_speed_m_s)
        self._q_hold: np.ndarray | None = None  # set while stopped after a contact loss
        self.guard = MeasurementGuard(self.chain.q_min, self.chain.q_max, self.chain.dq_max,
                                      safety.plausibility)
        b = ocp.bounds
        self._workspace = HalfSpaces.box(b["p_min"][:3], b["p_max"][:3])
        self._kin_cmd = KinematicsData(self.chain)
        self._reset_safety_state()

    def _watch_noise(self, t: float, pressing: float) -> None:
        """Collect the first :data:`NOISE_SAMPLES` accepted pressing readings after a reset;
        then estimate the reading's noise (:func:`~mpic.control.supervisor.noise_std`, into
        :attr:`force_noise_std_N`) and warn once if it is above a third of the contact
        threshold: noise at that level is taken for touches (force-foam with 0.3 N noise
        against the 0.3 N threshold confirmed one 7.3 mm in the air; the table, declared, was
        then held off the surface for good)."""
        buf = self._noise_samples
        buf.append(pressing)
        if len(buf) < NOISE_SAMPLES:
            return
        self._noise_samples = None
        sigma = noise_std(buf)
        self.force_noise_std_N = sigma
        thr = self.supervisor.contact_force_N
        if 3.0 * sigma > thr:
            log.warning("t = %.3f s: the force reading's noise (std %.3f N over its first %d "
                        "samples) is above a third of the contact threshold %.3f N "
                        "(safety.contact_force_N): noise can be taken for a touch; set it to at "
                        "least %.2f N", t, sigma, NOISE_SAMPLES, thr, 3.0 * sigma)

    def _reset_safety_state(self) -> None:
        #: The force reading's noise [N] estimated after the reset (None until
        #: NOISE_SAMPLES accepted samples are in; :meth:`_watch_noise`).
        self.force_noise_std_N: float | None = None
        self._noise_samples: list[float] | None = []
        self._ref_delay = 0.0  # the references' clock back in step with t
        if self._contact_at_touch is not None:  # back to the modelled plane
            self.contact = self._contact_at_touch
            self._set_plane(self.contact.plane)
        #: The contact model before a touch moved its plane (:meth:`_judge_touch`);
        #: None while the plane is the modelled one.
        self._contact_at_touch = None
        #: Whether the touch since the reset was judged (:meth:`_judge_touch`).
        self._touch_judged = False
        self._q_hold = None
        self._x_pred: np.ndarray | None = None  # the last solve's state at t + dt
        self._late: tuple[np.ndarray, float] | None = None  # a late solution and its time
        self._coast_s = 0.0  # consecutive time coasted on the prediction [s]
        self._t_last: float | None = None
        self._backing_off = False
        self._below_since: float | None = None
        self._pressing_prev: tuple[float, float] | None = None
        self._force_cap: HalfSpaces | None = None  # the command's depth limit in contact

    def _pressing_of(self, F: np.ndarray) -> np.ndarray:
        """Pressing force along the contact normal of wrench rows ``F`` (..., 6) [N]."""
        if self._normal is None:
            return np.linalg.norm(F[..., :3], axis=-1)
        return -(F[..., :3] @ self._normal)

    def _warm_up(self) -> None:
        """One throw-away solve so compilation (or loading numba's cache) happens here, not in
        the first control period."""
        q = np.clip(np.zeros(self.chain.n), self.chain.q_min, self.chain.q_max)
        self._kin.update(q)
        # the anchor as step() gets it (its array layout selects the compiled specialisation)
        anchor = self.ocp.anchor(0.0, self._kin.rotation)
        x = self.ocp.initial_state(q, q, np.zeros(6), anchor, self._kin.T)
        lay = self.ocp.layout
        # a dead write (step() overwrites x_k before its solve; the throw-away solve below uses
        # x): here for its kernel, with the arrays step() passes it (x_k, the lag's dq or the
        # empty one), so its first call in a control period finds the specialisation loaded
        self.ocp.write_initial_state(self._x_k, q, q, np.zeros(6), anchor,
                                     self._kin.T, np.zeros(lay.n) if lay.lag else self._no_dq)
        P = self.ocp.update(0.0, np.zeros((6, 6)), anchor, q, np.zeros(6),
                            x[self.ocp.layout.p])
        if self.force_lag_s > 0.0:  # the force lead's kernel, on the throw-away state
            self.ocp.advance_wrench(x, self._u_zero, self.force_lag_s, 0.0)
        self.solver.step(x, P, 0.0)
        # the solution's checks and the next period's input (_solve), on its own arrays
        all_finite_kernel(self.solver.workspace.xnext[self._sq_d].copy())
        self._input_at(self.solver.workspace.u.copy(), self.dt)
        self.solver.reset()
        # the per-step kernels too (each loads from numba's cache at its first call: ~30 ms in
        # all), on scratch copies; reset() forgets the guard's and the supervisor's samples
        n = self.chain.n
        self.guard.check(0.0, q, np.zeros(6), None)
        self.guard.reset()
        self._supervise(0.0, 0.0, q)
        _ = self.supervisor.surface_found_m  # (its kernel: read at the first confirmed touch)
        self.supervisor.reset()
        self._workspace.violation(self._kin.tool_pos)
        if self._normal is not None:
            self.supervisor.no_deeper_than(0.0).violation(self._kin.tool_pos)
            # the held command's depth (_slow_reference_clock's, on guarded steps)
            self.supervisor.depth(self._kin_cmd.tool_pos)
            self._along_normal(self.ocp.kp)
        out = np.empty(n)
        rate_limit_kernel(out, q, q, self._rate)
        kc = self._kin_cmd  # _limit's probe (it leaves kc at q: each user recomputes it)
        limit_probe_kernel(out, q, q, self._rate, _NO_SET.A, _NO_SET.b, self._workspace.A,
                           self._workspace.b, _NO_SET.A, _NO_SET.b, *kc.fk_workspace,
                           self._viol)
        # the rate limit after a projection (from a touch on: a 4.5 ms load at force-foam's
        # touch 10 mm before the modelled surface)
        scale_step_kernel(self._limited, q, q, self._rate)
        joint_limit_kernel(out, self._q_lo, self._q_hi)
        capped_stiffness_kernel(np.empty((6, 6)), self._kin.J, self._R6, self._R6T,
                                self._inv_kd, self._dtau, np.zeros(6), self._Jt,
                                self._K_scaled)
        reference_check_kernel(P, *self._ref_cols, self._normal_or_none, self._ref_F3,
                               self._ref_pressing)

    # ------------------------------------------------------------------------------------------
    def reset(self, q0, t0: float = 0.0) -> None:
        """Start from rest at ``q0`` (n,) [rad]: q_d := q0, cold solver, no previous solution."""
        q0 = self.chain.check_q(q0, "q0")
        self.q_d = q0.copy()
        self._dq_sent = None  # the last command's dq_d [rad/s] (None: none since the reset)
        self.solver.reset()
        self._prev_u = None
        self._prev_t = float(t0)
        if self._threshold is not None:
            self._threshold.reset()
        self.guard.reset()
        self.supervisor.reset()
        self._reset_safety_state()
        self.force_limit_N = self._force_limit_initial  # a new task: the reference's asks anew
        if self.estimator is not None:  # [estimation] back to the model's stiffness and plane
            self.estimator.reset()
            self._use_estimate(self.estimator.last)

    def _stiffness(self, q: np.ndarray, F: np.ndarray) -> np.ndarray:
        """The stiffness of the force model this step (world frame, (6, 6)).

        ``ForceRate.DESIRED``: the equivalent stiffness K̄ of (12)-(13) at the measured q.
        ``ForceRate.ACTUAL``: the environment's own K_e (rotated to the world frame), each
        direction capped at the stiffness the integrator resolves (``k_i c_i Δτ <= 1``, with
        c_i the Cartesian mobility e_i^T J D^-1 J^T e_i [m/(N*s)] of the first-order robot
        (7)); a rigid direction (inf) thus becomes the stiffest spring the prediction can
        integrate, whose relaxation is faster than one grid step -- the paper's rigid limit,
        reached without inf or a stiff ODE.
        Free directions of the threshold model (16) are zero in both."""
        c = self.contact
        if c.kind is ContactKind.NONE:
            return np.zeros((6, 6))
        k = self._k
        k[:] = c.stiffness
        if c.kind is ContactKind.THRESHOLD:
            R = c.R_world_obj
            F_task = np.concatenate([R.T @ F[:3], R.T @ F[3:]])
            k[~self._threshold.update(F_task)] = 0.0
        if c.force_rate is ForceRate.DESIRED:
            K_cart = cartesian_stiffness(self._kin.J, self.ocp.kp)
            return equivalent_stiffness(np.diag(k), K_cart, c.R_world_obj)
        # R6 diag(min(k, cap)) R6^T, the cap from the task-frame Jacobian R6^T J (compiled)
        capped_stiffness_kernel(self._K_bar, self._kin.J, self._R6, self._R6T, self._inv_kd,
                                self._dtau, k, self._Jt, self._K_scaled)
        return self._K_bar

    def step(self, t: float, q, F_ext, dq=None, q_d=None) -> Command:
        """One MPC step.

        Parameters
        ----------
        t : float
            Measurement time [s].
        q : (n,) array
            Measured joint positions [rad].
        F_ext : (6,) array
            Measured/estimated wrench the robot exerts on the environment, world frame
            [N, N*m].
        dq : (n,) array, optional
            Measured joint velocities [rad/s]; used (and then required to be finite) only by
            the lagged robot model (``lag_s > 0``), which otherwise starts from the
            first-order model's velocity (7).
        q_d : (n,) array, optional
            The joint command the robot actually holds at ``t`` [rad] (libfranka's
            ``RobotState.q_d``; the 1 kHz command stream's position). Default: this
            controller's own last command. The prediction starts from it, so the model stays
            consistent with what the robot received.

        Returns
        -------
        Command
            Never non-finite, never outside the joint limits, never faster than dq_max.
        """
        t_start = time.perf_counter()
        if self.q_d is None:
            raise RuntimeError("InteractionMPC.step: call reset(q0) first")
        n = self.chain.n
        # own float64 copies, contiguous and writable: the compiled checks and kernels then see
        # one array type whatever the caller passes (a float32, read-only or strided array would
        # compile a new specialisation inside the control loop), and the time a float
        t = float(t)
        q = np.array(q, dtype=np.float64)
        F = np.array(F_ext, dtype=np.float64)
        if q.shape != (n,):
            raise ValueError(f"q: expected shape ({n},), got {q.shape}")
        if F.shape != (6,):
            raise ValueError(f"F_ext: expected shape (6,), got {F.shape}")
        if dq is not None:
            dq = np.array(dq, dtype=np.float64)
            if dq.shape != (n,):
                raise ValueError(f"dq: expected shape ({n},), got {dq.shape}")
        if q_d is not None:
            q_d = np.array(q_d, dtype=np.float64)
            if q_d.shape != (n,) or not all_finite_kernel(q_d):
                raise ValueError(f"q_d: expected a finite array of shape ({n},), got {q_d!r}")
            self.q_d = q_d
        use_dq = dq is not None and self.ocp.layout.lag
        fallback = None
        events = _NO_EVENTS
        status = _NO_STATUS
        cost = float("nan")
        solve_time = 0.0
        kzz = float("nan")
        q_d_next = dq_d = None
        overridden = False  # the command is not the plan's (hold, retract, fallback)
        kin = self._kin
        verdict = self.guard.check(t, q, F, dq)
        if verdict.accepted or np.isfinite(q).all():  # (an accepted q is finite)
            # KinematicsData.update without re-validating q (shape and finiteness checked)
            kin.q[:] = q
            kin.recompute()
        # a stale sample's time does not advance: the controller's own clock of steps does
        t_eff = t if (self._t_last is None or t > self._t_last) else self._t_last + self.dt
        self._t_last = t_eff
        if not verdict.accepted:
            fallback = verdict.reason
            events |= _FAULT_EVENT[verdict.fault]
            sup = self.supervisor
            if sup.approaching(self.safety.approach_zone_m):
                # blind at a touch: the command may not go deeper along the normal than the
                # tool was at the last accepted sample (the motion in the surface's plane goes on)
                self._force_cap = sup.no_deeper_than(sup.depth_last)
                fallback += "; near the surface: no deeper"
            coast = self._coast(t_eff, events)
            if coast is not None:
                events, q_d_next, dq_d, status, cost, solve_time, kzz = coast
                fallback += "; coasting on the prediction"
        else:
            self._coast_s = 0.0
            sup = self.supervisor
            t_prev = self.guard.t_prev_accepted
            pressing = float(self._pressing_of(F))
            if self._noise_samples is not None:
                self._watch_noise(t, pressing)
            if self.estimator is not None:  # [estimation] the environment from this sample
                self._use_estimate(self.estimator.update(t, kin.tool_pos, F))
            # observe, lost and the force-depth limit in one compiled call
            lost, force_cap = self._supervise(pressing,
                                              t - t_prev if t_prev is not None else 0.0,
                                              self.q_d)
            if not self._touch_judged:
                events |= self._judge_touch(t)
            if self._q_hold is not None and sup.in_contact:
                log.warning("t = %.3f s: contact returned (%.2f N): resuming", t, pressing)
                self._q_hold = None
                self._cold_restart()
            elif lost is not None and self._q_hold is None:
                log.warning("t = %.3f s: contact lost (%s): stopping", t, lost)
                self._q_hold = q.copy()
            backoff = self._force_limit_state(t, pressing)
            self._force_cap = force_cap
            if self._q_hold is not None:
                events |= SafetyEvent.CONTACT_LOST
                fallback = f"contact lost ({lost or 'holding'}): tool stopped and held"
                q_d_next, dq_d = self._q_hold.copy(), np.zeros(n)
                overridden = True
            elif backoff:
                # back off: the command retracts to the tool's pose moved out along the normal
                q_d_next, dq_d = self._retract(q), np.zeros(n)
                overridden = True
                events |= SafetyEvent.FORCE_LIMIT
                fallback = (f"force limit: pressing {pressing:.2f} N near or over the limit "
                            f"{self.force_limit_N:.2f} N, backing off")
            else:
                fallback, events, q_d_next, dq_d, status, cost, solve_time, kzz = self._solve(
                    t, q, F, dq if use_dq else None, events)
        if fallback is not None and q_d_next is None:
            q_d_next, dq_d = self._fallback_command(t_eff)
            overridden = True
        if self._late is not None:  # a late solution is the plan from the next period on
            self._prev_u, self._prev_t = self._late
            self._late = None
        if fallback is not None:
            log.warning("t = %.3f s: fallback (%s)", t, fallback)
        q_req = q_d_next
        q_d_next, clamped, limit_events = self._limit(q_d_next)
        if limit_events & SafetyEvent.GUARDED_APPROACH:
            self._slow_reference_clock(q_req, q_d_next)
        if limit_events:
            events |= limit_events
        if clamped:
            log.info("t = %.3f s: command clamped (%s)", t, clamped)
            if limit_events & (SafetyEvent.WORKSPACE_LIMIT | SafetyEvent.FORCE_LIMIT):
                dq_d = np.zeros(n)  # at a limit's face: come to rest there, not beyond it
            elif limit_events & SafetyEvent.GUARDED_APPROACH:
                dq_d = (q_d_next - self.q_d) / self.dt  # on at the capped speed
            dq_d = np.clip(dq_d, -self.chain.dq_max, self.chain.dq_max)
            dq_d[(q_d_next <= self._q_lo) | (q_d_next >= self._q_hi)] = 0.0
        self.q_d = q_d_next
        self._dq_sent = dq_d
        if overridden or clamped:
            # the input-rate cost's last input is the command actually sent, not the plan's
            self.solver.set_last_input(dq_d)
        return Command(t=t, q_d=q_d_next.copy(), dq_d=dq_d, fallback=fallback,
                       clamped=clamped, events=events, status=status, cost=cost,
                       solve_time_s=solve_time, step_time_s=time.perf_counter() - t_start,
                       K_bar_zz=kzz)

    def _cold_restart(self) -> None:
        """After the safety layer overrode the MPC: no warm start, no plan, no prediction; the
        input-rate cost's last input stays the last command sent (the reset forgets it)."""
        self.solver.reset()
        if self._dq_sent is not None:
            self.solver.set_last_input(self._dq_sent)
        self._prev_u = None
        self._x_pred = None

    def _coast(self, t: float, events: SafetyEvent):
        """Solve from the last solve's prediction of this step's state, for at most
        ``safety.coast_s`` of consecutive rejected samples; None when it may not (or fails)."""
        if self._x_pred is None or self._coast_s + self.dt > self.safety.coast_s + 1e-12:
            return None
        lay = self.ocp.layout
        x = self._x_pred
        q_hat, F_hat = x[lay.q].copy(), x[lay.F].copy()
        dq_hat = x[lay.v].copy() if lay.lag else None
        if not (np.isfinite(q_hat).all() and np.isfinite(F_hat).all()):
            return None
        self._kin.update(np.clip(q_hat, self.chain.q_min, self.chain.q_max))
        why, events, q_d_next, dq_d, status, cost, solve_time, kzz = self._solve(
            t, q_hat, F_hat, dq_hat, events, measured=False)
        if why is not None:
            return None
        self._coast_s += self.dt
        return events, q_d_next, dq_d, status, cost, solve_time, kzz

    def _force_limit_state(self, t: float, pressing: float) -> bool:
        """Whether the command backs off this step: on when the pressing force, or its value
        one lookahead ahead at the current rate, exceeds ``trip_ratio`` of the limit; off once
        it has stayed below ``backoff_ratio`` of the limit for ``release_s``."""
        sf, lim = self.safety, self.force_limit_N
        prev, self._pressing_prev = self._pressing_prev, (t, pressing)
        rate = 0.0
        if prev is not None and t > prev[0]:
            rate = max(0.0, (pressing - prev[1]) / (t - prev[0]))
        ahead = pressing + rate * sf.force_lookahead_s
        if not self._backing_off:
            if pressing > sf.trip_ratio * lim or ahead > lim:
                log.warning("t = %.3f s: force limit: %.2f N (%.2f N ahead) against %.2f N",
                            t, pressing, ahead, lim)
                self._backing_off, self._below_since = True, None
                self._cold_restart()
            return self._backing_off
        if pressing < sf.backoff_ratio * lim:
            if self._below_since is None:
                self._below_since = t
            if t - self._below_since >= sf.release_s - 1e-9:
                self._backing_off = False
                self._cold_restart()
        else:
            self._below_since = None
        return self._backing_off

    def _supervise(self, pressing: float, dt: float, q_held: np.ndarray):
        """:meth:`ContactSupervisor.step` on the accepted sample (the tool at the measured q,
        ``pressing`` [N], ``dt`` [s] since the previous accepted sample; ``q_held`` (n,) [rad]
        the command the robot holds, float64 and contiguous) in one compiled call
        (:func:`~mpic.control.step_kernels.supervise_step_kernel`), with the force-depth
        limit's arguments: the PD loop's compliance along the normal at the measured q [m/N],
        the model's normal stiffness [N/m], ``trip_ratio`` of the force limit [N], an
        identified surface's depth [m] (or none) and -- when there will be a limit (touched, or
        ``pressing`` a contact) and the chain has acceleration limits -- the depth of the
        command held now [m], the largest deceleration along the normal that joint
        accelerations within ``chain.ddq_max`` give at the measured q
        (:func:`~mpic.control.step_kernels.brake_along_normal_kernel`) [m/s²] and the period
        [s] (:func:`~mpic.control.supervisor.braking_depth`). Returns ``(lost,
        depth_limit)``."""
        sup, kin, kc = self.supervisor, self._kin, self._kin_cmd
        est = self.estimate  # [estimation] an identified surface replaces the modelled one
        surface = float(est.d0) if est is not None and est.identified else math.nan
        k_model = float(self.contact.stiffness[2]) if self._normal is not None else 0.0
        code, beyond, speed, d_max = supervise_step_kernel(
            *sup.kernel_state, kin.tool_pos, float(pressing), float(dt), self._normal_or_none,
            kin.J, self.ocp.kp, self._Jn, self._Jn_scaled, k_model,
            self.safety.trip_ratio * self.force_limit_N, surface, self._ddq_max_or_none,
            self._brake_A, self._brake_y, *kc.fk_workspace, q_held, self.dt)
        return sup.verdict(code, beyond, speed, d_max)

    @property
    def reference_delay_s(self) -> float:
        """How far the references' clock is behind the controller's [s], >= 0 (0 unless a
        guarded approach capped the command; :meth:`reset` sets it back to 0): the MPC tracks
        the references at ``t - reference_delay_s``."""
        return self._ref_delay

    def _slow_reference_clock(self, q_req: np.ndarray, q_out: np.ndarray) -> None:
        """The task waits for the guarded approach: when the guard's cap shortened the
        command's advance into the surface (``q_req`` the command asked for, ``q_out`` the
        one sent, from the command held now), the references' clock advances this period by
        that fraction of it only (:attr:`reference_delay_s` grows by the rest; ``q_req`` is
        the command before the rate limit, so a rate limit on the same step counts too; a
        hold or a step outward asks for no advance and does not slow it). Without it
        the references ran on while the cap held the command back, and the MPC, which does
        not model the cap, planned ever further ahead of it, so the cap kept the command
        ahead of the tool into the surface (the table where modelled, declared: met at
        12.5 mm/s, 7.60 N against 5 N; now the slowed landing meets it at 2.9 mm/s, 2.82 N)."""
        kin, sup = self._kin_cmd, self.supervisor
        depths = []
        for q in (self.q_d, q_req, q_out):
            kin.q[:] = q
            kin.recompute()
            depths.append(sup.depth(kin.tool_pos))
        asked, sent = depths[1] - depths[0], depths[2] - depths[0]
        if asked > 0.0:
            self._ref_delay += self.dt * (1.0 - min(max(sent / asked, 0.0), 1.0))

    def _along_normal(self, gains: np.ndarray) -> float:
        """``n^T J diag(1/gains) J^T n`` at the measured q: with K_P the PD loop's compliance
        along the contact normal [m/N], with D its mobility [m/(N*s)]."""
        return along_normal_kernel(self._normal_or_none, self._kin.J, gains, self._Jn,
                                   self._Jn_scaled)

    def _retract(self, q: np.ndarray) -> np.ndarray:
        """The joint command that puts the tool ``safety.retract_m`` out along the normal from
        where it is now (the orientation kept)."""
        n_out = self._normal if self._normal is not None else np.zeros(3)
        if self._normal is None and self.guard.F is not None:  # no model: against the force
            f = self.guard.F[:3]
            n_out = f / max(float(np.linalg.norm(f)), 1e-9)
        J = self._kin.J
        dx = np.concatenate([n_out * self.safety.retract_m, np.zeros(3)])
        return q + damped_pinv(J, dx)

    def _solve(self, t, q, F, dq, events, measured: bool = True):
        """References, K̄, x_k, the solve and its checks. Returns ``(fallback, events, q_d_next,
        dq_d, status, cost, solve_time, K_bar_zz)`` with ``q_d_next`` None on a fallback.
        ``measured``: ``F`` is the measurement (advanced by ``force_lag_s``), not a
        prediction."""
        status, cost, solve_time = _NO_STATUS, float("nan"), 0.0
        K_bar = self._stiffness(q, F)
        kzz = float(K_bar[2, 2])
        ocp = self.ocp
        t_ref = t - self._ref_delay
        anchor = ocp.anchor(t_ref, self._kin.rotation)
        if dq is None and ocp.layout.lag:  # the first-order model's velocity (7) as dq
            x_k = ocp.initial_state(q, self.q_d, F, anchor, self._kin.T, None)
        else:  # one compiled call into the controller's own buffer
            x_k = ocp.write_initial_state(self._x_k, q, self.q_d, F, anchor, self._kin.T,
                                          self._no_dq if dq is None else dq)
        try:
            P = ocp.update(t_ref, K_bar, anchor, q, F, x_k[ocp.layout.p])
        except Exception as exc:  # a user's reference function: never out of the control loop
            why = f"reference failed at t = {t:.3f} s: {type(exc).__name__}: {exc}"
            return (why, events | SafetyEvent.REFERENCE_ERROR, None, None, status, cost,
                    solve_time, kzz)
        why = self._check_references(P)
        if why is not None:
            return (why, events | SafetyEvent.REFERENCE_ERROR, None, None, status, cost,
                    solve_time, kzz)
        if measured and self.force_lag_s > 0.0:
            # the input at t (the previous plan's) drives only the paper's force rate (14)
            u_now = self._u_zero
            if self.contact.force_rate is ForceRate.DESIRED and self._prev_u is not None:
                u_now = self._input_at(self._prev_u, min(t - self._prev_t, ocp.tau[-1]))
            ocp.advance_wrench(x_k, u_now, self.force_lag_s, float(t))
        # the compiled step without the result object (x_k and P are the OCP's own
        # contiguous float64 arrays); only the command and the warm-start input are copied
        solver = self.solver
        clock = self._clock
        t_solve = clock()
        bits = solver.step_raw(x_k, P, float(t))
        solve_time = clock() - t_solve
        status = _STATUS.get(bits)
        if status is None:
            status = _STATUS[bits] = Status(bits)
        cost = solver.last_cost
        q_d_sol = solver.workspace.xnext[self._sq_d].copy()
        if bits & self._bad_bits or not all_finite_kernel(q_d_sol):
            solver.reset()
            return (f"solver failed (status {status!r})", events | SafetyEvent.SOLVER_FAILED,
                    None, None, status, cost, solve_time, kzz)
        if solve_time > self.deadline_s:
            late = (f"deadline overrun ({solve_time * 1e3:.2f} ms > "
                    f"{self.deadline_s * 1e3:.2f} ms)")
            if self.safety.deadline is DeadlinePolicy.ENFORCE:
                # not this period's command (it was due); the plan from the next period on
                self._late = (solver.workspace.u.copy(), t)
                self._x_pred = None
                return (late, events | SafetyEvent.DEADLINE_MISSED, None, None, status, cost,
                        solve_time, kzz)
            events |= SafetyEvent.DEADLINE_OVERRUN
        self._prev_u = solver.workspace.u.copy()
        self._prev_t = t
        self._x_pred = solver.workspace.xnext.copy()  # this solve's prediction for t + dt
        return (None, events, q_d_sol, self._input_at(self._prev_u, self.dt), status, cost,
                solve_time, kzz)

    def _check_references(self, P: np.ndarray) -> str | None:
        """Why the references just written into ``P`` are unusable (None if they are fine)."""
        code, pressing = reference_check_kernel(
            P, *self._ref_cols, self._normal_or_none, self._ref_F3, self._ref_pressing)
        if code != REF_OK:
            name = {REF_Q: "q", REF_POSE: "pose", REF_F: "F"}[code]
            return f"reference {name} is not finite on the horizon"
        if self._limit_from_reference:  # the default limit follows the reference's largest ask
            self.force_limit_N = max(self.force_limit_N, default_force_limit(max(pressing, 0)))
        elif pressing > self.force_limit_N:
            return (f"force reference asks for {pressing:.3g} N, beyond the force limit "
                    f"{self.force_limit_N:.3g} N: holding")
        return None

    def _grid_weight(self, s: float) -> tuple[int, float]:
        """The grid interval ``i`` and weight ``w`` of horizon time ``s`` [s]: the input there
        is ``(1 - w) u[i] + w u[i + 1]``."""
        tau = self.ocp.tau
        i = min(int(np.searchsorted(tau, s, side="right")) - 1, tau.shape[0] - 2)
        return i, (s - tau[i]) / (tau[i + 1] - tau[i])

    def _input_at(self, u: np.ndarray, s: float) -> np.ndarray:
        """The piecewise-linear input trajectory ``u`` (n_hor, n) at horizon time ``s`` [s]."""
        i, w = self._at_dt if s == self.dt else self._grid_weight(s)
        out = np.empty(u.shape[1])
        blend_rows_kernel(out, u, i, w)
        return out

    def _fallback_command(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The previous solution's (q_d, q̇_d) at t + dt if it still covers it; else hold:
        in measured contact the command (it keeps the force), out of contact the tool where it
        was last measured (holding a command that leads the lagging PD loop would carry the
        tool on by the lead)."""
        u = self._prev_u
        if u is not None:
            tau = self.ocp.tau
            a, b = t - self._prev_t, t - self._prev_t + self.dt
            if b <= tau[-1]:
                # the exact integral of the piecewise-linear input from a to b (trapezoids
                # between the grid points inside [a, b])
                inner = tau[(tau > a) & (tau < b)]
                s = np.concatenate([[a], inner, [b]])
                us = np.stack([self._input_at(u, si) for si in s])
                integral = (0.5 * (us[1:] + us[:-1]) * np.diff(s)[:, None]).sum(axis=0)
                return self.q_d + integral, us[-1].copy()
        if self.supervisor.in_contact or self.guard.q is None:
            return self.q_d.copy(), np.zeros(self.chain.n)
        return self.guard.q.copy(), np.zeros(self.chain.n)

    def _limit(self, q_d_next: np.ndarray) -> tuple[np.ndarray, str | None, SafetyEvent]:
        """Rate limit, the workspace box on the command's tool point (and the guarded approach's
        and the force cap's half-spaces), the rate limit again after a projection, joint
        limits."""
        reasons = []
        events = _NO_EVENTS
        n = self.chain.n
        out = np.empty(n)
        guard = None
        if self.supervisor.uncertainty_m > 0:  # the guarded approach's cap on the command
            # the PD loop's time constant along the normal: compliance / mobility [s]
            guard = self.supervisor.guard(self._along_normal(self.ocp.kp)
                                          / self._along_normal(self.ocp.kd))
        cands = ((guard or _NO_SET, SafetyEvent.GUARDED_APPROACH,
                  "guarded approach: the command's advance along the normal capped"),
                 (self._workspace, SafetyEvent.WORKSPACE_LIMIT, "workspace box"),
                 (self._force_cap or _NO_SET, SafetyEvent.FORCE_LIMIT,
                  "command depth capped at the force limit's equilibrium"))
        kin = self._kin_cmd
        viol = self._viol
        # the rate limit, the tool point of its command and each set's violation there
        over, at_out = limit_probe_kernel(
            out, self.q_d, q_d_next, self._rate, cands[0][0].A, cands[0][0].b,
            cands[1][0].A, cands[1][0].b, cands[2][0].A, cands[2][0].b, *kin.fk_workspace, viol)
        if over:
            reasons.append(f"rate limit on joints {joints_of(over, n)}")
            events |= SafetyEvent.RATE_LIMIT
        probed = at_out  # viol holds the violations at out (until a projection moves it)
        projected = []  # the sets a projection moved the command into
        for k, (sets, event, what) in enumerate(cands):
            if len(sets) == 0:
                continue
            if probed:
                v = viol[k]
            else:
                if not at_out:  # out is finite and of shape (n,): no re-validation
                    kin.q[:] = out
                    kin.recompute()
                    at_out = True
                v = sets.violation(kin.tool_pos)
            if v <= TOL_M:  # inside: project_command's first test
                continue
            out, changed = project_command(kin, self.chain, self.q_d, out, sets)
            at_out = probed = False
            if changed:
                reasons.append(what)
                events |= event
                projected.append(sets)
        if projected:
            # a projection moves the command off the rate-limited step (a set that moved onto
            # the command, e.g. the force cap at a touch, would be a jump): limited again, so
            # the command approaches the set at the rate limit instead. From a previous
            # command inside the sets the step is shortened along its own direction and
            # bisected back into them (a joint-by-joint clip turns it off the set: pushed
            # against a face, it cycled around it at the full joint rate); from one outside
            # (the set moved onto it) each joint moves towards it at its rate limit
            over = scale_step_kernel(self._limited, self.q_d, out, self._rate)
            if over:
                if all_inside(kin, self.q_d, projected):
                    out = step_inside(kin, self.q_d, self._limited, projected)
                else:
                    rate_limit_kernel(self._limited, self.q_d, out, self._rate)
                    out = self._limited.copy()
                reasons.append(f"rate limit after the projection on joints {joints_of(over, n)}")
                events |= SafetyEvent.RATE_LIMIT
        bad = joint_limit_kernel(out, self._q_lo, self._q_hi)
        if bad:
            reasons.append(f"joint limit on joints {joints_of(bad, n)}")
            events |= SafetyEvent.JOINT_LIMIT
        return out, ("; ".join(reasons) or None), events
