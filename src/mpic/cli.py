"""The ``mpic`` command line.

::

    mpic list                                   the registered scenarios
    mpic run NAME [--out DIR] [--config FILE] [--set KEY=VALUE]... [--show-config] [--video]
                  [--quiet]                     (NAME may be left out with a complete --config)
    mpic reproduce [--out DIR] [--steps N] [--strict] [--video] [--quiet]
                                                all scenarios, the benchmark, report.md
    mpic bench [--json FILE] [--steps N] [--quiet]   MPC computation time
    mpic compare NAME [--controllers mpc,pi,admittance,impedance] [--out DIR] [--json FILE]
                      [--set KEY=VALUE]...      the MPC beside the baselines, one table + figure
    mpic sweep NAME --grid KEY=V1,V2,... [--grid ...] [--set KEY=VALUE]... [--config FILE]
               [--scheduler ADDRESS] [--workers N] [--metric NAME]... [--out DIR] [--quiet]
                                                one scenario over a grid of values (dask)
    mpic faults [--quick] [--json FILE] [--out DIR] [--only PATTERN]   the fault matrix
    mpic robot run TASK --host ADDRESS [--dry-run] [--no-realtime] [--set KEY=VALUE]... [--out DIR]
                                                the MPC on a Franka FR3 (franky) or, --dry-run,
                                                the same loop on the simulator

Progress goes to stderr: a line per solver compile (first run only) and a progress line per
run -- a bar on a terminal, plain periodic lines otherwise (CI, a log file); ``--quiet`` keeps
only warnings and errors. Results go to stdout.

Errors the user can fix (an unknown scenario or key, a bad value, an unreadable or broken config
file, an output path that cannot be written -- checked before any computing) print one line to
stderr and exit with status 2, without a traceback; Ctrl-C exits with 130. ``reproduce`` exits 1
when a run fails, and with ``--strict`` also when an acceptance bound is not met (report.md says
which, and why). ``faults`` exits 1 when a case fails (a criterion not met or a run that
raised), 0 when all pass.

The commands are thin: the work is in :mod:`mpic.scenarios` (``reproduce``, ``solvers``,
``progress``, ``paths``, ``registry``, ``faults``) and :mod:`mpic.bridge`.
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import json
import os
import sys
import time
from pathlib import Path

from mpic import __version__

__all__ = ["main", "build_parser", "UserError", "MissingComponent", "RUNS_DIR"]

#: Where ``mpic run NAME`` writes by default (``RUNS_DIR / NAME``): apart from the folders
#: ``mpic reproduce`` writes (``mpic-out/NAME``), which its report.md links to.
RUNS_DIR = Path("mpic-out") / "runs"


class UserError(Exception):
    """An error the user can fix; printed as one line, exit status 2."""


class MissingComponent(Exception):
    """A lower-layer module the command needs is not installed; one line, exit status 1."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def _module(name: str):
    """Import a module of the lower layers, turning its absence into a clear error."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as e:
        if e.name is not None and name.startswith(e.name):
            raise MissingComponent(f"{name} is not available in this installation") from None
        raise


def _scenarios() -> dict:
    return dict(_module("mpic.scenarios.registry").SCENARIOS)


def _factory(name: str):
    scenarios = _scenarios()
    if name not in scenarios:
        close = difflib.get_close_matches(name, list(scenarios), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise UserError(
            f"unknown scenario {name!r}{hint} (known: {', '.join(scenarios) or 'none'})"
        )
    return scenarios[name]


def _reporter(args):
    return _module("mpic.scenarios.progress").Reporter(quiet=getattr(args, "quiet", False))


def _out_dir(path: Path, what: str) -> Path:
    """The output folder, created and checked writable (one-line error otherwise)."""
    try:
        return _module("mpic.scenarios.paths").output_dir(path, what)
    except ValueError as e:
        raise UserError(str(e)) from None


def _out_file(path: Path, what: str) -> Path:
    """The output file's folder created and checked writable (one-line error otherwise)."""
    try:
        return _module("mpic.scenarios.paths").output_file(path, what)
    except ValueError as e:
        raise UserError(str(e)) from None


def _positive_steps(value: int) -> int:
    if value < 1:
        raise UserError(f"--steps: expected an integer >= 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mpic`` and its subcommands."""
    parser = _Parser(
        prog="mpic",
        description="Model predictive interaction control of robot arms (MPC for joint, pose "
        "and contact-force tracking).",
        epilog="examples:\n"
        "  mpic list\n"
        "  mpic run force-foam --set environment.stiffness=1e3 --set model.stiffness=1e3\n"
        "  mpic run force-sine --set mpc.F_min[2]=-8 --show-config\n"
        "  mpic reproduce --out mpic-out --strict\n"
        "  mpic bench --json bench.json\n"
        "  mpic faults --quick --only 'force-foam/*'\n"
        "  mpic sweep force-foam --grid environment.stiffness=200,500,2000 "
        "--grid reference.force=-1,-2 --out sweep\n"
        "  mpic compare force-foam --controllers mpc,pi --json compare.json\n\n"
        "The first run compiles the MPC solver (cached; later runs load it in about a "
        "second).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"mpic {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    sub.add_parser("list", help="list the registered scenarios")

    p = sub.add_parser("run", help="run one scenario; write log, config, metrics and plots")
    p.add_argument("name", metavar="NAME", nargs="?", default=None,
                   help="scenario name (see `mpic list`); may be left out with --config")
    p.add_argument("--out", metavar="DIR", type=Path,
                   help=f"output folder (default: {RUNS_DIR.as_posix()}/NAME, apart from "
                   "`mpic reproduce`'s folders)")
    p.add_argument("--config", metavar="FILE", type=Path,
                   help="start from this TOML config; keys it leaves out come from the "
                   "registered scenario its `name` names (NAME if it has none)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override a config value by its dotted key, value as a TOML literal "
                   "(e.g. environment.stiffness=1e3, mpc.F_min=[0,0,-8,-inf,-inf,-inf]); "
                   "repeatable")
    p.add_argument("--show-config", action="store_true",
                   help="print the resolved config as TOML and exit without running")
    p.add_argument("--video", action="store_true",
                   help="also write video.mp4 of the run (25 fps, the tool's trace drawn; the "
                   "[video] extra)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress or notes on stderr (warnings and errors still)")

    p = sub.add_parser("reproduce",
                       help="run every scenario and the benchmark; write report.md")
    p.add_argument("--out", metavar="DIR", type=Path, default=Path("mpic-out"),
                   help="output folder, one sub-folder per scenario (default: mpic-out)")
    p.add_argument("--steps", metavar="N", type=int, default=2000,
                   help="benchmark steps (default 2000)")
    p.add_argument("--strict", action="store_true",
                   help="exit with status 1 if an acceptance bound is not met")
    p.add_argument("--video", action="store_true",
                   help="also write each scenario's video.mp4 (the [video] extra)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress or notes on stderr (warnings and errors still)")

    p = sub.add_parser("robot", help="drive a robot (Franka FR3 via franky) with the MPC")
    rsub = p.add_subparsers(dest="robot_command", metavar="ACTION", parser_class=_Parser)
    rsub.required = True
    r = rsub.add_parser("run", help="run a task (square, or a scenario from `mpic list`) on "
                        "the robot, or with --dry-run on the simulator")
    r.add_argument("name", metavar="TASK", help="square, or a scenario name (see `mpic list`)")
    r.add_argument("--host", metavar="ADDRESS",
                   help="the robot's FCI address (franka-sim: 127.0.0.1); required unless "
                   "--dry-run")
    r.add_argument("--dry-run", action="store_true",
                   help="run the same loop against the simulator, no robot")
    r.add_argument("--no-realtime", action="store_true",
                   help="do not enforce libfranka's real-time scheduling (VMs, franka-sim)")
    r.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override a scenario config value (as for `mpic run`); repeatable")
    r.add_argument("--out", metavar="DIR", type=Path,
                   help="write log.npz and result.json there")

    p = sub.add_parser("bench", help="time the MPC step (Table I settings)")
    p.add_argument("--json", metavar="FILE", type=Path, help="also write the results as JSON")
    p.add_argument("--steps", metavar="N", type=int, default=2000,
                   help="number of MPC steps timed (default 2000)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress or notes on stderr (warnings and errors still)")

    p = sub.add_parser("compare", help="run one scenario with the MPC and the baselines; one "
                       "table and one figure")
    p.add_argument("name", metavar="NAME", help="scenario name (see `mpic list`)")
    p.add_argument("--controllers", metavar="LIST", default="mpc,pi,admittance,impedance",
                   help="comma-separated controllers (default mpc,pi,admittance,impedance)")
    p.add_argument("--out", metavar="DIR", type=Path,
                   help="output folder (default: mpic-out/compare-NAME)")
    p.add_argument("--json", metavar="FILE", type=Path,
                   help='also write {"controllers": {"mpc": {metrics...}, ...}} here')
    p.add_argument("--config", metavar="FILE", type=Path,
                   help="start from this TOML config instead of NAME's registered one")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override a config value for every controller (see `mpic run`)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress or notes on stderr (warnings and errors still)")

    p = sub.add_parser("faults", help="the fault matrix: inject faults, check the safety "
                       "criteria L F P R S; write report.md")
    p.add_argument("--quick", action="store_true",
                   help="a small representative subset (one case per fault kind; CI-sized)")
    p.add_argument("--json", metavar="FILE", type=Path, help="also write the results as JSON")
    p.add_argument("--out", metavar="DIR", type=Path, default=Path("mpic-out") / "faults",
                   help="output folder for report.md (default: mpic-out/faults)")
    p.add_argument("--only", metavar="PATTERN",
                   help="only the cases whose SCENARIO/NAME or NAME matches (a glob such as "
                   "'chalk/*' or 'spike-*', else a substring; case-insensitive)")
    p.add_argument("--list", action="store_true", dest="list_cases",
                   help="list the selected cases and exit without running")

    p = sub.add_parser("sweep", help="run one scenario over a grid of config values on dask; "
                       "write runs.csv and heat maps")
    p.add_argument("name", metavar="NAME", help="scenario name (see `mpic list`)")
    p.add_argument("--grid", metavar="KEY=V1,V2,...", action="append", default=[],
                   help="a config key and its values (TOML literals, e.g. "
                   "environment.stiffness=200,500,2000); repeatable, every combination runs")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override a config value of every run (as for `mpic run`); repeatable")
    p.add_argument("--config", metavar="FILE", type=Path,
                   help="start from this TOML config instead of NAME's registered one")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running dask scheduler (e.g. tcp://scheduler-host:8786); default: a "
                   "local cluster on 127.0.0.1")
    p.add_argument("--workers", metavar="N", type=int,
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--metric", metavar="NAME", action="append", dest="metrics",
                   help="metric drawn as a heat map for a two-key grid; repeatable (default "
                   "by scenario, e.g. overshoot_pct, settling_time_after_contact_s, "
                   "steady_state_error_N)")
    p.add_argument("--out", metavar="DIR", type=Path,
                   help="output folder (default: mpic-out/sweep-NAME)")
    p.add_argument("--quiet", action="store_true", help="no line per finished run")
    return parser


def _cmd_list(args) -> int:
    scenarios = _scenarios()
    width = max((len(n) for n in scenarios), default=0)
    for name, factory in scenarios.items():
        cfg = factory()
        print(f"{name.ljust(width)}  {cfg.description}")
    return 0


def _resolve_config(args):
    from mpic.scenarios import config

    if args.name is None and getattr(args, "config", None) is None:
        raise UserError("expected a scenario NAME (see `mpic list`) or --config FILE")
    factory = _factory(args.name) if args.name is not None else None
    try:
        if args.config is not None:
            cfg = _module("mpic.scenarios.registry").load_config(args.config, default=args.name)
        else:
            cfg = factory()
        cfg = config.apply_overrides(cfg, args.overrides)
    except ValueError as e:
        raise UserError(str(e)) from None
    if args.config is not None and args.name is not None and cfg.name != args.name:
        print(f"mpic: note: {args.config} is scenario {cfg.name!r}, run as given",
              file=sys.stderr)
    return cfg


def _print_metrics(metrics: dict, cfg=None) -> None:
    from mpic.scenarios.bounds import bounds_of, cause, evaluate_bounds
    from mpic.scenarios.report import format_value

    name = metrics.get("scenario")
    mine = bounds_of(name, cfg)  # a known gap may be one of the config's variant (a tilt)
    by_metric: dict[str, list] = {}
    for r in evaluate_bounds({name: metrics}, bounds=mine) if mine else []:
        by_metric.setdefault(r.bound.metric, []).append(r)
    keys = [k for k in metrics if k not in ("scenario", "notes")]
    width = max((len(k) for k in keys), default=0)
    for k in keys:
        marks = [f"{r.bound.text}: {r.status}" + (f" ({cause(r)})" if r.status == "not met"
                                                  else "")
                 for r in by_metric.get(k, []) if r.status != "not run"]
        print(f"{k.ljust(width)}  {format_value(metrics[k]):>10}"
              + (f"  [{'; '.join(marks)}]" if marks else ""))
    for note in metrics.get("notes", []):
        print(f"note: {note}")


def _prepare(cfgs: dict, reporter, step_methods: dict | None = None) -> None:
    """Compile the solvers these runs need before they start (a line per compile);
    ``step_methods``: runs that use more step methods than their config's."""
    solvers = _module("mpic.scenarios.solvers")
    solvers.prepare(solvers.plan(cfgs, step_methods), reporter)


def _cmd_run(args) -> int:
    cfg = _resolve_config(args)
    if args.show_config:
        from mpic.scenarios.config import to_toml

        sys.stdout.write(to_toml(cfg))
        return 0
    video = _video_module() if args.video else None
    runner = _module("mpic.scenarios.runner")
    try:  # what needs the robot (start pose, grid step, reachable force): one line, too
        runner.check(cfg)
    except ValueError as e:
        raise UserError(str(e)) from None
    out_dir = _out_dir(args.out if args.out is not None else RUNS_DIR / cfg.name, "--out")
    recorder = _recorder(video, cfg, out_dir)
    reporter = _reporter(args)
    try:
        with reporter.capturing_warnings():
            _prepare({cfg.name: cfg}, reporter)
            with reporter.run(cfg.name) as progress:
                _log, metrics = runner.run(cfg, out_dir, progress=progress, **_hook(recorder))
    except Exception as e:
        if video is not None and isinstance(e, video.VideoError):
            raise UserError(f"--video: {e}") from None
        raise
    finally:
        if recorder is not None:
            recorder.close()
    _print_metrics(metrics, cfg)
    if recorder is not None:
        print(recorder.summary())
    print(f"outputs in {out_dir}")
    return 0


def _video_module():
    """mpic.scenarios.video with its extra installed, EGL chosen on a headless machine."""
    from mpic._extras import MissingExtra

    video = _module("mpic.scenarios.video")
    try:
        video.check_available()
    except MissingExtra as e:
        raise MissingComponent(str(e)) from None
    video.prepare_gl()  # before MuJoCo is imported
    return video


def _hook(recorder) -> dict:
    """The runner's per-step hook argument, only when there is one."""
    return {} if recorder is None else {"on_step": recorder}


def _recorder(video, cfg, out_dir: Path):
    if video is None:
        return None
    try:
        return video.VideoRecorder(out_dir / video.VIDEO_NAME, cfg)
    except video.VideoError as e:
        raise UserError(f"--video: {e}") from None


def _cmd_reproduce(args) -> int:
    from mpic.scenarios.report import format_table, metrics_rows

    _positive_steps(args.steps)
    video = _video_module() if args.video else None
    _out_dir(args.out, "--out")
    reproduce = _module("mpic.scenarios.reproduce").reproduce
    reporter = _reporter(args)
    recorder = None if video is None else (lambda cfg, out_dir: _recorder(video, cfg, out_dir))
    with reporter.capturing_warnings():
        rep = reproduce(args.out, args.steps, reporter, recorder=recorder)
    for summary in rep.videos:
        print(summary)
    print(format_table(["scenario", "metric", "measured", "paper", "bound", "status"],
                       metrics_rows(rep.results, rep.bounds)))
    met = sum(br.status == "met" for br in rep.bounds)
    unmet = rep.unmet
    print(f"\nbounds: {met} met, {len(unmet)} not met; report: {rep.report}")
    if rep.errors:
        return 1
    if args.strict and unmet:
        print(f"mpic: --strict: {len(unmet)} acceptance bound(s) not met (see {rep.report})",
              file=sys.stderr)
        return 1
    return 0


def _cmd_bench(args) -> int:
    _positive_steps(args.steps)
    if args.json is not None:
        _out_file(args.json, "--json")
    bench = _module("mpic.scenarios.bench")
    reporter = _reporter(args)
    with reporter.capturing_warnings():
        if hasattr(bench, "bench_config"):
            _prepare({"bench": bench.bench_config(args.steps)}, reporter,
                     {"bench": bench.STEP_METHODS})
        with reporter.run("bench") as progress:
            result = bench.run_bench(args.steps, args.json, progress=progress)
    if isinstance(result, dict):
        from mpic.scenarios.report import jsonable

        print(json.dumps(jsonable(result), indent=2))
    elif result is not None:
        print(result)
    return 0


def _cmd_compare(args) -> int:
    from mpic.scenarios.report import jsonable

    cfg = _resolve_config(args)
    comp = _module("mpic.scenarios.compare")
    kinds = [k.strip() for k in args.controllers.split(",") if k.strip()]
    bad = [k for k in kinds if k not in comp.CONTROLLERS]
    if bad or not kinds:
        raise UserError(f"--controllers: expected a comma-separated list of "
                        f"{', '.join(comp.CONTROLLERS)}, got {args.controllers!r}")
    out_dir = _out_dir(args.out if args.out is not None else RUNS_DIR / f"compare-{cfg.name}",
                       "--out")
    if args.json is not None:
        _out_file(args.json, "--json")
    reporter = _reporter(args)
    with reporter.capturing_warnings():
        if "mpc" in kinds:  # the baselines need no solver
            _prepare({cfg.name: cfg}, reporter)
        result = comp.compare(cfg, kinds, out_dir,
                              progress=lambda kind: reporter.run(f"{cfg.name} [{kind}]"))
    print(comp.metrics_table(result["controllers"], cfg, markdown=False))
    for kind, err in result["errors"].items():
        reporter.error(f"{kind} failed: {err}")
    if args.json is not None:
        args.json.write_text(json.dumps(jsonable({"scenario": cfg.name,
                                                  "controllers": result["controllers"]}),
                                        indent=2) + "\n", encoding="utf-8")
    print(f"outputs in {out_dir}")
    return 1 if result["errors"] else 0


def _cmd_sweep(args) -> int:
    from mpic._extras import MissingExtra

    if not args.grid:
        raise UserError("--grid: expected at least one KEY=V1,V2,... (e.g. --grid "
                        "environment.stiffness=200,500,2000)")
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers: expected an integer >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler is not None:
        raise UserError("--workers: a cluster given by --scheduler has its own workers")
    cfg = _resolve_config(args)
    sweep = _module("mpic.scenarios.sweep")
    out_dir = args.out if args.out is not None else Path("mpic-out") / f"sweep-{cfg.name}"
    _out_dir(out_dir, "--out")
    try:
        result = sweep.run_sweep(cfg, args.grid, out_dir, scheduler=args.scheduler,
                                 workers=args.workers, metrics=args.metrics,
                                 progress=None if args.quiet else _print_flush)
    except sweep.SweepError as e:
        raise UserError(str(e)) from None
    except MissingExtra as e:
        raise MissingComponent(str(e)) from None
    for name, path in result.paths.items():
        if name.startswith("heatmap_"):
            print(f"heat map: {path}")
    print(f"outputs in {out_dir}")
    return 1 if result.failed else 0


def _print_flush(line: str) -> None:
    print(line, flush=True)


def _cmd_faults(args) -> int:
    faults = _module("mpic.scenarios.faults")
    cases = faults.quick_cases() if args.quick else faults.default_cases()
    selected = faults.select(cases, args.only)
    if not selected:
        names = sorted({c.scenario for c in cases})
        raise UserError(f"--only: no case matches {args.only!r} (scenarios: "
                        f"{', '.join(names)}; see `mpic faults --list`)")
    if args.list_cases:
        width = max(len(c.id) for c in selected)
        for c in selected:
            print(f"{c.id.ljust(width)}  {c.description}")
        return 0
    _out_dir(args.out, "--out")
    if args.json is not None:
        _out_file(args.json, "--json")

    def progress(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    t0 = time.monotonic()
    results = faults.run_matrix(selected, progress=progress)
    print(faults.format_results(results))
    report = faults.write_report(results, args.out / "report.md",
                                 title="Fault matrix" + (" (quick)" if args.quick else ""))
    data = faults.to_json(results)
    (args.out / "faults.json").write_text(json.dumps(data, indent=2) + "\n")
    if args.json is not None:
        try:
            args.json.write_text(json.dumps(data, indent=2) + "\n")
        except OSError as e:
            raise UserError(f"--json: cannot write {args.json}: {e.strerror or e}") from None
    print(f"report: {report} ({time.monotonic() - t0:.0f} s)")
    return 0 if data["failed"] == 0 else 1


def _last_delay(log: dict) -> float:
    """The MPC's references' delay behind the run's clock at the last step that ran [s] (0
    without one): a guarded approach made the task wait that long."""
    import numpy as np

    ran = np.isfinite(log["t"])
    return float(log["reference_delay_s"][ran][-1]) if ran.any() else 0.0


def _cmd_robot(args) -> int:
    if not args.dry_run and not args.host:
        raise UserError("robot run: --host ADDRESS is required (or --dry-run)")
    if args.out is not None:
        _out_dir(args.out, "--out")
    bridge = _module("mpic.bridge")
    tasks = _module("mpic.bridge.tasks")
    try:
        task = tasks.build(args.name, args.overrides, dry_run=args.dry_run)
    except ValueError as e:
        raise UserError(str(e)) from None
    if args.dry_run:
        from mpic.bridge.sim import SimRobot
        from mpic.sim.plant import Plant, PlantConfig

        robot = SimRobot(Plant(PlantConfig(chain=task.chain, kp=task.kp, kd=task.kd,
                                           control_dt=task.mpc.dt,
                                           environment=task.environment, q0=task.q0)))
        where = "the simulator (dry run)"
    else:
        from mpic.bridge.franka import FrankaRobot

        robot = FrankaRobot(args.host, task.chain, task.kp, task.kd, dt=task.mpc.dt,
                            realtime=not args.no_realtime)
        where = f"the robot at {args.host}"
    print(f"mpic: {task.name} on {where} for {task.duration:.1f} s (Ctrl-C stops the robot)",
          file=sys.stderr)
    res = bridge.run(robot, task.mpc, task.q0, task.duration)
    err = tasks.tracking_error(task, res.log)
    summary = {"task": task.name, "ended": res.ended, "message": res.message,
               "wall_s": res.wall_s, "tracking_rms_m": err["rms_m"],
               "tracking_max_m": err["max_m"], "steps": err["steps"],
               "reference_delay_s": _last_delay(res.log),
               "events": bridge.events_summary(res.log["events"])}
    for k, v in summary.items():
        print(f"{k.ljust(17)}  {v}")
    if args.out is not None:
        import numpy as np

        args.out.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(args.out / "log.npz", **res.log)
        (args.out / "result.json").write_text(json.dumps(summary, indent=2) + "\n")
        print(f"outputs in {args.out}")
    return 0 if res.ok else 1


_COMMANDS = {"list": _cmd_list, "run": _cmd_run, "reproduce": _cmd_reproduce,
             "bench": _cmd_bench, "compare": _cmd_compare, "faults": _cmd_faults,
             "robot": _cmd_robot, "sweep": _cmd_sweep}


def main(argv: list[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return _COMMANDS[args.command](args)
    except UserError as e:
        print(f"mpic: error: {e}", file=sys.stderr)
        return 2
    except MissingComponent as e:
        print(f"mpic: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mpic: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `mpic list | head`: the reader left; say nothing more
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - for the interpreter's final flush
        return 0
    except OSError as e:  # writing outputs failed (disk full, permissions changed meanwhile)
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        print(f"mpic: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
