"""Run one scenario with several controllers and set their results side by side.

Every controller (``controller.kind``: the MPC and the baselines of
:mod:`mpic.control.baselines`, with the registry's tuned gains) runs the same scenario -- plant,
measurements, references, duration, seed -- through :func:`mpic.scenarios.runner.simulate`, and
is measured by the same :func:`~mpic.scenarios.metrics.compute_metrics`. :func:`compare` writes,
into its output folder, one sub-folder per controller (``log.npz``, ``config.toml``,
``metrics.json`` and its own figures), ``compare.png`` (the force traces overlaid; for the
chalk task also the paths), ``compare.md`` (one table of the metrics) and ``compare.json``
(``{"scenario": NAME, "controllers": {"mpc": {metrics...}, "pi": {...}, ...}}``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # noqa: E402 - before pyplot, never an interactive backend
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mpic.scenarios.config import ScenarioConfig  # noqa: E402
from mpic.scenarios.metrics import (  # noqa: E402  # noqa: E402
    CHALK_KEYS,
    COMMON_KEYS,
    FORCE_KEYS,
    SAFETY_KEYS,
    force_along,
    force_bounds_along,
)
from mpic.scenarios.plots import force_direction, plane_axes  # noqa: E402
from mpic.scenarios.report import format_table, format_value, jsonable  # noqa: E402

__all__ = ["CONTROLLERS", "compare", "plot_compare", "metrics_table"]

#: The controllers ``mpic compare`` runs by default, in column order.
CONTROLLERS = ("mpc", "pi", "admittance", "impedance")
_COLORS = {"mpc": "tab:blue", "pi": "tab:red", "admittance": "tab:green",
           "impedance": "tab:purple"}
_STYLES = {"mpc": dict(lw=1.8, zorder=4), "pi": dict(lw=1.2, ls="-", zorder=3),
           "admittance": dict(lw=1.2, ls="--", zorder=2),
           "impedance": dict(lw=1.2, ls="-.", zorder=2)}
_LABELS = {"mpc": "MPC", "pi": "PI force (libfranka)", "admittance": "admittance",
           "impedance": "impedance + force FF"}


def _with_kind(cfg: ScenarioConfig, kind: str) -> ScenarioConfig:
    return replace(cfg, controller=replace(cfg.controller, kind=kind))


def compare(cfg: ScenarioConfig, controllers: Sequence[str] = CONTROLLERS, out_dir=None,
            progress: Callable[[str], Callable | None] | None = None) -> dict:
    """Run ``cfg`` with each of ``controllers`` and compare.

    Parameters
    ----------
    cfg : ScenarioConfig
        The scenario (its ``controller.kind`` is replaced per run; the gains are kept).
    controllers : sequence of str
        Controller kinds, in column order.
    out_dir : path, optional
        Where to write the runs, ``compare.png``, ``compare.md`` and ``compare.json``.
    progress : callable, optional
        ``progress(kind)`` returns a progress callback for that run (or None).

    Returns
    -------
    dict
        ``{"scenario": name, "controllers": {kind: metrics}, "logs": {kind: log},
        "errors": {kind: message}, "paths": {...}}``; a controller whose run fails has its
        error in ``errors`` (and ``{"error": message}`` as its metrics) and the others go on.
    """
    from mpic.scenarios import runner

    kinds = list(controllers)
    unknown = [k for k in kinds if k not in CONTROLLERS]
    if unknown or not kinds:
        raise ValueError(f"controllers: expected a non-empty list of {', '.join(CONTROLLERS)}, "
                         f"got {','.join(kinds)!r}")
    out = Path(out_dir) if out_dir is not None else None
    metrics, logs, errors = {}, {}, {}
    for kind in kinds:
        c = _with_kind(cfg, kind)
        cb = progress(kind) if progress is not None else None
        try:
            log, m = runner.run(c, None if out is None else out / kind, progress=cb)
        except Exception as exc:  # report and go on with the others
            errors[kind] = f"{type(exc).__name__}: {exc}"
            metrics[kind] = {"error": errors[kind]}
            continue
        finally:
            close = getattr(cb, "close", None)
            if close is not None:
                close()
        metrics[kind], logs[kind] = m, log
    result = {"scenario": cfg.name, "controllers": metrics, "logs": logs, "errors": errors,
              "paths": {}}
    if out is not None:
        import json

        out.mkdir(parents=True, exist_ok=True)
        if logs:
            result["paths"]["figure"] = plot_compare(logs, cfg, out / "compare.png")
        table = metrics_table(metrics, cfg)
        md = out / "compare.md"
        md.write_text(f"# {cfg.name}: controllers compared\n\n{table}\n", encoding="utf-8")
        result["paths"]["table"] = md
        js = out / "compare.json"
        js.write_text(json.dumps(jsonable({"scenario": cfg.name, "controllers": metrics}),
                                 indent=2) + "\n", encoding="utf-8")
        result["paths"]["json"] = js
    return result


def metrics_table(metrics: dict, cfg: ScenarioConfig, markdown: bool = True) -> str:
    """One table: a row per metric (the scenario's own, the 1 kHz force peak and command-rate
    violations, then timing and fallbacks), a column per controller."""
    keys = ((CHALK_KEYS if cfg.reference.kind == "lissajous" else FORCE_KEYS) + SAFETY_KEYS
            + COMMON_KEYS)
    kinds = list(metrics)
    rows = []
    for k in keys:
        rows.append([k] + [format_value(metrics[c].get(k)) if "error" not in metrics[c]
                           else "failed" for c in kinds])
    return format_table(["metric"] + [_LABELS.get(c, c) for c in kinds], rows,
                        markdown=markdown)


def plot_compare(logs: dict, cfg: ScenarioConfig, path) -> Path:
    """The controllers' true contact force along the contact normal over time
    (:func:`~mpic.scenarios.plots.force_direction`), overlaid, with
    the reference (and the force bounds; a symmetric-log scale when a trace goes far beyond the
    reference); for the chalk task a second panel with the paths in
    the board plane against the Lissajous."""
    kinds = list(logs)
    first = logs[kinds[0]]
    d, name = force_direction(first, cfg)
    chalk = cfg.reference.kind == "lissajous"
    if chalk:
        fig, (ax, axp) = plt.subplots(1, 2, figsize=(12.0, 4.8), width_ratios=(3, 2),
                                      layout="constrained")
    else:
        fig, ax = plt.subplots(figsize=(8.0, 4.2), layout="constrained")
    t = np.asarray(first["t"], dtype=float)
    r = force_along(first["F_ref"], d)
    ax.plot(t, r, "k--", lw=1.3, label="reference", zorder=5)
    for b in force_bounds_along(first["F_min"], first["F_max"], d):
        if np.isfinite(b):
            ax.axhline(b, color="0.4", lw=1.0, ls=":")
    for kind in kinds:
        log = logs[kind]
        style = dict(_STYLES.get(kind, {}))
        if chalk:
            style["lw"] = 0.8
        ax.plot(log["t"], force_along(log["F_true"], d), color=_COLORS.get(kind),
                label=_LABELS.get(kind, kind), alpha=0.85, **style)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(rf"true contact force $F_{{{name}}}$ [N]")
    ax.set_xlim(t[0], t[-1])
    span = max(float(np.nanmax(np.abs(r))), 1.0)
    peak = max(float(np.nanmax(np.abs(force_along(logs[k]["F_true"], d)))) for k in kinds)
    title = f"{cfg.name}: force along {name} (true)"
    if peak > 3.0 * span:  # a trace far beyond the reference: linear near it, log beyond
        ax.set_yscale("symlog", linthresh=1.5 * span, linscale=2.0)
        vals = np.concatenate([force_along(logs[k]["F_true"], d) for k in kinds] + [r])
        lo, hi = min(float(np.nanmin(vals)), 0.0), max(float(np.nanmax(vals)), 0.0)
        ax.set_ylim(1.5 * lo - 0.1 * span, 1.5 * hi + 0.1 * span)
        title += f"; log scale beyond ±{1.5 * span:.3g} N"
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if chalk:
        B, (name_i, name_j) = plane_axes(first)
        tt = np.linspace(t[0], t[-1], max(2000, 4 * t.shape[0]))
        ref = cfg.reference.path_at(tt)
        axp.plot(ref[:, 0], ref[:, 1], "k--", lw=1.2, label="reference")
        # the view: the reference's box with a margin; a path leaving it says so
        lo, hi = ref.min(axis=0), ref.max(axis=0)
        pad = 0.3 * np.max(hi - lo)
        lo, hi = lo - pad, hi + pad
        for kind in kinds:
            p = np.asarray(logs[kind]["tool_pos"], dtype=float)
            pp = p @ B.T
            out = np.any((pp < lo) | (pp > hi))
            style = dict(_STYLES.get(kind, {}), lw=1.0)
            axp.plot(pp[:, 0], pp[:, 1], color=_COLORS.get(kind),
                     label=_LABELS.get(kind, kind) + (" (leaves the view)" if out else ""),
                     alpha=0.85, **style)
        axp.set_xlim(lo[0], hi[0])
        axp.set_ylim(lo[1], hi[1])
        axp.set_xlabel(f"{name_i} [m]")
        axp.set_ylabel(f"{name_j} [m]")
        axp.set_aspect("equal", adjustable="box")
        axp.set_title("chalk path")
        axp.grid(True, alpha=0.3)
        axp.legend(loc="best", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
