"""The command's compiled rate and joint limits against their NumPy definitions."""

import numpy as np

from mpic.control.limits import joint_limit_kernel, joints_of, rate_limit_kernel, scale_step_kernel


def test_rate_limit_is_the_clipped_step_and_names_the_joints():
    rng = np.random.default_rng(0)
    rate = np.full(7, 0.02)
    for _ in range(200):
        q_d, q_next = rng.normal(0, 1, 7), rng.normal(0, 1, 7)
        q_next[:3] = q_d[:3] + rng.normal(0, 0.01, 3)  # some inside the rate
        out = np.empty(7)
        mask = rate_limit_kernel(out, q_d, q_next, rate)
        step = q_next - q_d
        assert np.array_equal(out, q_d + np.clip(step, -rate, rate))  # bit for bit
        assert joints_of(mask, 7) == np.flatnonzero(np.abs(step) > rate).tolist()


def test_joint_limit_clips_in_place_and_names_the_joints():
    rng = np.random.default_rng(1)
    lo, hi = np.full(7, -1.0), np.full(7, 1.0)
    for _ in range(200):
        q = rng.normal(0, 1, 7)
        out = q.copy()
        mask = joint_limit_kernel(out, lo, hi)
        assert np.array_equal(out, np.clip(q, lo, hi))
        assert joints_of(mask, 7) == np.flatnonzero((q < lo) | (q > hi)).tolist()


def test_nothing_to_limit_is_mask_zero():
    out = np.empty(3)
    assert rate_limit_kernel(out, np.zeros(3), np.full(3, 0.01), np.full(3, 0.01)) == 0
    assert joint_limit_kernel(out, -np.ones(3), np.ones(3)) == 0
    assert joints_of(0, 3) == []


def test_scale_step_keeps_the_direction_and_the_rate():
    q_d = np.array([0.1, -0.2, 0.3])
    rate = np.array([0.01, 0.02, 0.05])
    out = np.empty(3)
    step = np.array([0.04, 0.01, -0.05])  # joint 0 at 4x its rate: the whole step x 1/4
    mask = scale_step_kernel(out, q_d, q_d + step, rate)
    assert joints_of(mask, 3) == [0]
    np.testing.assert_allclose(out - q_d, step / 4, rtol=0, atol=1e-15)
    assert np.all(np.abs(out - q_d) <= rate * (1 + 1e-12))
    # within the rate: unchanged, bit for bit, and no mask
    small = q_d + 0.5 * rate
    assert scale_step_kernel(out, q_d, small, rate) == 0
    np.testing.assert_array_equal(out, small)
