"""Time the MPC step on the paper's chalk problem: the compiled solve, the controller step, and
where the time goes.

The problem is ``mpic bench``'s (:func:`mpic.scenarios.bench.run_bench`): the chalk scenario
(Table I weights, N_hor = 30, T = 0.3 s, Heun, 4 gradient + 1 multiplier iterations, 26 states,
7 inputs, 16 box constraints: the joint limits and 0 <= F_x <= 20 N).

1. **closed loop**: the scenario runs on the MuJoCo plant for ``--steps`` MPC periods, exactly as
   ``mpic bench`` does; the controller's own timings (``Command.solve_time_s``,
   ``Command.step_time_s``) are reported, and the measurements are recorded.
2. **controller replay**: a fresh controller steps through the recorded measurements
   (deterministic, so it reproduces the closed loop's commands bit for bit; no simulator
   between the steps); the whole ``InteractionMPC.step`` is timed, and the solver's inputs
   (x_k, the per-step parameter fields, t) are captured. Then once more with an 8 MB array
   read before each step (2b): the caches evicted as the simulation between the closed loop's
   steps evicts them. The step's Python around the solve is what suffers (measured on main
   at 07b89aa: step - solve 53 us warm, 167 us swept, 110-120 us in the closed loop; the
   compiled solve 93 -> 98 us).
3. **solver replay**: the cold-started solver steps through the captured inputs with
   ``Solver.step_raw`` (the compiled call alone, no wrapper).
4. **breakdown**: each OCP kernel timed inside one compiled loop over a solved step's grid
   (per-call ns, dispatch overhead subtracted), multiplied by the calls per step (Heun, N = 30,
   4 gradient + 1 multiplier iterations: 5 forward passes of 30 + 29 f, 4 adjoints of 2 x 29
   dfdx_vec/dfdu_vec, ...). Each loop is compiled with its kernel as a constant and without
   reference counting, so the kernel is linked as in the solver's step (not called through its
   dispatcher, which cost 30-50 ns a call more). Then the solver's two phases in situ
   (``evaluate`` without / with the adjoint), whose sum is close to the whole step.

Results of steps 2 and 3 can be saved (``--save PATH.npz``) and compared with a saved run
(``--compare PATH.npz``): the largest relative difference of the commands, the input
trajectories and the costs is printed (0 for a bit-identical optimisation).

    /tmp/venv/bin/python benchmarks/control_step.py [--steps 2000] [--save F] [--compare F]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mpic.scenarios.bench import bench_config
from mpic.scenarios.kernel_timing import kernel_breakdown
from mpic.scenarios.runner import build as runner_build
from mpic.solver import _layout as SL


# ---------------------------------------------------------------------------------------------
# set-up
# ---------------------------------------------------------------------------------------------
def build(steps: int):
    """Config, plant, controller, q0, the first measurement and the command stream, exactly as
    `mpic bench` builds them (:func:`mpic.scenarios.runner.build` on
    :func:`mpic.scenarios.bench.bench_config`)."""
    st = runner_build(bench_config(steps))
    return st.cfg, st.plant, st.mpc, st.q0, st.meas, st.stream


def stats_ms(samples_ms: np.ndarray) -> str:
    s = np.asarray(samples_ms)
    return (f"median {np.median(s):6.3f} ms  p99 {np.percentile(s, 99):6.3f} ms  "
            f"max {np.max(s):6.3f} ms  (n={s.size})")


# ---------------------------------------------------------------------------------------------
# 1. closed loop on the plant
# ---------------------------------------------------------------------------------------------
def closed_loop(steps: int):
    cfg, plant, mpc, q0, meas, stream = build(steps)
    mpc.reset(q0, meas.t)
    stream.reset(q0)
    rec = {"t": np.empty(steps), "q": np.empty((steps, 7)), "F": np.empty((steps, 6)),
           "dq": np.empty((steps, 7)), "q_d": np.empty((steps, 7)),
           "q_d_held": np.empty((steps, 7)),
           "solve_ms": np.empty(steps), "step_ms": np.empty(steps)}
    for k in range(steps):
        rec["q_d_held"][k] = stream.position
        cmd = mpc.step(meas.t, meas.q, meas.F_ext, dq=meas.dq, q_d=rec["q_d_held"][k])
        rec["t"][k], rec["q"][k], rec["F"][k], rec["dq"][k] = meas.t, meas.q, meas.F_ext, meas.dq
        rec["q_d"][k] = cmd.q_d
        rec["solve_ms"][k] = cmd.solve_time_s * 1e3
        rec["step_ms"][k] = cmd.step_time_s * 1e3
        stream.set_target(cmd.q_d, cmd.dq_d)
        meas = plant.step(stream.period(plant.config.substeps))
    return mpc, q0, rec


# ---------------------------------------------------------------------------------------------
# 2. controller replay (captures the solver's inputs)
# ---------------------------------------------------------------------------------------------
def replay_controller(mpc, q0, rec, sweep=None, capture=True):
    """Replay the recorded measurements through ``mpc`` (timed), then again capturing the
    solver's inputs (``capture``). ``sweep``: an array read before every timed step (outside
    the timing), evicting the caches as the plant's simulation between steps does."""
    steps = rec["t"].shape[0]
    solver = mpc.solver
    C = solver.problem.constants  # K̄ (and an estimated plane) change per step: captured too
    cap = {"x": np.empty((steps, solver.problem.nx)), "t": np.empty(steps),
           "P": np.empty((steps,) + mpc.ocp.params.shape), "c": np.empty((steps, C.shape[0]))}
    k_box = [0]
    raw_step, wrapped_step = solver.step_raw, solver.step

    def capture(x_k, P, t0):
        k = k_box[0]
        cap["x"][k] = x_k
        cap["t"][k] = t0
        cap["P"][k] = P
        cap["c"][k] = C

    def step_capture(x_k, params=None, t0=0.0):
        capture(x_k, params, t0)
        return wrapped_step(x_k, params, t0)

    def raw_capture(x_k, params, t0=0.0):
        capture(x_k, params, t0)
        return raw_step(x_k, params, t0)

    out = {"q_d": np.empty((steps, 7)), "wall_ms": np.empty(steps),
           "step_ms": np.empty(steps), "solve_ms": np.empty(steps)}
    for capturing in (False, True) if capture else (False,):
        mpc.reset(q0, rec["t"][0])
        if capturing:
            solver.step, solver.step_raw = step_capture, raw_capture
        try:
            for k in range(steps):
                k_box[0] = k
                if sweep is not None and not capturing:
                    sweep.sum()
                t = time.perf_counter()
                cmd = mpc.step(rec["t"][k], rec["q"][k], rec["F"][k], dq=rec["dq"][k],
                               q_d=rec["q_d_held"][k])
                wall = time.perf_counter() - t
                if not capturing:
                    out["wall_ms"][k] = wall * 1e3
                    out["step_ms"][k] = cmd.step_time_s * 1e3
                    out["solve_ms"][k] = cmd.solve_time_s * 1e3
                    out["q_d"][k] = cmd.q_d
        finally:
            if capturing:
                del solver.step, solver.step_raw
    return out, cap


# ---------------------------------------------------------------------------------------------
# 3. solver replay
# ---------------------------------------------------------------------------------------------
def replay_solver(mpc, cap):
    solver = mpc.solver
    P = mpc.ocp.params.copy()
    C = solver.problem.constants
    steps = cap["t"].shape[0]
    N = mpc.options.n_hor
    res = {"ms": np.empty(steps), "u": np.empty((steps, N, solver.problem.nu)),
           "xnext": np.empty((steps, solver.problem.nx)), "cost": np.empty(steps),
           "status": np.empty(steps, dtype=np.int64)}
    solver.reset()
    ws = solver.workspace
    for k in range(steps):
        P[:] = cap["P"][k]
        C[:] = cap["c"][k]
        x = cap["x"][k]
        t0 = float(cap["t"][k])
        t = time.perf_counter()
        st = solver.step_raw(x, P, t0)
        res["ms"][k] = (time.perf_counter() - t) * 1e3
        res["u"][k] = ws.u
        res["xnext"][k] = ws.xnext
        res["cost"][k] = ws.out[SL.OUT_COST]
        res["status"][k] = st
    return res, P


# ---------------------------------------------------------------------------------------------
# 4. per-kernel breakdown
# ---------------------------------------------------------------------------------------------
def breakdown(mpc, P, inner: int = 300, repeats: int = 300) -> None:
    """Per-call ns of every OCP kernel at the last solved step's grid, times calls per step
    (:func:`mpic.scenarios.kernel_timing.kernel_breakdown`, as in `mpic bench --json`), then
    the solver's two phases in situ."""
    solver = mpc.solver
    ws = solver.workspace
    G, M = mpc.options.max_grad_iter, mpc.options.max_mult_iter
    n_fwd = G * M + M
    mpc.ocp.params[:] = P
    rows = kernel_breakdown(mpc, inner, repeats)
    print(f"per-call cost at a solved grid (njit loop of {inner} calls, {repeats} repeats; "
          "dispatch subtracted; linked as in the solver), times calls per MPC step:")
    for name, r in rows.items():
        if name == "sum_us_per_step":
            continue
        label = f"  {name}" if "." in name else name
        print(f"  {label:36s} {r['ns_median']:7.1f} ns (p99 {r['ns_p99']:7.1f})  "
              f"x {r['calls_per_step']:4d} = {r['us_per_step']:7.1f} us")
    print(f"  {'sum of the OCP kernels':36s} {'':33s} = {rows['sum_us_per_step']:7.1f} us")
    # solver phases, from Python (one call each; ~1 us of dispatch included)
    kern = solver._kern
    saved = solver._ws.copy()
    xk = ws.x[0].copy()
    args = (solver._ws, solver._offs, solver._ist, solver._opt, solver._iopt, xk, P, solver._c,
            solver._ci, 0.0)

    def phase(grad: bool, calls: int = 2000) -> float:
        kern.evaluate(*args, grad)
        samples = np.empty(calls)
        for r in range(calls):
            solver._ws[:] = saved
            t0 = time.perf_counter()
            kern.evaluate(*args, grad)
            samples[r] = time.perf_counter() - t0
        return float(np.median(samples) * 1e6)

    fwd = phase(False)
    both = phase(True)
    solver._ws[:] = saved
    print("solver phases (evaluate(), one call from Python):")
    print(f"  forward pass (f, l, h on the grid)   {fwd:7.1f} us  x {n_fwd}")
    print(f"  adjoint pass (dfdx/dfdu, dl, dh)     {both - fwd:7.1f} us  x {G * M}")
    print(f"  = {n_fwd * fwd + G * M * (both - fwd):7.1f} us per step; the rest of the step is "
          "line search, projection, shift and the multiplier update")
    return n_fwd * fwd + G * M * (both - fwd)


# ---------------------------------------------------------------------------------------------
def _overhead_us(timed: dict) -> float:
    """The median of the step's time beyond its solve [us]."""
    return float(np.median(timed["step_ms"] - timed["solve_ms"]) * 1e3)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| relative to max |b| (the array's scale)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="MPC steps (>= 2000 for the p99)")
    ap.add_argument("--save", help="write the replayed results to this .npz")
    ap.add_argument("--compare", help="compare the replayed results with this .npz")
    ap.add_argument("--no-breakdown", action="store_true")
    a = ap.parse_args(argv)

    t = time.perf_counter()
    mpc, q0, rec = closed_loop(a.steps)
    print(f"chalk problem (mpic bench): nx={mpc.solver.problem.nx}, nu={mpc.solver.problem.nu}, "
          f"nh={mpc.solver.problem.nh_active} of {mpc.solver.problem.nh}, "
          f"n_hor={mpc.options.n_hor}, "
          f"{mpc.options.max_grad_iter}+{mpc.options.max_mult_iter} iterations, "
          f"{mpc.options.integrator.name}; {a.steps} steps "
          f"(closed loop {time.perf_counter() - t:.1f} s)")
    print("1. closed loop on the plant (as mpic bench):")
    print(f"   solve (compiled call)   {stats_ms(rec['solve_ms'])}")
    print(f"   controller step         {stats_ms(rec['step_ms'])}")
    ctl, cap = replay_controller(mpc, q0, rec)
    same = np.array_equal(ctl["q_d"], rec["q_d"])
    print(f"2. controller replay (commands {'identical to' if same else 'DIFFER from'} the "
          "closed loop's):")
    print(f"   solve (compiled call)   {stats_ms(ctl['solve_ms'])}")
    print(f"   controller step         {stats_ms(ctl['step_ms'])}")
    print(f"   step() wall incl. call  {stats_ms(ctl['wall_ms'])}")
    print(f"   step - solve (median)   {_overhead_us(ctl):6.1f} us")
    cold, _ = replay_controller(mpc, q0, rec, sweep=np.ones(1 << 20), capture=False)
    print("2b. controller replay, an 8 MB array read before each step (the caches evicted, as "
          "the plant's simulation between steps evicts them):")
    print(f"   solve (compiled call)   {stats_ms(cold['solve_ms'])}")
    print(f"   controller step         {stats_ms(cold['step_ms'])}")
    print(f"   step - solve (median)   {_overhead_us(cold):6.1f} us")
    sol, P = replay_solver(mpc, cap)
    print("3. solver replay (step_raw):")
    print(f"   compiled step           {stats_ms(sol['ms'])}")
    print(f"   status bits seen: {sorted(set(int(s) for s in sol['status']))}")
    if not a.no_breakdown:
        print("4. breakdown")
        breakdown(mpc, P)
    result = {"q_d": ctl["q_d"], "u": sol["u"], "xnext": sol["xnext"], "cost": sol["cost"],
              "status": sol["status"]}
    if a.save:
        np.savez_compressed(a.save, **result)
        print(f"saved results to {a.save}")
    if a.compare:
        ref = np.load(a.compare)
        print(f"compared with {a.compare}: max relative difference")
        for key in ("q_d", "u", "xnext", "cost"):
            print(f"   {key:6s} {_rel(result[key], ref[key]):.3e}   "
                  f"(max abs {np.max(np.abs(result[key] - ref[key])):.3e})")
        print(f"   status identical: {np.array_equal(result['status'], ref['status'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
