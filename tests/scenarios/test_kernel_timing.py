"""`mpic bench`'s per-kernel breakdown: every OCP kernel and the kinematics inside them, with
the calls per MPC step of Table I's settings (Heun, N = 30, 4 + 1 iterations)."""

import math

import pytest

from mpic.scenarios.bench import run_bench

pytestmark = pytest.mark.slow


def test_bench_reports_a_per_kernel_breakdown():
    r = run_bench(5)
    for key in ("solve_ms_median", "solve_ms_p99", "step_ms_median", "step_ms_p99"):
        assert math.isfinite(r[key]) and r[key] > 0
    k = r["kernels"]
    calls = {name: row["calls_per_step"] for name, row in k.items() if isinstance(row, dict)}
    # 5 forward passes of 30 + 29 f calls; 4 adjoints of 2 x 29 products
    assert calls["f"] == calls["f.fk_jacobian"] == calls["f.fk_jacobian_generic"] == 295
    assert calls["dfdx_vec"] == calls["dfdu_vec"] == calls["dfdx_vec.grad_wjv2"] == 232
    assert calls["dfdx_vec.grad_wjv2_generic"] == 232
    assert {"l", "dldx", "dldu", "h", "dhdx_vec", "dhdu_vec"} <= set(calls)
    for name, row in k.items():
        if isinstance(row, dict):
            assert math.isfinite(row["ns_median"]) and math.isfinite(row["us_per_step"]), name
            assert row["us_per_step"] == pytest.approx(row["ns_median"] * row["calls_per_step"]
                                                       / 1e3)
    top = [row["us_per_step"] for name, row in k.items() if isinstance(row, dict)
           and "." not in name]
    assert k["sum_us_per_step"] == pytest.approx(sum(top))


def test_bench_without_the_breakdown():
    assert "kernels" not in run_bench(2, kernels=False)
