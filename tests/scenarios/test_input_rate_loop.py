"""The input-rate term in the closed loop: chalk's touch with 20 gradient iterations per step.

Without the term the well-converged plans brake harder than the 1 kHz command stream's
acceleration limits allow: the chalk meets the board at ~0.3 s with a force far beyond the
10 N limit and the safety layer backs off (contact lost). With ``mpc.w_du`` the OCP knows the
cost of the command's acceleration: the touch stays under the limit and the stream reaches
more of its targets in time (measured on the full run: benchmarks/input_rate_study.py)."""

from dataclasses import replace

import numpy as np
import pytest

from mpic.scenarios.metrics import compute_metrics
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import simulate

pytestmark = pytest.mark.slow


def _touch(w_du):
    cfg = SCENARIOS["chalk"]()
    cfg = replace(cfg, duration=1.0, mpc=replace(cfg.mpc, max_grad_iter=20, w_du=w_du))
    log = simulate(cfg)
    return compute_metrics(log, cfg), log


def test_the_rate_term_keeps_the_20_iteration_touch_inside_the_force_limit():
    plain, log0 = _touch(None)
    rated, log1 = _touch((1e-2,) * 7)
    assert plain["force_peak_N"] > 20.0  # the stream cannot brake the converged plan
    assert rated["force_peak_N"] <= 10.0  # chalk's peak-force bound
    assert rated["stream_limited"] < plain["stream_limited"]
    assert rated["fallbacks"] == 0 < plain["fallbacks"]
    assert np.all(np.isfinite(log1["q_d"]))
