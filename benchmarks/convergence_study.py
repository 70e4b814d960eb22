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


#: The input-rate weight used with the Gauss-Newton step, per joint [s^3/rad^2]
#: (benchmarks/input_rate_study.md).
W_DU = 0.01


def config(name: str, iters: int | None = None, step_method: str = "gradient",
           w_du: float | None = None):
    """The scenario's config with ``max_grad_iter = iters``, ``mpc.step_method`` and
    ``mpc.w_du = w_du`` on every joint (None: the scenario's own)."""
    cfg = SCENARIOS[name]()
    mpc = cfg.mpc
    if iters is not None:
        mpc = dataclasses.replace(mpc, max_grad_iter=iters)
    if step_method != mpc.step_method:
        mpc = dataclasses.replace(mpc, step_method=step_method)
    if w_du is not None:
        n = 7 if mpc.w_q is None else len(mpc.w_q)
        mpc = dataclasses.replace(mpc, w_du=(float(w_du),) * n)
    return dataclasses.replace(cfg, mpc=mpc)


def capture(name: str, steps) -> tuple[list[dict], object]:
    """Run the default closed loop; record (x_k, P, t, workspace, integer state, constants)
    before the given calls and the workspace and integer state the call left (``ws_out``,
    ``ist_out``: what :func:`check_replay` compares against). Returns the records and the
    solver of a fresh build of the same config."""
    rec, count = [], [0]
    orig = solver_module.Solver.step_raw
    wanted = set(steps)

    def step_raw(self, x_k, P, t0=0.0):
        r = None
        if count[0] in wanted:
            r = {"k": count[0], "x": x_k.copy(), "P": P.copy(), "t": float(t0),
                 "ws": self._ws.copy(), "ist": self._ist.copy(),
                 "c": self._c.copy(), "ci": self._ci.copy()}
            rec.append(r)
        count[0] += 1
        bits = orig(self, x_k, P, t0)
        if r is not None:
            r["ws_out"], r["ist_out"] = self._ws.copy(), self._ist.copy()
        return bits

    solver_module.Solver.step_raw = step_raw
    try:
        runner.simulate(config(name))
    finally:
        solver_module.Solver.step_raw = orig
    missing = sorted(set(steps) - {r["k"] for r in rec})
    if missing:
        raise RuntimeError(f"capture {name}: the closed loop made {count[0]} Solver.step_raw "
                           f"calls, none at steps {missing} (does the controller still call "
                           f"Solver.step_raw?)")
    return rec, runner.build(config(name)).mpc.solver


def check_replay(s, rec) -> list[int]:
    """Replay each captured call, as captured (before :func:`preshift`), in ``s`` (the fresh
    build's solver, GRAMPC's default gradient) and require the closed loop's own result bit
    for bit: the whole workspace (u, x, adjoints, multipliers, line-search state, unext, the
    outputs) and the integer state. Raises if any bit differs; returns the steps checked."""
    for r in rec:
        restore(s, r)
        s.step_raw(r["x"], r["P"], r["t"])
        diff = np.flatnonzero(s._ws.view(np.int64) != r["ws_out"].view(np.int64))
        if diff.size or not np.array_equal(s._ist, r["ist_out"]):
            fields = sorted({name for name, _ in L.FIELDS
                             if np.any((diff >= s._offs[L.F[name]])
                                       & (diff < s._offs[L.F[name] + 1]))})
            raise RuntimeError(
                f"replay of step {r['k']} is not the closed loop's call: {diff.size} workspace "
                f"values differ (fields {fields}, max |diff| "
                f"{np.abs(s._ws - r['ws_out']).max() if diff.size else 0:.3g}); integer state "
                f"{s._ist.tolist()} vs {r['ist_out'].tolist()}")
    return [r["k"] for r in rec]


def with_options(solver, **kw):
    """A solver on the same problem with changed options (its own workspace)."""
    opts = dataclasses.replace(solver.options, **kw)
    return solver_module.Solver(solver.problem, opts)


def restore(s, r) -> None:
    """Put the captured workspace, integer state and problem constants into ``s`` (keeping
    ``s``'s own input scaling and input-rate weights, so a capture from the w_du = 0 loop
    replays into a solver with the rate term). The constants (the force model's K, the lead)
    are written in place: the kernels hold these very arrays, and a fresh ``runner.build``
    warm-up leaves K = 0 in them, which would replay the calls without the force dynamics."""
    if s._ws.shape != r["ws"].shape or s._c.shape != r["c"].shape \
            or s._ci.shape != r["ci"].shape:
        raise ValueError(f"restore: the solver's workspace/constants {s._ws.shape}, "
                         f"{s._c.shape}, {s._ci.shape} are not the capture's {r['ws'].shape}, "
                         f"{r['c'].shape}, {r['ci'].shape}")
    s._ws[:] = r["ws"]
    s._ist[:] = r["ist"]
    s._c[:] = r["c"]
    s._ci[:] = r["ci"]
    scale = s.options.input_scale
    s.workspace.u_scale[:] = 1.0 if scale is None else scale
    rate, free = s.problem.input_rate, s.problem.input_rate_free
    s.workspace.w_du[:] = 0.0 if rate is None else rate
    s.workspace.a_du[:] = 0.0 if free is None else free


def preshift(s, r) -> dict:
    """The captured call with the step's shift by dt already applied (the kernel's own shift
    of u, the previous iterate and gradient, and the path multipliers), marked as not to be
    shifted again: every method and every evaluation starts from the same warm start and
    multipliers. The input-rate cost's last applied input is the shifted u at grid point 0
    (what the kernel takes after a solved step), given as the caller's
    (``Solver.set_last_input``), and marked in use for :meth:`Solver.evaluate`."""
    restore(s, r)
    ws, k = s.workspace, s._kern
    sh = s.options.dt / s.options.grid_step
    nha = int(s._iopt[L.IO_NH_ACTIVE])
    for A, m in ((ws.u, None), (ws.u_prev, None), (ws.d_prev, None), (ws.mu_g, None),
                 (ws.c_g, None), (ws.g_prev, None), (ws.mu_h, nha), (ws.c_h, nha),
                 (ws.h_prev, nha)):
        k._shift_rows(A, sh, A.shape[1] if m is None else m)
    if s._ist[L.I_LAST_GIVEN] == 0:
        ws.u_last[:] = ws.u[0]
    ist = s._ist.copy()
    ist[L.I_SOLVED] = 0
    ist[L.I_LAST_GIVEN] = ist[L.I_HAS_LAST] = 1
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
    it0 = int(s._iopt[L.IO["max_grad_iter"]])
    try:
        for k in range(1, iters + 1):
            restore(s, r)
            s._iopt[L.IO["max_grad_iter"]] = k
            s.step_raw(r["x"], r["P"], r["t"])
            out.append(cost_and_gradient(s, r, s.workspace.u.copy()))
    finally:
        s._iopt[L.IO["max_grad_iter"]] = it0
    return np.array(out)


def cost_after(s, r, iters: int) -> float:
    """Augmented cost after ``iters`` iterations from the warm start, in one compiled step
    (the last entry of :func:`trace` without its iters - 1 shorter restarts)."""
    restore(s, r)
    it0 = int(s._iopt[L.IO["max_grad_iter"]])
    try:
        s._iopt[L.IO["max_grad_iter"]] = iters
        s.step_raw(r["x"], r["P"], r["t"])
    finally:
        s._iopt[L.IO["max_grad_iter"]] = it0
    return cost_and_gradient(s, r, s.workspace.u.copy())[0]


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
                step_method: str = "gradient", w_du: float | None = None) -> dict:
    """One closed-loop run (the scaled options through the runner's option builder);
    ``perturb`` (rng) adds a 1e-9 N random wrench to every measurement; ``step_method``:
    ``mpc.step_method``; ``w_du``: ``mpc.w_du`` on every joint (None: the scenario's)."""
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
        cfg = config(name, iters, step_method, w_du)
        log = runner.simulate(cfg)
        m = compute_metrics(log, cfg)
    finally:
        runner.build_solver_options, runner.build = orig_opts, orig_build
    keys = ("position_rms_mm", "position_max_mm", "contact_lost_s", "force_peak_N",
            "force_mean_N", "fallbacks", "solve_ms_median", "overshoot_pct",
            "steady_state_error_N")
    return {k: m.get(k) for k in keys if k in m}


#: Closed-loop methods: label -> (mpc.step_method, mpc.w_du per joint or None).
GRADIENT = "gradient (GRAMPC explicit2)"
GN_DU = f"Gauss-Newton + w_du = {W_DU:g}"
GN = "Gauss-Newton, w_du = 0"
CLOSED_LOOP = {GRADIENT: ("gradient", None), GN_DU: ("gauss_newton", W_DU),
               GN: ("gauss_newton", None)}


def open_loop_methods(base, base_du, scale) -> dict:
    """Open-loop methods: label -> (solver, problem group). The group names the OCP whose
    cost the method minimises (w_du = 0: the default closed loop's; w_du > 0: with the
    input-rate term); each group's cost gap is to its own best cost."""
    g0, g1 = "w_du = 0", f"w_du = {W_DU:g}"
    return {
        "explicit2 (GRAMPC default)": (base, g0),
        "explicit1": (with_options(base, line_search_type=LineSearchType.EXPLICIT1), g0),
        "adaptive": (with_options(base, line_search_type=LineSearchType.ADAPTIVE), g0),
        "explicit2 + input_scale (diag. GN)": (with_options(base, input_scale=scale), g0),
        "Gauss-Newton": (with_options(base, step_method=StepMethod.GAUSS_NEWTON), g0),
        "Gauss-Newton, newton_relinearize": (
            with_options(base, step_method=StepMethod.GAUSS_NEWTON, newton_relinearize=True), g0),
        f"explicit2 + w_du = {W_DU:g}": (base_du, g1),
        f"Gauss-Newton + w_du = {W_DU:g}": (
            with_options(base_du, step_method=StepMethod.GAUSS_NEWTON), g1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("mpic-out/convergence"))
    ap.add_argument("--iters", type=int, default=40, help="iterations traced per method")
    ap.add_argument("--ref-iter", type=int, default=400, help="iterations for the best cost")
    ap.add_argument("--seeds", type=int, default=10, help="sensitivity seeds (0: skip)")
    ap.add_argument("--chalk-iters", default="1,2,4,8,20",
                    help="closed-loop chalk: iterations per step")
    ap.add_argument("--force-iters", default="4,20",
                    help="closed-loop force-foam / force-rigid: iterations per step")
    ap.add_argument("--quick", action="store_true", help="one capture per problem, 3 seeds")
    ap.add_argument("--check-replay", action="store_true",
                    help="only capture and check the replay (bit for bit), then stop")
    ap.add_argument("--parts", default="open,closed,gn0,sensitivity",
                    help="what to run: open (capture, replay check, per-iteration traces, "
                         "conditioning), closed (closed-loop runs, gradient and GN + w_du), "
                         "gn0 (closed loop, GN with w_du = 0, 4 + 1), sensitivity")
    ap.add_argument("--report-only", action="store_true",
                    help="plot and print the tables of --out's results.json (no runs)")
    args = ap.parse_args()
    if args.report_only:
        results = json.loads((args.out / "results.json").read_text())
        if results["open_loop"]:
            plot(results, args.out / "convergence.png")
        report(results)
        return
    logging.getLogger("mpic").setLevel(logging.ERROR)  # the runs' fallback warnings: counted
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    results: dict = {"replay_check": {}, "calls": {}, "open_loop": {}, "conditioning": {},
                     "closed_loop": {}, "sensitivity": {}, "input_scale": {}}

    def save() -> None:  # after every piece: a cut-short run keeps what it measured
        results["seconds"] = time.perf_counter() - t_start
        (args.out / "results.json").write_text(json.dumps(results, indent=1))
    parts = set(args.parts.split(","))
    for name in ("chalk", "force-foam") if "open" in parts or args.check_replay else ():
        steps = CAPTURE[name][:1] if args.quick else CAPTURE[name]
        rec, base = capture(name, steps)
        results["replay_check"][name] = check_replay(base, rec)
        print(f"replay of {name} steps {results['replay_check'][name]}: bit for bit", flush=True)
        if args.check_replay:
            continue
        rec = [preshift(base, r) for r in rec]
        base_du = runner.build(config(name, w_du=W_DU)).mpc.solver
        N, nu = base.options.n_hor, base.problem.nu
        H0 = hessian(base, rec[0])
        scale = results["input_scale"][name] = jacobi_scale(H0, N, nu)
        methods = open_loop_methods(base, base_du, scale)
        for r in rec:
            case = f"{name}@{r['k']}"
            results["calls"][case] = {"scenario": name, "step": r["k"], "t_s": r["t"]}
            H = H0 if r is rec[0] else hessian(base, r)
            results["conditioning"][case] = conditioning(H, N, nu)
            tr = {}
            for m, (s, _) in methods.items():
                tr[m] = trace(s, r, args.iters)
                print(f"  {case} {m}: {time.perf_counter() - t_start:.0f} s", flush=True)
            best = {}
            for m, (s, g) in methods.items():
                b = min(float(tr[m][:, 0].min()), cost_after(s, r, args.ref_iter))
                best[g] = min(best.get(g, np.inf), b)
            results["open_loop"][case] = {
                "best_cost": best,
                "methods": {m: {"problem": g, "cost_minus_best": (tr[m][:, 0] - best[g]).tolist(),
                                "grad_norm": tr[m][:, 1].tolist()}
                            for m, (_, g) in methods.items()}}
            save()
            print(f"open loop {case} done ({time.perf_counter() - t_start:.0f} s)", flush=True)
    if args.check_replay:
        return
    if results["open_loop"]:
        plot(results, args.out / "convergence.png")
    chalk_iters = [int(v) for v in args.chalk_iters.split(",") if v]
    force_iters = [int(v) for v in args.force_iters.split(",") if v]
    # Table I's 4 + 1 first (force tasks, chalk) for both methods, then the other counts
    runs = []
    if "closed" in parts:
        runs += [(label, name, it) for name in ("force-foam", "force-rigid")
                 for it in force_iters for label in (GRADIENT, GN_DU)]
        runs += [(label, "chalk", it) for it in sorted(chalk_iters, key=lambda i: (i != 4, i))
                 for label in (GRADIENT, GN_DU)]
    if "gn0" in parts:  # GN without the rate term: 4 + 1 only
        runs += [(GN, name, 4) for name in ("chalk", "force-foam", "force-rigid")]
    for label, name, it in runs:
        method, w_du = CLOSED_LOOP[label]
        results["closed_loop"].setdefault(f"{label} {name}", {})[it] = closed_loop(
            name, it, step_method=method, w_du=w_du)
        save()
        print(f"closed loop {label} {name} {it} done ({time.perf_counter() - t_start:.0f} s)",
              flush=True)
    seeds = min(3, args.seeds) if args.quick else args.seeds
    for label in (GRADIENT, GN_DU) if seeds and "sensitivity" in parts else ():
        method, w_du = CLOSED_LOOP[label]
        rms = [closed_loop("chalk", 4, None, np.random.default_rng(s), method, w_du)
               ["position_rms_mm"] for s in range(seeds)]
        results["sensitivity"][label] = {
            "seeds": seeds, "position_rms_mm": rms, "std_mm": float(np.std(rms)),
            "min_mm": float(np.min(rms)), "max_mm": float(np.max(rms))}
        save()
    report(results)


#: Plot styles per open-loop method (colour, line style): dashed = the rate term's problem.
STYLE = {"explicit2 (GRAMPC default)": ("C0", "-"), "explicit1": ("C1", "-"),
         "adaptive": ("C2", "-"), "explicit2 + input_scale (diag. GN)": ("C4", "-"),
         "Gauss-Newton": ("C3", "-"), "Gauss-Newton, newton_relinearize": ("C5", ":"),
         f"explicit2 + w_du = {W_DU:g}": ("C0", "--"),
         f"Gauss-Newton + w_du = {W_DU:g}": ("C3", "--")}


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(results["open_loop"])
    fig, axes = plt.subplots(2, len(cases), figsize=(3.4 * len(cases), 7.0), squeeze=False,
                             sharex=True)
    for c, case in enumerate(cases):
        for m, v in results["open_loop"][case]["methods"].items():
            k = np.arange(len(v["cost_minus_best"]))
            color, ls = STYLE.get(m, (None, "-"))
            axes[0, c].semilogy(k, np.maximum(v["cost_minus_best"], 1e-16), color=color, ls=ls,
                                lw=1.2, label=m)
            axes[1, c].semilogy(k, v["grad_norm"], color=color, ls=ls, lw=1.2, label=m)
        for ax in axes[:, c]:
            ax.axvline(4, color="0.6", lw=0.8, ls="--")
            ax.grid(True, which="major", lw=0.3, alpha=0.5)
        call = results["calls"][case]
        axes[0, c].set_title(f"{call['scenario']}: call at MPC step {call['step']}\n"
                             f"(t = {call['t_s']:.2f} s)", fontsize=9)
        axes[0, c].set_ylim(1e-16, None)
        axes[1, c].set_xlabel("iterations in the call")
    axes[0, 0].set_ylabel("J_aug - best J_aug of its OCP (floor 1e-16)")
    axes[1, 0].set_ylabel("||dJ_aug/du|| of its OCP")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle("Convergence per iteration from the default closed loop's warm start, same "
                 "multipliers (dashed grey: Table I's 4 iterations;\ndashed lines: the OCP with "
                 f"the input-rate term w_du = {W_DU:g}, its cost gap to its own best)", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(results: dict) -> None:
    print(f"\nreplay check (bit for bit): {results['replay_check']}")
    print("\n## Open loop: J_aug - best of its OCP after k iterations (k = 0: warm start)\n")
    ks = (0, 1, 2, 4, 8, 20, 40)
    print("| call | method | " + " | ".join(f"k={k}" for k in ks) + " |")
    print("|---|---|" + "---|" * len(ks))
    for case, data in results["open_loop"].items():
        for m, v in data["methods"].items():
            c = v["cost_minus_best"]
            print(f"| {case} | {m} | " + " | ".join(f"{c[k]:.2e}" for k in ks if k < len(c))
                  + " |")
    print("\n## Open loop: gradient norm ||dJ_aug/du|| after k iterations\n")
    print("| call | method | " + " | ".join(f"k={k}" for k in ks) + " |")
    print("|---|---|" + "---|" * len(ks))
    for case, data in results["open_loop"].items():
        for m, v in data["methods"].items():
            c = v["grad_norm"]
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
    print("\n## Closed loop vs iterations per step (solve_ms: wall clock on a loaded machine, "
          "not evidence)\n")
    print("| method, scenario | iterations | position_rms_mm | contact_lost_s | force_peak_N | "
          "overshoot_pct | steady_state_error_N | fallbacks | solve_ms_median |")
    print("|---|---|---|---|---|---|---|---|---|")
    nan = float("nan")
    for label, rows in results["closed_loop"].items():
        for it, m in rows.items():
            print(f"| {label} | {it} | {m.get('position_rms_mm', nan):.3f} | "
                  f"{m.get('contact_lost_s', nan):.2f} | {m.get('force_peak_N', nan):.2f} | "
                  f"{m.get('overshoot_pct', nan):.2f} | {m.get('steady_state_error_N', nan):.4f} "
                  f"| {m.get('fallbacks', nan)} | {m.get('solve_ms_median', nan):.3f} |")
    for label, s in results["sensitivity"].items():
        print(f"\n## Sensitivity: chalk, {label}, 4 iterations, wrench + 1e-9 N, {s['seeds']} "
              f"seeds\n")
        print(f"position_rms_mm {s['min_mm']:.6f} .. {s['max_mm']:.6f} mm, std "
              f"{s['std_mm']:.2e} mm")
    print(f"\ninput_scale used: {results['input_scale']}")
    print(f"({results['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
