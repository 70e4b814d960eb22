"""The paper's five experiments (Section IV) as registered scenario configs, the same tasks on
other arms, and the open registry.

Each entry is a factory returning a fresh :class:`~mpic.scenarios.config.ScenarioConfig`; the
CLI lists and runs them (``mpic list``, ``mpic run NAME``), and every value can be overridden
(``--set key=value``). The geometry is the simulated Panda's: the foam and the table top at
z = 0.2 m in front of the robot, the board (normal -x, facing the robot) at x = 0.55 m around
the paper's z = 0.9 m. The other in-tree arms (``robot.model``) reach the same foam and board
from the same base position; ``force-foam-iiwa14``, ``force-foam-ur5e`` and ``chalk-iiwa14``
are the paper's tasks on them with their own default gains.

Scenarios of your own: :func:`register_scenario` (``mpic list`` and ``mpic run NAME`` then know
them), or a complete TOML file run as ``mpic run --config FILE``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from mpic.scenarios import config as _config
from mpic.scenarios.config import (
    ControllerConfig,
    EnvironmentConfig,
    MetricsConfig,
    ModelConfig,
    MPCConfig,
    ReferenceConfig,
    RobotConfig,
    ScenarioConfig,
)

INF = math.inf
#: Tool pointing down (tool z = -world z): the force scenarios.
TOOL_DOWN = (1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
_c, _s = math.cos(0.75 * math.pi), math.sin(0.75 * math.pi)
#: Tool pointing at the board (tool z = +world x), rolled so the Panda reaches it comfortably.
TOOL_FORWARD = tuple(
    (np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
     @ np.array([[_c, -_s, 0.0], [_s, _c, 0.0], [0.0, 0.0, 1.0]])).reshape(-1).tolist()
)

SURFACE = (0.5, 0.0, 0.2)  # foam / table top centre [m]
BOARD_X = 0.55  # board plane [m]
#: The table's MuJoCo contact (time constant 20 ms, critically damped): 0.06 mm penetration at
#: 10 N, i.e. ~1.6e5 N/m -- still four times stiffer than the Panda's own end-effector
#: compliance from its joint elasticity (~1e4 N*m/rad at a ~0.5 m lever, the paper's Sec. IV-A),
#: which our rigid-joint plant lacks and which a real table contact always sees in series. The
#: simulator's default (4 ms, ~6e5 N/m at this arm) turns a 2 mm/s touch into a 3 N spike.
TABLE_SOLREF = (0.02, 1.0)
#: The board's friction rows (time constant 0.5 s, critically damped). At the default 0.1 s
#: (:data:`mpic.sim.environments.FRICTION_SOLREF`) the chalk tip sliding on the board at
#: 25-115 mm/s chattered: contact in ~70 % of the 1 ms steps, bursts of 11-16 N between 2-5 ms
#: gaps (10 ms mean 5 N), a MuJoCo artefact at a 1 ms step, not the physics of a chalk; at
#: 0.5 s the tip is in contact in ~96 % of the steps, 1 kHz peaks <= 6.3 N, tangential / normal
#: still 0.399-0.400 (mu = 0.4). The board's normal row is the table's, TABLE_SOLREF (the same
#: joint-elasticity argument).
BOARD_FRICTION_SOLREF = (0.5, 1.0)
#: The Panda's IK seed that reaches the paper's board height with the chalk horizontal [rad].
CHALK_SEED = (0.866, -0.646, -0.539, -1.779, -1.076, 2.685, -0.098)

#: Force task weights: hold x, y and the orientation, force along z, approach along the pose
#: reference out of contact (w_p_free acts only while the contact indicator is off).
_FORCE_MPC = MPCConfig(
    w_p=(1e4, 1e4, 0.0, 10.0, 10.0, 10.0),
    w_F=(0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
    w_p_free=(0.0, 0.0, 1e5, 0.0, 0.0, 0.0),
)
#: The MPC's contact model for the force tasks: the geometric plane (17) with a 1 mm indicator
#: ramp centred on the surface, the force driven by the predicted motion, the robot's inertial
#: lag computed from its M(q) at the start (model.lag_s = None).
_FORCE_MODEL = ModelConfig()  # the defaults: they are this tuning (one source: interaction.plane)
#: The chalk's contact model: the geometric plane (17), rigid, its 1 mm indicator ramp from
#: 0.75 mm outside the board to 0.25 mm inside (s = 0.84 on the surface), the force driven by
#: the predicted motion; the paper's first-order robot model (7) (lag_s = 0: with the inertial
#: lag model the 4-iteration solve tracks the path worse, 4.3 vs 3.6 mm rms here).
CHALK_MODEL = ModelConfig(contact="geometric", stiffness=INF, margin=-0.25e-3, band=1e-3,
                          force_rate="actual", lag_s=0.0)


#: The baselines' gains (``controller.*``) for every scenario, from the tuning procedure of
#: :mod:`mpic.scenarios.tuning` (``python benchmarks/tune_baselines.py``: a grid per baseline on
#: force-foam through the 1 kHz command stream, the smallest integrated absolute force error with
#: overshoot <= 5 % at the point and its grid neighbours): PI k_p = 30, k_i = 0 (IAE 0.038 N*s,
#: overshoot 2.3 %, settled 0.37 s; the integral only slowed it: the simulated gravity
#: compensation is exact, so the feed-forward alone has no steady-state error); admittance
#: m = 0.03 kg, d = 35 N*s/m (IAE 0.27 N*s, no overshoot; d <= 20 N*s/m is unstable through the
#: stream); impedance k_n = 250 N/m, d_n = 75 N*s/m (IAE 0.32 N*s, overshoot 2.5 %). Not
#: exercised by the foam case and so not tuned: the PI's integral clamp 20 N, the impedance's
#: tangential k_t = 2000 N/m, d_t = 100 N*s/m, rotational 50 N*m/rad, 5 N*m*s/rad and null-space
#: 10 N*m/rad, 2 N*m*s/rad. ``controller.kind`` stays "mpc".
BASELINE_GAINS = ControllerConfig(
    pi_k_p=30.0, pi_k_i=0.0, pi_integral_limit_N=20.0,
    adm_mass=0.03, adm_damping=35.0,
    imp_k_n=250.0, imp_d_n=75.0, imp_k_t=2000.0, imp_d_t=100.0, imp_k_r=50.0, imp_d_r=5.0,
    imp_k_ns=10.0, imp_d_ns=2.0,
)


def force_foam() -> ScenarioConfig:
    """-2 N in z on foam (k_e = 500 N/m), from free space 2 cm above it (Fig. 4, top)."""
    return ScenarioConfig(
        name="force-foam",
        description="-2 N in z on foam (500 N/m), approaching from free space",
        robot=RobotConfig(tool="pushing_tip", tool_length=0.10,
                          start_position=(SURFACE[0], SURFACE[1], SURFACE[2] + 0.02),
                          start_rotation=TOOL_DOWN),
        environment=EnvironmentConfig(kind="foam", point=SURFACE, normal=(0.0, 0.0, 1.0),
                                      stiffness=500.0, damping=5.0, friction=0.5,
                                      size=(0.1, 0.1)),
        model=_FORCE_MODEL,
        mpc=_FORCE_MPC,
        # land on the surface at 0.45 s with zero speed, then ramp the force in over 0.4 s
        reference=ReferenceConfig(kind="force", force=-2.0, approach_time=0.45,
                                  approach_depth=0.0, force_ramp_s=0.4),
        controller=BASELINE_GAINS,
        duration=2.5,
    )


def force_rigid() -> ScenarioConfig:
    """-2 N in z on the rigid table (Fig. 4, middle): the MPC assumes K_e -> inf."""
    base = force_foam()
    return replace(
        base, name="force-rigid", description="-2 N in z on the rigid table",
        environment=replace(base.environment, kind="table", stiffness=INF, size=(0.3, 0.3),
                            solref=TABLE_SOLREF),
        model=replace(base.model, stiffness=INF),
        reference=replace(base.reference, approach_time=0.42),
    )


def force_rigid_wrong() -> ScenarioConfig:
    """The rigid table while the MPC assumes 500 N/m (Fig. 4, bottom: significant overshoot)."""
    base = force_rigid()
    return replace(base, name="force-rigid-wrong",
                   description="rigid table, MPC assumes 500 N/m",
                   model=replace(base.model, stiffness=500.0))


def force_sine() -> ScenarioConfig:
    """F_z,des(t) = 5 N sin(pi t + 0.1) - 7 N on foam with F_z >= -8 N, in contact from the
    start (Fig. 5)."""
    base = force_foam()
    return replace(
        base, name="force-sine",
        description="sine force 5 N sin(pi t + 0.1) - 7 N on foam, |F_z| <= 8 N",
        # on the surface at the start: the plant cannot start with the foam compressed, so the
        # first ~0.5 s press from 0 to F(0) = -6.5 N; rms_force_error_N counts from 0.5 s
        # (the whole run's is rms_force_error_all_N)
        robot=replace(base.robot, start_position=SURFACE),
        mpc=replace(base.mpc, F_min=(-INF, -INF, -8.0, -INF, -INF, -INF), penalty_min=1e3,
                    w_p_free=(0.0,) * 6),
        reference=ReferenceConfig(kind="force_sine", sine_amplitude=5.0, sine_omega=math.pi,
                                  sine_phase=0.1, sine_offset=-7.0, approach_time=0.01,
                                  approach_depth=0.0),
        metrics=MetricsConfig(force_rms_from_s=0.5),
        duration=4.0,
    )


def chalk() -> ScenarioConfig:
    """Writing with chalk (Section IV-B, Figs. 6-7): 5 N into the board in x, the Lissajous
    y = 0.1 sin(0.15 2 pi t), z = 0.1 sin(0.075 2 pi t) + 0.9 m, orientation constant, joint
    limits, Table I weights, two repetitions (26.7 s), starting off the path, 3 mm off the
    board.

    The touch: like the force tasks, the pose reference lands on the board along its normal at
    zero speed at ``approach_time`` (0.35 s; pulled by ``w_p_free``, out of contact only) and
    the force ramps in over the next ``force_ramp_s`` (0.3 s); the MPC's geometric model
    (:data:`CHALK_MODEL`) sees the board from 0.75 mm out. Measured before (the same MPC with
    the indicator fully on from 1 mm *outside* the board and a 10 mm band, the force asked for
    from t = 0): the prediction believed it was pressing 1-2 mm before it touched, so every MPC
    step moved the tool another ~0.15 mm towards the 5 N it predicted, and it met the board at
    15 mm/s -- a 90-100 N spike at 1 kHz (35 N over 10 ms), 23 N even at the table's softer
    contact. Now it touches at ~5 mm/s during the force ramp: 8 N at 1 kHz."""
    return ScenarioConfig(
        name="chalk",
        description="5 N into a board while drawing a Lissajous figure (Table I)",
        robot=RobotConfig(tool="chalk", tool_length=0.12, ik_seed=CHALK_SEED,
                          start_position=(BOARD_X - 0.003, 0.0, 0.88),
                          start_rotation=TOOL_FORWARD),
        environment=EnvironmentConfig(kind="board", point=(BOARD_X, 0.0, 0.9),
                                      normal=(-1.0, 0.0, 0.0), stiffness=INF, friction=0.4,
                                      size=(0.4, 0.4), solref=TABLE_SOLREF,
                                      solreffriction=BOARD_FRICTION_SOLREF),
        model=CHALK_MODEL,
        mpc=MPCConfig(
            w_p=(0.0, 1e4, 1e4, 10.0, 10.0, 10.0),
            w_F=(0.5, 0.0, 0.0, 0.0, 0.0, 0.0),
            # approach along the board normal, out of contact only
            w_p_free=(1e5, 0.0, 0.0, 0.0, 0.0, 0.0),
            joint_limits=True,
        ),
        reference=ReferenceConfig(kind="lissajous", lissajous_amplitude=(0.1, 0.1),
                                  lissajous_freq=(0.15, 0.075), lissajous_center=(0.0, 0.9),
                                  board_force=5.0, approach_depth=0.0, approach_time=0.35,
                                  force_ramp_s=0.3),
        metrics=MetricsConfig(settle_s=2.0),
        controller=BASELINE_GAINS,
        duration=2.0 / 0.075,
    )


def force_tilted() -> ScenarioConfig:
    """-2 N along the normal on foam (500 N/m) tilted by ``environment.tilt_deg`` (10 deg here;
    5 and 15 via ``--set environment.tilt_deg=...``) about the world x axis, from 2 cm above its
    centre: the force-foam task with its weights in the contact's task frame (free along the
    normal, the tool position held in the plane), the tool pointing down as in force-foam."""
    base = force_foam()
    return replace(
        base, name="force-tilted",
        description="-2 N along the normal on foam (500 N/m) tilted by environment.tilt_deg",
        environment=replace(base.environment, tilt_deg=10.0),
        mpc=replace(base.mpc, weight_frame="task"),
    )


def _on(model: str, base: Callable[[], ScenarioConfig], name: str, **robot) -> ScenarioConfig:
    cfg = base()
    return replace(cfg, name=name, description=f"{cfg.description}; on the {model}",
                   robot=replace(cfg.robot, model=model, **robot))


def force_foam_iiwa14() -> ScenarioConfig:
    """:func:`force_foam` on the KUKA LBR iiwa 14 R820 with its default gains
    (:data:`mpic.robot.chain.IIWA14_KP`), the start pose solved from its ready
    configuration."""
    return _on("iiwa14", force_foam, "force-foam-iiwa14")


def force_foam_ur5e() -> ScenarioConfig:
    """:func:`force_foam` on the Universal Robots UR5e (6 joints) with its default gains."""
    return _on("ur5e", force_foam, "force-foam-ur5e")


#: The iiwa's board plane [m]: 5 cm closer than the Panda's. At the Panda's x = 0.55 m the
#: iiwa reaches the whole figure, but its upper arc (z > 0.95 m) runs close to the stretched
#: arm's singularity (smallest singular value of J 0.048 vs 0.073 at 0.5 m along an IK
#: continuation of the path) and the path error there rose to 17-19 mm: position_rms_mm 5.09
#: measured at 0.55 m, 4.17 mm at 0.5 m (same run otherwise).
IIWA_BOARD_X = 0.50


def chalk_iiwa14() -> ScenarioConfig:
    """:func:`chalk` on the iiwa 14: the same Lissajous, force and weights on a board
    :data:`IIWA_BOARD_X` (5 cm closer, scaled to the iiwa's reach), the start 3 mm off it, the
    IK seeded at the iiwa's ready configuration instead of the Panda's chalk seed."""
    cfg = _on("iiwa14", chalk, "chalk-iiwa14", ik_seed=None)
    x, y, z = cfg.environment.point
    sx, sy, sz = cfg.robot.start_position
    return replace(cfg, environment=replace(cfg.environment, point=(IIWA_BOARD_X, y, z)),
                   robot=replace(cfg.robot, start_position=(sx - x + IIWA_BOARD_X, sy, sz)))


#: name -> factory of every registered scenario (:func:`register_scenario` adds to it).
SCENARIOS: dict[str, Callable[[], ScenarioConfig]] = {
    "force-foam": force_foam,
    "force-rigid": force_rigid,
    "force-rigid-wrong": force_rigid_wrong,
    "force-sine": force_sine,
    "chalk": chalk,
    "force-tilted": force_tilted,
    "force-foam-iiwa14": force_foam_iiwa14,
    "force-foam-ur5e": force_foam_ur5e,
    "chalk-iiwa14": chalk_iiwa14,
}

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def register_scenario(name: str, factory: Callable[[], ScenarioConfig] | None = None, *,
                      replace_existing: bool = False):
    """Register a scenario: ``factory()`` returns a fresh config named ``name``.

    ``mpic list``, ``mpic run NAME``, ``mpic reproduce``, configs whose ``name`` it is
    (:func:`load_config`) and the bridge's tasks then know it. Usable as a decorator::

        @register_scenario("force-foam-soft")
        def soft():
            return replace(force_foam(), name="force-foam-soft", ...)

    The factory is called once here, so a broken one fails at registration, not at the run.

    Raises
    ------
    ValueError
        ``name`` not a plain name (letters, digits, ``-``, ``_``, ``.``), taken (unless
        ``replace_existing``), or the factory's config not a ScenarioConfig named ``name``.
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"name: expected a scenario name of letters, digits, '-', '_' and '.' "
                         f"(no spaces), got {name!r}")
    if factory is None:
        return lambda f: register_scenario(name, f, replace_existing=replace_existing)
    if not callable(factory):
        raise ValueError(f"factory: expected a callable returning a ScenarioConfig, got "
                         f"{type(factory).__name__}")
    if name in SCENARIOS and not replace_existing:
        raise ValueError(f"name: scenario {name!r} is already registered (pass "
                         f"replace_existing=True to replace it)")
    cfg = factory()
    if not isinstance(cfg, ScenarioConfig):
        raise ValueError(f"factory: expected it to return a ScenarioConfig, got "
                         f"{type(cfg).__name__}")
    if cfg.name != name:
        raise ValueError(f"factory: expected a config named {name!r} (its `name` is what "
                         f"outputs and bounds are filed under), got name {cfg.name!r}")
    _config.validate(cfg)
    SCENARIOS[name] = factory
    return factory


def load_config(path, default: str | None = None,
                scenarios: dict[str, Callable[[], ScenarioConfig]] | None = None
                ) -> ScenarioConfig:
    """Read a scenario config from a TOML file that may leave keys out.

    The keys it leaves out come from a registered scenario: the one its ``name`` names; if it
    has no ``name``, the ``default`` scenario (``mpic run NAME --config FILE`` passes NAME). A
    file whose ``name`` is not registered (a scenario of your own) must give every key --
    ``mpic run NAME --show-config`` writes one -- else this is an error naming the first
    missing keys: generic defaults would silently describe another experiment.

    ``scenarios``: the registry to take them from (default :data:`SCENARIOS`).

    Raises
    ------
    ValueError
        One line naming the file (and the line, where there is one).
    """
    known = SCENARIOS if scenarios is None else scenarios

    def base(data: dict) -> ScenarioConfig | None:
        name = data.get("name", default)
        if isinstance(name, str) and name in known:
            return known[name]()
        missing = _config.missing_keys(data)
        if not missing:
            return None
        if name is None:
            raise ValueError(f"the file has no `name` and leaves out {len(missing)} keys "
                             f"({', '.join(missing[:3])}, ...): set `name` to a registered "
                             f"scenario ({', '.join(known)}) whose values fill them")
        raise ValueError(
            f"name {name!r} is not a registered scenario ({', '.join(known)}), so the "
            f"{len(missing)} keys the file leaves out ({', '.join(missing[:3])}, ...) have no "
            "values to come from: name a registered scenario, or give every key (`mpic run "
            "NAME --show-config > FILE` writes them all)")

    return _config.load(path, base)
