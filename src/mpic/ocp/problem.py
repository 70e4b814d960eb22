"""The interaction OCP (18)-(22) assembled for the solver: weights, constraints, the constant
data, the parameter grid, and the initial state of each MPC step.

:class:`InteractionOCP` owns the data the solver reads (:mod:`mpic.ocp.layout`): the constant
data ``constants`` (float64) and ``int_constants`` (int64) -- chain, gains, contact plane, lag,
constraint rows, weights and mode switches, written once, and the equivalent stiffness K̄,
written once per MPC step -- and the grid rows ``params`` (n_hor, np) with what varies along
the horizon: the references, written per step by :meth:`InteractionOCP.update`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from mpic._checks import finite_array, integer, number, rotation_matrix
from mpic.interaction.modes import DEFAULT_FORCE_RATE, ForceRate
from mpic.interaction.modes import force_rate as as_force_rate
from mpic.interaction.plane import Plane
from mpic.ocp import layout as L
from mpic.ocp.assemble import cost_functions
from mpic.ocp.chain_model import chain_model
from mpic.ocp.constraints import (
    ConstraintTerm,
    InputBox,
    JointBox,
    PoseBox,
    WrenchBox,
    bound_vector,
    input_box,
    row_data,
)
from mpic.ocp.references import Function, References
from mpic.ocp.state_kernels import grid_rows_kernel, initial_state_kernel, lead_kernel
from mpic.ocp.terms import (
    W_MAX,
    InputPenalty,
    InputRate,
    JointTracking,
    PoseTracking,
    Stage,
    Term,
    WrenchTracking,
    free_band,
)
from mpic.robot.chain import SerialChain
from mpic.robot.kinematics import forward_kinematics, jacobian, orientation_error_kernel
from mpic.solver.options import Integrator
from mpic.solver.problem import Problem
from mpic.solver.stability import max_stable_step

#: Fewest grid points: two intervals. With one, the input is a single linear segment over the
#: whole horizon and one Runge-Kutta step spans it: the lagged model's position does not depend
#: on the input at all within that step (u -> q_d -> v -> q), so the robot never moves
#: (measured), and the first-order model's chalk path error triples (4.4 -> 15 mm).
N_HOR_MIN = 3


def lag_time(lag_s) -> float:
    """``lag_s`` [s] checked: 0 (the paper's first-order model (7)) or a finite value > 0."""
    return number("lag_s", lag_s, lo=0.0, unit="s",
                  why="0: the first-order model (7), > 0: the lagged one")


def grid_step_limit(kp, kd, lag_s: float = 0.0, integrator: Integrator = Integrator.HEUN,
                    contact_spring: bool = False) -> float:
    r"""The largest grid step Δτ [s] for which ``integrator`` keeps the prediction stable.

    The robot model's linear modes: the first-order model (7) decays per joint with
    ``λ = -μ``, ``μ = K_P/D``; the lagged model (``lag_s`` = τ_v > 0) with the roots of
    ``τ_v λ² + λ + μ = 0``. A contact spring driven by the predicted motion
    (``force_rate="actual"``) couples in: the modes then follow from the eigenvalues μ of
    ``diag(K_P/D) + K D⁻¹ J^T n n^T J``, which lie in ``[min K_P/D, max K_P/D + k c]`` (c the
    Cartesian mobility nᵀJ D⁻¹Jᵀn), and the controller caps ``k c`` at ``1/Δτ``, the stiffest
    spring the grid resolves -- so ``contact_spring`` takes that worst case, valid in every
    configuration and for every stiffness (rigid included). For the first-order model the
    limit is, with Heun and Euler, ``2 min D/K_P`` in free motion and ``min D/K_P`` with the
    spring (RK4: 2.785 and 1.785 times). With Euler, the lagged model and the spring no step
    is stable (``|R|² = 1 + Δτ² K_P/(D τ_v)`` on the spring's mode): the limit is 0.

    Returns 0 if no grid step is stable, else the limit [s] (``max_stable_step``'s accuracy).

    Parameters
    ----------
    kp, kd : (n,) arrays
        PD gains [N*m/rad, N*m*s/rad], > 0.
    lag_s : float
        Velocity lag τ_v [s] of the prediction's robot model (0: first-order model (7)).
    integrator : Integrator
        The solver's state integrator.
    contact_spring : bool
        The prediction has a contact spring fed by the predicted motion.
    """
    kp = np.asarray(kp, dtype=float)
    kd = np.asarray(kd, dtype=float)
    a = kp / kd
    lag = float(lag_s)

    def modes(h):
        mu = a
        if contact_spring:
            mu = np.concatenate([a, np.linspace(a.min(), a.max() + 1.0 / h, 65)])
        if lag == 0.0:
            return -mu.astype(complex)
        disc = np.sqrt(1.0 - 4.0 * lag * mu + 0j)
        return np.concatenate([(-1.0 + disc) / (2.0 * lag), (-1.0 - disc) / (2.0 * lag)])

    return max_stable_step(integrator, modes)


def _limit_reason(kp, kd, lag_s: float, integrator: Integrator, contact_spring: bool,
                  names: tuple[str, str, str]) -> str:
    """Why the grid step limit is what it is, naming the user's parameters."""
    kp_name, kd_name, lag_name = names
    tau = np.asarray(kd, dtype=float) / np.asarray(kp, dtype=float)
    text = (f"{integrator.name.capitalize()}'s stability limit for the prediction model: "
            f"fastest time constant {kd_name} / {kp_name} = {tau.min():.4g} s")
    text += (f", {lag_name} = {lag_s:.4g} s" if lag_s > 0
             else f", first-order model ({lag_name} = 0)")
    if contact_spring:
        text += ", the contact spring at its grid cap k c Δτ = 1"
    return text


def check_grid_step(kp, kd, lag_s: float, integrator: Integrator, contact_spring: bool,
                    horizon: float, n_hor: int, names: tuple[str, ...]) -> float:
    """Raise ValueError unless the grid step horizon / (n_hor - 1) is within
    :func:`grid_step_limit`; return the limit [s]. ``names`` are the caller's names of
    (horizon, n_hor, kp, kd, lag_s), so that the message names what the user set
    (``mpc.horizon``, ``options.n_hor``, ...)."""
    h_name, n_name, kp_name, kd_name, lag_name = names
    args = (kp, kd, lag_s, integrator, contact_spring)
    limit = grid_step_limit(*args)
    dtau = horizon / (n_hor - 1)
    slack = 1.0 + 1e-6  # the bisection's limit is a hair below the exact one (e.g. 2 D/K_P)
    if dtau <= limit * slack:
        return limit
    reason = _limit_reason(*args, (kp_name, kd_name, lag_name))
    if limit <= 0.0:
        hint = ("Heun or RK4, or " if integrator == Integrator.EULER else "") + (
            f"{lag_name} = 0 (first-order model)" if lag_s > 0 else
            f"slower gains (larger {kd_name} / {kp_name})")
        raise ValueError(
            f"{kp_name}, {kd_name}, {lag_name}: expected a prediction model that some grid step "
            f"keeps stable, got none with {integrator.name.capitalize()} ({reason}); use "
            f"{hint}")
    keys = f"{h_name}, {n_name}" + (f", {lag_name}" if lag_s > 0 else "")
    n_min = int(np.ceil(horizon / (limit * slack))) + 1
    hint = f"use {n_name} >= {n_min} or {h_name} <= {limit * (n_hor - 1):.4g} s"
    if lag_s > 0:
        hint += f", or a larger {lag_name}"
    raise ValueError(
        f"{keys}: expected a grid step {h_name} / ({n_name} - 1) <= {limit:.4g} s ({reason}), "
        f"got {horizon:.6g} / {n_hor - 1} = {dtau:.4g} s; {hint}"
    )


def _grid_values(name: str, ref, t: np.ndarray, dim: int, unit: str) -> np.ndarray:
    """A reference's values on the horizon grid ``t``, checked: shape (m, dim), finite."""
    fn = ref.fn if isinstance(ref, Function) else ref  # the user's own function, if any
    try:
        y = np.asarray(fn(t), dtype=float)
    except Exception as e:
        raise ValueError(f"{name}: evaluating the reference on the horizon grid (t = 0 .. "
                         f"{t[-1]:.6g} s) raised {type(e).__name__}: {e}") from e
    return finite_array(name, y, (t.shape[0], dim), unit=unit, why="on the horizon grid")


def _check_references(refs: References, n: int, t: np.ndarray) -> None:
    """Evaluate every reference once on the horizon grid ``t`` (construction-time check)."""
    if refs.q is not None:
        _grid_values("references.q", refs.q, t, n, "rad")
    if refs.F is not None:
        _grid_values("references.F", refs.F, t, 6, "N, N*m")
    if refs.pose is not None:
        _grid_values("references.pose.position", refs.pose.position, t, 3, "m")
        if callable(refs.pose.rotation):
            name = "references.pose.rotation"
            try:
                R = np.asarray(refs.pose.rotation(t), dtype=float)
            except Exception as e:
                raise ValueError(f"{name}: evaluating the reference on the horizon grid raised "
                                 f"{type(e).__name__}: {e}") from e
            finite_array(name, R, (t.shape[0], 3, 3),
                         why="rotation matrices on the horizon grid")
            err = np.abs(np.einsum("kji,kjl->kil", R, R) - np.eye(3)).max(axis=(1, 2))
            bad = np.flatnonzero((err > 1e-6) | (np.linalg.det(R) < 0))
            if bad.size:
                i = int(bad[0])
                raise ValueError(f"{name}: expected rotation matrices (orthonormal, det +1), "
                                 f"got {R[i].tolist()!r} at t = {t[i]:.6g} s")


def _row_source(name: str, value, dim: int) -> np.ndarray:
    """``value`` (dim,) as the (1, dim) C-contiguous float64 row :meth:`InteractionOCP.update`
    copies into every grid row (shape only: the per-step path)."""
    row = np.ascontiguousarray(value, dtype=np.float64)
    if row.shape != (dim,):
        raise ValueError(f"{name}: expected shape ({dim},), got {row.shape}")
    return row.reshape(1, dim)


def _diag_weight(name: str, value, dim: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(dim, float(arr))
    elif arr.shape == (dim, dim):
        off = arr - np.diag(np.diag(arr))
        if np.any(off != 0):
            raise ValueError(f"{name}: only diagonal weight matrices are supported, got {arr!r}")
        arr = np.diag(arr).copy()
    if arr.shape != (dim,):
        raise ValueError(f"{name}: expected shape ({dim},) or ({dim}, {dim}), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or np.any(arr > W_MAX):
        raise ValueError(
            f"{name}: expected a positive semi-definite diagonal weight (finite values in "
            f"[0, {W_MAX:g}]; only the ratios of the weights matter, see W_MAX), got {arr!r}"
        )
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Weights:
    """Diagonal weights of the cost (20), ``‖e‖²_A = ½ eᵀ A e``; any may be zero. They make the
    OCP's standard cost terms (:func:`weight_terms`, :mod:`mpic.ocp.terms`).

    Parameters
    ----------
    q : (n,) [1/rad^2]      joint position error
    p : (6,) [1/m^2, 1/rad^2]  pose error (position, orientation rotation vector)
    F : (6,) [1/N^2, 1/(N*m)^2]  wrench error
    u : (n,) [s^2/rad^2]    control effort on u = dq_d/dt
    du : (n,) [s^3/rad^2]   input rate: the command's acceleration du/dt over the horizon and
                            the step from the last applied input (default 0; the solver
                            evaluates it, :class:`~mpic.ocp.terms.InputRate`)
    du_free : (n,) [rad/s^2]  the input rate's free band: only |du/dt| beyond it is penalised
                            by ``du`` (a soft acceleration bound; default 0: all of it)
    q_T, p_T, F_T           terminal weights (default 0)
    p_free : (6,)           pose weights applied only out of contact, scaled by 1 - s with s the
                            geometric contact indicator (default 0; see :mod:`mpic.ocp.terms`)
    frame : (3, 3) or None  ``R_world_task``: the frame of the pose and wrench weights (p, F,
                            p_free, p_T, F_T), columns the task axes in world coordinates (e.g.
                            z along a contact's outward normal); None: the world frame

    Scalars are broadcast; a diagonal matrix is accepted. Every weight is finite and in
    [0, :data:`W_MAX`] (scale all weights together to fit: only their ratios matter).
    """

    n: int
    q: np.ndarray = 0.0
    p: np.ndarray = 0.0
    F: np.ndarray = 0.0
    u: np.ndarray = 0.1
    du: np.ndarray = 0.0
    du_free: np.ndarray = 0.0
    q_T: np.ndarray = 0.0
    p_T: np.ndarray = 0.0
    F_T: np.ndarray = 0.0
    p_free: np.ndarray = 0.0
    frame: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "n", integer("n", self.n, lo=1))
        for name, dim in (("q", self.n), ("p", 6), ("F", 6), ("u", self.n), ("du", self.n),
                          ("q_T", self.n), ("p_T", 6), ("F_T", 6), ("p_free", 6)):
            object.__setattr__(self, name, _diag_weight(name, getattr(self, name), dim))
        # a rate band [rad/s^2], not a weight: the input-rate term's own check, not W_MAX's
        band = free_band("du_free", self.du_free, self.n)
        band.setflags(write=False)
        object.__setattr__(self, "du_free", band)
        if self.frame is not None:
            R = rotation_matrix("frame", self.frame, tol=1e-9).copy()  # R_world_task
            R.setflags(write=False)
            object.__setattr__(self, "frame", R)


def weight_terms(weights: Weights) -> list[Term]:
    """The cost (20) of ``weights`` as terms: joint, pose (with the out-of-contact weight),
    wrench and input tracking, the terminal joint, pose and wrench terms, and the input rate.
    Every term is there whatever its weight (zero weights included), so every choice of
    weights shares one compiled solver."""
    R = weights.frame
    return [
        JointTracking(weights.q),
        PoseTracking(weights.p, free=weights.p_free, frame=R),
        WrenchTracking(weights.F, frame=R),
        InputPenalty(weights.u),
        JointTracking(weights.q_T, stage=Stage.TERMINAL, name="joint_T"),
        PoseTracking(weights.p_T, frame=R, stage=Stage.TERMINAL, name="pose_T"),
        WrenchTracking(weights.F_T, frame=R, stage=Stage.TERMINAL, name="wrench_T"),
        InputRate(weights.du, free=weights.du_free),
    ]


@dataclass(frozen=True)
class Constraints:
    """Box constraints: joint limits (21a), workspace (22a), wrench (22b), input box.

    Parameters
    ----------
    q_min, q_max : (n,) [rad]
        Joint limits of the prediction; default: the chain's limits shrunk by ``q_margin``.
    p_min, p_max : (6,) [m, rad]
        Workspace box on the pose state; default unbounded (``±inf`` = no constraint).
    F_min, F_max : (6,) [N, N*m]
        Wrench box; default unbounded.
    u_max : (n,) [rad/s]
        Input box ``|u| <= u_max``; default the chain's velocity limits times ``u_scale``.
    q_margin : float [rad]
        Margin inside the chain's joint limits for the default ``q_min``, ``q_max``.
    u_scale : float
        Fraction of the chain's velocity limits for the default ``u_max``, in (0, 1].
    """

    q_min: np.ndarray | None = None
    q_max: np.ndarray | None = None
    p_min: np.ndarray | None = None
    p_max: np.ndarray | None = None
    F_min: np.ndarray | None = None
    F_max: np.ndarray | None = None
    u_max: np.ndarray | None = None
    joint_limits: bool = True
    q_margin: float = 0.05
    u_scale: float = 0.5

    def resolve(self, chain: SerialChain) -> dict[str, np.ndarray]:
        """Bounds for ``chain`` with defaults filled in and every lower <= upper checked."""
        n = chain.n
        u_scale = number("u_scale", self.u_scale, lo=0.0, lo_open=True, hi=1.0,
                         why="of the joint speed limits")
        q_margin = number("q_margin", self.q_margin, lo=0.0,
                          hi=0.5 * float(np.min(chain.q_max - chain.q_min)), hi_open=True,
                          unit="rad", why="below half the narrowest joint range")
        q_min = bound_vector("q_min", self.q_min, n, 0.0) if self.q_min is not None else (
            chain.q_min + q_margin)
        q_max = bound_vector("q_max", self.q_max, n, 0.0) if self.q_max is not None else (
            chain.q_max - q_margin)
        if not self.joint_limits:
            q_min, q_max = np.full(n, -np.inf), np.full(n, np.inf)
        out = {
            "q_min": q_min, "q_max": q_max,
            "p_min": bound_vector("p_min", self.p_min, 6, -np.inf),
            "p_max": bound_vector("p_max", self.p_max, 6, np.inf),
            "F_min": bound_vector("F_min", self.F_min, 6, -np.inf),
            "F_max": bound_vector("F_max", self.F_max, 6, np.inf),
        }
        out["u_max"] = finite_array(
            "u_max", chain.dq_max * u_scale if self.u_max is None
            else bound_vector("u_max", self.u_max, n, 0.0), (n,), positive=True, unit="rad/s")
        for lo, hi in (("q_min", "q_max"), ("p_min", "p_max"), ("F_min", "F_max")):
            # an infinite bound on the wrong side is no "no bound" but an infeasible one
            for name, wrong in ((lo, np.inf), (hi, -np.inf)):
                bad = np.flatnonzero(out[name] == wrong)
                if bad.size:
                    i = int(bad[0])
                    side = "a lower bound < inf" if wrong > 0 else "an upper bound > -inf"
                    none = "-inf" if wrong > 0 else "inf"
                    raise ValueError(f"{name}[{i}]: expected {side} ({none} = no bound), "
                                     f"got {float(out[name][i])!r}")
            bad = np.flatnonzero(out[lo] > out[hi])
            if bad.size:
                i = int(bad[0])
                raise ValueError(
                    f"{lo}, {hi}: expected lower <= upper, got {lo}[{i}] = {out[lo][i]:.6g} > "
                    f"{hi}[{i}] = {out[hi][i]:.6g}"
                )
        return out


class InteractionOCP:
    """The paper's OCP for one chain: the solver :class:`~mpic.solver.Problem`, its constant
    data and parameter grid, and the mapping from a measurement to the initial state.

    Parameters
    ----------
    chain : SerialChain
        The robot (kinematics and limits).
    kp, kd : (n,) arrays
        PD gains the prediction model (7) assumes [N*m/rad, N*m*s/rad], > 0.
    weights : Weights
    constraints : Constraints
    references : References
    horizon : float
        Prediction horizon T [s].
    n_hor : int
        Grid points on the horizon.
    contact : Plane or None
        The plane of the geometric contact model (17) (its point, normal, and the indicator's
        margin and band); None for the threshold model (16) or free motion (the caller then
        zeroes K̄'s free directions).
    force_rate : ForceRate
        What drives the force model: ``DESIRED`` is the paper's (14), Ḟ = K̄ J(q) q̇_d;
        ``ACTUAL`` (default, the tuned one) uses the predicted joint velocity of (7),
        Ḟ = K̄ J(q) q̇, so the force also follows the PD loop's lag behind q_d (see
        :mod:`mpic.ocp.model`).
    lag_s : float
        Velocity lag τ_v [s] of the robot model: 0 (default) is the paper's first-order model
        (7); τ_v > 0 adds the joint velocities to the state (``layout.v``) and makes them follow
        (7) with time constant τ_v -- the inertial lag of the PD loop with ``M = τ_v D``
        (:mod:`mpic.ocp.model`).
    integrator : Integrator
        The solver's state integrator (default Heun). The grid step Δτ = horizon / (n_hor - 1)
        must keep it stable on the robot model's own modes (:func:`grid_step_limit`; Heun:
        Δτ <= 2 min D/K_P for the first-order model, lag_s enters for the lagged one; the
        contact spring's share, which depends on the K̄ the caller passes, is checked by
        :class:`~mpic.control.InteractionMPC`, which caps it).
    terms : sequence of Term or ConstraintTerm
        Cost terms added to those of ``weights`` (:func:`weight_terms`), e.g. a penalty of your
        own (:mod:`mpic.ocp.terms`), and constraint terms added to the boxes of ``constraints``
        (:mod:`mpic.ocp.constraints`: a workspace half-space, wrench bounds in a task frame);
        :attr:`terms` and :attr:`constraint_terms` list them all.

    Every reference is evaluated once on the horizon grid here (shape and finite values), so
    a wrong reference fails at construction, by name (``references.F``, ...).
    """

    def __init__(self, chain: SerialChain, kp, kd, weights: Weights, constraints: Constraints,
                 references: References, horizon: float, n_hor: int,
                 contact: Plane | None = None, force_rate: ForceRate = DEFAULT_FORCE_RATE,
                 lag_s: float = 0.0, integrator: Integrator = Integrator.HEUN,
                 terms: Sequence[Term] = ()):
        n = chain.n
        force_rate = as_force_rate(force_rate)
        if contact is not None and not isinstance(contact, Plane):
            raise ValueError(f"contact: expected a Plane or None, got {type(contact).__name__}")
        kp = finite_array("kp", kp, (n,), positive=True)
        kd = finite_array("kd", kd, (n,), positive=True)
        if not isinstance(weights, Weights) or weights.n != n:
            raise ValueError(f"weights: expected Weights for n = {n}, got {weights!r}")
        if not isinstance(references, References):
            raise ValueError(f"references: expected References, got {type(references).__name__}")
        if references.q is not None and references.q.dim != n:
            raise ValueError(f"references.q: expected dimension {n}, got {references.q.dim}")
        if references.F is not None and references.F.dim != 6:
            raise ValueError(f"references.F: expected dimension 6, got {references.F.dim}")
        horizon = number("horizon", horizon, lo=0.0, lo_open=True, unit="s")
        n_hor = integer("n_hor", n_hor, lo=N_HOR_MIN, why="at least two grid intervals")
        lag_s = lag_time(lag_s)
        if not isinstance(integrator, Integrator):
            raise ValueError(f"integrator: expected an Integrator member, got {integrator!r}")
        check_grid_step(kp, kd, lag_s, integrator, False, float(horizon), n_hor,
                        ("horizon", "n_hor", "kp", "kd", "lag_s"))
        self.lag_s = lag_s
        self.chain, self.kp, self.kd = chain, kp, kd
        self.weights, self.references, self.contact = weights, references, contact
        self.bounds = constraints.resolve(chain)
        self.horizon, self.n_hor = float(horizon), n_hor
        self.tau = np.linspace(0.0, self.horizon, n_hor)
        _check_references(references, n, self.tau)

        # The constraint rows (mpic.ocp.constraints): the box rows of ``constraints`` with a
        # finite bound, in the order q, p, F, then those of the constraint terms in ``terms``;
        # they are the problem's nh_active rows of a fixed nh (layout.constraint_rows), so the
        # compiled step never depends on which bounds are finite.
        terms = list(terms)
        for i, term in enumerate(terms):
            if not isinstance(term, Term | ConstraintTerm):
                raise ValueError(f"terms[{i}]: expected a Term (mpic.ocp.terms) or a "
                                 f"ConstraintTerm (mpic.ocp.constraints), got "
                                 f"{type(term).__name__}")
        b = self.bounds
        #: The constraint terms: the boxes of ``constraints`` (the input box last), then those
        #: in ``terms``.
        self.constraint_terms = [JointBox(b["q_min"], b["q_max"]),
                                 PoseBox(b["p_min"], b["p_max"]),
                                 WrenchBox(b["F_min"], b["F_max"]),
                                 InputBox(-b["u_max"], b["u_max"])]
        self.constraint_terms += [t for t in terms if isinstance(t, ConstraintTerm)]
        lay = L.OcpLayout(n, L.constraint_rows(n), lag=lag_s > 0)
        rows = [r for c in self.constraint_terms for r in c.rows(lay)]
        #: The solver's input projection bounds ``(u_min, u_max)`` (n,) [rad/s]: the
        #: intersection of the :class:`~mpic.ocp.constraints.InputBox` terms.
        self.input_box = input_box(self.constraint_terms, n)
        #: The rows' labels, e.g. ``'q[3] <= -0.1198'`` (:meth:`constraint_labels`).
        self._row_labels = [r.label for r in rows]
        row_floats, row_ints = row_data(rows, lay.nh)
        #: Number of constraint rows (the first ``n_active`` of ``layout.nh``).
        self.n_active = len(rows)
        lay = replace(lay, n_active=len(rows))
        terms = [t for t in terms if not isinstance(t, ConstraintTerm)]
        #: The cost terms: those of ``weights`` (:func:`weight_terms`), then ``terms``.
        self.terms = weight_terms(weights) + terms
        data = [np.asarray(term.data(lay), dtype=float).reshape(-1) for term in self.terms]
        starts = lay.data_start + np.cumsum([0] + [d.size for d in data[:-1]])
        lay = replace(lay, n_data=int(sum(d.size for d in data)))
        self.layout = lay
        self._term_args = [term.args(lay, int(o)) for term, o in zip(self.terms, starts,
                                                                     strict=True)]
        self._term_rates = [term.input_rate(lay) if term.solver_level else None
                            for term in self.terms]
        cost = cost_functions(self.terms, self._term_args, self._term_rates)
        # the constant data (layout: mpic.ocp.layout), written once; K̄ once per step (update)
        C = np.zeros(lay.nc)
        C[lay.c_joint_t] = chain.joint_transforms.reshape(-1)
        C[lay.c_tool_t] = chain.tool_transform.reshape(-1)
        C[lay.c_base_t] = chain.base_transform.reshape(-1)
        C[lay.c_a] = kp / kd
        C[lay.c_b] = 1.0 / kd
        if contact is not None:
            C[lay.c_plane] = np.concatenate([contact.point, contact.normal,
                                             [contact.margin, contact.band]])
        C[lay.c_lag] = lag_s
        C[lay.c_rows] = row_floats
        for d, o in zip(data, starts, strict=True):
            C[o : o + d.size] = d
        CI = np.zeros(lay.nci, dtype=np.int64)
        CI[L.I_N_ACTIVE] = self.n_active
        CI[L.I_GEOMETRIC] = contact is not None
        CI[L.I_RATE] = L.RATE_ACTUAL if force_rate is ForceRate.ACTUAL else L.RATE_DESIRED
        CI[L.I_LAGGED] = lag_s > 0
        CI[lay.ci_rows] = row_ints
        self.force_rate = force_rate
        #: The constant data ``c`` (float64, :mod:`mpic.ocp.layout`); the problem holds this
        #: array (write in place only).
        self.constants = C
        #: The integer constant data ``ci`` (int64).
        self.int_constants = CI
        #: The grid rows (n_hor, np): the references on the horizon (:meth:`update`).
        self.params = np.zeros((n_hor, lay.np))
        self._rot_err = np.empty((n_hor, 3))  # update's orientation errors (scratch)
        self._t = np.empty(n_hor)  # update's grid times and reference values (scratch)
        self._qref = np.empty((n_hor, n))
        self._fref = np.empty((n_hor, 6))
        self._pos_ref = np.empty((n_hor, 3))
        self._e3 = np.empty(3)
        self._e3_row = self._e3.reshape(1, 3)  # a view: one orientation error for every row
        self._R, self._Ra = np.empty((3, 3)), np.empty((3, 3))  # initial state's scratch
        self._no_dq = np.empty(0)
        self._f_out = np.empty(lay.nx)  # lead_wrench's dynamics and scratch rows
        self._f_w = np.zeros(lay.nw)
        self._shift_any = False
        self.position_shift_m = np.zeros(3)
        self._R_const = (None if references.pose is None or callable(references.pose.rotation)
                         else np.ascontiguousarray(references.pose.rotation, dtype=np.float64))
        self._kbar = C[lay.c_kbar]  # a view: update writes K̄ through it
        self._s_qref = lay.g_q_ref
        self._s_pref = lay.g_p_ref
        self._s_fref = lay.g_f_ref
        model = chain_model(chain)  # the OCP's functions with the chain's generated kinematics
        self.problem = Problem(
            nx=lay.nx, nu=lay.nu, np=lay.np, nw=lay.nw, nh=lay.nh,
            f=model.f, dfdx_vec=model.dfdx_vec, dfdu_vec=model.dfdu_vec,
            l=cost.l, dldx=cost.dldx, dldu=cost.dldu, V=cost.V, dVdx=cost.dVdx,
            h=model.h, dhdx_vec=model.dhdx_vec, dhdu_vec=model.dhdu_vec,
            name="interaction_ocp", nh_active=self.n_active, input_rate=cost.input_rate,
            input_rate_free=cost.input_rate_free, constants=C, int_constants=CI,
        )

    # -----------------------------------------------------------------------------------------
    def term_problems(self) -> dict[str, Problem]:
        """One solver :class:`~mpic.solver.Problem` per cost term (its name: the problem with
        this OCP's dynamics and constraints and that term as the whole cost), e.g. to run
        :func:`mpic.solver.derivatives.check_derivatives` over every term by itself."""
        out = {}
        for term, args, rate in zip(self.terms, self._term_args, self._term_rates, strict=True):
            c = cost_functions([term], [args], [rate])
            out[term.name] = replace(self.problem, l=c.l, dldx=c.dldx, dldu=c.dldu, V=c.V,
                                     dVdx=c.dVdx, input_rate=c.input_rate,
                                     input_rate_free=c.input_rate_free,
                                     name=f"interaction_ocp[{term.name}]")
        return out

    def constraint_labels(self) -> list[str]:
        """A label per constraint row (the first :attr:`n_active` rows), e.g.
        ``'q[3] <= -0.1198'``."""
        return list(self._row_labels)

    def update(self, t_k: float, K_bar: np.ndarray, R_anchor: np.ndarray,
               q_now: np.ndarray, F_now: np.ndarray, p_now: np.ndarray) -> np.ndarray:
        """Write the per-step data: K̄ (6, 6) [N/m, N*m/rad] (world frame), once, into the
        constant data, and the references on the grid ``t_k + tau`` into the grid rows, which
        it returns. Orientation references become rotation vectors relative to ``R_anchor``
        (the same anchor as the initial state's). Absent references take the current value
        (q_now, F_now, p_now) so a stray weight pulls nowhere."""
        P = self.params
        K = np.ascontiguousarray(K_bar, dtype=np.float64)
        if K.shape != (6, 6):  # (inline, shape only: the controller's per-step path)
            raise ValueError(f"K_bar: expected shape (6, 6), got {K.shape}")
        t = self._t
        np.add(t_k, self.tau, out=t)
        refs = self.references
        if refs.q is None:
            q_src = _row_source("q_now", q_now, self.chain.n)
        else:
            refs.q.write(self._qref, t)
            q_src = self._qref
        if refs.F is None:
            F_src = _row_source("F_now", F_now, 6)
        else:
            refs.F.write(self._fref, t)
            F_src = self._fref
        shift = self._shift_any  # the shift moves the position reference, not p_now
        if refs.pose is None:
            p_row = _row_source("p_now", p_now, 6)
            pos, rot, shift = p_row[:, :3], p_row[:, 3:], False
        else:
            pos = self._pos_ref
            refs.pose.position.write(pos, t)
            Ra = np.ascontiguousarray(R_anchor, dtype=np.float64)
            if callable(refs.pose.rotation):
                R = np.ascontiguousarray(refs.pose.rotations(t), dtype=np.float64)
                rot = self._rot_err
                for i in range(self.n_hor):
                    orientation_error_kernel(self._e3, R[i], Ra)
                    rot[i] = self._e3
            else:  # a constant orientation: one error for the whole horizon
                orientation_error_kernel(self._e3, self._R_const, Ra)
                rot = self._e3_row
        # K̄ into the constant data and the references into the grid rows: one compiled copy
        grid_rows_kernel(P, self._kbar, K, q_src, self._s_qref.start, F_src,
                         self._s_fref.start, pos, self.position_shift_m, shift, rot,
                         self._s_pref.start)
        return P

    def set_plane_point(self, point) -> None:
        """Move the geometric contact model's plane to pass through ``point`` (3,) [m] (e.g. an
        estimated surface), in the constant data and in :attr:`contact` (a new
        :class:`~mpic.interaction.plane.Plane` with that point); ValueError without a geometric
        contact."""
        if self.contact is None:
            raise ValueError("set_plane_point: the OCP has no geometric contact (contact=None)")
        p = finite_array("point", point, (3,), unit="m")
        self.contact = replace(self.contact, point=p)
        self.constants[L.C_PLANE : L.C_PLANE + 3] = p

    def shift_position_reference(self, shift_m) -> None:
        """Add ``shift_m`` (3,) [m] (world frame) to the position reference from the next
        :meth:`update` on (zeros: the reference as given)."""
        self.position_shift_m = finite_array("shift_m", shift_m, (3,), unit="m").copy()
        self._shift_any = bool(np.any(self.position_shift_m != 0.0))

    @property
    def plane_point(self) -> np.ndarray:
        """The geometric contact model's plane point (3,) [m] as the compiled functions read it
        (a read-only copy)."""
        out = self.constants[L.C_PLANE : L.C_PLANE + 3].copy()
        out.setflags(write=False)
        return out

    def lead_wrench(self, x: np.ndarray, u: np.ndarray, lag_s: float,
                    t: float = 0.0) -> np.ndarray:
        """Advance the wrench of the initial state ``x`` (in place) by ``lag_s`` [s] along the
        model's own force rate: ``F += lag_s Ḟ(x, u)``, the wrench block of the dynamics (19)
        with grid row 0 of :attr:`params` and the constant data (call it after :meth:`update`:
        K̄ and the contact indicator of the step). ``u`` (n,) float64 [rad/s] is the input at
        ``t`` (the force rate of ``ForceRate.ACTUAL`` does not depend on it). Returns ``x``.

        For a force measurement that follows the true wrench with a first-order lag of time
        constant ``lag_s`` (the momentum observer's ``1/K_O``): ``F_meas' = (F - F_meas) /
        lag_s``, so ``F = F_meas + lag_s F_meas'``, with the measurement's rate taken as the
        model's (no differentiation of a noisy signal). A non-finite rate leaves ``x``
        unchanged.

        Raises ``ValueError`` for an ``x`` that is not a finite float64 (nx,) array (it is
        written in place), a ``u`` that is not finite (n,), or a ``lag_s`` that is not finite
        and >= 0 (the compiled f reads x and u at fixed offsets, without bounds checks)."""
        lay = self.layout
        if not (isinstance(x, np.ndarray) and x.dtype == np.float64 and x.shape == (lay.nx,)):
            got = (f"{x.dtype} array of shape {x.shape}" if isinstance(x, np.ndarray)
                   else f"{type(x).__name__} {x!r}")
            raise ValueError(f"x: expected a float64 array of shape ({lay.nx},) (the initial "
                             f"state, updated in place), got a {got}")
        finite_array("x", x)
        u = np.ascontiguousarray(finite_array("u", u, (self.chain.n,), unit="rad/s"))
        lag = number("lag_s", lag_s, lo=0.0, unit="s")
        t = number("t", t, unit="s")
        return self.advance_wrench(x, u, lag, t)

    def advance_wrench(self, x: np.ndarray, u: np.ndarray, lag_s: float, t: float) -> np.ndarray:
        """:meth:`lead_wrench` without its checks, for a caller whose ``x`` (nx,) and ``u``
        (n,) are C-contiguous finite float64 arrays and ``lag_s`` >= 0, ``t`` finite floats
        (the controller's per-step path): the compiled f reads them unchecked. Returns ``x``."""
        self.problem.f(self._f_out, t, x, u, self.params[0], self.constants,
                       self.int_constants, self._f_w)
        lead_kernel(x, self._f_out, 2 * self.chain.n, lag_s)
        return x

    def anchor(self, t_k: float, R_now: np.ndarray) -> np.ndarray:
        """The orientation anchor at ``t_k``: the reference's rotation (or the current one)."""
        if self.references.pose is None:
            return R_now
        if self._R_const is not None:
            return self._R_const
        return self.references.pose.rotations(np.array([t_k]))[0]

    def initial_state(self, q, q_d, F_ext, R_anchor, T_tool=None, dq=None) -> np.ndarray:
        """x_k = [q, q_d, F_ext, p(q)] with p's orientation relative to ``R_anchor``.

        ``T_tool`` (4, 4), the tool pose at ``q`` if the caller has it (else computed).
        With the lagged model (``lag_s > 0``) the state ends with the joint velocities: ``dq``
        (n,) [rad/s], the measured ones; None takes the first-order model's velocity (7) at
        (q, q_d, F_ext). Without the lag ``dq`` is ignored."""
        lay = self.layout
        if T_tool is None:
            pose = forward_kinematics(self.chain, q)
            T_tool = np.eye(4)
            T_tool[:3, :3], T_tool[:3, 3] = pose.rotation, pose.position
        q = np.asarray(q, dtype=float)
        dq_x = self._no_dq
        if lay.lag:
            if dq is None:
                J = jacobian(self.chain, q)
                dq = (self.kp * (np.asarray(q_d) - q) - J.T @ np.asarray(F_ext)) / self.kd
            dq_x = np.asarray(dq, dtype=float)
            if dq_x.shape != (lay.n,):  # inline, shape only: the controller's per-step path
                raise ValueError(f"dq: expected shape ({lay.n},), got {dq_x.shape}")
        x = np.empty(lay.nx)
        self.write_initial_state(x, q, np.asarray(q_d, dtype=float),
                                 np.asarray(F_ext, dtype=float), R_anchor,
                                 np.asarray(T_tool, dtype=float), dq_x)
        return x

    def write_initial_state(self, x, q, q_d, F_ext, R_anchor, T_tool, dq) -> np.ndarray:
        """:meth:`initial_state` into ``x`` (nx,) without its checks or defaults (one compiled
        call; the controller's per-step path): float64 arrays ``q``, ``q_d`` (n,), ``F_ext``
        (6,), ``R_anchor`` (3, 3), ``T_tool`` (4, 4) and ``dq`` -- the measured joint
        velocities (n,) with the lagged model, an empty array without it. Returns ``x``."""
        initial_state_kernel(x, q, q_d, F_ext, T_tool, R_anchor, dq, self._R, self._Ra,
                             self._e3)
        return x
