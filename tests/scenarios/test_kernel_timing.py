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
    assert "kernels" not in run_bench(2, kernels=False, methods=("gradient",))


def test_bench_times_both_step_methods_the_scenarios_own_first():
    """`mpic bench` times GRAMPC's gradient step (the scenario's) and the Gauss-Newton step with
    its input-rate weight, each in its own closed-loop run; the top level is the scenario's."""
    from mpic.scenarios.bench import GAUSS_NEWTON_W_DU, bench_config

    r = run_bench(3, kernels=False)
    assert r["settings"]["step_method"] == "gradient"
    grad, gn = r["step_methods"]["gradient"], r["step_methods"]["gauss_newton"]
    for key in ("solve_ms_median", "solve_ms_p99", "solve_ms_max", "step_ms_median",
                "step_ms_p99", "step_ms_max"):
        assert r[key] == grad[key] and math.isfinite(gn[key]) and gn[key] > 0
    assert grad["rebuild_steps_pct"] == 0.0  # the gradient step builds no model
    assert gn["rebuild_steps_pct"] > 0.0  # the first step has none to reuse
    assert math.isfinite(gn["solve_ms_median_rebuilt"])
    cfg = bench_config(3, "gauss_newton")
    assert cfg.mpc.step_method == "gauss_newton" and cfg.mpc.w_du == (GAUSS_NEWTON_W_DU,) * 7
    assert bench_config(3, "gradient").mpc == bench_config(3).mpc
    with pytest.raises(ValueError, match="step_method"):
        bench_config(3, "newton")
    with pytest.raises(ValueError, match="methods"):
        run_bench(3, methods=("gauss_newton",))


def test_rebuild_stats_count_only_the_steps_that_solved():
    """A step without a solve (0 ms: a fallback, hold, back-off) repeats the solver's last
    rebuild count; it is neither a rebuilt nor a kept-model step."""
    from mpic.scenarios.bench import rebuild_stats

    solve = [0.3, 1.4, 0.0, 0.0, 0.25, 1.5]
    rebuilds = [0, 2, 2, 2, 0, 1]  # steps 2 and 3 did not solve: the count of step 1 stays
    out = rebuild_stats(solve, rebuilds, gauss_newton=True)
    assert out["rebuild_steps_pct"] == pytest.approx(50.0)  # 2 of the 4 solved steps
    assert out["solve_ms_median_rebuilt"] == pytest.approx(1.45)
    assert out["solve_ms_median_kept_model"] == pytest.approx(0.275)
    assert rebuild_stats([0.0, 0.0], [1, 1], True)["rebuild_steps_pct"] is None
    assert rebuild_stats(solve, [0] * 6, False) == {"rebuild_steps_pct": 0.0}
