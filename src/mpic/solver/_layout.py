"""Layout of the flat solver workspace shared by the Python wrapper and the compiled kernel.

One float64 buffer holds every array (views on it in Python, the same views rebuilt from the
offsets inside the kernel), so one MPC step passes a handful of arguments to compiled code.
"""

from __future__ import annotations

# Float fields: name -> shape as a function of the dims (N, S, nx, nu, nw, ng, nh, ngT, nhT;
# nz = nx + nu and nj = nx + 2 nu for the Gauss-Newton step's linearisation).
FIELDS: tuple[tuple[str, str], ...] = (
    ("u", "N,nu"), ("x", "N,nx"), ("lam", "N,nx"), ("d", "N,nu"),
    ("u_prev", "N,nu"), ("d_prev", "N,nu"), ("u_init", "N,nu"), ("u_trial", "N,nu"),
    ("w", "N,nw"), ("y_st", "N,S,nx"), ("w_st", "N,S,nw"), ("k_st", "S,nx"),
    ("kap", "S,nx"), ("nu_st", "S,nx"), ("x_trial", "N,nx"), ("w_tmp", "nw"),
    ("y_tmp", "S,nx"), ("u_tmp", "nu"), ("v_nx", "nx"), ("v_nu", "nu"), ("c_vec", "nc"),
    ("g_tmp", "ng"), ("h_tmp", "nh"), ("gT_tmp", "ngT"), ("hT_tmp", "nhT"),
    ("mu_g", "N,ng"), ("c_g", "N,ng"), ("g_val", "N,ng"), ("g_prev", "N,ng"),
    ("mu_h", "N,nh"), ("c_h", "N,nh"), ("h_val", "N,nh"), ("h_prev", "N,nh"),
    ("mu_gT", "ngT"), ("c_gT", "ngT"), ("gT_val", "ngT"), ("gT_prev", "ngT"),
    ("mu_hT", "nhT"), ("c_hT", "nhT"), ("hT_val", "nhT"), ("hT_prev", "nhT"),
    ("u_min", "nu"), ("u_max", "nu"), ("u_scale", "nu"), ("unext", "nu"), ("xnext", "nx"),
    ("ls", "3"), ("ls_J", "3"), ("out", "4"),
    # Gauss-Newton step (StepMethod.GAUSS_NEWTON): per interval the step's Jacobian
    # [∂x_{i+1}/∂x_i | ∂/∂u_i | ∂/∂u_{i+1}], per grid point the stage Hessian in (x_i, u_i),
    # the Riccati factors (Cholesky factor of Q_vv, Q_vz, the affine term k) and the step
    ("gn_jac", "N,nx,nj"), ("gn_hess", "N,nz,nz"), ("gn_chol", "N,nu,nu"),
    ("gn_qvz", "N,nu,nz"), ("gn_k", "N,nu"), ("gn_free", "N,nu"), ("gn_du", "N,nu"),
    ("gn_dx", "N,nx"), ("gn_P", "2,nz,nz"), ("gn_p", "2,nz"), ("gn_T", "nx,nz"), ("gn_U", "nj,nx"),
    ("gn_R", "nu,nx"), ("gn_Y", "nu,nz"), ("gn_g0", "nz"), ("gn_g1", "nz"), ("gn_z", "nz"),
    ("gn_x0", "nx"), ("gn_x1", "nx"), ("gn_xp", "nx"), ("gn_u0", "nu"), ("gn_u1", "nu"),
    ("gn_v", "nu"), ("gn_lm", "1"), ("gn_rc", "N,nu"),
    # the input-rate cost (mpic.solver.input_rate): its weights and the last applied input
    ("w_du", "nu"), ("a_du", "nu"), ("u_last", "nu"),
)
F = {name: i for i, (name, _) in enumerate(FIELDS)}

# Scalar outputs in the "out" field.
OUT_COST, OUT_COST_AUG, OUT_VIOL, OUT_ALPHA = 0, 1, 2, 3

# Integer state (int64 array).
I_STATUS, I_GRAD_ITER, I_MULT_ITER, I_HAS_PREV, I_SOLVED = 0, 1, 2, 3, 4
# The input-rate cost's step from the last applied input: in use this step (I_HAS_LAST);
# u_last given by the caller for the next step (I_LAST_GIVEN, Solver.set_last_input).
I_HAS_LAST, I_LAST_GIVEN = 5, 6
# The Gauss-Newton step's stored model (gn_jac, gn_hess, gn_chol, gn_qvz, gn_free): factorised
# and usable as the next step's first model (StepMethod.GAUSS_NEWTON, newton_reuse_model):
# 0 none, 1 built without, 2 with the input-rate cost's step from the last applied input.
I_GN_MODEL = 7
# Linearisations (rebuilds of the model) in the last step's Gauss-Newton iterations.
I_GN_REBUILDS = 8
N_ISTATE = 9

# Float options (float64 array), in this order.
OPT_FLOATS: tuple[str, ...] = (
    "horizon", "dt", "line_search_max", "line_search_min", "line_search_init",
    "line_search_adapt_abs_tol", "line_search_adapt_factor", "line_search_interval_tol",
    "line_search_interval_factor", "constraints_abs_tol", "penalty_min", "penalty_max",
    "penalty_increase_factor", "penalty_decrease_factor", "penalty_increase_threshold",
    "multiplier_max", "multiplier_damping_factor", "aug_lag_update_gradient_rel_tol",
    "convergence_gradient_rel_tol", "newton_fd_step",
)
O = {name: i for i, name in enumerate(OPT_FLOATS)}
# Integer options (int64 array), in this order.
OPT_INTS: tuple[str, ...] = (
    "max_grad_iter", "max_mult_iter", "shift_control", "line_search_type", "convergence_check",
    "newton_relinearize", "newton_max_backtrack", "newton_reuse_model",
)
IO = {name: i for i, name in enumerate(OPT_INTS)}
# After the options: the path inequalities in use (Problem.nh_active), whether the inputs are
# scaled (SolverOptions.input_scale given), whether the input-rate cost is on (Problem.
# input_rate with a weight > 0), then the array's length.
IO_NH_ACTIVE = len(OPT_INTS)
IO_SCALED = len(OPT_INTS) + 1
IO_RATE = len(OPT_INTS) + 2
N_IOPT = len(OPT_INTS) + 3


def shape_of(spec: str, dims: dict[str, int]) -> tuple[int, ...]:
    """Resolve a shape spec such as ``"N,nx"`` with ``dims``."""
    return tuple(int(s) if s.isdigit() else dims[s] for s in spec.split(","))
