"""Serial-chain kinematics: FK, geometric Jacobian, derivative products; Panda data.

Modules: :mod:`~mpic.robot.panda` (published parameters), :mod:`~mpic.robot.chain`
(``SerialChain``, ``Tool``, the ``panda()`` factory; not re-exported here, so that
``mpic.robot.panda`` stays the parameter module), :mod:`~mpic.robot.kinematics` (numba kernels, the
Python API and ``KinematicsData``; orientation as a rotation vector, see its docstring),
:mod:`~mpic.robot.codegen` (the FK/Jacobian kernel generated per chain).
"""

from mpic.robot.chain import SerialChain, Tool
from mpic.robot.kinematics import (
    KinematicsData,
    Pose,
    forward_kinematics,
    grad_wjv,
    jacobian,
    jacobian_transpose_derivative,
    jacobian_vector_derivative,
    orientation_error,
    so3_exp,
    so3_left_jacobian_inverse,
    so3_log,
)

__all__ = [
    "KinematicsData",
    "Pose",
    "SerialChain",
    "Tool",
    "forward_kinematics",
    "grad_wjv",
    "jacobian",
    "jacobian_transpose_derivative",
    "jacobian_vector_derivative",
    "orientation_error",
    "so3_exp",
    "so3_left_jacobian_inverse",
    "so3_log",
]
