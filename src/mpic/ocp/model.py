r"""The interaction OCP's compiled functions: dynamics (19) and constraint rows (21)-(22); the
cost (20) is a sum of terms (:mod:`mpic.ocp.terms`, assembled by :mod:`mpic.ocp.assemble`).

All functions follow the solver's kernel signatures (output first; ``p`` the grid row -- only the
references, which these functions do not read --, ``c`` and ``ci`` the constant data: chain,
gains, K̄, plane, lag, constraint rows, and the mode switches; ``w`` the scratch row; see
:mod:`mpic.ocp.layout`). Every offset is a layout constant or a function of the joint count
``n = u.shape[0]`` (a literal in the per-chain copy, :mod:`mpic.ocp.chain_model`); the modes
are integers in ``ci`` (the same compiled step serves every mode).

Dynamics (19), with ``a = K_P/D``, ``b = 1/D`` (diagonal PD gains, eq. (7)):

.. math::
    \dot q = a\circ(q_d - q) - b\circ(J(q)^T F), \quad \dot q_d = u, \quad
    \dot F = s(p)\,\bar K J(q) u, \quad \dot p = J(q)\dot q .

Lagged (second-order) robot model, option ``lag_s = τ_v > 0``: the state gains the joint
velocities ``v`` and (7) becomes the velocity they follow with time constant ``τ_v``,

.. math::
    \dot q = v, \quad \tau_v \dot v = a\circ(q_d - q) - b\circ(J(q)^T F) - v ,

i.e. ``M q̈ + D q̇ + K_P (q - q_d) = -J^T F`` with the inertia taken as ``M = τ_v D`` (joint
inertia proportional to the damping): one lumped time constant for the PD loop's inertial lag,
slow enough for the explicit integrator (``Δτ/τ_v`` < 1) where the Panda's full M(q) is not
(its fastest mode has D/M ≈ 670 1/s). In the force and pose rates ``q̇`` is then ``v``.
With it, the transposed products use ``ṽ = v_v / τ_v`` in place of ``v_q + J^T v_p`` below,
and ``(∂f/∂v)^T v = v_q - ṽ + J^T v_pe`` (``v_pe = v_p + s K̄^T v_F`` for the actual rate).

``K̄`` (world frame) is evaluated once per MPC step at the measured configuration and held over
the horizon (the paper's eq. (14) is local). ``s(p)`` is the contact indicator: 1 for the
threshold model (16), whose free directions are already zeroed in ``K̄``; for the geometric
model (17) a smooth function of the predicted tool position's penetration ``d`` into the
modelled plane (:func:`mpic.interaction.indicator.contact_indicator` of the depth
:func:`~mpic.interaction.indicator.plane_depth`), so the prediction sees a contact coming.

Transposed products (the adjoint's): with ``v = [v_q, v_qd, v_F, v_p]``, ``ṽ = v_q + J^T v_p``
and ``c = b∘ṽ``

.. math::
    (\partial f/\partial q)^T v &= -a∘ṽ - ∇_q(F^T J c) + ∇_q(v_p^T J \dot q)
                                   + s\,∇_q((\bar K^T v_F)^T J u) \\
    (\partial f/\partial q_d)^T v &= a∘ṽ, \quad (\partial f/\partial F)^T v = -J c, \quad
    (\partial f/\partial t)^T v = (v_F^T \bar K J u)\,∂s/∂t \\
    (\partial f/\partial u)^T v &= v_{qd} + s\,J^T \bar K^T v_F

where ``∇_q(w^T J v)`` is :func:`mpic.robot.kinematics.grad_wjv_flat_kernel` (evaluated from the
Jacobian ``f`` caches in the scratch row, two of them in one sweep).

The cost terms read the contact indicator ``s`` and ``ds/dp`` that ``f`` stores in the scratch
row (``layout.OcpLayout.w_s``): the pose term's out-of-contact weight is scaled by ``1 - s``.
Constraint rows (:mod:`mpic.ocp.constraints`): ``h_k = a_k · x[s_k : s_k + m_k] - c_k ≤ 0``.

Implementation notes (speed; an MPC step calls f ~300 and dfdx_vec ~230 times): the functions
read the constant data and scratch rows by index (numba's ``reshape`` of a slice costs a C call),
call the flat kinematics kernels (:func:`~mpic.robot.kinematics.fk_jacobian_flat_kernel`, one
``sincos`` per joint; :func:`~mpic.robot.kinematics.grad_wjv2_flat_kernel`, both gradients of
the q block in one sweep), which are inlined, and are compiled without numba's reference
counting (``_nrt=False``: they allocate nothing). The arithmetic is the straightforward
formulas' in their order, so the results are bit-identical to a plain implementation: the
closed loop is sensitive to last-bit changes (a 1-ulp sin/cos change alters the 2000-step chalk
run's inputs by 20 %), so "faster" here never means "slightly different". numba's cache of
this module is keyed on the inlined kinematics' source too (:mod:`mpic._numba_cache`).

The OCP solves with a per-chain copy of this module (:mod:`mpic.ocp.chain_model`) in which the
global ``fk_jacobian_flat_kernel`` is rebound to the chain's generated kernel
(:mod:`mpic.robot.codegen`: the chain's constants compiled in); keep the kinematics call
through that one name.
"""

from __future__ import annotations

from numba import njit

from mpic.interaction.indicator import contact_indicator, plane_depth
from mpic.ocp import layout as L
from mpic.robot.kinematics import (
    fk_jacobian_flat_kernel,
    grad_wjv2_flat_kernel,
    grad_wjv_flat_kernel,
)

_NB = {"cache": True, "fastmath": False, "error_model": "numpy", "_nrt": False}


# Scratch row (see :mod:`mpic.ocp.layout`): offsets for an n-joint chain.
@njit(inline="always", **_NB)
def _w_qdot(n):
    return L.W_J + 6 * n


@njit(inline="always", **_NB)
def _w_s(n):
    return L.W_J + 7 * n


@njit(**_NB)
def f(out, t, x, u, p, c, ci, w):
    n = u.shape[0]
    oa = L.C_A
    obb = L.b_offset(n)
    ok = L.C_KBAR
    oc = L.C_PLANE
    wj = L.W_J
    wq = _w_qdot(n)
    ws = _w_s(n)
    wr = ws + 4
    fk_jacobian_flat_kernel(w, L.W_T, wj, c, L.joint_t_offset(n), L.C_TOOL_T, L.C_BASE_T, x, n)
    iF = 2 * n
    ip = 2 * n + 6
    # contact indicator
    s = 1.0
    dsx = 0.0
    dsy = 0.0
    dsz = 0.0
    if ci[L.I_GEOMETRIC] != 0:
        nx_ = c[oc + 3]
        ny_ = c[oc + 4]
        nz_ = c[oc + 5]
        depth = plane_depth(x[ip], x[ip + 1], x[ip + 2], c[oc], c[oc + 1], c[oc + 2],
                            nx_, ny_, nz_)
        s, ds = contact_indicator(depth, c[oc + 6], c[oc + 7])
        dsx = -ds * nx_
        dsy = -ds * ny_
        dsz = -ds * nz_
    w[ws] = s
    w[ws + 1] = dsx
    w[ws + 2] = dsy
    w[ws + 3] = dsz
    # q dynamics (7) and q_d; with the lag (tau > 0) (7) sets the velocity the state v follows
    lagged = ci[L.I_LAGGED] != 0
    tau = c[L.C_LAG]
    iv = 2 * n + 12
    F0 = x[iF]
    F1 = x[iF + 1]
    F2 = x[iF + 2]
    F3 = x[iF + 3]
    F4 = x[iF + 4]
    F5 = x[iF + 5]
    for i in range(n):
        jtf = 0.0
        jtf += w[wj + i] * F0
        jtf += w[wj + n + i] * F1
        jtf += w[wj + 2 * n + i] * F2
        jtf += w[wj + 3 * n + i] * F3
        jtf += w[wj + 4 * n + i] * F4
        jtf += w[wj + 5 * n + i] * F5
        qd_i = c[oa + i] * (x[n + i] - x[i]) - c[obb + i] * jtf
        if lagged:
            out[iv + i] = (qd_i - x[iv + i]) / tau
            qd_i = x[iv + i]
        w[wq + i] = qd_i
        out[i] = qd_i
        out[n + i] = u[i]
    # force (14) and pose (15); the force rate follows J u (mode 0) or J q̇ (mode 1)
    actual = ci[L.I_RATE] == L.RATE_ACTUAL
    # J q̇ (six independent sums in one pass, each in the order of i)
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    a4 = 0.0
    a5 = 0.0
    for i in range(n):
        qi = w[wq + i]
        a0 += w[wj + i] * qi
        a1 += w[wj + n + i] * qi
        a2 += w[wj + 2 * n + i] * qi
        a3 += w[wj + 3 * n + i] * qi
        a4 += w[wj + 4 * n + i] * qi
        a5 += w[wj + 5 * n + i] * qi
    out[ip] = a0
    out[ip + 1] = a1
    out[ip + 2] = a2
    out[ip + 3] = a3
    out[ip + 4] = a4
    out[ip + 5] = a5
    for k in range(6):
        if actual:
            w[wr + k] = out[ip + k]  # the rate vector r, read by dfdx_vec
        else:
            row = wj + k * n
            ju = 0.0
            for i in range(n):
                ju += w[row + i] * u[i]
            w[wr + k] = ju
    r0 = w[wr]
    r1 = w[wr + 1]
    r2 = w[wr + 2]
    r3 = w[wr + 3]
    r4 = w[wr + 4]
    r5 = w[wr + 5]
    for r in range(6):
        o = ok + 6 * r
        acc = 0.0
        acc += c[o] * r0
        acc += c[o + 1] * r1
        acc += c[o + 2] * r2
        acc += c[o + 3] * r3
        acc += c[o + 4] * r4
        acc += c[o + 5] * r5
        out[iF + r] = s * acc


@njit(**_NB)
def dfdx_vec(out, t, x, u, p, c, ci, w, vec):
    n = u.shape[0]
    oa = L.C_A
    obb = L.b_offset(n)
    ok = L.C_KBAR
    actual = ci[L.I_RATE] == L.RATE_ACTUAL
    wj = L.W_J
    wq = _w_qdot(n)
    ws = _w_s(n)
    wr = ws + 4
    s = w[ws]
    iF = 2 * n
    ip = 2 * n + 6
    # temporaries in the scratch row after the rate vector r (6): vt, c, g_a, g_b, g_c (n each),
    # kv, vpe (6 each)
    tmp = wr + 6
    vt = w[tmp : tmp + n]
    cb = w[tmp + n : tmp + 2 * n]
    ga = w[tmp + 2 * n : tmp + 3 * n]
    gb = w[tmp + 3 * n : tmp + 4 * n]
    gc = w[tmp + 4 * n : tmp + 5 * n]
    kv = w[tmp + 5 * n : tmp + 5 * n + 6]
    vpe = w[tmp + 5 * n + 6 : tmp + 5 * n + 12]
    qdot = w[wq : wq + n]
    # kv = K̄^T v_F and ktv = v_F^T K̄ r
    v0 = vec[iF]
    v1 = vec[iF + 1]
    v2 = vec[iF + 2]
    v3 = vec[iF + 3]
    v4 = vec[iF + 4]
    v5 = vec[iF + 5]
    ktv = 0.0
    for r in range(6):
        acc = 0.0
        acc += c[ok + r] * v0
        acc += c[ok + 6 + r] * v1
        acc += c[ok + 12 + r] * v2
        acc += c[ok + 18 + r] * v3
        acc += c[ok + 24 + r] * v4
        acc += c[ok + 30 + r] * v5
        kv[r] = acc
        ktv += acc * w[wr + r]
    # mode 1: f_F = s K̄ f_p, so v_F enters like an extra v_p = s kv
    for k in range(6):
        vpe[k] = vec[ip + k] + (s * kv[k] if actual else 0.0)
    lagged = ci[L.I_LAGGED] != 0
    tau = c[L.C_LAG]
    iv = 2 * n + 12
    e0 = vpe[0]
    e1 = vpe[1]
    e2 = vpe[2]
    e3 = vpe[3]
    e4 = vpe[4]
    e5 = vpe[5]
    for i in range(n):
        if lagged:
            acc = vec[iv + i] / tau
        else:
            acc = vec[i]
            acc += w[wj + i] * e0
            acc += w[wj + n + i] * e1
            acc += w[wj + 2 * n + i] * e2
            acc += w[wj + 3 * n + i] * e3
            acc += w[wj + 4 * n + i] * e4
            acc += w[wj + 5 * n + i] * e5
        vt[i] = acc
        cb[i] = c[obb + i] * acc
    # v block (lagged model): v enters q' = v, v' = -v / tau and the rates J v
    if lagged:
        for i in range(n):
            acc = vec[i] - vt[i]
            acc += w[wj + i] * e0
            acc += w[wj + n + i] * e1
            acc += w[wj + 2 * n + i] * e2
            acc += w[wj + 3 * n + i] * e3
            acc += w[wj + 4 * n + i] * e4
            acc += w[wj + 5 * n + i] * e5
            out[iv + i] = acc
    # q block: -a∘ṽ - ∇(F^T J c) + ∇(v_pe^T J q̇) [+ s ∇((K̄^T v_F)^T J u)], one sweep over J
    grad_wjv2_flat_kernel(ga, gb, w, wj, n, cb, x[iF : iF + 6], qdot, vpe)
    for i in range(n):
        out[i] = -c[oa + i] * vt[i] - ga[i]
    for i in range(n):
        out[i] += gb[i]
    if not actual and s != 0.0:
        grad_wjv_flat_kernel(gc, w, wj, n, u, kv)
        for i in range(n):
            out[i] += s * gc[i]
    # q_d block
    for i in range(n):
        out[n + i] = c[oa + i] * vt[i]
    # F block: -J c (six independent sums in one pass, each in the order of i)
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    a4 = 0.0
    a5 = 0.0
    for i in range(n):
        cb_i = cb[i]
        a0 += w[wj + i] * cb_i
        a1 += w[wj + n + i] * cb_i
        a2 += w[wj + 2 * n + i] * cb_i
        a3 += w[wj + 3 * n + i] * cb_i
        a4 += w[wj + 4 * n + i] * cb_i
        a5 += w[wj + 5 * n + i] * cb_i
    out[iF] = -a0
    out[iF + 1] = -a1
    out[iF + 2] = -a2
    out[iF + 3] = -a3
    out[iF + 4] = -a4
    out[iF + 5] = -a5
    # p block: only the position, through the indicator
    out[ip] = w[ws + 1] * ktv
    out[ip + 1] = w[ws + 2] * ktv
    out[ip + 2] = w[ws + 3] * ktv
    out[ip + 3] = 0.0
    out[ip + 4] = 0.0
    out[ip + 5] = 0.0


@njit(**_NB)
def dfdu_vec(out, t, x, u, p, c, ci, w, vec):
    n = u.shape[0]
    ok = L.C_KBAR
    wj = L.W_J
    s = w[_w_s(n)]
    iF = 2 * n
    for i in range(n):
        out[i] = vec[n + i]
    if s != 0.0 and ci[L.I_RATE] != L.RATE_ACTUAL:
        for r in range(6):
            kv0 = 0.0
            for k in range(6):
                kv0 += c[ok + 6 * k + r] * vec[iF + k]
            kv0 *= s
            row = wj + r * n
            for i in range(n):
                out[i] += w[row + i] * kv0


# ---------------------------------------------------------------------------------------------
# constraint rows (21a), (22a), (22b): h_k = a_k . x[s_k : s_k + m_k] - c_k <= 0
# ---------------------------------------------------------------------------------------------
# Only the first ci[I_N_ACTIVE] rows (nh_active) are written and read: the masked rows after
# them (layout.constraint_rows) are never evaluated by the solver. Row k: bound c[r], the
# coefficients c[r + 1 : r + 1 + m] (r = rows_offset + ROW_SIZE k); its first state index s and
# coefficient count m in ci.
@njit(**_NB)
def h(out, t, x, u, p, c, ci, w):
    n = u.shape[0]
    o = L.rows_offset(n)
    for k in range(ci[L.I_N_ACTIVE]):
        r = o + L.ROW_SIZE * k
        s = ci[L.I_ROWS + 2 * k]
        m = ci[L.I_ROWS + 2 * k + 1]
        if m == 1:  # a box row: one coefficient (the fast path)
            out[k] = c[r + 1] * x[s] - c[r]
            continue
        acc = 0.0
        for j in range(m):
            acc += c[r + 1 + j] * x[s + j]
        out[k] = acc - c[r]


@njit(**_NB)
def dhdx_vec(out, t, x, u, p, c, ci, w, vec):
    n = u.shape[0]
    o = L.rows_offset(n)
    for j in range(out.shape[0]):
        out[j] = 0.0
    for k in range(ci[L.I_N_ACTIVE]):
        r = o + L.ROW_SIZE * k
        s = ci[L.I_ROWS + 2 * k]
        v = vec[k]
        m = ci[L.I_ROWS + 2 * k + 1]
        if m == 1:
            out[s] += c[r + 1] * v
            continue
        for j in range(m):
            out[s + j] += c[r + 1 + j] * v


@njit(**_NB)
def dhdu_vec(out, t, x, u, p, c, ci, w, vec):
    for j in range(out.shape[0]):
        out[j] = 0.0
