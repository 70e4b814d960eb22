"""``mpic reproduce``: the paper's experiments and the timing benchmark, end to end.

:func:`reproduce` compiles the solvers the runs need first (:mod:`mpic.scenarios.solvers`,
in parallel where there are cores), then runs every registered scenario into
``OUT/NAME`` with a progress line each, then the benchmark (``OUT/bench.json``), and writes
``OUT/report.md`` -- every bound met or not, with its cause -- and each scenario's
``metrics.json`` with every bound's status. A run that fails is reported and the others go on.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field
from pathlib import Path

from mpic.scenarios import solvers
from mpic.scenarios.bounds import EXTRA_SCENARIOS, BoundResult
from mpic.scenarios.paths import output_dir
from mpic.scenarios.progress import Reporter, format_seconds

__all__ = ["Reproduction", "reproduce"]


def _module(name: str):
    # looked up at call time, so a registry, runner or bench put in sys.modules is the one used
    return importlib.import_module(name)


@dataclass
class Reproduction:
    """What :func:`reproduce` did.

    Attributes
    ----------
    results : dict
        Scenario name -> ``(metrics, cfg, figures)`` of every run that finished.
    bench : dict or None
        The benchmark's results (None if it failed).
    errors : dict
        Scenario (or ``"bench"``) -> the error of a run that failed.
    bounds : list of BoundResult
        Every acceptance bound, evaluated.
    report : Path
        ``report.md``.
    compile_s : dict
        Solver label -> compile time [s] of each solver compiled first.
    videos : list of str
        The recorders' summaries (one per scenario recorded).
    elapsed_s : float
        Wall time of the whole command [s].
    """

    results: dict = field(default_factory=dict)
    bench: dict | None = None
    errors: dict = field(default_factory=dict)
    bounds: list[BoundResult] = field(default_factory=list)
    report: Path | None = None
    compile_s: dict = field(default_factory=dict)
    elapsed_s: float = 0.0
    videos: list = field(default_factory=list)

    @property
    def unmet(self) -> list[BoundResult]:
        return [b for b in self.bounds if b.status == "not met"]


def reproduce(out, steps: int = 2000, reporter: Reporter | None = None,
              recorder=None) -> Reproduction:
    """Run every registered scenario and the benchmark into ``out``; write the report.

    Parameters
    ----------
    out : str or Path
        Output folder (created; checked writable before anything runs).
    steps : int
        Benchmark steps (>= 1).
    reporter : Reporter, optional
        Where progress goes (default: a quiet one).
    recorder : callable, optional
        ``recorder(cfg, out_dir)`` -> a per-step hook for the runner (``on_step``) with
        ``close()`` and ``summary()``, e.g. :class:`mpic.scenarios.video.VideoRecorder`; its
        summaries end up in :attr:`Reproduction.videos`.
    """
    t0 = time.perf_counter()
    if not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps: expected an integer >= 1, got {steps!r}")
    reporter = reporter or Reporter(quiet=True)
    base = output_dir(out, "--out")
    registry = _module("mpic.scenarios.registry")
    runner = _module("mpic.scenarios.runner")
    bench_mod = _module("mpic.scenarios.bench")
    rep = Reproduction()
    # the paper's experiments (the registry's scenarios beyond them are run by name)
    cfgs = {name: factory() for name, factory in registry.SCENARIOS.items()
            if name not in EXTRA_SCENARIOS}
    reporter.note(f"reproducing {len(cfgs)} scenarios ({', '.join(cfgs)}) and the benchmark "
                  f"({steps} steps) into {base}")
    try:
        bench_cfg = bench_mod.bench_config(steps)
        groups = solvers.plan({**cfgs, "bench": bench_cfg},
                              {"bench": bench_mod.STEP_METHODS})
    except Exception as e:  # planning is an optimisation: the runs compile what they need
        reporter.warn(f"could not plan the solver compiles ({type(e).__name__}: {e})")
        groups = []
    t_compile = time.perf_counter()
    rep.compile_s = solvers.prepare(groups, reporter)
    compile_wall = time.perf_counter() - t_compile
    for name, cfg in cfgs.items():
        out_dir = base / name
        hook = None
        try:
            hook = recorder(cfg, out_dir) if recorder is not None else None
            with reporter.run(name) as progress:
                _log, metrics = runner.run(cfg, out_dir, progress=progress,
                                           **({} if hook is None else {"on_step": hook}))
        except Exception as e:  # report it and go on with the others
            rep.errors[name] = f"{type(e).__name__}: {e}"
            reporter.error(f"scenario {name} failed: {rep.errors[name]}")
            continue
        finally:
            if hook is not None:
                hook.close()
        if hook is not None:
            rep.videos.append(hook.summary())
        figs = {p.stem: p for p in sorted(out_dir.glob("*.png"))}
        rep.results[name] = (metrics, cfg, figs)
    try:
        with reporter.run("bench") as progress:
            rep.bench = bench_mod.run_bench(steps, base / "bench.json", progress=progress)
    except Exception as e:
        rep.errors["bench"] = f"{type(e).__name__}: {e}"
        reporter.error(f"benchmark failed: {rep.errors['bench']}")
    report_mod = _module("mpic.scenarios.report")
    rep.report = base / "report.md"
    rep.bounds = report_mod.write_report(rep.results, rep.bench, rep.report, errors=rep.errors)
    for name, (metrics, _cfg, _figs) in rep.results.items():
        # every bound with its status, now that the runs a bound compares against are known
        report_mod.save_metrics(metrics, base / name / "metrics.json", rep.bounds)
    rep.elapsed_s = time.perf_counter() - t0
    reporter.note(f"done in {format_seconds(rep.elapsed_s)}"
                  + (f" ({format_seconds(compile_wall)} of it compiling solvers, which later "
                     "runs load from the cache)" if rep.compile_s else ""))
    return rep
