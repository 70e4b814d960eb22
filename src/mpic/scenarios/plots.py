"""PNG figures of a run, in the style of the paper's Figs. 4-7 (matplotlib, Agg backend).

Nothing here opens a window: every function draws into a new figure, saves it to ``path`` and
closes it. The log is the runner's (:data:`mpic.scenarios.metrics.LOG_KEYS`).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # noqa: E402 - before pyplot, never an interactive backend
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter  # noqa: E402

from mpic.scenarios.config import ScenarioConfig  # noqa: E402
from mpic.scenarios.metrics import (  # noqa: E402
    axis_of,
    check_log,
    force_along,
    force_bounds_along,
    plane_basis,
)

__all__ = ["plot_force", "plot_chalk_path", "plot_chalk_series", "plot_solve_times",
           "plot_run", "AXIS_NAMES", "force_direction", "plane_axes"]

AXIS_NAMES = ("x", "y", "z")
_DPI = 120


def _direction_name(d: np.ndarray, oblique: str) -> str:
    ax = axis_of(d)
    if ax is None:
        return oblique
    return ("" if ax[1] > 0 else "-") + AXIS_NAMES[ax[0]]


def force_direction(log, cfg: ScenarioConfig) -> tuple[np.ndarray, str]:
    """``(d, name)``: the unit direction (3,) a run's force is drawn along -- the outward
    contact normal ``n`` (``contact_normal``) for a force task, into the board (``-n``) for
    the chalk, as the metrics (:mod:`mpic.scenarios.metrics`) -- and its name: the world axis
    when it is one (``z``, ``x``, ``-y``), else ``n`` / ``-n``."""
    n = np.asarray(log["contact_normal"], dtype=float)
    n = n / np.linalg.norm(n)
    if cfg.reference.kind == "lissajous":
        return -n, _direction_name(-n, "-n")
    return n, _direction_name(n, "n")


def plane_axes(log) -> tuple[np.ndarray, tuple[str, str]]:
    """``(B, names)``: the rows (2, 3) spanning the contact plane
    (:func:`mpic.scenarios.metrics.plane_basis`) and their names (the world axes when they are
    ones, else ``t1``, ``t2``)."""
    B = plane_basis(log["contact_normal"])
    return B, (_direction_name(B[0], "t1"), _direction_name(B[1], "t2"))


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


def _contact_time(t, F, threshold):
    idx = np.flatnonzero(np.abs(F) > threshold)
    return float(t[idx[0]]) if idx.size else None


def plot_force(log, cfg: ScenarioConfig, path) -> Path:
    """Force along the contact normal vs time (Figs. 4, 5; :func:`force_direction`): true
    contact force (10 ms means, and
    every 1 ms sample behind them when the log has them), the observer's estimate, the
    reference, each finite force bound (labelled with its value) and the first-contact time.

    Parameters
    ----------
    log : mapping
        Run log with ``t``, ``F_true``, ``F_est``, ``F_ref``, ``F_min``, ``F_max``,
        ``contact_normal``.
    cfg : ScenarioConfig
        The run's config (title, contact threshold).
    path : str or Path
        Output PNG.

    Returns
    -------
    Path
        ``path``.
    """
    check_log(log, ("t", "F_true", "F_est", "F_ref", "F_min", "F_max", "contact_normal"))
    d, ax_name = force_direction(log, cfg)
    t = np.asarray(log["t"], dtype=float)
    F = force_along(log["F_true"], d)
    Fe = force_along(log["F_est"], d)
    r = force_along(log["F_ref"], d)
    lo, hi = force_bounds_along(log["F_min"], log["F_max"], d)

    fig, ax = plt.subplots(figsize=(7.0, 3.6), layout="constrained")
    _plot_force_1k(ax, log, d)
    ax.plot(t, r, "k--", lw=1.2, label=rf"reference $F_{{{ax_name},des}}$")
    ax.plot(t, Fe, color="tab:orange", lw=1.0, alpha=0.8, label="estimate (observer)")
    ax.plot(t, F, color="tab:blue", lw=1.6, label=rf"true contact force $F_{{{ax_name}}}$")
    for b, rel in ((lo, r"\geq"), (hi, r"\leq")):
        if np.isfinite(b):
            ax.axhline(b, color="tab:red", lw=1.2, ls=":",
                       label=rf"force bound $F_{{{ax_name}}} {rel} {b:g}$ N")
    tc = _contact_time(t, F, cfg.metrics.contact_threshold_N)
    if tc is not None:
        ax.axvline(tc, color="0.5", lw=1.0, ls="-.", label=f"contact at {tc:.2f} s")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(rf"force $F_{{{ax_name}}}$ [N]")
    ax.set_xlim(t[0], t[-1])
    ax.set_title(f"{cfg.name}: force along {ax_name}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def _force_1k(log, d: np.ndarray):
    """``(t_1k, F_true_1k . d)`` if the log has 1 kHz samples, else None."""
    if "t_1k" not in log or np.shape(log["t_1k"])[0] == 0 or "F_true_1k" not in log:
        return None
    return np.asarray(log["t_1k"], dtype=float), force_along(log["F_true_1k"], d)


def _plot_force_1k(ax, log, d: np.ndarray) -> None:
    """The true force along ``d`` at every physics step (``F_true_1k``), thin and light
    behind the 10 ms means, if the log has 1 kHz samples."""
    samples = _force_1k(log, d)
    if samples is None:
        return
    ax.plot(*samples, color="tab:blue", lw=0.5, alpha=0.35, label="true, every 1 ms")


def plot_chalk_path(log, cfg: ScenarioConfig, path) -> Path:
    """The tool's path in the board plane (Fig. 6) against the Lissajous reference.

    The plane is the one normal to ``contact_normal`` (:func:`plane_axes`: y, z for the
    board). The reference curve is drawn from the config's analytic Lissajous over the run's
    duration; equal aspect, axes in m.
    """
    check_log(log, ("t", "tool_pos", "pos_ref", "contact_normal"))
    B, (name_i, name_j) = plane_axes(log)
    t = np.asarray(log["t"], dtype=float)
    p = np.asarray(log["tool_pos"], dtype=float) @ B.T
    tt = np.linspace(t[0], t[-1], max(2000, 4 * t.shape[0]))
    ref = cfg.reference.path_at(tt)

    fig, ax = plt.subplots(figsize=(5.6, 5.6), layout="constrained")
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1.2, label="reference (Lissajous)")
    ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=1.4, label="tool path")
    ax.plot(p[0, 0], p[0, 1], "o", color="tab:green", label="start")
    ax.set_xlabel(f"{name_i} [m]")
    ax.set_ylabel(f"{name_j} [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{cfg.name}: path in the {name_i}-{name_j} plane")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def _scale_to_window(ax, t, series, t_from: float, unit: str, peaks=None) -> None:
    """Scale the y axis to the values drawn from ``t_from`` on (the metrics' window), so a short
    transient before it (the chalk's touch) does not flatten the rest; the largest value left
    off the scale is named in the panel. ``series`` share the times ``t``; ``peaks``
    ``(t_1k, y_1k)``, the 1 kHz samples drawn behind them, or None."""
    t = np.asarray(t, dtype=float)
    curves = [(t, np.asarray(y, dtype=float)) for y in series]
    if peaks is not None:
        curves.append((np.asarray(peaks[0], dtype=float), np.asarray(peaks[1], dtype=float)))
    inside = np.concatenate([y[tt >= t_from] for tt, y in curves])
    inside = inside[np.isfinite(inside)]
    if inside.size == 0 or not np.any(t < t_from):
        return
    lo, hi = float(np.min(inside)), float(np.max(inside))
    pad = 0.15 * max(hi - lo, 1e-9)
    lo, hi = lo - pad, hi + pad
    lo = min(lo, 0.0) if lo > 0 and lo < 0.5 * hi else lo  # keep 0 in view when it is near
    ax.set_ylim(lo, hi)
    tt = np.concatenate([c[0] for c in curves])
    yy = np.concatenate([c[1] for c in curves])
    out = np.isfinite(yy) & ((yy > hi) | (yy < lo))
    if np.any(out):
        idx = int(np.flatnonzero(out)[np.argmax(np.abs(yy[out]))])
        peak, tp = yy[idx], tt[idx]
        ax.annotate(f"off scale: {peak:.3g} {unit} at t = {tp:.2f} s (touch transient)",
                    xy=(tp, hi if peak > hi else lo), xytext=(24, -14 if peak > hi else 8),
                    textcoords="offset points", fontsize=8, color="0.3",
                    arrowprops={"arrowstyle": "->", "color": "0.5"})


def plot_chalk_series(log, cfg: ScenarioConfig, path) -> Path:
    """In-plane positions and the force into the board vs time (Fig. 7): the two path
    coordinates against their references [m], and the true and estimated force into the
    board (along ``-contact_normal``) against its reference [N]; the ``settle_s`` time
    marked. The force panel is scaled to the values from ``settle_s`` on (a touch transient
    before it is named, not drawn to scale)."""
    check_log(log, ("t", "tool_pos", "pos_ref", "F_true", "F_est", "F_ref", "contact_normal"))
    B, names = plane_axes(log)
    d, d_name = force_direction(log, cfg)
    t = np.asarray(log["t"], dtype=float)
    p = np.asarray(log["tool_pos"], dtype=float) @ B.T
    pr = np.asarray(log["pos_ref"], dtype=float) @ B.T

    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.0), sharex=True, layout="constrained")
    for k, (ax, name) in enumerate(zip(axes[:2], names, strict=True)):
        ax.plot(t, pr[:, k], "k--", lw=1.2, label="reference")
        ax.plot(t, p[:, k], color="tab:blue", lw=1.4, label="tool")
        ax.set_ylabel(f"{name} [m]")
    ax = axes[2]
    _plot_force_1k(ax, log, d)
    F_ref = force_along(log["F_ref"], d)
    F_est = force_along(log["F_est"], d)
    F_true = force_along(log["F_true"], d)
    ax.plot(t, F_ref, "k--", lw=1.2, label="reference")
    ax.plot(t, F_est, color="tab:orange", lw=1.0, alpha=0.8, label="estimate (observer)")
    ax.plot(t, F_true, color="tab:blue", lw=1.4, label="true contact force")
    _scale_to_window(ax, t, (F_ref, F_est, F_true), cfg.metrics.settle_s, "N",
                     peaks=_force_1k(log, d))
    ax.set_ylabel(f"force $F_{{{d_name}}}$ [N]")
    ax.set_xlabel("time t [s]")
    for k, ax in enumerate(axes):
        if t[0] <= cfg.metrics.settle_s <= t[-1]:
            ax.axvline(cfg.metrics.settle_s, color="0.5", lw=1.0, ls="-.")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right" if k < 2 else "best", fontsize=8)
    axes[0].set_xlim(t[0], t[-1])
    axes[0].set_title(f"{cfg.name}: positions and force (metrics from t = "
                      f"{cfg.metrics.settle_s:g} s, dash-dot)")
    return _save(fig, path)


def plot_solve_times(log, path, name: str | None = None) -> Path:
    """MPC solve time and whole controller step time per step [ms] vs time, with the median,
    the 99th percentile, the fallback steps, and a histogram of the solve times; both on a
    log scale (log-spaced bins), so the bulk near the median and the rare slow steps both
    show. ``name``: the scenario, in the title."""
    check_log(log, ("t", "solve_ms", "step_ms", "fallback"))
    t = np.asarray(log["t"], dtype=float)
    s = np.asarray(log["solve_ms"], dtype=float)
    st = np.asarray(log["step_ms"], dtype=float)
    fb = np.asarray(log["fallback"], dtype=bool)
    ok = np.isfinite(s) & (s > 0)

    fig, (ax, axh) = plt.subplots(1, 2, figsize=(9.0, 3.6), width_ratios=(3, 1),
                                  sharey=True, layout="constrained")
    ax.plot(t, st, color="0.6", lw=0.8, label="controller step")
    ax.plot(t, s, color="tab:blue", lw=0.9, label="MPC solve")
    if np.any(ok):
        med, p99 = np.median(s[ok]), np.percentile(s[ok], 99)
        ax.axhline(med, color="tab:green", ls="--", lw=1.0, label=f"median {med:.3f} ms")
        ax.axhline(p99, color="tab:red", ls=":", lw=1.0, label=f"p99 {p99:.3f} ms")
        both = np.concatenate([s[ok], st[np.isfinite(st) & (st > 0)]])
        lo, hi = float(np.min(both)), float(np.max(both))
        hi = max(hi, lo * 1.5)
        axh.hist(s[ok], bins=np.geomspace(lo, hi, 50), color="tab:blue",
                 orientation="horizontal")
        ax.set_yscale("log")
        ax.set_ylim(lo / 1.2, hi * 1.2)
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())
        axh.set_xscale("log")
        axh.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    if np.any(fb):
        y = np.where(np.isfinite(s[fb]) & (s[fb] > 0), s[fb], np.median(s[ok]) if np.any(ok)
                     else 1.0)
        ax.plot(t[fb], y, "x", color="tab:red", label=f"fallback ({int(fb.sum())})")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("time per step [ms] (log)")
    ax.set_title(f"{name + ': ' if name else ''}MPC computation time per 10 ms step")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, ncols=2)
    axh.set_xlabel("steps (log)")
    axh.set_title("solve times", fontsize=9)
    axh.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def plot_run(log, cfg: ScenarioConfig, out_dir) -> dict[str, Path]:
    """Every figure for the run's kind into ``out_dir``; return figure name -> path.

    Force scenarios: ``force.png``; chalk: ``chalk_path.png`` and ``chalk_series.png``; all:
    ``solve_times.png``.
    """
    out_dir = Path(out_dir)
    figs: dict[str, Path] = {}
    if cfg.reference.kind == "lissajous":
        figs["chalk_path"] = plot_chalk_path(log, cfg, out_dir / "chalk_path.png")
        figs["chalk_series"] = plot_chalk_series(log, cfg, out_dir / "chalk_series.png")
    else:
        figs["force"] = plot_force(log, cfg, out_dir / "force.png")
    figs["solve_times"] = plot_solve_times(log, out_dir / "solve_times.png", cfg.name)
    return figs
