import pytest

from mpic.scenarios import bounds as B
from mpic.scenarios.report import BOUNDS as REPORT_BOUNDS


def _result(scenario, text, value, metrics=None):
    (b,) = [b for b in B.BOUNDS if b.scenario == scenario and b.text == text]
    metrics = metrics or {scenario: {b.metric: value}}
    (r,) = B.evaluate_bounds(metrics, bounds=(b,))
    return r


def test_one_copy_of_the_bounds():
    assert REPORT_BOUNDS is B.BOUNDS  # report.py re-exports, it does not copy


def test_one_registry_keyed_by_scenario():
    # every scenario's bounds in one mapping; BOUNDS (report.md, mpic reproduce) is the paper's
    # and the arms' part of it, the rest is EXTRA_SCENARIOS, each bound in exactly one place
    assert set(B.SCENARIO_BOUNDS) == set(B.PAPER_SCENARIOS + B.ARM_SCENARIOS
                                         + B.EXTRA_SCENARIOS)
    assert B.EXTRA_SCENARIOS == ("force-tilted",)
    assert tuple(b for n in B.PAPER_SCENARIOS + B.ARM_SCENARIOS
                             for b in B.SCENARIO_BOUNDS[n]) == B.BOUNDS
    for name, bounds in B.SCENARIO_BOUNDS.items():
        assert bounds and all(b.scenario == name for b in bounds)
        assert len({b.text for b in bounds}) == len(bounds)
        assert B.bounds_of(name) is bounds
    assert B.bounds_of("no-such-scenario") == ()
    assert B.cases().count(("chalk", ())) == 1
    assert [v for n, v in B.cases() if n == "force-tilted"] == [
        (("environment.tilt_deg", d),) for d in B.TILT_DEGREES]


def test_known_unmet_bounds_name_real_bounds_and_carry_cause_and_ceiling():
    texts = {(b.scenario, b.text) for bounds in B.SCENARIO_BOUNDS.values() for b in bounds}
    assert {(n, t) for n, t, _ in B.KNOWN_UNMET} <= texts
    variants = {n: set(v) | {()} for n, v in B.VARIANTS.items()}
    for (name, _text, variant), known in B.KNOWN_UNMET.items():
        assert variant in variants.get(name, {()})
        assert isinstance(known, B.KnownUnmet)
    known = [b for b in B.BOUNDS if b.known_cause]
    assert {(b.scenario, b.metric) for b in known} >= {
        ("force-rigid", "steady_state_error_N"), ("chalk", "position_rms_mm")}
    with pytest.raises(ValueError, match="ceiling"):
        B.KnownUnmet("a cause long enough to say why it is not met", 1.3, measured=1.0)
    with pytest.raises(ValueError, match="cause"):
        B.KnownUnmet("short", 1.0, measured=1.0)


def test_a_variants_known_gap_applies_to_that_variant_only(monkeypatch):
    from mpic.scenarios.config import apply_overrides
    from mpic.scenarios.registry import SCENARIOS

    drift = "drift_inplane_mm <= 1 mm"
    key = ("force-tilted", drift, (("environment.tilt_deg", 15.0),))
    monkeypatch.setitem(B.KNOWN_UNMET, key, B.KnownUnmet(
        "at 15 deg the tool drifts in the plane after contact", 1.42, measured=1.14))
    (b,) = [b for b in B.bounds_of("force-tilted") if b.text == drift]
    assert b.known_cause is None  # the registry's config is at 10 deg
    for tilt, known in ((15.0, True), (10.0, False), (5.0, False)):
        cfg = apply_overrides(SCENARIOS["force-tilted"](), [f"environment.tilt_deg={tilt}"])
        (r,) = [b for b in B.bounds_of("force-tilted", cfg) if b.text == drift]
        assert (r.ceiling == 1.42) is known and (r.known_cause is not None) is known
    # a variant's entry wins over the scenario-wide one
    monkeypatch.setitem(B.KNOWN_UNMET, ("force-tilted", drift, ()), B.KnownUnmet(
        "everywhere the tool drifts in the plane after contact", 1.2, measured=1.0))
    cfg = apply_overrides(SCENARIOS["force-tilted"](), ["environment.tilt_deg=15"])
    assert B.known_unmet(b, cfg).ceiling == 1.42 and B.known_unmet(b).ceiling == 1.2


def test_every_known_unmet_bound_has_a_ceiling_beyond_the_bound():
    for b in B.BOUNDS:
        if b.known_cause is None:
            assert b.ceiling is None
            continue
        # a value at the ceiling still fails the bound: the ceiling only stops it getting worse
        assert b.ceiling > 0 and not b.check(b.ceiling, {})
        assert _result(b.scenario, b.text, b.ceiling).status == "not met"
    for (name, text, _v), known in B.KNOWN_UNMET.items():
        (b,) = [b for b in B.SCENARIO_BOUNDS[name] if b.text == text]
        assert not b.check(known.ceiling, {}) and not b.check(known.measured, {})


def test_cause_of_each_kind_of_unmet_bound():
    sse = "steady_state_error_N <= 0.02 N"
    assert B.cause(_result("force-rigid", sse, 0.01)) == ""  # met
    known = B.cause(_result("force-rigid", sse, 0.03))
    assert known == "known limitation: " + B.KNOWN_UNMET[("force-rigid", sse, ())].cause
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
