"""Convergence of the MPC solver per iteration on the interaction OCP (chalk and foam problems).

GRAMPC's default iteration (explicit2 Barzilai-Borwein gradient step) against the alternatives
the solver offers -- explicit1, the adaptive line search, the input scaling
(``SolverOptions.input_scale``, GRAMPC's uScale) set from a diagonal Gauss-Newton estimate, and
the Gauss-Newton step by a Riccati recursion (``StepMethod.GAUSS_NEWTON``) -- on solver calls
captured from the default closed loop. Everything runs the compiled step.

1. Per iteration (open loop): from each captured call's warm start, the augmented cost minus
   the best cost found (``--ref-iter`` iterations of every method) and the gradient norm after
   k = 1 .. ``--iters`` gradient iterations; plot ``convergence.png``.
2. Why: the reduced Hessian ∂²J_aug/∂u² of each captured call by central differences of the
   exact gradient, its condition number, and that after the preconditioners one could build:
   Jacobi (the diagonal Gauss-Newton / input scaling), exact nu x nu blocks per grid point,
   exact N x N blocks per input.
3. Closed loop: chalk path rms, lost contact and peak force against the gradient iterations per
   step (1, 2, 4, 8, 20), for GRAMPC's default, the scaled iteration and Gauss-Newton.
4. Sensitivity: the chalk run with the measured wrench perturbed by 1e-9 N in a random direction
   (``--seeds`` seeds): the spread of position_rms_mm.

    MPIC_CACHE_DIR=... python benchmarks/convergence_study.py [--out DIR] [--quick]

Writes ``results.json`` and ``convergence.png`` to ``--out`` (default mpic-out/convergence)
and prints the tables as markdown.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import time
from pathlib import Path

import numpy as np

from mpic.scenarios import registry, runner
from mpic.scenarios.metrics import compute_metrics
from mpic.solver import LineSearchType, StepMethod
from mpic.solver import _layout as L
from mpic.solver import solver as solver_module

SCENARIOS = {"chalk": registry.chalk, "force-foam": registry.force_foam,
             "force-rigid": registry.force_rigid}
#: MPC steps whose solver calls are captured: chalk in contact while drawing (3, 8, 15 s),
#: foam just after contact and settled (0.6 s, 1.5 s).
CAPTURE = {"chalk": (300, 800, 1500), "force-foam": (60, 150)}


def config(name: str, iters: int | None = None, step_method: str = "gradient"):
    cfg = SCENARIOS[name]()
    if iters is not None:
        cfg = dataclasses.replace(cfg, mpc=dataclasses.replace(cfg.mpc, max_grad_iter=iters))
    if step_method != cfg.mpc.step_method:
        cfg = dataclasses.replace(cfg, mpc=dataclasses.replace(cfg.mpc, step_method=step_method))
    return cfg


def capture(name: str, steps) -> tuple[list[dict], object]:
    """Run the default closed loop; record (x_k, P, t, workspace) before the given calls."""
    rec, count = [], [0]
    orig = solver_module.Solver.step_raw
    wanted = set(steps)

    def step_raw(self, x_k, P, t0=0.0):
        if count[0] in wanted:
            rec.append({"k": count[0], "x": x_k.copy(), "P": P.copy(), "t": float(t0),
                        "ws": self._ws.copy(), "ist": self._ist.copy(),
                        "c": self._c.copy(), "ci": self._ci.copy()})
        count[0] += 1
        return orig(self, x_k, P, t0)

    solver_module.Solver.step_raw = step_raw
    try:
        runner.simulate(config(name))
    finally:
        solver_module.Solver.step_raw = orig
    return rec, runner.build(config(name)).mpc.solver


def with_options(solver, **kw):
    """A solver on the same problem with changed options (its own workspace)."""
    opts = dataclasses.replace(solver.options, **kw)
    return solver_module.Solver(solver.problem, opts)


def restore(s, r) -> None:
    """Put the captured workspace, integer state and problem constants into ``s`` (keeping
    ``s``'s own input scaling). The constants (the force model's K, the lead) are written in
    place: the kernels hold these very arrays, and a fresh ``runner.build`` warm-up leaves
    K = 0 in them, which would replay the calls without the force dynamics."""
    s._ws[:] = r["ws"]
    s._ist[:] = r["ist"]
    s._c[:] = r["c"]
    s._ci[:] = r["ci"]
    scale = s.options.input_scale
    s.workspace.u_scale[:] = 1.0 if scale is None else scale


def preshift(s, r) -> dict:
    """The captured call with the step's shift by dt already applied (the kernel's own shift
    of u, the previous iterate and gradient, and the path multipliers), marked as not to be
    shifted again: every method and every evaluation starts from the same warm start and
    multipliers."""
    restore(s, r)
    ws, k = s.workspace, s._kern
    sh = s.options.dt / s.options.grid_step
    nha = int(s._iopt[L.IO_NH_ACTIVE])
    for A, m in ((ws.u, None), (ws.u_prev, None), (ws.d_prev, None), (ws.mu_g, None),
                 (ws.c_g, None), (ws.g_prev, None), (ws.mu_h, nha), (ws.c_h, nha),
                 (ws.h_prev, nha)):
        k._shift_rows(A, sh, A.shape[1] if m is None else m)
    ist = s._ist.copy()
    ist[L.I_SOLVED] = 0
    return dict(r, ws=s._ws.copy(), ist=ist)


def cost_and_gradient(s, r, u):
    """Augmented cost and ‖∂J_aug/∂u‖ at u with the captured multipliers and penalties."""
    restore(s, r)
    _, Ja, g = s.evaluate(r["x"], r["P"], u, r["t"])
    return Ja, float(np.linalg.norm(g))


def trace(s, r, iters: int):
    """(cost, gradient norm) after k = 0 .. iters gradient iterations from the warm start (one
    compiled step per k, restarted from the captured workspace; the multiplier update after the
    loop does not enter: costs are evaluated with the captured multipliers)."""
    restore(s, r)
    out = [cost_and_gradient(s, r, s.workspace.u.copy())]
    for k in range(1, iters + 1):
        restore(s, r)
        s._iopt[L.IO["max_grad_iter"]] = k
        s.step_raw(r["x"], r["P"], r["t"])
        out.append(cost_and_gradient(s, r, s.workspace.u.copy()))
    return np.array(out)


def hessian(s, r, eps: float = 1e-6) -> np.ndarray:
    """∂²J_aug/∂u² at the warm start by central differences of the exact gradient."""
    restore(s, r)
    u0 = s.workspace.u.copy()
    N, nu = u0.shape
    H = np.zeros((N * nu, N * nu))
    for k in range(N * nu):
        e = np.zeros(N * nu)
        e[k] = eps
        restore(s, r)
        gp = s.evaluate(r["x"], r["P"], u0 + e.reshape(N, nu), r["t"])[2]
        restore(s, r)
        gm = s.evaluate(r["x"], r["P"], u0 - e.reshape(N, nu), r["t"])[2]
        H[:, k] = ((gp - gm) / (2 * eps)).ravel()
    return 0.5 * (H + H.T)


def conditioning(H: np.ndarray, N: int, nu: int) -> dict[str, float]:
    """Condition numbers of H and of M^-1/2 H M^-1/2 for block-diagonal parts M of H."""
    def kappa(M=None):
        A = H
        if M is not None:
            Li = np.linalg.inv(np.linalg.cholesky(M))
            A = Li @ H @ Li.T
        ev = np.linalg.eigvalsh(A)
        return float(ev[-1] / ev[0]) if ev[0] > 0 else float("inf")  # inf: not convex here

    per_time = np.zeros_like(H)
    for i in range(N):
        sl = slice(i * nu, (i + 1) * nu)
        per_time[sl, sl] = H[sl, sl]
    per_input = np.zeros_like(H)
    for j in range(nu):
        idx = np.arange(N) * nu + j
        per_input[np.ix_(idx, idx)] = H[np.ix_(idx, idx)]
    ev = np.linalg.eigvalsh(H)
    return {"eig_min": float(ev[0]), "eig_max": float(ev[-1]), "plain": kappa(),
            "jacobi": kappa(np.diag(np.diag(H))), "block_per_grid_point": kappa(per_time),
            "block_per_input": kappa(per_input)}


def jacobi_scale(H: np.ndarray, N: int, nu: int) -> tuple[float, ...]:
    """input_scale s_j = 1/sqrt(mean over the horizon of H's diagonal for input j), normalised
    to max 1 (the diagonal Gauss-Newton estimate, constant over the horizon)."""
    diag = np.diag(H).reshape(N, nu).mean(axis=0)
    s = 1.0 / np.sqrt(np.maximum(diag, 1e-300))
    return tuple(float(v) for v in s / s.max())


def closed_loop(name: str, iters: int, input_scale=None, perturb=None,
                step_method: str = "gradient") -> dict:
    """One closed-loop run (the scaled options through the runner's option builder);
    ``perturb`` (rng) adds a 1e-9 N random wrench to every measurement; ``step_method``:
    ``mpc.step_method``."""
    orig_opts, orig_build = runner.build_solver_options, runner.build

    def opts(*a, **kw):
        o = orig_opts(*a, **kw)
        return o if input_scale is None else dataclasses.replace(o, input_scale=input_scale)

    def build(cfg, **kw):
        st = orig_build(cfg, **kw)
        if perturb is not None:
            step = st.mpc.step

            def noisy(t, q, F, **kw2):
                d = perturb.standard_normal(6)
                return step(t, q, F + 1e-9 * d / np.linalg.norm(d), **kw2)

            st.mpc.step = noisy
        return st

    runner.build_solver_options, runner.build = opts, build
    try:
        cfg = config(name, iters, step_method)
        log = runner.simulate(cfg)
        m = compute_metrics(log, cfg)
    finally:
        runner.build_solver_options, runner.build = orig_opts, orig_build
    keys = ("position_rms_mm", "position_max_mm", "contact_lost_s", "force_peak_N",
            "force_mean_N", "fallbacks", "solve_ms_median", "overshoot_pct",
            "steady_state_error_N")
    return {k: m.get(k) for k in keys if k in m}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("mpic-out/convergence"))
    ap.add_argument("--iters", type=int, default=40, help="iterations traced per method")
    ap.add_argument("--ref-iter", type=int, default=400, help="iterations for the best cost")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--quick", action="store_true", help="one capture per problem, 3 seeds")
    args = ap.parse_args()
    logging.getLogger("mpic").setLevel(logging.ERROR)  # the runs' fallback warnings: counted
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    results: dict = {"open_loop": {}, "conditioning": {}, "closed_loop": {}, "sensitivity": {}}
    scales = {}
    for name in ("chalk", "force-foam"):
        steps = CAPTURE[name][:1] if args.quick else CAPTURE[name]
        rec, base = capture(name, steps)
        rec = [preshift(base, r) for r in rec]
        N, nu = base.options.n_hor, base.problem.nu
        H0 = hessian(base, rec[0])
        scales[name] = jacobi_scale(H0, N, nu)
        methods = {
            "explicit2 (GRAMPC default)": base,
            "explicit1": with_options(base, line_search_type=LineSearchType.EXPLICIT1),
            "adaptive": with_options(base, line_search_type=LineSearchType.ADAPTIVE),
            "explicit2 + input_scale (diag. GN)": with_options(base, input_scale=scales[name]),
            "Gauss-Newton (Riccati)": with_options(base, step_method=StepMethod.GAUSS_NEWTON),
        }
        for r in rec:
            H = H0 if r is rec[0] else hessian(base, r)
            results["conditioning"][f"{name}@{r['k']}"] = conditioning(H, N, nu)
            tr = {m: trace(s, r, args.iters) for m, s in methods.items()}
            best = min(min(float(v[:, 0].min()) for v in tr.values()),
                       min(float(trace(s, r, args.ref_iter)[-1, 0]) for s in methods.values()))
            results["open_loop"][f"{name}@{r['k']}"] = {
                "best_cost": best,
                **{m: {"cost_minus_best": (v[:, 0] - best).tolist(), "grad_norm": v[:, 1].tolist()}
                   for m, v in tr.items()}}
    for label, scaled, method in (("explicit2 (GRAMPC default)", False, "gradient"),
                                  ("explicit2 + input_scale (diag. GN)", True, "gradient"),
                                  ("Gauss-Newton (Riccati)", False, "gauss_newton")):
        sc = scales["chalk"] if scaled else None
        results["closed_loop"][label] = {it: closed_loop("chalk", it, sc, step_method=method)
                                         for it in (1, 2, 4, 8, 20)}
        # the force tasks share the foam problem's start pose and robot: its scale
        sc = scales["force-foam"] if scaled else None
        for name in ("force-foam", "force-rigid"):
            results["closed_loop"][f"{label} {name}"] = {
                it: closed_loop(name, it, sc, step_method=method) for it in (4, 20)}
    seeds = 3 if args.quick else args.seeds
    rms = [closed_loop("chalk", 4, None, np.random.default_rng(s))["position_rms_mm"]
           for s in range(seeds)]
    results["sensitivity"] = {"seeds": seeds, "position_rms_mm": rms,
                              "std_mm": float(np.std(rms)), "min_mm": float(np.min(rms)),
                              "max_mm": float(np.max(rms))}
    results["input_scale"] = scales
    results["seconds"] = time.perf_counter() - t_start
    (args.out / "results.json").write_text(json.dumps(results, indent=1))
    plot(results, args.out / "convergence.png")
    report(results)


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(results["open_loop"])
    fig, axes = plt.subplots(2, len(cases), figsize=(3.6 * len(cases), 6.4), squeeze=False)
    for c, case in enumerate(cases):
        data = results["open_loop"][case]
        for m, v in data.items():
            if m == "best_cost":
                continue
            k = np.arange(len(v["cost_minus_best"]))
            axes[0, c].semilogy(k, np.maximum(v["cost_minus_best"], 1e-16), label=m)
            axes[1, c].semilogy(k, v["grad_norm"], label=m)
        axes[0, c].axvline(4, color="0.6", lw=0.8, ls="--")
        axes[1, c].axvline(4, color="0.6", lw=0.8, ls="--")
        axes[0, c].set_title(f"{case} (step)", fontsize=9)
        axes[1, c].set_xlabel("gradient iterations")
    axes[0, 0].set_ylabel("J_aug - best J_aug")
    axes[1, 0].set_ylabel("||dJ_aug/du||")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Convergence per iteration from the closed loop's warm start "
                 "(dashed: Table I's 4 iterations)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(results: dict) -> None:
    print("\n## Open loop: J_aug - best after k iterations (warm start = k 0)\n")
    ks = (0, 1, 2, 4, 8, 20, 40)
    print("| call | method | " + " | ".join(f"k={k}" for k in ks) + " |")
    print("|---|---|" + "---|" * len(ks))
    for case, data in results["open_loop"].items():
        for m, v in data.items():
            if m == "best_cost":
                continue
            c = v["cost_minus_best"]
            print(f"| {case} | {m} | " + " | ".join(f"{c[k]:.2e}" for k in ks if k < len(c))
                  + " |")
    print("\n## Condition number of the reduced Hessian d2J_aug/du2 (and preconditioned; inf: "
          "not positive definite at that warm start)\n")
    print("| call | eig min | eig max | plain | Jacobi (diag. GN) | nu x nu per grid point "
          "| N x N per input |")
    print("|---|---|---|---|---|---|---|")
    for case, c in results["conditioning"].items():
        print(f"| {case} | {c['eig_min']:.2e} | {c['eig_max']:.2e} | {c['plain']:.2e} | "
              f"{c['jacobi']:.2e} | {c['block_per_grid_point']:.2e} | "
              f"{c['block_per_input']:.2e} |")
    print("\n## Closed loop chalk vs gradient iterations per step\n")
    print("| method | iterations | position_rms_mm | contact_lost_s | force_peak_N | "
          "solve_ms_median |")
    print("|---|---|---|---|---|---|")
    nan = float("nan")
    for label, rows in results["closed_loop"].items():
        for it, m in rows.items():
            extra = (f" ({label.split()[-1]}: overshoot {m.get('overshoot_pct', nan):.2f} %, "
                     f"sse {m.get('steady_state_error_N', nan):.4f} N)"
                     if "force" in label else "")
            print(f"| {label} | {it} | {m.get('position_rms_mm', nan):.3f} | "
                  f"{m.get('contact_lost_s', nan):.2f} | {m['force_peak_N']:.2f} | "
                  f"{m['solve_ms_median']:.3f} |{extra}")
    s = results["sensitivity"]
    print(f"\n## Sensitivity: chalk, 4 iterations, wrench + 1e-9 N, {s['seeds']} seeds\n")
    print(f"position_rms_mm {s['min_mm']:.3f} .. {s['max_mm']:.3f} mm, std {s['std_mm']:.3f} mm")
    print(f"\ninput_scale used: {results['input_scale']}")
    print(f"({results['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
