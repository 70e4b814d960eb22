"""The threshold contact model (16) with hysteresis and the stiffness mask."""

from __future__ import annotations

import numpy as np
import pytest

from mpic.interaction import contact as ct


# ------------------------------------------------------------------------------------------
# threshold (16)
# ------------------------------------------------------------------------------------------
def test_threshold_with_hysteresis_sequence():
    eps = np.array([1.0, 1.0, 1.0, 0.1, 0.1, 0.1])
    hys = np.array([0.5, 0.5, 0.5, 0.05, 0.05, 0.05])
    tc = ct.ThresholdContact(eps, hys)
    z = lambda fz: np.array([0.0, 0.0, fz, 0.0, 0.0, 0.0])
    # pressing down gives negative F_z: |F_z| is what counts
    seq = [(-0.9, False), (-1.1, True), (-0.7, True), (-0.51, True), (-0.49, False),
           (-0.9, False), (1.2, True), (0.4, False)]  # fmt: skip
    for fz, expected in seq:
        mask = tc.update(z(fz))
        assert mask[2] == expected, (fz, mask)
        assert not mask[[0, 1, 3, 4, 5]].any()
    tc.reset()
    assert not tc.in_contact.any()
    # moments use their own thresholds
    assert tc.update(np.array([0, 0, 0, 0.0, 0.2, 0]))[4]


def test_threshold_without_hysteresis_is_eq16():
    tc = ct.ThresholdContact(np.full(6, 2.0))
    F = np.array([2.5, -1.0, -3.0, 0.0, 2.0, -2.1])
    assert tc.update(F).tolist() == [True, False, True, False, False, True]
    assert tc.update(np.zeros(6)).tolist() == [False] * 6


def test_masked_stiffness():
    K = np.diag([1.0, 2.0, np.inf, 4.0, 5.0, 6.0])
    K[0, 1] = K[1, 0] = 0.5
    m = np.array([True, False, True, False, False, False])
    Km = ct.masked_stiffness(K, m)
    assert Km[0, 0] == 1.0 and Km[2, 2] == np.inf
    assert Km[0, 1] == 0.0 and Km[1, 1] == 0.0 and Km[3, 3] == 0.0


def test_threshold_bad_input():
    with pytest.raises(ValueError, match=r"epsilon: expected shape \(6,\)"):
        ct.ThresholdContact(np.ones(3))
    with pytest.raises(ValueError, match="epsilon: expected values > 0"):
        ct.ThresholdContact(np.zeros(6))
    with pytest.raises(ValueError, match="hysteresis: expected hysteresis <= epsilon"):
        ct.ThresholdContact(np.ones(6), np.full(6, 2.0))
    with pytest.raises(ValueError, match="hysteresis: expected values >= 0"):
        ct.ThresholdContact(np.ones(6), -np.ones(6))
    tc = ct.ThresholdContact(np.ones(6))
    with pytest.raises(ValueError, match=r"F_ext_task: expected shape \(6,\)"):
        tc.update(np.zeros(3))
    with pytest.raises(ValueError, match="F_ext_task: expected finite"):
        tc.update(np.full(6, np.nan))
    with pytest.raises(ValueError, match="mask: expected a bool array"):
        ct.masked_stiffness(np.eye(6), np.ones(6))
