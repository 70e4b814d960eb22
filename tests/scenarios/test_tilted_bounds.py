"""force-tilted on the simulated Panda at 5, 10 and 15 degrees: the force-foam bounds along the
tilted normal plus the in-plane drift, with the weights in the contact's task frame. A bound
this version does not meet is a strict xfail with its known cause (mpic.scenarios.bounds)."""

from dataclasses import replace

import numpy as np
import pytest

from mpic.scenarios.bounds import (
    EXTRA_BOUNDS,
    TILT_DEGREES,
    evaluate_bounds,
    tilted_cause,
    tilted_ceiling,
)
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import run, surface_normal, task_frame

pytestmark = pytest.mark.slow

CHECKED = tuple(b for b in EXTRA_BOUNDS if b.scenario == "force-tilted"
                and not b.metric.startswith("solve_ms"))


def _cfg(deg):
    cfg = SCENARIOS["force-tilted"]()
    return replace(cfg, environment=replace(cfg.environment, tilt_deg=deg))


@pytest.fixture(scope="module")
def tilted_runs():
    return {deg: run(_cfg(deg))[1] for deg in TILT_DEGREES}


def test_the_tilt_rotates_the_normal_and_the_task_frame():
    cfg = _cfg(15.0)
    a = np.radians(15.0)
    n = surface_normal(cfg)
    np.testing.assert_allclose(n, [0.0, -np.sin(a), np.cos(a)], atol=1e-15)
    R = task_frame(cfg)
    np.testing.assert_allclose(R[:, 2], n, atol=1e-15)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert cfg.mpc.weight_frame == "task"


@pytest.mark.parametrize("deg", TILT_DEGREES)
@pytest.mark.parametrize("bound", CHECKED, ids=[b.text for b in CHECKED])
def test_bound(tilted_runs, deg, bound):
    (result,) = evaluate_bounds({"force-tilted": tilted_runs[deg]}, bounds=(bound,))
    known = tilted_cause(deg, bound)
    if known is not None:
        assert result.status != "met", "now met: remove its cause in mpic.scenarios.bounds"
        ceiling = tilted_ceiling(deg, bound)
        assert result.value is not None and result.value <= ceiling, (
            f"{deg} deg: {bound.text}: known unmet, and now worse than its ceiling {ceiling:g}: "
            f"measured {result.value!r}")
        pytest.xfail(f"known unmet ({known}); measured {result.value!r}")
    assert result.status == "met", f"{deg} deg: {bound.text}: measured {result.value!r}"


def test_world_frame_weights_are_not_free_along_the_normal():
    # the finding behind the task-frame weights: world-frame weights (world x, y stiff, world z
    # free) press the tool straight down world z, so compressing the foam by d = 2 N / 500 N/m
    # along the tilted normal slides it d tan(15 deg) = 1.07 mm along the plane; the task-frame
    # weights (free along the normal, stiff in the plane) hold it there
    cfg = _cfg(15.0)
    world = run(replace(cfg, mpc=replace(cfg.mpc, weight_frame="world")))[1]
    task = run(cfg)[1]
    slide = 2.0 / 500.0 * np.tan(np.radians(15.0)) * 1e3
    assert world["drift_inplane_mm"] == pytest.approx(slide, abs=0.15)
    assert task["drift_inplane_mm"] < 0.5 * slide
