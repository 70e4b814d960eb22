"""Time one MPC step of the solver on a synthetic problem of the paper's size.

26 states, 7 inputs, n_hor = 30, T = 0.3 s, dt = 10 ms, 4 gradient + 1 multiplier iteration,
16 inequality constraints (see solver_problem_synthetic.py). Reports median, p99 and worst of
the compiled call alone (``step_raw``) and of the full ``step()`` (validation + result object),
their difference being the Python wrapper's overhead; and the cost of one f evaluation.

    /tmp/venv/bin/python benchmarks/solver_step.py [--steps 3000] [--startup]

``--startup`` also measures, in fresh processes, the first compile (empty caches) and a second
process start (Solver construction + first step, caches warm).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import solver_problem_synthetic as syn  # noqa: E402
from mpic.solver import Solver, SolverOptions, check_derivatives  # noqa: E402

STARTUP_SNIPPET = """
import sys, time
t0 = time.perf_counter()
sys.path.insert(0, {bench!r})
import numpy as np
import solver_problem_synthetic as syn
from mpic.solver import Solver, SolverOptions
s = Solver(syn.problem(), SolverOptions(horizon=0.3, dt=0.01, n_hor=30, max_grad_iter=4,
           u_min=(-2.0,) * 7, u_max=(2.0,) * 7))
s.step(np.zeros(26), np.zeros((30, syn.NP)))
print(time.perf_counter() - t0)
"""


def stats(name: str, samples: np.ndarray) -> None:
    us = samples * 1e6
    print(f"{name:<28s} median {np.median(us):8.1f} us   p99 {np.percentile(us, 99):8.1f} us"
          f"   worst {np.max(us):8.1f} us   (n={len(us)})")


def startup() -> None:
    bench = str(Path(__file__).parent)
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, MPIC_CACHE_DIR=str(Path(tmp) / "mpic"),
                   NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        code = STARTUP_SNIPPET.format(bench=bench)
        for label in ("first process (cold compile)", "second process (cached)",
                      "third process (cached)"):
            t = time.perf_counter()
            out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                 capture_output=True, text=True).stdout.strip()
            wall = time.perf_counter() - t
            print(f"{label:<30s} import+build+first step {float(out):6.2f} s  "
                  f"(process wall {wall:5.2f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--startup", action="store_true")
    args = ap.parse_args()

    pb = syn.problem()
    rng = np.random.default_rng(0)
    x0 = np.zeros(syn.NX)
    x0[:7] = rng.uniform(-0.5, 0.5, 7)
    x0[7:14] = x0[:7]
    rep = check_derivatives(pb, x0 + 0.1 * rng.standard_normal(26), rng.standard_normal(7),
                            rng.standard_normal(syn.NP))
    print(f"derivative check of the synthetic problem: worst error {rep.worst:.1e}")

    opt = SolverOptions(horizon=0.3, dt=0.01, n_hor=30, max_grad_iter=4, max_mult_iter=1,
                        u_min=(-2.0,) * 7, u_max=(2.0,) * 7)
    t = time.perf_counter()
    solver = Solver(pb, opt)
    P = np.zeros((30, syn.NP))
    P[:, :7] = x0[:7] + 0.3
    P[:, 7:13] = [0, 0, -2.0, 0, 0, 0]
    solver.step(x0, P)
    print(f"build + first step in this process: {time.perf_counter() - t:.2f} s")

    # f alone (the model's share)
    out, w = np.zeros(26), np.zeros(syn.NW)
    u = np.zeros(7)
    syn.f(out, 0.0, x0, u, P[0], pb.constants, pb.int_constants, w)
    n = 20000
    t = time.perf_counter()
    for _ in range(n):
        syn.f(out, 0.0, x0, u, P[0], pb.constants, pb.int_constants, w)
    per_call = (time.perf_counter() - t) / n * 1e6
    print(f"one f call from Python (incl. dispatch): {per_call:.2f} us")

    def run(kind: str, steps: int) -> np.ndarray:
        solver.reset()
        x = x0.copy()
        times = np.empty(steps)
        for k in range(steps):
            t = time.perf_counter()
            if kind == "raw":
                solver.step_raw(x, P, 0.0)
                xnext = solver.workspace.xnext
            else:
                xnext = solver.step(x, P).xnext
            times[k] = time.perf_counter() - t
            x = xnext + 1e-4 * np.sin(k)  # closed loop on the prediction, small disturbance
            if k % 500 == 499:  # reference change
                P[:, :7] = x0[:7] + 0.3 * np.cos(k)
        return times

    run("raw", 300)  # warm-up
    raw = run("raw", args.steps)
    full = run("full", args.steps)
    print("synthetic OCP: nx=26, nu=7, n_hor=30, 4 grad + 1 mult iterations, nh=16")
    stats("compiled step (step_raw)", raw)
    stats("full step() incl. wrapper", full)
    overhead = (np.median(full) - np.median(raw)) * 1e6
    print(f"wrapper overhead (median difference): {overhead:.1f} us")
    res = solver.step(x0, P)
    print(f"last status {res.status!r}, cost {res.cost:.4g}")
    if args.startup:
        startup()


if __name__ == "__main__":
    main()
