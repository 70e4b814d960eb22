"""Time the Gauss-Newton step (``mpc.step_method = "gauss_newton"``, ``mpc.w_du = 0.01``) on
the chalk problem (Table I: N = 30, T = 0.3 s, 4 + 1 iterations).

1. Open loop: the solver calls of a GN + w_du chalk closed loop are captured at a few steps
   (in contact while drawing); each is replayed ``--repeat`` times from its captured workspace
   (the compiled ``step_raw``), and the pieces of one Gauss-Newton iteration -- linearisation
   (step Jacobians + stage Hessians), Riccati factorisation, Riccati solve, forward and adjoint
   pass -- are timed as the separate compiled functions of the step's kernel module.
2. ``--closed-loop``: the whole chalk run with GN + w_du, its ``solve_ms`` median / p99 / max
   and path rms (what ``mpic run chalk --set ...`` reports).

    PYTHONPATH=src python benchmarks/gauss_newton_step.py [--repeat 30] [--closed-loop]

Speed on this shared machine: run it beside a worktree of the old commit in one session and
compare medians; the load is printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from mpic.scenarios import registry, runner
from mpic.solver import _layout as L
from mpic.solver import solver as solver_module

W_DU = (0.01,) * 7
#: chalk MPC steps whose solver calls are replayed (in contact, drawing)
CAPTURE = (300, 800, 1500)


def gn_config(duration: float | None = None):
    cfg = registry.chalk()
    mpc = dataclasses.replace(cfg.mpc, step_method="gauss_newton", w_du=W_DU)
    cfg = dataclasses.replace(cfg, mpc=mpc)
    if duration is not None:
        cfg = dataclasses.replace(cfg, duration=duration)
    return cfg


def capture(steps) -> tuple[list[dict], object]:
    """Run the GN closed loop up to the last wanted step; record each wanted call's inputs and
    the solver's whole state before it. Returns (records, the run's solver)."""
    rec, count, solver = [], [0], [None]
    orig = solver_module.Solver.step_raw
    wanted = set(steps)

    def step_raw(self, x_k, P, t0=0.0):
        if count[0] in wanted:
            rec.append({"k": count[0], "x": x_k.copy(), "P": P.copy(), "t": float(t0),
                        "ws": self._ws.copy(), "ist": self._ist.copy(),
                        "c": self._c.copy(), "ci": self._ci.copy()})
            solver[0] = self
        count[0] += 1
        return orig(self, x_k, P, t0)

    solver_module.Solver.step_raw = step_raw
    try:
        cfg = gn_config()
        runner.simulate(dataclasses.replace(cfg, duration=(max(steps) + 1) * cfg.mpc.dt))
    finally:
        solver_module.Solver.step_raw = orig
    return rec, solver[0]


def restore(s, r) -> None:
    s._ws[:] = r["ws"]
    s._ist[:] = r["ist"]
    s._c[:] = r["c"]
    s._ci[:] = r["ci"]


def time_step(s, r, repeat: int) -> np.ndarray:
    out = np.empty(repeat)
    for k in range(repeat):
        restore(s, r)
        t = time.perf_counter()
        s.step_raw(r["x"], r["P"], r["t"])
        out[k] = time.perf_counter() - t
    return out


def pieces(s, r, repeat: int) -> dict[str, np.ndarray]:
    """The compiled pieces of one Gauss-Newton iteration at the captured call's state after
    its step (the workspace then holds a consistent iterate, gradient and multipliers)."""
    restore(s, r)
    s.step_raw(r["x"], r["P"], r["t"])
    k, w = s._kern, s.workspace
    N = s.options.n_hor
    h = s.options.horizon / (N - 1)
    P, C, CI = r["P"], s._c, s._ci
    nha = int(s._iopt[L.IO_NH_ACTIVE])
    rate = (bool(s._iopt[L.IO_RATE]), w.w_du, w.a_du, w.u_last, s.options.dt,
            bool(s._ist[L.I_HAS_LAST]))
    cons = (w.g_val, w.h_val, w.gT_val, w.hT_val, w.mu_g, w.c_g, w.mu_h, w.c_h, w.mu_gT,
            w.c_gT, w.mu_hT, w.c_hT)
    g_tmp = w.g_tmp.reshape(1, -1)
    h_tmp = w.h_tmp.reshape(1, -1)

    def fwd():
        k._forward(w.x, w.u, P, C, CI, w.w, w.w_st, w.y_st, w.k_st, w.u_tmp, r["x"], r["t"],
                   h, *cons, False, nha, rate)

    def bwd():
        k._backward(w.x, w.u, P, C, CI, w.w, w.y_st, w.w_st, w.lam, w.d, w.kap, w.nu_st,
                    w.u_tmp, w.v_nx, w.v_nu, w.c_vec, r["t"], h, *cons, nha, rate)

    def lin():
        k._gn_linearize(w.x, w.u, w.d, P, C, CI, r["t"], h, w.gn_jac, w.gn_hess, w.gn_free,
                        w.u_min, w.u_max, w.w_tmp, w.y_tmp, w.k_st, w.u_tmp, w.gn_x0, w.gn_x1,
                        w.gn_xp, w.gn_u0, w.gn_u1, w.gn_g0, w.gn_g1, g_tmp, h_tmp, w.gT_tmp,
                        w.hT_tmp, w.mu_g, w.c_g, w.mu_h, w.c_h, w.mu_gT, w.c_gT, w.mu_hT,
                        w.c_hT, w.v_nx, w.v_nu, w.c_vec, nha, s._opt[L.O["newton_fd_step"]],
                        rate, w.gn_rc)

    def fac():
        k._gn_factor(w.gn_jac, w.gn_hess, w.gn_chol, w.gn_qvz, w.gn_free, w.gn_P, w.gn_T,
                     w.gn_U, w.gn_R, w.gn_Y, w.gn_v, 0.0, rate, w.gn_rc)

    r_grad = w.u_trial

    def sol():
        k._gn_solve(w.gn_jac, w.gn_chol, w.gn_qvz, w.gn_k, w.gn_free, r_grad, w.gn_du,
                    w.gn_dx, w.gn_p, w.gn_u0, w.gn_u1)

    fns = {"forward": fwd, "adjoint": bwd, "linearize": lin, "factor": fac, "solve": sol}
    if hasattr(k, "_gn_step_jacobians"):
        def jacs():
            k._gn_step_jacobians(w.x, w.u, P, C, CI, r["t"], h, w.gn_jac, w.w_tmp, w.y_tmp,
                                 w.k_st, w.u_tmp, w.gn_x0, w.gn_x1, w.gn_xp, w.gn_u0, w.gn_u1,
                                 s._opt[L.O["newton_fd_step"]])
        fns["step_jacobians"] = jacs
    for fn in fns.values():  # compile / warm
        fn()
    res = {}
    for name, fn in fns.items():
        t = np.empty(repeat)
        for j in range(repeat):
            t0 = time.perf_counter()
            fn()
            t[j] = time.perf_counter() - t0
        res[name] = t
    return res


def closed_loop() -> dict:
    rebuilds = []
    orig = solver_module.Solver.step_raw

    def step_raw(self, x_k, P, t0=0.0):
        out = orig(self, x_k, P, t0)
        k = getattr(L, "I_GN_REBUILDS", None)  # (None: code before the count)
        rebuilds.append(-1 if k is None else int(self._ist[k]))
        return out

    solver_module.Solver.step_raw = step_raw
    try:
        log = runner.simulate(gn_config())
    finally:
        solver_module.Solver.step_raw = orig
    from mpic.scenarios.metrics import compute_metrics  # noqa: PLC0415

    m = compute_metrics(log, gn_config())
    solve = np.asarray(log["solve_ms"])
    return {"solve_ms_median": float(np.median(solve)),
            "solve_ms_p99": float(np.percentile(solve, 99)),
            "solve_ms_max": float(np.max(solve)),
            "rebuilds_per_step": np.bincount(np.maximum(rebuilds, 0)).tolist(),
            "position_rms_mm": m.get("position_rms_mm"),
            "contact_lost_s": m.get("contact_lost_s"), "force_peak_N": m.get("force_peak_N")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--closed-loop", action="store_true")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores)")
    rec, s = capture(CAPTURE)
    for r in rec:
        t = time_step(s, r, args.repeat) * 1e3
        print(f"step {r['k']:5d}: solve median {np.median(t):7.3f} ms  min {t.min():7.3f}  "
              f"max {t.max():7.3f}")
        for name, v in pieces(s, r, args.repeat).items():
            v = v * 1e3
            print(f"    {name:<15s} median {np.median(v):7.3f} ms  min {v.min():7.3f}")
    if args.closed_loop:
        for key, v in closed_loop().items():
            print(f"{key:<18s} {v}")


if __name__ == "__main__":
    main()
