from mpic.scenarios import bounds as B
from mpic.scenarios.report import BOUNDS as REPORT_BOUNDS


def _result(scenario, text, value, metrics=None):
    (b,) = [b for b in B.BOUNDS if b.scenario == scenario and b.text == text]
    metrics = metrics or {scenario: {b.metric: value}}
    (r,) = B.evaluate_bounds(metrics, bounds=(b,))
    return r


def test_one_copy_of_the_bounds():
    assert REPORT_BOUNDS is B.BOUNDS  # report.py re-exports, it does not copy


def test_known_causes_name_real_bounds_and_say_why():
    known = [b for b in B.BOUNDS if b.known_cause]
    assert {(b.scenario, b.metric) for b in known} >= {
        ("force-rigid", "steady_state_error_N"), ("chalk", "position_rms_mm")}
    assert set(B._KNOWN_CAUSES) <= {(b.scenario, b.text) for b in B.BOUNDS + B.EXTRA_BOUNDS}
    tilted = {b.text for b in B.EXTRA_BOUNDS if b.scenario == "force-tilted"}
    assert all((d in B.TILT_DEGREES) and (t in tilted) for d, t in B._TILTED_CAUSES)
    assert set(B._TILTED_CEILINGS) == set(B._TILTED_CAUSES)
    for b in known:
        assert len(b.known_cause) > 30 and "\n" not in b.known_cause


def test_every_known_unmet_bound_has_a_ceiling_beyond_the_bound():
    assert set(B._CEILINGS) == set(B._KNOWN_CAUSES)
    for b in B.BOUNDS:
        if b.known_cause is None:
            assert b.ceiling is None
            continue
        # a value at the ceiling still fails the bound: the ceiling only stops it getting worse
        assert b.ceiling > 0 and not b.check(b.ceiling, {})
        assert _result(b.scenario, b.text, b.ceiling).status == "not met"


def test_cause_of_each_kind_of_unmet_bound():
    sse = "steady_state_error_N <= 0.02 N"
    assert B.cause(_result("force-rigid", sse, 0.01)) == ""  # met
    known = B.cause(_result("force-rigid", sse, 0.03))
    assert known == "known limitation: " + B._KNOWN_CAUSES[("force-rigid", sse)]
    timing = B.cause(_result("chalk", "solve_ms_p99 <= 1 ms", 4.0))
    assert "shared machine" in timing and "load average" in timing and "mpic bench" in timing
    other = B.cause(_result("chalk", "4.5 N <= force_mean_N <= 5.5 N", 6.0))
    assert "not a known limitation" in other
    none = _result("force-rigid", "settling_time_after_contact_s <= 0.6 s", None)
    assert none.status == "not met"
    assert B.cause(none, ["never settled: the force is outside +-5 % ..."]).startswith(
        "could not be computed: never settled")
    (wrong,) = [b for b in B.BOUNDS if b.needs]
    (r,) = B.evaluate_bounds({"force-rigid-wrong": {"overshoot_pct": 50.0}}, bounds=(wrong,))
    assert r.status == "not run" and "force-rigid" in B.cause(r)


def test_bound_records_are_json_ready():
    r = _result("chalk", "position_rms_mm <= 2 mm", 5.2)
    (rec,) = B.bound_records([r])
    assert rec == {"bound": "position_rms_mm <= 2 mm", "metric": "position_rms_mm",
                   "value": 5.2, "status": "not met", "cause": B.cause(r)}
    (ok,) = B.bound_records([_result("chalk", "contact_lost_s = 0", 0.0)])
    assert ok["status"] == "met" and ok["cause"] is None
