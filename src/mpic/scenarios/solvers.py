"""The compiled MPC solvers a set of runs needs: which ones (runs with the same problem
dimensions share one), whether the disk cache has them, and compiling the missing ones before
the runs start -- with a line per compile, and in parallel processes when there are several
and idle cores (:func:`compile_jobs`).

A solver is compiled once per problem shape and machine (tens of seconds; numba's cache in
:func:`mpic.solver._build.cache_dir`), then loaded in about a second. Compiling first, rather
than inside the first run that needs it, keeps the runs' progress lines and ETAs honest.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import signal
import threading
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace

from tqdm import tqdm

from mpic.scenarios.progress import Reporter, format_seconds
from mpic.solver._build import cache_dir, is_cached

__all__ = ["SolverGroup", "plan", "prepare", "compile_jobs"]


def _runner():
    return importlib.import_module("mpic.scenarios.runner")


@dataclass(frozen=True)
class SolverGroup:
    """Runs that share one compiled solver.

    Attributes
    ----------
    key : str
        The kernel's cache key (:func:`mpic.scenarios.runner.solver_key`).
    names : tuple of str
        The runs (scenario names, ``"bench"``) in the order given.
    cfg : ScenarioConfig
        The first run's config: building it compiles the solver.
    cached : bool
        Whether the disk cache has it already (the compiled step of each of ``step_methods``).
    only : bool
        Whether it is the only group of its plan.
    step_methods : tuple of str
        The ``mpc.step_method`` values the runs use (:func:`plan` lists them all; empty:
        the config's own): each is its own compiled entry of the kernel
        (:data:`mpic.solver._build.STEP_ENTRIES`).
    """

    key: str
    names: tuple[str, ...]
    cfg: object
    cached: bool
    only: bool = False
    step_methods: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """``"the MPC solver"`` when one solver serves every run; else ``"the force problem's
        solver"``: the runs' common first word (``force-foam``, ``force-sine`` -> ``force``),
        or the first run's name."""
        if self.only and len(self.names) > 1:
            return "the MPC solver"
        heads = {n.split("-")[0] for n in self.names}
        what = heads.pop() if len(heads) == 1 and len(self.names) > 1 else self.names[0]
        return f"the {what} problem's solver"


def plan(cfgs: Mapping[str, object], step_methods: Mapping[str, tuple[str, ...]] | None = None
         ) -> list[SolverGroup]:
    """Group runs (name -> ScenarioConfig) by the compiled solver they need, in order.
    ``step_methods`` (name -> ``mpc.step_method`` values): the runs that use more methods than
    their config's (the benchmark times both)."""
    key_of = _runner().solver_key
    extra = step_methods or {}
    keys: dict[str, list[str]] = {}
    methods: dict[str, list[str]] = {}
    for name, cfg in cfgs.items():
        k = key_of(cfg)
        keys.setdefault(k, []).append(name)
        have = methods.setdefault(k, [])
        for m in (cfg.mpc.step_method, *extra.get(name, ())):
            if m not in have:
                have.append(m)
    return [SolverGroup(k, tuple(names), cfgs[names[0]],
                        all(is_cached(k, m) for m in methods[k]), only=len(keys) == 1,
                        step_methods=tuple(methods[k]))
            for k, names in keys.items()]


def compile_jobs() -> int:
    """How many compiles run side by side: ``$MPIC_COMPILE_JOBS`` if set, else the cores that
    are idle now (usable cores minus the 1-minute load average, at least 1).

    Side by side pays only on idle cores: each process repeats the shared work (numba's own
    start-up, the OCP's functions), and where other jobs keep the cores busy -- or a scheduler
    gives this session a fixed share of them -- two compiles just split one share (measured on
    a loaded 2-core machine: 104 s side by side against 53 s one after the other).
    """
    env = os.environ.get("MPIC_COMPILE_JOBS", "").strip()
    if env.isdigit() and int(env) >= 1:
        return int(env)
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on every platform
        cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # pragma: no cover
        load = 0.0
    return max(1, min(cores, int(cores - load + 0.5)))


def _compile(cfg, step_methods=()) -> float:
    """Build ``cfg``'s closed loop once, and once more for each other step method of
    ``step_methods``, which compiles (or loads) the solver's step for each; seconds."""
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _runner().build(cfg)
        for m in step_methods:
            if m != cfg.mpc.step_method:
                _runner().build(replace(cfg, mpc=replace(cfg.mpc, step_method=m)))
    return time.perf_counter() - t0


def _child(cfg, step_methods, conn) -> None:  # pragma: no cover - runs in a spawned process
    """Compile in a spawned process and send back ``(True, seconds)`` or ``(False, error)``.
    Ctrl-C goes to the parent, which ends this process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import logging

    logging.getLogger("mpic").setLevel(logging.CRITICAL)  # the warm-up's warnings are noise
    try:
        conn.send((True, _compile(cfg, step_methods)))
    except BaseException as e:  # noqa: BLE001 - report anything to the parent
        conn.send((False, f"{type(e).__name__}: {e}"))
    finally:
        conn.close()


def prepare(groups: list[SolverGroup], reporter: Reporter, jobs: int | None = None
            ) -> dict[str, float]:
    """Compile every group's solver that is not cached, before any run: one line per compile
    when it starts and one with its time when it ends. With ``jobs`` > 1 (default
    :func:`compile_jobs`) and several to compile, all but the first compile in spawned processes
    meanwhile (numba's disk cache hands them over); else one after the other. A compile that
    fails here is left to the run itself, which then reports the error.

    Returns
    -------
    dict
        Group label -> compile time [s] of each solver compiled.
    """
    todo = [g for g in groups if not g.cached]
    if not todo:
        return {}
    jobs = compile_jobs() if jobs is None else max(1, int(jobs))
    where = f"first run only, cached in {cache_dir()}"
    side = todo[1:min(len(todo), jobs)]
    later = todo[len(side) + 1:]
    ctx = multiprocessing.get_context("spawn")
    procs = []
    t_start = time.perf_counter()
    try:
        for g in side:
            parent, child = ctx.Pipe(duplex=False)
            p = ctx.Process(target=_child, args=(g.cfg, g.step_methods, child), daemon=True,
                            name=f"mpic-compile-{g.key}")
            p.start()
            child.close()
            procs.append((g, p, parent))
        main = todo[0]
        together = f", {len(side) + 1} side by side" if side else ""

        def count(g) -> str:
            return f"{todo.index(g) + 1} of {len(todo)}; " if len(todo) > 1 else ""

        for g in [main, *side]:
            reporter.note(f"compiling {g.label} ({count(g)}{where}{together}) for "
                          f"{', '.join(g.names)}")
        times = {}
        with _Ticker(reporter, f"compiling {main.label}"):
            times[main.label] = _compile(main.cfg, main.step_methods)
        reporter.note(f"compiled {main.label} in {format_seconds(times[main.label])}")
        for g, p, conn in procs:
            with _Ticker(reporter, f"compiling {g.label}"):
                try:
                    ok, value = conn.recv()
                except EOFError:  # the process died without an answer
                    p.join()
                    ok, value = False, f"its process ended with exit code {p.exitcode}"
            p.join()
            if ok:
                times[g.label] = float(value)
                reporter.note(f"compiled {g.label} in {format_seconds(value)} (in parallel; "
                              f"{format_seconds(time.perf_counter() - t_start)} so far)")
            else:
                reporter.warn(f"compiling {g.label} in a separate process failed ({value}); "
                              "it compiles when its first run starts")
        for g in later:
            reporter.note(f"compiling {g.label} ({count(g)}{where}) for {', '.join(g.names)}")
            with _Ticker(reporter, f"compiling {g.label}"):
                times[g.label] = _compile(g.cfg, g.step_methods)
            reporter.note(f"compiled {g.label} in {format_seconds(times[g.label])}")
        return times
    finally:
        for _g, p, _conn in procs:  # Ctrl-C or an error here: end the processes we started
            if p.is_alive():
                p.terminate()
                p.join(5)


class _Ticker:
    """While something long runs in this thread: on a terminal, a line counting the seconds (a
    tqdm bar without a total, refreshed from a helper thread); elsewhere a plain line every
    ``every`` seconds, so a log shows the command is alive."""

    def __init__(self, reporter: Reporter, what: str, every: float = 30.0):
        self.reporter, self.what, self.every = reporter, what, every
        self.bar = None
        self._thread = None

    def __enter__(self):
        rep = self.reporter
        if rep.quiet:
            return self
        start = time.monotonic()
        self._stop = threading.Event()
        if rep.interactive:
            self.bar = tqdm(total=None, desc=f"{rep.prefix}{self.what}", file=rep.stream,
                            leave=False, bar_format="{desc}: {elapsed}", mininterval=1.0)
            rep._bar = self.bar

            def tick():
                while not self._stop.wait(1.0):
                    self.bar.refresh()
        else:
            def tick():
                while not self._stop.wait(self.every):
                    rep.note(f"still {self.what} ({format_seconds(time.monotonic() - start)})")

        self._thread = threading.Thread(target=tick, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        if self._thread is not None:
            self._stop.set()
            self._thread.join(2)
        if self.bar is not None:
            self.bar.close()
            self.reporter._bar = None
