"""The MPC solver object: preallocated workspace, one compiled call per MPC step."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from mpic._checks import finite_array
from mpic.solver import _layout as L
from mpic.solver._build import STEP_ENTRIES, TABLEAUS, load_kernels
from mpic.solver.options import SolverOptions, Status, StepMethod
from mpic.solver.problem import Problem

__all__ = ["Solver", "SolverResult", "Workspace"]


@dataclass(frozen=True, eq=False)
class SolverResult:
    """Outcome of one MPC step (arrays are copies, safe to keep).

    Attributes
    ----------
    u : (n_hor, nu) array
        Input trajectory on the grid [input units]; NaN if ``status`` has NONFINITE.
    x : (n_hor, nx) array
        Predicted state trajectory on the grid; NaN if NONFINITE.
    unext : (nu,) array
        The input to apply: u at grid point 0.
    xnext : (nx,) array
        Predicted state at t = dt (linear interpolation on the grid).
    cost : float
        J = V + trapezoidal integral of l, at the returned u.
    cost_augmented : float
        J plus the augmented-Lagrangian terms (multipliers of this step, before their update).
    constraint_violation : float
        max over grid and constraints of |g|, max(h, 0), |gT|, max(hT, 0).
    grad_iterations, mult_iterations : int
        Iterations actually run.
    status : Status
        Bitmask (see :class:`Status`).
    solve_time_s : float
        Wall time of the compiled call [s].
    """

    u: np.ndarray
    x: np.ndarray
    unext: np.ndarray
    xnext: np.ndarray
    cost: float
    cost_augmented: float
    constraint_violation: float
    grad_iterations: int
    mult_iterations: int
    status: Status
    solve_time_s: float

    @property
    def ok(self) -> bool:
        """True if the solve stayed finite and was not flagged infeasible."""
        return not (self.status & (Status.NONFINITE | Status.INFEASIBLE))


class Workspace:
    """Views on the solver's flat workspace buffer (read them; write only ``u`` via set_u).

    Attributes (all views, shapes with N = n_hor): ``u`` (N, nu), ``x`` (N, nx), ``lam``
    (N, nx) adjoint, ``d`` (N, nu) gradient, ``w`` (N, nw) scratch, ``mu_g``/``c_g``
    (N, ng), ``mu_h``/``c_h`` (N, nh), ``mu_gT``/``c_gT`` (ngT,), ``mu_hT``/``c_hT`` (nhT,),
    and every other field of :data:`mpic.solver._layout.FIELDS`.
    """

    def __init__(self, buffer: np.ndarray, offsets: np.ndarray, shapes: dict[str, tuple]):
        self.buffer = buffer
        self.offsets = offsets
        for k, (name, _) in enumerate(L.FIELDS):
            setattr(self, name, buffer[offsets[k]:offsets[k + 1]].reshape(shapes[name]))


class Solver:
    """Gradient-based augmented-Lagrangian MPC (GRAMPC's algorithm, see mpic.solver).

    Parameters
    ----------
    problem : Problem
        The OCP kernels and dimensions.
    options : SolverOptions
        Options, including the input box ``u_min``/``u_max`` (length nu or None).
    u_init : (nu,) or (n_hor, nu) array, optional
        Initial input guess (default zeros, clipped to the box); ``reset()`` returns to it.

    Notes
    -----
    The first construction for a problem compiles its MPC step (seconds); later processes load
    it from numba's disk cache (see :mod:`mpic.solver._build`).
    """

    def __init__(self, problem: Problem, options: SolverOptions, u_init=None):
        if not isinstance(problem, Problem):
            raise ValueError(f"problem: expected a Problem, got {type(problem).__name__}")
        if not isinstance(options, SolverOptions):
            raise ValueError(f"options: expected SolverOptions, got {type(options).__name__}")
        self.problem = problem
        self.options = options
        N, nu = options.n_hor, problem.nu
        umin, umax = (np.full(nu, fill) if b is None else finite_array(
            name, b, (nu,), allow_inf=True, why=f"one per input, nu = {nu}")
            for name, b, fill in (("options.u_min", options.u_min, -np.inf),
                                  ("options.u_max", options.u_max, np.inf)))
        if np.any(umin > umax):  # cross-field (each side is checked above)
            raise ValueError(f"options.u_min: expected <= u_max, got {umin} > {umax}")
        self._kern = load_kernels(problem, options.integrator)
        # one compiled entry per step method (the gradient one never compiles the
        # Gauss-Newton code: see the template's _step)
        self._step = getattr(self._kern, STEP_ENTRIES[StepMethod(options.step_method).name.lower()])
        S = TABLEAUS[options.integrator][1].shape[0]
        dims = dict(problem.dims, N=N, S=S, nc=max(problem.ng, problem.nh, problem.ngT,
                                                   problem.nhT, 1),
                    nz=problem.nx + nu, nj=problem.nx + 2 * nu)
        shapes = {name: L.shape_of(spec, dims) for name, spec in L.FIELDS}
        sizes = [int(np.prod(shapes[name])) for name, _ in L.FIELDS]
        offs = np.zeros(len(sizes) + 1, dtype=np.int64)
        offs[1:] = np.cumsum(sizes)
        self._ws = np.zeros(int(offs[-1]), dtype=np.float64)
        self._offs = offs
        self._ist = np.zeros(L.N_ISTATE, dtype=np.int64)
        self._opt = np.array([float(getattr(options, n)) for n in L.OPT_FLOATS])
        scale = options.input_scale
        if scale is not None:  # its values are checked by SolverOptions, its length here
            scale = finite_array("options.input_scale", scale, (nu,), positive=True,
                                 why=f"one per input, nu = {nu}")
        rate = problem.input_rate
        self._iopt = np.array([int(getattr(options, n)) for n in L.OPT_INTS]
                              + [problem.nh if problem.nh_active is None else problem.nh_active,
                                 int(scale is not None),
                                 int(rate is not None and max(rate) > 0.0)], dtype=np.int64)
        self.workspace = Workspace(self._ws, offs, shapes)
        self._ws_out = self.workspace.out
        self.workspace.u_min[:] = umin
        self.workspace.u_max[:] = umax
        self.workspace.u_scale[:] = 1.0 if scale is None else scale
        self.workspace.w_du[:] = 0.0 if rate is None else np.asarray(rate)
        free = problem.input_rate_free
        self.workspace.a_du[:] = 0.0 if free is None else np.asarray(free)
        self._zero_params = np.zeros((N, problem.np))
        # the problem's constant data, by reference (written in place between steps)
        self._c, self._ci = problem.constants, problem.int_constants
        self._shape_u = (N, nu)
        self._shape_p = (N, problem.np)
        self.set_u(np.zeros(nu) if u_init is None else u_init)

    # -- state ------------------------------------------------------------------------------
    def set_u(self, u_grid) -> None:
        """Set the initial guess (and cold-start): ``u_grid`` (nu,) or (n_hor, nu), clipped."""
        u = finite_array("u_grid", u_grid)
        if u.shape == (self.problem.nu,):
            u = np.broadcast_to(u, self._shape_u)
        if u.shape != self._shape_u:  # inline: two accepted shapes
            raise ValueError(f"u_grid: expected shape ({self.problem.nu},) or {self._shape_u}, "
                             f"got {u.shape}")
        ws = self.workspace
        ws.u_init[:] = np.clip(u, ws.u_min, ws.u_max)
        self.reset()

    def reset(self) -> None:
        """Cold start: u back to the initial guess, multipliers 0, penalties penalty_min."""
        self._kern.reset(self._ws, self._offs, self._ist, self._opt, self.options.n_hor)

    def set_last_input(self, u_last) -> None:
        """The input ``u_last`` (nu,) applied before the next step (e.g. the command stream's
        velocity after the caller overrode the plan), for that step's input-rate cost
        (``Problem.input_rate``) in place of this solver's own last command (u at grid point 0
        after the shift). Used once; :meth:`reset` forgets it (set it after a reset)."""
        self.workspace.u_last[:] = finite_array("u_last", u_last, (self.problem.nu,))
        self._ist[L.I_LAST_GIVEN] = 1

    # -- one MPC step -------------------------------------------------------------------------
    def step(self, x_k, params=None, t0: float = 0.0) -> SolverResult:
        """Solve one MPC step from the measured state.

        Parameters
        ----------
        x_k : (nx,) array
            Measured state (finite).
        params : (n_hor, np) float64 array, optional
            Parameter rows on the grid (row i at t0 + i·Δτ); may be omitted if np == 0.
            The constant data is the problem's (``Problem.constants``, ``int_constants``),
            read in place.
        t0 : float
            Time of grid point 0 [s], passed to the kernels as t_i = t0 + i·Δτ.

        Returns
        -------
        SolverResult

        Notes
        -----
        One compiled call runs, in order: the shift (if ``shift_control`` and a step was solved
        before: u, the previous iterate and gradient, and the path multipliers, penalties and
        previous constraint values are interpolated at t_i + dt, the tail repeating the last
        value; terminal multipliers are not shifted); then ``max_mult_iter`` times
        { ``max_grad_iter`` times { forward pass, exact discrete adjoint, step size (explicit1
        / explicit2 Barzilai-Borwein with GRAMPC's fallback, or adaptive), projected update
        u <- clip(u - α d) (with ``input_scale`` s: u <- clip(u - α s² d)) and
        η = max_i ‖u_i − u_prev,i‖ / max_i ‖u_i‖ (early exit if ``convergence_check`` and
        η < ``convergence_gradient_rel_tol``) }, a final forward
        pass, and the multiplier/penalty update of SOLVER.md (only where η <
        ``aug_lag_update_gradient_rel_tol``) }. No allocation happens inside.
        """
        x_k = finite_array("x_k", x_k, (self.problem.nx,))
        # params: shape only, inline and skipped for a ready array (the per-step path; a NaN in
        # them is the solver's to report, Status.NONFINITE, as one arising inside the solve)
        if params is None:
            if self.problem.np:
                raise ValueError(f"params: expected shape {self._shape_p}, got None")
            params = self._zero_params
        elif not (isinstance(params, np.ndarray) and params.shape == self._shape_p
                  and params.dtype == np.float64 and params.flags.c_contiguous):
            params = np.ascontiguousarray(params, dtype=np.float64)
            if params.shape != self._shape_p:
                raise ValueError(f"params: expected shape {self._shape_p}, got {params.shape}")
        t_start = time.perf_counter()
        self._step(self._ws, self._offs, self._ist, self._opt, self._iopt, x_k, params,
                   self._c, self._ci, float(t0))
        solve_time = time.perf_counter() - t_start
        return self._result(solve_time)

    def step_raw(self, x_k: np.ndarray, params: np.ndarray, t0: float = 0.0) -> int:
        """The compiled step without checks or result object; returns the status bits.

        For callers that validated their inputs (C-contiguous float64 of the right shapes)
        and read ``workspace.unext`` / ``workspace.u`` directly.
        """
        self._step(self._ws, self._offs, self._ist, self._opt, self._iopt, x_k, params,
                   self._c, self._ci, t0)
        return int(self._ist[L.I_STATUS])

    @property
    def last_cost(self) -> float:
        """J of the last step (as ``SolverResult.cost``), read from the workspace."""
        return float(self._ws_out[L.OUT_COST])

    @property
    def last_rebuilds(self) -> int:
        """Linearisations (rebuilds of the quadratic model) in the last step's Gauss-Newton
        iterations; 0 for the gradient step (see :class:`StepMethod`)."""
        return int(self._ist[L.I_GN_REBUILDS])

    def _result(self, solve_time: float) -> SolverResult:
        ws = self.workspace
        status = Status(int(self._ist[L.I_STATUS]))
        if status & Status.NONFINITE:
            u = np.full(self._shape_u, np.nan)
            x = np.full_like(ws.x, np.nan)
        else:
            u = ws.u.copy()
            x = ws.x.copy()
        out = ws.out
        return SolverResult(u=u, x=x, unext=ws.unext.copy(), xnext=ws.xnext.copy(),
                            cost=float(out[L.OUT_COST]), cost_augmented=float(out[L.OUT_COST_AUG]),
                            constraint_violation=float(out[L.OUT_VIOL]),
                            grad_iterations=int(self._ist[L.I_GRAD_ITER]),
                            mult_iterations=int(self._ist[L.I_MULT_ITER]), status=status,
                            solve_time_s=solve_time)

    def evaluate(self, x_k, params=None, u=None, t0: float = 0.0, gradient: bool = True):
        """Diagnostic: augmented cost and its exact gradient at ``u`` (no iteration).

        Uses the current multipliers and penalties; overwrites the workspace's u (if given),
        x and d (the warm start is lost: call before ``step`` or follow with ``set_u``).

        Returns
        -------
        cost, cost_augmented : float
        grad : (n_hor, nu) array or None
            ∂J_aug/∂u_i (the raw gradient, i.e. d_i times the trapezoidal weight).
        """
        x_k = finite_array("x_k", x_k, (self.problem.nx,))
        if params is None and self.problem.np:
            raise ValueError(f"params: expected shape {self._shape_p}, got None")
        params = self._zero_params if params is None else finite_array(
            "params", params, self._shape_p, allow_inf=True)  # +-inf: no bound
        ws = self.workspace
        if u is not None:
            ws.u[:] = finite_array("u", u, self._shape_u)
        self._kern.evaluate(self._ws, self._offs, self._ist, self._opt, self._iopt, x_k,
                            params, self._c, self._ci, float(t0), gradient)
        grad = None
        if gradient:
            h = self.options.grid_step
            wt = np.full(self.options.n_hor, h)
            wt[0] = wt[-1] = 0.5 * h
            grad = ws.d * wt[:, None]
        return float(ws.out[L.OUT_COST]), float(ws.out[L.OUT_COST_AUG]), grad
