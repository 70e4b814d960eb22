"""The paper's experiments on the simulated Panda: every acceptance bound of the scenarios issue,
asserted on the real closed loop (the same runs `mpic reproduce` makes); and the same tasks on
the other in-tree arms (``force-foam-iiwa14``, ``force-foam-ur5e``, ``chalk-iiwa14``: the
configs of ``mpic run force-foam --set robot.model=iiwa14`` etc. under their own names) against
the robots issue's bounds. Every run is the full scenario (the foam's 2.5 s simulated are quick
already; the chalk's 26.7 s are kept whole: the iiwa's largest errors are on the upper arc at
11-17 s, which a shortened run would leave out).

A bound this version does not meet has its ``known_cause`` in :mod:`mpic.scenarios.bounds`
(the one copy, which report.md and metrics.json print too); its test is a strict xfail, so it
fails loudly the day the bound is met (then remove the cause) -- the bound itself is never
loosened -- and it must stay within its ``ceiling`` (at most 1.25x the value measured when the
ceiling was set), so it cannot silently get worse either.
"""

import numpy as np
import pytest

from mpic.scenarios.bounds import ARM_SCENARIOS, BOUNDS, PAPER_SCENARIOS, evaluate_bounds
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import run

pytestmark = pytest.mark.slow

#: Timing bounds (solve_ms_*) are judged by `mpic reproduce` / `mpic bench`, not by a unit test:
#: these shared machines make wall-clock assertions flaky.
CHECKED = tuple(b for b in BOUNDS if not b.metric.startswith("solve_ms"))


@pytest.fixture(scope="session")
def paper_runs():
    return {name: run(SCENARIOS[name]())[1] for name in PAPER_SCENARIOS + ARM_SCENARIOS}


@pytest.mark.parametrize("bound", CHECKED, ids=[f"{b.scenario}: {b.text}" for b in CHECKED])
def test_bound(paper_runs, bound):
    (result,) = evaluate_bounds(paper_runs, bounds=(bound,))
    if bound.known_cause is not None:
        assert result.value is not None and result.value <= bound.ceiling, (
            f"{bound.scenario}: {bound.text}: known unmet, and now worse than its ceiling "
            f"{bound.ceiling:g}: measured {result.value!r}")
        assert result.status != "met", "now met: remove its known_cause in mpic.scenarios.bounds"
        pytest.xfail(f"known unmet ({bound.known_cause}); measured {result.value!r}")
    assert result.status == "met", f"{bound.scenario}: {bound.text}: measured {result.value!r}"


def test_same_seed_same_trajectory():
    from dataclasses import replace

    from mpic.scenarios.runner import simulate

    cfg = SCENARIOS["force-foam"]()
    cfg = replace(cfg, duration=0.6, sensor=replace(cfg.sensor, force_noise_std=0.05))
    a, b = simulate(cfg), simulate(cfg)
    for key in ("q", "q_d", "F_true", "F_est", "tool_pos"):
        np.testing.assert_array_equal(a[key], b[key])
    c = simulate(replace(cfg, seed=cfg.seed + 1))
    assert not np.array_equal(a["F_est"], c["F_est"])
