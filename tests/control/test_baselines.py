"""The baseline controllers: each law against a hand computation, and the controller protocol."""

import math

import numpy as np
import pytest

from mpic.control.baselines import (
    BASELINES,
    AdmittanceController,
    ImpedanceController,
    PIForceController,
)
from mpic.control.controller import Command
from mpic.control.protocol import Controller, TorqueCommand, joint_command, torque_of
from mpic.ocp.references import Constant, Function, PoseReference, References
from mpic.robot.chain import Tool, panda
from mpic.robot.kinematics import forward_kinematics, jacobian
from mpic.robot.panda import Q_READY

CHAIN = panda(Tool.pushing_tip(length=0.1))
N = np.array([0.0, 0.0, 1.0])
POSE0 = forward_kinematics(CHAIN, Q_READY)


def _refs(F=-2.0, moving=False):
    p0 = POSE0.position
    if moving:
        pos = Function(lambda t: p0 + np.outer(t, [0.1, 0.0, 0.0]), 3, "moving")
    else:
        pos = Constant(p0)
    return References(F=Constant([0, 0, F, 0, 0, 0]), pose=PoseReference(pos, POSE0.rotation))


def _press(F):
    return np.array([0.0, 0.0, -F, 0.0, 0.0, 0.0])


def test_pi_law_by_hand():
    pi = PIForceController(CHAIN, _refs(), N, k_p=5.0, k_i=10.0, dt=0.01)
    pi.reset(Q_READY)
    # out of contact: the feed-forward alone, no integration
    assert pi.force_command(2.0, 0.0) == 2.0 and pi.integral == 0.0
    cmd = pi.step(0.0, Q_READY, _press(0.1), dq=np.zeros(7))
    J = jacobian(CHAIN, Q_READY)
    assert isinstance(cmd, TorqueCommand) and cmd.position
    assert np.allclose(cmd.tau_ff, J.T @ np.array([0, 0, -2.0, 0, 0, 0]))
    # in contact (1.5 N measured): u = f_d + k_p e + k_i * (e dt) = 2 + 5*0.5 + 10*0.005
    cmd = pi.step(0.01, Q_READY, _press(1.5), dq=np.zeros(7))
    assert pi.in_contact
    u = 2.0 + 5.0 * 0.5 + 10.0 * 0.5 * 0.01
    assert np.allclose(cmd.tau_ff, J.T @ np.array([0, 0, -u, 0, 0, 0]))
    # the integral is clamped at integral_limit_N / k_i
    pi2 = PIForceController(CHAIN, _refs(), N, k_p=0.0, k_i=10.0, integral_limit_N=1.0)
    pi2.reset(Q_READY)
    pi2.in_contact = True
    for _ in range(1000):
        u = pi2.force_command(2.0, 0.0)
    assert u == pytest.approx(2.0 + 1.0)


def test_pi_joint_impedance_set_point_ignores_the_normal_in_contact():
    pi = PIForceController(CHAIN, _refs(), N, pd_lag=None)
    pi.reset(Q_READY)
    q = Q_READY.copy()
    q[3] += 0.02  # the tool moved (mostly along z); in contact the set point follows along n
    pi.in_contact = True
    for _ in range(5):
        cmd = pi.step(0.0, q, _press(1.0))
    p_cmd = forward_kinematics(CHAIN, cmd.q_d).position
    p_meas = forward_kinematics(CHAIN, q).position
    assert p_cmd[2] == pytest.approx(p_meas[2], abs=1e-6)
    assert np.allclose(p_cmd[:2], POSE0.position[:2], atol=1e-6)


def test_admittance_law_by_hand():
    adm = AdmittanceController(CHAIN, _refs(), N, mass=2.0, damping=400.0, dt=0.01)
    adm.reset(Q_READY)
    e = 1.5
    v = e / 400.0 + (0.0 - e / 400.0) * math.exp(-400.0 * 0.01 / 2.0)
    assert adm.advance(e) == pytest.approx(0.01 * v)
    assert adm.offset_rate == pytest.approx(v)
    v2 = e / 400.0 + (v - e / 400.0) * math.exp(-2.0)
    assert adm.advance(e) == pytest.approx(0.01 * v + 0.01 * v2)
    # a position command: the commanded tool moves down (inward) by the offset
    adm = AdmittanceController(CHAIN, _refs(), N, mass=0.1, damping=50.0, pd_lag=None)
    adm.reset(Q_READY)
    for k in range(30):
        cmd = adm.step(0.01 * k, Q_READY, _press(0.0))
    assert type(cmd) is Command
    p_cmd = forward_kinematics(CHAIN, cmd.q_d).position
    assert p_cmd[2] == pytest.approx(POSE0.position[2] - adm.offset, abs=1e-5)
    assert adm.offset == pytest.approx(30 * 0.01 * 2.0 / 50.0, rel=0.05)


def test_impedance_law_by_hand():
    imp = ImpedanceController(CHAIN, _refs(F=-3.0), N, k_t=1000.0, k_n=500.0, d_t=50.0,
                              d_n=80.0, k_r=20.0, d_r=2.0)
    imp.reset(Q_READY)
    e_p, e_r = np.array([0.01, -0.02, 0.004]), np.array([0.1, 0.0, -0.05])
    v, w = np.array([0.1, 0.0, -0.2]), np.array([0.0, 0.3, 0.0])
    F_ref = np.array([0, 0, -3.0, 0, 0, 0])
    want = np.array([1000 * 0.01 - 50 * 0.1, 1000 * -0.02, 500 * 0.004 - 80 * -0.2 - 3.0,
                     20 * 0.1, -2 * 0.3, 20 * -0.05])
    assert np.allclose(imp.wrench(e_p, e_r, v, w, F_ref), want)
    imp.in_contact = True  # no normal stiffness in contact
    want[2] = -80 * -0.2 - 3.0
    assert np.allclose(imp.wrench(e_p, e_r, v, w, F_ref), want)
    # at the reference pose, at rest: tau = J^T F_ref (the null-space term vanishes at q0)
    imp.reset(Q_READY)
    cmd = imp.step(0.0, Q_READY, _press(0.0), dq=np.zeros(7))
    assert isinstance(cmd, TorqueCommand) and not cmd.position
    assert joint_command(cmd) is None and np.allclose(cmd.q_d, Q_READY)
    J = jacobian(CHAIN, Q_READY)
    assert np.allclose(torque_of(cmd), J.T @ F_ref, atol=1e-9)


def test_impedance_damps_relative_to_the_reference_velocity():
    imp = ImpedanceController(CHAIN, _refs(moving=True), N, k_t=0.0, k_n=0.0, d_t=100.0,
                              d_n=0.0, k_r=0.0, d_r=0.0, k_ns=0.0, d_ns=0.0)
    imp.reset(Q_READY)
    J = jacobian(CHAIN, Q_READY)
    dq = np.linalg.pinv(J) @ np.array([0.1, 0, 0, 0, 0, 0])  # moving with the reference
    cmd = imp.step(0.0, Q_READY, _press(0.0), dq=dq)
    assert np.allclose(cmd.tau_ff, J.T @ np.array([0, 0, -2.0, 0, 0, 0]), atol=1e-6)


def test_force_reference_clipped_to_the_box():
    pi = PIForceController(CHAIN, _refs(F=-12.0), N, F_min=[-np.inf, -np.inf, -8, -np.inf,
                                                          -np.inf, -np.inf])
    pi.reset(Q_READY)
    cmd = pi.step(0.0, Q_READY, _press(0.0))
    J = jacobian(CHAIN, Q_READY)
    assert np.allclose(cmd.tau_ff, J.T @ np.array([0, 0, -8.0, 0, 0, 0]))


def test_lead_through_the_pd_lag():
    refs = _refs(moving=True)
    lag = np.full(7, 0.25)
    a = AdmittanceController(CHAIN, refs, N, pd_lag=lag, mass=1.0, damping=100.0)
    b = AdmittanceController(CHAIN, refs, N, pd_lag=None, mass=1.0, damping=100.0)
    for c in (a, b):
        c.reset(Q_READY)
    for k in range(20):
        ca, cb = a.step(0.01 * k, Q_READY, _press(0.0)), b.step(0.01 * k, Q_READY, _press(0.0))
    # the lead is the reference velocity through the lag: 0.25 s * 0.1 m/s = 25 mm along x
    d = forward_kinematics(CHAIN, ca.q_d).position - forward_kinematics(CHAIN, cb.q_d).position
    assert d[0] == pytest.approx(0.025, rel=0.05)


def test_command_limits_and_nonfinite_measurement():
    adm = AdmittanceController(CHAIN, _refs(), N, mass=0.01, damping=1.0)
    adm.reset(Q_READY)
    cmd = adm.step(0.0, Q_READY, _press(-50.0))  # a huge error: the rate limit holds
    assert cmd.clamped and np.all(np.abs(cmd.q_d - Q_READY) <= CHAIN.dq_max * 0.01 + 1e-12)
    cmd = adm.step(0.01, np.full(7, np.nan), _press(0.0))
    assert cmd.fallback and np.all(np.isfinite(cmd.q_d))
    with pytest.raises(RuntimeError, match="reset"):
        PIForceController(CHAIN, _refs(), N).step(0.0, Q_READY, np.zeros(6))
    with pytest.raises(ValueError, match="normal"):
        PIForceController(CHAIN, _refs(), [0, 0, 0])
    with pytest.raises(ValueError, match="k_p"):
        PIForceController(CHAIN, _refs(), N, k_p=-1)
    with pytest.raises(ValueError, match=r"dt: expected a finite value > 0, got 0"):
        PIForceController(CHAIN, _refs(), N, dt=0)
    with pytest.raises(ValueError, match=r"pd_lag: expected values >= 0 s, got"):
        PIForceController(CHAIN, _refs(), N, pd_lag=-np.ones(7))
    with pytest.raises(ValueError, match=r"pd_lag: expected shape \(7,\) \[s\], got \(6,\)"):
        PIForceController(CHAIN, _refs(), N, pd_lag=np.ones(6))
    with pytest.raises(ValueError, match="F_min, F_max"):
        PIForceController(CHAIN, _refs(), N, F_min=np.full(6, 1.0), F_max=np.zeros(6))
    with pytest.raises(ValueError, match=r"^normal: expected a non-zero vector of finite length, "
                                         r"got array\(\[0., 0., 0.\]\)$"):
        PIForceController(CHAIN, _refs(), [0, 0, 0])
    with pytest.raises(ValueError, match=r"^normal: expected shape \(3,\), got \(2,\)$"):
        PIForceController(CHAIN, _refs(), [0, 1.0])
    with pytest.raises(ValueError, match=r"^F_max: expected no NaN \[N, N\*m\] \(\+-inf allowed\) "
                                         r"\(\+-inf: no bound\), got "):
        PIForceController(CHAIN, _refs(), N, F_max=np.r_[np.nan, np.full(5, np.inf)])
    with pytest.raises(ValueError, match=r"^F_min: expected shape \(6,\) \[N, N\*m\] "):
        PIForceController(CHAIN, _refs(), N, F_min=np.zeros(3))
    box = PIForceController(CHAIN, _refs(), N, F_min=np.full(6, -np.inf), F_max=[5.0] * 6)
    assert box.F_min.tolist() == [-np.inf] * 6 and box.F_max.tolist() == [5.0] * 6


@pytest.mark.parametrize("kind", sorted(BASELINES))
def test_baselines_satisfy_the_protocol(kind):
    ctrl = BASELINES[kind](CHAIN, _refs(), N)
    assert isinstance(ctrl, Controller)
    ctrl.reset(Q_READY, 0.0)
    cmd = ctrl.step(0.0, Q_READY, np.zeros(6), dq=np.zeros(7), q_d=Q_READY)
    assert isinstance(cmd, Command) and cmd.q_d.shape == (7,)
    assert np.all(np.isfinite(cmd.q_d)) and cmd.t == 0.0
