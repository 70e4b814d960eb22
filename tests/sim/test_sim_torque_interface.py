"""The plant's torque interface: a feed-forward torque per period and the torque mode."""

import numpy as np
import pytest

from mpic.sim import FoamBlock, Plant, PlantConfig


def _plant(**kw):
    return Plant(PlantConfig(**kw))


def test_zero_feed_forward_is_bit_identical_to_the_law_alone():
    env = FoamBlock(surface_point=(0.5, 0.0, 0.2), normal=(0, 0, 1), stiffness=500.0)
    a, b = _plant(environment=env), _plant(environment=env)
    q0 = a.config.q0
    rng = np.random.default_rng(0)
    for _ in range(30):
        q_d = q0 + 0.01 * rng.standard_normal(7)
        ma = a.step(q_d)
        mb = b.step(q_d, tau_ff=np.zeros(7))
        assert np.array_equal(ma.q, mb.q) and np.array_equal(ma.tau_measured, mb.tau_measured)
        assert np.array_equal(ma.F_ext, mb.F_ext)


def test_feed_forward_adds_to_the_commanded_torque():
    # one physics step per period: the torque of the period is the law's at the start state
    p = _plant(control_dt=1e-3)
    q0 = p.config.q0
    tau_ff = np.array([1.0, -2.0, 0.5, 1.5, -0.3, 0.2, 0.1])
    q_d = q0 + 0.01
    m = p.step(q_d, tau_ff=tau_ff)
    cfg = p.config
    want = cfg.kp * (q_d - q0) + p.gravity_torque(q0) + tau_ff  # at rest: no D dq
    assert np.allclose(m.tau_measured, np.clip(want, -p.config.chain.tau_max,
                                               p.config.chain.tau_max), atol=1e-9)
    with pytest.raises(ValueError, match=r"tau_ff: expected shape \(7,\) \[N\*m\], got \(6,\)"):
        p.step(q0, tau_ff=np.zeros(6))
    with pytest.raises(ValueError, match=r"tau_ff: expected finite values \[N\*m\]"):
        p.step(q0, tau_ff=np.full(7, np.nan))


def test_torque_mode_is_gravity_compensation_plus_the_torque():
    p = _plant()
    q0 = p.config.q0
    # no torque: the robot floats at rest (gravity compensated, no PD)
    for _ in range(50):
        m = p.step(None)
    assert np.max(np.abs(m.q - q0)) < 1e-6
    assert np.allclose(m.q_d, m.q, atol=1e-6)
    assert np.allclose(m.tau_measured, p.gravity_torque(m.q), atol=1e-6)
    # a torque on joint 4 accelerates it freely (no PD spring pulls it back)
    tau = np.zeros(7)
    tau[3] = 2.0
    for _ in range(10):
        m = p.step(None, tau_ff=tau)
    assert m.dq[3] > 0.05
    assert m.tau_measured[3] == pytest.approx(p.gravity_torque(p.data.qpos[:7])[3] + 2.0,
                                              abs=0.05)
    # and back to position commands: the PD holds a new set point
    q_hold = m.q.copy()
    for _ in range(300):
        m = p.step(q_hold)
    assert np.max(np.abs(m.q - q_hold)) < 2e-3
