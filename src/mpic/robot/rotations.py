r"""SO(3) in compiled code: the logarithm (rotation vector), the exponential, the world-frame
orientation error ``log(R R_ref^T)`` and the inverse left Jacobian, as njit kernels (output
first, allocating nothing, callable from other njit code) with validating Python wrappers.

Why the rotation vector represents orientation errors, and its accuracy near 0 and pi: see
:mod:`mpic.robot.kinematics` (which re-exports these). The NumPy-level rotation helpers
(elementary rotations, quaternions, the task-frame convention) are :mod:`mpic.so3`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mpic._checks import finite_array as _vec
from mpic._checks import rotation_matrix as _rotation

__all__ = [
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
