"""Synthetic OCP of the paper's size for the solver benchmark (no robot code).

x = [q (7), q_d (7), F (6), p (6)] (26 states), u = q̇_d (7), 16 inequality constraints
(joint box on q, a force box on F_z). The "Jacobian" J(q) (6, 7) of a planar-like chain,
J[r, j] = Σ_{k>=j} L_k cos(s_k + φ_r) with s_k = q_0 + ... + q_k, costs 7 sin/cos pairs, a
few suffix sums and 6x7 mat-vecs per evaluation (angle-addition identities), like a 7-joint
FK + Jacobian. f caches J and its derivative sums in the scratch row (the OCP layer's
pattern); the products reuse them.

    q̇ = k_d (q_d − q) − ε Jᵀ F,   q̇_d = u,   Ḟ = k_e J u,   ṗ = J u
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from mpic.solver import Problem

NJ, NF = 7, 6
NX, NU = 26, 7
KD, EPS, KE = 10.0, 0.01, 50.0
LINK = np.array([0.33, 0.32, 0.3, 0.28, 0.2, 0.1, 0.1])
PHI = np.arange(NF) * 0.3
Q_MAX = 2.5
F_MAX = 8.0
COS_PHI = np.cos(PHI)
SIN_PHI = np.sin(PHI)
# scratch layout: J (42), SS (42) suffix sums of the sine terms, L cos s_k (7), L sin s_k (7)
O_J, O_SS = 0, NF * NJ
O_C, O_S = 2 * NF * NJ, 2 * NF * NJ + NJ
NW = 2 * NF * NJ + 2 * NJ
NP = NJ + NF + NF  # q_ref, F_ref, p_ref


@nb.njit(cache=True)
def f(out, t, x, u, p, c, ci, w):
    # 7 sin/cos pairs of the cumulative angles (like FK), then J and the sine suffix sums
    # by angle-addition identities: 6x7 entries, a few flops each (like the Jacobian)
    s_k = 0.0
    for k in range(NJ):
        s_k += x[k]
        w[O_C + k] = LINK[k] * math.cos(s_k)
        w[O_S + k] = LINK[k] * math.sin(s_k)
    for r in range(NF):
        accc = 0.0
        accs = 0.0
        for k in range(NJ - 1, -1, -1):
            ck = w[O_C + k]
            sk = w[O_S + k]
            accc += ck * COS_PHI[r] - sk * SIN_PHI[r]
            accs += sk * COS_PHI[r] + ck * SIN_PHI[r]
            w[O_J + r * NJ + k] = accc
            w[O_SS + r * NJ + k] = accs
    for j in range(NJ):
        jtf = 0.0
        for r in range(NF):
            jtf += w[O_J + r * NJ + j] * x[14 + r]
        out[j] = KD * (x[7 + j] - x[j]) - EPS * jtf
        out[7 + j] = u[j]
    for r in range(NF):
        ju = 0.0
        for j in range(NJ):
            ju += w[O_J + r * NJ + j] * u[j]
        out[14 + r] = KE * ju
        out[20 + r] = ju


@nb.njit(cache=True)
def dfdx_vec(out, t, x, u, p, c, ci, w, vec):
    for m in range(NJ):
        acc = -KD * vec[m]
        for r in range(NF):
            a = KE * vec[14 + r] + vec[20 + r]
            inner_f = 0.0
            inner_u = 0.0
            for j in range(NJ):
                ss = w[O_SS + r * NJ + max(j, m)]
                inner_f += vec[j] * ss
                inner_u += u[j] * ss
            acc += EPS * x[14 + r] * inner_f - a * inner_u
        out[m] = acc
        out[7 + m] = KD * vec[m]
    for r in range(NF):
        jv = 0.0
        for j in range(NJ):
            jv += w[O_J + r * NJ + j] * vec[j]
        out[14 + r] = -EPS * jv
        out[20 + r] = 0.0


@nb.njit(cache=True)
def dfdu_vec(out, t, x, u, p, c, ci, w, vec):
    for j in range(NJ):
        acc = vec[7 + j]
        for r in range(NF):
            acc += (KE * vec[14 + r] + vec[20 + r]) * w[O_J + r * NJ + j]
        out[j] = acc


WQ, WF, WP, WU = 1.0, 0.5, 100.0, 0.01


@nb.njit(cache=True)
def l(t, x, u, p, c, ci, w):  # noqa: E743  (named like the Problem field)
    acc = 0.0
    for j in range(NJ):
        acc += WQ * (x[j] - p[j]) ** 2 + WU * u[j] ** 2
    for r in range(NF):
        acc += WF * (x[14 + r] - p[7 + r]) ** 2 + WP * (x[20 + r] - p[13 + r]) ** 2
    return 0.5 * acc


@nb.njit(cache=True)
def dldx(out, t, x, u, p, c, ci, w):
    for j in range(NJ):
        out[j] = WQ * (x[j] - p[j])
        out[7 + j] = 0.0
    for r in range(NF):
        out[14 + r] = WF * (x[14 + r] - p[7 + r])
        out[20 + r] = WP * (x[20 + r] - p[13 + r])


@nb.njit(cache=True)
def dldu(out, t, x, u, p, c, ci, w):
    for j in range(NJ):
        out[j] = WU * u[j]


@nb.njit(cache=True)
def V(t, x, p, c, ci, w):
    acc = 0.0
    for r in range(NF):
        acc += WP * (x[20 + r] - p[13 + r]) ** 2
    return 0.5 * acc


@nb.njit(cache=True)
def dVdx(out, t, x, p, c, ci, w):
    out[:] = 0.0
    for r in range(NF):
        out[20 + r] = WP * (x[20 + r] - p[13 + r])


@nb.njit(cache=True)
def h(out, t, x, u, p, c, ci, w):
    for j in range(NJ):
        out[j] = x[j] - Q_MAX
        out[NJ + j] = -Q_MAX - x[j]
    out[14] = x[16] - F_MAX
    out[15] = -F_MAX - x[16]


@nb.njit(cache=True)
def dhdx_vec(out, t, x, u, p, c, ci, w, vec):
    out[:] = 0.0
    for j in range(NJ):
        out[j] = vec[j] - vec[NJ + j]
    out[16] = vec[14] - vec[15]


@nb.njit(cache=True)
def dhdu_vec(out, t, x, u, p, c, ci, w, vec):
    out[:] = 0.0


def problem() -> Problem:
    return Problem(nx=NX, nu=NU, np=NP, nw=NW, nh=16, f=f, dfdx_vec=dfdx_vec,
                   dfdu_vec=dfdu_vec, l=l, dldx=dldx, dldu=dldu, V=V, dVdx=dVdx, h=h,
                   dhdx_vec=dhdx_vec, dhdu_vec=dhdu_vec, name="synthetic26")
