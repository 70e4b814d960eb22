"""Typed, frozen solver options (GRAMPC's option names in snake_case, GRAMPC's defaults).

Notation: N = ``n_hor`` grid points on the horizon [0, T], Δτ = T / (N - 1) the grid step [s],
Δt = ``dt`` the MPC sampling time [s] (the shift between two MPC steps).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from mpic._checks import finite_array, flag, integer, number

__all__ = ["Integrator", "LineSearchType", "SolverOptions", "Status", "StepMethod"]


class Integrator(enum.IntEnum):
    """Explicit Runge-Kutta scheme for the state, one step per grid interval.

    The adjoint is the exact discrete adjoint of the same scheme (see :mod:`mpic.solver`).
    """

    EULER = 0
    HEUN = 1
    RK4 = 2


class LineSearchType(enum.IntEnum):
    """GRAMPC's step-size rules: the two Barzilai-Borwein variants and the adaptive search."""

    EXPLICIT1 = 0
    EXPLICIT2 = 1
    ADAPTIVE = 2


class StepMethod(enum.IntEnum):
    """How one iteration improves the input trajectory.

    GRADIENT
        GRAMPC's projected gradient step u <- clip(u - α d) with the step-size rule of
        ``line_search_type`` (and ``input_scale``).
    GAUSS_NEWTON
        A Newton-type step: the quadratic model of the augmented cost in the grid inputs is
        built from the stage Hessians of l (+ the augmented-Lagrangian terms, + V at T) in
        (x_i, u_i) and the integrator step's Jacobians (both by forward differences of the
        problem's own functions, steps ``newton_fd_step`` · (1 + |value|)), without the
        dynamics' second derivatives (Gauss-Newton in that sense; exact for linear dynamics);
        its minimiser is found by a Riccati recursion over the horizon (state augmented by the
        grid input, since the piecewise-linear input couples u_i and u_{i+1} in one interval),
        so the temporal coupling costs O(N) and no conditioning; the linear term is the exact
        adjoint gradient. Inputs at a bound whose gradient points outwards are held; the
        step is projected on the box and halved until the augmented cost does not increase
        (at most ``newton_max_backtrack`` halvings, else u is kept). The linearisation is
        rebuilt at the first iteration of every multiplier iteration and whenever the last
        step achieved less than half the model's predicted decrease, needed halving or was
        rejected (a model kept from an earlier iterate gets a single trial; then the next
        iteration rebuilds it at the same u); ``newton_relinearize``: at every iteration.
        ``newton_reuse_model``: a receding-horizon step's first iteration tries the last
        step's model (as stored, not shifted: one grid interval off) instead of a rebuild,
        unless it holds other inputs at their bounds; it is rebuilt by the rules above.
    """

    GRADIENT = 0
    GAUSS_NEWTON = 1


class Status(enum.IntFlag):
    """Status bits of one MPC step (several can be set at once).

    GRADIENT_CONVERGED
        The last gradient iteration changed u by less than the relative tolerance.
    CONSTRAINTS_CONVERGED
        Every constraint is satisfied to ``constraints_abs_tol`` (inequalities: h <= tol).
    LINESEARCH_MIN, LINESEARCH_MAX
        The step size was clipped to ``line_search_min`` / ``line_search_max``.
    MULTIPLIER_MAX, PENALTY_MAX
        Some multiplier / penalty sits at ``multiplier_max`` / ``penalty_max``.
    INFEASIBLE
        Constraints not converged although some penalty reached ``penalty_max`` (this
        project's definition; GRAMPC's is similar in spirit).
    NONFINITE
        A NaN or inf arose inside the solve. The result's inputs are NaN (never a
        finite-looking input) and the workspace was cold-started for the next step.
    """

    NONE = 0
    GRADIENT_CONVERGED = 1
    CONSTRAINTS_CONVERGED = 2
    LINESEARCH_MIN = 4
    LINESEARCH_MAX = 8
    MULTIPLIER_MAX = 16
    PENALTY_MAX = 32
    INFEASIBLE = 64
    NONFINITE = 128


def _bounds(name: str, value) -> tuple[float, ...] | None:
    """None, or a non-empty sequence of numbers without NaN (±inf: unbounded) as a tuple."""
    if value is None:
        return None
    arr = finite_array(name, value, allow_inf=True, why="a sequence, or None")
    if arr.ndim != 1 or arr.size == 0:  # inline: any length >= 1 (the Solver checks nu)
        raise ValueError(f"{name}: expected a non-empty sequence of numbers or None, got "
                         f"{value!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class SolverOptions:
    """Options of :class:`mpic.solver.Solver`.

    Names follow GRAMPC (``MaxGradIter`` -> ``max_grad_iter``); defaults are GRAMPC's, except
    ``horizon`` and ``dt``, which have none. The input box lives here (``u_min``, ``u_max``,
    length nu, checked against the problem when the solver is built; ``None`` = unbounded).

    Parameters
    ----------
    horizon : float
        Prediction horizon T [s], > 0.
    dt : float
        MPC sampling time Δt [s], the shift between steps; 0 <= dt <= T.
    n_hor : int
        Number of grid points N >= 2 (grid step Δτ = T / (N - 1)).
    max_grad_iter, max_mult_iter : int
        Gradient iterations per multiplier iteration, multiplier iterations per step (>= 1).
        GRAMPC's defaults 2 and 1; the paper uses 4 and 1.
    shift_control : bool
        Shift u, the previous iterate/gradient and the path multipliers/penalties by dt at the
        start of every step (not on the first step after a reset or ``set_u``).
    integrator : Integrator
        State integrator (default Heun).
    line_search_type : LineSearchType
        Step-size rule (default explicit2).
    line_search_max, line_search_min, line_search_init : float
        Step-size bounds and the fallback/initial step (0 < min <= init <= max).
    line_search_adapt_abs_tol, line_search_adapt_factor : float
        Adaptive search: cost difference needed to move the interval, and its scale factor
        (> 1).
    line_search_interval_tol, line_search_interval_factor : float
        Adaptive search: relative edge zone (0..0.5) that triggers a move, and the half-width
        β of the trial interval [α(1-β), α, α(1+β)] (0 < β < 1). The fitted step counts as
        "at an edge" when it lies within ``interval_tol`` × (α3 − α1) of α1 or α3; the
        midpoint α then scales by ``adapt_factor`` (up) or its inverse (down) and persists
        across iterations and MPC steps (this project's reading of GRAMPC's rule).
    constraints_abs_tol : float
        Constraint tolerance ε (> 0).
    penalty_min, penalty_max : float
        Penalty bounds (0 < min <= max).
    penalty_increase_factor, penalty_decrease_factor, penalty_increase_threshold : float
        Penalty update factors (increase >= 1, 0 < decrease <= 1, threshold >= 0).
    multiplier_max, multiplier_damping_factor : float
        Multiplier bound (> 0) and damping ρ in [0, 1).
    aug_lag_update_gradient_rel_tol : float
        Multipliers are updated only when the gradient's relative change is below this.
    convergence_check : bool
        Stop the gradient (and multiplier) loop early on convergence (default off).
    convergence_gradient_rel_tol : float
        Relative change of u that counts as converged, η = max_i ‖u_i − u_prev,i‖ /
        max_i ‖u_i‖ (Euclidean norms over the inputs at each grid point).
    u_min, u_max : sequence of float or None
        Input box [input units]; entries may be +-inf.
    step_method : StepMethod
        The iteration (default GRAMPC's gradient step; see :class:`StepMethod`).
        ``GAUSS_NEWTON`` ignores the step-size rule and ``input_scale``; with it
        ``max_grad_iter`` counts Newton iterations (one forward and one adjoint pass each,
        as a gradient iteration, plus the linearisation).
    newton_relinearize : bool
        Gauss-Newton: rebuild the linearisation and Riccati factors at every iteration (else
        only when the model predicted the last step badly, see :class:`StepMethod`; in
        between only the gradient changes).
    newton_reuse_model : bool
        Gauss-Newton: start each step with the last step's linearisation and factors where
        there is one (see :class:`StepMethod`), rebuilding it only where it predicts badly.
    newton_max_backtrack : int
        Gauss-Newton: halvings of a step that increases the augmented cost, >= 0.
    newton_fd_step : float
        Gauss-Newton: relative forward-difference step of the linearisation, in (0, 1e-2].
    input_scale : sequence of float or None
        GRAMPC's input scaling (``ScaleProblem`` with ``uScale``): the gradient iteration runs
        in the scaled inputs ũ_j = u_j / s_j [input units / s_j], i.e. every step is
        u <- clip(u - α s² ∘ d) and the step-size rules (Barzilai-Borwein pairs, the fallback's
        box, the adaptive search) see ũ and its gradient s ∘ d. Length nu, finite, > 0;
        ``None`` (default) is GRAMPC's unscaled iteration, bit for bit. A diagonal
        preconditioner constant over the horizon: it helps where inputs of very different
        magnitude (or effect) share one step size. GRAMPC's uOffset, state and cost scaling
        are not offered: an offset does not change a gradient step, the states do not enter
        the iteration in u (exact arithmetic), and a cost factor changes the Barzilai-Borwein
        step only through its bounds, which ``line_search_min`` / ``line_search_max`` set.
    """

    horizon: float
    dt: float
    n_hor: int = 30
    max_grad_iter: int = 2
    max_mult_iter: int = 1
    shift_control: bool = True
    integrator: Integrator = Integrator.HEUN
    line_search_type: LineSearchType = LineSearchType.EXPLICIT2
    line_search_max: float = 0.75
    line_search_min: float = 1e-10
    line_search_init: float = 1e-4
    line_search_adapt_abs_tol: float = 1e-6
    line_search_adapt_factor: float = 1.5
    line_search_interval_tol: float = 0.1
    line_search_interval_factor: float = 0.85
    constraints_abs_tol: float = 1e-4
    penalty_min: float = 1.0
    penalty_max: float = 1e6
    penalty_increase_factor: float = 1.05
    penalty_decrease_factor: float = 0.95
    penalty_increase_threshold: float = 1.0
    multiplier_max: float = 1e6
    multiplier_damping_factor: float = 0.0
    aug_lag_update_gradient_rel_tol: float = 1e-2
    convergence_check: bool = False
    convergence_gradient_rel_tol: float = 1e-6
    u_min: tuple[float, ...] | None = None
    u_max: tuple[float, ...] | None = None
    input_scale: tuple[float, ...] | None = None
    step_method: StepMethod = StepMethod.GRADIENT
    newton_relinearize: bool = False
    newton_reuse_model: bool = True
    newton_max_backtrack: int = 4
    newton_fd_step: float = 1e-7

    def __post_init__(self) -> None:
        def num(name: str, **kw) -> float:
            return number(name, getattr(self, name), real_only=True, **kw)

        for name, lo in (("n_hor", 2), ("max_grad_iter", 1), ("max_mult_iter", 1),
                         ("newton_max_backtrack", 0)):
            object.__setattr__(self, name, integer(name, getattr(self, name), lo=lo))
        for name in ("shift_control", "convergence_check", "newton_relinearize",
                     "newton_reuse_model"):
            flag(name, getattr(self, name))
        for name, kind in (("integrator", Integrator), ("line_search_type", LineSearchType),
                           ("step_method", StepMethod)):
            if not isinstance(getattr(self, name), kind):  # inline: a type, not a value range
                raise ValueError(f"{name}: expected a {kind.__name__} member, got "
                                 f"{getattr(self, name)!r}")
        floats = [f for f in self.__dataclass_fields__ if f not in (
            "n_hor", "max_grad_iter", "max_mult_iter", "shift_control", "convergence_check",
            "integrator", "line_search_type", "u_min", "u_max", "input_scale", "step_method",
            "newton_relinearize", "newton_reuse_model", "newton_max_backtrack")]
        for name in floats:
            if name not in ("horizon", "dt"):  # their own ranges right below
                num(name)
        num("horizon", lo=0.0, lo_open=True, unit="s", why="the horizon T")
        num("dt", lo=0.0, hi=self.horizon, unit="s", why="at most the horizon")
        num("line_search_min", lo=0.0, lo_open=True, why="<= line_search_init")
        num("line_search_init", lo=self.line_search_min, hi=self.line_search_max,
            why="line_search_min <= line_search_init <= line_search_max")
        for name in ("line_search_adapt_abs_tol", "convergence_gradient_rel_tol",
                     "aug_lag_update_gradient_rel_tol", "penalty_increase_threshold"):
            num(name, lo=0.0)
        num("constraints_abs_tol", lo=0.0, lo_open=True)
        num("newton_fd_step", lo=0.0, lo_open=True, hi=1e-2)
        num("line_search_adapt_factor", lo=1.0, lo_open=True)
        num("line_search_interval_tol", lo=0.0, hi=0.5, hi_open=True)
        num("line_search_interval_factor", lo=0.0, lo_open=True, hi=1.0, hi_open=True)
        num("penalty_min", lo=0.0, lo_open=True, hi=self.penalty_max, why="<= penalty_max")
        num("penalty_increase_factor", lo=1.0)
        num("penalty_decrease_factor", lo=0.0, lo_open=True, hi=1.0)
        num("multiplier_max", lo=0.0, lo_open=True)
        num("multiplier_damping_factor", lo=0.0, hi=1.0, hi_open=True)
        object.__setattr__(self, "u_min", _bounds("u_min", self.u_min))
        object.__setattr__(self, "u_max", _bounds("u_max", self.u_max))
        scale = _bounds("input_scale", self.input_scale)
        if scale is not None:
            finite_array("input_scale", scale, positive=True, why="one per input")
        object.__setattr__(self, "input_scale", scale)
        if self.u_min is not None and self.u_max is not None:  # inline: cross-field
            if len(self.u_min) != len(self.u_max):
                raise ValueError(f"u_min, u_max: expected equal lengths, got {len(self.u_min)} "
                                 f"and {len(self.u_max)}")
            if any(lo > hi for lo, hi in zip(self.u_min, self.u_max)):
                raise ValueError(f"u_min: expected u_min <= u_max element-wise, got "
                                 f"u_min={self.u_min}, u_max={self.u_max}")

    @property
    def grid_step(self) -> float:
        """Grid step Δτ = T / (N - 1) [s]."""
        return self.horizon / (self.n_hor - 1)
