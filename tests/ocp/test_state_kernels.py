"""The OCP's compiled per-step writes against the NumPy code they replaced, bit for bit:
the initial state, the force lead, and the grid rows of :meth:`InteractionOCP.update` with
compiled references against the same references as Python functions."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mpic.interaction.plane import Plane
from mpic.ocp.problem import Constraints, InteractionOCP, Weights
from mpic.ocp.references import Constant, Function, PoseReference, References, Sampled
from mpic.ocp.state_kernels import initial_state_kernel, lead_kernel
from mpic.robot.chain import panda
from mpic.robot.kinematics import KinematicsData, orientation_error


def _initial_state_numpy(q, q_d, F, T, R_anchor, dq):
    n = q.shape[0]
    x = np.empty(2 * n + 12 + dq.shape[0])
    x[:n], x[n:2 * n], x[2 * n:2 * n + 6] = q, q_d, F
    x[2 * n + 6:2 * n + 9] = T[:3, 3]
    x[2 * n + 9:2 * n + 12] = orientation_error(T[:3, :3], R_anchor)
    x[2 * n + 12:] = dq
    return x


@pytest.mark.parametrize("lagged", [False, True])
def test_initial_state_kernel_is_the_numpy_state(lagged):
    rng = np.random.default_rng(2)
    chain = panda()
    kin = KinematicsData(chain)
    R, Ra, e3 = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    for it in range(100):
        q = rng.uniform(chain.q_min, chain.q_max)
        kin.update(q)
        q_d, F = q + rng.normal(size=7) * 1e-3, rng.normal(size=6)
        R_anchor = Rotation.random(random_state=it).as_matrix()
        if it % 4 == 0:
            R_anchor = kin.rotation  # the controller's anchor without a pose reference (a view)
        dq = rng.normal(size=7) if lagged else np.empty(0)
        x = np.empty(26 + dq.shape[0])
        initial_state_kernel(x, q, q_d, F, kin.T, R_anchor, dq, R, Ra, e3)
        assert np.array_equal(x, _initial_state_numpy(q, q_d, F, kin.T, R_anchor, dq))


def test_lead_kernel_adds_lag_times_the_rate_or_nothing():
    rng = np.random.default_rng(3)
    x, f = rng.normal(size=26), rng.normal(size=26)
    want = x.copy()
    want[14:20] += 0.01 * f[14:20]
    assert lead_kernel(x, f, 14, 0.01) and np.array_equal(x, want)
    f[16] = np.nan
    assert not lead_kernel(x, f, 14, 0.01) and np.array_equal(x, want)


def _ocp(refs):
    chain = panda()
    plane = Plane(point=[0.5, 0.0, 0.2], normal=[0.0, 0.0, 1.0], stiffness=500.0)
    return InteractionOCP(chain, np.full(7, 400.0), np.full(7, 40.0),
                          Weights(7, p=1.0, F=1.0), Constraints(), refs, horizon=0.3,
                          n_hor=30, contact=plane)


def test_update_with_compiled_references_is_update_with_functions():
    """Constant and Sampled references write the same grid rows as Python functions that
    compute the same values with NumPy (and the lead through the unchecked path equals the
    checked one)."""
    times = np.linspace(0.0, 5.0, 41)
    rng = np.random.default_rng(4)
    pos = 0.4 + 0.05 * rng.normal(size=(41, 3))
    q_ref = rng.normal(size=7) * 0.1
    F_val = np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])
    compiled = References(q=Constant(q_ref), F=Constant(F_val),
                          pose=PoseReference(Sampled(times, pos), np.eye(3)))
    interp = Sampled(times, pos)
    python = References(q=Function(lambda t: np.tile(q_ref, (t.shape[0], 1)), 7),
                        F=Function(lambda t: np.tile(F_val, (t.shape[0], 1)), 6),
                        pose=PoseReference(Function(interp, 3), np.eye(3)))
    a, b = _ocp(compiled), _ocp(python)
    K = rng.normal(size=(6, 6))
    R_anchor = Rotation.random(random_state=1).as_matrix()
    for t_k in (0.0, 0.013, 1.7, 4.8, 9.0):
        Pa = a.update(t_k, K, R_anchor, np.zeros(7), np.zeros(6), np.zeros(6)).copy()
        Pb = b.update(t_k, K, R_anchor, np.zeros(7), np.zeros(6), np.zeros(6))
        assert np.array_equal(Pa, Pb)
    x = rng.normal(size=a.layout.nx) * 0.1
    u = rng.normal(size=7) * 0.1
    assert np.array_equal(a.lead_wrench(x.copy(), u, 0.01, 0.5),
                          a.advance_wrench(x.copy(), u, 0.01, 0.5))


def test_initial_state_keeps_its_checks_and_defaults():
    ocp = _ocp(References())
    kin = KinematicsData(ocp.chain)
    q = np.full(7, 0.1)
    kin.update(q)
    x = ocp.initial_state(q, q, np.zeros(6), np.eye(3))  # the tool pose computed here
    assert np.array_equal(x, ocp.initial_state(q, q, np.zeros(6), np.eye(3), kin.T))
    assert np.array_equal(x, _initial_state_numpy(q, q, np.zeros(6), kin.T, np.eye(3),
                                                  np.empty(0)))


def test_update_writes_the_rows_numpy_would():
    """K̄ into the constant data and each reference into its grid columns -- a reference's
    values, the position shifted, the orientation error per row (a callable rotation) or one
    for all (a constant one), the current value for an absent one -- as NumPy assignments
    of the same values; a current value of the wrong shape is refused."""
    from mpic.robot.rotations import orientation_error_kernel

    rng = np.random.default_rng(9)
    times = np.linspace(0.0, 5.0, 41)
    pos = 0.4 + 0.05 * rng.normal(size=(41, 3))

    def rotations(t):
        return Rotation.from_rotvec(np.outer(t, [0.1, -0.2, 0.3])).as_matrix()

    full = References(q=Sampled(times, rng.normal(size=(41, 7))),
                      F=Sampled(times, rng.normal(size=(41, 6))),
                      pose=PoseReference(Sampled(times, pos), rotations))
    const_rot = References(pose=PoseReference(Sampled(times, pos),
                                              Rotation.random(random_state=3).as_matrix()))
    for refs in (full, const_rot, References()):
        ocp = _ocp(refs)
        lay = ocp.layout
        shift = rng.normal(size=3) * 1e-3
        for shifted in (False, True):
            ocp.shift_position_reference(shift if shifted else np.zeros(3))
            K = rng.normal(size=(6, 6))
            R_anchor = Rotation.random(random_state=5).as_matrix()
            q_now, F_now, p_now = rng.normal(size=7), rng.normal(size=6), rng.normal(size=6)
            t_k = 1.234
            P = ocp.update(t_k, K, R_anchor, q_now, F_now, p_now)
            t = t_k + ocp.tau
            want = np.zeros_like(P)
            want[:, lay.g_q_ref] = q_now if refs.q is None else refs.q(t)
            want[:, lay.g_f_ref] = F_now if refs.F is None else refs.F(t)
            if refs.pose is None:
                want[:, lay.g_p_ref] = p_now
            else:
                p = lay.g_p_ref.start
                want[:, p:p + 3] = refs.pose.position(t)
                if shifted:
                    want[:, p:p + 3] += shift
                e3 = np.empty(3)
                for i, R in enumerate(refs.pose.rotations(t)):
                    orientation_error_kernel(e3, np.ascontiguousarray(R), R_anchor)
                    want[i, p + 3:p + 6] = e3
            cols = np.r_[lay.g_q_ref, lay.g_f_ref, lay.g_p_ref]
            assert np.array_equal(P[:, cols], want[:, cols]), (refs, shifted)
            assert np.array_equal(ocp.constants[lay.c_kbar], K.reshape(-1))
    with pytest.raises(ValueError, match="q_now"):
        ocp.update(0.0, K, R_anchor, np.zeros(6), F_now, p_now)
    with pytest.raises(ValueError, match="K_bar"):
        ocp.update(0.0, np.zeros((3, 3)), R_anchor, q_now, F_now, p_now)
