import copy
import json

import numpy as np
import pytest

from mpic.scenarios import config as C
from mpic.scenarios import report as R
from mpic.scenarios.bounds import ARM_SCENARIOS
from mpic.scenarios.config import EnvironmentConfig, ReferenceConfig, ScenarioConfig
from mpic.scenarios.metrics import make_log

_COMMON = {"solve_ms_median": 0.2, "solve_ms_p99": 0.5, "solve_ms_max": 0.8, "fallbacks": 0,
           "duration_s": 3.0, "velocity_violations": 0, "accel_violations": 0,
           "jerk_violations": 0}


def _good():
    step = {"contact_time_s": 0.5, "settling_time_after_contact_s": 0.55, "overshoot_pct": 1.0,
            "steady_state_error_N": 0.01, "force_peak_N": 2.1, **_COMMON}
    return {
        "force-foam": dict(step, notes=[]),
        "force-rigid": dict(step, overshoot_pct=4.0, notes=[]),
        "force-rigid-wrong": dict(step, overshoot_pct=30.0, notes=["a note"]),
        "force-sine": {"constraint_violation_N": 0.05, "rms_force_error_N": 0.2, **_COMMON},
        "chalk": {"position_rms_mm": 1.5, "force_mean_N": 5.2, "contact_lost_s": 0.0,
                  "force_peak_N": 6.0, **_COMMON},
        "force-foam-iiwa14": dict(step, notes=[]),
        "force-foam-ur5e": dict(step, notes=[]),
        "chalk-iiwa14": {"position_rms_mm": 4.0, "force_mean_N": 5.0, "contact_lost_s": 0.0,
                         "force_peak_N": 6.0, **_COMMON},
    }


def test_bounds_table_covers_the_issue():
    texts = {(b.scenario, b.metric) for b in R.BOUNDS}
    for name in R.PAPER_SCENARIOS:
        assert (name, "fallbacks") in texts and (name, "solve_ms_p99") in texts
    paper = [b for b in R.BOUNDS if b.scenario in R.PAPER_SCENARIOS]
    assert len([b for b in paper if b.metric == "overshoot_pct"]) == 4
    for name in R.PAPER_SCENARIOS + ARM_SCENARIOS:
        for m in ("velocity_violations", "accel_violations", "jerk_violations"):
            assert (name, m) in texts
    for name in ("force-foam", "force-rigid", "chalk"):
        assert (name, "force_peak_N") in texts
    assert len(paper) == (4 + 1) + (4 + 1) + 2 + 2 + (3 + 1) + 5 * 5
    # the robots issue: the foam task on the iiwa and the UR5e, the chalk on the iiwa
    arms = {(b.scenario, b.text) for b in R.BOUNDS if b.scenario in ARM_SCENARIOS}
    for name in ("force-foam-iiwa14", "force-foam-ur5e"):
        for text in ("0.4 s <= contact_time_s <= 0.6 s", "settling_time_after_contact_s <= 0.6 s",
                     "overshoot_pct <= 5 %", "steady_state_error_N <= 0.05 N"):
            assert (name, text) in arms
    assert ("chalk-iiwa14", "position_rms_mm <= 5 mm") in arms
    assert len(arms) == 2 * (4 + 1) + (3 + 1) + 3 * 5


def test_all_good_metrics_meet_every_bound():
    res = R.evaluate_bounds(_good())
    assert len(res) == len(R.BOUNDS)
    assert all(r.status == "met" for r in res), [r.bound.text for r in res if not r.met]


@pytest.mark.parametrize(
    "scenario, metric, value",
    [
        ("force-foam", "contact_time_s", 0.39),
        ("force-foam", "contact_time_s", 0.61),
        ("force-foam", "settling_time_after_contact_s", 0.61),
        ("force-foam", "overshoot_pct", 2.1),
        ("force-foam", "steady_state_error_N", 0.021),
        ("force-rigid", "overshoot_pct", 5.1),
        ("force-rigid", "settling_time_after_contact_s", None),
        ("force-rigid-wrong", "overshoot_pct", 19.9),
        ("force-sine", "constraint_violation_N", 0.11),
        ("force-sine", "rms_force_error_N", 0.31),
        ("chalk", "position_rms_mm", 2.01),
        ("chalk", "force_mean_N", 4.49),
        ("chalk", "force_mean_N", 5.51),
        ("chalk", "contact_lost_s", 0.01),
        ("chalk", "fallbacks", 1),
        ("force-sine", "solve_ms_p99", 1.01),
        ("force-foam", "force_peak_N", 4.01),
        ("force-rigid", "force_peak_N", None),
        ("chalk", "force_peak_N", 10.01),
        ("force-rigid-wrong", "velocity_violations", 1),
        ("force-sine", "accel_violations", 3),
        ("chalk", "jerk_violations", 1),
        ("force-foam", "jerk_violations", None),
    ],
)
def test_each_bound_fails_on_a_bad_value(scenario, metric, value):
    m = _good()
    m[scenario][metric] = value
    res = R.evaluate_bounds(m)
    failed = [r for r in res if r.status != "met"]
    assert failed and all(r.bound.scenario == scenario and r.bound.metric == metric
                          for r in failed)
    assert all(r.status == "not met" and r.value == value for r in failed)


def test_bound_edges_are_inclusive():
    m = _good()
    m["force-foam"].update(contact_time_s=0.4, settling_time_after_contact_s=0.6,
                           overshoot_pct=2.0, steady_state_error_N=0.02)
    m["chalk"].update(force_mean_N=5.5, position_rms_mm=2.0, force_peak_N=10.0)
    m["force-rigid"]["force_peak_N"] = 4.0
    m["force-sine"]["solve_ms_p99"] = 1.0
    assert all(r.met for r in R.evaluate_bounds(m))


def test_rigid_wrong_must_overshoot_three_times_rigid():
    m = _good()
    m["force-rigid"]["overshoot_pct"] = 10.0  # itself not met (> 5 %)
    m["force-rigid-wrong"]["overshoot_pct"] = 25.0  # >= 20 % but < 30 %
    res = {(r.bound.scenario, r.bound.text): r.status for r in R.evaluate_bounds(m)}
    assert res[("force-rigid-wrong", "overshoot_pct >= 20 %")] == "met"
    assert res[("force-rigid-wrong", "overshoot_pct >= 3 x force-rigid's")] == "not met"
    m["force-rigid-wrong"]["overshoot_pct"] = 30.0
    res = {(r.bound.scenario, r.bound.text): r.status for r in R.evaluate_bounds(m)}
    assert res[("force-rigid-wrong", "overshoot_pct >= 3 x force-rigid's")] == "met"
    # without force-rigid the ratio bound is not run, the absolute one still is
    del m["force-rigid"]
    res = {(r.bound.scenario, r.bound.text): r.status for r in R.evaluate_bounds(m)}
    assert res[("force-rigid-wrong", "overshoot_pct >= 3 x force-rigid's")] == "not run"
    assert res[("force-rigid-wrong", "overshoot_pct >= 20 %")] == "met"
    assert res[("force-rigid", "fallbacks = 0")] == "not run"


def _log(cfg, K=300):
    t = np.arange(K) * 0.01
    F = np.zeros((K, 6))
    F[:, 2] = np.where(t >= 0.5, -2.0, 0.0)
    Rf = np.zeros((K, 6))
    Rf[:, 2] = -2.0
    return make_log(t, 2, F_true=F, F_est=F, F_ref=Rf, solve_ms=np.full(K, 0.3),
                    step_ms=np.full(K, 0.4), q=np.random.default_rng(0).normal(size=(K, 7)))


def test_write_outputs_writes_every_file(tmp_path):
    cfg = ScenarioConfig(name="force-rigid", environment=EnvironmentConfig(kind="table"),
                         model=C.ModelConfig(stiffness=np.inf), duration=3.0)
    log = _log(cfg)
    paths = R.write_outputs(log, cfg, tmp_path / "run")
    assert set(paths) == {"log", "config", "metrics", "force", "solve_times"}
    assert all(p.exists() and p.stat().st_size > 0 for p in paths.values())
    assert C.load(paths["config"]) == cfg
    back = R.load_log(paths["log"])
    assert set(back) == set(log) and back["contact_axis"] == 2
    np.testing.assert_array_equal(back["q"], log["q"])
    m = json.loads(paths["metrics"].read_text())
    assert m["contact_time_s"] == pytest.approx(0.5)
    assert m["scenario"] == "force-rigid" and m["fallbacks"] == 0
    # given metrics are written as they are (non-finite -> null)
    p2 = R.write_outputs(log, cfg, tmp_path / "run2", metrics={"x": float("inf"), "y": 1})
    assert json.loads(p2["metrics"].read_text()) == {"x": None, "y": 1, "bounds": []}
    with pytest.raises(ValueError, match="cfg"):
        R.write_outputs(log, {"name": "x"}, tmp_path / "run3")


def test_write_report_marks_bounds_and_links_figures(tmp_path):
    m = _good()
    m["chalk"]["position_rms_mm"] = 3.25  # not met
    chalk_cfg = ScenarioConfig(name="chalk", reference=ReferenceConfig(kind="lissajous"),
                               environment=EnvironmentConfig(kind="board"),
                               description="chalk on a board")
    fig = tmp_path / "runs" / "chalk" / "chalk_path.png"
    fig.parent.mkdir(parents=True)
    fig.write_bytes(b"\x89PNG")
    results = {n: (copy.deepcopy(v), ScenarioConfig(name=n), {}) for n, v in m.items()}
    results["chalk"] = (m["chalk"], chalk_cfg, {"chalk_path": fig})
    bench = {"solve_ms": {"mean": 0.21, "max": 0.9}, "steps": 1000, "machine": "x86_64",
             "step_methods": {"gauss_newton": {"solve_ms_p99": 1.5, "rebuild_steps_pct": 16.2}}}
    out = tmp_path / "runs" / "report.md"
    brs = R.write_report(results, bench, out, errors={"extra": "RuntimeError: boom"})
    text = out.read_text()
    assert sum(not b.met for b in brs) == 1
    assert "**NOT MET**" in text and "position_rms_mm <= 2 mm | 3.25 | **NOT MET**" in text
    # each NOT MET with its value and a one-line cause, in the summary and the table
    (chalk,) = [b for b in R.BOUNDS if b.text == "position_rms_mm <= 2 mm"]
    assert (f"- `chalk`: position_rms_mm <= 2 mm, measured 3.25: known limitation: "
            f"{chalk.known_cause}") in text
    assert f"| **NOT MET** | known limitation: {chalk.known_cause} |" in text
    assert "## Metric definitions" in text and "- `position_rms_mm`: rms of the in-plane" in text
    assert f"**{len(R.BOUNDS) - 1} met**, **1 not met**" in text
    assert "](chalk/chalk_path.png)" in text  # relative to the report
    assert "chalk on a board" in text
    assert R.PAPER_TIMING in text and "solve_ms.mean | 0.21" in text
    # each method's figures under step_methods with the meaning of their own key
    p99 = R.BENCH_GLOSSARY["solve_ms_p99"]
    assert f"| step_methods.gauss_newton.solve_ms_p99 | 1.5 | {p99} |" in text
    assert "| step_methods.gauss_newton.rebuild_steps_pct | 16.2 | steps whose" in text
    assert "no overshoot" in text and "significant" in text  # paper's results
    assert "`extra`: RuntimeError: boom" in text
    assert "`force-rigid-wrong`: a note" in text
    # one row per metric in the big table
    for name, metrics in m.items():
        for k in metrics:
            if k != "notes":
                assert f"| {name} | {k} |" in text, (name, k)
    # without a bench
    R.write_report(results, None, out)
    assert "Benchmark not run." in out.read_text()


def test_tables_and_formatting():
    rows = R.metrics_rows({"force-foam": (_good()["force-foam"], ScenarioConfig(), {})})
    by = {r[1]: r for r in rows}
    assert by["overshoot_pct"][2:] == ["1", "none", "overshoot_pct <= 2 %", "met"]
    assert by["duration_s"][4:] == ["", ""]
    text = R.format_table(["a", "bb"], [["1", "x|y"]])
    assert text.splitlines()[0] == "a  bb"
    md = R.format_table(["a", "bb"], [["1", "x|y"]], markdown=True)
    assert "x\\|y" in md and md.startswith("| a | bb |")
    assert R.format_value(None) == "n/a" and R.format_value(0.123456) == "0.1235"
    assert R.format_value(np.int64(3)) == "3" and R.format_value(True) == "true"
    assert R.jsonable({"a": np.float64(np.nan), "b": np.arange(2), "c": np.bool_(True)}) == {
        "a": None, "b": [0, 1], "c": True}


def test_metrics_json_has_every_bound_of_the_scenario_with_its_status(tmp_path):
    m = dict(_good()["force-rigid-wrong"], scenario="force-rigid-wrong")
    rec = R.metrics_record(m)
    assert [b["bound"] for b in rec["bounds"]] == [
        b.text for b in R.BOUNDS if b.scenario == "force-rigid-wrong"]
    by = {b["bound"]: b for b in rec["bounds"]}
    assert by["overshoot_pct >= 20 %"] == {"bound": "overshoot_pct >= 20 %",
                                            "metric": "overshoot_pct", "value": 30.0,
                                            "status": "met", "cause": None}
    rel = by["overshoot_pct >= 3 x force-rigid's"]  # needs force-rigid's run
    assert rel["status"] == "not run" and "force-rigid" in rel["cause"]
    full = R.evaluate_bounds(_good())
    rel = {b["bound"]: b for b in R.metrics_record(m, full)["bounds"]}
    assert rel["overshoot_pct >= 3 x force-rigid's"]["status"] == "met"
