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
njit code; there is one kernel per operation, on flat row-major buffers (the OCP's layout), and
:mod:`mpic.robot.codegen` generates the FK/Jacobian one per chain with its constants compiled in.
The Python functions on top validate shapes and finiteness (``ValueError`` naming the argument)
and return fresh arrays; :class:`KinematicsData` is the preallocated workspace for repeated
calls (Pinocchio's model/data split).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import llvmlite.binding as llvm_binding
import numpy as np
from llvmlite import ir as llvm_ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic, overload

from mpic._checks import finite_array, rotation_matrix
from mpic.robot.chain import SerialChain
from mpic.robot.rotations import (  # noqa: F401 (re-exported: the SO(3) kernels' old home)
    orientation_error,
    orientation_error_kernel,
    so3_exp,
    so3_exp_kernel,
    so3_left_jacobian_inverse,
    so3_left_jacobian_inverse_kernel,
    so3_log,
    so3_log_kernel,
)

__all__ = [
    "KinematicsData",
    "Pose",
    "fk_jacobian_flat_kernel",
    "forward_kinematics",
    "grad_wjv",
    "grad_wjv2_flat_kernel",
    "grad_wjv_flat_kernel",
    "jacobian",
    "jacobian_transpose_derivative",
    "jacobian_vector_derivative",
    "jtw_dq_flat_kernel",
    "orientation_error",
    "orientation_error_kernel",
    "so3_exp",
    "so3_exp_kernel",
    "so3_left_jacobian_inverse",
    "so3_left_jacobian_inverse_kernel",
    "so3_log",
    "so3_log_kernel",
    "sincos",
]

_NB = {"cache": True, "fastmath": False, "nogil": True}


# --------------------------------------------------------------------------------------------
# sin and cos of one angle in one library call
# --------------------------------------------------------------------------------------------
def sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)``; in compiled code one call of the C library's ``sincos``.

    glibc's ``sincos`` shares its argument reduction and polynomial kernels with ``sin`` and
    ``cos`` and returns bit-identical values (checked on millions of arguments, incl. ±0, huge
    values, inf and NaN) at ~60 % of the two calls' cost. Where the C library has no ``sincos``
    symbol the compiled version falls back to ``sin`` and ``cos``.
    """
    return math.sin(x), math.cos(x)


def _have_sincos() -> bool:
    """Whether the JIT can link the C library's ``sincos`` (asked once numba's JIT is up)."""
    from numba.core.registry import cpu_target

    cpu_target.target_context  # noqa: B018  (initialises numba's JIT and its symbol lookup)
    return llvm_binding.address_of_symbol("sincos") is not None


@intrinsic
def _libm_sincos(typingctx, x):
    sig = types.UniTuple(types.float64, 2)(types.float64)

    def codegen(context, builder, signature, args):
        dbl = llvm_ir.DoubleType()
        fnty = llvm_ir.FunctionType(llvm_ir.VoidType(), [dbl, dbl.as_pointer(), dbl.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "sincos")
        p_sin = cgutils.alloca_once(builder, dbl)
        p_cos = cgutils.alloca_once(builder, dbl)
        builder.call(fn, [args[0], p_sin, p_cos])
        return context.make_tuple(builder, signature.return_type,
                                  [builder.load(p_sin), builder.load(p_cos)])

    return sig, codegen


@overload(sincos, inline="always")
def _sincos_overload(x):
    if not isinstance(x, types.Float):
        return None
    if _have_sincos():
        return lambda x: _libm_sincos(float(x))
    return lambda x: (math.sin(x), math.cos(x))


_NB_FLAT = {"cache": True, "fastmath": False, "nogil": True, "_nrt": False}


# --------------------------------------------------------------------------------------------
# numba kernels: one set, on flat row-major buffers
# --------------------------------------------------------------------------------------------
# numba's ``reshape`` of a slice calls a C helper (~15 ns); an MPC step evaluates FK ~300 times,
# so every kernel reads and writes 1-D rows by index (the OCP keeps its rows that way;
# :class:`KinematicsData` keeps T and J as views of one such row). They only read and write their
# arguments, so they are compiled without numba's reference counting (an atomic
# increment/decrement per array argument and call otherwise) and inlined into compiled callers.
# The derivative products need only the Jacobian: its rows 3-5 are the joint axes z_i.
# (numba's disk cache does not see a change here in a cached caller: clear the caches.)
@njit(inline="always", **_NB_FLAT)
def fk_jacobian_flat_kernel(out, o_T, o_J, chain, o_joint, o_tool, o_base, q, n):
    """Tool pose and geometric Jacobian (world frame) on flat row-major buffers.

    Parameters
    ----------
    out : (>= o_T + 16, >= o_J + 6n) 1-D float64 array, written
        ``out[o_T : o_T + 16]`` the world -> tool transform (4, 4) [m], row-major;
        ``out[o_J : o_J + 6n]`` the geometric Jacobian (6, n), row-major: ``J[k, i]`` at
        ``o_J + k n + i`` (rows 3-5 are the joint axes ``z_i``, which is all the derivative
        products need of the frames).
    o_T, o_J : int
        Offsets of the two outputs in ``out`` (non-overlapping).
    chain : 1-D float64 array
        ``chain[o_joint : o_joint + 16n]`` the constant joint transforms (n, 4, 4),
        ``chain[o_tool : o_tool + 16]`` last joint -> tool, ``chain[o_base : o_base + 16]``
        world -> base, all row-major.
    o_joint, o_tool, o_base : int
    q : (>= n,) float64 array
        Joint positions [rad] in ``q[0:n]``.
    n : int
        Number of joints.
    """
    # cos, sin of every joint first (one sincos each), parked in the Jacobian's first two rows
    # (each slot is read before the sweep overwrites it)
    for i in range(n):
        sn, cs = sincos(q[i])
        out[o_J + i] = cs
        out[o_J + n + i] = sn
    # running frame wT_i (3 x 4 part) in registers
    a00 = chain[o_base]
    a01 = chain[o_base + 1]
    a02 = chain[o_base + 2]
    a03 = chain[o_base + 3]
    a10 = chain[o_base + 4]
    a11 = chain[o_base + 5]
    a12 = chain[o_base + 6]
    a13 = chain[o_base + 7]
    a20 = chain[o_base + 8]
    a21 = chain[o_base + 9]
    a22 = chain[o_base + 10]
    a23 = chain[o_base + 11]
    for i in range(n):
        b = o_joint + 16 * i
        b00 = chain[b]
        b01 = chain[b + 1]
        b02 = chain[b + 2]
        b03 = chain[b + 3]
        b10 = chain[b + 4]
        b11 = chain[b + 5]
        b12 = chain[b + 6]
        b13 = chain[b + 7]
        b20 = chain[b + 8]
        b21 = chain[b + 9]
        b22 = chain[b + 10]
        b23 = chain[b + 11]
        # (wT_{i-1} C_i), 3 x 4 part
        m00 = a00 * b00 + a01 * b10 + a02 * b20
        m01 = a00 * b01 + a01 * b11 + a02 * b21
        m02 = a00 * b02 + a01 * b12 + a02 * b22
        m03 = a00 * b03 + a01 * b13 + a02 * b23 + a03
        m10 = a10 * b00 + a11 * b10 + a12 * b20
        m11 = a10 * b01 + a11 * b11 + a12 * b21
        m12 = a10 * b02 + a11 * b12 + a12 * b22
        m13 = a10 * b03 + a11 * b13 + a12 * b23 + a13
        m20 = a20 * b00 + a21 * b10 + a22 * b20
        m21 = a20 * b01 + a21 * b11 + a22 * b21
        m22 = a20 * b02 + a21 * b12 + a22 * b22
        m23 = a20 * b03 + a21 * b13 + a22 * b23 + a23
        # ... Rz(q_i): only the first two columns change
        c = out[o_J + i]
        s = out[o_J + n + i]
        a00 = c * m00 + s * m01
        a01 = -s * m00 + c * m01
        a10 = c * m10 + s * m11
        a11 = -s * m10 + c * m11
        a20 = c * m20 + s * m21
        a21 = -s * m20 + c * m21
        a02 = m02
        a12 = m12
        a22 = m22
        a03 = m03
        a13 = m13
        a23 = m23
        # axis z_i into the Jacobian's angular rows, origin o_i parked in its linear rows
        out[o_J + i] = a03
        out[o_J + n + i] = a13
        out[o_J + 2 * n + i] = a23
        out[o_J + 3 * n + i] = a02
        out[o_J + 4 * n + i] = a12
        out[o_J + 5 * n + i] = a22
    # tool = wT_{n-1} T_tool
    t = o_tool
    for r in range(3):
        if r == 0:
            x0, x1, x2, x3 = a00, a01, a02, a03
        elif r == 1:
            x0, x1, x2, x3 = a10, a11, a12, a13
        else:
            x0, x1, x2, x3 = a20, a21, a22, a23
        for col in range(4):
            out[o_T + 4 * r + col] = (x0 * chain[t + col] + x1 * chain[t + 4 + col]
                                      + x2 * chain[t + 8 + col])
        out[o_T + 4 * r + 3] += x3
    out[o_T + 12] = 0.0
    out[o_T + 13] = 0.0
    out[o_T + 14] = 0.0
    out[o_T + 15] = 1.0
    px = out[o_T + 3]
    py = out[o_T + 7]
    pz = out[o_T + 11]
    for i in range(n):
        zx = out[o_J + 3 * n + i]
        zy = out[o_J + 4 * n + i]
        zz = out[o_J + 5 * n + i]
        rx = px - out[o_J + i]
        ry = py - out[o_J + n + i]
        rz = pz - out[o_J + 2 * n + i]
        out[o_J + i] = zy * rz - zz * ry
        out[o_J + n + i] = zz * rx - zx * rz
        out[o_J + 2 * n + i] = zx * ry - zy * rx


@njit(inline="always", **_NB_FLAT)
def jtw_dq_flat_kernel(out, buf, o_J, n, w):
    """Derivative of the generalized force J(q)^T w with respect to q.

    ``out[i, j] = d(J_i . w)/dq_j``.

    Parameters
    ----------
    out : (n, n) float64 array, written
        ``d(J(q)^T w)/dq`` (per unit w; for a wrench w in N, N*m the entries are N*m/rad).
    buf : 1-D float64 array
        ``buf[o_J : o_J + 6n]`` the Jacobian at q, row-major, as written by
        :func:`fk_jacobian_flat_kernel` (rows 3-5: the joint axes).
    o_J, n : int
        Offset of the Jacobian in ``buf``; number of joints.
    w : (6,) float64 array
        World-frame wrench-like vector ``[f, m]``.

    Notes
    -----
    ``j < i``: ``z_j . (Jv_i x f + z_i x m)``; ``j >= i``: ``f . (z_i x Jv_j)``. O(n^2).
    """
    fx, fy, fz = w[0], w[1], w[2]
    mx, my, mz = w[3], w[4], w[5]
    for i in range(n):
        J0 = buf[o_J + i]
        J1 = buf[o_J + n + i]
        J2 = buf[o_J + 2 * n + i]
        zix = buf[o_J + 3 * n + i]
        ziy = buf[o_J + 4 * n + i]
        ziz = buf[o_J + 5 * n + i]
        # c_i = Jv_i x f + z_i x m
        cx = (J1 * fz - J2 * fy) + (ziy * mz - ziz * my)
        cy = (J2 * fx - J0 * fz) + (ziz * mx - zix * mz)
        cz = (J0 * fy - J1 * fx) + (zix * my - ziy * mx)
        for j in range(i):
            out[i, j] = (buf[o_J + 3 * n + j] * cx + buf[o_J + 4 * n + j] * cy
                         + buf[o_J + 5 * n + j] * cz)
        # d_i = f x z_i ; f . (z_i x Jv_j) = Jv_j . (f x z_i)
        dx = fy * ziz - fz * ziy
        dy = fz * zix - fx * ziz
        dz = fx * ziy - fy * zix
        for j in range(i, n):
            out[i, j] = buf[o_J + j] * dx + buf[o_J + n + j] * dy + buf[o_J + 2 * n + j] * dz


@njit(inline="always", **_NB_FLAT)
def grad_wjv_flat_kernel(out, buf, o_J, n, v, w):
    """Gradient ``grad_q (w^T J(q) v)`` = ``(d(Jv)/dq)^T w`` = ``(d(J^T w)/dq)^T v``.

    ``out`` (n,) the gradient (per unit v and w); ``buf[o_J : o_J + 6n]`` the Jacobian as
    written by :func:`fk_jacobian_flat_kernel` (its rows 3-5 are the joint axes); ``v`` (n,) a
    joint-space vector, ``w`` (6,) a world-frame twist/wrench-like vector ``[linear, angular]``.
    O(n): a forward sweep accumulates ``P_j = sum_{i<=j} v_i z_i``, a backward sweep
    ``S_j = sum_{i>j} v_i Jv_i`` and ``A_j = sum_{i>j} v_i z_i`` (see the module docstring),
    dotted with w on the fly: ``out_j = f . (z_j x S_j + P_j x Jv_j) + m . (z_j x A_j)``.
    With w a unit vector e_k it is row k of ``d(J v)/dq``
    (:meth:`KinematicsData.jacobian_vector_derivative`).
    """
    fx, fy, fz = w[0], w[1], w[2]
    mx, my, mz = w[3], w[4], w[5]
    Px = 0.0
    Py = 0.0
    Pz = 0.0
    for j in range(n):
        J0 = buf[o_J + j]
        J1 = buf[o_J + n + j]
        J2 = buf[o_J + 2 * n + j]
        Px += v[j] * buf[o_J + 3 * n + j]
        Py += v[j] * buf[o_J + 4 * n + j]
        Pz += v[j] * buf[o_J + 5 * n + j]
        out[j] = fx * (Py * J2 - Pz * J1) + fy * (Pz * J0 - Px * J2) + fz * (Px * J1 - Py * J0)
    Sx = 0.0
    Sy = 0.0
    Sz = 0.0
    Ax = 0.0
    Ay = 0.0
    Az = 0.0
    for j in range(n - 1, -1, -1):
        zx = buf[o_J + 3 * n + j]
        zy = buf[o_J + 4 * n + j]
        zz = buf[o_J + 5 * n + j]
        out[j] += (
            fx * (zy * Sz - zz * Sy)
            + fy * (zz * Sx - zx * Sz)
            + fz * (zx * Sy - zy * Sx)
            + mx * (zy * Az - zz * Ay)
            + my * (zz * Ax - zx * Az)
            + mz * (zx * Ay - zy * Ax)
        )
        Sx += v[j] * buf[o_J + j]
        Sy += v[j] * buf[o_J + n + j]
        Sz += v[j] * buf[o_J + 2 * n + j]
        Ax += v[j] * zx
        Ay += v[j] * zy
        Az += v[j] * zz


@njit(inline="always", **_NB_FLAT)
def grad_wjv2_flat_kernel(out_a, out_b, buf, o_J, n, va, wa, vb, wb):
    """Two gradients in one sweep over the Jacobian: ``out_a = grad_q(wa^T J va)``,
    ``out_b = grad_q(wb^T J vb)`` (each (n,), bit-identical to two
    :func:`grad_wjv_flat_kernel` calls; J read once)."""
    fx, fy, fz = wa[0], wa[1], wa[2]
    mx, my, mz = wa[3], wa[4], wa[5]
    gx, gy, gz = wb[0], wb[1], wb[2]
    nx_, ny_, nz_ = wb[3], wb[4], wb[5]
    Px = 0.0
    Py = 0.0
    Pz = 0.0
    Qx = 0.0
    Qy = 0.0
    Qz = 0.0
    for j in range(n):
        J0 = buf[o_J + j]
        J1 = buf[o_J + n + j]
        J2 = buf[o_J + 2 * n + j]
        zx = buf[o_J + 3 * n + j]
        zy = buf[o_J + 4 * n + j]
        zz = buf[o_J + 5 * n + j]
        Px += va[j] * zx
        Py += va[j] * zy
        Pz += va[j] * zz
        Qx += vb[j] * zx
        Qy += vb[j] * zy
        Qz += vb[j] * zz
        out_a[j] = fx * (Py * J2 - Pz * J1) + fy * (Pz * J0 - Px * J2) + fz * (Px * J1 - Py * J0)
        out_b[j] = gx * (Qy * J2 - Qz * J1) + gy * (Qz * J0 - Qx * J2) + gz * (Qx * J1 - Qy * J0)
    Sx = 0.0
    Sy = 0.0
    Sz = 0.0
    Ax = 0.0
    Ay = 0.0
    Az = 0.0
    Tx = 0.0
    Ty = 0.0
    Tz = 0.0
    Bx = 0.0
    By = 0.0
    Bz = 0.0
    for j in range(n - 1, -1, -1):
        J0 = buf[o_J + j]
        J1 = buf[o_J + n + j]
        J2 = buf[o_J + 2 * n + j]
        zx = buf[o_J + 3 * n + j]
        zy = buf[o_J + 4 * n + j]
        zz = buf[o_J + 5 * n + j]
        out_a[j] += (
            fx * (zy * Sz - zz * Sy)
            + fy * (zz * Sx - zx * Sz)
            + fz * (zx * Sy - zy * Sx)
            + mx * (zy * Az - zz * Ay)
            + my * (zz * Ax - zx * Az)
            + mz * (zx * Ay - zy * Ax)
        )
        out_b[j] += (
            gx * (zy * Tz - zz * Ty)
            + gy * (zz * Tx - zx * Tz)
            + gz * (zx * Ty - zy * Tx)
            + nx_ * (zy * Bz - zz * By)
            + ny_ * (zz * Bx - zx * Bz)
            + nz_ * (zx * By - zy * Bx)
        )
        Sx += va[j] * J0
        Sy += va[j] * J1
        Sz += va[j] * J2
        Ax += va[j] * zx
        Ay += va[j] * zy
        Az += va[j] * zz
        Tx += vb[j] * J0
        Ty += vb[j] * J1
        Tz += vb[j] * J2
        Bx += vb[j] * zx
        By += vb[j] * zy
        Bz += vb[j] * zz

# --------------------------------------------------------------------------------------------
# Python API
# --------------------------------------------------------------------------------------------
_vec = finite_array
_rotation = rotation_matrix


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


_UNIT6 = np.eye(6)


class KinematicsData:
    """Preallocated workspace for one chain (Pinocchio's ``Data``).

    ``update(q)`` fills ``T`` (4, 4) and ``J`` (6, n) in place (both views of one flat row,
    ``buffer``, the layout the kernels use); the derivative methods then write into their own
    preallocated arrays and return them (views into this object: copy them if you keep them
    across calls).

    Parameters
    ----------
    chain : SerialChain
        The (immutable) chain; its transforms are packed into one row (``chain_row``: joint
        transforms, tool, base, row-major) once.
    """

    def __init__(self, chain: SerialChain):
        if not isinstance(chain, SerialChain):
            raise ValueError(f"chain: expected a SerialChain, got {type(chain).__name__}")
        self.chain = chain
        n = chain.n
        self.n = n
        self.chain_row = np.concatenate([
            np.ascontiguousarray(chain.joint_transforms, dtype=np.float64).reshape(-1),
            np.ascontiguousarray(chain.tool_transform, dtype=np.float64).reshape(-1),
            np.ascontiguousarray(chain.base_transform, dtype=np.float64).reshape(-1)])
        self._o_tool = 16 * n
        self._o_base = 16 * n + 16
        self.q = np.zeros(n)
        self.buffer = np.zeros(16 + 6 * n)
        self.T = self.buffer[:16].reshape(4, 4)
        self.T[:] = np.eye(4)
        self.J = self.buffer[16:].reshape(6, n)
        self.tool_pos = np.zeros(3)
        #: The flat kernel's workspace for a compiled caller, ``(buffer, chain_row, o_tool,
        #: o_base, q, tool_pos)``: :func:`fk_jacobian_flat_kernel`'s output row, chain row and
        #: offsets (the pose at 0, the Jacobian at 16), the joint positions it reads and where
        #: :meth:`recompute` puts the tool position. Fixed arrays, written in place.
        self.fk_workspace = (self.buffer, self.chain_row, self._o_tool, self._o_base, self.q,
                             self.tool_pos)
        self.dJv = np.zeros((6, n))
        self.dJtw = np.zeros((n, n))
        self.grad = np.zeros(n)
        self._v = np.zeros(n)
        self._w = np.zeros(6)

    def update(self, q, check_limits: bool = False) -> None:
        """Compute pose and Jacobian at ``q`` (n,) [rad] (shape, finiteness and, with
        ``check_limits``, the joint limits checked: ``ValueError`` naming ``q``)."""
        self.q[:] = self.chain.check_q(q, "q", limits=check_limits)
        self.recompute()

    def recompute(self) -> None:
        """Compute pose and Jacobian at ``self.q`` as it stands (for callers that have already
        checked the joint positions they wrote into it: no validation here)."""
        fk_jacobian_flat_kernel(self.buffer, 0, 16, self.chain_row, 0, self._o_tool,
                                self._o_base, self.q, self.n)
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
        """``d(J v)/dq`` (6, n) at the last ``update``; ``v`` (n,): row k is
        ``grad_q (e_k^T J v)``."""
        self._v[:] = _vec("v", v, (self.n,))
        for k in range(6):
            grad_wjv_flat_kernel(self.dJv[k], self.buffer, 16, self.n, self._v, _UNIT6[k])
        return self.dJv

    def jacobian_transpose_derivative(self, w) -> np.ndarray:
        """``d(J^T w)/dq`` (n, n) at the last ``update``; ``w`` (6,)."""
        self._w[:] = _vec("w", w, (6,))
        jtw_dq_flat_kernel(self.dJtw, self.buffer, 16, self.n, self._w)
        return self.dJtw

    def grad_wjv(self, v, w) -> np.ndarray:
        """``grad_q (w^T J v)`` (n,) at the last ``update``; ``v`` (n,), ``w`` (6,)."""
        self._v[:] = _vec("v", v, (self.n,))
        self._w[:] = _vec("w", w, (6,))
        grad_wjv_flat_kernel(self.grad, self.buffer, 16, self.n, self._v, self._w)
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
    return Pose._from_transform(_data(chain, q, check_limits).T)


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
