"""Test helpers for the sim layer: a damped-least-squares IK on the plant's own kinematics."""

from __future__ import annotations

import numpy as np


def ik(plant, p_target, q_init, R_target=None, iters=200, tol=1e-10):
    """Joint vector whose tool frame is at ``p_target`` (3,) [m] (and ``R_target`` if given)."""
    q = np.array(q_init, dtype=float)
    R_target = plant.tool_pose(q)[1] if R_target is None else np.asarray(R_target)
    for _ in range(iters):
        p, R = plant.tool_pose(q)
        e_rot = 0.5 * (np.cross(R[:, 0], R_target[:, 0]) + np.cross(R[:, 1], R_target[:, 1])
                       + np.cross(R[:, 2], R_target[:, 2]))
        e = np.concatenate([np.asarray(p_target) - p, e_rot])
        if np.linalg.norm(e) < tol:
            break
        J = plant.tool_jacobian(q)
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-8 * np.eye(6), e)
    return q
