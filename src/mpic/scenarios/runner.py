"""The closed loop of one scenario: build the plant and the controller from a config, run them,
log every MPC step, and write the outputs.

Data flow (ARCHITECTURE.md)::

    every 10 ms:  measurement (q, F_ext from the momentum observer) -> InteractionMPC.step
                  -> target (q_d, dq_d) for the period's end -> CommandStream.set_target
                  -> 10 jerk-limited 1 ms samples (CommandStream.period)
                  -> Plant.step (1 kHz PD + gravity compensation, one sample per physics step)

The controller is told the command the robot actually holds (the stream's position, libfranka's
``RobotState.q_d``). Every 1 kHz sample is logged (``q_d_1k``, ``F_true_1k``): what a real Panda
would receive and what the contact really felt, peaks included.

The controller sees only what a real robot would report (:class:`mpic.sim.plant.Measurement`'s
``t``, ``q``, ``dq``, and ``F_ext`` or the F/T sensor); the true contact force is logged beside
it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mpic.control.baselines import BASELINES
from mpic.control.controller import (
    ContactModel,
    InteractionMPC,
    observer_lag,
    threshold_levels,
    velocity_lag,
)
from mpic.control.protocol import Controller, joint_command, torque_of
from mpic.control.safety import DeadlinePolicy, SafetyConfig, default_force_limit
from mpic.control.stream import CommandStream
from mpic.estimation.environment import EnvironmentEstimator, EstimatorConfig
from mpic.estimation.plausibility import PlausibilityLimits
from mpic.interaction.modes import ContactKind, ForceRate
from mpic.interaction.plane import Plane, tip_clearance
from mpic.ocp.problem import Constraints, InteractionOCP, Weights, check_grid_step
from mpic.ocp.references import Kernel, PoseReference, References
from mpic.robot.chain import MODELS, SerialChain, Tool
from mpic.robot.ik import IKError, inverse_kinematics
from mpic.robot.kinematics import forward_kinematics
from mpic.scenarios.config import ScenarioConfig, validate
from mpic.scenarios.metrics import axis_of, compute_metrics
from mpic.scenarios.reference_kernels import (
    axis_force_reference_kernel,
    landing_reference_kernel,
    lissajous_position_kernel,
    lissajous_reference_kernel,
    ramped_rows_reference_kernel,
    scaled_rows_kernel,
)
from mpic.scenarios.report import write_outputs
from mpic.sim.environments import FoamBlock, RigidSurface
from mpic.sim.plant import ObserverConfig, Plant, PlantConfig
from mpic.solver._build import build_key
from mpic.solver.options import Integrator, LineSearchType, SolverOptions, StepMethod


def build_tool(cfg: ScenarioConfig) -> Tool:
    """The tool ``robot.tool`` names, ``robot.tool_length`` long."""
    r = cfg.robot
    return (Tool.chalk(length=r.tool_length) if r.tool == "chalk"
            else Tool.pushing_tip(length=r.tool_length))


def build_chain(cfg: ScenarioConfig) -> SerialChain:
    """The robot ``robot.model`` names (or ``robot.urdf`` from ``robot.base_link`` to
    ``robot.tip_link``) with the configured tool; the per-joint config fields checked against
    its number of joints.

    Raises
    ------
    ValueError
        Naming the key: a URDF that cannot be loaded (the file and element), a per-joint field
        of another length than the robot's joints, a robot without default gains and no
        ``robot.kp``/``robot.kd``.
    """
    r = cfg.robot
    tool = build_tool(cfg)
    if r.urdf is None:
        chain = MODELS[r.model](tool)
        what = f"robot.model = {r.model!r}"
    else:
        for key in ("base_link", "tip_link", "kp", "kd"):
            if getattr(r, key) is None:
                raise ValueError(f"robot.{key}: expected a value with robot.urdf = {r.urdf!r} "
                                 f"(a URDF names no base or tip link and gives no gains), got "
                                 f"none")
        try:
            chain = SerialChain.from_urdf(r.urdf, r.base_link, r.tip_link, tool=tool)
        except (OSError, ValueError) as e:
            raise ValueError(f"robot.urdf: expected a URDF file with a serial chain from "
                             f"robot.base_link = {r.base_link!r} to robot.tip_link = "
                             f"{r.tip_link!r}, got {r.urdf!r}: {e}") from None
        what = f"robot.urdf = {r.urdf!r}"
    n = chain.n
    for key, value in (("robot.kp", r.kp), ("robot.kd", r.kd), ("robot.q0", r.q0),
                       ("robot.ik_seed", r.ik_seed), ("mpc.w_q", cfg.mpc.w_q),
                       ("mpc.w_u", cfg.mpc.w_u), ("mpc.w_du", cfg.mpc.w_du),
                       ("mpc.w_q_T", cfg.mpc.w_q_T)):
        if value is not None and len(value) != n:
            raise ValueError(f"{key}: expected {n} values, one per joint of {what} "
                             f"({chain.name!r}), got {len(value)}: {list(value)!r}")
    if (r.kp is None or r.kd is None) and chain.default_kp is None:
        raise ValueError(f"robot.kp, robot.kd: expected the joint gains ({n} values each): "
                         f"{what} has no default gains")
    return chain


def joint_gains(cfg: ScenarioConfig, chain: SerialChain) -> tuple[np.ndarray, np.ndarray]:
    """``(kp [N*m/rad], kd [N*m*s/rad])``, each (n,): ``robot.kp``/``robot.kd``, or (none) the
    robot's default gains (each on its own)."""
    r = cfg.robot
    if r.kp is not None and r.kd is not None:
        return np.asarray(r.kp, dtype=float), np.asarray(r.kd, dtype=float)
    kp, kd = chain.default_gains()
    return (kp.copy() if r.kp is None else np.asarray(r.kp, dtype=float),
            kd.copy() if r.kd is None else np.asarray(r.kd, dtype=float))


def start_rotation(cfg: ScenarioConfig) -> np.ndarray:
    """The configured start orientation of the tool (3, 3)."""
    return np.asarray(cfg.robot.start_rotation, dtype=float).reshape(3, 3)


def start_configuration(cfg: ScenarioConfig, chain: SerialChain) -> np.ndarray:
    """``robot.q0`` if given, else the IK solution for the start pose seeded at
    ``robot.ik_seed`` (none: the robot's ready configuration)."""
    if cfg.robot.q0 is not None:
        return chain.check_q(cfg.robot.q0, "robot.q0")
    seed = (chain.ready_configuration() if cfg.robot.ik_seed is None
            else chain.check_q(cfg.robot.ik_seed, "robot.ik_seed"))
    try:
        return inverse_kinematics(chain, np.asarray(cfg.robot.start_position, dtype=float),
                                  start_rotation(cfg), seed)
    except IKError as e:
        raise ValueError(f"robot.start_position, robot.start_rotation: expected a start pose the "
                         f"robot reaches inside its joint limits, got {cfg.robot.start_position!r}"
                         f" m: {e}") from None


def surface_normal(cfg: ScenarioConfig) -> np.ndarray:
    """The environment's outward unit normal (:meth:`EnvironmentConfig.plane`)."""
    return cfg.environment.plane().normal.copy()


def task_frame(cfg: ScenarioConfig) -> np.ndarray:
    """``R_world_task`` (3, 3) of the contact: the task frame of :func:`model_plane` (z along
    :func:`surface_normal`, x and y in the plane; :func:`mpic.so3.frame_from_normal`)."""
    return model_plane(cfg).R_world_obj


def model_surface_point(cfg: ScenarioConfig) -> np.ndarray:
    """Where the controller believes the surface is, for the tool point: ``environment.point``
    moved along the outward normal by ``model.surface_offset_m`` and by the tip's clearance
    (:func:`mpic.interaction.plane.tip_clearance`: a spherical tip tilted against the surface
    touches it while its tool point is still that far out; taken with the tool axis of
    ``robot.start_rotation``, which the force and chalk tasks hold; 0 when the tool points
    straight into the surface, as in the paper's five scenarios) [m]."""
    n = surface_normal(cfg)
    clearance = tip_clearance(build_tool(cfg).tip_radius, start_rotation(cfg)[:, 2], n)
    return (np.asarray(cfg.environment.point, dtype=float)
            + (cfg.model.surface_offset_m + clearance) * n)


def model_plane(cfg: ScenarioConfig) -> Plane:
    """The contact plane the MPC assumes: at :func:`model_surface_point`, the environment's
    normal, ``model.stiffness`` along it, the indicator's ``model.margin`` and ``model.band``."""
    mo = cfg.model
    return replace(cfg.environment.plane(), point=model_surface_point(cfg),
                   stiffness=mo.stiffness, margin=mo.margin, band=mo.band)


def contact_axis(cfg: ScenarioConfig) -> int:
    """The world axis (0-2) closest to the surface normal: where the force is controlled."""
    return int(np.argmax(np.abs(surface_normal(cfg))))


def build_environment(cfg: ScenarioConfig):
    """The simulator's environment object (None for free space)."""
    e = cfg.environment
    if e.kind == "none":
        return None
    if e.kind == "foam":
        return FoamBlock(surface_point=e.point, normal=surface_normal(cfg), half_size=e.size,
                         stiffness=e.stiffness, damping=e.damping, friction=e.friction,
                         solreffriction=tuple(e.solreffriction))
    return RigidSurface(point=e.point, normal=surface_normal(cfg), friction=e.friction,
                        half_size=e.size,
                        solref=tuple(e.solref), solreffriction=tuple(e.solreffriction),
                        name=e.kind)


def build_plant(cfg: ScenarioConfig, chain: SerialChain, q0: np.ndarray) -> Plant:
    """The simulated robot (built from ``chain``: its inertia and limits) with the configured
    gains, environment and sensing."""
    s = cfg.sensor
    obs = ObserverConfig(gain=s.observer_gain, force_noise_std=s.force_noise_std,
                         torque_noise_std=s.torque_noise_std, force_bias=s.force_bias)
    kp, kd = joint_gains(cfg, chain)
    return Plant(PlantConfig(chain=chain, kp=kp, kd=kd, physics_dt=cfg.physics_dt,
                             control_dt=cfg.mpc.dt, environment=build_environment(cfg),
                             observer=obs, ft_sensor=s.use_ft_sensor, seed=cfg.seed, q0=q0))


def _quintic(r: np.ndarray) -> np.ndarray:
    """The quintic ramp from 0 (r <= 0) to 1 (r >= 1) with zero slope and curvature at both
    ends. Its plateaus are returned as they are (exactly 0 and 1, the polynomial's values
    there) without evaluating it: a reference past its ramp costs no power per grid point."""
    if r.min() >= 1.0:  # (NaN compares False: evaluated, and NaN comes out)
        return np.ones_like(r)
    if r.max() <= 0.0:
        return np.zeros_like(r)
    r = np.clip(r, 0.0, 1.0)
    return r**3 * (10.0 - 15.0 * r + 6.0 * r**2)


@dataclass(frozen=True)
class Task:
    """A scenario's references as the controller gets them, and the logging helpers."""

    references: References
    force_ref: Callable[[np.ndarray], np.ndarray]  # (m,) -> (m, 6) [N]
    position_ref: Callable[[np.ndarray], np.ndarray]  # (m,) -> (m, 3) [m]


def build_task(cfg: ScenarioConfig, p0: np.ndarray, R0: np.ndarray) -> Task:
    """References for the scenario kind, starting at the tool pose (p0 [m], R0)."""
    ref = cfg.reference
    n = surface_normal(cfg)
    c = model_surface_point(cfg)
    if ref.kind == "lissajous":
        a = contact_axis(cfg)
        inplane = [i for i in range(3) if i != a]
        x_land = c - ref.approach_depth * n
        dx_land = x_land[a] - p0[a]

        # the path's constants as ReferenceConfig.path_at forms them
        center, amplitude = (np.asarray(v, dtype=float) for v in (ref.lissajous_center,
                                                                   ref.lissajous_amplitude))
        omega = 2.0 * np.pi * np.asarray(ref.lissajous_freq, dtype=float)
        p0_a = float(p0[a])

        def position(t):
            # along the normal: a quintic from the start to the board, landing at zero speed at
            # approach_time, then held; in the plane: the Lissajous path (one compiled call)
            t = np.ascontiguousarray(t, dtype=float)
            out = np.empty((t.shape[0], 3))
            lissajous_position_kernel(out, t, _quintic(t / ref.approach_time), a, inplane[0],
                                      inplane[1], p0_a, dx_land, center, amplitude, omega)
            return out

        F_vec = np.concatenate([-ref.board_force * n, np.zeros(3)])  # into the board, along -n

        def force(t):
            F = np.ones(t.shape[0])
            if ref.force_ramp_s > 0:
                F = _quintic((t - ref.approach_time) / ref.force_ramp_s)
            out = np.empty((F.shape[0], 6))
            scaled_rows_kernel(out, F, F_vec)  # np.outer(F, F_vec)
            return out

        def position_kernel(s):
            return lissajous_reference_kernel, (s, float(ref.approach_time), a, inplane[0],
                                                inplane[1], p0_a, float(dx_land), center,
                                                amplitude, omega)

        def force_kernel(s):
            return ramped_rows_reference_kernel, (s, float(ref.approach_time),
                                                  float(ref.force_ramp_s), F_vec)
    else:
        # land on the surface point below the start, approach_depth beyond it, at approach_time
        p_land = p0 - ((p0 - c) @ n) * n - ref.approach_depth * n

        dp_land = p_land - p0
        n6 = np.concatenate([n, np.zeros(3)])

        def position(t):
            s = _quintic(t / ref.approach_time)[:, None]
            return p0 + s * dp_land

        def force(t):
            F = ref.force_at(t)
            if ref.kind == "force" and ref.force_ramp_s > 0:
                F = F * _quintic((t - ref.approach_time) / ref.force_ramp_s)
            out = np.empty((F.shape[0], 6))
            scaled_rows_kernel(out, np.ascontiguousarray(F, dtype=float), n6)  # outer(F, n6)
            return out

        def position_kernel(s):
            return landing_reference_kernel, (s, float(ref.approach_time), p0.astype(float),
                                              dp_land.astype(float))

        def force_kernel(s):
            sine = ref.kind == "force_sine"
            ramp = float(ref.force_ramp_s) if ref.kind == "force" else 0.0
            if sine:
                a, w, phi, c = (float(v) for v in (ref.sine_amplitude, ref.sine_omega,
                                                    ref.sine_phase, ref.sine_offset))
            else:
                a, w, phi = 0.0, 0.0, 0.0
                c = float(ref.force if ref.kind == "force" else ref.board_force)
            return axis_force_reference_kernel, (s, sine, a, w, phi, c,
                                                 float(ref.approach_time), ramp, n6)

    # the controller's per-step path: the same references in one compiled call each off the
    # quintic ramps (mpic.scenarios.reference_kernels; on a ramp the closure computes them)
    s = np.empty(max(cfg.mpc.n_hor, 2))  # the kernels' scratch (the grid has n_hor points)
    refs = References(F=Kernel(force, 6, *force_kernel(s), name="force"),
                      pose=PoseReference(Kernel(position, 3, *position_kernel(s),
                                                name="position"), R0))
    return Task(refs, force, position)


def model_lag(cfg: ScenarioConfig, plant: Plant, q0: np.ndarray) -> float:
    """``model.lag_s``, or (None) the robot's inertial lag along the contact normal at ``q0``
    from the plant's M(q0) (:func:`~mpic.control.controller.velocity_lag`) [s]."""
    if cfg.model.lag_s is not None:
        return float(cfg.model.lag_s)
    direction = surface_normal(cfg) if cfg.environment.kind != "none" else (0.0, 0.0, 1.0)
    return velocity_lag(plant.tool_jacobian(q0), plant.mass_matrix(q0),
                        plant.config.kd, direction)


def build_constraints(cfg: ScenarioConfig) -> Constraints:
    """The MPC's constraints (21)-(22) and input box from ``cfg.mpc``."""
    m = cfg.mpc
    return Constraints(F_min=m.F_min, F_max=m.F_max, p_min=m.p_min, p_max=m.p_max,
                       joint_limits=m.joint_limits, u_scale=m.u_scale)


def build_solver_options(cfg: ScenarioConfig, chain: SerialChain,
                         cons: Constraints) -> SolverOptions:
    """Table I solver settings from ``mpc.*``, with the input box of ``cons``."""
    m = cfg.mpc
    bounds = cons.resolve(chain)
    return SolverOptions(horizon=m.horizon, dt=m.dt, n_hor=m.n_hor,
                         max_grad_iter=m.max_grad_iter, max_mult_iter=m.max_mult_iter,
                         u_min=tuple(-bounds["u_max"]), u_max=tuple(bounds["u_max"]),
                         line_search_type=LineSearchType[m.line_search_type.upper()],
                         line_search_init=m.line_search_init,
                         line_search_max=m.line_search_max, penalty_min=m.penalty_min,
                         step_method=StepMethod[m.step_method.upper()])


def solver_key(cfg: ScenarioConfig) -> str:
    """The key of the compiled MPC step that ``cfg``'s controller runs
    (:func:`mpic.solver._build.build_key`): runs with equal keys share one compiled solver.
    Cheap -- nothing is compiled or simulated. The key depends on the OCP's code, the
    integrator, the dimensions other than the state's (a run-time value of the step) and the
    cost terms' kernels -- the diagonal ones of world-frame weights or the full ones of
    task-frame weights (``mpc.weight_frame``) --, not on the weights' values, bounds, the
    horizon grid or the robot model's order: every paper scenario and the benchmark share one
    compiled solver, force-tilted has its own."""
    validate(cfg)
    chain = build_chain(cfg)
    cons = build_constraints(cfg)
    options = build_solver_options(cfg, chain, cons)
    lagged = cfg.model.lag_s is None or cfg.model.lag_s > 0  # None: from M(q0), always > 0
    kp, kd = joint_gains(cfg, chain)
    frame = task_frame(cfg) if cfg.mpc.weight_frame == "task" else None
    ocp = InteractionOCP(chain, kp, kd, Weights(chain.n, frame=frame), cons, References(),
                         horizon=options.horizon, n_hor=options.n_hor,
                         lag_s=options.horizon if lagged else 0.0)
    return build_key(ocp.problem, options.integrator)


def _contact_spring(cfg: ScenarioConfig) -> bool:
    """The prediction has a contact spring driven by the predicted motion (grid-step limit)."""
    mo = cfg.model
    return (mo.contact != ContactKind.NONE and cfg.environment.kind != "none"
            and mo.force_rate == ForceRate.ACTUAL and mo.stiffness > 0)


def _start_names(cfg: ScenarioConfig) -> str:
    return "robot.q0" if cfg.robot.q0 is not None else "robot.start_position"


def _check_physics(cfg: ScenarioConfig, chain: SerialChain, q0: np.ndarray, plant: Plant
                   ) -> float:
    """The checks of :func:`check` that need the robot; returns the robot model's lag [s]."""
    start = _start_names(cfg)
    # the prediction's joint limits hold at the start (else the OCP is infeasible from step 0)
    bounds = build_constraints(cfg).resolve(chain)
    bad = np.flatnonzero((q0 < bounds["q_min"]) | (q0 > bounds["q_max"]))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{start}: expected a start configuration inside the prediction's joint limits "
            f"(the chain's shrunk by q_margin = {Constraints().q_margin:g} rad; mpc.joint_limits"
            f" = false drops them), got q0[{i}] = {q0[i]:.6g} rad outside "
            f"[{bounds['q_min'][i]:.6g}, {bounds['q_max'][i]:.6g}] rad")
    # the grid step against the prediction model's time constants
    lag = model_lag(cfg, plant, q0)
    try:
        check_grid_step(plant.config.kp, plant.config.kd, lag,
                        Integrator.HEUN, _contact_spring(cfg), cfg.mpc.horizon, cfg.mpc.n_hor,
                        ("mpc.horizon", "mpc.n_hor", "robot.kp", "robot.kd", "model.lag_s"))
    except ValueError as e:
        if cfg.model.lag_s is None and lag > 0:
            raise ValueError(f"{e} (model.lag_s = none: {lag:.4g} s from the robot's inertia "
                             f"at the start configuration)") from None
        raise
    # the start pose inside the workspace box (the orientation starts at its reference: 0)
    pose = forward_kinematics(chain, q0)
    p0 = np.concatenate([pose.position, np.zeros(3)])
    p_min, p_max = bounds["p_min"], bounds["p_max"]
    bad = np.flatnonzero((p0 < p_min) | (p0 > p_max))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"mpc.p_min, mpc.p_max: expected the start pose inside the workspace box (the "
            f"orientation components start at 0), got p[{i}] = {p0[i]:.6g} outside "
            f"[{p_min[i]:.6g}, {p_max[i]:.6g}] ({start})")
    _check_surface(cfg, pose.position)
    _check_force(cfg, chain, q0, plant)
    return lag


def _check_surface(cfg: ScenarioConfig, p_start: np.ndarray) -> None:
    """The tool starts outside the surface, over it; the chalk path lies on the board."""
    env = build_environment(cfg)
    c, n = np.asarray(cfg.environment.point, dtype=float), surface_normal(cfg)
    height = float((p_start - c) @ n)
    if height < -1e-6:
        raise ValueError(
            f"{_start_names(cfg)}: expected the tool to start on the outer side of the surface "
            f"(environment.point, environment.normal), got {-height * 1e3:.4g} mm inside it")
    R, half = env.R_world_obj, env.half_size
    points = [("the tool's start position", p_start - height * n)]
    ref = cfg.reference
    if ref.kind == "lissajous" and axis_of(n) is None:
        raise ValueError(
            f"environment.normal: a 'lissajous' reference lays its path out in the two world "
            f"axes other than the board's normal (build_task), so it expects a normal along a "
            f"world axis, got {cfg.environment.normal!r}")
    if ref.kind == "lissajous":
        a = contact_axis(cfg)
        inplane = [i for i in range(3) if i != a]
        for s0 in (-1.0, 1.0):
            for s1 in (-1.0, 1.0):
                p = c - ref.approach_depth * n
                p[inplane] = (np.asarray(ref.lissajous_center)
                              + np.array([s0, s1]) * np.abs(ref.lissajous_amplitude))
                points.append(("the Lissajous path (reference.lissajous_center, "
                               "reference.lissajous_amplitude)", p))
    for what, p in points:
        d = np.array([(p - c) @ R[:, 0], (p - c) @ R[:, 1]])
        if np.any(np.abs(d) > half + 1e-9):
            raise ValueError(
                f"environment.point, environment.size: expected {what} over the surface "
                f"(within its half extents {half.tolist()} m of environment.point along the "
                f"surface), got an offset of {np.round(d, 6).tolist()} m")


def _check_force(cfg: ScenarioConfig, chain: SerialChain, q0: np.ndarray, plant: Plant) -> None:
    """The reference's force is one the robot can exert (joint torque limits at the start,
    gravity included) and, on foam, one the foam's travel can take."""
    n = surface_normal(cfg)
    j = plant.tool_jacobian(q0)[:3].T @ n  # joint torque per newton along the normal
    g = plant.gravity_torque(q0)
    lo = -np.inf  # the most negative force along the normal (pressing hardest) [N]
    for ji, gi, ti in zip(j, g, chain.tau_max, strict=True):
        if abs(ji) > 1e-12:  # -tau_max <= g + j f <= tau_max
            lo = max(lo, min((-ti - gi) / ji, (ti - gi) / ji))
    limits = [f"the joint torque limits {chain.tau_max.tolist()} N*m allow {-lo:.4g} N at the "
              f"start configuration, gravity included"]
    env = build_environment(cfg)
    if isinstance(env, FoamBlock):
        lo = max(lo, -env.stiffness * env.travel)
        limits.append(f"the foam's travel {env.travel:g} m at environment.stiffness = "
                      f"{env.stiffness:g} N/m allows {env.stiffness * env.travel:.4g} N")
    f_lo = -cfg.reference.pressing_max()  # along the outward normal
    if f_lo >= lo:
        return
    ref, why = cfg.reference, "; ".join(limits)
    if ref.kind == "force":
        msg = (f"reference.force: expected a force in [{lo:.4g}, 0] N along the outward surface "
               f"normal ({why}), got {ref.force!r} N")
    elif ref.kind == "force_sine":
        msg = (f"reference.sine_amplitude, reference.sine_offset: expected the force "
               f"sine_offset - |sine_amplitude| >= {lo:.4g} N along the outward surface normal "
               f"({why}), got {ref.sine_offset!r} - {abs(ref.sine_amplitude)!r} = {f_lo!r} N")
    else:
        msg = (f"reference.board_force: expected a force into the board in [0, {-lo:.4g}] N "
               f"({why}), got {ref.board_force!r} N")
    raise ValueError(msg)


def check(cfg: ScenarioConfig) -> None:
    """Validate ``cfg`` for a run: :func:`~mpic.scenarios.config.validate` plus what needs the
    robot -- the start configuration (reachable, inside the prediction's joint limits and
    workspace box, outside and over the surface), the grid step against the prediction
    model's time constants (:func:`mpic.ocp.problem.grid_step_limit`, with the lag computed
    from the robot's inertia when ``model.lag_s`` is none), and the reference's force against
    the joint torque limits and the foam's travel. :func:`build` runs the same checks; the CLI
    calls this first, so that these errors are one line too.

    Raises
    ------
    ValueError
        Naming the dotted key(s), the expectation and the value found.
    """
    validate(cfg)
    chain = build_chain(cfg)
    q0 = start_configuration(cfg, chain)
    _check_physics(cfg, chain, q0, build_plant(cfg, chain, q0))


def build_controller(cfg: ScenarioConfig, chain: SerialChain, task: Task,
                     lag_s: float = 0.0, **controller_kw) -> Controller:
    """The controller ``controller.kind`` names (:class:`~mpic.control.protocol.Controller`):
    the MPC (:func:`build_mpc`, ``controller_kw`` passed on to it) or a baseline
    (:func:`build_baseline`, which takes none); ``lag_s`` [s] is the MPC robot model's inertial
    lag (0: first order (7))."""
    if cfg.controller.kind == "mpc":
        return build_mpc(cfg, chain, task, lag_s, **controller_kw)
    return build_baseline(cfg, chain, task)


def build_baseline(cfg: ScenarioConfig, chain: SerialChain, task: Task):
    """The baseline ``controller.kind`` with the ``controller.*`` gains, for the same task
    (pose and force references, contact normal, period) the MPC gets."""
    c = cfg.controller
    kp, kd = joint_gains(cfg, chain)
    common = dict(dt=cfg.mpc.dt, contact_force_N=cfg.safety.contact_force_N, pd_lag=kd / kp,
                  F_min=cfg.mpc.F_min, F_max=cfg.mpc.F_max)
    gains = {
        "pi": dict(k_p=c.pi_k_p, k_i=c.pi_k_i, integral_limit_N=c.pi_integral_limit_N),
        "admittance": dict(mass=c.adm_mass, damping=c.adm_damping),
        "impedance": dict(k_t=c.imp_k_t, k_n=c.imp_k_n, d_t=c.imp_d_t, d_n=c.imp_d_n,
                          k_r=c.imp_k_r, d_r=c.imp_d_r, k_ns=c.imp_k_ns, d_ns=c.imp_d_ns),
    }[c.kind]
    return BASELINES[c.kind](chain, task.references, surface_normal(cfg), **gains, **common)


def build_mpc(cfg: ScenarioConfig, chain: SerialChain, task: Task,
              lag_s: float = 0.0, **controller_kw) -> InteractionMPC:
    """The InteractionMPC with the scenario's weights, constraints, contact model and Table I
    solver settings; ``lag_s`` [s] is the robot model's inertial lag (0: first order (7));
    ``controller_kw`` go to :class:`InteractionMPC` as they are (e.g. a fault harness's
    clock)."""
    m, mo = cfg.mpc, cfg.model
    per_joint = {k: v for k, v in (("q", m.w_q), ("u", m.w_u), ("du", m.w_du),
                                   ("q_T", m.w_q_T)) if v is not None}  # none: Weights' defaults
    weights = Weights(chain.n, p=m.w_p, F=m.w_F, p_T=m.w_p_T, F_T=m.w_F_T, p_free=m.w_p_free,
                      frame=task_frame(cfg) if m.weight_frame == "task" else None,
                      du_free=(m.du_free_scale * chain.rate_limits()[1] if m.du_free_scale > 0
                               else 0.0), **per_joint)
    cons = build_constraints(cfg)
    options = build_solver_options(cfg, chain, cons)
    if mo.contact == ContactKind.NONE or cfg.environment.kind == "none":
        contact = ContactModel(kind=ContactKind.NONE)
    else:
        eps, hyst = threshold_levels(mo.epsilon)
        contact = ContactModel(kind=mo.contact, plane=model_plane(cfg), epsilon=eps,
                               hysteresis=hyst, force_rate=mo.force_rate)
    kp, kd = joint_gains(cfg, chain)
    return InteractionMPC(chain, kp, kd, weights, cons, task.references, contact, options,
                          lag_s=lag_s, safety=build_safety(cfg),
                          estimator=build_estimator(cfg, contact), force_lag_s=force_lag(cfg),
                          **controller_kw)


def sensing_lag(cfg: ScenarioConfig) -> float:
    """The lag [s] of the measured wrench behind the true one, the sensing's own: the momentum
    observer's ``1 / sensor.observer_gain``, 0 for the F/T sensor."""
    return observer_lag(None if cfg.sensor.use_ft_sensor else cfg.sensor.observer_gain)


def force_lag(cfg: ScenarioConfig) -> float:
    """The lag [s] the MPC leads the measured wrench by: ``model.force_lag_s``, or (None) the
    sensing's (:func:`sensing_lag`)."""
    if cfg.model.force_lag_s is not None:
        return float(cfg.model.force_lag_s)
    return sensing_lag(cfg)


def build_estimator(cfg: ScenarioConfig, contact: ContactModel) -> EnvironmentEstimator | None:
    """The online environment estimator when ``model.estimate`` (None otherwise): the model's
    stiffness and plane as the prior, the force sensing's own lag (:func:`sensing_lag`;
    ``model.force_lag_s`` sets only the MPC's lead), contact data from
    ``model.estimate_contact_N``."""
    mo = cfg.model
    if not mo.estimate or contact.kind is not ContactKind.GEOMETRIC:
        return None
    lag = sensing_lag(cfg)
    est_cfg = EstimatorConfig(k_min=mo.estimate_k_min, k_max=mo.estimate_k_max,
                              window_m=mo.estimate_window_m, forgetting=mo.estimate_forgetting,
                              contact_force_N=mo.estimate_contact_N, force_lag_s=lag)
    return EnvironmentEstimator(contact.normal, contact.point, mo.stiffness, est_cfg)


def build_safety(cfg: ScenarioConfig) -> SafetyConfig:
    """The controller's safety settings: ``safety.*``, the force limit from the reference's
    largest pressing force over the run when ``safety.force_limit_N`` is none."""
    s = cfg.safety
    limit = s.force_limit_N
    if limit is None:
        limit = default_force_limit(max(cfg.reference.pressing_max(), 0.0))
    return SafetyConfig(force_limit_N=limit, contact_force_N=s.contact_force_N,
                        contact_travel_m=s.contact_travel_m,
                        surface_uncertainty_m=s.surface_uncertainty_m,
                        guard_speed_m_s=s.guard_speed_m_s,
                        search_speed_m_s=s.search_speed_m_s,
                        deadline=DeadlinePolicy(s.deadline),
                        plausibility=PlausibilityLimits(
                            wrench_range_N=s.wrench_range_N,
                            wrench_rate_N_per_s=s.wrench_rate_N_per_s,
                            contact_force_N=s.contact_force_N))


@dataclass(frozen=True)
class Setup:
    """Everything a closed-loop run of ``cfg`` is made of, reset and ready for step 0."""

    cfg: ScenarioConfig
    chain: SerialChain
    q0: np.ndarray
    plant: Plant
    meas: object  # mpic.sim.plant.Measurement at t = 0
    task: Task
    mpc: Controller  # the controller controller.kind names (the MPC by default)
    stream: CommandStream


def period_mean(ref: Callable[[np.ndarray], np.ndarray], t: np.ndarray, substeps: int,
                physics_dt: float) -> np.ndarray:
    """``ref`` (times (m,) [s] -> (m, 6)) averaged, for each row time ``t[k]``, over the
    ``substeps`` physics instants of the control period that ends there, ``t[k] - j
    physics_dt``, j < substeps, as ``Measurement.F_ext_true`` averages the true wrench
    (instants before ``t[0]`` taken at ``t[0]``). Returns (K, 6)."""
    t = np.asarray(t, dtype=float)
    times = np.maximum(t[:, None] - physics_dt * np.arange(substeps)[None, :], t[0])
    return np.asarray(ref(times.ravel()), dtype=float).reshape(t.shape[0], substeps, -1).mean(1)


def build_stream(cfg: ScenarioConfig, chain: SerialChain) -> CommandStream:
    """The 1 kHz command stream between the MPC and the plant: the chain's rate limits, one
    sample per physics step, targets one MPC period apart."""
    return CommandStream(chain, servo_dt=cfg.physics_dt, period=cfg.mpc.dt)


def build(cfg: ScenarioConfig, **controller_kw) -> Setup:
    """Validate ``cfg`` (:func:`check`) and build its chain, start configuration, plant (reset
    at q0), task, controller (``controller.kind``; reset at q0; ``controller_kw`` passed on to
    :func:`build_controller`) and command stream (at rest at q0)."""
    validate(cfg)
    chain = build_chain(cfg)
    q0 = start_configuration(cfg, chain)
    plant = build_plant(cfg, chain, q0)
    lag = _check_physics(cfg, chain, q0, plant)
    meas = plant.reset(q0)
    task = build_task(cfg, meas.p_tool.copy(), meas.R_tool.copy())
    mpc = build_controller(cfg, chain, task, lag, **controller_kw)
    mpc.reset(q0, meas.t)
    stream = build_stream(cfg, chain)
    stream.reset(q0)
    return Setup(cfg, chain, q0, plant, meas, task, mpc, stream)


def simulate(cfg: ScenarioConfig, progress: Callable[[float, float], None] | None = None,
             faults=None, on_step: Callable[[int, Plant, object], None] | None = None
             ) -> dict[str, np.ndarray]:
    """Run the closed loop with the controller ``controller.kind`` names and return the log
    (:data:`mpic.scenarios.metrics.LOG_KEYS`; with ``model.estimate`` also ``k_est``,
    ``d0_est``, ``est_confidence``). Any :class:`~mpic.control.protocol.Controller` runs on the
    same plant and measurements: its command's ``(q_d, dq_d)`` through the 1 kHz command stream
    to the PD loop, a torque-level command's ``tau_ff`` (and torque mode) to the plant's torque
    interface.

    ``faults`` (optional, :class:`mpic.scenarios.faults.Injector`) sits between the plant and
    the controller: ``faults.controller_kw()`` goes to the controller (its clock),
    ``faults.attach(setup)`` sees the built setup, ``faults.sense(k, t, q, dq, F)`` returns what
    the controller is given at MPC step k (logged as ``F_est``; ``t``, ``q`` stay the plant's;
    the held command ``q_d`` is the stream's own), and ``faults.act(k, plant)`` may change the
    plant before its step k. ``on_step(k, plant, meas)`` is called after control step k with the
    plant and its new measurement (e.g. :class:`mpic.scenarios.video.VideoRecorder`); it must not
    change them."""
    setup = build(cfg, **(faults.controller_kw() if faults is not None else {}))
    if faults is not None:
        faults.attach(setup)
    chain, plant, meas, task, mpc = setup.chain, setup.plant, setup.meas, setup.task, setup.mpc
    stream = setup.stream
    steps = int(round(cfg.duration / cfg.mpc.dt))
    K, n, N = steps, chain.n, plant.config.substeps
    log = {
        "t": np.empty(K), "q": np.empty((K, n)), "q_d": np.empty((K, n)),
        "F_true": np.empty((K, 6)), "F_est": np.empty((K, 6)), "tool_pos": np.empty((K, 3)),
        "solve_ms": np.empty(K), "step_ms": np.empty(K), "fallback": np.zeros(K, bool),
        "clamped": np.zeros(K, bool), "events": np.zeros(K, np.int64),
        "limited": np.zeros(K, bool),
        "t_1k": (np.arange(K * N) + 1.0) * cfg.physics_dt, "q_d_1k": np.empty((K * N, n)),
        "F_true_1k": np.empty((K * N, 6)),
    }
    use_ft = cfg.sensor.use_ft_sensor
    ocp = getattr(mpc, "ocp", None)  # the MPC's position reference shift (a baseline: none)
    shift = np.zeros((K, 3))
    delay = np.zeros(K)  # the MPC's references' clock behind t [s] (a baseline: none)
    for k in range(K):
        delay[k] = getattr(mpc, "reference_delay_s", 0.0)  # the clock this step's solve uses
        F_meas = meas.F_ft if use_ft else meas.F_ext
        t_s, q_s, dq_s = meas.t, meas.q, meas.dq
        if faults is not None:
            t_s, q_s, dq_s, F_meas = faults.sense(k, t_s, q_s, dq_s, F_meas)
        cmd = mpc.step(t_s, q_s, F_meas, dq=dq_s, q_d=stream.position)
        if joint_command(cmd) is not None:
            stream.set_target(cmd.q_d, cmd.dq_d)
        log["t"][k] = meas.t
        log["q"][k] = meas.q
        log["q_d"][k] = cmd.q_d
        log["F_true"][k] = meas.F_ext_true
        log["F_est"][k] = F_meas
        log["tool_pos"][k] = meas.p_tool
        log["solve_ms"][k] = cmd.solve_time_s * 1e3
        log["step_ms"][k] = cmd.step_time_s * 1e3
        log["fallback"][k] = cmd.fallback is not None
        log["clamped"][k] = cmd.clamped is not None
        # the stream's rate and joint limits are the controller's to report
        position = joint_command(cmd)
        if position is None:  # torque mode: no position command; the stream rests at q
            stream.reset(meas.q)
        log["events"][k] = int(cmd.events | stream.events)
        log["limited"][k] = stream.limited
        if ocp is not None:
            shift[k] = ocp.position_shift_m
        est = getattr(mpc, "estimate", None)
        if est is not None:
            for key, v in (("k_est", est.stiffness), ("d0_est", est.d0),
                           ("est_confidence", est.confidence)):
                log.setdefault(key, np.full(K, np.nan))[k] = v
        if faults is not None:
            faults.act(k, plant)
        meas = plant.step(None if position is None else stream.period(N),
                          tau_ff=torque_of(cmd))
        log["q_d_1k"][k * N:(k + 1) * N] = meas.q_d_1k
        log["F_true_1k"][k * N:(k + 1) * N] = meas.F_ext_true_1k
        if on_step is not None:
            on_step(k, plant, meas)
        if progress is not None:
            progress((k + 1) * cfg.mpc.dt, cfg.duration)
    # what the MPC tracked: the task's references on its clock (a guarded approach slows it)
    log["reference_delay_s"] = delay
    t_ref = log["t"] - delay
    if delay[-1] > 0.0:
        late = [name for name, ref in (("force", task.force_ref), ("position", task.position_ref))
                if not np.array_equal(ref(t_ref[-1:]), ref(log["t"][-1:]))]
        if late:
            logging.getLogger("mpic.scenarios").warning(
                "the MPC's %s reference ends the run %.3f s behind the task's (a guarded "
                "approach made the task wait): the metrics judge what it tracked; the task "
                "is that late", " and ".join(late), delay[-1])
    log["F_ref"] = task.force_ref(t_ref)
    log["F_setpoint"] = task.force_ref(log["t"][-1:])[0]  # the task's own final value
    log["F_ref_period"] = period_mean(task.force_ref, t_ref, N, cfg.physics_dt)
    # ... and the position reference moved with a moved contact plane
    log["pos_ref"] = task.position_ref(t_ref) + shift
    log["F_min"] = np.asarray(cfg.mpc.F_min, dtype=float)
    log["F_max"] = np.asarray(cfg.mpc.F_max, dtype=float)
    log["contact_axis"] = contact_axis(cfg)
    log["contact_normal"] = surface_normal(cfg)
    log["q0"] = setup.q0.copy()
    log["dq_max"], log["ddq_max"], log["dddq_max"] = (x.copy() for x in chain.rate_limits())
    return log


def run(cfg: ScenarioConfig, out_dir=None, progress=None, on_step=None):
    """Simulate ``cfg``, compute its metrics and (if ``out_dir``) write log.npz, config.toml,
    metrics.json and the plots there. Returns ``(log, metrics)``. ``on_step``: see
    :func:`simulate`."""
    log = simulate(cfg, progress, on_step=on_step)
    metrics = compute_metrics(log, cfg)
    if out_dir is not None:
        write_outputs(log, cfg, Path(out_dir), metrics)
    return log, metrics
