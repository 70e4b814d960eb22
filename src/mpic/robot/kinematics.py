r"""Forward kinematics, geometric Jacobian, its derivative products and SO(3) helpers.

Chain representation (see :mod:`mpic.robot.chain`): world frame of joint i

.. math::  {}^wT_i = T_\text{base}\,\Big(\prod_{k\le i} C_k\,R_z(q_k)\Big),
           \qquad {}^wT_\text{tool} = {}^wT_{n-1}\,T_\text{tool},

with ``C_k = joint_transforms[k]``. Joint i turns about ``z_i`` (third column of ``wT_i``) through
its origin ``o_i``; with ``p`` the tool point the geometric Jacobian (world frame) is

.. math::  J_i = \begin{bmatrix} z_i \times (p - o_i) \\ z_i \end{bmatrix},
           \qquad \begin{bmatrix} v \\ \omega \end{bmatrix} = J(q)\,\dot q .

Derivative products (revolute joints only). With ``Jv_i`` the linear part of column i,

.. math::  \frac{\partial J_{v,i}}{\partial q_j} = \begin{cases} z_j \times J_{v,i} & j < i\\
           z_i \times J_{v,j} & j \ge i \end{cases},\qquad
           \frac{\partial z_i}{\partial q_j} = \begin{cases} z_j \times z_i & j < i\\
           0 & j \ge i \end{cases}

(the first case follows from the Jacobi identity). Hence, with prefix/suffix sums
``S_j = sum_{i>j} v_i Jv_i``, ``A_j = sum_{i>j} v_i z_i``, ``P_j = sum_{i<=j} v_i z_i``,

.. math::  \frac{\partial (J v)}{\partial q_j} = \begin{bmatrix}
           z_j \times S_j + P_j \times J_{v,j} \\ z_j \times A_j \end{bmatrix},

so ``d(Jv)/dq`` (6, n) and ``grad_q(w^T J v)`` (n,) cost O(n) and ``d(J^T w)/dq`` (n, n) costs
O(n^2); no (6, n, n) tensor is ever formed.

Orientation representation
--------------------------
mpic represents orientation (errors) by the **rotation vector** (axis times angle, the SO(3)
logarithm) in the world/base frame: ``orientation_error(R, R_ref) = log(R R_ref^T)``. Unlike
Euler ZYX angles it has no singularity at pitch +-90 deg (the tool-horizontal pose) and does not
wrap at roll +-pi (the usual tool-down pose, where ``R`` itself is a 180 deg rotation from the
identity) because it is always taken *relative to a reference*: the error is smooth everywhere
except at a 180 deg error, far from anything a tracking controller sees. Its time derivative is
``d/dt e = J_l(e)^{-1} omega`` (:func:`so3_left_jacobian_inverse`), which is ``omega`` up to
O(|e|) for small errors, i.e. the pose-rate model (15) ``p_dot = J(q) q_dot`` holds to first
order. :func:`so3_log` is accurate near 0 (Taylor branch) and near pi (axis from the symmetric
part of R).

Kernels are ``@njit(cache=True)``, output first, allocate nothing and may be called from other
njit code. The Python functions on top validate shapes and finiteness (``ValueError`` naming the
argument) and return fresh arrays; :class:`KinematicsData` is the preallocated workspace for
repeated calls (Pinocchio's model/data split).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mpic.robot.chain import SerialChain

__all__ = [
    "KinematicsData",
    "Pose",
    "fk_jacobian_kernel",
    "fk_kernel",
    "forward_kinematics",
    "grad_wjv",
    "grad_wjv_kernel",
    "jacobian",
    "jacobian_transpose_derivative",
    "jacobian_vector_derivative",
    "jtw_dq_kernel",
    "jv_dq_kernel",
    "orientation_error",
    "orientation_error_kernel",
    "so3_exp",
    "so3_exp_kernel",
    "so3_left_jacobian_inverse",
    "so3_left_jacobian_inverse_kernel",
    "so3_log",
    "so3_log_kernel",
]

_NB = {"cache": True, "fastmath": False, "nogil": True}


# --------------------------------------------------------------------------------------------
# numba kernels: homogeneous-transform helpers
# --------------------------------------------------------------------------------------------
@njit(**_NB)
def _matmul44(out, A, B):
    """out = A @ B for 4x4 homogeneous transforms (out must not alias A or B)."""
    for r in range(3):
        for c in range(4):
            out[r, c] = A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]
        out[r, 3] += A[r, 3]
    out[3, 0] = 0.0
    out[3, 1] = 0.0
    out[3, 2] = 0.0
    out[3, 3] = 1.0


@njit(**_NB)
def _rmul44_inplace(A, B):
    """A <- A @ B for 4x4 homogeneous transforms, row by row, no temporaries."""
    for r in range(3):
        a0, a1, a2, a3 = A[r, 0], A[r, 1], A[r, 2], A[r, 3]
        for c in range(4):
            A[r, c] = a0 * B[0, c] + a1 * B[1, c] + a2 * B[2, c]
        A[r, 3] += a3


@njit(**_NB)
def _rot_z_inplace(A, angle):
    """A <- A @ RotZ(angle): only the first two columns change."""
    c = math.cos(angle)
    s = math.sin(angle)
    for r in range(3):
        x = A[r, 0]
        y = A[r, 1]
        A[r, 0] = c * x + s * y
        A[r, 1] = -s * x + c * y


# --------------------------------------------------------------------------------------------
# numba kernels: forward kinematics and Jacobian
# --------------------------------------------------------------------------------------------
@njit(**_NB)
def fk_kernel(out_T, joint_T, tool_T, base_T, q):
    """Tool pose in the world frame.

    Parameters
    ----------
    out_T : (4, 4) float64 array, written
        World -> tool homogeneous transform [m].
    joint_T : (n, 4, 4) float64 array
        Constant joint transforms (``SerialChain.joint_transforms``).
    tool_T : (4, 4) float64 array
        Last joint frame -> tool frame (``SerialChain.tool_transform``).
    base_T : (4, 4) float64 array
        World -> chain base (``SerialChain.base_transform``).
    q : (n,) float64 array
        Joint positions [rad].
    """
    for r in range(4):
        for c in range(4):
            out_T[r, c] = base_T[r, c]
    for i in range(joint_T.shape[0]):
        _rmul44_inplace(out_T, joint_T[i])
        _rot_z_inplace(out_T, q[i])
    _rmul44_inplace(out_T, tool_T)


@njit(**_NB)
def fk_jacobian_kernel(out_T, out_J, work_frames, joint_T, tool_T, base_T, q):
    """Tool pose, geometric Jacobian and every joint's world frame.

    Parameters
    ----------
    out_T : (4, 4) float64 array, written
        World -> tool homogeneous transform [m].
    out_J : (6, n) float64 array, written
        Geometric Jacobian of the tool point, world frame: rows 0-2 linear velocity [m/rad],
        rows 3-5 angular velocity [1].
    work_frames : (n, 4, 4) float64 array, written
        World frame of each joint after its rotation; column 2 is the joint axis ``z_i``,
        column 3 its origin ``o_i`` [m].
    joint_T, tool_T, base_T, q
        As in :func:`fk_kernel`.
    """
    n = joint_T.shape[0]
    for i in range(n):
        if i == 0:
            _matmul44(work_frames[0], base_T, joint_T[0])
        else:
            _matmul44(work_frames[i], work_frames[i - 1], joint_T[i])
        _rot_z_inplace(work_frames[i], q[i])
    _matmul44(out_T, work_frames[n - 1], tool_T)
    px = out_T[0, 3]
    py = out_T[1, 3]
    pz = out_T[2, 3]
    for i in range(n):
        F = work_frames[i]
        zx, zy, zz = F[0, 2], F[1, 2], F[2, 2]
        rx = px - F[0, 3]
        ry = py - F[1, 3]
        rz = pz - F[2, 3]
        out_J[0, i] = zy * rz - zz * ry
        out_J[1, i] = zz * rx - zx * rz
        out_J[2, i] = zx * ry - zy * rx
        out_J[3, i] = zx
        out_J[4, i] = zy
        out_J[5, i] = zz


# --------------------------------------------------------------------------------------------
# numba kernels: derivative products
# --------------------------------------------------------------------------------------------
@njit(**_NB)
def jv_dq_kernel(out, J, work_frames, tool_pos, v):
    """Derivative of the twist J(q) v with respect to q: ``out[:, j] = d(J v)/dq_j``.

    Parameters
    ----------
    out : (6, n) float64 array, written
        ``d(J(q) v)/dq`` [m/rad^2 * rad/s ... i.e. per unit v]; rows as in ``J``.
    J : (6, n) float64 array
        Geometric Jacobian at q (from :func:`fk_jacobian_kernel`).
    work_frames : (n, 4, 4) float64 array
        Joint world frames at q (from :func:`fk_jacobian_kernel`).
    tool_pos : (3,) float64 array
        Tool point in the world frame [m]; part of the fixed derivative-kernel signature (the
        closed forms only need ``J`` and the joint axes, so it is not read).
    v : (n,) float64 array
        Joint-space vector (typically a joint velocity [rad/s]).

    Notes
    -----
    O(n): a forward sweep accumulates ``P_j = sum_{i<=j} v_i z_i``, a backward sweep
    ``S_j = sum_{i>j} v_i Jv_i`` and ``A_j = sum_{i>j} v_i z_i`` (see the module docstring).
    """
    n = J.shape[1]
    # forward sweep: out[3:6, j] temporarily holds P_j; linear part P_j x Jv_j
    Px = 0.0
    Py = 0.0
    Pz = 0.0
    for j in range(n):
        F = work_frames[j]
        Px += v[j] * F[0, 2]
        Py += v[j] * F[1, 2]
        Pz += v[j] * F[2, 2]
        out[0, j] = Py * J[2, j] - Pz * J[1, j]
        out[1, j] = Pz * J[0, j] - Px * J[2, j]
        out[2, j] = Px * J[1, j] - Py * J[0, j]
    # backward sweep: suffix sums over i > j
    Sx = 0.0
    Sy = 0.0
    Sz = 0.0
    Ax = 0.0
    Ay = 0.0
    Az = 0.0
    for j in range(n - 1, -1, -1):
        F = work_frames[j]
        zx, zy, zz = F[0, 2], F[1, 2], F[2, 2]
        out[0, j] += zy * Sz - zz * Sy
        out[1, j] += zz * Sx - zx * Sz
        out[2, j] += zx * Sy - zy * Sx
        out[3, j] = zy * Az - zz * Ay
        out[4, j] = zz * Ax - zx * Az
        out[5, j] = zx * Ay - zy * Ax
        Sx += v[j] * J[0, j]
        Sy += v[j] * J[1, j]
        Sz += v[j] * J[2, j]
        Ax += v[j] * zx
        Ay += v[j] * zy
        Az += v[j] * zz


@njit(**_NB)
def jtw_dq_kernel(out, J, work_frames, tool_pos, w):
    """Derivative of the generalized force J(q)^T w with respect to q.

    ``out[i, j] = d(J_i . w)/dq_j``.

    Parameters
    ----------
    out : (n, n) float64 array, written
        ``d(J(q)^T w)/dq`` (per unit w; for a wrench w in N, N*m the entries are N*m/rad).
    J, work_frames, tool_pos
        As in :func:`jv_dq_kernel`.
    w : (6,) float64 array
        World-frame wrench-like vector ``[f, m]``.

    Notes
    -----
    ``j < i``: ``z_j . (Jv_i x f + z_i x m)``; ``j >= i``: ``f . (z_i x Jv_j)``. O(n^2).
    """
    n = J.shape[1]
    fx, fy, fz = w[0], w[1], w[2]
    mx, my, mz = w[3], w[4], w[5]
    for i in range(n):
        Fi = work_frames[i]
        zix, ziy, ziz = Fi[0, 2], Fi[1, 2], Fi[2, 2]
        # c_i = Jv_i x f + z_i x m
        cx = (J[1, i] * fz - J[2, i] * fy) + (ziy * mz - ziz * my)
        cy = (J[2, i] * fx - J[0, i] * fz) + (ziz * mx - zix * mz)
        cz = (J[0, i] * fy - J[1, i] * fx) + (zix * my - ziy * mx)
        for j in range(i):
            Fj = work_frames[j]
            out[i, j] = Fj[0, 2] * cx + Fj[1, 2] * cy + Fj[2, 2] * cz
        # d_i = f x z_i ; f . (z_i x Jv_j) = Jv_j . (f x z_i)
        dx = fy * ziz - fz * ziy
        dy = fz * zix - fx * ziz
        dz = fx * ziy - fy * zix
        for j in range(i, n):
            out[i, j] = J[0, j] * dx + J[1, j] * dy + J[2, j] * dz


@njit(**_NB)
def grad_wjv_kernel(out, J, work_frames, tool_pos, v, w):
    """Gradient ``grad_q (w^T J(q) v)`` = ``(d(Jv)/dq)^T w`` = ``(d(J^T w)/dq)^T v``.

    Parameters
    ----------
    out : (n,) float64 array, written
        The gradient (per unit v and w).
    J, work_frames, tool_pos
        As in :func:`jv_dq_kernel`.
    v : (n,) float64 array
        Joint-space vector.
    w : (6,) float64 array
        World-frame twist/wrench-like vector ``[linear, angular]``.

    Notes
    -----
    O(n) with the same sweeps as :func:`jv_dq_kernel`, dotted with w on the fly:
    ``out_j = f . (z_j x S_j + P_j x Jv_j) + m . (z_j x A_j)``.
    """
    n = J.shape[1]
    fx, fy, fz = w[0], w[1], w[2]
    mx, my, mz = w[3], w[4], w[5]
    Px = 0.0
    Py = 0.0
    Pz = 0.0
    for j in range(n):
        F = work_frames[j]
        Px += v[j] * F[0, 2]
        Py += v[j] * F[1, 2]
        Pz += v[j] * F[2, 2]
        out[j] = (
            fx * (Py * J[2, j] - Pz * J[1, j])
            + fy * (Pz * J[0, j] - Px * J[2, j])
            + fz * (Px * J[1, j] - Py * J[0, j])
        )
    Sx = 0.0
    Sy = 0.0
    Sz = 0.0
    Ax = 0.0
    Ay = 0.0
    Az = 0.0
    for j in range(n - 1, -1, -1):
        F = work_frames[j]
        zx, zy, zz = F[0, 2], F[1, 2], F[2, 2]
        out[j] += (
            fx * (zy * Sz - zz * Sy)
            + fy * (zz * Sx - zx * Sz)
            + fz * (zx * Sy - zy * Sx)
            + mx * (zy * Az - zz * Ay)
            + my * (zz * Ax - zx * Az)
            + mz * (zx * Ay - zy * Ax)
        )
        Sx += v[j] * J[0, j]
        Sy += v[j] * J[1, j]
        Sz += v[j] * J[2, j]
        Ax += v[j] * zx
        Ay += v[j] * zy
        Az += v[j] * zz


# --------------------------------------------------------------------------------------------
# numba kernels: SO(3)
# --------------------------------------------------------------------------------------------
_SMALL_ANGLE = 1e-4  # [rad] Taylor branch below this angle


@njit(**_NB)
def _so3_log_entries(out, m00, m01, m02, m10, m11, m12, m20, m21, m22):
    """Rotation vector of the rotation matrix with the given entries (see :func:`so3_log`)."""
    # vee(M - M^T) = 2 sin(theta) k
    vx = m21 - m12
    vy = m02 - m20
    vz = m10 - m01
    s2 = math.sqrt(vx * vx + vy * vy + vz * vz)  # 2 sin(theta)
    c2 = m00 + m11 + m22 - 1.0  # 2 cos(theta)
    theta = math.atan2(s2, c2)
    if theta < _SMALL_ANGLE:
        # theta / (2 sin theta) = 1/2 + theta^2/12 + O(theta^4)
        f = 0.5 + theta * theta / 12.0
        out[0] = f * vx
        out[1] = f * vy
        out[2] = f * vz
    elif c2 > -1.0:  # theta < 2 pi / 3: sin(theta) > 0.86, the generic formula is accurate
        f = theta / s2
        out[0] = f * vx
        out[1] = f * vy
        out[2] = f * vz
    else:
        # near pi: (M + M^T)/2 = cos(theta) I + (1 - cos(theta)) k k^T
        ct = 0.5 * c2
        omc = 1.0 - ct
        d0 = (m00 - ct) / omc
        d1 = (m11 - ct) / omc
        d2 = (m22 - ct) / omc
        if d0 >= d1 and d0 >= d2:
            k0 = math.sqrt(max(d0, 0.0))
            k1 = 0.5 * (m01 + m10) / omc / k0
            k2 = 0.5 * (m02 + m20) / omc / k0
        elif d1 >= d2:
            k1 = math.sqrt(max(d1, 0.0))
            k0 = 0.5 * (m01 + m10) / omc / k1
            k2 = 0.5 * (m12 + m21) / omc / k1
        else:
            k2 = math.sqrt(max(d2, 0.0))
            k0 = 0.5 * (m02 + m20) / omc / k2
            k1 = 0.5 * (m12 + m21) / omc / k2
        nk = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
        if k0 * vx + k1 * vy + k2 * vz < 0.0:
            nk = -nk
        f = theta / nk
        out[0] = f * k0
        out[1] = f * k1
        out[2] = f * k2


@njit(**_NB)
def so3_log_kernel(out, R):
    """SO(3) logarithm: ``out`` (3,) rotation vector [rad] of the rotation matrix ``R`` (3, 3).

    The angle is in [0, pi]; at exactly pi either of the two equivalent vectors is returned.
    """
    _so3_log_entries(
        out, R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1], R[2, 2]
    )


@njit(**_NB)
def orientation_error_kernel(out, R, R_ref):
    """World-frame orientation error ``out = log(R @ R_ref.T)`` (3,) [rad], no temporaries."""
    _so3_log_entries(
        out,
        R[0, 0] * R_ref[0, 0] + R[0, 1] * R_ref[0, 1] + R[0, 2] * R_ref[0, 2],
        R[0, 0] * R_ref[1, 0] + R[0, 1] * R_ref[1, 1] + R[0, 2] * R_ref[1, 2],
        R[0, 0] * R_ref[2, 0] + R[0, 1] * R_ref[2, 1] + R[0, 2] * R_ref[2, 2],
        R[1, 0] * R_ref[0, 0] + R[1, 1] * R_ref[0, 1] + R[1, 2] * R_ref[0, 2],
        R[1, 0] * R_ref[1, 0] + R[1, 1] * R_ref[1, 1] + R[1, 2] * R_ref[1, 2],
        R[1, 0] * R_ref[2, 0] + R[1, 1] * R_ref[2, 1] + R[1, 2] * R_ref[2, 2],
        R[2, 0] * R_ref[0, 0] + R[2, 1] * R_ref[0, 1] + R[2, 2] * R_ref[0, 2],
        R[2, 0] * R_ref[1, 0] + R[2, 1] * R_ref[1, 1] + R[2, 2] * R_ref[1, 2],
        R[2, 0] * R_ref[2, 0] + R[2, 1] * R_ref[2, 1] + R[2, 2] * R_ref[2, 2],
    )


@njit(**_NB)
def so3_exp_kernel(out, w):
    """SO(3) exponential (Rodrigues): ``out`` (3, 3) rotation of rotation vector ``w`` [rad]."""
    wx, wy, wz = w[0], w[1], w[2]
    t2 = wx * wx + wy * wy + wz * wz
    theta = math.sqrt(t2)
    if theta < _SMALL_ANGLE:
        a = 1.0 - t2 / 6.0  # sin(t)/t
        b = 0.5 - t2 / 24.0  # (1 - cos t)/t^2
    else:
        a = math.sin(theta) / theta
        b = (1.0 - math.cos(theta)) / t2
    out[0, 0] = 1.0 - b * (wy * wy + wz * wz)
    out[1, 1] = 1.0 - b * (wx * wx + wz * wz)
    out[2, 2] = 1.0 - b * (wx * wx + wy * wy)
    out[0, 1] = -a * wz + b * wx * wy
    out[1, 0] = a * wz + b * wx * wy
    out[0, 2] = a * wy + b * wx * wz
    out[2, 0] = -a * wy + b * wx * wz
    out[1, 2] = -a * wx + b * wy * wz
    out[2, 1] = a * wx + b * wy * wz


@njit(**_NB)
def so3_left_jacobian_inverse_kernel(out, e):
    """Inverse left Jacobian of SO(3): ``out`` (3, 3) with ``d/dt e = out @ omega``.

    For ``e = log(R R_ref^T)`` with constant ``R_ref`` and ``dR/dt = [omega]x R`` (omega the
    world-frame angular velocity [rad/s]):
    ``J_l^{-1}(e) = I - [e]x/2 + (1/t^2 - (1 + cos t)/(2 t sin t)) [e]x^2``, ``t = |e|``.
    """
    ex, ey, ez = e[0], e[1], e[2]
    t2 = ex * ex + ey * ey + ez * ez
    t = math.sqrt(t2)
    if t < 1e-3:
        g = 1.0 / 12.0 + t2 / 720.0
    else:
        g = 1.0 / t2 - (1.0 + math.cos(t)) / (2.0 * t * math.sin(t))
    # [e]x^2 = e e^T - t^2 I
    out[0, 0] = 1.0 + g * (ex * ex - t2)
    out[1, 1] = 1.0 + g * (ey * ey - t2)
    out[2, 2] = 1.0 + g * (ez * ez - t2)
    out[0, 1] = 0.5 * ez + g * ex * ey
    out[1, 0] = -0.5 * ez + g * ex * ey
    out[0, 2] = -0.5 * ey + g * ex * ez
    out[2, 0] = 0.5 * ey + g * ex * ez
    out[1, 2] = 0.5 * ex + g * ey * ez
    out[2, 1] = -0.5 * ex + g * ey * ez


# --------------------------------------------------------------------------------------------
# Python API
# --------------------------------------------------------------------------------------------
def _vec(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values, got {arr!r}")
    return np.ascontiguousarray(arr)


def _rotation(name: str, R, tol: float = 1e-6) -> np.ndarray:
    R = _vec(name, R, (3, 3))
    if np.max(np.abs(R.T @ R - np.eye(3))) > tol or np.linalg.det(R) < 0:
        raise ValueError(f"{name}: expected a rotation matrix (orthonormal, det +1), got {R!r}")
    return R


@dataclass(frozen=True)
class Pose:
    """A rigid-body pose in the world/base frame.

    Parameters
    ----------
    position : (3,) array
        Origin [m].
    rotation : (3, 3) array
        Orientation (columns: the frame's axes in world coordinates).
    """

    position: np.ndarray
    rotation: np.ndarray

    def __post_init__(self):
        p = _vec("position", self.position, (3,)).copy()
        R = _rotation("rotation", self.rotation).copy()
        p.setflags(write=False)
        R.setflags(write=False)
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "rotation", R)

    @classmethod
    def _from_transform(cls, T: np.ndarray) -> Pose:
        """Pose of a kernel-computed transform (already a valid rigid transform: no re-check)."""
        obj = object.__new__(cls)
        p = T[:3, 3].copy()
        R = T[:3, :3].copy()
        p.setflags(write=False)
        R.setflags(write=False)
        object.__setattr__(obj, "position", p)
        object.__setattr__(obj, "rotation", R)
        return obj

    @property
    def transform(self) -> np.ndarray:
        """Homogeneous transform (4, 4)."""
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.position
        return T


class KinematicsData:
    """Preallocated workspace for one chain (Pinocchio's ``Data``).

    ``update(q)`` fills ``T`` (4, 4), ``J`` (6, n) and ``frames`` (n, 4, 4) in place; the
    derivative methods then write into their own preallocated arrays and return them
    (views into this object: copy them if you keep them across calls).

    Parameters
    ----------
    chain : SerialChain
        The (immutable) chain; its transforms are copied into contiguous arrays once.
    """

    def __init__(self, chain: SerialChain):
        if not isinstance(chain, SerialChain):
            raise ValueError(f"chain: expected a SerialChain, got {type(chain).__name__}")
        self.chain = chain
        n = chain.n
        self.n = n
        self.joint_T = np.ascontiguousarray(chain.joint_transforms, dtype=np.float64).copy()
        self.tool_T = np.ascontiguousarray(chain.tool_transform, dtype=np.float64).copy()
        self.base_T = np.ascontiguousarray(chain.base_transform, dtype=np.float64).copy()
        self.q = np.zeros(n)
        self.T = np.eye(4)
        self.J = np.zeros((6, n))
        self.frames = np.zeros((n, 4, 4))
        self.tool_pos = np.zeros(3)
        self.dJv = np.zeros((6, n))
        self.dJtw = np.zeros((n, n))
        self.grad = np.zeros(n)
        self._v = np.zeros(n)
        self._w = np.zeros(6)

    def update(self, q, check_limits: bool = False) -> None:
        """Compute pose, Jacobian and joint frames at ``q`` (n,) [rad]."""
        self.q[:] = self.chain.check_q(q, "q", limits=check_limits)
        fk_jacobian_kernel(
            self.T, self.J, self.frames, self.joint_T, self.tool_T, self.base_T, self.q
        )
        self.tool_pos[:] = self.T[:3, 3]

    @property
    def position(self) -> np.ndarray:
        """Tool position (3,) [m] (view)."""
        return self.T[:3, 3]

    @property
    def rotation(self) -> np.ndarray:
        """Tool orientation (3, 3) (view)."""
        return self.T[:3, :3]

    def jacobian_vector_derivative(self, v) -> np.ndarray:
        """``d(J v)/dq`` (6, n) at the last ``update``; ``v`` (n,)."""
        self._v[:] = _vec("v", v, (self.n,))
        jv_dq_kernel(self.dJv, self.J, self.frames, self.tool_pos, self._v)
        return self.dJv

    def jacobian_transpose_derivative(self, w) -> np.ndarray:
        """``d(J^T w)/dq`` (n, n) at the last ``update``; ``w`` (6,)."""
        self._w[:] = _vec("w", w, (6,))
        jtw_dq_kernel(self.dJtw, self.J, self.frames, self.tool_pos, self._w)
        return self.dJtw

    def grad_wjv(self, v, w) -> np.ndarray:
        """``grad_q (w^T J v)`` (n,) at the last ``update``; ``v`` (n,), ``w`` (6,)."""
        self._v[:] = _vec("v", v, (self.n,))
        self._w[:] = _vec("w", w, (6,))
        grad_wjv_kernel(self.grad, self.J, self.frames, self.tool_pos, self._v, self._w)
        return self.grad


def _data(chain: SerialChain, q, check_limits: bool) -> KinematicsData:
    data = KinematicsData(chain)
    data.update(q, check_limits=check_limits)
    return data


def forward_kinematics(chain: SerialChain, q, check_limits: bool = False) -> Pose:
    """Tool pose in the world frame at joint positions ``q`` (n,) [rad].

    Raises ``ValueError`` for a wrong shape, non-finite values, or (``check_limits=True``) a
    joint outside ``[q_min, q_max]``.
    """
    if not isinstance(chain, SerialChain):
        raise ValueError(f"chain: expected a SerialChain, got {type(chain).__name__}")
    qv = chain.check_q(q, "q", limits=check_limits)
    T = np.empty((4, 4))
    fk_kernel(T, chain.joint_transforms, chain.tool_transform, chain.base_transform, qv)
    return Pose._from_transform(T)


def jacobian(chain: SerialChain, q, check_limits: bool = False) -> np.ndarray:
    """Geometric Jacobian (6, n) of the tool point, world frame: [linear [m/rad]; angular]."""
    return _data(chain, q, check_limits).J.copy()


def jacobian_vector_derivative(chain: SerialChain, q, v, check_limits: bool = False) -> np.ndarray:
    """``d(J(q) v)/dq`` (6, n) for a joint vector ``v`` (n,)."""
    return _data(chain, q, check_limits).jacobian_vector_derivative(v).copy()


def jacobian_transpose_derivative(
    chain: SerialChain, q, w, check_limits: bool = False
) -> np.ndarray:
    """``d(J(q)^T w)/dq`` (n, n) for a world-frame wrench-like vector ``w`` (6,)."""
    return _data(chain, q, check_limits).jacobian_transpose_derivative(w).copy()


def grad_wjv(chain: SerialChain, q, v, w, check_limits: bool = False) -> np.ndarray:
    """``grad_q (w^T J(q) v)`` (n,) for ``v`` (n,) and ``w`` (6,)."""
    return _data(chain, q, check_limits).grad_wjv(v, w).copy()


def so3_log(R) -> np.ndarray:
    """Rotation vector (3,) [rad] of a rotation matrix ``R`` (3, 3); angle in [0, pi]."""
    R = _rotation("R", R)
    out = np.empty(3)
    so3_log_kernel(out, R)
    return out


def so3_exp(w) -> np.ndarray:
    """Rotation matrix (3, 3) of a rotation vector ``w`` (3,) [rad]."""
    w = _vec("w", w, (3,))
    out = np.empty((3, 3))
    so3_exp_kernel(out, w)
    return out


def orientation_error(R, R_ref) -> np.ndarray:
    """World-frame orientation error ``log(R @ R_ref.T)`` (3,) [rad].

    ``exp(e) @ R_ref == R``; for small errors ``e`` is the rotation that takes the reference
    to the actual orientation, expressed in the world frame.
    """
    R = _rotation("R", R)
    R_ref = _rotation("R_ref", R_ref)
    out = np.empty(3)
    orientation_error_kernel(out, R, R_ref)
    return out


def so3_left_jacobian_inverse(e) -> np.ndarray:
    """Inverse left Jacobian (3, 3) at rotation vector ``e`` (3,), ``|e| < pi``:
    ``d/dt orientation_error(R(t), R_ref) = J_l^{-1}(e) omega`` (world-frame ``omega``)."""
    e = _vec("e", e, (3,))
    if np.linalg.norm(e) >= np.pi:
        raise ValueError(
            f"e: expected a rotation vector with |e| < pi rad, got |e| = {np.linalg.norm(e):.6g}"
        )
    out = np.empty((3, 3))
    so3_left_jacobian_inverse_kernel(out, e)
    return out
