r"""Cost terms of the interaction OCP (20), each a small unit: residual, weight, products.

The cost is a sum of terms (Crocoddyl's composition, kept at generated-kernel speed: the
term list is unrolled into one compiled module per list, :mod:`mpic.ocp.assemble`). A term is
an instance of a :class:`Term` subclass that supplies

* its **stage** (:class:`Stage`: the running cost ``l`` or the terminal cost ``V``);
* its **constant data** (:meth:`Term.data`: the weights, written once into the OCP's constant
  data ``c``, :mod:`mpic.ocp.layout`);
* the **literal integer arguments** its kernels get (:meth:`Term.args`: state block, data
  offset in ``c`` and reference offset in the grid row ``p`` -- compile-time constants of the
  generated module, so the compiler can fold them);
* three numba kernels with fixed signatures (output first, then the solver's arguments but
  ``ci``, then the literal integers)::

      cost(t, x, u, p, c, w, *args) -> float          the term's value
      grad_x(out, t, x, u, p, c, w, *args)            out += ∂cost/∂x   (nx,)
      grad_u(out, t, x, u, p, c, w, *args)            out += ∂cost/∂u   (nu,); None: no u

  A terminal term's kernels get ``u = x`` (they must not read it).

A term that couples neighbouring grid points cannot be a pointwise kernel: :class:`InputRate`
(the command's acceleration) is evaluated by the solver itself (:mod:`mpic.solver.input_rate`);
such a term has no kernels and supplies :meth:`Term.input_rate` instead, which the assembler
hands to the solver's problem.

Adding a term is one new unit (a subclass with its kernels) and one line where the task is set
up (``InteractionOCP(..., terms=[...])``); :func:`mpic.ocp.assemble.cost_functions` builds
``l, dldx, dldu, V, dVdx`` from the list, and the OCP tests run the derivative checker over
every term they build.

Weights and frames
------------------
A weight is a symmetric positive semi-definite matrix ``W`` with ``‖e‖²_W = ½ eᵀ W e``. The
tracking terms of the pose and the wrench take a 6×6 weight *in a named frame*: ``frame`` a
rotation ``R_world_task`` (3, 3) whose columns are the task axes in world coordinates (e.g. the
contact's task frame: z along the surface's outward normal), or None for the world frame. The
weight acts on the error expressed in that frame, ``e_task = blockdiag(R, R)ᵀ e``, i.e. on the
world error with ``W_world = blockdiag(R, R) W blockdiag(R, R)ᵀ``, computed once here, so the
compiled kernels see one full 6×6 matrix. For a diagonal world weight the full product adds only
exact zeros: the results are bit-identical to a diagonal implementation.

Contact-switched weight: the pose term's ``W_free`` applies only out of contact, scaled by
``1 - s`` with ``s`` the geometric contact indicator that ``f`` stores in the scratch row (see
:mod:`mpic.ocp.model`): a hybrid force/motion selection switched by the environment model (17).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numba import njit

from mpic._checks import finite_array, rotation_matrix
from mpic.ocp import layout as L

__all__ = ["Stage", "Term", "JointTracking", "PoseTracking", "WrenchTracking", "InputPenalty",
           "InputRate", "weight_matrix", "frame_weight", "W_MAX"]

#: Kernel options of every term (and of the generated cost functions).
KERNEL_OPTIONS = {"cache": True, "fastmath": False, "error_model": "numpy", "_nrt": False}
_INLINE = {"inline": "always", **KERNEL_OPTIONS}

#: Largest cost weight accepted (any entry). Only the weights' ratios shape the optimum, so any
#: weighting scales into [0, W_MAX]; the absolute scale matters to the solver: the gradient grows
#: with the weights while the step-size rule cannot step below ``SolverOptions.line_search_min``
#: (1e-10), so too large weights make every gradient step overshoot to the input box. Measured
#: (closed loop, Table I options): a force weight of 1e6 tracks in the foam, rigid-table and
#: chalk runs, 1e7 breaks the chalk run (331 mm off the path, 124 N) and degrades the rigid one,
#: 1e8 loses the foam contact; scaling all weights of the foam run by 1e8 degrades it, by 1e10 it
#: never touches -- and with line_search_min = 1e-30 the same weights times 1e20 track exactly,
#: so the limit is the step-size bound, not the float range. 1e6 is 10x the largest weight of the
#: paper's scenarios (w_p_free = 1e5).
W_MAX = 1e6


class Stage(enum.Enum):
    """Where a term enters the cost: the running cost ``l`` or the terminal cost ``V``."""

    RUNNING = "running"
    TERMINAL = "terminal"


# ---------------------------------------------------------------------------------------------
# weights
# ---------------------------------------------------------------------------------------------
def weight_matrix(name: str, value, dim: int) -> np.ndarray:
    """A weight as a (dim, dim) symmetric PSD matrix from a scalar (broadcast), a diagonal
    (dim,) or a full (dim, dim) matrix; every entry finite with |entry| <= :data:`W_MAX`.

    Raises ValueError naming ``name``, the expectation and the value."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(dim, float(arr))
    if arr.shape == (dim,):
        arr = np.diag(arr)
    if arr.shape != (dim, dim):
        raise ValueError(f"{name}: expected a scalar, shape ({dim},) or ({dim}, {dim}), "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > W_MAX):
        raise ValueError(f"{name}: expected finite weights in [0, {W_MAX:g}] (only the ratios "
                         f"of the weights matter, see W_MAX), got {arr.tolist()!r}")
    if np.any(np.abs(arr - arr.T) > 1e-12 * max(1.0, float(np.abs(arr).max()))):
        raise ValueError(f"{name}: expected a symmetric weight matrix, got {arr.tolist()!r}")
    if np.any(np.diag(arr) < 0) or np.linalg.eigvalsh(arr).min() < -1e-9 * max(
            1.0, float(np.abs(arr).max())):
        raise ValueError(f"{name}: expected a positive semi-definite weight (finite values in "
                         f"[0, {W_MAX:g}]), got {arr.tolist()!r}")
    out = np.ascontiguousarray(arr)
    out.setflags(write=False)
    return out


def _rotation(name: str, R) -> np.ndarray:
    return rotation_matrix(name, R, tol=1e-9)


def frame_weight(W: np.ndarray, frame) -> np.ndarray:
    """The 6×6 weight ``W`` of a (linear, angular) error in the task frame ``frame``
    (``R_world_task`` (3, 3), None: world) as the weight of the world-frame error:
    ``blockdiag(R, R) W blockdiag(R, R)ᵀ``. None returns ``W`` itself (no rounding)."""
    if frame is None:
        return W
    R = _rotation("frame", frame)
    B = np.zeros((6, 6))
    B[:3, :3] = R
    B[3:, 3:] = R
    out = B @ W @ B.T
    out = 0.5 * (out + out.T)  # exactly symmetric
    out.setflags(write=False)
    return out


# ---------------------------------------------------------------------------------------------
# the term interface
# ---------------------------------------------------------------------------------------------
class Term:
    """A cost term (see the module docstring). Subclasses set the class attributes ``cost``,
    ``grad_x`` and ``grad_u`` (numba dispatchers; ``grad_u`` None if the term has no u) and
    implement :meth:`data` and :meth:`args`; instances carry ``name`` and ``stage``."""

    name: str = "term"
    stage: Stage = Stage.RUNNING
    cost = None
    grad_x = None
    grad_u = None
    #: True for a term the solver evaluates itself (no kernels; :meth:`input_rate`).
    solver_level = False

    def input_rate(self, lay: L.OcpLayout) -> tuple[np.ndarray, np.ndarray]:
        """A solver-level term's input-rate weights and free band, each (nu,)
        (:mod:`mpic.solver.input_rate`)."""
        raise NotImplementedError  # pragma: no cover - interface

    def data(self, lay: L.OcpLayout) -> np.ndarray:
        """The term's constant data (1-D float64), written once into the constant data ``c``."""
        raise NotImplementedError  # pragma: no cover - interface

    def args(self, lay: L.OcpLayout, offset: int) -> tuple[int, ...]:
        """The literal integer arguments of the kernels, ``offset`` the start of the term's
        data in the constant data ``c``."""
        raise NotImplementedError  # pragma: no cover - interface

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, {self.stage.value})"


# ---------------------------------------------------------------------------------------------
# kernels: a diagonal quadratic in a state block, a full 6x6 one, the pose's with W_free, u's
# ---------------------------------------------------------------------------------------------
@njit(**_INLINE)
def _diag_cost(t, x, u, p, c, w, b, m, oref, ow):
    """½ Σ_i W_i (x[b+i] - ref_i)²."""
    acc = 0.0
    for i in range(m):
        e = x[b + i] - p[oref + i]
        acc += c[ow + i] * e * e
    return 0.5 * acc


@njit(**_INLINE)
def _diag_grad_x(out, t, x, u, p, c, w, b, m, oref, ow):
    for i in range(m):
        out[b + i] += c[ow + i] * (x[b + i] - p[oref + i])


@njit(**_INLINE)
def _err6(x, p, b, oref):
    """The residual ``x[b:b+6] - ref`` (reference at ``p[oref]``) as six scalars."""
    return (x[b] - p[oref], x[b + 1] - p[oref + 1], x[b + 2] - p[oref + 2],
            x[b + 3] - p[oref + 3], x[b + 4] - p[oref + 4], x[b + 5] - p[oref + 5])


@njit(**_INLINE)
def _row6(c, o, e0, e1, e2, e3, e4, e5):
    """Row ``k`` of ``W e`` for a row-major 6x6 ``W`` whose row starts at ``c[o]``, summed in
    column order (the order the cost's bit-identity rests on)."""
    r = 0.0
    r += c[o] * e0
    r += c[o + 1] * e1
    r += c[o + 2] * e2
    r += c[o + 3] * e3
    r += c[o + 4] * e4
    r += c[o + 5] * e5
    return r


@njit(**_INLINE)
def _row6_free(c, o, of, free, e0, e1, e2, e3, e4, e5):
    """Row of ``(W + free W_free) e``, rows at ``c[o]`` and ``c[of]`` (see :func:`_row6`)."""
    r = 0.0
    r += (c[o] + free * c[of]) * e0
    r += (c[o + 1] + free * c[of + 1]) * e1
    r += (c[o + 2] + free * c[of + 2]) * e2
    r += (c[o + 3] + free * c[of + 3]) * e3
    r += (c[o + 4] + free * c[of + 4]) * e4
    r += (c[o + 5] + free * c[of + 5]) * e5
    return r


@njit(**_INLINE)
def _full6_cost(t, x, u, p, c, w, b, oref, ow):
    """½ eᵀ W e with e = x[b:b+6] - ref and a full 6x6 W (row-major at ow)."""
    e0, e1, e2, e3, e4, e5 = _err6(x, p, b, oref)
    acc = 0.0
    for k in range(6):
        o = ow + 6 * k
        r = _row6(c, o, e0, e1, e2, e3, e4, e5)
        acc += r * (x[b + k] - p[oref + k])
    return 0.5 * acc


@njit(**_INLINE)
def _full6_grad_x(out, t, x, u, p, c, w, b, oref, ow):
    e0, e1, e2, e3, e4, e5 = _err6(x, p, b, oref)
    for k in range(6):
        o = ow + 6 * k
        r = _row6(c, o, e0, e1, e2, e3, e4, e5)
        out[b + k] += r


@njit(**_INLINE)
def _pose_cost(t, x, u, p, c, w, b, oref, ow, owf, ws):
    """½ eᵀ (W + (1 - s) W_free) e, s = w[ws] the contact indicator stored by f."""
    free = 1.0 - w[ws]
    e0, e1, e2, e3, e4, e5 = _err6(x, p, b, oref)
    acc = 0.0
    for k in range(6):
        o = ow + 6 * k
        of = owf + 6 * k
        r = _row6_free(c, o, of, free, e0, e1, e2, e3, e4, e5)
        acc += r * (x[b + k] - p[oref + k])
    return 0.5 * acc


@njit(**_INLINE)
def _pose_grad_x(out, t, x, u, p, c, w, b, oref, ow, owf, ws):
    """∂/∂x of :func:`_pose_cost`: (W + (1 - s) W_free) e, and -ds/dp ½ eᵀ W_free e on the
    position (ds/dp stored by f after s)."""
    free = 1.0 - w[ws]
    e0, e1, e2, e3, e4, e5 = _err6(x, p, b, oref)
    half = 0.0
    for k in range(6):
        o = ow + 6 * k
        of = owf + 6 * k
        r = _row6_free(c, o, of, free, e0, e1, e2, e3, e4, e5)
        out[b + k] += r
        rf = _row6(c, of, e0, e1, e2, e3, e4, e5)
        half += 0.5 * rf * (x[b + k] - p[oref + k])
    # d(1 - s)/dp_t = -ds/dp_t
    for k in range(3):
        out[b + k] -= w[ws + 1 + k] * half


@njit(**_INLINE)
def _diag_free_cost(t, x, u, p, c, w, b, oref, ow, owf, ws):
    """½ Σ_k (W_k + (1 - s) W_free,k) e_k², the diagonal case of :func:`_pose_cost`."""
    free = 1.0 - w[ws]
    acc = 0.0
    for k in range(6):
        e = x[b + k] - p[oref + k]
        acc += (c[ow + k] + free * c[owf + k]) * e * e
    return 0.5 * acc


@njit(**_INLINE)
def _diag_free_grad_x(out, t, x, u, p, c, w, b, oref, ow, owf, ws):
    free = 1.0 - w[ws]
    half = 0.0
    for k in range(6):
        e = x[b + k] - p[oref + k]
        out[b + k] += (c[ow + k] + free * c[owf + k]) * e
        half += 0.5 * c[owf + k] * e * e
    for k in range(3):
        out[b + k] -= w[ws + 1 + k] * half


@njit(**_INLINE)
def _input_cost(t, x, u, p, c, w, m, ow):
    """½ Σ_i W_i u_i²."""
    acc = 0.0
    for i in range(m):
        acc += c[ow + i] * u[i] * u[i]
    return 0.5 * acc


@njit(**_INLINE)
def _input_grad_x(out, t, x, u, p, c, w, m, ow):
    return


@njit(**_INLINE)
def _input_grad_u(out, t, x, u, p, c, w, m, ow):
    for i in range(m):
        out[i] += c[ow + i] * u[i]


# ---------------------------------------------------------------------------------------------
# the terms
# ---------------------------------------------------------------------------------------------
def _input_stage(term: Term) -> None:
    """ValueError unless an input term is a running term (the terminal cost has no input)."""
    if term.stage is not Stage.RUNNING:
        raise ValueError(f"{term.name}.stage: expected Stage.RUNNING (the terminal cost has no "
                         f"input), got {term.stage!r}")


def _diagonal(name: str, value, dim: int) -> np.ndarray:
    W = weight_matrix(name, value, dim)
    if np.any(np.diag(np.diag(W)) != W):
        raise ValueError(f"{name}: expected a diagonal weight (one value per joint), "
                         f"got {W.tolist()!r}")
    return np.diag(W).copy()


@dataclass(frozen=True, repr=False, eq=False)
class JointTracking(Term):
    """½ Σ W_i (q_i - q_ref,i)², W (n,) [1/rad²] diagonal; q_ref the per-grid joint reference."""

    weight: object
    stage: Stage = Stage.RUNNING
    name: str = "joint"

    cost = _diag_cost
    grad_x = _diag_grad_x

    def data(self, lay):
        return _diagonal(f"{self.name}.weight", self.weight, lay.n)

    def args(self, lay, offset):
        return (lay.q.start, lay.n, L.G_Q_REF, offset)


def _is_diagonal(*W: np.ndarray) -> bool:
    return all(not np.any(np.diag(np.diag(M)) != M) for M in W)


@dataclass(frozen=True, repr=False, eq=False)
class WrenchTracking(Term):
    """½ eᵀ W e, e = F_ext - F_ref (6,) [N, N*m]; W 6×6 [1/N², 1/(N*m)²] (scalar, diagonal or
    full) in the frame ``frame`` (``R_world_task`` (3, 3); None: world). A diagonal world
    weight gets the diagonal kernel (6 products), any other the full one (36)."""

    weight: object
    frame: object = None
    stage: Stage = Stage.RUNNING
    name: str = "wrench"

    def __post_init__(self):
        W = frame_weight(weight_matrix(f"{self.name}.weight", self.weight, 6), self.frame)
        object.__setattr__(self, "_W", W)
        object.__setattr__(self, "_diag", self.frame is None and _is_diagonal(W))

    @property
    def cost(self):
        return _diag_cost if self._diag else _full6_cost

    @property
    def grad_x(self):
        return _diag_grad_x if self._diag else _full6_grad_x

    def data(self, lay):
        return np.diag(self._W).copy() if self._diag else self._W.reshape(-1)

    def args(self, lay, offset):
        ref = L.G_F_REF
        return (lay.F.start, 6, ref, offset) if self._diag else (lay.F.start, ref, offset)


@dataclass(frozen=True, repr=False, eq=False)
class PoseTracking(Term):
    """½ eᵀ (W + (1 - s) W_free) e, e = pose - pose_ref (6,) [m, rad] (position; orientation as
    the rotation vector relative to the step's anchor); W, W_free 6×6 [1/m², 1/rad²] in the
    frame ``frame`` (``R_world_task``; None: world). ``free`` (W_free) applies only out of
    contact, scaled by 1 - s (running terms only). Diagonal world weights get the diagonal
    kernels, any other the full ones."""

    weight: object
    free: object = 0.0
    frame: object = None
    stage: Stage = Stage.RUNNING
    name: str = "pose"

    def __post_init__(self):
        if self.stage is Stage.TERMINAL and np.any(np.asarray(self.free, dtype=float) != 0):
            raise ValueError(f"{self.name}.free: expected 0 for a terminal pose term (the "
                             f"contact-switched weight is a running weight), got {self.free!r}")
        W = frame_weight(weight_matrix(f"{self.name}.weight", self.weight, 6), self.frame)
        Wf = frame_weight(weight_matrix(f"{self.name}.free", self.free, 6), self.frame)
        object.__setattr__(self, "_W", W)
        object.__setattr__(self, "_Wf", Wf)
        object.__setattr__(self, "_diag", self.frame is None and _is_diagonal(W, Wf))
        # a terminal term has no contact-switched weight: the plain quadratic
        object.__setattr__(self, "_plain", self.stage is Stage.TERMINAL)

    @property
    def cost(self):
        if self._plain:
            return _diag_cost if self._diag else _full6_cost
        return _diag_free_cost if self._diag else _pose_cost

    @property
    def grad_x(self):
        if self._plain:
            return _diag_grad_x if self._diag else _full6_grad_x
        return _diag_free_grad_x if self._diag else _pose_grad_x

    def data(self, lay):
        if self._diag:
            parts = [np.diag(self._W)] if self._plain else [np.diag(self._W), np.diag(self._Wf)]
        else:
            parts = [self._W.reshape(-1)] if self._plain else [self._W.reshape(-1),
                                                               self._Wf.reshape(-1)]
        return np.concatenate(parts)

    def args(self, lay, offset):
        b, ref = lay.p.start, L.G_P_REF
        if self._plain:
            return (b, 6, ref, offset) if self._diag else (b, ref, offset)
        return (b, ref, offset, offset + (6 if self._diag else 36), lay.w_s)


@dataclass(frozen=True, repr=False, eq=False)
class InputPenalty(Term):
    """½ Σ W_i u_i², W (n,) [s²/rad²] diagonal: the control effort on u = dq_d/dt."""

    weight: object
    stage: Stage = Stage.RUNNING
    name: str = "input"

    cost = _input_cost
    grad_x = _input_grad_x
    grad_u = _input_grad_u

    def __post_init__(self):
        _input_stage(self)

    def data(self, lay):
        return _diagonal(f"{self.name}.weight", self.weight, lay.n)

    def args(self, lay, offset):
        return (lay.n, offset)


@dataclass(frozen=True, repr=False, eq=False)
class InputRate(Term):
    """½ Σ_i W_i ∫ e_i² dt over the horizon and the step from the last applied input, e_i the
    part of du_i/dt beyond ``free`` (n,) [rad/s²] (0: the whole rate; > 0: a soft bound
    |du_i/dt| <= free_i), W (n,) [s³/rad²] diagonal: the command's acceleration [rad/s²] on
    u = dq_d/dt, what the 1 kHz command stream has to follow. The solver evaluates it (it
    couples neighbouring grid points, :mod:`mpic.solver.input_rate`): no kernels, no parameter
    data."""

    weight: object
    free: object = 0.0
    stage: Stage = Stage.RUNNING
    name: str = "input_rate"

    solver_level = True

    def __post_init__(self):
        _input_stage(self)

    def data(self, lay):
        return np.zeros(0)

    def args(self, lay, offset):
        return ()

    def input_rate(self, lay):
        return (_diagonal(f"{self.name}.weight", self.weight, lay.n),
                free_band(f"{self.name}.free", self.free, lay.n))


def free_band(name: str, value, dim: int) -> np.ndarray:
    """The input-rate cost's free band (dim,) [rad/s²]: a scalar (every joint) or one finite
    value >= 0 per joint (a rate bound, not a weight)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number or {dim} numbers [rad/s^2], got "
                         f"{value!r}") from None
    if arr.ndim == 0:
        arr = np.full(dim, arr)
    if arr.shape != (dim,):
        raise ValueError(f"{name}: expected a number or shape ({dim},) [rad/s^2], got shape "
                         f"{arr.shape}")
    return finite_array(name, arr, (dim,), nonnegative=True, unit="rad/s^2").copy()
