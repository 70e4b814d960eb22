"""``mpic bench``: the controller step's timing on the paper's chalk problem (Table I).

Runs the chalk scenario's closed loop on the simulated plant (N_hor = 30, T = 0.3 s, 4 gradient
+ 1 multiplier iterations, joint-limit and force-box constraints) and times every MPC step: the
compiled solver call (``solve_ms``) and the whole controller step (``step_ms``: measurement
checks, K̄, references on the grid, the solve and the safety limits). Medians and p99 are the
numbers to judge by on a shared machine; the maximum includes the machine's own pauses.

Both iterations are timed, one after the other in the same process: the scenario's own
(``mpc.step_method``, GRAMPC's gradient step, the top-level figures) and each other one of
:data:`STEP_METHODS` (the Gauss-Newton step with the input-rate weight it needs,
:data:`GAUSS_NEWTON_W_DU`), under ``step_methods``, so the comparison with GRAMPC can be rerun for
either. A Gauss-Newton step costs ~0.25 ms with a kept model and ~1.2 ms where it rebuilds it:
``rebuild_steps_pct`` (load-independent) says how often.
"""

from __future__ import annotations

import json
import math
import platform
from dataclasses import replace
from pathlib import Path

import numpy as np

from mpic.ocp.layout import OcpLayout
from mpic.scenarios.kernel_timing import kernel_breakdown
from mpic.scenarios.registry import chalk
from mpic.scenarios.runner import build_chain, simulate

#: The input-rate weight [s^3/rad^2, every joint] the Gauss-Newton step is run with: without
#: it its converged plans outrun the 1 kHz stream (benchmarks/convergence_study.md,
#: benchmarks/gn_default_study.md).
GAUSS_NEWTON_W_DU = 0.01
#: The iterations ``mpic bench`` times (``mpc.step_method``).
STEP_METHODS = ("gradient", "gauss_newton")


def bench_config(steps: int, step_method: str | None = None):
    """The timed problem: the chalk scenario (Table I) with the force box 0 <= F_x <= 20 N, run
    for ``steps`` MPC steps; ``step_method`` (None: the scenario's) ``"gauss_newton"`` also
    sets ``mpc.w_du`` to :data:`GAUSS_NEWTON_W_DU` on every joint, ``"gradient"`` leaves the
    scenario's ``w_du``."""
    cfg = chalk()
    inf = math.inf
    mpc = replace(cfg.mpc, F_min=(0.0, -inf, -inf, -inf, -inf, -inf),
                  F_max=(20.0, inf, inf, inf, inf, inf))
    if step_method is not None and step_method not in STEP_METHODS:
        raise ValueError(f"step_method: expected one of {', '.join(STEP_METHODS)} or None, "
                         f"got {step_method!r}")
    if step_method == "gauss_newton" and mpc.step_method != "gauss_newton":
        n = build_chain(cfg).n
        mpc = replace(mpc, step_method=step_method, w_du=(GAUSS_NEWTON_W_DU,) * n)
    elif step_method is not None:
        mpc = replace(mpc, step_method=step_method)
    return replace(cfg, duration=steps * cfg.mpc.dt, mpc=mpc)


class StepProbe:
    """Keeps the closed loop's setup (the :func:`~mpic.scenarios.runner.simulate` fault-injector
    hooks, injecting nothing), so the kernels can be timed at the run's last solved grid, and
    counts each step's Gauss-Newton rebuilds (:attr:`~mpic.solver.Solver.last_rebuilds`)."""

    def __init__(self):
        self.setup = None
        self.rebuilds: list[int] = []

    def controller_kw(self) -> dict:
        return {}

    def attach(self, setup) -> None:
        self.setup = setup

    def sense(self, k, t, q, dq, F):
        return t, q, dq, F

    def act(self, k, plant) -> None:  # after step k's solve: its Gauss-Newton rebuilds
        self.rebuilds.append(self.setup.mpc.solver.last_rebuilds)


def _timings(solve: np.ndarray, step: np.ndarray, dt_s: float) -> dict:
    return {
        "solve_ms_median": float(np.median(solve)),
        "solve_ms_p99": float(np.percentile(solve, 99)),
        "solve_ms_max": float(np.max(solve)),
        "step_ms_median": float(np.median(step)),
        "step_ms_p99": float(np.percentile(step, 99)),
        "step_ms_max": float(np.max(step)),
        "deadline_overruns": int(np.sum(solve > dt_s * 1e3)),
    }


def _timed(cfg, progress) -> tuple[dict, StepProbe]:
    """One closed-loop run of ``cfg``: its timings, fallbacks and Gauss-Newton rebuilds."""
    probe = StepProbe()
    log = simulate(cfg, progress, faults=probe)
    solve, step = log["solve_ms"], log["step_ms"]
    out = _timings(solve, step, cfg.mpc.dt)
    out["fallbacks"] = int(np.sum(log["fallback"]))
    out.update(rebuild_stats(solve, probe.rebuilds, cfg.mpc.step_method == "gauss_newton"))
    return out, probe


def rebuild_stats(solve_ms, rebuilds, gauss_newton: bool) -> dict:
    """``rebuild_steps_pct``: the share [%] of the steps that solved (``solve_ms`` > 0) whose
    solve rebuilt the Gauss-Newton model (``rebuilds`` > 0, per step); with ``gauss_newton``
    also ``solve_ms_median_kept_model`` / ``solve_ms_median_rebuilt`` (None without such a
    step). A fallback, hold or back-off step runs no solve (0 ms) and leaves the solver's
    ``last_rebuilds`` at the previous solve's count: it is in neither population."""
    solve = np.asarray(solve_ms, dtype=float)
    solved = solve > 0.0
    rebuilt = solved & (np.asarray(rebuilds) > 0)
    out = {"rebuild_steps_pct": (float(100.0 * np.sum(rebuilt) / np.sum(solved))
                                 if np.any(solved) else None)}
    if gauss_newton:  # the two populations of its solve times
        for key, sel in (("kept_model", solved & ~rebuilt), ("rebuilt", rebuilt)):
            out[f"solve_ms_median_{key}"] = (float(np.median(solve[sel])) if np.any(sel)
                                            else None)
    return out


def run_bench(steps: int = 2000, json_path=None, progress=None, kernels: bool = True,
              methods=STEP_METHODS) -> dict:
    """Time ``steps`` closed-loop MPC steps of the chalk problem for each of ``methods``
    (``mpc.step_method`` values; the scenario's own first, the others after it, the same
    process); optionally write JSON.

    ``progress``: called as ``progress(t, duration)`` [s simulated, all methods' runs in
    turn] after each step (see :func:`~mpic.scenarios.runner.simulate`). ``kernels``: also
    time each OCP kernel at the scenario's own run's last solved grid
    (:func:`~mpic.scenarios.kernel_timing.kernel_breakdown`, a few seconds; its calls per step
    are the gradient iteration's). The scenarios and this benchmark share one compiled
    solver (neither the force box, the step method nor the state dimension is compiled into
    it).

    Returns
    -------
    dict
        The scenario's own method's ``solve_ms_median``, ``solve_ms_p99``, ``solve_ms_max``,
        ``step_ms_median``, ``step_ms_p99``, ``step_ms_max``, ``deadline_overruns`` (steps
        whose solve exceeded the MPC period), ``fallbacks``; ``steps``, ``settings``;
        ``step_methods``: per method those and ``rebuild_steps_pct`` (steps whose
        Gauss-Newton iterations rebuilt the model, %), for Gauss-Newton also
        ``solve_ms_median_kept_model`` / ``solve_ms_median_rebuilt``; (``kernels``)
        ``kernels``: per kernel ``ns_median``, ``ns_p99``, ``calls_per_step``,
        ``us_per_step``.
    """
    if not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps: expected an integer >= 1, got {steps!r}")
    cfg = bench_config(steps)
    own = cfg.mpc.step_method
    if set(methods) - set(STEP_METHODS) or own not in methods:
        raise ValueError(f"methods: expected a subset of {STEP_METHODS} with the scenario's "
                         f"{own!r}, got {methods!r}")
    order = [own] + [m for m in STEP_METHODS if m in methods and m != own]
    total = len(order) * cfg.duration
    per_method, probe = {}, None
    for i, method in enumerate(order):
        offset = i * cfg.duration
        shown = (None if progress is None
                 else lambda t, _d, offset=offset: progress(offset + t, total))
        per_method[method], p = _timed(bench_config(steps, method), shown)
        probe = p if method == own else probe
    m = cfg.mpc
    n = build_chain(cfg).n
    lagged = cfg.model.lag_s is None or cfg.model.lag_s > 0  # the robot model's velocity block
    layout = OcpLayout(n, 0, lag=lagged)
    first = per_method[own]
    out = {k: first[k] for k in ("solve_ms_median", "solve_ms_p99", "solve_ms_max",
                                 "step_ms_median", "step_ms_p99", "step_ms_max",
                                 "deadline_overruns", "fallbacks")}
    out.update({
        "steps": steps,
        "settings": {
            "problem": "chalk (Table I weights), joint limits and 0 <= F_x <= 20 N",
            "horizon_s": m.horizon, "n_hor": m.n_hor, "max_grad_iter": m.max_grad_iter,
            "max_mult_iter": m.max_mult_iter, "dt_s": m.dt, "nx": layout.nx, "nu": layout.nu,
            "step_method": own, "gauss_newton_w_du": GAUSS_NEWTON_W_DU,
            "machine": f"{platform.machine()}, {platform.python_implementation()} "
                       f"{platform.python_version()}",
        },
        "step_methods": per_method,
    })
    if kernels:
        out["kernels"] = kernel_breakdown(probe.setup.mpc)
    if json_path is not None:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(out, indent=2) + "\n")
    return out
