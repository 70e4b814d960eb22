"""The controller's per-step arithmetic around the solve, compiled (scratch passed in, no
allocation): K̄'s grid cap, the checks of the references written into the parameters, the
PD loop's compliance along the contact normal and the stream's deceleration along it, the
solution's finiteness and the next period's input, and two fused calls: an accepted sample's
supervision (:func:`supervise_step_kernel`) and the command's first limits
(:func:`limit_probe_kernel`).

Each kernel but :func:`brake_along_normal_kernel` gives the same bits as the NumPy expressions
it replaces (the same BLAS calls for the products: ``np.dot`` on contiguous operands, as
NumPy's ``@`` makes them), which ``tests/control/test_step_kernels.py`` checks against those
expressions (the fused ones against the calls they fuse: the supervisor's step, the rate
limit, :class:`~mpic.robot.kinematics.KinematicsData` and ``HalfSpaces.violation``).
:func:`brake_along_normal_kernel` solves its 6 x 6 system by Cholesky in place (LAPACK's
pivoted LU through ``np.linalg.solve`` allocates and differs in the last bits); the tests check
it against NumPy's solve to 1e-12 relative.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mpic.control.limits import rate_limit_kernel
from mpic.control.supervisor import depth_kernel, supervise_kernel, wants_braking
from mpic.control.workspace import violation_kernel

# the module, not its DAMPING: numba freezes the value into the cached brake kernel, and a module
# global is what keys that cache on pseudo_inverse.py's source (mpic._numba_cache), so an edit
# of the damping recompiles the kernel instead of loading the old value
from mpic.robot import pseudo_inverse
from mpic.robot.kinematics import fk_jacobian_flat_kernel

__all__ = ["all_finite_kernel", "along_normal_kernel", "blend_rows_kernel",
           "brake_along_normal_kernel", "capped_stiffness_kernel", "limit_probe_kernel",
           "reference_check_kernel", "supervise_step_kernel",
           "REF_OK", "REF_Q", "REF_POSE", "REF_F"]

#: :func:`reference_check_kernel`'s codes: fine, or which reference is not finite.
REF_OK, REF_Q, REF_POSE, REF_F = 0, 1, 2, 3


@njit(cache=True)
def capped_stiffness_kernel(out, J, R6, R6T, inv_kd, dtau, k, Jt, scaled):
    """The force model's stiffness for ``ForceRate.ACTUAL`` (world frame (6, 6) into ``out``):
    ``R6 diag(min(k, cap)) R6^T`` with ``cap_i = 1 / (dtau max(c_i, 1e-12))`` and ``c_i`` the
    task-frame Cartesian mobility ``e_i^T Jt D^-1 Jt^T e_i``, ``Jt = R6^T J`` [m/(N*s)].

    ``J`` (6, n) the tool Jacobian (world frame), ``R6`` (6, 6) ``blockdiag(R, R)`` of the task
    frame and ``R6T`` its transpose (contiguous), ``inv_kd`` (n,) ``1 / D`` [1/(N*m*s/rad)],
    ``dtau`` the grid step [s], ``k`` (6,) K_e's task-frame diagonal [N/m, N*m/rad] (inf =
    rigid), written in place with the capped values; ``Jt`` (6, n) and ``scaled`` (6, 6)
    scratch."""
    np.dot(R6T, J, Jt)
    n = J.shape[1]
    for i in range(6):
        c = 0.0
        for j in range(n):
            c += Jt[i, j] * inv_kd[j] * Jt[i, j]
        if not c > 1e-12 and not math.isnan(c):  # np.maximum(c, 1e-12)
            c = 1e-12
        cap = 1.0 / (dtau * c)
        if cap < k[i] or math.isnan(cap):  # np.minimum(k, cap)
            k[i] = cap
    for r in range(6):
        for c in range(6):
            scaled[r, c] = R6[r, c] * k[c]
    np.dot(scaled, R6T, out)


@njit(cache=True)
def all_finite_kernel(a) -> bool:
    """``np.isfinite(a).all()`` for a 1-D float64 array (the controller's own buffers)."""
    for i in range(a.shape[0]):  # noqa: SIM110 (a plain loop: numba compiles it to a scan)
        if not math.isfinite(a[i]):
            return False
    return True


@njit(cache=True)
def blend_rows_kernel(out, u, i, w) -> None:
    """``out = (1 - w) * u[i] + w * u[i + 1]`` (NumPy's expression, the same operations in
    the same order): the piecewise-linear input ``u`` (m, n) at weight ``w`` between rows
    ``i`` and ``i + 1``; ``out`` (n,)."""
    a = 1.0 - w
    for j in range(out.shape[0]):
        out[j] = a * u[i, j] + w * u[i + 1, j]


@njit(cache=True)
def _finite(P, a, b) -> bool:
    for i in range(P.shape[0]):
        for j in range(a, b):
            if not math.isfinite(P[i, j]):
                return False
    return True


@njit(cache=True)
def reference_check_kernel(P, q_ref, pose_ref, F_ref, normal, F3, pressing):
    """Whether the references written into ``P`` (m, np) are finite, and the largest pressing
    force the wrench reference asks for: ``(code, pressing_max)`` with ``code`` ``REF_OK`` or
    the first non-finite one (``REF_Q``, ``REF_POSE``, ``REF_F``; pressing_max NaN then).

    ``q_ref``, ``pose_ref``, ``F_ref``: the fields' (start, stop) columns; ``normal`` (3,) the
    outward contact normal (pressing ``-F·n``) or empty (pressing ``|F|``, the force part);
    ``F3`` (m, 3) and ``pressing`` (m,) scratch."""
    if not _finite(P, q_ref[0], q_ref[1]):
        return REF_Q, math.nan
    if not _finite(P, pose_ref[0], pose_ref[1]):
        return REF_POSE, math.nan
    if not _finite(P, F_ref[0], F_ref[1]):
        return REF_F, math.nan
    f = F_ref[0]
    for i in range(P.shape[0]):
        F3[i, 0], F3[i, 1], F3[i, 2] = P[i, f], P[i, f + 1], P[i, f + 2]
    if normal.shape[0] == 3:
        np.dot(F3, normal, pressing)
        for i in range(P.shape[0]):
            pressing[i] = -pressing[i]
    else:  # np.linalg.norm(F[..., :3], axis=-1): a plain sum of the three squares
        for i in range(P.shape[0]):
            pressing[i] = math.sqrt(F3[i, 0] * F3[i, 0] + F3[i, 1] * F3[i, 1]
                                    + F3[i, 2] * F3[i, 2])
    best = pressing[0]
    for i in range(1, P.shape[0]):
        if pressing[i] > best or math.isnan(pressing[i]):  # np.max
            best = pressing[i]
    return REF_OK, best


@njit(cache=True)
def along_normal_kernel(normal, J, gains, Jn, scaled) -> float:
    """``n^T J diag(1/gains) J^T n`` (NumPy's ``Jn @ (Jn / gains)``, ``Jn = n @ J[:3]``): with
    the PD loop's K_P the compliance along the normal [m/N], with D its mobility [m/(N*s)].

    ``normal`` (3,), ``J`` (6, n) C-contiguous, ``gains`` (n,); ``Jn``, ``scaled`` (n,)
    scratch."""
    np.dot(normal, J[:3], Jn)
    for j in range(Jn.shape[0]):
        scaled[j] = Jn[j] / gains[j]
    return np.dot(Jn, scaled)


@njit(cache=True)
def brake_along_normal_kernel(J, normal, ddq_max, A, y) -> float:
    """The largest deceleration along the contact normal [m/s²] that joint accelerations within
    ``ddq_max`` (n,) [rad/s²] give, the orientation kept: ``min_i ddq_max_i / |(J⁺ n)_i|`` with
    ``J⁺ = J^T (J J^T + λ² I)^-1`` the damped right pseudo-inverse of the tool Jacobian ``J``
    (6, n) (world frame) and ``n`` = ``normal`` (3,) with zero rotation. A joint the normal
    motion does not use (``(J⁺ n)_i = 0``) bounds nothing (inf); NaN propagates.

    λ² = :data:`~mpic.robot.pseudo_inverse.DAMPING` (the library's one damping). ``A`` (6, 6) and
    ``y`` (6,) scratch: ``J J^T + λ² I`` is factored by Cholesky in ``A`` (symmetric positive
    definite: the damping keeps it so)."""
    n = J.shape[1]
    for r in range(6):
        for c in range(r + 1):
            s = 0.0
            for k in range(n):
                s += J[r, k] * J[c, k]
            A[r, c] = s
        A[r, r] += pseudo_inverse.DAMPING
    for j in range(6):  # A = L L^T, L in the lower triangle
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, 6):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(6):  # L z = [n, 0]
        s = normal[i] if i < 3 else 0.0
        for k in range(i):
            s -= A[i, k] * y[k]
        y[i] = s / A[i, i]
    for i in range(5, -1, -1):  # L^T y = z
        s = y[i]
        for k in range(i + 1, 6):
            s -= A[k, i] * y[k]
        y[i] = s / A[i, i]
    best = math.inf
    for j in range(n):
        dq = 0.0
        for r in range(6):
            dq += J[r, j] * y[r]
        dq = abs(dq)
        v = math.inf if dq == 0.0 else ddq_max[j] / dq
        if v < best or math.isnan(v):
            best = v
    return best


@njit(cache=True)
def supervise_step_kernel(f, s, c, p_tool, pressing, dt, normal, J, kp, Jn, scaled, k_model,
                          force_N, surface, ddq_max, A, y, kin_buf, chain_row, o_tool, o_base,
                          kin_q, kin_tool, q_cmd, period):
    """An accepted sample's supervision in one call (:meth:`ContactSupervisor.step` on the
    supervisor's :attr:`~ContactSupervisor.kernel_state` ``f, s, c``, with the arguments the
    controller derives): the PD loop's compliance along ``normal`` (3,) at the measured
    Jacobian ``J`` (6, n) with the gains ``kp`` (n,) [m/N] (:func:`along_normal_kernel`,
    scratch ``Jn``, ``scaled``); the model's normal stiffness ``k_model`` [N/m]; the limit
    ``force_N`` [N]; an identified surface's depth ``surface`` [m] (NaN: none); and -- when the
    limit will be one to brake for (:func:`~mpic.control.supervisor.wants_braking`) and the
    chain has acceleration limits ``ddq_max`` (n,) [rad/s²] (empty: none) -- the depth of the
    held command ``q_cmd`` (n,) [rad] (its forward kinematics into the workspace ``kin_buf``,
    ``kin_q``, ``kin_tool`` of a :class:`~mpic.robot.kinematics.KinematicsData` on the chain
    row ``chain_row``, offsets ``o_tool``, ``o_base``), the deceleration along the normal
    (:func:`brake_along_normal_kernel`, scratch ``A`` (6, 6), ``y`` (6,)) and the period
    ``period`` [s]. ``normal`` empty: no normal (no limit). Returns
    :func:`~mpic.control.supervisor.supervise_kernel`'s ``(code, beyond, speed, d_max)``."""
    if normal.shape[0] != 3:
        return supervise_kernel(f, s, c, p_tool, pressing, dt, 0.0, 0.0, 0.0, math.nan,
                                math.nan, math.inf, 0.0)
    n = J.shape[1]
    compliance = along_normal_kernel(normal, J, kp, Jn, scaled)
    from_m, brake, per = math.nan, math.inf, 0.0
    if ddq_max.shape[0] == n and wants_braking(f, c, pressing):
        for i in range(n):
            kin_q[i] = q_cmd[i]
        fk_jacobian_flat_kernel(kin_buf, 0, 16, chain_row, 0, o_tool, o_base, kin_q, n)
        for i in range(3):
            kin_tool[i] = kin_buf[4 * i + 3]
        from_m = depth_kernel(c, kin_tool)
        brake = brake_along_normal_kernel(J, normal, ddq_max, A, y)
        per = period
    return supervise_kernel(f, s, c, p_tool, pressing, dt, compliance, k_model, force_N,
                            surface, from_m, brake, per)


@njit(cache=True)
def limit_probe_kernel(out, q_d, q_next, rate, A0, b0, A1, b1, A2, b2, kin_buf, chain_row,
                       o_tool, o_base, kin_q, kin_tool, viol):
    """The command's first limits in one call: ``out`` = the rate-limited ``q_next``
    (:func:`~mpic.control.limits.rate_limit_kernel` from ``q_d``, ``rate`` (n,) [rad]); then,
    if any of the three sets of half-spaces ``(A_k, b_k)`` ((m_k, 3), (m_k,); m_k = 0: none)
    has a row, the tool point of ``out`` (its forward kinematics into the workspace
    ``kin_buf``, ``kin_q``, ``kin_tool`` of a :class:`~mpic.robot.kinematics.KinematicsData` on
    ``chain_row``, offsets ``o_tool``, ``o_base``) and each set's violation there into
    ``viol`` (3,) [m] (:func:`~mpic.control.workspace.violation_kernel`; -inf for no rows).
    Returns ``(rate mask, whether the kinematics hold out)``."""
    over = rate_limit_kernel(out, q_d, q_next, rate)
    if A0.shape[0] + A1.shape[0] + A2.shape[0] == 0:
        for k in range(3):
            viol[k] = -math.inf
        return over, False
    n = out.shape[0]
    for i in range(n):
        kin_q[i] = out[i]
    fk_jacobian_flat_kernel(kin_buf, 0, 16, chain_row, 0, o_tool, o_base, kin_q, n)
    for i in range(3):
        kin_tool[i] = kin_buf[4 * i + 3]
    viol[0] = violation_kernel(A0, b0, kin_tool)
    viol[1] = violation_kernel(A1, b1, kin_tool)
    viol[2] = violation_kernel(A2, b2, kin_tool)
    return over, True
