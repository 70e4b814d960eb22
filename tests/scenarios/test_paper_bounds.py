"""The paper's experiments on the simulated Panda: every acceptance bound of the scenarios issue,
asserted on the real closed loop (the same runs `mpic reproduce` makes); and the same tasks on
the other in-tree arms (``force-foam-iiwa14``, ``force-foam-ur5e``, ``chalk-iiwa14``: the
configs of ``mpic run force-foam --set robot.model=iiwa14`` etc. under their own names) against
the robots issue's bounds; and force-tilted at each tilt of the bounds' ``VARIANTS``: one
registry (:func:`mpic.scenarios.bounds.cases`), one parametrisation. Every run is the full
scenario (the foam's 2.5 s simulated are quick already; the chalk's 26.7 s are kept whole: the
iiwa's largest errors are on the upper arc at 11-17 s, which a shortened run would leave out).

A bound this version does not meet has its ``KNOWN_UNMET`` entry in
:mod:`mpic.scenarios.bounds` (cause and ceiling, the one copy, which report.md and metrics.json
print too); its test is a strict xfail, so it fails loudly the day the bound is met (then
remove the entry) -- the bound itself is never loosened -- and it must stay within its
``ceiling`` (at most 1.25x the value measured when the ceiling was set), so it cannot silently
get worse either.
"""

from functools import cache

import numpy as np
import pytest

from mpic.scenarios.bounds import bounds_of, cases, evaluate_bounds
from mpic.scenarios.config import apply_overrides
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import run

pytestmark = pytest.mark.slow


def _cfg(name, variant):
    return apply_overrides(SCENARIOS[name](), [f"{k}={v!r}" for k, v in variant])


@cache
def _metrics(name, variant):
    """One run per (scenario, variant), made when a test first needs it."""
    return run(_cfg(name, variant))[1]


#: Every (scenario, variant, bound) of the one registry (mpic.scenarios.bounds). Timing bounds
#: (solve_ms_*) are judged by `mpic reproduce` / `mpic bench`, not by a unit test: these
#: shared machines make wall-clock assertions flaky.
CHECKED = [(name, variant, b) for name, variant in cases()
           for b in bounds_of(name, _cfg(name, variant)) if not b.timing]


def _id(name, variant, b):
    at = ",".join(f"{k.rsplit('.', 1)[-1]}={v:g}" for k, v in variant)
    return f"{name}{'@' + at if at else ''}: {b.text}"


@pytest.mark.parametrize("name, variant, bound", CHECKED, ids=[_id(*c) for c in CHECKED])
def test_bound(name, variant, bound):
    needed = {n: _metrics(n, ()) for n in bound.needs}
    (result,) = evaluate_bounds({**needed, name: _metrics(name, variant)}, bounds=(bound,))
    if bound.known_cause is not None:
        assert result.value is not None and result.value <= bound.ceiling, (
            f"{name}: {bound.text}: known unmet, and now worse than its ceiling "
            f"{bound.ceiling:g}: measured {result.value!r}")
        assert result.status != "met", "now met: remove its KNOWN_UNMET entry (bounds.py)"
        pytest.xfail(f"known unmet ({bound.known_cause}); measured {result.value!r}")
    assert result.status == "met", f"{name}: {bound.text}: measured {result.value!r}"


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
