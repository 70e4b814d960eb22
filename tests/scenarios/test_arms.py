"""The paper's tasks on the other in-tree arms (the robots issue): the registered
``force-foam-iiwa14``, ``force-foam-ur5e`` and ``chalk-iiwa14`` scenarios, the same configs as
``mpic run force-foam --set robot.model=iiwa14`` etc. with their own names, asserted against
their bounds in :mod:`mpic.scenarios.bounds` (the one copy ``mpic reproduce`` reports).

Every run is the full scenario (the foam's 2.5 s simulated are quick already; the chalk's
26.7 s are kept whole: its largest errors are on the upper arc at 11-17 s, which a shortened
run would leave out).
"""

import pytest
from bound_checks import assert_bound

from mpic.scenarios.bounds import ARM_SCENARIOS, BOUNDS, evaluate_bounds
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import run

pytestmark = pytest.mark.slow

#: Timing bounds are judged by `mpic bench` on an idle machine, never in a unit test.
CHECKED = tuple(b for b in BOUNDS if b.scenario in ARM_SCENARIOS and not b.timing)


@pytest.fixture(scope="module")
def arm_runs():
    return {name: run(SCENARIOS[name]())[1] for name in ARM_SCENARIOS}


@pytest.mark.parametrize("bound", CHECKED, ids=[f"{b.scenario}: {b.text}" for b in CHECKED])
def test_bound(arm_runs, bound):
    (result,) = evaluate_bounds(arm_runs, bounds=(bound,))
    assert_bound(result)
