"""Compiled MPC step: template source, copied once per (problem, integrator) and loaded by
:mod:`mpic.solver._build` (never imported directly).

The problem's kernels and dimensions are module globals here, so numba links them into one
compiled step (no function-pointer calls) and ``cache=True`` works across processes: the copy's
file name is a hash of the problem's code, the integrator and this template, so stale caches
cannot be picked up. All arrays are views on one flat workspace (see ``_layout``).
"""

import math

import numba as nb
import numpy as np

from mpic.solver import _layout as L
from mpic.solver import input_rate as _rate
from mpic.solver._build import current_build
from mpic.solver._views import compiled_only
from mpic.solver._views import v1 as _v1
from mpic.solver._views import v2 as _v2
from mpic.solver._views import v3 as _v3

_P, _TAB = current_build()

_f = _P.f
_dfdx_vec = _P.dfdx_vec
_dfdu_vec = _P.dfdu_vec
_l = _P.l
_dldx = _P.dldx
_dldu = _P.dldu
_V = _P.V
_dVdx = _P.dVdx
_g = _P.g
_dgdx_vec = _P.dgdx_vec
_dgdu_vec = _P.dgdu_vec
_h = _P.h
_dhdx_vec = _P.dhdx_vec
_dhdu_vec = _P.dhdu_vec
_gT = _P.gT
_dgTdx_vec = _P.dgTdx_vec
_hT = _P.hT
_dhTdx_vec = _P.dhTdx_vec

# The state dimension is a run-time value (nx = xk.shape[0]): problems that differ only in it
# (the interaction OCP with and without the joint-velocity states) share one compiled step.
NU = _P.nu
NW = _P.nw
NG = _P.ng
NH = _P.nh
NGT = _P.ngT
NHT = _P.nhT
NC = max(NG, NH, NGT, NHT, 1)

RK_A = np.ascontiguousarray(_TAB[0], dtype=np.float64)
RK_B = np.ascontiguousarray(_TAB[1], dtype=np.float64)
RK_C = np.ascontiguousarray(_TAB[2], dtype=np.float64)
RK_PROW = np.ascontiguousarray(_TAB[3], dtype=np.int64)
S = RK_B.shape[0]

# Field indices (compile-time constants).
F_U = L.F["u"]
F_X = L.F["x"]
F_LAM = L.F["lam"]
F_D = L.F["d"]
F_UPREV = L.F["u_prev"]
F_DPREV = L.F["d_prev"]
F_UINIT = L.F["u_init"]
F_UTRIAL = L.F["u_trial"]
F_W = L.F["w"]
F_YST = L.F["y_st"]
F_WST = L.F["w_st"]
F_KST = L.F["k_st"]
F_KAP = L.F["kap"]
F_NUST = L.F["nu_st"]
F_XTRIAL = L.F["x_trial"]
F_WTMP = L.F["w_tmp"]
F_YTMP = L.F["y_tmp"]
F_UTMP = L.F["u_tmp"]
F_VNX = L.F["v_nx"]
F_VNU = L.F["v_nu"]
F_CVEC = L.F["c_vec"]
F_MUG = L.F["mu_g"]
F_CG = L.F["c_g"]
F_GVAL = L.F["g_val"]
F_GPREV = L.F["g_prev"]
F_MUH = L.F["mu_h"]
F_CH = L.F["c_h"]
F_HVAL = L.F["h_val"]
F_HPREV = L.F["h_prev"]
F_MUGT = L.F["mu_gT"]
F_CGT = L.F["c_gT"]
F_GTVAL = L.F["gT_val"]
F_GTPREV = L.F["gT_prev"]
F_MUHT = L.F["mu_hT"]
F_CHT = L.F["c_hT"]
F_HTVAL = L.F["hT_val"]
F_HTPREV = L.F["hT_prev"]
F_GTMP = L.F["g_tmp"]
F_HTMP = L.F["h_tmp"]
F_GTTMP = L.F["gT_tmp"]
F_HTTMP = L.F["hT_tmp"]
F_UMIN = L.F["u_min"]
F_UMAX = L.F["u_max"]
F_USCALE = L.F["u_scale"]
F_UNEXT = L.F["unext"]
F_XNEXT = L.F["xnext"]
F_LS = L.F["ls"]
F_LSJ = L.F["ls_J"]
F_OUT = L.F["out"]
F_GNJAC = L.F["gn_jac"]
F_GNHESS = L.F["gn_hess"]
F_GNCHOL = L.F["gn_chol"]
F_GNQVZ = L.F["gn_qvz"]
F_GNK = L.F["gn_k"]
F_GNFREE = L.F["gn_free"]
F_GNDU = L.F["gn_du"]
F_GNDX = L.F["gn_dx"]
F_GNP = L.F["gn_P"]
F_GNPV = L.F["gn_p"]
F_GNT = L.F["gn_T"]
F_GNU = L.F["gn_U"]
F_GNR = L.F["gn_R"]
F_GNY = L.F["gn_Y"]
F_GNG0 = L.F["gn_g0"]
F_GNG1 = L.F["gn_g1"]
F_GNX0 = L.F["gn_x0"]
F_GNX1 = L.F["gn_x1"]
F_GNXP = L.F["gn_xp"]
F_GNU0 = L.F["gn_u0"]
F_GNU1 = L.F["gn_u1"]
F_GNV = L.F["gn_v"]
F_GNLM = L.F["gn_lm"]
F_GNRC = L.F["gn_rc"]
F_WDU = L.F["w_du"]
F_ADU = L.F["a_du"]
F_ULAST = L.F["u_last"]

I_STATUS = L.I_STATUS
I_GRAD_ITER = L.I_GRAD_ITER
I_MULT_ITER = L.I_MULT_ITER
I_HAS_PREV = L.I_HAS_PREV
I_SOLVED = L.I_SOLVED
I_HAS_LAST = L.I_HAS_LAST
I_LAST_GIVEN = L.I_LAST_GIVEN
I_GN_MODEL = L.I_GN_MODEL
I_GN_REBUILDS = L.I_GN_REBUILDS
OUT_COST = L.OUT_COST
OUT_COST_AUG = L.OUT_COST_AUG
OUT_VIOL = L.OUT_VIOL
OUT_ALPHA = L.OUT_ALPHA

O_T = L.O["horizon"]
O_DT = L.O["dt"]
O_LSMAX = L.O["line_search_max"]
O_LSMIN = L.O["line_search_min"]
O_LSINIT = L.O["line_search_init"]
O_ADAPT_TOL = L.O["line_search_adapt_abs_tol"]
O_ADAPT_FAC = L.O["line_search_adapt_factor"]
O_INT_TOL = L.O["line_search_interval_tol"]
O_INT_FAC = L.O["line_search_interval_factor"]
O_EPS = L.O["constraints_abs_tol"]
O_PMIN = L.O["penalty_min"]
O_PMAX = L.O["penalty_max"]
O_PINC = L.O["penalty_increase_factor"]
O_PDEC = L.O["penalty_decrease_factor"]
O_PTHR = L.O["penalty_increase_threshold"]
O_MUMAX = L.O["multiplier_max"]
O_RHO = L.O["multiplier_damping_factor"]
O_AL_TOL = L.O["aug_lag_update_gradient_rel_tol"]
O_CONV_TOL = L.O["convergence_gradient_rel_tol"]
IO_GRAD = L.IO["max_grad_iter"]
IO_MULT = L.IO["max_mult_iter"]
IO_SHIFT = L.IO["shift_control"]
IO_LS = L.IO["line_search_type"]
IO_CONV = L.IO["convergence_check"]
IO_NHA = L.IO_NH_ACTIVE
IO_SCALED = L.IO_SCALED
IO_RATE = L.IO_RATE

ST_GRAD_CONV = 1
ST_CONS_CONV = 2
ST_LS_MIN = 4
ST_LS_MAX = 8
ST_MU_MAX = 16
ST_PEN_MAX = 32
ST_INFEASIBLE = 64
ST_NONFINITE = 128

LS_EXPLICIT1 = 0
LS_EXPLICIT2 = 1
LS_ADAPTIVE = 2

LM_MIN = 1e-3  # the smallest non-zero Levenberg-Marquardt damping of the Gauss-Newton step
IO_RELIN = L.IO["newton_relinearize"]
IO_BACKTRACK = L.IO["newton_max_backtrack"]
IO_REUSE = L.IO["newton_reuse_model"]
O_FD = L.O["newton_fd_step"]

_JIT = {"cache": True, "error_model": "numpy",
        "fastmath": {"reassoc", "contract", "arcp", "nsz"}}  # never nnan/ninf
# The passes over the grid allocate nothing and create views only of their arguments: compiled
# without numba's reference counting (each array argument or view otherwise costs an atomic
# increment and decrement per call, ~1000 per pass).
_HOT = dict(_JIT, _nrt=False)


@nb.njit(**_HOT)
def _ineq_bar(hv, mu, c):
    """h̄ = max(h, -μ/c); no division for μ = 0 (c > 0: -0/c is -0), the usual case."""
    if mu == 0.0:
        return max(hv, -mu)
    return max(hv, -mu / c)


@nb.njit(**_HOT)
def _forward(x, u, P, C, CI, wg, wst, yst, k_st, u_tmp, xk, t0, h, gv, hv, gTv, hTv,
             mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT, trial, nha, rate):
    """Integrate x over the grid with input u; return (cost, augmented cost).

    ``trial``: all scratch/stage/constraint rows have a leading dimension 1 and are reused.
    ``nha``: the path inequalities in use, the first ``nha`` of NH (the rest are ignored).
    ``rate``: the input-rate cost's ``(on, W, a, u_last, dt, has_last)`` (:func:`_rate_args`).
    """
    N = x.shape[0]
    nx = x.shape[1]
    for j in range(nx):
        x[0, j] = xk[j]
    J = 0.0
    Ja = 0.0
    for i in range(N):
        t = t0 + i * h
        ii = 0 if trial else i
        _f(k_st[0], t, x[i], u[i], P[i], C, CI, wg[ii])
        wt = 0.5 * h if (i == 0 or i == N - 1) else h
        J += wt * _l(t, x[i], u[i], P[i], C, CI, wg[ii])
        if NG > 0:
            _g(gv[ii], t, x[i], u[i], P[i], C, CI, wg[ii])
            for c in range(NG):
                s = gv[ii, c]
                Ja += wt * s * (mu_g[i, c] + 0.5 * c_g[i, c] * s)
        if NH > 0:
            _h(hv[ii], t, x[i], u[i], P[i], C, CI, wg[ii])
            for c in range(nha):
                s = _ineq_bar(hv[ii, c], mu_h[i, c], c_h[i, c])
                Ja += wt * s * (mu_h[i, c] + 0.5 * c_h[i, c] * s)
        if i == N - 1:
            break
        for s in range(1, S):
            for j in range(nx):
                acc = x[i, j]
                for r in range(s):
                    acc += h * RK_A[s, r] * k_st[r, j]
                yst[ii, s, j] = acc
            cs = RK_C[s]
            for j in range(NU):
                u_tmp[j] = (1.0 - cs) * u[i, j] + cs * u[i + 1, j]
            _f(k_st[s], t + cs * h, yst[ii, s], u_tmp, P[i + RK_PROW[s]], C, CI, wst[ii, s])
        for j in range(nx):
            acc = x[i, j]
            for s in range(S):
                acc += h * RK_B[s] * k_st[s, j]
            x[i + 1, j] = acc
    tN = t0 + (N - 1) * h
    iN = 0 if trial else N - 1
    J += _V(tN, x[N - 1], P[N - 1], C, CI, wg[iN])
    if rate[0]:
        J += _rate.cost(u, rate[1], rate[2], rate[3], h, rate[4], rate[5])
    if NGT > 0:
        _gT(gTv, tN, x[N - 1], P[N - 1], C, CI, wg[iN])
        for c in range(NGT):
            s = gTv[c]
            Ja += s * (mu_gT[c] + 0.5 * c_gT[c] * s)
    if NHT > 0:
        _hT(hTv, tN, x[N - 1], P[N - 1], C, CI, wg[iN])
        for c in range(NHT):
            s = _ineq_bar(hTv[c], mu_hT[c], c_hT[c])
            Ja += s * (mu_hT[c] + 0.5 * c_hT[c] * s)
    return J, J + Ja


@nb.njit(inline="always", **_HOT)
def _local(i, gi, t, xi, ui, p, C, CI, wi, wt, lam_i, d_i, do_x, v_nx, v_nu, c_vec,
           gv, hv, mu_g, c_g, mu_h, c_h, nha):
    """Add the running-cost and path-constraint terms of grid point i (weight wt); the
    constraint values are row ``gi`` of gv, hv (i, or 0 for a one-row scratch)."""
    nx = lam_i.shape[0]
    _dldu(v_nu, t, xi, ui, p, C, CI, wi)
    for j in range(NU):
        d_i[j] += wt * v_nu[j]
    if do_x:
        _dldx(v_nx, t, xi, ui, p, C, CI, wi)
        for j in range(nx):
            lam_i[j] += wt * v_nx[j]
    if NG > 0:
        for c in range(NG):
            c_vec[c] = mu_g[i, c] + c_g[i, c] * gv[gi, c]
        cv = c_vec[:NG]
        _dgdu_vec(v_nu, t, xi, ui, p, C, CI, wi, cv)
        for j in range(NU):
            d_i[j] += wt * v_nu[j]
        if do_x:
            _dgdx_vec(v_nx, t, xi, ui, p, C, CI, wi, cv)
            for j in range(nx):
                lam_i[j] += wt * v_nx[j]
    active = False
    if NH > 0:
        for c in range(nha):
            c_vec[c] = mu_h[i, c] + c_h[i, c] * _ineq_bar(hv[gi, c], mu_h[i, c], c_h[i, c])
            if c_vec[c] != 0.0:
                active = True
    if active:  # (∂h/∂·)ᵀ·0 = 0: inactive inequalities need no products
        cv = c_vec[:nha]
        _dhdu_vec(v_nu, t, xi, ui, p, C, CI, wi, cv)
        for j in range(NU):
            d_i[j] += wt * v_nu[j]
        if do_x:
            _dhdx_vec(v_nx, t, xi, ui, p, C, CI, wi, cv)
            for j in range(nx):
                lam_i[j] += wt * v_nx[j]


@nb.njit(inline="always", **_HOT)
def _stage_adjoint(i, s, h, t, xs, us, p, C, CI, ws, lam, d, kap, nu_st, v_nu):
    """Adjoint of stage s of interval i: κ_s, ν_s = (∂f/∂y)ᵀκ_s, and the input terms."""
    nx = lam.shape[1]
    for j in range(nx):
        acc = h * RK_B[s] * lam[i + 1, j]
        for r in range(s + 1, S):
            acc += h * RK_A[r, s] * nu_st[r, j]
        kap[s, j] = acc
    _dfdx_vec(nu_st[s], t, xs, us, p, C, CI, ws, kap[s])
    for j in range(nx):
        lam[i, j] += nu_st[s, j]
    _dfdu_vec(v_nu, t, xs, us, p, C, CI, ws, kap[s])
    cs = RK_C[s]
    for j in range(NU):
        d[i, j] += (1.0 - cs) * v_nu[j]
        d[i + 1, j] += cs * v_nu[j]


@nb.njit(**_HOT)
def _backward(x, u, P, C, CI, w, yst, wst, lam, d, kap, nu_st, u_tmp, v_nx, v_nu, c_vec, t0, h,
              gv, hv, gTv, hTv, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT, nha, rate):
    """Exact discrete adjoint of the forward pass; d becomes ∂J_aug/∂u_i / (w_i Δτ), the
    input-rate cost's share included (``rate`` as in :func:`_forward`)."""
    N = x.shape[0]
    nx = x.shape[1]
    iN = N - 1
    tN = t0 + iN * h
    _dVdx(lam[iN], tN, x[iN], P[iN], C, CI, w[iN])
    if NGT > 0:
        for c in range(NGT):
            c_vec[c] = mu_gT[c] + c_gT[c] * gTv[c]
        _dgTdx_vec(v_nx, tN, x[iN], P[iN], C, CI, w[iN], c_vec[:NGT])
        for j in range(nx):
            lam[iN, j] += v_nx[j]
    if NHT > 0:
        for c in range(NHT):
            c_vec[c] = mu_hT[c] + c_hT[c] * _ineq_bar(hTv[c], mu_hT[c], c_hT[c])
        _dhTdx_vec(v_nx, tN, x[iN], P[iN], C, CI, w[iN], c_vec[:NHT])
        for j in range(nx):
            lam[iN, j] += v_nx[j]
    for j in range(NU):
        d[iN, j] = 0.0
    _local(iN, iN, tN, x[iN], u[iN], P[iN], C, CI, w[iN], 0.5 * h, lam[iN], d[iN], True,
           v_nx, v_nu,
           c_vec, gv, hv, mu_g, c_g, mu_h, c_h, nha)
    for i in range(N - 2, -1, -1):
        t = t0 + i * h
        wt = 0.5 * h if i == 0 else h
        for j in range(nx):
            lam[i, j] = lam[i + 1, j]
        for j in range(NU):
            d[i, j] = 0.0
        _local(i, i, t, x[i], u[i], P[i], C, CI, w[i], wt, lam[i], d[i], i > 0, v_nx, v_nu,
               c_vec,
               gv, hv, mu_g, c_g, mu_h, c_h, nha)
        for s in range(S - 1, 0, -1):
            cs = RK_C[s]
            for j in range(NU):
                u_tmp[j] = (1.0 - cs) * u[i, j] + cs * u[i + 1, j]
            _stage_adjoint(i, s, h, t + cs * h, yst[i, s], u_tmp, P[i + RK_PROW[s]], C, CI,
                           wst[i, s], lam, d, kap, nu_st, v_nu)
        _stage_adjoint(i, 0, h, t, x[i], u[i], P[i], C, CI, w[i], lam, d, kap, nu_st, v_nu)
    for i in range(N):
        inv = 2.0 / h if (i == 0 or i == N - 1) else 1.0 / h
        for j in range(NU):
            d[i, j] *= inv
    if rate[0]:
        _rate.add_gradient(d, u, rate[1], rate[2], rate[3], h, rate[4], rate[5])


@nb.njit(inline="always", **_HOT)
def _clip(v, lo, hi):
    """v clipped to [lo, hi] (lo wins if v < lo, as GRAMPC's projection)."""
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@nb.njit(**_HOT)
def _project(out, u, alpha, d, umin, umax):
    N = u.shape[0]
    for i in range(N):
        for j in range(NU):
            v = u[i, j] - alpha * d[i, j]
            out[i, j] = _clip(v, umin[j], umax[j])


@nb.njit(**_HOT)
def _project_scaled(out, u, alpha, d, umin, umax, us):
    """As :func:`_project` in the scaled inputs ũ = u / s: u <- clip(u - α s² d)."""
    N = u.shape[0]
    for i in range(N):
        for j in range(NU):
            v = u[i, j] - alpha * (us[j] * us[j] * d[i, j])
            out[i, j] = _clip(v, umin[j], umax[j])


@nb.njit(**dict(_HOT, fastmath={"contract", "arcp", "nsz"}))
def _descent(u, alpha, s, d, lo, hi):
    """clip(u - (α s²) d) in one order of operations: s² first, then α s², then one fused
    multiply-subtract with d. Compiled without ``reassoc`` (fast-math flags are per instruction,
    so they stay so where LLVM inlines this), which would otherwise regroup the product by
    context -- (α d) s² rounds α d first. So s = 1 gives fma(-α, d, u) exactly, the unscaled
    step, and the whole is what :func:`_project` / :func:`_project_scaled` compute."""
    return _clip(u - (alpha * (s * s)) * d, lo, hi)


@nb.njit(**_HOT)
def _gradient_update(u, u_prev, d, d_prev, alpha, umin, umax, scaled, us):
    """The projected step in one sweep: u_prev <- u, d_prev <- d, u <- clip(u - α d) (with
    ``scaled``: clip(u - α s² d)), bit for bit as :func:`_project` / :func:`_project_scaled`
    (one arithmetic path, :func:`_descent`, with s = 1 unscaled); returns
    η = max_i ‖u_i − u_prev,i‖ / max_i ‖u_i‖ (the denominator at least 1e-12)."""
    N = u.shape[0]
    du = 0.0
    un = 0.0
    for i in range(N):
        a = 0.0
        b = 0.0
        for j in range(NU):
            up = u[i, j]
            dij = d[i, j]
            u_prev[i, j] = up
            d_prev[i, j] = dij
            v = _descent(up, alpha, us[j] if scaled else 1.0, dij, umin[j], umax[j])
            u[i, j] = v
            a += (v - up) ** 2
            b += v ** 2
        du = max(du, a)
        un = max(un, b)
    return math.sqrt(du) / max(math.sqrt(un), 1e-12)


@nb.njit(**_HOT)
def _alpha_fallback(d, umin, umax, opt, scaled, us):
    """GRAMPC's fallback step; with ``scaled`` in the scaled inputs (box (u_max - u_min) / s,
    gradient s d)."""
    bounded = True
    for j in range(NU):
        if not (math.isfinite(umin[j]) and math.isfinite(umax[j])):
            bounded = False
    if not bounded:
        return opt[O_LSINIT]
    a = opt[O_LSMAX] / 10.0
    N = d.shape[0]
    for j in range(NU):
        dm = 0.0
        for i in range(N):
            dm = max(dm, abs(d[i, j]))
        if dm > 0.0:
            if scaled:
                a = min(a, (umax[j] - umin[j]) / (100.0 * dm * us[j] * us[j]))
            else:
                a = min(a, (umax[j] - umin[j]) / (100.0 * dm))
    return a


@nb.njit(**_HOT)
def _alpha_explicit(u, u_prev, d, d_prev, umin, umax, has_prev, ls_type, opt, scaled, us):
    """Barzilai-Borwein step; with ``scaled`` in the scaled inputs ũ = u / s, whose gradient
    is s d (so the pair is Δũ = Δu / s, Δd̃ = s Δd)."""
    ok = False
    a = 0.0
    if has_prev:
        duu = 0.0
        dud = 0.0
        ddd = 0.0
        N = u.shape[0]
        if scaled:
            for i in range(N):
                for j in range(NU):
                    du = (u[i, j] - u_prev[i, j]) / us[j]
                    dd = (d[i, j] - d_prev[i, j]) * us[j]
                    duu += du * du
                    dud += du * dd
                    ddd += dd * dd
        else:
            for i in range(N):
                for j in range(NU):
                    du = u[i, j] - u_prev[i, j]
                    dd = d[i, j] - d_prev[i, j]
                    duu += du * du
                    dud += du * dd
                    ddd += dd * dd
        if ls_type == LS_EXPLICIT2:
            num, den = dud, ddd
        else:
            num, den = duu, dud
        if num > 0.0 and den > 0.0:
            ok = True
            a = num / den
    if not ok:
        a = _alpha_fallback(d, umin, umax, opt, scaled, us)
    return a


@nb.njit(**_HOT)
def _alpha_adaptive(u, d, u_trial, x_trial, P, C, CI, w_tmp, y_tmp, k_st, u_tmp, xk, t0, h,
                    g_tmp, h_tmp, gT_tmp, hT_tmp, mu_g, c_g, mu_h, c_h, mu_gT, c_gT,
                    mu_hT, c_hT, umin, umax, ls, ls_J, opt, nha, scaled, us, rate):
    """GRAMPC's adaptive line search: quadratic fit through three trial steps (with ``scaled``
    along the scaled inputs' gradient, u - α s² d)."""
    mid = ls[1]
    beta = opt[O_INT_FAC]
    ls[0] = mid * (1.0 - beta)
    ls[2] = mid * (1.0 + beta)
    wg = w_tmp.reshape((1, NW))
    wst = w_tmp.reshape((1, 1, NW))
    for k in range(3):
        if scaled:
            _project_scaled(u_trial, u, ls[k], d, umin, umax, us)
        else:
            _project(u_trial, u, ls[k], d, umin, umax)
        _, Ja = _forward(x_trial, u_trial, P, C, CI, wg, wst, y_tmp, k_st, u_tmp, xk, t0, h,
                         g_tmp, h_tmp, gT_tmp, hT_tmp, mu_g, c_g, mu_h, c_h,
                         mu_gT, c_gT, mu_hT, c_hT, True, nha, rate)
        ls_J[k] = Ja
    a0, a1, a2 = ls[0], ls[1], ls[2]
    J0, J1, J2 = ls_J[0], ls_J[1], ls_J[2]
    den = (a0 - a1) * (a0 - a2) * (a1 - a2)
    qa = (a2 * (J1 - J0) + a1 * (J0 - J2) + a0 * (J2 - J1)) / den
    qb = (a2 * a2 * (J0 - J1) + a1 * a1 * (J2 - J0) + a0 * a0 * (J1 - J2)) / den
    if qa > 0.0 and math.isfinite(qb):
        alpha = min(max(-qb / (2.0 * qa), a0), a2)
    else:
        alpha = a0
        if J1 < J0 and J1 <= J2:
            alpha = a1
        elif J2 < J0 and J2 < J1:
            alpha = a2
    if abs(J0 - J2) > opt[O_ADAPT_TOL]:
        width = a2 - a0
        if alpha >= a2 - opt[O_INT_TOL] * width:
            mid *= opt[O_ADAPT_FAC]
        elif alpha <= a0 + opt[O_INT_TOL] * width:
            mid /= opt[O_ADAPT_FAC]
    ls[1] = min(max(mid, opt[O_LSMIN]), opt[O_LSMAX])
    return alpha


# ---------------------------------------------------------------------------------------------
# Gauss-Newton step (StepMethod.GAUSS_NEWTON): linearisation by forward differences, Riccati
# factorisation over the horizon, and the step for a given gradient.
#
# Decision variables u_0..u_{N-1}; interval i maps x_{i+1} = Φ_i(x_i, u_i, u_{i+1}) (the
# piecewise-linear input), so the recursion runs on z_i = (δx_i, δu_i) with the control
# v_i = δu_{i+1}: z_{i+1} = [M_i; 0] z_i + [B_i; I] v_i, M_i = [Φ_x | Φ_{u_i}], B_i = Φ_{u_{i+1}}.
# The stage cost's quadratic model is ½ zᵀ H_i z (H_i: the Hessian of w_i·(l + augmented
# terms), plus V's at T) and the linear term the exact gradient r_i = ∂J_aug/∂u_i on the
# δu_i; δx_0 = 0.

@nb.njit(**_HOT)
def _rk_step(out, xi, ui, ui1, t, h, i, P, C, CI, wrow, yt, k_st, u_tmp, s0=0):
    """x_{i+1} = Φ_i(x_i, u_i, u_{i+1}): one step of the integrator as in :func:`_forward`
    (one scratch row ``wrow`` for all stages, stage states in ``yt`` (S, nx)). ``s0 = 1``:
    the first stage's rate ``k_st[0]`` is kept from the last call at the same (x_i, u_i)
    (it does not depend on u_{i+1}: an explicit scheme's first node is c_0 = 0)."""
    nx = xi.shape[0]
    if s0 == 0:
        _f(k_st[0], t, xi, ui, P[i], C, CI, wrow)
    for s in range(1, S):
        for j in range(nx):
            acc = xi[j]
            for r in range(s):
                acc += h * RK_A[s, r] * k_st[r, j]
            yt[s, j] = acc
        cs = RK_C[s]
        for j in range(NU):
            u_tmp[j] = (1.0 - cs) * ui[j] + cs * ui1[j]
        _f(k_st[s], t + cs * h, yt[s], u_tmp, P[i + RK_PROW[s]], C, CI, wrow)
    for j in range(nx):
        acc = xi[j]
        for s in range(S):
            acc += h * RK_B[s] * k_st[s, j]
        out[j] = acc


@nb.njit(**_HOT)
def _fd_bump(v, eps):
    """The forward-difference step at value v, exactly representable (v + e - v == e)."""
    e = eps * (1.0 + abs(v))
    return (v + e) - v


@nb.njit(**_HOT)
def _step_jacobian(jac, xi, ui, ui1, t, h, i, P, C, CI, wrow, yt, k_st, u_tmp, x0, x1, xp, u0,
                   u1, eps):
    """jac (nx, nx + 2 nu) = [∂Φ_i/∂x_i | ∂Φ_i/∂u_i | ∂Φ_i/∂u_{i+1}] by forward differences.
    The u_{i+1} columns come first, right after the unperturbed step: they reuse its first
    stage (which u_{i+1} does not enter), S - 1 of the S f calls per column."""
    nx = xi.shape[0]
    nj = nx + 2 * NU
    _rk_step(x0, xi, ui, ui1, t, h, i, P, C, CI, wrow, yt, k_st, u_tmp)
    for j in range(nx):
        xp[j] = xi[j]
    for j in range(NU):
        u0[j] = ui[j]
        u1[j] = ui1[j]
    for cc in range(nj):
        c = (cc + nx + NU) % nj  # u_{i+1}'s columns, then x's and u_i's
        if c < nx:
            v = xp[c]
            e = _fd_bump(v, eps)
            xp[c] = v + e
        elif c < nx + NU:
            v = u0[c - nx]
            e = _fd_bump(v, eps)
            u0[c - nx] = v + e
        else:
            v = u1[c - nx - NU]
            e = _fd_bump(v, eps)
            u1[c - nx - NU] = v + e
        _rk_step(x1, xp, u0, u1, t, h, i, P, C, CI, wrow, yt, k_st, u_tmp,
                 1 if c >= nx + NU else 0)
        for r in range(nx):
            jac[r, c] = (x1[r] - x0[r]) / e
        if c < nx:
            xp[c] = v
        elif c < nx + NU:
            u0[c - nx] = v
        else:
            u1[c - nx - NU] = v


@nb.njit(**_HOT)
def _stage_grad(out, i, t, xi, ui, p, C, CI, wrow, wt, terminal, k_tmp, g_tmp, h_tmp, gT_tmp,
                hT_tmp, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT, v_nx, v_nu, c_vec, nha):
    """out (nx + nu) = ∂/∂(x_i, u_i) of w_i·(l + augmented path terms) (+ V and the terminal
    terms if ``terminal``), with the multipliers of grid point i, at (xi, ui); f refreshes the
    scratch row ``wrow`` first (the cost may read it)."""
    nx = xi.shape[0]
    _f(k_tmp, t, xi, ui, p, C, CI, wrow)
    if NG > 0:
        _g(g_tmp[0], t, xi, ui, p, C, CI, wrow)
    if NH > 0:
        _h(h_tmp[0], t, xi, ui, p, C, CI, wrow)
    for j in range(nx + NU):
        out[j] = 0.0
    _local(i, 0, t, xi, ui, p, C, CI, wrow, wt, out[:nx], out[nx:], True, v_nx, v_nu, c_vec,
           g_tmp, h_tmp, mu_g, c_g, mu_h, c_h, nha)
    if terminal:
        _dVdx(v_nx, t, xi, p, C, CI, wrow)
        for j in range(nx):
            out[j] += v_nx[j]
        if NGT > 0:
            _gT(gT_tmp, t, xi, p, C, CI, wrow)
            for c in range(NGT):
                c_vec[c] = mu_gT[c] + c_gT[c] * gT_tmp[c]
            _dgTdx_vec(v_nx, t, xi, p, C, CI, wrow, c_vec[:NGT])
            for j in range(nx):
                out[j] += v_nx[j]
        if NHT > 0:
            _hT(hT_tmp, t, xi, p, C, CI, wrow)
            for c in range(NHT):
                c_vec[c] = mu_hT[c] + c_hT[c] * _ineq_bar(hT_tmp[c], mu_hT[c], c_hT[c])
            _dhTdx_vec(v_nx, t, xi, p, C, CI, wrow, c_vec[:NHT])
            for j in range(nx):
                out[j] += v_nx[j]


@nb.njit(**_HOT)
def _gn_linearize(x, u, d, P, C, CI, t0, h, jac, H, free, umin, umax, wrow, yt, k_st, u_tmp,
                  x0, x1, xp, u0, u1, g0, g1, g_tmp, h_tmp, gT_tmp, hT_tmp, mu_g, c_g, mu_h,
                  c_h, mu_gT, c_gT, mu_hT, c_hT, v_nx, v_nu, c_vec, nha, eps, rate, rc):
    """Step Jacobians, stage Hessians (symmetrised; with the input-rate cost's diagonal, its
    coupling of neighbouring inputs enters in :func:`_gn_factor`) and the held inputs (at a
    bound with the gradient d pointing outwards) at the iterate (x, u); ``rc`` (N, nu) the
    rate cost's curvature W_j/Δτ of interval i where its excess is non-zero (else 0)."""
    N = x.shape[0]
    nx = x.shape[1]
    nz = nx + NU
    for i in range(N):
        t = t0 + i * h
        for j in range(NU):
            held = (u[i, j] <= umin[j] and d[i, j] > 0.0) or (u[i, j] >= umax[j]
                                                               and d[i, j] < 0.0)
            free[i, j] = 0.0 if held else 1.0
        if i < N - 1:
            _step_jacobian(jac[i], x[i], u[i], u[i + 1], t, h, i, P, C, CI, wrow, yt, k_st,
                           u_tmp, x0, x1, xp, u0, u1, eps)
        wt = 0.5 * h if (i == 0 or i == N - 1) else h
        term = i == N - 1
        _stage_grad(g0, i, t, x[i], u[i], P[i], C, CI, wrow, wt, term, k_st[0], g_tmp, h_tmp,
                    gT_tmp, hT_tmp, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT, v_nx, v_nu,
                    c_vec, nha)
        for j in range(nx):
            xp[j] = x[i, j]
        for j in range(NU):
            u0[j] = u[i, j]
        Hi = H[i]
        for c in range(nz):
            if c < nx:
                v = xp[c]
                e = _fd_bump(v, eps)
                xp[c] = v + e
            else:
                v = u0[c - nx]
                e = _fd_bump(v, eps)
                u0[c - nx] = v + e
            _stage_grad(g1, i, t, xp, u0, P[i], C, CI, wrow, wt, term, k_st[0], g_tmp, h_tmp,
                        gT_tmp, hT_tmp, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT, v_nx,
                        v_nu, c_vec, nha)
            for r in range(nz):
                Hi[r, c] = (g1[r] - g0[r]) / e
            if c < nx:
                xp[c] = v
            else:
                u0[c - nx] = v
        for a in range(nz):
            for b in range(a + 1, nz):
                m = 0.5 * (Hi[a, b] + Hi[b, a])
                Hi[a, b] = m
                Hi[b, a] = m
        if rate[0]:  # ∂²R/∂u_i² (mpic.solver.input_rate), from the intervals' curvatures
            for j in range(NU):
                if i < N - 1:
                    e = _rate._excess((u[i + 1, j] - u[i, j]) / h, rate[2][j])
                    rc[i, j] = rate[1][j] / h if (e != 0.0 or rate[2][j] == 0.0) else 0.0
                else:
                    rc[i, j] = 0.0
                extra = rc[i, j] + (rc[i - 1, j] if i > 0 else 0.0)
                if i == 0 and rate[5]:
                    e = _rate._excess((u[0, j] - rate[3][j]) / rate[4], rate[2][j])
                    if e != 0.0 or rate[2][j] == 0.0:
                        extra += rate[1][j] / rate[4]
                Hi[nx + j, nx + j] += extra


@nb.njit(**_HOT)
def _chol(C, dg):
    """Cholesky factor of the symmetric (nu, nu) C into its lower triangle (the upper one
    keeps C), with the smallest shift σ (0, else doubled from 1e-10·max|diag|) that makes
    C + σI positive definite; returns σ."""
    dmax = 0.0
    for a in range(NU):
        dg[a] = C[a, a]
        dmax = max(dmax, abs(dg[a]))
    if not dmax > 0.0:
        dmax = 1.0
    shift = 0.0
    for _attempt in range(200):
        ok = True
        for j in range(NU):
            sj = dg[j] + shift
            for k in range(j):
                sj -= C[j, k] * C[j, k]
            if not sj > 1e-14 * dmax:
                ok = False
                break
            C[j, j] = math.sqrt(sj)
            for r in range(j + 1, NU):
                acc = C[j, r]
                for k in range(j):
                    acc -= C[r, k] * C[j, k]
                C[r, j] = acc / C[j, j]
        if ok:
            return shift
        shift = 1e-10 * dmax if shift == 0.0 else 2.0 * shift
    return shift


@nb.njit(**_HOT)
def _chol_solve(C, b, out):
    """out = (L Lᵀ)⁻¹ b with L the lower triangle of C (out must not alias b)."""
    for j in range(NU):
        acc = b[j]
        for k in range(j):
            acc -= C[j, k] * out[k]
        out[j] = acc / C[j, j]
    for j in range(NU - 1, -1, -1):
        acc = out[j]
        for k in range(j + 1, NU):
            acc -= C[k, j] * out[k]
        out[j] = acc / C[j, j]


@nb.njit(**_HOT)
def _hold(C, free_row):
    """Fix the held inputs of a (nu, nu) block: their rows and columns become the identity's."""
    for a in range(NU):
        if free_row[a] == 0.0:
            for b in range(NU):
                C[a, b] = 0.0
                C[b, a] = 0.0
            C[a, a] = 1.0


@nb.njit(**_HOT)
def _gn_factor(jac, H, chol, qvz, free, Pb, T, U, R, Y, dg, lm, rate, rc):
    """Riccati factorisation of the quadratic model: per interval the Cholesky factor of Q_vv
    (chol[i]) and Q_vz (qvz[i]); chol[N-1] holds the factor of the first input's block of
    the value function at grid point 0. ``lm``: Levenberg-Marquardt damping, the stage
    Hessians' input diagonals scaled by 1 + lm; ``rate``: the input-rate cost, whose
    ∂²R/∂u_i∂u_{i+1} = -rc[i] (:func:`_gn_linearize`) couples z_i and v_i. Returns the
    largest regularising shift used.

    Every product runs its innermost loop along contiguous rows (row of the result += scalar
    times row of a factor), which the compiler vectorises, and skips the rows whose scalar is
    a zero of the step Jacobian (two thirds of it in the interaction OCP: the inputs' rows,
    the force directions without contact); the (nz, nz) blocks are symmetric and only their
    upper triangles are computed, then mirrored. ``U`` (nx + 2 nu, nx) scratch."""
    N = H.shape[0]
    nx = jac.shape[1]
    nz = nx + NU
    nj = nz + NU
    big = 0.0
    Pc = Pb[(N - 1) % 2]
    for a in range(nz):
        for b in range(nz):
            Pc[a, b] = H[N - 1, a, b]
    for a in range(nx, nz):
        Pc[a, a] += lm * H[N - 1, a, a]
    for i in range(N - 2, -1, -1):
        Pn = Pb[(i + 1) % 2]
        Pc = Pb[i % 2]
        J = jac[i]
        for b in range(nj):  # U = [M | B]ᵀ Pxx (nj, nx), the Jacobian's zeros skipped
            Ub = U[b]
            for a in range(nx):
                Ub[a] = 0.0
        for k in range(nx):
            Jk = J[k]
            Pk = Pn[k]
            for b in range(nj):
                jkb = Jk[b]
                if jkb != 0.0:
                    Ub = U[b]
                    for a in range(nx):
                        Ub[a] += jkb * Pk[a]
        for a in range(nx):  # T = Pxx M = U[:nz]ᵀ (Pxx symmetric)
            Ta = T[a]
            for b in range(nz):
                Ta[b] = U[b, a]
        for a in range(NU):  # R = Bᵀ Pxx + Pux
            Ra = R[a]
            Pa = Pn[nx + a]
            Ua = U[nz + a]
            for b in range(nx):
                Ra[b] = Pa[b] + Ua[b]
        for a in range(nz):  # Q_zz = H + Mᵀ Pxx M (upper triangle)
            Pca = Pc[a]
            Ha = H[i, a]
            for b in range(a, nz):
                Pca[b] = Ha[b]
            if a >= nx:
                Pca[a] += lm * Ha[a]
            for k in range(nx):
                jka = J[k, a]
                if jka != 0.0:
                    Tk = T[k]
                    for b in range(a, nz):
                        Pca[b] += jka * Tk[b]
        Q = qvz[i]
        for a in range(NU):  # Q_vz = R M = Bᵀ T + Pux M
            Qa = Q[a]
            for b in range(nz):
                Qa[b] = 0.0
        for k in range(nx):
            Jk = J[k]
            Tk = T[k]
            Pk = Pn[k]
            for a in range(NU):
                Qa = Q[a]
                bka = Jk[nz + a]
                if bka != 0.0:
                    for b in range(nz):
                        Qa[b] += bka * Tk[b]
                pka = Pk[nx + a]
                if pka != 0.0:
                    for b in range(nz):
                        Qa[b] += pka * Jk[b]
        if rate[0]:
            for a in range(NU):
                Q[a, nx + a] -= rc[i, a]
        C = chol[i]
        for a in range(NU):  # Q_vv = R B + Bᵀ Pxu + Puu
            Ca = C[a]
            for b in range(NU):
                Ca[b] = Pn[nx + a, nx + b]
            for k in range(nx):
                rak = R[a, k]
                jka = J[k, nz + a]
                Jk = J[k]
                Pk = Pn[k]
                for b in range(NU):
                    Ca[b] += rak * Jk[nz + b] + jka * Pk[nx + b]
        for a in range(NU):  # exactly symmetric (the upper triangle's values)
            for b in range(a):
                C[a, b] = C[b, a]
        for a in range(NU):
            if free[i + 1, a] == 0.0:
                for b in range(nz):
                    Q[a, b] = 0.0
        _hold(C, free[i + 1])
        big = max(big, _chol(C, dg))
        for j in range(NU):  # Y = Q_vv⁻¹ Q_vz: L W = Q_vz, then Lᵀ Y = W (by rows)
            Yj = Y[j]
            Qj = Q[j]
            for b in range(nz):
                Yj[b] = Qj[b]
            for k in range(j):
                ljk = C[j, k]
                Yk = Y[k]
                for b in range(nz):
                    Yj[b] -= ljk * Yk[b]
            inv = 1.0 / C[j, j]
            for b in range(nz):
                Yj[b] *= inv
        for j in range(NU - 1, -1, -1):
            Yj = Y[j]
            for k in range(j + 1, NU):
                lkj = C[k, j]
                Yk = Y[k]
                for b in range(nz):
                    Yj[b] -= lkj * Yk[b]
            inv = 1.0 / C[j, j]
            for b in range(nz):
                Yj[b] *= inv
        for a in range(nz):  # P = Q_zz - Q_vzᵀ Q_vv⁻¹ Q_vz (upper triangle, then mirrored)
            Pca = Pc[a]
            for k in range(NU):
                qka = Q[k, a]
                Yk = Y[k]
                for b in range(a, nz):
                    Pca[b] -= qka * Yk[b]
        for a in range(nz):
            for b in range(a):
                Pc[a, b] = Pc[b, a]
    C = chol[N - 1]
    for a in range(NU):
        for b in range(NU):
            C[a, b] = Pb[0, nx + a, nx + b]
    _hold(C, free[0])
    big = max(big, _chol(C, dg))
    return big


@nb.njit(**_HOT)
def _gn_solve(jac, chol, qvz, gk, free, r, du, dx, pb, qv, sol):
    """The model's minimiser δu (N, nu) for the gradient r (N, nu) = ∂J_aug/∂u_i, with the
    factors of :func:`_gn_factor` (held inputs: δu = 0); δx (N, nx) its linear state response.
    Returns the directional derivative rᵀδu."""
    N = r.shape[0]
    nx = jac.shape[1]
    nz = nx + NU
    pc = pb[(N - 1) % 2]
    for a in range(nx):
        pc[a] = 0.0
    for a in range(NU):
        pc[nx + a] = r[N - 1, a]
    for i in range(N - 2, -1, -1):
        pn = pb[(i + 1) % 2]
        pc = pb[i % 2]
        J = jac[i]
        for a in range(NU):  # q_v = Bᵀ p_x + p_u
            acc = pn[nx + a]
            for k in range(nx):
                acc += J[k, nz + a] * pn[k]
            qv[a] = acc if free[i + 1, a] != 0.0 else 0.0
        _chol_solve(chol[i], qv, sol)
        for a in range(NU):
            gk[i, a] = -sol[a]
        for b in range(nz):  # p = g + Mᵀ p_x + Q_vzᵀ k, g = (0, r_i)
            acc = r[i, b - nx] if b >= nx else 0.0
            for k in range(nx):
                acc += J[k, b] * pn[k]
            for k in range(NU):
                acc += qvz[i, k, b] * gk[i, k]
            pc[b] = acc
    pc = pb[0]
    for a in range(NU):
        qv[a] = pc[nx + a] if free[0, a] != 0.0 else 0.0
    _chol_solve(chol[N - 1], qv, sol)
    for a in range(NU):
        du[0, a] = -sol[a]
    for j in range(nx):
        dx[0, j] = 0.0
    for i in range(N - 1):
        J = jac[i]
        for a in range(NU):  # v = K z + k, K z = -Q_vv⁻¹ Q_vz z
            acc = 0.0
            for b in range(nx):
                acc += qvz[i, a, b] * dx[i, b]
            for b in range(NU):
                acc += qvz[i, a, nx + b] * du[i, b]
            qv[a] = acc
        _chol_solve(chol[i], qv, sol)
        for a in range(NU):
            du[i + 1, a] = gk[i, a] - sol[a]
        for k in range(nx):
            acc = 0.0
            for b in range(nx):
                acc += J[k, b] * dx[i, b]
            for b in range(NU):
                acc += J[k, nx + b] * du[i, b] + J[k, nz + b] * du[i + 1, b]
            dx[i + 1, k] = acc
    slope = 0.0
    for i in range(N):
        for a in range(NU):
            slope += r[i, a] * du[i, a]
    return slope


@nb.njit(inline="always", **_HOT)
def _shift_row(A, i, k, fr, m):
    """Row i of A (its first m entries) <- A at grid position k + fr (0 <= fr < 1) by linear
    interpolation; at or beyond the last row, the last row. In place for k >= i."""
    N = A.shape[0]
    if k >= N - 1:
        for j in range(m):
            A[i, j] = A[N - 1, j]
    else:
        for j in range(m):
            A[i, j] = (1.0 - fr) * A[k, j] + fr * A[k + 1, j]


@nb.njit(**_HOT)
def _shift_grid(sh, u, u_prev, d_prev, mu_g, c_g, g_prev, mu_h, c_h, h_prev, nha):
    """Every shifted array's row i <- its value at t_i + sh·Δτ (sh > 0), the tail repeating the
    last row: the inputs, the previous iterate and gradient, the path equalities' μ, c and
    previous values, and those of the first ``nha`` path inequalities. One sweep over the grid
    (row i reads rows >= i only, so in place)."""
    N = u.shape[0]
    for i in range(N):
        pos = i + sh
        k = int(math.floor(pos))
        fr = pos - k
        _shift_row(u, i, k, fr, NU)
        _shift_row(u_prev, i, k, fr, NU)
        _shift_row(d_prev, i, k, fr, NU)
        if NG > 0:
            _shift_row(mu_g, i, k, fr, NG)
            _shift_row(c_g, i, k, fr, NG)
            _shift_row(g_prev, i, k, fr, NG)
        if NH > 0:
            _shift_row(mu_h, i, k, fr, nha)
            _shift_row(c_h, i, k, fr, nha)
            _shift_row(h_prev, i, k, fr, nha)


@nb.njit(**_HOT)
def _update_eq(gv, mu, c, gprev, eta, opt):
    """Multiplier/penalty update of equality constraints (flat arrays); returns flags."""
    eps = opt[O_EPS]
    rho = opt[O_RHO]
    mumax = opt[O_MUMAX]
    flags = 0
    for k in range(gv.shape[0]):
        gk = gv[k]
        if abs(gk) > eps and eta < opt[O_AL_TOL]:
            mu[k] = min(max(mu[k] + (1.0 - rho) * c[k] * gk, -mumax), mumax)
            if abs(gk) > opt[O_PTHR] * abs(gprev[k]):
                c[k] = min(c[k] * opt[O_PINC], opt[O_PMAX])
        if abs(gk) < 0.1 * eps:
            c[k] = max(c[k] * opt[O_PDEC], opt[O_PMIN])
        gprev[k] = gk
        if abs(mu[k]) >= mumax:
            flags |= ST_MU_MAX
        if c[k] >= opt[O_PMAX]:
            flags |= ST_PEN_MAX
    return flags


@nb.njit(inline="always", **_HOT)
def _update_ineq_one(hv, mu, c, hprev, k, eta, opt):
    """Multiplier/penalty update of inequality k with h̄ = max(h, -μ/c); returns flags."""
    eps = opt[O_EPS]
    rho = opt[O_RHO]
    mumax = opt[O_MUMAX]
    flags = 0
    hb = _ineq_bar(hv[k], mu[k], c[k])
    if abs(hb) > eps and eta < opt[O_AL_TOL]:
        mu[k] = min(mu[k] + (1.0 - rho) * c[k] * hb, mumax)
        if abs(hb) > opt[O_PTHR] * abs(hprev[k]):
            c[k] = min(c[k] * opt[O_PINC], opt[O_PMAX])
    elif hb < 0.0 and abs(hb) < 0.1 * eps:
        mu[k] += (1.0 - rho) * c[k] * hb
    if abs(hb) < 0.1 * eps:
        c[k] = max(c[k] * opt[O_PDEC], opt[O_PMIN])
    hprev[k] = hb
    if mu[k] >= mumax:
        flags |= ST_MU_MAX
    if c[k] >= opt[O_PMAX]:
        flags |= ST_PEN_MAX
    return flags


@nb.njit(**_HOT)
def _update_ineq(hv, mu, c, hprev, eta, opt, stride, m):
    """Multiplier/penalty update of inequality constraints (flat arrays of rows of ``stride``
    constraints, the first ``m`` of each row updated); returns flags."""
    flags = 0
    for r in range(hv.shape[0] // stride if stride > 0 else 0):
        for j in range(m):
            flags |= _update_ineq_one(hv, mu, c, hprev, r * stride + j, eta, opt)
    return flags


@nb.njit(**_HOT)
def _violation(gv, hv, gTv, hTv, nha):
    v = 0.0
    for k in range(gv.size):
        v = max(v, abs(gv.flat[k]))
    for i in range(hv.shape[0]):
        for c in range(nha):
            v = max(v, hv[i, c])
    for k in range(gTv.size):
        v = max(v, abs(gTv[k]))
    for k in range(hTv.size):
        v = max(v, hTv[k])
    return v


@compiled_only  # (it returns views of ws)
def _rate_args(ws, offs, ist, opt, iopt):
    """The input-rate cost's arguments: (on, W, free band a, u_last, Δt, has_last)."""
    return (iopt[IO_RATE] != 0, _v1(ws, offs, F_WDU), _v1(ws, offs, F_ADU),
            _v1(ws, offs, F_ULAST), opt[O_DT], ist[I_HAS_LAST] != 0 and opt[O_DT] > 0.0)


@nb.njit(**_JIT)
def reset(ws, offs, ist, opt, N):
    """Cold start: u = u_init, μ = 0, c = penalty_min, no previous iterate, no shift."""
    u = _v2(ws, offs, F_U, N, NU)
    u[:, :] = _v2(ws, offs, F_UINIT, N, NU)
    _v1(ws, offs, F_UPREV)[:] = 0.0
    _v1(ws, offs, F_DPREV)[:] = 0.0
    _v1(ws, offs, F_D)[:] = 0.0
    for k in (F_MUG, F_MUH, F_MUGT, F_MUHT, F_GPREV, F_HPREV, F_GTPREV, F_HTPREV):
        _v1(ws, offs, k)[:] = 0.0
    for k in (F_CG, F_CH, F_CGT, F_CHT):
        _v1(ws, offs, k)[:] = opt[O_PMIN]
    ls = _v1(ws, offs, F_LS)
    ls[0] = opt[O_LSINIT]
    ls[1] = opt[O_LSINIT]
    ls[2] = opt[O_LSINIT]
    _v1(ws, offs, F_GNLM)[0] = 0.0
    ist[I_HAS_PREV] = 0
    ist[I_SOLVED] = 0
    ist[I_HAS_LAST] = 0
    ist[I_LAST_GIVEN] = 0
    ist[I_GN_MODEL] = 0


@nb.njit(**_HOT)
def _held_as_stored(u, d, free, umin, umax):
    """Whether the inputs held at a bound at (u, d) (as :func:`_gn_linearize` marks them) are
    the stored model's held inputs ``free`` (0: held)."""
    N = u.shape[0]
    for i in range(N):
        for j in range(NU):
            held = (u[i, j] <= umin[j] and d[i, j] > 0.0) or (u[i, j] >= umax[j]
                                                               and d[i, j] < 0.0)
            if held != (free[i, j] == 0.0):
                return False
    return True


@nb.njit(**_JIT)
def _newton_iterations(ws, offs, ist, opt, iopt, xk, P, C, CI, t0, h, rate):
    """``max_grad_iter`` Gauss-Newton iterations at the current multipliers (StepMethod
    docstring); ends with the forward pass at the returned u. Returns (J, J_aug, iterations,
    η, last step fraction, status flags)."""
    N = P.shape[0]
    nx = xk.shape[0]
    nz = nx + NU
    u = _v2(ws, offs, F_U, N, NU)
    x = _v2(ws, offs, F_X, N, nx)
    lam = _v2(ws, offs, F_LAM, N, nx)
    d = _v2(ws, offs, F_D, N, NU)
    u_prev = _v2(ws, offs, F_UPREV, N, NU)
    d_prev = _v2(ws, offs, F_DPREV, N, NU)
    r = _v2(ws, offs, F_UTRIAL, N, NU)
    w = _v2(ws, offs, F_W, N, NW)
    yst = _v3(ws, offs, F_YST, N, S, nx)
    wst = _v3(ws, offs, F_WST, N, S, NW)
    k_st = _v2(ws, offs, F_KST, S, nx)
    kap = _v2(ws, offs, F_KAP, S, nx)
    nu_st = _v2(ws, offs, F_NUST, S, nx)
    w_tmp = _v1(ws, offs, F_WTMP)
    y2 = _v2(ws, offs, F_YTMP, S, nx)
    u_tmp = _v1(ws, offs, F_UTMP)
    v_nx = _v1(ws, offs, F_VNX)
    v_nu = _v1(ws, offs, F_VNU)
    c_vec = _v1(ws, offs, F_CVEC)
    mu_g = _v2(ws, offs, F_MUG, N, NG)
    c_g = _v2(ws, offs, F_CG, N, NG)
    g_val = _v2(ws, offs, F_GVAL, N, NG)
    mu_h = _v2(ws, offs, F_MUH, N, NH)
    c_h = _v2(ws, offs, F_CH, N, NH)
    h_val = _v2(ws, offs, F_HVAL, N, NH)
    mu_gT = _v1(ws, offs, F_MUGT)
    c_gT = _v1(ws, offs, F_CGT)
    gT_val = _v1(ws, offs, F_GTVAL)
    mu_hT = _v1(ws, offs, F_MUHT)
    c_hT = _v1(ws, offs, F_CHT)
    hT_val = _v1(ws, offs, F_HTVAL)
    g_tmp = _v2(ws, offs, F_GTMP, 1, NG)
    h_tmp = _v2(ws, offs, F_HTMP, 1, NH)
    gT_tmp = _v1(ws, offs, F_GTTMP)
    hT_tmp = _v1(ws, offs, F_HTTMP)
    umin = _v1(ws, offs, F_UMIN)
    umax = _v1(ws, offs, F_UMAX)
    jac = _v3(ws, offs, F_GNJAC, N, nx, nx + 2 * NU)
    H = _v3(ws, offs, F_GNHESS, N, nz, nz)
    chol = _v3(ws, offs, F_GNCHOL, N, NU, NU)
    qvz = _v3(ws, offs, F_GNQVZ, N, NU, nz)
    gk = _v2(ws, offs, F_GNK, N, NU)
    free = _v2(ws, offs, F_GNFREE, N, NU)
    du = _v2(ws, offs, F_GNDU, N, NU)
    dx = _v2(ws, offs, F_GNDX, N, nx)
    Pb = _v3(ws, offs, F_GNP, 2, nz, nz)
    pb = _v2(ws, offs, F_GNPV, 2, nz)
    T = _v2(ws, offs, F_GNT, nx, nz)
    U = _v2(ws, offs, F_GNU, nx + 2 * NU, nx)
    R = _v2(ws, offs, F_GNR, NU, nx)
    Y = _v2(ws, offs, F_GNY, NU, nz)
    g0 = _v1(ws, offs, F_GNG0)
    g1 = _v1(ws, offs, F_GNG1)
    x0 = _v1(ws, offs, F_GNX0)
    x1 = _v1(ws, offs, F_GNX1)
    xp = _v1(ws, offs, F_GNXP)
    u0 = _v1(ws, offs, F_GNU0)
    u1 = _v1(ws, offs, F_GNU1)
    gv = _v1(ws, offs, F_GNV)
    lmv = _v1(ws, offs, F_GNLM)
    rc = _v2(ws, offs, F_GNRC, N, NU)
    nha = iopt[IO_NHA]
    eps = opt[O_FD]
    flags = 0
    eta = np.inf
    alpha = 0.0
    n_it = 0
    J, Ja = _forward(x, u, P, C, CI, w, wst, yst, k_st, u_tmp, xk, t0, h, g_val, h_val, gT_val,
                     hT_val, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT, False, nha, rate)
    # the last step's model (its grid one interval off) as the first one, where kept
    # (built with the same input-rate terms: the step from the last input adds curvature)
    with_last = rate[0] and rate[5]
    relin = not (iopt[IO_REUSE] != 0 and ist[I_GN_MODEL] == (2 if with_last else 1))
    refactor = False
    for _j in range(iopt[IO_GRAD]):
        _backward(x, u, P, C, CI, w, yst, wst, lam, d, kap, nu_st, u_tmp, v_nx, v_nu, c_vec, t0, h,
                  g_val, h_val, gT_val, hT_val, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT,
                  c_hT, nha, rate)
        fresh = relin or iopt[IO_RELIN] != 0
        if _j == 0 and not fresh and not _held_as_stored(u, d, free, umin, umax):
            fresh = True  # the stored model holds other inputs than this iterate's
        if fresh:
            ist[I_GN_REBUILDS] += 1
            _gn_linearize(x, u, d, P, C, CI, t0, h, jac, H, free, umin, umax, w_tmp, y2, k_st,
                          u_tmp, x0, x1, xp, u0, u1, g0, g1, g_tmp, h_tmp, gT_tmp, hT_tmp, mu_g,
                          c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT, v_nx, v_nu, c_vec, nha, eps,
                          rate, rc)
        if fresh or refactor:
            _gn_factor(jac, H, chol, qvz, free, Pb, T, U, R, Y, gv, lmv[0], rate, rc)
            ist[I_GN_MODEL] = 2 if with_last else 1
        refactor = False
        for i in range(N):
            wt = 0.5 * h if (i == 0 or i == N - 1) else h
            for j in range(NU):
                r[i, j] = wt * d[i, j]
                u_prev[i, j] = u[i, j]
                d_prev[i, j] = d[i, j]
        slope = _gn_solve(jac, chol, qvz, gk, free, r, du, dx, pb, u0, u1)
        for _k in range(3):  # hold the inputs at a bound that the step pushes outwards too
            more = False
            for i in range(N):
                for j in range(NU):
                    if free[i, j] != 0.0 and ((u[i, j] <= umin[j] and du[i, j] < 0.0)
                                              or (u[i, j] >= umax[j] and du[i, j] > 0.0)):
                        free[i, j] = 0.0
                        more = True
            if not more:
                break
            _gn_factor(jac, H, chol, qvz, free, Pb, T, U, R, Y, gv, lmv[0], rate, rc)
            slope = _gn_solve(jac, chol, qvz, gk, free, r, du, dx, pb, u0, u1)
        alpha = 1.0
        accepted = False
        relin = False
        # A model from an earlier iterate gets one trial (then the next iteration rebuilds it
        # at the same u). A fresh one is retried with more Levenberg-Marquardt damping (x10,
        # refactorised) until the augmented cost does not increase.
        for _b in range((iopt[IO_BACKTRACK] if fresh else 0) + 1):
            if _b > 0:
                lmv[0] = max(10.0 * lmv[0], LM_MIN)
                _gn_factor(jac, H, chol, qvz, free, Pb, T, U, R, Y, gv, lmv[0], rate, rc)
                slope = _gn_solve(jac, chol, qvz, gk, free, r, du, dx, pb, u0, u1)
            for i in range(N):
                for j in range(NU):
                    v = u_prev[i, j] + du[i, j]
                    if v < umin[j]:
                        v = umin[j]
                    elif v > umax[j]:
                        v = umax[j]
                    u[i, j] = v
            Jn, Jan = _forward(x, u, P, C, CI, w, wst, yst, k_st, u_tmp, xk, t0, h, g_val, h_val,
                               gT_val, hT_val, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT,
                               False, nha, rate)
            if Jan <= Ja + 1e-12 * abs(Ja):
                accepted = True
                # less than half the model's predicted decrease (-½ rᵀδu): the model is off,
                # rebuild it at the new iterate; else relax the damping
                if not Ja - Jan >= -0.25 * slope:
                    relin = True
                elif _b == 0 and lmv[0] > 0.0:
                    lmv[0] = 0.0 if lmv[0] <= LM_MIN else 0.1 * lmv[0]
                    refactor = True
                J = Jn
                Ja = Jan
                break
        if not accepted:
            # a kept model: keep u (the next iteration rebuilds the model here); a fresh one
            # that no damping helped: GRAMPC's fallback gradient step from u
            relin = True
            alpha = 0.0
            if fresh:
                flags |= ST_LS_MIN
                alpha = _alpha_fallback(d, umin, umax, opt, False, umin)
            _project(u, u_prev, alpha, d, umin, umax)
            J, Ja = _forward(x, u, P, C, CI, w, wst, yst, k_st, u_tmp, xk, t0, h, g_val, h_val,
                             gT_val, hT_val, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT,
                             False, nha, rate)
        else:
            alpha = 1.0 / (1.0 + lmv[0])  # (reported: the damping's step fraction)
        dn = 0.0
        un = 0.0
        for i in range(N):
            a = 0.0
            b = 0.0
            for j in range(NU):
                a += (u[i, j] - u_prev[i, j]) ** 2
                b += u[i, j] ** 2
            dn = max(dn, a)
            un = max(un, b)
        eta = math.sqrt(dn) / max(math.sqrt(un), 1e-12)
        ist[I_HAS_PREV] = 1
        n_it += 1
        if iopt[IO_CONV] != 0 and eta < opt[O_CONV_TOL]:
            flags |= ST_GRAD_CONV
            break
    if eta < opt[O_CONV_TOL]:
        flags |= ST_GRAD_CONV
    return J, Ja, n_it, eta, alpha, flags


@nb.njit(**_JIT)
def step(ws, offs, ist, opt, iopt, xk, P, C, CI, t0):
    """One MPC step of GRAMPC's gradient iterations in place on the workspace (see
    :meth:`mpic.solver.Solver.step`)."""
    _step(ws, offs, ist, opt, iopt, xk, P, C, CI, t0, None)


@nb.njit(**_JIT)
def step_gauss_newton(ws, offs, ist, opt, iopt, xk, P, C, CI, t0):
    """One MPC step of Gauss-Newton iterations in place on the workspace."""
    _step(ws, offs, ist, opt, iopt, xk, P, C, CI, t0, 1)


@nb.njit(**_JIT)
def _step(ws, offs, ist, opt, iopt, xk, P, C, CI, t0, gauss_newton):
    """The body of :func:`step` (``gauss_newton`` None) and :func:`step_gauss_newton` (not
    None). numba prunes the ``gauss_newton is not None`` branch of the None specialisation
    before typing it, so :func:`step` does not compile the Gauss-Newton code (about half of a
    step's compile time) and a solver that never runs it never waits for it."""
    N = P.shape[0]
    nx = xk.shape[0]
    h = opt[O_T] / (N - 1)
    u = _v2(ws, offs, F_U, N, NU)
    x = _v2(ws, offs, F_X, N, nx)
    lam = _v2(ws, offs, F_LAM, N, nx)
    d = _v2(ws, offs, F_D, N, NU)
    u_prev = _v2(ws, offs, F_UPREV, N, NU)
    d_prev = _v2(ws, offs, F_DPREV, N, NU)
    u_trial = _v2(ws, offs, F_UTRIAL, N, NU)
    w = _v2(ws, offs, F_W, N, NW)
    yst = _v3(ws, offs, F_YST, N, S, nx)
    wst = _v3(ws, offs, F_WST, N, S, NW)
    k_st = _v2(ws, offs, F_KST, S, nx)
    kap = _v2(ws, offs, F_KAP, S, nx)
    nu_st = _v2(ws, offs, F_NUST, S, nx)
    x_trial = _v2(ws, offs, F_XTRIAL, N, nx)
    w_tmp = _v1(ws, offs, F_WTMP)
    y_tmp = _v3(ws, offs, F_YTMP, 1, S, nx)
    u_tmp = _v1(ws, offs, F_UTMP)
    v_nx = _v1(ws, offs, F_VNX)
    v_nu = _v1(ws, offs, F_VNU)
    c_vec = _v1(ws, offs, F_CVEC)
    mu_g = _v2(ws, offs, F_MUG, N, NG)
    c_g = _v2(ws, offs, F_CG, N, NG)
    g_val = _v2(ws, offs, F_GVAL, N, NG)
    g_prev = _v2(ws, offs, F_GPREV, N, NG)
    mu_h = _v2(ws, offs, F_MUH, N, NH)
    c_h = _v2(ws, offs, F_CH, N, NH)
    h_val = _v2(ws, offs, F_HVAL, N, NH)
    h_prev = _v2(ws, offs, F_HPREV, N, NH)
    mu_gT = _v1(ws, offs, F_MUGT)
    c_gT = _v1(ws, offs, F_CGT)
    gT_val = _v1(ws, offs, F_GTVAL)
    gT_prev = _v1(ws, offs, F_GTPREV)
    mu_hT = _v1(ws, offs, F_MUHT)
    c_hT = _v1(ws, offs, F_CHT)
    hT_val = _v1(ws, offs, F_HTVAL)
    hT_prev = _v1(ws, offs, F_HTPREV)
    g_tmp = _v2(ws, offs, F_GTMP, 1, NG)
    h_tmp = _v2(ws, offs, F_HTMP, 1, NH)
    gT_tmp = _v1(ws, offs, F_GTTMP)
    hT_tmp = _v1(ws, offs, F_HTTMP)
    umin = _v1(ws, offs, F_UMIN)
    umax = _v1(ws, offs, F_UMAX)
    us = _v1(ws, offs, F_USCALE)
    scaled = iopt[IO_SCALED] != 0
    unext = _v1(ws, offs, F_UNEXT)
    xnext = _v1(ws, offs, F_XNEXT)
    ls = _v1(ws, offs, F_LS)
    ls_J = _v1(ws, offs, F_LSJ)
    out = _v1(ws, offs, F_OUT)

    status = 0
    nha = iopt[IO_NHA]
    sh = opt[O_DT] / h
    if iopt[IO_SHIFT] != 0 and ist[I_SOLVED] != 0 and sh > 0.0:
        _shift_grid(sh, u, u_prev, d_prev, mu_g, c_g, g_prev, mu_h, c_h, h_prev, nha)
    # the input-rate cost's last applied input: the caller's (Solver.set_last_input), else
    # this solver's own command -- u at grid point 0 after the shift, i.e. the last step's u
    # at Δt (the interaction controller's q̇_d command), or its u_0 without the shift
    if ist[I_LAST_GIVEN] != 0:
        ist[I_HAS_LAST] = 1
        ist[I_LAST_GIVEN] = 0
    elif ist[I_SOLVED] != 0:
        u_last = _v1(ws, offs, F_ULAST)
        for j in range(NU):
            u_last[j] = u[0, j]
        ist[I_HAS_LAST] = 1
    else:
        ist[I_HAS_LAST] = 0
    rate = _rate_args(ws, offs, ist, opt, iopt)
    ls_type = iopt[IO_LS]
    eta = np.inf
    n_grad = 0
    n_mult = 0
    J = 0.0
    Ja = 0.0
    viol = 0.0
    alpha = 0.0
    grad_conv = False
    cons_conv = False
    newton = gauss_newton is not None
    ist[I_GN_REBUILDS] = 0
    for _m in range(iopt[IO_MULT]):
        grad_conv = False
        if gauss_newton is not None:
            J, Ja, n_it, eta, alpha, flags = _newton_iterations(
                ws, offs, ist, opt, iopt, xk, P, C, CI, t0, h, rate)
            n_grad += n_it
            status |= flags
            grad_conv = (flags & ST_GRAD_CONV) != 0
        for _j in range(0 if newton else iopt[IO_GRAD]):
            _forward(x, u, P, C, CI, w, wst, yst, k_st, u_tmp, xk, t0, h, g_val, h_val, gT_val,
                     hT_val, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT, False, nha, rate)
            _backward(x, u, P, C, CI, w, yst, wst, lam, d, kap, nu_st, u_tmp, v_nx, v_nu, c_vec, t0,
                      h, g_val, h_val, gT_val, hT_val, mu_g, c_g, mu_h, c_h, mu_gT, c_gT,
                      mu_hT, c_hT, nha, rate)
            if ls_type != LS_ADAPTIVE:
                alpha = _alpha_explicit(u, u_prev, d, d_prev, umin, umax, ist[I_HAS_PREV] != 0,
                                        ls_type, opt, scaled, us)
            else:
                alpha = _alpha_adaptive(u, d, u_trial, x_trial, P, C, CI, w_tmp, y_tmp, k_st, u_tmp,
                                        xk, t0, h, g_tmp, h_tmp, gT_tmp, hT_tmp, mu_g, c_g,
                                        mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT, umin, umax, ls,
                                        ls_J, opt, nha, scaled, us, rate)
            if alpha >= opt[O_LSMAX]:
                alpha = opt[O_LSMAX]
                status |= ST_LS_MAX
            elif alpha <= opt[O_LSMIN]:
                alpha = opt[O_LSMIN]
                status |= ST_LS_MIN
            eta = _gradient_update(u, u_prev, d, d_prev, alpha, umin, umax, scaled, us)
            ist[I_HAS_PREV] = 1
            n_grad += 1
            if iopt[IO_CONV] != 0 and eta < opt[O_CONV_TOL]:
                grad_conv = True
                break
        if not newton:  # (the Newton iterations end with the forward pass at u)
            J, Ja = _forward(x, u, P, C, CI, w, wst, yst, k_st, u_tmp, xk, t0, h, g_val, h_val,
                             gT_val, hT_val, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT,
                             False, nha, rate)
        viol = _violation(g_val, h_val, gT_val, hT_val, nha)
        cons_conv = viol <= opt[O_EPS]
        flags = 0
        if NG > 0:
            flags |= _update_eq(_v1(ws, offs, F_GVAL), _v1(ws, offs, F_MUG), _v1(ws, offs, F_CG),
                                _v1(ws, offs, F_GPREV), eta, opt)
        if NH > 0:
            flags |= _update_ineq(_v1(ws, offs, F_HVAL), _v1(ws, offs, F_MUH),
                                  _v1(ws, offs, F_CH), _v1(ws, offs, F_HPREV), eta, opt, NH,
                                  nha)
        if NGT > 0:
            flags |= _update_eq(gT_val, mu_gT, c_gT, gT_prev, eta, opt)
        if NHT > 0:
            flags |= _update_ineq(hT_val, mu_hT, c_hT, hT_prev, eta, opt, NHT, NHT)
        status |= flags
        n_mult += 1
        if iopt[IO_CONV] != 0 and grad_conv and cons_conv:
            break
    if eta < opt[O_CONV_TOL]:
        status |= ST_GRAD_CONV
    else:
        status &= ~ST_GRAD_CONV
    if n_mult == 0:  # (else the last multiplier iteration's: the update leaves the values)
        viol = _violation(g_val, h_val, gT_val, hT_val, nha)
    if viol <= opt[O_EPS]:
        status |= ST_CONS_CONV
    elif status & ST_PEN_MAX:
        status |= ST_INFEASIBLE
    # Outputs: u at grid point 0, x interpolated at dt.
    for j in range(NU):
        unext[j] = u[0, j]
    k = min(int(math.floor(sh)), N - 2)
    fr = sh - k
    for j in range(nx):
        xnext[j] = (1.0 - fr) * x[k, j] + fr * x[k + 1, j]
    tot = J + Ja + viol
    for i in range(N):
        for j in range(NU):
            tot += u[i, j]
        for j in range(nx):
            tot += x[i, j]
    out[OUT_COST] = J
    out[OUT_COST_AUG] = Ja
    out[OUT_VIOL] = viol
    out[OUT_ALPHA] = alpha
    ist[I_GRAD_ITER] = n_grad
    ist[I_MULT_ITER] = n_mult
    if not math.isfinite(tot):
        status |= ST_NONFINITE
        reset(ws, offs, ist, opt, N)
        unext[:] = np.nan
        xnext[:] = np.nan
    else:
        ist[I_SOLVED] = 1
    ist[I_STATUS] = status


@nb.njit(**_JIT)
def evaluate(ws, offs, ist, opt, iopt, xk, P, C, CI, t0, with_gradient):
    """Forward pass (and adjoint) at the workspace's u with its current multipliers (and the
    input-rate cost's last input of the last step).

    Leaves x, the constraint values and (if ``with_gradient``) d in the workspace; writes
    cost, augmented cost and the violation to ``out``.
    """
    N = P.shape[0]
    nx = xk.shape[0]
    h = opt[O_T] / (N - 1)
    u = _v2(ws, offs, F_U, N, NU)
    x = _v2(ws, offs, F_X, N, nx)
    w = _v2(ws, offs, F_W, N, NW)
    yst = _v3(ws, offs, F_YST, N, S, nx)
    wst = _v3(ws, offs, F_WST, N, S, NW)
    k_st = _v2(ws, offs, F_KST, S, nx)
    u_tmp = _v1(ws, offs, F_UTMP)
    mu_g = _v2(ws, offs, F_MUG, N, NG)
    c_g = _v2(ws, offs, F_CG, N, NG)
    g_val = _v2(ws, offs, F_GVAL, N, NG)
    mu_h = _v2(ws, offs, F_MUH, N, NH)
    c_h = _v2(ws, offs, F_CH, N, NH)
    h_val = _v2(ws, offs, F_HVAL, N, NH)
    mu_gT = _v1(ws, offs, F_MUGT)
    c_gT = _v1(ws, offs, F_CGT)
    gT_val = _v1(ws, offs, F_GTVAL)
    mu_hT = _v1(ws, offs, F_MUHT)
    c_hT = _v1(ws, offs, F_CHT)
    hT_val = _v1(ws, offs, F_HTVAL)
    out = _v1(ws, offs, F_OUT)
    nha = iopt[IO_NHA]
    rate = _rate_args(ws, offs, ist, opt, iopt)
    J, Ja = _forward(x, u, P, C, CI, w, wst, yst, k_st, u_tmp, xk, t0, h, g_val, h_val, gT_val,
                     hT_val, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT, False, nha, rate)
    if with_gradient:
        _backward(x, u, P, C, CI, w, yst, wst, _v2(ws, offs, F_LAM, N, nx),
                  _v2(ws, offs, F_D, N, NU),
                  _v2(ws, offs, F_KAP, S, nx), _v2(ws, offs, F_NUST, S, nx), u_tmp,
                  _v1(ws, offs, F_VNX), _v1(ws, offs, F_VNU), _v1(ws, offs, F_CVEC), t0, h,
                  g_val, h_val, gT_val, hT_val, mu_g, c_g, mu_h, c_h, mu_gT, c_gT, mu_hT, c_hT,
                  nha, rate)
    out[OUT_COST] = J
    out[OUT_COST_AUG] = Ja
    out[OUT_VIOL] = _violation(g_val, h_val, gT_val, hT_val, nha)
