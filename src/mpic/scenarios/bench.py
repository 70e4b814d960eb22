"""``mpic bench``: the controller step's timing on the paper's chalk problem (Table I).

Runs the chalk scenario's closed loop on the simulated plant (N_hor = 30, T = 0.3 s, 4 gradient
+ 1 multiplier iterations, joint-limit and force-box constraints) and times every MPC step: the
compiled solver call (``solve_ms``) and the whole controller step (``step_ms``: measurement
checks, K̄, references on the grid, the solve and the safety limits). Medians and p99 are the
numbers to judge by on a shared machine; the maximum includes the machine's own pauses.
"""

from __future__ import annotations

import json
import math
import platform
from dataclasses import replace
from pathlib import Path

import numpy as np

from mpic.ocp.layout import OcpLayout
from mpic.scenarios.registry import chalk
from mpic.scenarios.runner import build_chain, simulate


def bench_config(steps: int):
    """The timed problem: the chalk scenario (Table I) with the force box 0 <= F_x <= 20 N, run
    for ``steps`` MPC steps."""
    cfg = chalk()
    inf = math.inf
    return replace(cfg, duration=steps * cfg.mpc.dt,
                   mpc=replace(cfg.mpc, F_min=(0.0, -inf, -inf, -inf, -inf, -inf),
                               F_max=(20.0, inf, inf, inf, inf, inf)))


def run_bench(steps: int = 2000, json_path=None, progress=None) -> dict:
    """Time ``steps`` closed-loop MPC steps of the chalk problem; optionally write JSON.

    ``progress``: called as ``progress(t, duration)`` [s simulated] after each step (see
    :func:`~mpic.scenarios.runner.simulate`). The scenarios and this benchmark share one
    compiled solver (neither the force box nor the state dimension is compiled into it).

    Returns
    -------
    dict
        ``solve_ms_median``, ``solve_ms_p99``, ``solve_ms_max``, ``step_ms_median``,
        ``step_ms_p99``, ``step_ms_max``, ``deadline_overruns`` (steps whose solve exceeded the
        MPC period), ``steps`` and ``settings``.
    """
    if not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps: expected an integer >= 1, got {steps!r}")
    cfg = bench_config(steps)
    log = simulate(cfg, progress)
    solve, step = log["solve_ms"], log["step_ms"]
    m = cfg.mpc
    n = build_chain(cfg).n
    lagged = cfg.model.lag_s is None or cfg.model.lag_s > 0  # the robot model's velocity block
    layout = OcpLayout(n, 0, lag=lagged)
    out = {
        "solve_ms_median": float(np.median(solve)),
        "solve_ms_p99": float(np.percentile(solve, 99)),
        "solve_ms_max": float(np.max(solve)),
        "step_ms_median": float(np.median(step)),
        "step_ms_p99": float(np.percentile(step, 99)),
        "step_ms_max": float(np.max(step)),
        "deadline_overruns": int(np.sum(solve > m.dt * 1e3)),
        "fallbacks": int(np.sum(log["fallback"])),
        "steps": int(solve.shape[0]),
        "settings": {
            "problem": "chalk (Table I weights), joint limits and 0 <= F_x <= 20 N",
            "horizon_s": m.horizon, "n_hor": m.n_hor, "max_grad_iter": m.max_grad_iter,
            "max_mult_iter": m.max_mult_iter, "dt_s": m.dt, "nx": layout.nx, "nu": layout.nu,
            "machine": f"{platform.machine()}, {platform.python_implementation()} "
                       f"{platform.python_version()}",
        },
    }
    if json_path is not None:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(out, indent=2) + "\n")
    return out
