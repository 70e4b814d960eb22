"""Inverse kinematics: the joint configuration that puts the tool at a given pose.

Damped least squares (Levenberg-Marquardt) on the 6-D pose error ``[t_ref - t,
log(R_ref R^T)]`` (world frame, the rotation-vector representation of
:mod:`mpic.robot.kinematics`), with the redundancy resolved towards ``q_init`` and the
joint limits enforced by clipping each iterate. Used to place a scenario's robot; not on the
real-time path.
"""

from __future__ import annotations

import numpy as np

from mpic._checks import finite_array, rotation_matrix
from mpic.robot.chain import SerialChain
from mpic.robot.kinematics import KinematicsData, orientation_error
from mpic.robot.pseudo_inverse import damped_pinv


class IKError(ValueError):
    """Raised when no configuration inside the joint limits reaches the pose."""


def inverse_kinematics(chain: SerialChain, position, rotation, q_init, *, tol: float = 1e-10,
                       max_iter: int = 500, damping: float = 1e-3,
                       nullspace_gain: float = 0.1) -> np.ndarray:
    """Joint positions [rad] that place the tool at ``position`` (3,) [m], ``rotation`` (3, 3).

    Parameters
    ----------
    chain : SerialChain
    position : (3,) array
        Tool position, world frame [m].
    rotation : (3, 3) array
        Tool orientation, world frame.
    q_init : (n,) array
        Start of the iteration and the configuration the redundancy is pulled towards [rad].
    tol : float
        Convergence threshold on the pose error norm [m, rad].
    max_iter : int
        Iteration budget.
    damping : float
        Levenberg-Marquardt damping λ (J^T (J J^T + λ² I)^-1).
    nullspace_gain : float
        Gain of the null-space pull towards ``q_init`` per iteration (0..1).

    Raises
    ------
    IKError
        If the pose error is still above ``tol`` after ``max_iter`` iterations.
    """
    t_ref = finite_array("position", position, (3,))
    R_ref = rotation_matrix("rotation", rotation)
    q0 = chain.check_q(q_init, "q_init")
    data = KinematicsData(chain)
    q = q0.copy()
    n = chain.n
    err = np.inf
    for _ in range(max_iter):
        data.update(q)
        e = np.concatenate([t_ref - data.position, orientation_error(R_ref, data.rotation)])
        err = float(np.linalg.norm(e))
        if err < tol:
            return q
        J = data.J
        J_pinv = damped_pinv(J, damping=damping**2)
        N = np.eye(n) - np.linalg.pinv(J) @ J  # exact null space: the pull moves no pose
        q = np.clip(q + J_pinv @ e + nullspace_gain * N @ (q0 - q), chain.q_min, chain.q_max)
    raise IKError(
        f"inverse_kinematics: pose error {err:.3g} (m, rad) > tol {tol:.3g} after {max_iter} "
        f"iterations for position {t_ref.tolist()} m; the pose may be out of reach"
    )
