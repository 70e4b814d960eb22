"""The controller's compiled per-step arithmetic against the NumPy expressions it replaced,
bit for bit (the closed loop is sensitive to the last bit)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mpic.control.step_kernels import (
    REF_F,
    REF_OK,
    REF_POSE,
    REF_Q,
    brake_along_normal_kernel,
    capped_stiffness_kernel,
    reference_check_kernel,
)
from mpic.robot.chain import panda
from mpic.robot.kinematics import jacobian


def _block(R):
    R6 = np.zeros((6, 6))
    R6[:3, :3] = R6[3:, 3:] = R
    return R6


@pytest.mark.parametrize("seed", range(3))
def test_capped_stiffness_is_the_numpy_expression(seed):
    rng = np.random.default_rng(seed)
    for it in range(300):
        R6 = _block(Rotation.random(random_state=seed * 1000 + it).as_matrix())
        J = rng.normal(size=(6, 7))
        if it % 7 == 0:
            J[:, :] = 0.0  # zero mobility: the 1e-12 floor
        inv_kd = 1.0 / rng.uniform(5.0, 50.0, 7)
        k = rng.uniform(0.0, 1e5, 6)
        k[rng.integers(6)] = np.inf  # a rigid direction: the cap
        dtau = 0.3 / 29
        Jt = R6.T @ J
        mobility = np.einsum("ij,j,ij->i", Jt, inv_kd, Jt)
        k_want = np.minimum(k, 1.0 / (dtau * np.maximum(mobility, 1e-12)))
        want = (R6 * k_want) @ R6.T
        out, k_got = np.empty((6, 6)), k.copy()
        capped_stiffness_kernel(out, J, R6, np.ascontiguousarray(R6.T), inv_kd, dtau, k_got,
                                np.empty((6, 7)), np.empty((6, 6)))
        assert np.array_equal(out, want) and np.array_equal(k_got, k_want)


def test_reference_check_names_the_first_non_finite_and_the_largest_press():
    rng = np.random.default_rng(0)
    cols = ((10, 17), (17, 23), (23, 29))
    F3, pressing = np.empty((30, 3)), np.empty(30)
    for _ in range(300):
        P = rng.normal(size=(30, 40))
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        F = P[:, 23:29]
        code, got = reference_check_kernel(P, *cols, n, F3, pressing)
        assert code == REF_OK and got == np.max(-(F[..., :3] @ n))
        code, got = reference_check_kernel(P, *cols, np.empty(0), F3, pressing)
        assert code == REF_OK and got == np.max(np.linalg.norm(F[..., :3], axis=-1))
    P = rng.normal(size=(30, 40))
    for col, want in ((12, REF_Q), (20, REF_POSE), (28, REF_F)):
        bad = P.copy()
        bad[7, col] = np.nan if want != REF_POSE else np.inf
        assert reference_check_kernel(bad, *cols, n, F3, pressing)[0] == want
    bad = P.copy()
    bad[0, 12] = bad[0, 28] = np.nan  # both: the first named
    assert reference_check_kernel(bad, *cols, n, F3, pressing)[0] == REF_Q


def test_along_normal_is_the_numpy_expression():
    from mpic.control.step_kernels import along_normal_kernel

    rng = np.random.default_rng(5)
    Jn, scaled = np.empty(7), np.empty(7)
    for _ in range(2000):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        J = rng.normal(size=(6, 7))
        gains = rng.uniform(5.0, 600.0, 7)
        want = (n @ J[:3]) @ ((n @ J[:3]) / gains)
        assert along_normal_kernel(n, J, gains, Jn, scaled) == want


def _brake_numpy(J, normal, ddq_max):
    """The controller's NumPy expression the kernel replaced."""
    n6 = np.concatenate([normal, np.zeros(3)])
    dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), n6)
    with np.errstate(divide="ignore"):
        return float(np.min(ddq_max / np.abs(dq)))


def test_brake_along_normal_is_the_numpy_solve():
    """Cholesky in place against NumPy's LU solve: to 1e-12 relative on the arm's and random
    full-rank Jacobians, to 1e-15 times the condition number of ``J J^T + 1e-6 I`` on
    near-singular ones (rank 5 and 3: the damping carries them; both solves' errors grow
    with it); a joint the normal motion does not use bounds nothing, NaN propagates."""
    rng = np.random.default_rng(5)
    A, y = np.empty((6, 6)), np.empty(6)
    chain = panda()
    worst = 0.0
    for it in range(600):
        if it % 3 == 0:
            q = rng.uniform(chain.q_min, chain.q_max)
            J = np.ascontiguousarray(jacobian(chain, q))
        else:
            J = rng.normal(size=(6, 7))
            if it % 5 == 0:
                J[5] = J[4]  # rank 5
            if it % 11 == 0:
                J[3:] = 0.0  # rank 3
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        ddq_max = rng.uniform(1.0, 20.0, 7)
        got = brake_along_normal_kernel(J, normal, ddq_max, A, y)
        want = _brake_numpy(J, normal, ddq_max)
        cond = np.linalg.cond(J @ J.T + 1e-6 * np.eye(6))
        worst = max(worst, abs(got - want) / want / max(1e-12, 1e-15 * cond))
    assert worst <= 1.0
    J = rng.normal(size=(6, 7))
    J[:, 3] = 0.0  # joint 3 moves nothing: no bound from it
    normal = np.array([0.0, 0.0, 1.0])
    got = brake_along_normal_kernel(J, normal, np.full(7, 10.0), A, y)
    assert np.isfinite(got) and got == pytest.approx(_brake_numpy(J, normal, np.full(7, 10.0)),
                                                     rel=1e-12)
    ddq = np.full(7, 10.0)
    ddq[2] = np.nan
    assert np.isnan(brake_along_normal_kernel(rng.normal(size=(6, 7)), normal, ddq, A, y))


def test_the_brake_kernels_cache_is_keyed_on_the_damping_source():
    """The damping is frozen into the cached kernel: its module must be one the cache key reads
    (an edit of DAMPING then recompiles instead of loading the old value)."""
    from mpic._numba_cache import reached_modules

    names = [m.__name__ for m in reached_modules(brake_along_normal_kernel.py_func)]
    assert "mpic.robot.pseudo_inverse" in names


def test_all_finite_is_numpy_isfinite_all():
    from mpic.control.step_kernels import all_finite_kernel

    rng = np.random.default_rng(6)
    for _ in range(200):
        a = rng.normal(size=int(rng.integers(0, 9)))
        if a.size and rng.random() < 0.5:
            a[rng.integers(a.size)] = rng.choice([np.nan, np.inf, -np.inf])
        assert all_finite_kernel(a) == bool(np.isfinite(a).all())


def test_blend_rows_is_the_numpy_expression():
    from mpic.control.step_kernels import blend_rows_kernel

    rng = np.random.default_rng(7)
    out = np.empty(7)
    for _ in range(500):
        u = rng.normal(size=(30, 7))
        i, w = int(rng.integers(0, 29)), float(rng.random())
        blend_rows_kernel(out, u, i, w)
        assert np.array_equal(out, (1.0 - w) * u[i] + w * u[i + 1])


@pytest.mark.parametrize("with_normal, braking", [(True, True), (True, False), (False, True)])
def test_supervise_step_is_the_supervisors_step_with_the_controllers_arguments(with_normal,
                                                                               braking):
    """One compiled call gives what :meth:`ContactSupervisor.step` gives with the arguments the
    controller computed in NumPy before (the compliance along the normal, and once there is a
    limit to brake for the held command's depth and the deceleration along the normal), in
    sentence, limit and state, over a random approach, press, bounce and loss; its depth limit
    is the unbraked one through :func:`braking_depth` run as Python, and it leaves the held
    command's kinematics in the workspace it was given (no acceleration limits: no braking)."""
    from mpic.control.step_kernels import along_normal_kernel, supervise_step_kernel
    from mpic.control.supervisor import ContactSupervisor, braking_depth_kernel, supervise_kernel
    from mpic.robot.kinematics import KinematicsData
    from mpic.robot.pseudo_inverse import damped_pinv

    chain = panda()
    rng = np.random.default_rng(8)
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785])
    kin, kin_ref, kin_cmd = KinematicsData(chain), KinematicsData(chain), KinematicsData(chain)
    kin.update(q0)
    n = np.array([0.0, 0.0, 1.0]) if with_normal else None
    point = kin.position.copy() + np.array([0.0, 0.0, -0.003])
    args = {"contact_force_N": 0.3, "contact_travel_m": 0.002, "loss_speed_m_s": 0.005}
    a, b, u = (ContactSupervisor(n, point, **args) for _ in range(3))  # u: never braked
    normal = np.empty(0) if n is None else n
    kp = np.full(7, 600.0)
    ddq_max = np.full(7, 10.0) if braking else np.empty(0)
    A, y, Jn, sc = np.empty((6, 6)), np.empty(6), np.empty(7), np.empty(7)
    seen = set()
    q = q0.copy()
    for it in range(1500):
        # the tool along the normal (a random walk into the surface) and a little off it
        dz = rng.normal(0.0002, 0.0008)
        q = q + damped_pinv(kin.J, np.array([0.0, 0.0, -dz, 0.0, 0.0, 0.0]))
        q = q + rng.normal(0.0, 1e-5, 7)
        q_cmd = q + rng.normal(0.0, 1e-3, 7)
        kin.update(q)
        d = 0.0 if n is None else float((point - kin.position) @ n)
        gone = (it // 150) % 3 == 2  # the surface gives way: no force however deep
        pressing = max(0.0, 800.0 * d + rng.normal(0.0, 0.2)) * (rng.random() < 0.9) * (not gone)
        dt, k_model, force = 0.01 * rng.choice([1.0, 2.0]), rng.choice([500.0, np.inf]), 10.0
        surface = None if rng.random() < 0.7 else 0.0005
        surf = np.nan if surface is None else surface
        extra = ()
        if n is None:
            compliance = 0.0
            why, cap = a.step(kin.tool_pos, pressing, dt, 0.0, 0.0, 0.0, None)
        else:
            compliance = float((n @ kin.J[:3]) @ ((n @ kin.J[:3]) / kp))
            assert compliance == along_normal_kernel(n, kin.J, kp, Jn, sc)
            if braking and (a.touched or pressing >= a.contact_force_N):
                kin_ref.update(q_cmd)
                extra = (a.depth(kin_ref.tool_pos),
                         brake_along_normal_kernel(kin.J, n, ddq_max, A, y), 0.01)
                seen.add("braked")
            why, cap = a.step(kin.tool_pos, pressing, dt, compliance, k_model, force, surface,
                              *extra)
        k_m = k_model if n is not None else 0.0
        f_N = force if n is not None else 0.0
        raw = supervise_kernel(*u.kernel_state, kin.tool_pos, pressing, dt, compliance, k_m,
                               f_N, surf, np.nan, np.inf, 0.0)
        res = supervise_step_kernel(
            *b.kernel_state, kin.tool_pos, pressing, dt, normal, kin.J, kp, Jn, sc, k_m, f_N,
            surf, ddq_max, A, y, *kin_cmd.fk_workspace, q_cmd, 0.01)
        want = raw[3]
        if extra and not np.isnan(want):
            want = braking_depth_kernel.py_func(want, *extra)
            assert np.array_equal(kin_cmd.buffer, kin_ref.buffer)
            assert np.array_equal(kin_cmd.q, q_cmd) and np.array_equal(kin_cmd.tool_pos,
                                                                      kin_ref.tool_pos)
        assert res[:3] == raw[:3] and (res[3] == want or np.isnan(res[3]) and np.isnan(want))
        why_b, cap_b = b.verdict(*res)
        assert why == why_b and (cap is None) == (cap_b is None)
        if cap is not None:
            assert np.array_equal(cap.A, cap_b.A) and np.array_equal(cap.b, cap_b.b)
        for sa, sb, su in zip(a.kernel_state, b.kernel_state, u.kernel_state, strict=True):
            assert np.array_equal(sa, sb, equal_nan=True) and np.array_equal(sa, su,
                                                                              equal_nan=True)
        seen.add("capped" if cap is not None else "free")
        seen.add("lost" if why else "kept")
        if why is not None and rng.random() < 0.3:
            a.reset(), b.reset(), u.reset()
            q = q0.copy()
    assert {"free", "kept"} <= seen
    if with_normal:
        assert {"capped", "lost"} <= seen
        assert ("braked" in seen) == braking


def test_limit_probe_is_the_rate_limit_the_kinematics_and_each_sets_violation():
    from mpic.control.limits import rate_limit_kernel
    from mpic.control.step_kernels import limit_probe_kernel
    from mpic.control.workspace import HalfSpaces
    from mpic.robot.kinematics import KinematicsData

    chain = panda()
    rng = np.random.default_rng(10)
    kin, ref = KinematicsData(chain), KinematicsData(chain)
    rate = np.full(7, 0.02)
    viol = np.empty(3)
    kinds = set()
    for _ in range(300):
        q_d = rng.uniform(chain.q_min + 0.1, chain.q_max - 0.1)
        q_next = q_d + rng.normal(0.0, 0.02, 7)
        sets = []
        for _ in range(3):
            m = int(rng.integers(0, 4))
            A = rng.normal(size=(m, 3))
            sets.append(HalfSpaces(A, rng.normal(0.3, 0.3, m)) if m
                        else HalfSpaces.of_unit_rows(np.empty((0, 3)), np.empty(0)))
        before = kin.buffer.copy()
        out, want = np.empty(7), np.empty(7)
        over, at_out = limit_probe_kernel(out, q_d, q_next, rate, sets[0].A, sets[0].b,
                                          sets[1].A, sets[1].b, sets[2].A, sets[2].b,
                                          *kin.fk_workspace, viol)
        assert over == rate_limit_kernel(want, q_d, q_next, rate) and np.array_equal(out, want)
        rows = sum(len(s) for s in sets)
        assert at_out == (rows > 0)
        if not at_out:
            assert np.array_equal(kin.buffer, before) and np.all(viol == -np.inf)
            kinds.add("none")
            continue
        ref.update(out)
        assert np.array_equal(kin.buffer, ref.buffer) and np.array_equal(kin.q, out)
        assert np.array_equal(kin.tool_pos, ref.tool_pos)
        for k in range(3):
            assert viol[k] == sets[k].violation(ref.tool_pos)
        kinds.add("over" if over else "within")
    assert kinds == {"none", "over", "within"}
