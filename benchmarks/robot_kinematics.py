"""Per-call time of the robot-layer kernels (FK + Jacobian, generic and generated, and the
derivative products, generic and generated).

Two measurements per kernel:

* **njit loop**: the kernel is called ``inner`` times inside one compiled loop, timed with
  ``time.perf_counter``; the median time of the same compiled function with 0 iterations (the
  dispatch overhead) is subtracted and the rest divided by ``inner``. ``repeats`` such loops give
  the per-call samples (Python overhead excluded); median and worst are reported. With
  ``inner = 10`` a "worst" sample is the mean of 10 consecutive calls, the finest resolution
  ``perf_counter`` allows for sub-microsecond kernels.
* **Python API**: single calls of the shape-checked Python functions / ``KinematicsData``
  methods, timed one by one (median and worst over ``calls`` calls).

Run: ``python benchmarks/robot_kinematics.py [--calls 20000]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from mpic.robot import kinematics as kin
from mpic.robot.chain import panda
from mpic.robot.codegen import chain_kernels
from mpic.robot.panda import Q_READY


@njit(cache=True)
def _loop_fk_jac(inner, buf, row, o_tool, o_base, qs, n):
    acc = 0.0
    for k in range(inner):
        kin.fk_jacobian_flat_kernel(buf, 0, 16, row, 0, o_tool, o_base, qs[k % qs.shape[0]], n)
        acc += buf[16]
    return acc


@njit(cache=True)
def _loop_fk_jac_generated(fk, inner, buf, row, o_tool, o_base, qs, n):
    acc = 0.0
    for k in range(inner):
        fk(buf, 0, 16, row, 0, o_tool, o_base, qs[k % qs.shape[0]], n)
        acc += buf[16]
    return acc


def _loop_grad_generated(grad):
    """The loop over ``grad`` (a generated kernel) compiled with it as a constant: linked as
    in the OCP's functions, not called through its dispatcher."""

    @njit
    def loop(inner, out, buf, n, vs, ws):
        acc = 0.0
        for k in range(inner):
            grad(out, buf, 16, n, vs[k % vs.shape[0]], ws[k % ws.shape[0]])
            acc += out[0]
        return acc

    return loop


@njit(cache=True)
def _loop_jtw(inner, out, buf, n, ws):
    acc = 0.0
    for k in range(inner):
        kin.jtw_dq_flat_kernel(out, buf, 16, n, ws[k % ws.shape[0]])
        acc += out[0, 0]
    return acc


@njit(cache=True)
def _loop_grad(inner, out, buf, n, vs, ws):
    acc = 0.0
    for k in range(inner):
        kin.grad_wjv_flat_kernel(out, buf, 16, n, vs[k % vs.shape[0]], ws[k % ws.shape[0]])
        acc += out[0]
    return acc


def _stats(samples_s: np.ndarray) -> str:
    us = samples_s * 1e6
    return (
        f"median {np.median(us):8.3f} us   p99 {np.percentile(us, 99):8.3f} us   "
        f"worst {np.max(us):8.3f} us   (n={us.size})"
    )


def _time_njit(fn, args, inner: int, repeats: int) -> np.ndarray:
    """Per-call samples: (loop time - median empty-loop time) / inner."""
    fn(inner, *args)  # compile / load from cache
    base = np.empty(repeats)
    out = np.empty(repeats)
    for r in range(repeats):
        t0 = time.perf_counter()
        fn(0, *args)
        t1 = time.perf_counter()
        fn(inner, *args)
        t2 = time.perf_counter()
        base[r] = t1 - t0
        out[r] = t2 - t1
    return np.maximum(out - np.median(base), 0.0) / inner


def _time_python(call, calls: int) -> np.ndarray:
    for _ in range(100):
        call()
    out = np.empty(calls)
    for k in range(calls):
        t0 = time.perf_counter()
        call()
        out[k] = time.perf_counter() - t0
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000, help="Python API calls per function")
    ap.add_argument("--inner", type=int, default=10, help="kernel calls per njit loop")
    ap.add_argument("--repeats", type=int, default=20000, help="njit loops per kernel")
    a = ap.parse_args(argv)

    chain = panda()
    kd = kin.KinematicsData(chain)
    rng = np.random.default_rng(0)
    qs = rng.uniform(chain.q_min, chain.q_max, size=(64, 7))
    vs = rng.standard_normal((64, 7))
    ws = rng.standard_normal((64, 6))
    kd.update(Q_READY)
    buf, row, n = kd.buffer, kd.chain_row, chain.n
    o_tool, o_base = 16 * n, 16 * n + 16
    dJtw, g = np.empty((7, 7)), np.empty(7)
    work = np.empty_like(buf)
    gen = chain_kernels(chain)
    fk_gen = gen.fk_jacobian

    print(f"njit loop: {a.repeats} loops x {a.inner} calls = {a.repeats * a.inner} calls each")
    rows = [
        ("fk_jacobian_flat_kernel", _loop_fk_jac, (work, row, o_tool, o_base, qs, n)),
        ("codegen fk_jacobian (first-class)",
         lambda inner, *args: _loop_fk_jac_generated(fk_gen, inner, *args),
         (work, row, o_tool, o_base, qs, n)),
        ("jtw_dq_flat_kernel", _loop_jtw, (dJtw, buf, n, ws)),
        ("grad_wjv_flat_kernel", _loop_grad, (g, buf, n, vs, ws)),
        ("codegen grad_wjv", _loop_grad_generated(gen.grad_wjv), (g, buf, n, vs, ws)),
    ]
    for name, fn, args in rows:
        print(f"  {name:28s} {_stats(_time_njit(fn, args, a.inner, a.repeats))}")

    print(f"Python API: {a.calls} single calls each")
    q, v, w = Q_READY.copy(), vs[0].copy(), ws[0].copy()
    py_rows = [
        ("forward_kinematics", lambda: kin.forward_kinematics(chain, q)),
        ("jacobian", lambda: kin.jacobian(chain, q)),
        ("grad_wjv", lambda: kin.grad_wjv(chain, q, v, w)),
        ("KinematicsData.update", lambda: kd.update(q)),
        ("KinematicsData.jacobian_vector_derivative", lambda: kd.jacobian_vector_derivative(v)),
        (
            "KinematicsData.jacobian_transpose_derivative",
            lambda: kd.jacobian_transpose_derivative(w),
        ),  # fmt: skip
        ("KinematicsData.grad_wjv", lambda: kd.grad_wjv(v, w)),
    ]
    for name, call in py_rows:
        print(f"  {name:46s} {_stats(_time_python(call, a.calls))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
