"""What every metric of ``metrics.json`` (and of the benchmark) means, with its unit and window:
the glossary of ``report.md``. The definitions themselves are the code of
:mod:`mpic.scenarios.metrics`; this is their one-line reading.

Every force metric uses the TRUE contact force along the contact axis (the simulator's, not the
observer's estimate the controller sees), in the sign convention of the wrench the robot exerts
on the environment (pressing down onto the table or foam is negative, into the board positive).
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["GLOSSARY", "BENCH_GLOSSARY", "define", "setting_values"]

#: metric -> (definition with unit and window, the config keys that set its window/threshold).
GLOSSARY: dict[str, tuple[str, tuple[str, ...]]] = {
    "contact_time_s": (
        "first time the force along the contact axis exceeds the contact threshold in "
        "magnitude [s]", ("metrics.contact_threshold_N",)),
    "settling_time_after_contact_s": (
        "time from contact until the force enters, and stays to the end of the run, the band "
        "of +-settle_band_pct % around the setpoint [s]; none if it is outside at the end",
        ("metrics.settle_band_pct",)),
    "overshoot_pct": (
        "largest excess of the force beyond the setpoint, in the setpoint's direction, after "
        "contact, in % of |setpoint| (0 if it never passes it) [%]", ()),
    "steady_state_error_N": (
        "mean |force - setpoint| over the last steady_window_s of the run [N]",
        ("metrics.steady_window_s",)),
    "drift_inplane_mm": (
        "largest distance the tool moves in the surface plane (normal to the contact normal) "
        "from its position at contact to the end of the run [mm]",
        ("metrics.contact_threshold_N",)),
    "force_min_N": ("smallest force along the contact axis over the whole run [N]", ()),
    "force_max_N": ("largest force along the contact axis over the whole run [N]", ()),
    "constraint_violation_N": (
        "largest excess of the true wrench beyond the MPC's force box (mpc.F_min, mpc.F_max; "
        "components with a finite bound) over the whole run [N]; 0: the box was held",
        ("mpc.F_min", "mpc.F_max")),
    "rms_force_error_N": (
        "rms of (force - reference) over the rows from contact on and from force_rms_from_s "
        "on, where the reference lies inside the force box [N]",
        ("metrics.force_rms_from_s",)),
    "rms_force_error_all_N": (
        "as rms_force_error_N but over every row from contact on, whatever force_rms_from_s: "
        "includes the initial press towards the first reference value [N]", ()),
    "position_rms_mm": (
        "rms of the in-plane distance between the tool and the path reference, from settle_s "
        "on [mm]", ("metrics.settle_s",)),
    "position_max_mm": (
        "largest in-plane distance between the tool and the path reference, from settle_s on "
        "[mm]", ("metrics.settle_s",)),
    "force_mean_N": ("mean force into the board from settle_s on [N]", ("metrics.settle_s",)),
    "force_rms_error_N": (
        "rms of (force - reference) into the board from settle_s on [N]",
        ("metrics.settle_s",)),
    "contact_lost_s": (
        "time after the first contact with |force| below contact_lost_N (rows times the "
        "sample period) [s]", ("metrics.contact_lost_N",)),
    "solve_ms_median": (
        "median wall-clock time of the compiled MPC solve per 10 ms step [ms]; depends on the "
        "machine and its load", ()),
    "solve_ms_p99": ("99th percentile of the MPC solve time per step [ms]", ()),
    "solve_ms_max": (
        "largest MPC solve time of the run [ms] (includes the machine's own pauses)", ()),
    "step_ms_median": (
        "median time of the whole controller step: measurement checks, equivalent stiffness, "
        "references on the grid, the solve and the safety limits [ms]", ()),
    "step_ms_max": ("largest whole controller step of the run [ms]", ()),
    "fallbacks": (
        "MPC steps whose command came from the safety layer's fallback (an implausible "
        "measurement, a failed solve, the force limit, a contact loss, ...) instead of the "
        "solve [steps]", ()),
    "clamped": ("MPC steps whose command was rate- or joint-limit-clamped [steps]", ()),
    "duration_s": ("simulated time covered by the run [s]", ()),
    "reference_delay_s": ("how far the MPC's references ran behind the run's clock at the end: "
                          "a guarded approach makes the task wait [s]", ()),
    "force_peak_N": (
        "largest true force along the environment's normal at any 1 kHz physics step of the "
        "run (an impact the 10 ms means hide) [N]", ()),
    "velocity_violations": (
        "1 kHz samples at which some joint's commanded velocity exceeds the robot's limit "
        "(libfranka's rate check: what a real Panda would reject) [samples]", ()),
    "accel_violations": (
        "1 kHz samples at which some joint's commanded acceleration exceeds the robot's limit "
        "[samples]", ()),
    "jerk_violations": (
        "1 kHz samples at which some joint's commanded jerk exceeds the robot's limit "
        "[samples]", ()),
    "stream_limited": (
        "MPC steps whose target the jerk-limited 1 kHz command stream could not reach within "
        "the 10 ms period [steps]", ()),
}

#: The benchmark's keys (``bench.json``; ``mpic bench``).
BENCH_GLOSSARY: dict[str, str] = {
    "solve_ms_median": "median compiled MPC solve time per step [ms]",
    "solve_ms_p99": "99th percentile of the solve time [ms]",
    "solve_ms_max": "largest solve time [ms] (includes the machine's own pauses)",
    "step_ms_median": "median whole controller step [ms]",
    "step_ms_p99": "99th percentile of the whole controller step [ms]",
    "step_ms_max": "largest whole controller step [ms]",
    "deadline_overruns": "steps whose solve took longer than the 10 ms MPC period [steps]",
    "fallbacks": "steps whose command came from a fallback [steps]",
    "steps": "MPC steps timed",
    "rebuild_steps_pct": "steps whose Gauss-Newton iterations rebuilt the model (~1.2 ms each "
                         "quiet; 0 for the gradient step) [%]",
    "solve_ms_median_kept_model": "median solve time of the steps that kept the last model [ms]",
    "solve_ms_median_rebuilt": "median solve time of the steps that rebuilt it [ms]",
    "settings.step_method": "the scenario's iteration, the top-level figures' (step_methods.*: "
                            "each method's own run)",
    "settings.gauss_newton_w_du": "the input-rate weight the Gauss-Newton run uses on every "
                                  "joint [s^3/rad^2]",
}


def define(metric: str) -> str:
    """The metric's one-line definition (KeyError for an unknown metric)."""
    return GLOSSARY[metric][0]


def _get(cfg, dotted: str):
    obj = cfg
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _fmt(v) -> str:
    if isinstance(v, tuple):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def setting_values(metric: str, cfgs: Mapping[str, object]) -> list[str]:
    """For each config key that sets ``metric``'s window: ``"key = value (scenarios)"``, the
    scenarios grouped by value (``cfgs``: scenario name -> ScenarioConfig)."""
    from mpic.scenarios.config import _field_of

    out = []
    for key in GLOSSARY[metric][1]:
        unit = _field_of(key)[1].metadata["spec"].unit
        unit = f" {unit}" if unit and unit != "%" else unit
        by_value: dict[str, list[str]] = {}
        for name, cfg in cfgs.items():
            by_value.setdefault(_fmt(_get(cfg, key)) + unit, []).append(name)
        if by_value:
            parts = [f"{v} ({', '.join(names)})" for v, names in by_value.items()]
            out.append(f"`{key}` = " + "; ".join(parts))
    return out
