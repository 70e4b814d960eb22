"""force-tilted on the simulated Panda: the tilt rotates the normal and the task frame, and the
task-frame weights are what holds the tool in the plane. Its acceptance bounds (the force-foam
bounds along the tilted normal plus the in-plane drift) at 5, 10 and 15 degrees are checked
with every other scenario's in test_paper_bounds.py, from the one registry
(mpic.scenarios.bounds)."""

from dataclasses import replace

import numpy as np
import pytest

from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import run, surface_normal, task_frame

pytestmark = pytest.mark.slow


def _cfg(deg):
    cfg = SCENARIOS["force-tilted"]()
    return replace(cfg, environment=replace(cfg.environment, tilt_deg=deg))


def test_the_tilt_rotates_the_normal_and_the_task_frame():
    cfg = _cfg(15.0)
    a = np.radians(15.0)
    n = surface_normal(cfg)
    np.testing.assert_allclose(n, [0.0, -np.sin(a), np.cos(a)], atol=1e-15)
    R = task_frame(cfg)
    np.testing.assert_allclose(R[:, 2], n, atol=1e-15)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert cfg.mpc.weight_frame == "task"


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
