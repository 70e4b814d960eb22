"""Gradient-based augmented Lagrangian MPC solver (GRAMPC's algorithm), compiled with numba.

Solves, once per MPC step, min_u J = V(x(T)) + ∫₀ᵀ l(x, u, t) dt subject to ẋ = f(x, u, t),
x(0) = x_k, g = 0, h <= 0 on the grid, gT = 0, hT <= 0 at T and u_min <= u <= u_max (by
projection), following shared/design/SOLVER.md.

Notation
--------
=========  ==========================================================================
N          ``n_hor`` grid points t_i = t0 + i·Δτ, Δτ = T / (N − 1) [s]
S          integrator stages (Euler 1, Heun 2, RK4 4), one RK step per interval
u_i        input at grid point i; piecewise linear in between
w_i        trapezoidal weight: Δτ/2 at i = 0 and N − 1, Δτ inside
μ, c       multiplier and penalty of each constraint at each grid point
h̄          max(h, −μ/c), the inequality turned equality
J_aug      Σ_i w_i [l_i + Σ s(μ + c s/2)] + V + terminal terms,  s = g or h̄
λ_i        ∂J_aug/∂x_i (discrete adjoint)
d_i        ∂J_aug/∂u_i / w_i, the search direction (≈ GRAMPC's ∂H/∂u at t_i)
=========  ==========================================================================

Where this deviates from GRAMPC (deliberately)
----------------------------------------------
The adjoint is the *exact discrete adjoint* of the chosen Runge-Kutta scheme (products at the
integrator stages, each with its own scratch row, see :mod:`mpic.solver.problem`) rather than
GRAMPC's Heun integration of the continuous adjoint ODE. The cost per gradient is the same
order (Heun: two (∂f/∂x)ᵀ and two (∂f/∂u)ᵀ products per interval, one ∂l/∂x), but the fixed
point is the exact optimum of the discretised problem (same grid, integrator, piecewise-linear
input and trapezoidal cost), which the tests verify against a dense solve / SLSQP; GRAMPC's
fixed point differs from it by O(Δτ²). Of GRAMPC's ``ScaleProblem`` only the input scaling is
offered (``SolverOptions.input_scale``, a diagonal preconditioner of the gradient step); why the
state, offset and cost scalings are not, see that option. benchmarks/convergence_study.py
measures the iteration's convergence on the interaction OCP and why neither that scaling nor a
diagonal Gauss-Newton preconditioner speeds it up there.
"""

from mpic.solver.derivatives import DerivativeReport, check_derivatives
from mpic.solver.options import Integrator, LineSearchType, SolverOptions, Status, StepMethod
from mpic.solver.problem import FUNCTION_NAMES, Problem
from mpic.solver.solver import Solver, SolverResult, Workspace

__all__ = [
    "FUNCTION_NAMES",
    "DerivativeReport",
    "Integrator",
    "LineSearchType",
    "Problem",
    "Solver",
    "SolverOptions",
    "SolverResult",
    "Status",
    "StepMethod",
    "Workspace",
    "check_derivatives",
]
