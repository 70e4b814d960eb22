"""Can the Gauss-Newton step with the input-rate weight be the default (issue 11)? Every
scenario's acceptance bounds and solve times, GRAMPC's gradient step (today's default) against
``mpc.step_method = "gauss_newton"`` with ``mpc.w_du = W`` on every joint, and the fault matrix
with each.

For each method and each (scenario, variant) of :func:`mpic.scenarios.bounds.cases` (the
paper's five, force-tilted at 5 / 10 / 15 deg, the other arms' three), one full closed-loop run
(the registered config, only ``mpc.step_method`` and ``mpc.w_du`` replaced): every bound's
value and status, solve_ms median / p99 / max, and the percentage of MPC steps whose
Gauss-Newton iterations rebuilt the model (``Solver.last_rebuilds``; load-independent: a
rebuilding step costs ~1.2 ms on a quiet machine, a kept model ~0.25 ms, so it sets the p99).
``--faults``: the full fault matrix (``mpic faults``) with every registered scenario switched
to each method (the configs the matrix would run if that were the default).

    MPIC_CACHE_DIR=... python benchmarks/gn_default_study.py [--weights 0.003,0.01,0.03,0.1]
        [--cases chalk,force-foam] [--faults] [--out DIR]

Runs one at a time; prints markdown tables and writes ``results.json`` to ``--out`` (default
mpic-out/gn_default). Wall-clock figures depend on the machine's load (printed beside them).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import time
from pathlib import Path

import numpy as np

from mpic.scenarios import faults, registry, runner
from mpic.scenarios.bench import StepProbe
from mpic.scenarios.bounds import bounds_of, cases, evaluate_bounds
from mpic.scenarios.config import apply_overrides
from mpic.scenarios.metrics import compute_metrics

GRADIENT = "gradient"


def method_config(cfg, method: str):
    """``cfg`` with the method's ``mpc.step_method`` and ``mpc.w_du``: ``"gradient"`` is the
    config as registered; ``"gn W"`` Gauss-Newton with ``w_du = W`` on every joint."""
    if method == GRADIENT:
        return cfg
    w = float(method.split()[1])
    n = runner.build_chain(cfg).n
    return dataclasses.replace(cfg, mpc=dataclasses.replace(
        cfg.mpc, step_method="gauss_newton", w_du=(w,) * n))


def _load() -> str:
    return "load {:.1f} {:.1f} {:.1f}".format(*os.getloadavg())


def run_case(name: str, variant, method: str) -> dict:
    """One closed-loop run: its bounds' values and statuses, timings and rebuilds."""
    cfg = method_config(apply_overrides(registry.SCENARIOS[name](),
                                        [f"{k}={v!r}" for k, v in variant]), method)
    probe = StepProbe()
    log = runner.simulate(cfg, faults=probe)
    m = compute_metrics(log, cfg)
    st = log["solve_ms"]
    return {
        "metrics": {k: v for k, v in m.items() if isinstance(v, int | float | type(None))},
        "rebuild_steps_pct": float(100.0 * np.mean(np.asarray(probe.rebuilds) > 0)),
        "solve_ms": [float(np.median(st)), float(np.percentile(st, 99)), float(np.max(st))],
        "load": _load(),
    }


def case_id(name: str, variant) -> str:
    return name + "".join(f"@{k.rsplit('.', 1)[-1]}={v:g}" for k, v in variant)


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def bound_table(results: dict, methods: list[str]) -> list[str]:
    """One row per (case, bound): each method's value and whether it is met."""
    lines = ["| case | bound | " + " | ".join(methods) + " |",
             "|---|---|" + "---|" * len(methods)]
    for cid, (name, _variant) in results["cases"].items():
        metrics = {m: results["runs"][m][cid]["metrics"] for m in methods}
        for b in bounds_of(name):
            cells = []
            for m in methods:
                needed = {n: results["runs"][m][case_id(n, ())]["metrics"] for n in b.needs}
                (r,) = evaluate_bounds({**needed, name: metrics[m]}, bounds=(b,))
                cells.append(f"{_fmt(r.value)} {'' if r.met else '**not met**'}".strip())
            lines.append(f"| {cid} | {b.text} | " + " | ".join(cells) + " |")
        cells = []
        for m in methods:
            run = results["runs"][m][cid]
            med, p99, mx = run["solve_ms"]
            cells.append(f"{med:.3g} / {p99:.3g} / {mx:.3g} ms; rebuilds "
                         f"{run['rebuild_steps_pct']:.0f} % ({run['load']})")
        lines.append(f"| {cid} | solve median / p99 / max | " + " | ".join(cells) + " |")
    return lines


def fault_matrix(method: str) -> dict:
    """The full fault matrix with every registered scenario run with ``method``."""
    saved = dict(registry.SCENARIOS)
    try:
        for name, factory in saved.items():
            registry.SCENARIOS[name] = lambda f=factory: method_config(f(), method)
        res = faults.run_matrix(faults.default_cases())
    finally:
        registry.SCENARIOS.clear()
        registry.SCENARIOS.update(saved)
    return {r.case.id: {"passed": r.passed,
                        "failed": [k for k, c in r.criteria.items() if not c.passed]}
            for r in res}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--weights", default="0.01", help="Gauss-Newton's w_du values")
    ap.add_argument("--cases", default="", help="scenario names (default: every case)")
    ap.add_argument("--faults", action="store_true", help="also the full fault matrix")
    ap.add_argument("--out", type=Path, default=Path("mpic-out/gn_default"))
    a = ap.parse_args()
    logging.getLogger("mpic").setLevel(logging.ERROR)  # the runs' fallbacks are counted
    a.out.mkdir(parents=True, exist_ok=True)
    methods = [GRADIENT] + [f"gn {float(w):g}" for w in a.weights.split(",") if w]
    wanted = {n for n in a.cases.split(",") if n}
    todo = [(n, v) for n, v in cases() if not wanted or n in wanted]
    # force-rigid-wrong's bound reads force-rigid's run
    if any(n == "force-rigid-wrong" for n, _ in todo) and ("force-rigid", ()) not in todo:
        todo.insert(0, ("force-rigid", ()))
    results = {"cases": {case_id(n, v): (n, v) for n, v in todo},
               "runs": {m: {} for m in methods}, "faults": {}}
    t0 = time.perf_counter()
    for m in methods:
        for n, v in todo:
            results["runs"][m][case_id(n, v)] = run_case(n, v, m)
            print(f"{m} {case_id(n, v)} ({time.perf_counter() - t0:.0f} s)", flush=True)
        if a.faults:
            results["faults"][m] = fault_matrix(m)
        (a.out / "results.json").write_text(json.dumps(results, indent=1))
    print("\n".join(bound_table(results, methods)))
    for m, res in results["faults"].items():
        failed = {cid: r["failed"] for cid, r in res.items() if not r["passed"]}
        print(f"\nfaults, {m}: {len(res) - len(failed)}/{len(res)} passed; failed: {failed}")


if __name__ == "__main__":
    main()
