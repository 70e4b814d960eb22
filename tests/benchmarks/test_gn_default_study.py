"""benchmarks/gn_default_study.py compares the default (GRAMPC's gradient) with Gauss-Newton +
w_du on every scenario: its configs must differ from the registered ones in exactly the two
keys, and its bound table must judge a bound by the study's own runs."""

import importlib.util
from pathlib import Path

import pytest

from mpic.scenarios.registry import SCENARIOS

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "gn_default_study.py"
_spec = importlib.util.spec_from_file_location("gn_default_study", _PATH)
st = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(st)


@pytest.mark.parametrize("name", ["chalk", "force-foam-ur5e"])
def test_the_methods_change_only_step_method_and_w_du(name):
    cfg = SCENARIOS[name]()
    assert st.method_config(cfg, st.GRADIENT) == cfg
    gn = st.method_config(cfg, "gn 0.03")
    n = 6 if name.endswith("ur5e") else 7
    assert gn.mpc.step_method == "gauss_newton" and gn.mpc.w_du == (0.03,) * n
    assert (gn.mpc.__class__(**{**vars(gn.mpc), "step_method": cfg.mpc.step_method,
                                "w_du": cfg.mpc.w_du}) == cfg.mpc)
    assert gn.name == cfg.name and gn.environment == cfg.environment


def test_the_bound_table_reads_each_methods_own_runs():
    run = {"solve_ms": [0.1, 0.2, 0.3], "rebuild_steps_pct": 0.0, "load": "load 1"}
    good = {"overshoot_pct": 1.0}
    results = {"cases": {"force-rigid": ("force-rigid", ()),
                         "force-rigid-wrong": ("force-rigid-wrong", ())},
               "runs": {m: {"force-rigid": {**run, "metrics": good},
                            "force-rigid-wrong": {**run, "metrics": {"overshoot_pct": w}}}
                        for m, w in (("gradient", 50.0), ("gn 0.01", 2.0))}}
    lines = st.bound_table(results, ["gradient", "gn 0.01"])
    row = next(ln for ln in lines if "3 x force-rigid's" in ln)
    assert row.endswith("| 50 | 2 **not met** |")
