r"""The interaction OCP's compiled functions: dynamics (19), cost (20), box constraints (21)-(22).

All functions follow the solver's kernel signatures (output first; ``p`` the parameter row of the
grid point, ``w`` its scratch row, see :mod:`mpic.ocp.layout`).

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
modelled surface (:func:`anticipation_indicator`), so the prediction sees a contact coming.

Transposed products (the adjoint's): with ``v = [v_q, v_qd, v_F, v_p]``, ``ṽ = v_q + J^T v_p``
and ``c = b∘ṽ``

.. math::
    (\partial f/\partial q)^T v &= -a∘ṽ - ∇_q(F^T J c) + ∇_q(v_p^T J \dot q)
                                   + s\,∇_q((\bar K^T v_F)^T J u) \\
    (\partial f/\partial q_d)^T v &= a∘ṽ, \quad (\partial f/\partial F)^T v = -J c, \quad
    (\partial f/\partial t)^T v = (v_F^T \bar K J u)\,∂s/∂t \\
    (\partial f/\partial u)^T v &= v_{qd} + s\,J^T \bar K^T v_F

where ``∇_q(w^T J v)`` is :func:`mpic.robot.kinematics.grad_wjv_kernel` (frames cached by ``f``).

Cost (20) with diagonal weights and ``‖e‖²_A = ½ eᵀAe``:
``l = ½Σ W_q (q-q_ref)² + ½Σ (W_p + (1-s) W_p,free) (p-p_ref)² + ½Σ W_F (F-F_ref)² + ½Σ W_u u²``,
terminal ``V`` alike with the terminal weights. ``W_p,free`` (zero unless asked for) weighs the
pose only out of contact, as the contact indicator ``s`` sees it: with it a task can approach
along a pose reference and hand the contact direction over to the force term on touching -- a
hybrid force/motion selection switched by the environment model (17) instead of fixed.
Box constraints: ``h_k = sign_k (x[idx_k] - bound_k) ≤ 0``.
"""

from __future__ import annotations

from numba import njit

from mpic.ocp import layout as L
from mpic.robot.kinematics import fk_jacobian_kernel, grad_wjv_kernel

_NB = {"cache": True, "fastmath": False, "error_model": "numpy"}


@njit(**_NB)
def anticipation_indicator(depth, margin, band):
    """Contact indicator of the geometric model (17) along the prediction, and its derivative.

    ``s = 1`` once the predicted tool point is within ``margin`` [m] of the surface or inside it
    (``depth >= -margin``) and ``s = 0`` farther out than ``margin + band``; in between a C1
    smoothstep ``3r^2 - 2r^3``, ``r = (depth + margin + band) / band``, so the prediction sees
    the contact coming over ``band`` [m] and the gradient is defined everywhere.
    Returns ``(s, ds/ddepth)`` [1, 1/m].
    """
    r = (depth + margin + band) / band
    if r >= 1.0:
        return 1.0, 0.0
    if r <= 0.0:
        return 0.0, 0.0
    return r * r * (3.0 - 2.0 * r), 6.0 * r * (1.0 - r) / band


@njit(**_NB)
def f(out, t, x, u, p, w):
    n = int(p[0])
    oj = int(p[L.N_HEADER + L.F_JOINT_T])
    ot = int(p[L.N_HEADER + L.F_TOOL_T])
    ob = int(p[L.N_HEADER + L.F_BASE_T])
    oa = int(p[L.N_HEADER + L.F_A])
    obb = int(p[L.N_HEADER + L.F_B])
    ok = int(p[L.N_HEADER + L.F_KBAR])
    oc = int(p[L.N_HEADER + L.F_CONTACT])
    wj = 16
    wf = 16 + 6 * n
    wq = 16 + 22 * n
    ws = 16 + 23 * n
    T = w[0:16].reshape(4, 4)
    J = w[wj : wj + 6 * n].reshape(6, n)
    frames = w[wf : wf + 16 * n].reshape(n, 4, 4)
    fk_jacobian_kernel(
        T,
        J,
        frames,
        p[oj : oj + 16 * n].reshape(n, 4, 4),
        p[ot : ot + 16].reshape(4, 4),
        p[ob : ob + 16].reshape(4, 4),
        x[0:n],
    )
    iF = 2 * n
    ip = 2 * n + 6
    # contact indicator
    s = 1.0
    dsx = 0.0
    dsy = 0.0
    dsz = 0.0
    if p[oc] > 0.5:
        nx_ = p[oc + 4]
        ny_ = p[oc + 5]
        nz_ = p[oc + 6]
        depth = -(
            (x[ip] - p[oc + 1]) * nx_
            + (x[ip + 1] - p[oc + 2]) * ny_
            + (x[ip + 2] - p[oc + 3]) * nz_
        )
        s, ds = anticipation_indicator(depth, p[oc + 7], p[oc + 8])
        dsx = -ds * nx_
        dsy = -ds * ny_
        dsz = -ds * nz_
    w[ws] = s
    w[ws + 1] = dsx
    w[ws + 2] = dsy
    w[ws + 3] = dsz
    # q dynamics (7) and q_d; with the lag (tau > 0) (7) sets the velocity the state v follows
    tau = p[int(p[L.N_HEADER + L.F_LAG])]
    iv = 2 * n + 12
    for i in range(n):
        jtf = 0.0
        for k in range(6):
            jtf += J[k, i] * x[iF + k]
        qd_i = p[oa + i] * (x[n + i] - x[i]) - p[obb + i] * jtf
        if tau > 0.0:
            out[iv + i] = (qd_i - x[iv + i]) / tau
            qd_i = x[iv + i]
        w[wq + i] = qd_i
        out[i] = qd_i
        out[n + i] = u[i]
    # force (14) and pose (15); the force rate follows J u (mode 0) or J q̇ (mode 1)
    mode = p[oc + 9]
    for k in range(6):
        ju = 0.0
        jq = 0.0
        for i in range(n):
            ju += J[k, i] * u[i]
            jq += J[k, i] * w[wq + i]
        out[ip + k] = jq
        w[ws + 4 + k] = jq if mode > 0.5 else ju  # the rate vector r, read by dfdx_vec
    for r in range(6):
        acc = 0.0
        for k in range(6):
            acc += p[ok + 6 * r + k] * w[ws + 4 + k]
        out[iF + r] = s * acc


@njit(**_NB)
def dfdx_vec(out, t, x, u, p, w, vec):
    n = int(p[0])
    oa = int(p[L.N_HEADER + L.F_A])
    obb = int(p[L.N_HEADER + L.F_B])
    ok = int(p[L.N_HEADER + L.F_KBAR])
    oc = int(p[L.N_HEADER + L.F_CONTACT])
    mode = p[oc + 9]
    wj = 16
    wf = 16 + 6 * n
    wq = 16 + 22 * n
    ws = 16 + 23 * n
    tmp = ws + 4
    J = w[wj : wj + 6 * n].reshape(6, n)
    frames = w[wf : wf + 16 * n].reshape(n, 4, 4)
    tool_pos = w[0:16].reshape(4, 4)[0:3, 3]
    s = w[ws]
    iF = 2 * n
    ip = 2 * n + 6
    # temporaries in the scratch row after the rate vector r (6): vt, c, g (n each), kv, vpe (6)
    vt = w[tmp + 6 : tmp + 6 + n]
    c = w[tmp + 6 + n : tmp + 6 + 2 * n]
    g = w[tmp + 6 + 2 * n : tmp + 6 + 3 * n]
    kv = w[tmp + 6 + 3 * n : tmp + 12 + 3 * n]
    vpe = w[tmp + 12 + 3 * n : tmp + 18 + 3 * n]
    qdot = w[wq : wq + n]
    vF = vec[iF : iF + 6]
    # kv = K̄^T v_F and ktv = v_F^T K̄ r
    ktv = 0.0
    for r in range(6):
        acc = 0.0
        for k in range(6):
            acc += p[ok + 6 * k + r] * vF[k]
        kv[r] = acc
        ktv += acc * w[tmp + r]
    # mode 1: f_F = s K̄ f_p, so v_F enters like an extra v_p = s kv
    for k in range(6):
        vpe[k] = vec[ip + k] + (s * kv[k] if mode > 0.5 else 0.0)
    tau = p[int(p[L.N_HEADER + L.F_LAG])]
    iv = 2 * n + 12
    for i in range(n):
        if tau > 0.0:
            acc = vec[iv + i] / tau
        else:
            acc = vec[i]
            for k in range(6):
                acc += J[k, i] * vpe[k]
        vt[i] = acc
        c[i] = p[obb + i] * acc
    # v block (lagged model): v enters q' = v, v' = -v / tau and the rates J v
    if tau > 0.0:
        for i in range(n):
            acc = vec[i] - vt[i]
            for k in range(6):
                acc += J[k, i] * vpe[k]
            out[iv + i] = acc
    # q block
    grad_wjv_kernel(g, J, frames, tool_pos, c, x[iF : iF + 6])
    for i in range(n):
        out[i] = -p[oa + i] * vt[i] - g[i]
    grad_wjv_kernel(g, J, frames, tool_pos, qdot, vpe)
    for i in range(n):
        out[i] += g[i]
    if mode <= 0.5 and s != 0.0:
        grad_wjv_kernel(g, J, frames, tool_pos, u, kv)
        for i in range(n):
            out[i] += s * g[i]
    # q_d block
    for i in range(n):
        out[n + i] = p[oa + i] * vt[i]
    # F block: -J c
    for k in range(6):
        acc = 0.0
        for i in range(n):
            acc += J[k, i] * c[i]
        out[iF + k] = -acc
    # p block: only the position, through the indicator
    out[ip] = w[ws + 1] * ktv
    out[ip + 1] = w[ws + 2] * ktv
    out[ip + 2] = w[ws + 3] * ktv
    out[ip + 3] = 0.0
    out[ip + 4] = 0.0
    out[ip + 5] = 0.0


@njit(**_NB)
def dfdu_vec(out, t, x, u, p, w, vec):
    n = int(p[0])
    ok = int(p[L.N_HEADER + L.F_KBAR])
    wj = 16
    ws = 16 + 23 * n
    J = w[wj : wj + 6 * n].reshape(6, n)
    s = w[ws]
    iF = 2 * n
    kv0 = 0.0
    for i in range(n):
        out[i] = vec[n + i]
    if s != 0.0 and p[int(p[L.N_HEADER + L.F_CONTACT]) + 9] <= 0.5:
        for r in range(6):
            kv0 = 0.0
            for k in range(6):
                kv0 += p[ok + 6 * k + r] * vec[iF + k]
            kv0 *= s
            for i in range(n):
                out[i] += J[r, i] * kv0


# ---------------------------------------------------------------------------------------------
# cost (20)
# ---------------------------------------------------------------------------------------------
@njit(**_NB)
def l(t, x, u, p, w):
    n = int(p[0])
    oq = int(p[L.N_HEADER + L.F_Q_REF])
    opr = int(p[L.N_HEADER + L.F_P_REF])
    ofr = int(p[L.N_HEADER + L.F_F_REF])
    wq = int(p[L.N_HEADER + L.F_W_Q])
    wp = int(p[L.N_HEADER + L.F_W_P])
    wF = int(p[L.N_HEADER + L.F_W_F])
    wu = int(p[L.N_HEADER + L.F_W_U])
    wpf = int(p[L.N_HEADER + L.F_W_PFREE])
    free = 1.0 - w[16 + 23 * n]
    acc = 0.0
    for i in range(n):
        e = x[i] - p[oq + i]
        acc += p[wq + i] * e * e + p[wu + i] * u[i] * u[i]
    for k in range(6):
        e = x[2 * n + k] - p[ofr + k]
        acc += p[wF + k] * e * e
        e = x[2 * n + 6 + k] - p[opr + k]
        acc += (p[wp + k] + free * p[wpf + k]) * e * e
    return 0.5 * acc


@njit(**_NB)
def dldx(out, t, x, u, p, w):
    n = int(p[0])
    oq = int(p[L.N_HEADER + L.F_Q_REF])
    opr = int(p[L.N_HEADER + L.F_P_REF])
    ofr = int(p[L.N_HEADER + L.F_F_REF])
    wq = int(p[L.N_HEADER + L.F_W_Q])
    wp = int(p[L.N_HEADER + L.F_W_P])
    wF = int(p[L.N_HEADER + L.F_W_F])
    wpf = int(p[L.N_HEADER + L.F_W_PFREE])
    ws = 16 + 23 * n
    free = 1.0 - w[ws]
    half = 0.0
    for i in range(n):
        out[i] = p[wq + i] * (x[i] - p[oq + i])
        out[n + i] = 0.0
    for j in range(2 * n + 12, out.shape[0]):
        out[j] = 0.0
    for k in range(6):
        out[2 * n + k] = p[wF + k] * (x[2 * n + k] - p[ofr + k])
        e = x[2 * n + 6 + k] - p[opr + k]
        out[2 * n + 6 + k] = (p[wp + k] + free * p[wpf + k]) * e
        half += 0.5 * p[wpf + k] * e * e
    # d(1 - s)/dp_t = -ds/dp_t (stored by f)
    for k in range(3):
        out[2 * n + 6 + k] -= w[ws + 1 + k] * half


@njit(**_NB)
def dldu(out, t, x, u, p, w):
    n = int(p[0])
    wu = int(p[L.N_HEADER + L.F_W_U])
    for i in range(n):
        out[i] = p[wu + i] * u[i]


@njit(**_NB)
def V(t, x, p, w):
    n = int(p[0])
    oq = int(p[L.N_HEADER + L.F_Q_REF])
    opr = int(p[L.N_HEADER + L.F_P_REF])
    ofr = int(p[L.N_HEADER + L.F_F_REF])
    wq = int(p[L.N_HEADER + L.F_WT_Q])
    wp = int(p[L.N_HEADER + L.F_WT_P])
    wF = int(p[L.N_HEADER + L.F_WT_F])
    acc = 0.0
    for i in range(n):
        e = x[i] - p[oq + i]
        acc += p[wq + i] * e * e
    for k in range(6):
        e = x[2 * n + k] - p[ofr + k]
        acc += p[wF + k] * e * e
        e = x[2 * n + 6 + k] - p[opr + k]
        acc += p[wp + k] * e * e
    return 0.5 * acc


@njit(**_NB)
def dVdx(out, t, x, p, w):
    n = int(p[0])
    oq = int(p[L.N_HEADER + L.F_Q_REF])
    opr = int(p[L.N_HEADER + L.F_P_REF])
    ofr = int(p[L.N_HEADER + L.F_F_REF])
    wq = int(p[L.N_HEADER + L.F_WT_Q])
    wp = int(p[L.N_HEADER + L.F_WT_P])
    wF = int(p[L.N_HEADER + L.F_WT_F])
    for i in range(n):
        out[i] = p[wq + i] * (x[i] - p[oq + i])
        out[n + i] = 0.0
    for j in range(2 * n + 12, out.shape[0]):
        out[j] = 0.0
    for k in range(6):
        out[2 * n + k] = p[wF + k] * (x[2 * n + k] - p[ofr + k])
        out[2 * n + 6 + k] = p[wp + k] * (x[2 * n + 6 + k] - p[opr + k])


# ---------------------------------------------------------------------------------------------
# box constraints (21a), (22a), (22b): h_k = sign_k (x[idx_k] - bound_k) <= 0
# ---------------------------------------------------------------------------------------------
@njit(**_NB)
def h(out, t, x, u, p, w):
    nh = int(p[1])
    oi = int(p[L.N_HEADER + L.F_H_IDX])
    osg = int(p[L.N_HEADER + L.F_H_SIGN])
    obd = int(p[L.N_HEADER + L.F_H_BOUND])
    for k in range(nh):
        out[k] = p[osg + k] * (x[int(p[oi + k])] - p[obd + k])


@njit(**_NB)
def dhdx_vec(out, t, x, u, p, w, vec):
    nh = int(p[1])
    oi = int(p[L.N_HEADER + L.F_H_IDX])
    osg = int(p[L.N_HEADER + L.F_H_SIGN])
    for j in range(out.shape[0]):
        out[j] = 0.0
    for k in range(nh):
        out[int(p[oi + k])] += p[osg + k] * vec[k]


@njit(**_NB)
def dhdu_vec(out, t, x, u, p, w, vec):
    for j in range(out.shape[0]):
        out[j] = 0.0
