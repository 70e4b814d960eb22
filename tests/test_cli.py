import io
import json
import sys
import types
import warnings

import numpy as np
import pytest

from mpic import cli
from mpic.scenarios import config as C
from mpic.scenarios import solvers
from mpic.scenarios.config import EnvironmentConfig, ReferenceConfig, ScenarioConfig
from mpic.scenarios.metrics import compute_metrics, make_log
from mpic.scenarios.progress import Reporter, RunProgress
from mpic.scenarios.registry import SCENARIOS, load_config
from mpic.scenarios.report import write_outputs


def _foam():
    return ScenarioConfig(name="force-foam", description="-2 N on foam", duration=1.0)


def _chalk():
    return ScenarioConfig(name="chalk", description="chalk on a board", duration=3.0,
                          reference=ReferenceConfig(kind="lissajous"),
                          environment=EnvironmentConfig(kind="board", normal=(-1, 0, 0)))


def _fake_log(cfg):
    t = np.arange(0.0, cfg.duration, cfg.mpc.dt)
    K = t.size
    F, Fr, ref = np.zeros((K, 6)), np.zeros((K, 6)), np.zeros((K, 3))
    if cfg.reference.kind == "lissajous":
        axis = 0
        F[:, 0] = Fr[:, 0] = 5.0
        ref[:, 1:] = cfg.reference.path_at(t)
    else:
        axis = 2
        F[:, 2] = np.where(t >= 0.5, cfg.reference.force, 0.0)
        Fr[:, 2] = cfg.reference.force
    return make_log(t, axis, F_true=F, F_est=F, F_ref=Fr, tool_pos=ref, pos_ref=ref,
                    contact_normal=cfg.environment.normal, solve_ms=np.full(K, 0.3),
                    step_ms=np.full(K, 0.4))


@pytest.fixture
def fake(monkeypatch, tmp_path):
    """A registry with two scenarios, a runner that writes real outputs from a synthetic log,
    and a bench; no solver is compiled (solvers.prepare is recorded). Records the calls."""
    calls = {"run": [], "bench": [], "check": [], "prepare": []}

    def run(cfg, out_dir, progress=None):
        calls["run"].append((cfg, out_dir, progress))
        if cfg.name == "boom":
            raise RuntimeError("solver exploded")
        log = _fake_log(cfg)
        if progress is not None:
            progress(cfg.duration, cfg.duration)
        metrics = compute_metrics(log, cfg)
        write_outputs(log, cfg, out_dir, metrics)
        return log, metrics

    def check(cfg):  # the real one needs the robot; this one refuses an absurd force
        calls["check"].append(cfg)
        if cfg.reference.force < -100:
            raise ValueError(f"reference.force: expected a force in [-25, 0] N, got "
                             f"{cfg.reference.force!r} N")

    def run_bench(steps, json_path, progress=None):
        calls["bench"].append((steps, json_path))
        if progress is not None:
            progress(steps * 0.01, steps * 0.01)
        res = {"steps": steps, "solve_ms": {"mean": 0.25, "max": 0.7}}
        if json_path is not None:
            json_path.write_text(json.dumps(res))
        return res

    def prepare(groups, reporter, jobs=None):
        calls["prepare"].append([g.names for g in groups])
        return {}

    scenarios = {"force-foam": _foam, "chalk": _chalk}
    monkeypatch.setitem(sys.modules, "mpic.scenarios.registry", types.SimpleNamespace(
        SCENARIOS=scenarios,
        load_config=lambda path, default=None: load_config(path, default, scenarios)))
    monkeypatch.setitem(sys.modules, "mpic.scenarios.runner", types.SimpleNamespace(
        run=run, check=check,
        solver_key=lambda cfg: "lagged" if cfg.name.startswith("force") else "first"))
    monkeypatch.setitem(sys.modules, "mpic.scenarios.bench", types.SimpleNamespace(
        run_bench=run_bench, bench_config=lambda steps: _chalk(), STEP_METHODS=("gradient",)))
    monkeypatch.setattr(solvers, "prepare", prepare)
    monkeypatch.setenv("MPIC_CACHE_DIR", str(tmp_path / "solver-cache"))
    calls["scenarios"] = scenarios
    return calls


def _one_line_error(err: str, *words):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("mpic") and ": error: " in lines[0]
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_help_and_no_command(capsys):
    assert cli.main([]) == 0
    out = capsys.readouterr().out
    for cmd in ("list", "run", "reproduce", "bench"):
        assert cmd in out


def test_list(fake, capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["force-foam", "-2", "N", "on", "foam"]
    assert out[1].startswith("chalk") and "chalk on a board" in out[1]


def test_show_config_applies_overrides_and_round_trips(fake, capsys):
    rc = cli.main(["run", "force-foam", "--set", "environment.stiffness=1e3", "--set",
                   "model.stiffness=inf", "--set", "seed=4", "--show-config"])
    assert rc == 0
    cfg = C.from_toml(capsys.readouterr().out)
    assert cfg == C.apply_overrides(_foam(), ["environment.stiffness=1000",
                                              "model.stiffness=inf", "seed=4"])
    assert fake["run"] == []  # nothing was run


def test_run_calls_the_runner_and_prints_metrics(fake, capsys, tmp_path):
    out = tmp_path / "out"
    rc = cli.main(["run", "force-foam", "--out", str(out), "--set", "reference.force=-3",
                   "--quiet"])
    assert rc == 0
    (cfg, out_dir, progress), = fake["run"]
    assert cfg.reference.force == -3.0 and cfg.name == "force-foam"
    assert out_dir == out and isinstance(progress, RunProgress)
    text = capsys.readouterr().out
    assert "contact_time_s" in text and "overshoot_pct" in text and str(out) in text
    assert "[0.4 s <= contact_time_s <= 0.6 s: met]" in text  # the scenario's bounds
    assert fake["prepare"] == [[("force-foam",)]]  # its solver compiled before the run
    for name in ("log.npz", "config.toml", "metrics.json", "force.png", "solve_times.png"):
        assert (out / name).stat().st_size > 0
    assert C.load(out / "config.toml") == cfg


def test_run_from_a_config_file(fake, capsys, tmp_path):
    path = C.save(C.apply_overrides(_chalk(), ["duration=2.0"]), tmp_path / "c.toml")
    assert cli.main(["run", "chalk", "--config", str(path), "--out", str(tmp_path / "o"),
                     "--set", "seed=9"]) == 0
    (cfg, _out, _p), = fake["run"]
    assert cfg.duration == 2.0 and cfg.seed == 9 and cfg.reference.kind == "lissajous"
    assert (tmp_path / "o" / "chalk_path.png").exists()


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "force-fom"], ["unknown scenario 'force-fom'", "did you mean force-foam",
                                "known: force-foam, chalk"]),
        (["run", "force-foam", "--set", "environment.stifness=3"],
         ["unknown config key", "environment.stiffness"]),
        (["run", "force-foam", "--set", "environment.stiffness=-1"],
         ["environment.stiffness", ">= 0", "N/m"]),
        (["run", "force-foam", "--set", "duration"], ["KEY=VALUE"]),
        (["run", "force-foam", "--config", "/nonexistent/c.toml"], ["/nonexistent/c.toml"]),
        (["bench", "--steps", "0"], ["--steps", ">= 1"]),
        (["run", "force-foam", "--set", "reference.force=-1000"],
         ["reference.force", "[-25, 0] N", "-1000.0"]),
        (["run", "force-foam", "--set", "model.stiffness=0"], ["model.stiffness", "> 0 N/m"]),
        (["reproduce", "--steps", "0"], ["--steps", ">= 1"]),
        # output paths, checked before anything is computed
        (["run", "force-foam", "--out", "/proc/x"], ["--out /proc/x", "cannot create"]),
        (["reproduce", "--out", "/proc/x/y"], ["--out /proc/x/y", "cannot create"]),
        (["bench", "--json", "/proc/x/b.json"], ["--json /proc/x/b.json", "cannot create"]),
        (["run", "chalk", "--out", "/etc/hostname"], ["--out /etc/hostname", "not a folder"]),
        (["bench", "--json", "/tmp"], ["--json /tmp", "is a folder"]),
    ],
)
def test_user_errors_are_one_line_and_exit_2(fake, capsys, argv, words):
    assert cli.main(argv) == 2
    _one_line_error(capsys.readouterr().err, *words)
    assert fake["run"] == [] and fake["bench"] == [] and fake["prepare"] == []


@pytest.mark.parametrize("name, text, words", [
    ("syntax.toml", 'name = "chalk"\nduration = = 3\n', ["syntax.toml:2:", "TOML syntax"]),
    ("value.toml", 'name = "chalk"\n\n[mpc]\nn_hor = 1\n', ["value.toml:4:", "mpc.n_hor"]),
    ("latin1.toml", "name = 'chalk'\n# caf\xe9\n", ["latin1.toml:2:", "not UTF-8"]),
    ("mine.toml", 'name = "my-chalk"\nduration = 3\n',
     ["mine.toml:1:", "'my-chalk' is not a registered scenario", "--show-config"]),
])
def test_config_file_errors_name_the_file_and_line(fake, capsys, tmp_path, name, text, words):
    path = tmp_path / name
    path.write_bytes(text.encode("latin-1"))
    assert cli.main(["run", "chalk", "--config", str(path)]) == 2
    _one_line_error(capsys.readouterr().err, *words)
    assert fake["run"] == []


def test_a_partial_config_is_filled_from_the_named_scenario(fake, capsys, tmp_path):
    path = tmp_path / "short.toml"
    path.write_text('name = "chalk"\nduration = 3\n')
    assert cli.main(["run", "chalk", "--config", str(path), "--quiet", "--out",
                     str(tmp_path / "o")]) == 0
    (cfg, _out, _p), = fake["run"]
    assert cfg == C.apply_overrides(_chalk(), ["duration=3"])  # chalk's, not generic defaults
    # no name: NAME's defaults
    capsys.readouterr()
    path.write_text("duration = 2.5\n")
    assert cli.main(["run", "force-foam", "--config", str(path), "--show-config"]) == 0
    assert C.from_toml(capsys.readouterr().out) == C.apply_overrides(_foam(), ["duration=2.5"])


def test_run_a_complete_config_of_an_unregistered_scenario_without_a_name(fake, capsys,
                                                                          tmp_path):
    cfg = C.apply_overrides(_foam(), ['name="my-foam"', "duration=1.5",
                                      "environment.stiffness=800"])
    path = C.save(cfg, tmp_path / "mine.toml")
    out = tmp_path / "o"
    assert cli.main(["run", "--config", str(path), "--quiet", "--out", str(out)]) == 0
    (got, got_out, _p), = fake["run"]
    assert got == cfg and got_out == out
    # without NAME and without --config: one line
    assert cli.main(["run"]) == 2
    _one_line_error(capsys.readouterr().err, "expected a scenario NAME", "--config FILE")
    # a partial file of an unregistered scenario has nothing to be filled from
    path.write_text('name = "my-foam"\nduration = 1.5\n')
    assert cli.main(["run", "--config", str(path)]) == 2
    _one_line_error(capsys.readouterr().err, "'my-foam' is not a registered scenario")


def test_ctrl_c_exits_130_with_one_line(fake, monkeypatch, capsys, tmp_path):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setitem(cli._COMMANDS, "list", interrupted)
    assert cli.main(["list"]) == 130
    assert capsys.readouterr().err == "mpic: interrupted\n"
    monkeypatch.setattr(sys.modules["mpic.scenarios.runner"], "run", interrupted)
    assert cli.main(["reproduce", "--out", str(tmp_path / "r")]) == 130  # mid-run
    err = capsys.readouterr().err
    assert err.endswith("mpic: interrupted\n") and "Traceback" not in err
    assert not (tmp_path / "r" / "report.md").exists()


def test_an_output_error_at_the_end_is_one_line(fake, monkeypatch, capsys, tmp_path):
    def full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "o" / "log.npz"))

    monkeypatch.setattr(sys.modules["mpic.scenarios.runner"], "run", full)
    assert cli.main(["run", "chalk", "--out", str(tmp_path / "o")]) == 2
    _one_line_error(capsys.readouterr().err, "log.npz: No space left on device")


def test_argparse_errors_are_one_line_and_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["compare"])  # (`mpic run` without NAME: a user error, run --config FILE)
    assert e.value.code == 2
    _one_line_error(capsys.readouterr().err, "NAME")
    with pytest.raises(SystemExit) as e:
        cli.main(["bench", "--steps", "many"])
    assert e.value.code == 2
    _one_line_error(capsys.readouterr().err, "--steps")


def test_missing_registry_is_reported(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "mpic.scenarios.registry", None)  # import fails
    assert cli.main(["list"]) == 1
    _one_line_error(capsys.readouterr().err, "mpic.scenarios.registry")


def test_bench(fake, capsys, tmp_path):
    assert cli.main(["bench", "--steps", "50", "--json", str(tmp_path / "b.json"),
                     "--quiet"]) == 0
    assert fake["bench"] == [(50, tmp_path / "b.json")]
    assert json.loads(capsys.readouterr().out)["solve_ms"]["max"] == 0.7
    assert json.loads((tmp_path / "b.json").read_text())["steps"] == 50


def test_reproduce_runs_everything_and_writes_the_report(fake, capsys, tmp_path):
    out = tmp_path / "rep"
    assert cli.main(["reproduce", "--out", str(out), "--steps", "20", "--quiet"]) == 0
    assert [c[0].name for c in fake["run"]] == ["force-foam", "chalk"]
    assert fake["prepare"] == [[("force-foam",), ("chalk", "bench")]]  # one solver each
    assert fake["bench"] == [(20, out / "bench.json")]
    text = (out / "report.md").read_text()
    assert "](force-foam/force.png)" in text and "](chalk/chalk_path.png)" in text
    assert "not run" in text  # force-rigid etc. are not in the fake registry
    assert "solve_ms.mean | 0.25" in text
    stdout = capsys.readouterr().out
    assert "force-foam" in stdout and "contact_time_s" in stdout and "bounds:" in stdout
    assert "| force-foam | 0.4 s <= contact_time_s <= 0.6 s | 0.5 | **met** |  |" in text
    assert "| chalk | 4.5 N <= force_mean_N <= 5.5 N | 5 | **met** |  |" in text
    assert "## Metric definitions" in text and "- `rms_force_error_all_N`: " in text
    saved = json.loads((out / "force-foam" / "metrics.json").read_text())
    (b,) = [b for b in saved["bounds"] if b["metric"] == "contact_time_s"]
    assert b == {"bound": "0.4 s <= contact_time_s <= 0.6 s", "metric": "contact_time_s",
                 "value": 0.5, "status": "met", "cause": None}


def test_reproduce_goes_on_after_a_failed_run_and_exits_1(fake, capsys, tmp_path):
    fake["scenarios"]["boom"] = lambda: ScenarioConfig(name="boom")
    out = tmp_path / "rep"
    assert cli.main(["reproduce", "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "scenario boom failed: RuntimeError: solver exploded" in err
    text = (out / "report.md").read_text()
    assert "`boom`: RuntimeError: solver exploded" in text
    assert (out / "chalk" / "metrics.json").exists()  # the others still ran


def test_reproduce_exits_0_with_unmet_bounds(fake, capsys, tmp_path):
    def slow_foam():  # contact at 0.5 s but the metric bounds fail: no solve time < 1 ms
        return C.apply_overrides(_foam(), ["reference.force=-2"])

    fake["scenarios"]["force-foam"] = slow_foam
    orig = sys.modules["mpic.scenarios.runner"].run

    def run(cfg, out_dir, progress=None):
        log, metrics = orig(cfg, out_dir, progress)
        metrics = dict(metrics, solve_ms_p99=5.0)
        return log, metrics

    sys.modules["mpic.scenarios.runner"].run = run
    out = tmp_path / "rep"
    assert cli.main(["reproduce", "--out", str(out), "--quiet"]) == 0
    text = (out / "report.md").read_text()
    assert "| force-foam | solve_ms_p99 <= 1 ms | 5 | **NOT MET** | wall-clock timing" in text
    assert cli.main(["reproduce", "--out", str(out), "--quiet", "--strict"]) == 1
    err = capsys.readouterr().err
    unmet = text.split("**, **")[1].split(" not met")[0]
    assert f"mpic: --strict: {unmet} acceptance bound(s) not met" in err




def test_default_output_folders(fake, monkeypatch, tmp_path, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "chalk", "--quiet", "--set", "duration=2.5"]) == 0
    assert fake["run"][-1][1] == cli.Path("mpic-out") / "runs" / "chalk"  # not reproduce's
    assert (tmp_path / "mpic-out" / "runs" / "chalk" / "metrics.json").exists()
    assert cli.main(["reproduce", "--quiet", "--steps", "5"]) == 0
    assert (tmp_path / "mpic-out" / "report.md").exists()
    assert fake["run"][-1][1] == cli.Path("mpic-out") / "chalk"
    assert fake["bench"][-1] == (5, cli.Path("mpic-out") / "bench.json")
    # the run's folder survived: reproduce did not overwrite what `mpic run` wrote
    assert C.load(tmp_path / "mpic-out" / "runs" / "chalk" / "config.toml").duration == 2.5


class _TTY(io.StringIO):
    def isatty(self):
        return True


def test_progress_without_a_terminal_is_plain_lines(fake, monkeypatch, tmp_path, capsys):
    assert cli.main(["reproduce", "--out", str(tmp_path / "r"), "--steps", "5"]) == 0
    err = capsys.readouterr().err
    assert "\r" not in err
    lines = err.splitlines()
    assert lines[0].startswith("mpic: reproducing 2 scenarios (force-foam, chalk)")
    for name in ("force-foam", "chalk", "bench"):  # every run has its line, short or not
        assert any(ln.startswith(f"mpic: {name}: done, ") for ln in lines), (name, err)
    assert lines[-1].startswith("mpic: done in ")
    assert cli.main(["reproduce", "--out", str(tmp_path / "q"), "--steps", "5",
                     "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_progress_on_a_terminal_is_a_bar_per_run_and_warnings_on_their_own_line(
        fake, monkeypatch, tmp_path):
    import logging

    orig = sys.modules["mpic.scenarios.runner"].run

    def run(cfg, out_dir, progress=None):
        progress(0.5, cfg.duration)
        logging.getLogger("mpic.control").warning("t = 0.500 s: fallback (test)")
        return orig(cfg, out_dir, progress)

    monkeypatch.setattr(sys.modules["mpic.scenarios.runner"], "run", run)
    tty = _TTY()
    monkeypatch.setattr(sys, "stderr", tty)
    assert cli.main(["run", "force-foam", "--out", str(tmp_path / "a")]) == 0
    text = tty.getvalue()
    assert "force-foam: 100%|" in text and "1.0/1.0 s simulated" in text
    warn = [ln for ln in text.replace("\r", "\n").splitlines() if "warning" in ln]
    assert warn == ["mpic: warning: force-foam: t = 0.500 s: fallback (test)"]


def test_run_progress_never_passes_its_total():
    s = _TTY()
    with Reporter(stream=s).run("x") as p, warnings.catch_warnings():
        warnings.simplefilter("error")  # tqdm warns when n > total
        p(26.670000000000002, 26.666666666666668)  # 2667 steps of 10 ms summed
    assert "26.7/26.7 s simulated" in s.getvalue() and "-00:00" not in s.getvalue()


def test_run_progress_starts_its_clock_at_the_first_step():
    s = io.StringIO()
    rep = Reporter(stream=s, interactive=False, interval=0.0)
    with rep.run("x") as p:
        assert s.getvalue() == ""  # nothing before the first step (e.g. while compiling)
        p(1.0, 4.0)
        p(2.0, 4.0)
    lines = s.getvalue().splitlines()
    assert lines[0].startswith("mpic: x: 1.0/4.0 s simulated (25 %), ")
    assert "left" in lines[1] and lines[-1].startswith("mpic: x: done, 2.0 s simulated in ")


def test_errors_that_need_the_robot_are_one_line_too(capsys):
    """The real runner.check before a run: a grid step the integrator cannot keep stable."""
    argv = ["run", "force-foam", "--set", "mpc.horizon=100", "--set", "model.lag_s=0"]
    assert cli.main(argv) == 2
    _one_line_error(capsys.readouterr().err, "mpc.horizon, mpc.n_hor", "<= 0.2 s",
                    "mpc.n_hor >= 501")


@pytest.mark.parametrize("argv, words", [
    (["sweep", "force-foam"], ["--grid", "at least one"]),
    (["sweep", "force-foam", "--grid", "stifness=1,2"], ["environment.stiffness"]),
    (["sweep", "force-foam", "--grid", "environment.stiffness=-1,2"],
     ["environment.stiffness=-1", "expected"]),
    (["sweep", "force-foam", "--grid", "duration=1", "--metric", "overshoot"],
     ["overshoot_pct"]),
    (["sweep", "force-foam", "--grid", "duration=1", "--workers", "0"], ["--workers"]),
    (["sweep", "force-foam", "--grid", "duration=1", "--workers", "2", "--scheduler",
      "tcp://127.0.0.1:1"], ["--workers", "--scheduler"]),
    (["sweep", "nope", "--grid", "duration=1"], ["unknown scenario"]),
])
def test_sweep_user_errors_are_one_line_and_exit_2_before_any_run(capsys, argv, words):
    assert cli.main(argv) == 2
    _one_line_error(capsys.readouterr().err, *words)


def test_sweep_without_distributed_names_the_extra(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails
    assert cli.main(["sweep", "force-foam", "--grid", "duration=1"]) == 1
    _one_line_error(capsys.readouterr().err, "mpic[sweep]")


@pytest.mark.parametrize("tilt, known", [(15.0, True), (10.0, False)])
def test_run_names_the_known_gap_of_the_tilt_it_ran(capsys, monkeypatch, tilt, known):
    # a gap known at one tilt only (here a drift at 15 deg, as the 1.14 mm one was): `mpic run
    # force-tilted --set environment.tilt_deg=15` must say so, not call it an unknown regression
    from mpic.scenarios import bounds as B

    monkeypatch.setitem(B.KNOWN_UNMET, ("force-tilted", "drift_inplane_mm <= 1 mm",
                                        (("environment.tilt_deg", 15.0),)),
                        B.KnownUnmet("at 15 deg the tool drifts in the plane after contact",
                                     1.42, measured=1.14))
    cfg = C.apply_overrides(SCENARIOS["force-tilted"](), [f"environment.tilt_deg={tilt}"])
    cli._print_metrics({"scenario": "force-tilted", "drift_inplane_mm": 1.14}, cfg)
    line = next(x for x in capsys.readouterr().out.splitlines()
                if x.startswith("drift_inplane_mm"))
    assert "not met" in line
    assert ("known limitation: at 15 deg" in line) is known
    assert ("not a known limitation" in line) is (not known)
