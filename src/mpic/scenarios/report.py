"""A run's output files, and ``report.md``: every metric beside the paper's result, and the
acceptance bounds marked met or not met, each unmet one with its cause.

:func:`write_outputs` is what the runner calls at the end of a run: it writes ``log.npz``,
``config.toml`` (the config that produced the log), ``metrics.json`` (the metrics, and the
scenario's acceptance bounds with their status) and the PNG figures. :func:`write_report`
writes the reproduction report from several runs and the benchmark. The bounds themselves
(:data:`BOUNDS`, :func:`evaluate_bounds`) live in :mod:`mpic.scenarios.bounds`, the metric
definitions in :mod:`mpic.scenarios.glossary`.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from mpic import __version__
from mpic.scenarios import config as _config
from mpic.scenarios.bounds import (
    BOUNDS,
    PAPER,
    PAPER_SCENARIOS,
    PAPER_TIMING,
    Bound,
    BoundResult,
    bound_records,
    bounds_of,
    cause,
    evaluate_bounds,
)
from mpic.scenarios.config import ScenarioConfig
from mpic.scenarios.glossary import BENCH_GLOSSARY, GLOSSARY, setting_values
from mpic.scenarios.metrics import check_log, compute_metrics
from mpic.scenarios.plots import plot_run

__all__ = [
    "Bound",
    "BoundResult",
    "BOUNDS",
    "PAPER",
    "PAPER_TIMING",
    "PAPER_SCENARIOS",
    "evaluate_bounds",
    "write_outputs",
    "save_log",
    "load_log",
    "save_metrics",
    "jsonable",
    "format_value",
    "metrics_rows",
    "format_table",
    "metrics_record",
    "write_report",
]

# --------------------------------------------------------------------------------------------
# A run's files
# --------------------------------------------------------------------------------------------
def jsonable(x):
    """``x`` with numpy scalars and arrays as plain Python, non-finite floats as None."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    return x


def metrics_record(metrics: Mapping, bound_results=None, cfg=None) -> dict:
    """``metrics`` plus ``"bounds"``: the scenario's acceptance bounds, each with ``bound``,
    ``metric``, ``value``, ``status`` (met / not met / not run) and ``cause`` (why it is not met,
    else null). ``bound_results`` default: the bounds of ``metrics["scenario"]`` evaluated on
    this run alone (a bound relative to another scenario's run is then "not run"), their known
    causes those of the run's config ``cfg`` (:func:`mpic.scenarios.bounds.bounds_of`)."""
    name = metrics.get("scenario")
    if bound_results is None:
        mine = bounds_of(name, cfg)
        bound_results = evaluate_bounds({name: metrics}, bounds=mine) if mine else []
    mine = [r for r in bound_results if r.bound.scenario == name]
    return dict(metrics, bounds=bound_records(mine, {name: metrics.get("notes", ())}))


def save_metrics(metrics: Mapping, path, bound_results=None, cfg=None) -> Path:
    """Write :func:`metrics_record` as JSON (non-finite floats as null); return the path."""
    path = Path(path)
    record = metrics_record(metrics, bound_results, cfg)
    path.write_text(json.dumps(jsonable(record), indent=2, allow_nan=False) + "\n",
                    encoding="utf-8")
    return path


def save_log(log: Mapping, path) -> Path:
    """Write the run log (:data:`~mpic.scenarios.metrics.LOG_KEYS`, extra entries kept) as a
    compressed ``.npz``; return the path."""
    check_log(log)
    path = Path(path)
    np.savez_compressed(path, **{k: np.asarray(v) for k, v in log.items()})
    return path


def load_log(path) -> dict:
    """Read a log written by :func:`save_log` (``contact_axis`` back to an int)."""
    with np.load(Path(path)) as data:
        log = {k: data[k] for k in data.files}
    if "contact_axis" in log:
        log["contact_axis"] = int(log["contact_axis"])
    check_log(log)
    return log


def write_outputs(log: Mapping, cfg: ScenarioConfig, out_dir, metrics: Mapping | None = None
                  ) -> dict[str, Path]:
    """Write a run's files into ``out_dir`` (created): ``log.npz``, ``config.toml``,
    ``metrics.json`` (computed by :func:`~mpic.scenarios.metrics.compute_metrics` unless given;
    with the scenario's acceptance bounds, :func:`metrics_record`) and the figures
    (:func:`~mpic.scenarios.plots.plot_run`).

    Returns
    -------
    dict
        ``"log"``, ``"config"``, ``"metrics"`` and each figure's name -> path.
    """
    if not isinstance(cfg, ScenarioConfig):
        raise ValueError(f"cfg: expected a ScenarioConfig, got {type(cfg).__name__}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if metrics is None:
        metrics = compute_metrics(log, cfg)
    paths = {
        "log": save_log(log, out_dir / "log.npz"),
        "config": _config.save(cfg, out_dir / "config.toml"),
        "metrics": save_metrics(metrics, out_dir / "metrics.json", cfg=cfg),
    }
    paths.update(plot_run(log, cfg, out_dir))
    return paths


# --------------------------------------------------------------------------------------------
# Tables and the report
# --------------------------------------------------------------------------------------------
def format_value(v) -> str:
    """A metric for a table: 4 significant digits, ``n/a`` for None."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return f"{float(v):.4g}"
    return str(v)


def metrics_rows(results: Mapping[str, tuple], bound_results=None) -> list[list[str]]:
    """Rows ``[scenario, metric, measured, paper, bound, status]`` for every metric of every
    run (``results``: name -> (metrics, cfg, figures)); ``status`` is the bound's mark or ``""``
    (several bounds on one metric are joined with ``;``)."""
    metrics_by = {n: r[0] for n, r in results.items()}
    if bound_results is None:
        bound_results = evaluate_bounds(metrics_by)
    by_key: dict[tuple[str, str], list[BoundResult]] = {}
    for br in bound_results:
        by_key.setdefault((br.bound.scenario, br.bound.metric), []).append(br)
    rows = []
    for name, (metrics, _cfg, _figs) in results.items():
        paper = PAPER.get(name, {})
        for k, v in metrics.items():
            if k in ("scenario", "notes"):
                continue
            brs = by_key.get((name, k), [])
            rows.append([
                name, k, format_value(v), paper.get(k, ""),
                "; ".join(br.bound.text for br in brs),
                "; ".join(br.status for br in brs),
            ])
    return rows


def format_table(header: list[str], rows: list[list[str]], markdown: bool = False) -> str:
    """A plain-text (aligned columns) or Markdown table."""
    if markdown:
        esc = lambda s: str(s).replace("|", "\\|")
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    fmt = lambda r: "  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip()
    return "\n".join([fmt(header), fmt(["-" * w for w in widths])] + [fmt(r) for r in rows])


def _flatten(d: Mapping, prefix: str = "") -> list[tuple[str, object]]:
    out = []
    for k, v in d.items():
        if isinstance(v, Mapping):
            out += _flatten(v, f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


def _mark(status: str) -> str:
    return {"met": "**met**", "not met": "**NOT MET**", "not run": "not run"}[status]


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def _glossary(results: Mapping[str, tuple]) -> list[str]:
    """The metric definitions of the metrics these runs have, with their settings."""
    cfgs = {n: r[1] for n, r in results.items() if isinstance(r[1], ScenarioConfig)}
    present = []
    for metrics, _cfg, _figs in results.values():
        present += [k for k in metrics if k not in ("scenario", "notes") and k not in present]
    L = []
    for key in present:
        if key not in GLOSSARY:
            L.append(f"- `{key}`: (no definition in `mpic.scenarios.glossary`)")
            continue
        have = {n: c for n, c in cfgs.items() if key in results[n][0]}
        settings = setting_values(key, have)
        L.append(f"- `{key}`: {GLOSSARY[key][0]}."
                 + (f" Set by {'; '.join(settings)}." if settings else ""))
    return L


def _bench_meaning(key: str) -> str:
    """The benchmark key's meaning: its own entry, else (``step_methods.METHOD.KEY``) that of
    its last part."""
    if key in BENCH_GLOSSARY:
        return BENCH_GLOSSARY[key]
    head, _, last = key.rpartition(".")
    return BENCH_GLOSSARY.get(last, "") if head.startswith("step_methods.") else ""


def write_report(results: Mapping[str, tuple], bench: Mapping | None, path,
                 errors: Mapping[str, str] | None = None) -> list[BoundResult]:
    """Write ``report.md``: a summary, each acceptance bound (:data:`BOUNDS`) marked met / not met
    with its value and, if not met, its cause (:func:`~mpic.scenarios.bounds.cause`), one table
    of every metric beside the paper's stated result, the benchmark, the metric definitions
    (:mod:`~mpic.scenarios.glossary`) and the figures.

    Parameters
    ----------
    results : mapping
        Scenario name -> ``(metrics, cfg, figures)``: the metrics dict, the
        :class:`~mpic.scenarios.config.ScenarioConfig`, and the figure paths (a mapping name ->
        path, or a sequence of paths); paths are written relative to the report's folder.
    bench : mapping or None
        The benchmark's results (any nesting of numbers / strings), or None if not run.
    path : str or Path
        Output file.
    errors : mapping, optional
        Scenario (or ``"bench"``) -> error message of a run that failed.

    Returns
    -------
    list of BoundResult
        The bounds as evaluated.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    errors = dict(errors or {})
    metrics_by = {n: r[0] for n, r in results.items()}
    notes_by = {n: m.get("notes", ()) for n, m in metrics_by.items()}
    brs = evaluate_bounds(metrics_by)
    n_met = sum(br.status == "met" for br in brs)
    n_not = sum(br.status == "not met" for br in brs)
    n_skip = sum(br.status == "not run" for br in brs)
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")

    L = [
        "# mpic: reproduction of the paper's Section IV",
        "",
        f"Generated by `mpic reproduce` (mpic {__version__}) on {now}. Forces are the TRUE "
        "contact force from the simulator (the observer's estimate is plotted beside it); "
        "every metric is defined under [Metric definitions](#metric-definitions).",
        "",
        "## Summary",
        "",
        f"Acceptance bounds: **{n_met} met**, **{n_not} not met**, {n_skip} not run "
        f"(of {len(brs)}).",
        "",
    ]
    if errors:
        L += ["Runs that failed:", ""]
        L += [f"- `{n}`: {msg}" for n, msg in errors.items()]
        L.append("")
    L += ["| scenario | paper's result | bounds met |", "|---|---|---|"]
    for name in results:
        mine = [br for br in brs if br.bound.scenario == name]
        met = sum(br.met for br in mine)
        L.append(f"| {name} | {PAPER.get(name, {}).get('*', '')} | {met} / {len(mine)} |")
    unmet = [br for br in brs if br.status == "not met"]
    if unmet:
        L += ["", "Not met:", ""]
        L += [f"- `{br.bound.scenario}`: {br.bound.text}, measured {format_value(br.value)}: "
              f"{cause(br, notes_by.get(br.bound.scenario, ()))}" for br in unmet]
    L += ["", "## Acceptance bounds", "",
          "| scenario | bound | measured | status | cause |", "|---|---|---|---|---|"]
    for br in brs:
        why = cause(br, notes_by.get(br.bound.scenario, ())) if br.status != "met" else ""
        L.append(f"| {br.bound.scenario} | {_cell(br.bound.text)} | {format_value(br.value)} | "
                 f"{_mark(br.status)} | {_cell(why)} |")
    L += ["", "## Every metric beside the paper's result", ""]
    L.append(format_table(["scenario", "metric", "measured", "paper", "bound", "status"],
                          metrics_rows(results, brs), markdown=True))
    L += ["", "## Computation time", "", f"Paper: {PAPER_TIMING}.", ""]
    if bench:
        L += ["| benchmark | value | meaning |", "|---|---|---|"]
        L += [f"| {k} | {format_value(v)} | {_bench_meaning(k)} |" for k, v in _flatten(bench)]
    else:
        L.append("Benchmark not run.")
    L += ["", "## Metric definitions", ""] + _glossary(results)
    L += ["", "## Figures", ""]
    for name, (_m, cfg, figs) in results.items():
        items = list(figs.items()) if isinstance(figs, Mapping) else [
            (Path(p).stem, p) for p in figs]
        items = [(k, p) for k, p in items if str(p).lower().endswith(".png")]
        if not items:
            continue
        desc = getattr(cfg, "description", "") or ""
        L += [f"### {name}", ""] + ([desc, ""] if desc else [])
        for k, p in items:
            rel = os.path.relpath(Path(p).resolve(), path.parent.resolve())
            L += [f"![{name}: {k}]({Path(rel).as_posix()})", ""]
    notes = [(n, s) for n, r in results.items() for s in r[0].get("notes", [])]
    if notes:
        L += ["## Notes", ""] + [f"- `{n}`: {s}" for n, s in notes] + [""]
    path.write_text("\n".join(L).rstrip() + "\n", encoding="utf-8")
    return brs
