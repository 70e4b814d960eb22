"""What the bridge runs: a task is a chain, a start configuration, a controller and a duration.

* ``square``: free-space pose tracking, the tool point along a horizontal square (side 5 cm,
  one lap in 8 s at constant speed, counter-clockwise seen from above) starting at the start
  pose's tool point, orientation held. Needs no fixture: the safe first task on a real robot.
* every registered scenario (``mpic list``): built by the scenario runner's own builders, on the
  FR3 with the scenario's tool and the FR3's gains (the scenario's ``robot.kp/kd`` are the
  simulated Panda's, whose damping the FR3's delayed torque loop does not tolerate, see
  :data:`mpic.robot.panda.FR3_KD`). The environment must then really be where the config says.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mpic.control.controller import ContactModel, InteractionMPC
from mpic.control.safety import DeadlinePolicy, SafetyConfig
from mpic.interaction.modes import ContactKind
from mpic.ocp.problem import Constraints, Weights
from mpic.ocp.references import Function, PoseReference, References
from mpic.robot.chain import SerialChain, Tool, fr3
from mpic.robot.kinematics import forward_kinematics
from mpic.solver.options import SolverOptions

#: Tasks the bridge defines itself (beside the registered scenarios).
TASKS = ("square",)


@dataclass(frozen=True)
class Task:
    """A ready-to-run bridge task.

    Attributes
    ----------
    name : str
    chain : SerialChain
        The arm with the tool (the MPC's model and, for ``--dry-run``, the plant's).
    q0 : (n,) array
        Start configuration [rad].
    mpc : InteractionMPC
    duration : float
        [s]
    position_ref : callable
        ``t (m,) -> (m, 3)`` the tool-point reference [m] (for the tracking error).
    kp, kd : (n,) arrays
        The joint PD gains the MPC assumes and the robot must run [N*m/rad, N*m*s/rad].
    environment : object
        The simulator's environment for ``--dry-run`` (None: free space).
    """

    name: str
    chain: SerialChain
    q0: np.ndarray
    mpc: InteractionMPC
    duration: float
    position_ref: object
    kp: np.ndarray
    kd: np.ndarray
    environment: object = None


def square_path(p0, side: float = 0.05, period: float = 8.0):
    """``t (m,) -> (m, 3)``: a horizontal square with corner ``p0`` [m], edges +x, +y, -x, -y,
    traversed at constant speed (4 side / period), repeated; before t = 0 it stays at p0."""
    p0 = np.asarray(p0, dtype=float)
    corners = p0 + side * np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0.0]])

    def path(t):
        s = np.mod(np.maximum(np.asarray(t, dtype=float), 0.0), period) / (period / 4)
        i = np.minimum(s.astype(int), 3)
        w = (s - i)[:, None]
        return (1 - w) * corners[i] + w * corners[i + 1]

    return path


def square(chain: SerialChain | None = None, q0=None, side: float = 0.05, period: float = 8.0,
           laps: int = 1, kp=None, kd=None, dry_run: bool = False) -> Task:
    """The ``square`` task (module docstring) on ``chain`` (default: the FR3 with its flange)
    from ``q0`` (default: the chain's ready configuration, Franka's ready pose for the FR3),
    gains default ``chain.default_gains()``.
    Deadlines are enforced (a late solve falls back), except for a ``dry_run`` on the
    simulator, which reports them (the simulated physics then does not depend on the load)."""
    chain = fr3(Tool.flange()) if chain is None else chain
    q0 = chain.check_q(chain.ready_configuration() if q0 is None else q0, "q0")
    dkp, dkd = chain.default_gains() if kp is None or kd is None else (None, None)
    kp = np.asarray(dkp if kp is None else kp, dtype=float)
    kd = np.asarray(dkd if kd is None else kd, dtype=float)
    pose = forward_kinematics(chain, q0)
    path = square_path(pose.position, side, period)
    refs = References(pose=PoseReference(Function(path, 3, "square"), pose.rotation))
    weights = Weights(chain.n, p=[1e4, 1e4, 1e4, 10, 10, 10], u=0.1)
    cons = Constraints()
    u_max = cons.resolve(chain)["u_max"]
    options = SolverOptions(horizon=0.3, n_hor=30, max_grad_iter=4, max_mult_iter=1, dt=0.01,
                            u_min=tuple(-u_max), u_max=tuple(u_max))
    deadline = DeadlinePolicy.REPORT if dry_run else DeadlinePolicy.ENFORCE
    mpc = InteractionMPC(chain, kp, kd, weights, cons, refs, ContactModel(kind=ContactKind.NONE),
                         options, safety=SafetyConfig(deadline=deadline))
    return Task("square", chain, q0, mpc, laps * period, path, kp, kd)


def from_scenario(name: str, overrides=(), dry_run: bool = False) -> Task:
    """A registered scenario (``mpic list``) as a bridge task on the FR3 (module docstring);
    on the robot (not ``dry_run``) its deadlines are enforced whatever the config says."""
    from mpic.scenarios import config as _config
    from mpic.scenarios import runner
    from mpic.scenarios.registry import SCENARIOS
    from mpic.sim.plant import Plant, PlantConfig

    cfg = _config.apply_overrides(SCENARIOS[name](), list(overrides))
    if cfg.robot.urdf is not None or cfg.robot.model not in ("panda", "fr3"):
        what = (f"robot.urdf = {cfg.robot.urdf!r}" if cfg.robot.urdf is not None
                else f"robot.model = {cfg.robot.model!r}")
        raise ValueError(f"robot.model: the bridge drives a Franka FR3 (a scenario of the "
                         f"Panda or the FR3 runs on it with the FR3's model), got {what}")
    chain = fr3(runner.build_chain(cfg).tool)
    keys = {o.split("=", 1)[0].strip() for o in overrides}
    kp, kd = chain.default_gains()
    robot = cfg.robot
    if "robot.kp" not in keys:
        robot = replace(robot, kp=tuple(kp))
    if "robot.kd" not in keys:
        robot = replace(robot, kd=tuple(kd))
    cfg = replace(cfg, robot=robot)
    if not dry_run:
        cfg = replace(cfg, safety=replace(cfg.safety, deadline="enforce"))
    _config.validate(cfg)
    q0 = runner.start_configuration(cfg, chain)
    pose = forward_kinematics(chain, q0)
    task = runner.build_task(cfg, pose.position, pose.rotation)
    model = Plant(PlantConfig(chain=chain, kp=np.asarray(robot.kp), kd=np.asarray(robot.kd),
                              q0=q0))  # M(q0) for the model's lag
    mpc = runner.build_controller(cfg, chain, task, runner.model_lag(cfg, model, q0))
    return Task(name, chain, q0, mpc, cfg.duration, task.position_ref, np.asarray(robot.kp),
                np.asarray(robot.kd), runner.build_environment(cfg))


def build(name: str, overrides=(), dry_run: bool = False) -> Task:
    """A bridge task (:data:`TASKS`) or a registered scenario by name."""
    if name == "square":
        if overrides:
            raise ValueError("square: takes no --set overrides")
        return square(dry_run=dry_run)
    from mpic.scenarios.registry import SCENARIOS

    if name in SCENARIOS:
        return from_scenario(name, overrides, dry_run)
    known = list(TASKS) + list(SCENARIOS)
    raise ValueError(f"unknown task {name!r} (known: {', '.join(known)})")


def tracking_error(task: Task, log: dict) -> dict:
    """Tool-point tracking error of a bridge log: rms and max |p(q) - p_ref| [m] over the
    steps that ran (FK of the measured q with the task's chain), against the reference the MPC
    tracked: the task's at ``t - reference_delay_s`` (a guarded approach makes the task wait)
    plus ``pos_ref_shift`` (the shift with a moved contact plane), where the log has them."""
    t = log["t"]
    ok = np.isfinite(t)
    if not ok.any():
        return {"rms_m": float("nan"), "max_m": float("nan"), "steps": 0}
    p = np.array([forward_kinematics(task.chain, q).position for q in log["q"][ok]])
    delay = np.asarray(log.get("reference_delay_s", np.zeros(t.shape)), dtype=float)[ok]
    shift = np.asarray(log.get("pos_ref_shift", np.zeros((t.shape[0], 3))), dtype=float)[ok]
    e = np.linalg.norm(p - (task.position_ref(t[ok] - delay) + shift), axis=1)
    return {"rms_m": float(np.sqrt(np.mean(e**2))), "max_m": float(e.max()),
            "steps": int(ok.sum())}
