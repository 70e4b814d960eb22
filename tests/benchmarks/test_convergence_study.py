"""benchmarks/convergence_study.py replays solver calls captured from the closed loop: the
replay must be the closed loop's call itself, bit for bit (issue 11's evidence rests on it; a
capture that missed the problem's constants once replayed the chalk calls without the force
dynamics)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "convergence_study.py"
_spec = importlib.util.spec_from_file_location("convergence_study", _PATH)
cs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cs)


@pytest.fixture(scope="module")
def chalk_call():
    rec, base = cs.capture("chalk", (300,))
    return rec[0], base


@pytest.mark.slow
def test_replay_is_the_closed_loops_call_bit_for_bit(chalk_call):
    r, base = chalk_call
    assert cs.check_replay(base, [r]) == [300]
    np.testing.assert_array_equal(base.workspace.unext, r["ws_out"][
        base._offs[cs.L.F["unext"]]:base._offs[cs.L.F["unext"] + 1]])


@pytest.mark.slow
def test_replay_check_sees_one_ulp_in_the_constants(chalk_call):
    r, base = chalk_call
    c = r["c"].copy()
    j = int(np.flatnonzero(c)[0])
    c[j] = np.nextafter(c[j], np.inf)
    with pytest.raises(RuntimeError, match="step 300 is not the closed loop's call"):
        cs.check_replay(base, [dict(r, c=c)])


@pytest.mark.slow
def test_capture_names_the_steps_it_did_not_see():
    with pytest.raises(RuntimeError, match=r"none at steps \[10000000\]"):
        cs.capture("force-foam", (10_000_000,))
