"""Closed-loop effect of the input-rate term (``mpc.w_du``, :class:`mpic.ocp.terms.InputRate`)
against the gradient iterations per MPC step.

For each scenario, each number of gradient iterations (default 1, 2, 4, 8, 20) and each
input-rate weight (per joint, the same on every joint; default 0, 3e-3, 1e-2 s^3/rad^2), one
full closed-loop run (the registered config with ``mpc.max_grad_iter`` and ``mpc.w_du``
replaced; ``--free`` sets ``mpc.du_free_scale``): path rms, contact lost, peak force at 1 kHz,
fallbacks, and how many 10 ms targets the 1 kHz command stream could not reach in time
(``stream_limited``) -- the count of plans the stream could not follow.

    MPIC_CACHE_DIR=... python benchmarks/input_rate_study.py [--scenarios chalk]
        [--iters 1,2,4,8,20] [--weights 0,3e-3,1e-2] [--free 0] [--out DIR]

Prints a markdown table and writes ``results.json`` to ``--out`` (default
mpic-out/input_rate). The closed loop is sensitive to the last bit at few iterations (issue
11: a 1e-15 relative perturbation spreads chalk's 4-iteration rms by ~0.14 mm std), so
differences of a few tenths of a millimetre there are within the loop's own rounding spread.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
from pathlib import Path

from mpic.scenarios import registry, runner
from mpic.scenarios.metrics import compute_metrics

KEYS = ("position_rms_mm", "position_max_mm", "contact_lost_s", "force_peak_N", "fallbacks",
        "stream_limited", "overshoot_pct", "steady_state_error_N", "settle_time_s")


def run(name: str, iters: int, w_du: float, free: float) -> dict:
    cfg = registry.SCENARIOS[name]()
    n = 7 if cfg.mpc.w_q is None else len(cfg.mpc.w_q)
    cfg = dataclasses.replace(cfg, mpc=dataclasses.replace(
        cfg.mpc, max_grad_iter=iters, w_du=None if w_du == 0 else (w_du,) * n,
        du_free_scale=free))
    m = compute_metrics(runner.simulate(cfg), cfg)
    return {k: m[k] for k in KEYS if k in m}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="chalk")
    ap.add_argument("--iters", default="1,2,4,8,20")
    ap.add_argument("--weights", default="0,3e-3,1e-2")
    ap.add_argument("--free", type=float, default=0.0)
    ap.add_argument("--out", type=Path, default=Path("mpic-out/input_rate"))
    a = ap.parse_args()
    logging.getLogger("mpic").setLevel(logging.ERROR)
    rows = []
    for name in a.scenarios.split(","):
        for it in (int(v) for v in a.iters.split(",")):
            for w in (float(v) for v in a.weights.split(",")):
                r = run(name, it, w, a.free)
                rows.append({"scenario": name, "iters": it, "w_du": w, **r})
                print(json.dumps(rows[-1]), flush=True)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "results.json").write_text(json.dumps(rows, indent=1))
    cols = [k for k in KEYS if any(k in r for r in rows)]
    print("\n| scenario | iters | w_du | " + " | ".join(cols) + " |")
    print("|---|---|---|" + "---|" * len(cols))
    for r in rows:
        vals = " | ".join(f"{r[k]:.4g}" if k in r else "" for k in cols)
        print(f"| {r['scenario']} | {r['iters']} | {r['w_du']:g} | {vals} |")


if __name__ == "__main__":
    main()
