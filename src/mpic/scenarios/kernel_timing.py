"""Per-kernel timing of one MPC step: where the compiled solve spends its time.

Each of the OCP's problem functions (the ones the controller's solver really calls, i.e. the
chain-specialised :mod:`mpic.ocp.chain_model`) and the kinematics kernels inside them is timed in
one compiled loop over a solved step's grid (the solver workspace's states, inputs, adjoints and
scratch rows): per-call ns with the loop's own cost (a call with 0 iterations) subtracted, median
and p99 over repeats, then multiplied by the calls per MPC step (explicit schemes, ``S`` stages:
``G M + M`` forward passes of ``N + (S-1)(N-1)`` ``f`` calls, ``G M`` adjoints of ``S (N-1)``
``dfdx_vec``/``dfdu_vec`` calls, ...). Each loop is compiled with its kernel as a constant, so
the kernel is linked (and inlined where the compiler chooses) as in the solver's step; the sum
is an estimate of the OCP's share of the solve (the box-constraint products are counted at every
grid point, as if every row were active), the rest of the solve is the solver's own work.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from mpic.ocp import layout as OL
from mpic.robot import kinematics as kin
from mpic.robot.codegen import chain_kernels

__all__ = ["kernel_breakdown"]


# The loops are made per kernel with the kernel as a closure variable, i.e. a compile-time
# constant: numba links it statically and calls (or inlines) it as the solver's step does, and
# like the step they are compiled without reference counting (with it, every row view passed to
# a kernel costs an atomic increment and decrement). A kernel passed as an argument would be
# called through its dispatcher object instead: 30-50 ns a call more than in the solver.
_LOOP = {"error_model": "numpy", "_nrt": False}


def _loop_vec(fn):
    @njit(**_LOOP)
    def loop(inner, out, x, u, P, C, CI, w, vecs):
        N = x.shape[0]
        for k in range(inner):
            i = k % N
            fn(out, 0.0, x[i], u[i], P[i], C, CI, w[i], vecs[i])
        return out[0]

    return loop


def _loop_out(fn):
    @njit(**_LOOP)
    def loop(inner, out, x, u, P, C, CI, w):
        N = x.shape[0]
        for k in range(inner):
            i = k % N
            fn(out, 0.0, x[i], u[i], P[i], C, CI, w[i])
        return out[0]

    return loop


def _loop_scalar(fn):
    @njit(**_LOOP)
    def loop(inner, x, u, P, C, CI, w):
        N = x.shape[0]
        acc = 0.0
        for k in range(inner):
            i = k % N
            acc += fn(0.0, x[i], u[i], P[i], C, CI, w[i])
        return acc

    return loop


def _loop_fk(fk):
    @njit(**_LOOP)
    def loop(inner, x, C, n, w):
        N = x.shape[0]
        for k in range(inner):
            i = k % N
            fk(w[i], OL.W_T, OL.W_J, C, OL.joint_t_offset(n), OL.C_TOOL_T, OL.C_BASE_T, x[i], n)
        return w[0, OL.W_J]

    return loop


def _loop_grad2(grad2):
    @njit(**_LOOP)
    def loop(inner, x, u, w, vecs, ga, gb):
        N = x.shape[0]
        n = u.shape[1]
        acc = 0.0
        for k in range(inner):
            i = k % N
            grad2(ga, gb, w[i], OL.W_J, n, u[i], vecs[i, 2 * n:2 * n + 6], x[i, 0:n],
                  vecs[i, 2 * n + 6:2 * n + 12])
            acc += ga[0] + gb[0]
        return acc

    return loop


def _time(call, inner: int, repeats: int) -> tuple[float, float]:
    """(median, p99) ns per call of ``call(inner)`` minus ``call(0)``."""
    call(inner)
    call(0)
    samples = np.empty(repeats)
    for r in range(repeats):
        t0 = time.perf_counter()
        call(0)
        t1 = time.perf_counter()
        call(inner)
        t2 = time.perf_counter()
        samples[r] = ((t2 - t1) - (t1 - t0)) / inner
    return float(np.median(samples) * 1e9), float(np.percentile(samples, 99) * 1e9)


def kernel_breakdown(mpc, inner: int = 300, repeats: int = 200) -> dict[str, dict]:
    """Per-call cost of every OCP kernel of ``mpc`` (an :class:`~mpic.control.InteractionMPC`
    that has solved at least one step) at its solver's current grid.

    Returns ``{name: {"ns_median", "ns_p99", "calls_per_step", "us_per_step"}}`` with the
    problem functions (``f``, ``dfdx_vec``, ``dfdu_vec``, ``l``, ``dldx``, ``dldu``, ``h``,
    ``dhdx_vec``, ``dhdu_vec``), the kinematics inside them (``f.fk_jacobian``: the chain's
    generated kernel, ``f.fk_jacobian_generic``: the generic one it replaces,
    ``dfdx_vec.grad_wjv2`` and ``dfdx_vec.grad_wjv2_generic`` likewise) and
    ``"sum_us_per_step"`` (the problem functions only).
    """
    solver = mpc.solver
    prob = solver.problem
    ws = solver.workspace
    P = mpc.ocp.params
    C, CI = prob.constants, prob.int_constants
    n = prob.nu
    opt = mpc.options
    N = opt.n_hor
    S = ws.y_st.shape[1]
    G, M = opt.max_grad_iter, opt.max_mult_iter
    x, u, w, lam = ws.x.copy(), ws.u.copy(), ws.w.copy(), ws.lam.copy()
    out_x, out_u, out_h = np.empty(prob.nx), np.empty(prob.nu), np.empty(prob.nh)
    cvec = np.abs(np.random.default_rng(0).standard_normal((N, prob.nh)))
    n_fwd = G * M + M  # forward passes per step
    n_f = n_fwd * (N + (S - 1) * (N - 1))
    n_adj = G * M * S * (N - 1)
    gen = chain_kernels(mpc.chain)
    args = (x, u, P, C, CI, w)
    w_fk = w.copy()
    ga, gb = np.empty(n), np.empty(n)
    loops = [
        ("f", _loop_out(prob.f), (out_x, *args), n_f),
        ("f.fk_jacobian", _loop_fk(gen.fk_jacobian), (x, C, n, w_fk), n_f),
        ("f.fk_jacobian_generic", _loop_fk(kin.fk_jacobian_flat_kernel), (x, C, n, w_fk), n_f),
        ("dfdx_vec", _loop_vec(prob.dfdx_vec), (out_x, *args, lam), n_adj),
        ("dfdx_vec.grad_wjv2", _loop_grad2(gen.grad_wjv2), (x, u, w, lam, ga, gb), n_adj),
        ("dfdx_vec.grad_wjv2_generic", _loop_grad2(kin.grad_wjv2_flat_kernel),
         (x, u, w, lam, ga, gb), n_adj),
        ("dfdu_vec", _loop_vec(prob.dfdu_vec), (out_u, *args, lam), n_adj),
        ("l", _loop_scalar(prob.l), args, n_fwd * N),
        ("dldx", _loop_out(prob.dldx), (out_x, *args), G * M * (N - 1)),
        ("dldu", _loop_out(prob.dldu), (out_u, *args), G * M * N),
        ("h", _loop_out(prob.h), (out_h, *args), n_fwd * N),
        ("dhdx_vec", _loop_vec(prob.dhdx_vec), (out_x, *args, cvec), G * M * N),
        ("dhdu_vec", _loop_vec(prob.dhdu_vec), (out_u, *args, cvec), G * M * N),
    ]
    rows = [(name, lambda k, loop=loop, a=a: loop(k, *a), calls) for name, loop, a, calls in loops]
    result: dict = {}
    total = 0.0
    for name, call, calls in rows:
        med, p99 = _time(call, inner, repeats)
        share = med * calls / 1e3
        if "." not in name:
            total += share
        result[name] = {"ns_median": med, "ns_p99": p99, "calls_per_step": int(calls),
                        "us_per_step": share}
    result["sum_us_per_step"] = total
    return result
