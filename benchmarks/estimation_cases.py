"""Online environment estimation: the mismatch cases, with the estimator on and off.

Cases (every one on the simulated Panda, the MPC fed the observer's wrench):

* ``force-rigid-wrong``: the rigid table while the model assumes 500 N/m;
* ``force-foam`` with the true/model stiffness ratio 0.1, 0.3, 3 and 10 (50, 150, 1500,
  5000 N/m against the model's 500 N/m), 3 s;
* ``force-foam`` nominal (500 N/m, as modelled), 3 s: what the estimate costs where the model
  is right (the contact time, bound 0.4-0.6 s);
* ``force-foam`` with the modelled surface 10 mm away from the real one (``model.surface_offset_m``
  -0.01: the real surface comes 10 mm early; +0.01: 10 mm late, 4 s), declared uncertain by
  10 mm (``safety.surface_uncertainty_m=0.01``: the guarded approach and the search of
  :class:`mpic.control.safety.SafetyConfig`).

Per run: overshoot, settling after contact, whether the force stays within 5 % of the setpoint
over the last second (no limit cycle), the peak pressing force against the force limit, and,
with the estimator, the time after contact from which the stiffness estimate stays within
20 % of the true stiffness. The bounds: overshoot <= 10 %, settled <= 1.0 s after contact, the
last second within 5 %, the estimate within 20 % by 0.5 s after contact, the peak within the
force limit.

Run: ``python benchmarks/estimation_cases.py [--json FILE] [--only NAME,...]
[--estimate on|off|both] [--set KEY=VALUE ...]`` (``--set``: an extra override for every case,
e.g. to try a guard speed).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path

import numpy as np

from mpic.control.safety import default_force_limit
from mpic.scenarios.config import apply_overrides
from mpic.scenarios.metrics import compute_metrics
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.report import jsonable
from mpic.scenarios.runner import simulate

#: name -> (scenario, overrides, true normal stiffness or None)
CASES: dict[str, tuple[str, list[str], float | None]] = {
    "foam-nominal": ("force-foam", ["duration=3"], 500.0),
    "rigid-wrong": ("force-rigid-wrong", [], None),
    **{f"foam-ratio-{k / 500:g}": ("force-foam", [f"environment.stiffness={k}",
                                                  "model.stiffness=500", "duration=3"], k)
       for k in (50.0, 150.0, 1500.0, 5000.0)},
    "foam-surface-10mm-early": ("force-foam", ["model.surface_offset_m=-0.01", "duration=3",
                                                "safety.surface_uncertainty_m=0.01"], 500.0),
    "foam-surface-10mm-late": ("force-foam", ["model.surface_offset_m=0.01", "duration=4",
                                               "safety.surface_uncertainty_m=0.01"], 500.0),
}


def evaluate(log, cfg, k_true: float | None) -> dict:
    """The case's numbers (module docstring)."""
    m = compute_metrics(log, cfg)
    a = int(log["contact_axis"])
    t = np.asarray(log["t"])
    F = np.asarray(log["F_true"])[:, a]
    r_set = float(np.asarray(log["F_ref"])[-1, a])
    last = t > t[-1] - 1.0 + 1e-9
    band = 0.05 * abs(r_set)
    limit = (cfg.safety.force_limit_N if cfg.safety.force_limit_N is not None
             else default_force_limit(cfg.reference.pressing_max()))
    out = {
        "overshoot_pct": m["overshoot_pct"],
        "settling_time_after_contact_s": m["settling_time_after_contact_s"],
        "contact_time_s": m["contact_time_s"],
        "last_second_max_error_N": float(np.max(np.abs(F[last] - r_set))),
        "last_second_within_5pct": bool(np.all(np.abs(F[last] - r_set) <= band)),
        "peak_pressing_N": float(np.max(-F)),  # 10 ms means
        "force_peak_1kHz_N": m.get("force_peak_N"),
        "force_limit_N": float(limit),
        "fallbacks": m["fallbacks"],
    }
    if "k_est" in log and k_true is not None and m["contact_time_s"] is not None:
        k = np.asarray(log["k_est"])
        bad = np.flatnonzero(~(np.abs(k - k_true) <= 0.2 * k_true))
        t_c = m["contact_time_s"]
        if bad.size == 0:
            t20 = float(t[0])
        elif bad[-1] == len(t) - 1:
            t20 = None
        else:
            t20 = float(t[bad[-1] + 1])
        out["estimate_final_N_per_m"] = float(k[-1])
        out["estimate_at_contact_plus_0.5s_N_per_m"] = float(np.interp(t_c + 0.5, t, k))
        out["estimate_within_20pct_after_contact_s"] = (None if t20 is None
                                                        else max(0.0, t20 - t_c))
        out["d0_final_mm"] = float(np.asarray(log["d0_est"])[-1] * 1e3)
    s = out["settling_time_after_contact_s"]
    out["met"] = {
        "overshoot<=10%": out["overshoot_pct"] is not None and out["overshoot_pct"] <= 10.0,
        "settled<=1.0s": s is not None and s <= 1.0,
        "last_second_within_5%": out["last_second_within_5pct"],
        "peak(1kHz)<=force_limit": (out["force_peak_1kHz_N"] is not None
                                    and out["force_peak_1kHz_N"] <= limit + 1e-9),
    }
    if "estimate_within_20pct_after_contact_s" in out:
        w = out["estimate_within_20pct_after_contact_s"]
        out["met"]["estimate_within_20%_by_0.5s"] = w is not None and w <= 0.5
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--only", default="", help="comma-separated case names")
    ap.add_argument("--out", type=Path, help="also write each run's outputs here")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="an extra config override for every case (repeatable)")
    ap.add_argument("--estimate", choices=("on", "off", "both"), default="both")
    args = ap.parse_args(argv)
    logging.getLogger("mpic").setLevel(logging.ERROR)  # the runs' fallback messages
    only = [s for s in args.only.split(",") if s]
    results = {}
    for name, (scenario, overrides, k_true) in CASES.items():
        if only and name not in only:
            continue
        for est in {"on": (True,), "off": (False,), "both": (True, False)}[args.estimate]:
            cfg = apply_overrides(SCENARIOS[scenario](), overrides + args.set
                                  + [f"model.estimate={'true' if est else 'false'}"])
            try:
                log = simulate(cfg)
                res = evaluate(log, cfg, k_true)
            except Exception as exc:
                res = {"error": f"{type(exc).__name__}: {exc}"}
            key = f"{name} [estimate {'on' if est else 'off'}]"
            results[key] = res
            if args.out is not None and "error" not in res:
                from mpic.scenarios.report import write_outputs

                write_outputs(log, cfg, args.out / f"{name}-{'on' if est else 'off'}")
            fmt = {k: (round(v, 4) if isinstance(v, float) and math.isfinite(v) else v)
                   for k, v in res.items()}
            print(f"{key}: {fmt}", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(jsonable(results), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
