"""Rotations (SO(3)) in NumPy: elementary rotations, quaternions, and the one task-frame
convention of the project.

Every rotation matrix here maps the columns' frame into the parent (world) frame; quaternions
are ``(w, x, y, z)`` (MuJoCo's order). The compiled rotation-vector kernels of the
prediction (``so3_log``, ``so3_exp``, the orientation error, the inverse left Jacobian) are
:mod:`mpic.robot.rotations` (numba; this module stays numba-free for the configuration).

Task frame of a surface (:func:`frame_from_normal`): z is the outward unit normal, x the world
x axis projected onto the surface plane -- or, when the normal is within about 26 degrees of
world +-x (``|n_x| > 0.9``), the world -z axis projected (a board facing the robot, normal -x,
gets x pointing down) -- and y = z x x (right-handed). The simulator's surfaces, the MPC's
contact model and the force/torque thresholds all use this one frame.
"""

from __future__ import annotations

import numpy as np

from mpic._checks import finite_array

__all__ = [
    "frame_from_normal",
    "matrix_to_quat",
    "quat_to_matrix",
    "rot_x",
    "rot_z",
    "rpy_to_matrix",
    "unit_normal",
]

#: ``|n . x_world|`` above which :func:`frame_from_normal` takes world -z instead of world x.
_X_HINT_LIMIT = 0.9


def rot_x(angle: float) -> np.ndarray:
    """Rotation matrix about x by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle: float) -> np.ndarray:
    """Rotation matrix about z by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw [rad] to a rotation matrix: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = np.asarray(rpy, dtype=float)
    cp, sp = np.cos(p), np.sin(p)
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return rot_z(y) @ Ry @ rot_x(r)


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of the quaternion ``q`` = (w, x, y, z) (normalised here)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    m = R
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def unit_normal(name: str, normal) -> np.ndarray:
    """``normal`` (3,) normalised to unit length (a read-only copy); ValueError naming ``name``
    for a non-finite or (near) zero vector."""
    n = finite_array(name, normal, (3,))
    norm = float(np.linalg.norm(n))
    if not (1e-9 <= norm < 1e150):
        raise ValueError(f"{name}: expected a non-zero vector of finite length, got {n!r}")
    return finite_array(name, n / norm, (3,), frozen=True)


def frame_from_normal(normal, x_axis=None) -> np.ndarray:
    """The task frame (3, 3) of a surface with outward ``normal`` (3,): columns x, y, z in the
    world frame, z the unit normal (the module docstring's convention).

    ``x_axis`` (3,), optional: a hint for the frame's x axis instead of the convention's
    (projected onto the surface plane; ValueError if (nearly) parallel to the normal).
    """
    z = unit_normal("normal", normal)
    if x_axis is None:
        ref = np.array([1.0, 0.0, 0.0])
        if abs(z @ ref) > _X_HINT_LIMIT:
            ref = np.array([0.0, 0.0, -1.0])
    else:
        ref = finite_array("x_axis", x_axis, (3,))
    x = ref - (ref @ z) * z
    nx = np.linalg.norm(x)
    if nx < 1e-9 * max(np.linalg.norm(ref), 1e-300):
        raise ValueError(f"x_axis: expected a vector not parallel to the normal {z.tolist()}, "
                         f"got {ref!r}")
    x /= nx
    y = np.cross(z, x)
    return np.column_stack([x, y, z])
