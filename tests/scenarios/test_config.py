import dataclasses
import math
import tomllib

import numpy as np
import pytest

from mpic.scenarios import config as C
from mpic.scenarios.config import (
    EnvironmentConfig,
    MPCConfig,
    ReferenceConfig,
    RobotConfig,
    ScenarioConfig,
    apply_overrides,
    from_toml,
    to_toml,
)


def _sine_cfg():
    return ScenarioConfig(
        name="force-sine",
        description='5 N sin(pi t + 0.1) - 7 N on "foam"\nline two \u00e9 \u2713',
        environment=EnvironmentConfig(kind="foam", stiffness=500.0),
        model=C.ModelConfig(stiffness=math.inf),
        mpc=MPCConfig(F_min=(-math.inf, -math.inf, -8.0, -math.inf, -math.inf, -math.inf),
                      F_max=(math.inf, math.inf, 8.0, math.inf, math.inf, math.inf)),
        reference=ReferenceConfig(kind="force_sine"),
        robot=RobotConfig(q0=(0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)),
        duration=4.0,
        seed=3,
    )


def test_default_config_round_trips_exactly():
    cfg = ScenarioConfig()
    text = to_toml(cfg)
    assert from_toml(text) == cfg
    assert tomllib.loads(text)["mpc"]["F_max"] == [math.inf] * 6


def test_round_trip_with_inf_strings_and_q0():
    cfg = _sine_cfg()
    back = from_toml(to_toml(cfg))
    assert back == cfg
    assert back.mpc.F_min[2] == -8.0 and math.isinf(back.mpc.F_min[0])
    assert math.isinf(back.model.stiffness)
    assert back.description == cfg.description
    assert back.robot.q0 == cfg.robot.q0
    # q0 = None is written as a comment and read back as None
    assert "# q0 = none" in to_toml(ScenarioConfig())
    assert from_toml(to_toml(ScenarioConfig())).robot.q0 is None


def test_round_trip_of_awkward_floats_in_every_float_field():
    rng = np.random.default_rng(0)
    cfg = ScenarioConfig(physics_dt=1e-4, mpc=MPCConfig(dt=0.01, horizon=1 / 3))
    for sec, cls in C.SECTIONS.items():
        changes = {}
        for f in dataclasses.fields(cls):
            spec = f.metadata["spec"]
            if spec.kind == "float" and f.name not in ("dt",):
                hi = spec.hi if spec.hi is not None else 10.0
                lo = spec.lo if spec.lo is not None else -10.0
                changes[f.name] = float(lo + (hi - lo) * rng.uniform(0.01, 0.99))
        # keep the cross-field checks satisfied: a force presses (<= 0), init <= max step
        if sec == "reference":
            changes["force"] = -abs(changes["force"])
        if sec == "mpc":
            changes["line_search_init"] = min(changes["line_search_init"],
                                              changes["line_search_max"])
        if sec == "model":
            lo, hi = sorted((changes["estimate_k_min"], changes["estimate_k_max"]))
            changes["estimate_k_min"], changes["estimate_k_max"] = lo, hi
        cfg = dataclasses.replace(cfg, **{sec: dataclasses.replace(getattr(cfg, sec),
                                                                   **changes)})
    cfg = dataclasses.replace(cfg, duration=12.345678901234567)
    assert from_toml(to_toml(cfg)) == cfg


def test_values_are_normalised_to_floats_and_tuples():
    r = RobotConfig(kp=[1, 2, 3, 4, 5, 6, 7], tool_length=1)
    assert r.kp == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)
    assert all(type(x) is float for x in r.kp) and type(r.tool_length) is float
    assert hash(ScenarioConfig()) == hash(ScenarioConfig())
    with pytest.raises(dataclasses.FrozenInstanceError):
        ScenarioConfig().duration = 3.0


def test_required_keys_exist_and_override():
    for k in ("environment.stiffness", "environment.friction", "model.stiffness",
              "reference.force", "sensor.force_noise_std", "duration", "seed",
              "metrics.settle_s"):
        assert k in C.config_keys()
    cfg = apply_overrides(ScenarioConfig(), [
        "environment.stiffness=1e3",
        "environment.friction=0.25",
        "model.stiffness=inf",
        "reference.force=-3",
        "sensor.force_noise_std = 0.05",
        "duration=4",
        "seed=7",
        "robot.tool=chalk",
        'environment.kind="board"',
        "environment.normal=[-1, 0, 0]",
        "mpc.joint_limits=false",
        "robot.q0=[0, -0.7, 0, -2.3, 0, 1.5, 0.7]",
    ])
    assert cfg.environment.stiffness == 1000.0
    assert cfg.environment.friction == 0.25
    assert math.isinf(cfg.model.stiffness)
    assert cfg.reference.force == -3.0
    assert cfg.sensor.force_noise_std == 0.05
    assert cfg.duration == 4.0 and isinstance(cfg.duration, float)
    assert cfg.seed == 7 and isinstance(cfg.seed, int)
    assert cfg.robot.tool == "chalk" and cfg.environment.kind == "board"
    assert cfg.environment.normal == (-1.0, 0.0, 0.0)
    assert cfg.mpc.joint_limits is False
    assert apply_overrides(cfg, ["robot.q0=none"]).robot.q0 is None
    # later overrides win; the input is not modified
    assert apply_overrides(cfg, ["seed=1", "seed=2"]).seed == 2
    assert ScenarioConfig().seed == 0


@pytest.mark.parametrize(
    "item, words",
    [
        ("environment.stiffness=-1", ["environment.stiffness", ">= 0", "N/m", "-1"]),
        ("environment.friction=-0.1", ["environment.friction", ">= 0", "-0.1"]),
        ("duration=0", ["duration", "> 0", "s"]),
        ("duration=inf", ["duration", "finite"]),
        ("seed=1.5", ["seed", "integer"]),
        ("seed=-1", ["seed", ">= 0"]),
        ("robot.kp=[]", ["robot.kp", "one per joint", "empty"]),
        ("robot.kp=[1, 2, 3, 4, 5, 6, -7]", ["robot.kp[6]", "> 0"]),
        ("sensor.use_ft_sensor=1", ["sensor.use_ft_sensor", "bool"]),
        ("reference.force=true", ["reference.force", "number"]),
        ('reference.force="big"', ["reference.force", "number"]),
        ("reference.force=nan", ["reference.force"]),
        ("robot.tool=hammer", ["robot.tool", "'pushing_tip'", "'chalk'"]),
        ("environment.kind=sponge", ["environment.kind", "'foam'"]),
        ("robot.kp=[1, 2", ["robot.kp", "cannot parse"]),
        ("environment.stifness=3", ["unknown config key", "environment.stiffness"]),
        ("stiffness=3", ["unknown", "environment.stiffness", "model.stiffness"]),
        ("mpc.n_hor=1", ["mpc.n_hor", ">= 3"]),
        ("mpc.u_scale=1.5", ["mpc.u_scale", "<= 1"]),
        ("mpc.dt=0.0015", ["mpc.dt", "multiple of physics_dt"]),
        ("environment.normal=[0, 0, 0]", ["environment.normal", "non-zero"]),
        ("robot.start_rotation=[1, 0, 0, 0, 1, 0, 0, 0, 2]", ["robot.start_rotation",
                                                             "rotation"]),
        ("environment.stiffness=inf", ["environment.stiffness", "'foam'", "'table'"]),
        ("environment.stiffness=0", ["environment.stiffness", "finite stiffness > 0"]),
        ("mpc.F_min[6]=1", ["mpc.F_min[6]", "out of range", "0..5"]),
        ("mpc.w_p[1]=-1", ["mpc.w_p[1]", "expected a number >= 0", "-1"]),
        ("duration[0]=1", ["duration", "not a list"]),
        ("robot.q0[0]=1", ["robot.q0", "none"]),
        ("duration", ["KEY=VALUE"]),
        ("=3", ["non-empty key"]),
        # the issue's items: every one used to be accepted
        ("model.stiffness=0", ["model.stiffness", "'force' reference", "stiffness > 0 N/m",
                               "inf = rigid", "got 0.0"]),
        ("robot.kd[0]=0", ["robot.kd", "is none", "whole list"]),  # none: the robot's
        ("robot.kd=[0, 80, 80, 80, 10, 10, 10]", ["robot.kd[0]", "> 0", "N*m*s/rad", "got 0"]),
        ("robot.kd=[80, 80, 80, 80, 10, 10, 0]", ["robot.kd[6]", "> 0"]),
        ("mpc.w_F[2]=1e200", ["mpc.w_F[2]", "<= 1e+06", "1/N^2", "1e+200"]),
        ("mpc.w_p_free=[0, 0, 1e7, 0, 0, 0]", ["mpc.w_p_free[2]", "<= 1e+06"]),
        ("mpc.w_u=[inf, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]", ["mpc.w_u[0]", "finite", "inf"]),
        ("mpc.n_hor=2", ["mpc.n_hor", ">= 3", "got 2"]),
        ("mpc.n_hor=100000", ["mpc.n_hor", "<= 10000"]),
        ("mpc.max_grad_iter=1e300", ["mpc.max_grad_iter", "<= 1000"]),
        ("mpc.max_mult_iter=5000", ["mpc.max_mult_iter", "<= 1000"]),
        ("reference.force=2", ["reference.force", "<= 0 N", "cannot pull", "got 2.0"]),
        ("mpc.F_min[2]=inf", ["mpc.F_min[2]", "lower bound < inf", "-inf = no bound"]),
        ("mpc.p_max[0]=-inf", ["mpc.p_max[0]", "upper bound > -inf"]),
        ("mpc.F_max[2]=-1", ["mpc.F_min, F_max", "F_min[2] <= 0 <= F_max[2]", "-1.0"]),
        ("environment.kind=none", ["environment.kind", "'force' reference", "'none'"]),
        ("model.contact=none", ["model.contact", "'geometric' or 'threshold'", "'none'"]),
        ("sensor.observer_gain=1000", ["sensor.observer_gain", "physics_dt < 1", "1000.0"]),
        ("mpc.penalty_min=1e7", ["mpc.penalty_min", "<= 1e+06"]),
        ("mpc.line_search_init=1", ["mpc.line_search_init", "<= line_search_max = 0.75"]),
        ("mpc.line_search_init=1e-12", ["mpc.line_search_init", ">= 1e-10"]),
        ("environment.normal=[1e300, 0, 1]", ["environment.normal", "finite length"]),
        ("environment.size=[20, 0.1]", ["environment.size[0]", "<= 10", "m"]),
        ("robot.tool_length=1e300", ["robot.tool_length", "<= 1", "m"]),
        ("reference.approach_depth=1e300", ["reference.approach_depth", "<= 0.05", "m"]),
        ("duration=1e300", ["duration", "<= 3600", "s"]),
    ],
)
def test_bad_overrides_are_rejected_with_a_clear_message(item, words):
    with pytest.raises(ValueError) as e:
        apply_overrides(ScenarioConfig(), [item])
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_cross_field_validation():
    with pytest.raises(ValueError, match="duration: expected at least one MPC step"):
        ScenarioConfig(duration=0.001)
    with pytest.raises(ValueError, match="mpc.horizon"):
        ScenarioConfig(mpc=MPCConfig(horizon=0.005))
    with pytest.raises(ValueError, match="environment.kind"):
        ScenarioConfig(reference=ReferenceConfig(kind="lissajous"),
                       environment=EnvironmentConfig(kind="none"))
    with pytest.raises(ValueError, match="robot: expected a RobotConfig"):
        ScenarioConfig(robot=EnvironmentConfig())
    with pytest.raises(ValueError, match="name"):
        ScenarioConfig(name="  ")
    with pytest.raises(ValueError, match="cfg: expected a ScenarioConfig"):
        C.validate({"name": "x"})
    assert C.validate(ScenarioConfig()) == ScenarioConfig()
    boxed = apply_overrides(ScenarioConfig(), ["mpc.F_max=[8, 8, 8, 1, 1, 1]"])
    with pytest.raises(ValueError, match=r"mpc.F_min, F_max: expected F_min\[2\] <= F_max\[2\]"):
        apply_overrides(boxed, ["mpc.F_min=[0, 0, 9, 0, 0, 0]"])


def test_from_toml_rejects_unknown_keys_and_bad_values_naming_them():
    text = to_toml(ScenarioConfig())
    with pytest.raises(ValueError, match="unknown config key 'environment.stifness'.*"
                                         "environment.stiffness"):
        from_toml(text.replace("stiffness = 500.0  # foam", "stifness = 500.0  # foam"))
    with pytest.raises(ValueError, match="unknown config key 'durration'.*duration"):
        from_toml("durration = 3.0\n")
    with pytest.raises(ValueError, match="model.stiffness: expected a number >= 0"):
        from_toml("[model]\nstiffness = -5.0\n")
    with pytest.raises(ValueError, match="robot: expected a table"):
        from_toml("robot = 3\n")
    with pytest.raises(ValueError, match="config TOML"):
        from_toml("[robot\n")
    # missing keys take their defaults
    cfg = from_toml('name = "x"\nduration = 5.0\n[environment]\nkind = "table"\n')
    assert cfg.name == "x" and cfg.duration == 5.0 and cfg.environment.kind == "table"
    assert cfg.mpc == MPCConfig()


def test_load_and_save(tmp_path):
    cfg = _sine_cfg()
    path = C.save(cfg, tmp_path / "c.toml")
    assert C.load(path) == cfg
    with pytest.raises(ValueError, match="nope.toml"):
        C.load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("seed = -3\n")
    with pytest.raises(ValueError, match=r"bad.toml:1: seed: expected an integer >= 0"):
        C.load(bad)


def test_file_errors_name_the_file_and_the_line(tmp_path):
    syntax = tmp_path / "syntax.toml"
    syntax.write_text('name = "x"\n[mpc]\nhorizon = = 0.3\n')
    with pytest.raises(ValueError, match=r"syntax.toml:3:\d+: TOML syntax error: "):
        C.load(syntax)
    value = tmp_path / "value.toml"
    value.write_text('name = "x"\n\n[environment]\nkind = "foam"\nstiffness = -1.0  # no\n')
    with pytest.raises(ValueError, match=r"value.toml:5: environment.stiffness: expected"):
        C.load(value)
    key = tmp_path / "key.toml"
    key.write_text('[model]\nstiffness = 1.0\nstifness = 2.0\n')
    with pytest.raises(ValueError, match=r"key.toml:3: unknown config key 'model.stifness'"):
        C.load(key)
    binary = tmp_path / "latin1.toml"
    binary.write_bytes('name = "x"\ndescription = "caf\u00e9"\n'.encode("latin-1"))
    with pytest.raises(ValueError, match=r"latin1.toml:2: not UTF-8 text \(byte 0xe9\)"):
        C.load(binary)
    with pytest.raises(ValueError, match="is a directory|Is a directory"):
        C.load(tmp_path)


def test_missing_keys_come_from_a_base_config():
    base = _sine_cfg()
    cfg = C.from_dict({"duration": 3.0, "mpc": {"n_hor": 20}}, base)
    assert cfg.duration == 3.0 and cfg.mpc.n_hor == 20
    assert cfg.mpc.F_min == base.mpc.F_min and cfg.robot == base.robot
    assert cfg.name == base.name and cfg.reference == base.reference
    assert C.from_dict({}, base) == base
    lag0 = dataclasses.replace(base, model=dataclasses.replace(base.model, lag_s=0.0))
    assert C.from_dict({"model": {"lag_s": None}}, lag0).model.lag_s is None
    assert C.missing_keys(C.to_dict(base)) == []
    assert C.missing_keys({"name": "x"})[:2] == ["description", "duration"]
    assert "robot.q0" not in C.missing_keys({})  # optional keys may be left out


@pytest.mark.parametrize("kind", ["foam", "table", "board", "plane"])
def test_toml_comments_say_which_keys_an_environment_kind_uses(kind):
    env = EnvironmentConfig(kind=kind, stiffness=500.0 if kind == "foam" else math.inf)
    ref = ReferenceConfig(kind="lissajous")
    text = to_toml(ScenarioConfig(environment=env, reference=ref))
    section = text.split("\n[environment]\n")[1].split("\n\n")[0]
    lines = {ln.split(" = ")[0]: ln for ln in section.splitlines()}
    if kind == "foam":
        assert "not used" not in lines["stiffness"] and "foam stiffness" in lines["stiffness"]
        assert "not used: rigid kinds only" in lines["solref"]
    else:
        assert f"not used: foam only, this '{kind}' is rigid" in lines["stiffness"]
        assert "not used" in lines["damping"] and "not used" not in lines["solref"]
    assert from_toml(text) == ScenarioConfig(environment=env, reference=ref)


def test_toml_comments_for_reference_model_and_metrics_kinds():
    text = to_toml(_sine_cfg())
    line = {ln.split(" = ")[0]: ln for ln in text.splitlines() if " = " in ln}
    assert "not used by kind = 'force_sine'" in line["force"]
    assert "not used" not in line["sine_offset"]
    assert line["stiffness"].endswith("-- inf: rigid (K_bar = K_P,cart)")  # model.stiffness
    assert "not used: chalk" in line["settle_s"]
    assert "not used: threshold model only" in line["epsilon"]


def test_describe_key_and_references():
    assert "N/m" in C.describe_key("environment.stiffness")
    with pytest.raises(ValueError, match="unknown config key"):
        C.describe_key("robot.nope")
    ref = ReferenceConfig(kind="force_sine")
    t = np.array([0.0, 0.5, 1.0])
    np.testing.assert_allclose(ref.force_at(t), 5 * np.sin(np.pi * t + 0.1) - 7)
    np.testing.assert_allclose(ReferenceConfig(force=-2).force_at(t), -2.0)
    liss = ReferenceConfig(kind="lissajous")
    p = liss.path_at(t)
    assert p.shape == (3, 2)
    np.testing.assert_allclose(p[:, 0], 0.1 * np.sin(0.15 * 2 * np.pi * t))
    np.testing.assert_allclose(p[:, 1], 0.1 * np.sin(0.075 * 2 * np.pi * t) + 0.9)
    np.testing.assert_allclose(liss.force_at(t), 5.0)


def test_indexed_overrides_set_one_element():
    cfg = apply_overrides(ScenarioConfig(), ["mpc.F_min[2]=-8", "mpc.F_max[2]=8",
                                             "mpc.w_p[1]=1e4", "mpc.w_p[2] = 1e4"])
    assert cfg.mpc.F_min == (-math.inf, -math.inf, -8.0, -math.inf, -math.inf, -math.inf)
    assert cfg.mpc.F_max[2] == 8.0 and math.isinf(cfg.mpc.F_max[0])
    assert cfg.mpc.w_p == (0.0, 1e4, 1e4, 0.0, 0.0, 0.0)
    rigid = apply_overrides(ScenarioConfig(), ["environment.kind=table",
                                               "environment.stiffness=inf"])
    assert math.isinf(rigid.environment.stiffness)  # ignored by rigid kinds, but allowed


def test_numpy_inputs_are_accepted_and_normalised():
    cfg = ScenarioConfig(seed=np.int64(3), duration=np.float32(2.5),
                         robot=RobotConfig(kp=np.arange(1, 8)),
                         mpc=MPCConfig(joint_limits=np.bool_(False), n_hor=np.int32(20)))
    assert type(cfg.seed) is int and type(cfg.mpc.n_hor) is int
    assert type(cfg.duration) is float and cfg.duration == 2.5
    assert cfg.robot.kp == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)
    assert cfg.mpc.joint_limits is False
    assert from_toml(to_toml(cfg)) == cfg
    with pytest.raises(ValueError, match="seed: expected an integer"):
        ScenarioConfig(seed=np.float64(1.5))
    with pytest.raises(ValueError, match="duration: expected a number"):
        ScenarioConfig(duration=np.bool_(True))


@pytest.mark.parametrize(
    "items, words",
    [
        (["reference.kind=force_sine", "reference.sine_amplitude=8"],
         ["reference.sine_amplitude, reference.sine_offset", "|sine_amplitude| <= 0 N",
          "-7.0 + 8.0"]),
        (["reference.kind=force_sine", "reference.sine_omega=400"],
         ["reference.sine_omega", "< pi / max(mpc.dt", "303.687 rad/s", "400"]),
        (["reference.kind=lissajous", "reference.board_force=-5"],
         ["reference.board_force", ">= 0 N into the board", "-5.0"]),
        (["reference.kind=lissajous", "reference.lissajous_freq=[60, 0.1]"],
         ["reference.lissajous_freq[0]", "48.3333 Hz", "60"]),
        (["environment.kind=table", "environment.solref=[0.001, 1]"],
         ["environment.solref[0]", ">= 2 physics_dt = 0.002 s", "silently", "0.001"]),
    ],
)
def test_bad_combinations_are_rejected_naming_the_keys(items, words):
    with pytest.raises(ValueError) as e:
        apply_overrides(ScenarioConfig(), items)
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_the_paper_scenarios_pass_the_checks():
    from mpic.scenarios.registry import SCENARIOS

    for factory in SCENARIOS.values():
        assert C.validate(factory()) == factory()
    # a rigid kind at solref = 2 physics_dt and foam (solref unused) at any solref pass
    apply_overrides(ScenarioConfig(), ["environment.kind=table", "environment.solref=[0.002, 1]"])
    apply_overrides(ScenarioConfig(), ["environment.solref=[0.001, 1]"])


def test_the_limits_copied_from_the_lower_layers_match_them():
    from mpic.ocp import problem
    from mpic.sim.environments import FoamBlock
    from mpic.solver.options import SolverOptions

    assert C._W_MAX == problem.W_MAX
    assert C._N_HOR_MIN == problem.N_HOR_MIN
    opts = SolverOptions(horizon=0.3, dt=0.01)
    assert opts.penalty_max == C._PENALTY_MAX
    assert opts.line_search_min == C._LINE_SEARCH_MIN
    assert FoamBlock().travel == C._FOAM_TRAVEL


def test_the_model_defaults_are_the_librarys_and_the_config_imports_no_numba():
    """One source of each default: ModelConfig reads the contact model's from the Plane and
    the modes (the tuned values of the paper's force scenarios), the force scenarios use them,
    and the configuration module stays numba-free (the CLI's fast errors)."""
    import subprocess
    import sys

    from mpic.control import ContactModel, InteractionMPC
    from mpic.interaction.plane import Plane
    from mpic.ocp import InteractionOCP
    from mpic.scenarios.registry import force_foam

    m, plane = C.ModelConfig(), Plane([0, 0, 0], [0, 0, 1])
    assert (m.margin, m.band) == (plane.margin, plane.band) == (-0.5e-3, 1e-3)
    assert m.stiffness == plane.normal_stiffness == 500.0
    cm = ContactModel(plane=plane)
    assert m.contact == cm.kind == "geometric" and m.force_rate == cm.force_rate == "actual"
    import inspect

    assert inspect.signature(InteractionOCP).parameters["force_rate"].default == "actual"
    assert inspect.signature(InteractionMPC).parameters["lag_s"].default == 0.0
    assert force_foam().model == C.ModelConfig()
    code = "import sys, mpic.scenarios.config; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_config_and_api_defaults_agree_and_derived_ones_follow_the_librarys_rules():
    """One source of each default (issue 10, item 8): a config default is the library's, and a
    robot- or sensor-dependent one (None) is the library's own rule applied to the domain
    sections -- the lags (velocity_lag of the plant's M(q0), observer_lag of K_O) and the
    threshold model's rotational thresholds and hysteresis."""
    import inspect

    from mpic.control import ContactModel, InteractionMPC
    from mpic.control.controller import TABLE_I, THRESHOLD_N, observer_lag, velocity_lag
    from mpic.ocp.problem import Constraints, Weights
    from mpic.scenarios import runner as R
    from mpic.scenarios.registry import force_foam

    api = inspect.signature(InteractionMPC).parameters
    # explicit 0 in the config is the API's default (paper model (7), measurement as it is)
    assert api["lag_s"].default == api["force_lag_s"].default == 0.0
    zero = R.build(apply_overrides(force_foam(), ["model.lag_s=0", "model.force_lag_s=0"])).mpc
    assert zero.ocp.lag_s == 0.0 and zero.force_lag_s == 0.0
    # None: the library's rules on the domain sections, bit for bit
    cfg = force_foam()
    assert cfg.model.lag_s is None and cfg.model.force_lag_s is None
    s = R.build(cfg)
    plant, q0 = s.plant, s.q0
    want = velocity_lag(plant.tool_jacobian(q0), plant.mass_matrix(q0), plant.config.kd,
                        R.surface_normal(cfg))
    assert s.mpc.ocp.lag_s == want and 0.0 < want < cfg.mpc.horizon
    assert s.mpc.force_lag_s == observer_lag(cfg.sensor.observer_gain) == 0.01
    ft = apply_overrides(cfg, ["sensor.use_ft_sensor=true"])
    assert R.force_lag(ft) == observer_lag(None) == 0.0
    with pytest.raises(ValueError, match="observer_gain"):
        observer_lag(0.0)
    # the threshold model: ModelConfig's epsilon and the runner's rotational / hysteresis
    # rule give ContactModel's defaults
    cm = ContactModel(plane=R.model_plane(cfg))
    thr = R.build(apply_overrides(cfg, ["model.contact=threshold"])).mpc.contact
    assert C.ModelConfig().epsilon == THRESHOLD_N == cm.epsilon[0]
    np.testing.assert_array_equal(thr.epsilon, cm.epsilon)
    np.testing.assert_array_equal(thr.hysteresis, cm.hysteresis)
    # the solver settings, input box and input weight: Table I, Constraints', Weights'
    mpc = C.MPCConfig()
    assert {k: getattr(mpc, k) for k in TABLE_I} == TABLE_I
    assert mpc.u_scale == Constraints().u_scale and mpc.joint_limits == Constraints().joint_limits
    assert np.all(Weights(7).u == 0.1) and "0.1 each" in C.MPCConfig.__doc__


def test_the_environment_is_a_plane_with_the_one_task_frame():
    from mpic.scenarios.registry import chalk, force_foam, force_rigid
    from mpic.scenarios.runner import build_environment, model_plane

    for cfg, k in ((force_foam(), 500.0), (force_rigid(), math.inf), (chalk(), math.inf)):
        plane, env = cfg.environment.plane(), build_environment(cfg)
        assert plane.normal_stiffness == k
        assert np.array_equal(plane.R_world_obj, env.R_world_obj)  # the simulator's frame
        assert np.array_equal(plane.point, env.plane.point)
        m = model_plane(cfg)
        assert (m.margin, m.band, m.normal_stiffness) == (cfg.model.margin, cfg.model.band,
                                                          cfg.model.stiffness)
        assert np.array_equal(m.R_world_obj, plane.R_world_obj)
    assert np.array_equal(chalk().environment.plane().R_world_obj[:, 0], [0.0, 0.0, -1.0])
    free = C.EnvironmentConfig(kind="none").plane()
    assert free.normal_stiffness == 0.0


def test_the_issues_items_on_the_paper_scenarios():
    """Each used to be accepted silently by a registered scenario's config."""
    from mpic.scenarios.registry import chalk, force_foam, force_rigid, force_sine

    cases = [
        (force_foam, "model.stiffness=0", r"model.stiffness: a 'force' reference needs a "
                                          r"modelled contact stiffness > 0 N/m"),
        (force_sine, "model.stiffness=0", r"model.stiffness: a 'force_sine' reference"),
        (chalk, "model.stiffness=0", r"model.stiffness: a 'lissajous' reference"),
        (force_foam, "robot.kd=[80, 80, 80, 0, 10, 10, 10]",
         r"robot.kd\[3\]: expected a number > 0"),
        (force_rigid, "mpc.w_F[2]=1e200", r"mpc.w_F\[2\]: expected a number >= 0 and <= "
                                          r"1e\+06"),
        (force_foam, "mpc.n_hor=2", r"mpc.n_hor: expected an integer >= 3"),
        (force_foam, "reference.force=2", r"reference.force: expected a force <= 0 N"),
    ]
    for factory, item, match in cases:
        with pytest.raises(ValueError, match=match):
            apply_overrides(factory(), [item])
