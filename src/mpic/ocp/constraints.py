r"""Constraint terms of the interaction OCP (21)-(22): linear inequalities on the state.

Every constraint term contributes *rows* ``h_k = aₖ · x[sₖ : sₖ + mₖ] - cₖ <= 0`` (``mₖ`` <= 6
coefficients on consecutive state entries): a joint box (21a) is one row per finite bound
(``±q_i <= ±bound``), a workspace half-space (22a) one row on the position with the plane's
normal as coefficients (any normal), a wrench bound in a task frame (22b) one row per finite
bound on a task-frame component (``±R[:, j] · f <= ±bound``). The rows are data, not code: the
compiled ``h`` and ``dhdx_vec`` (:mod:`mpic.ocp.model`) loop over the first ``nh_active`` of
a fixed number of rows (:data:`mpic.ocp.layout.box_rows` plus :data:`mpic.ocp.layout.
N_EXTRA_ROWS`), so changing, adding or removing a bound never recompiles the solver.

Adding a constraint is one new unit (a :class:`ConstraintTerm` with :meth:`~ConstraintTerm.
rows`) and one line where the task is set up (``InteractionOCP(..., terms=[...])``).

The input box ``u_min <= u <= u_max`` is a constraint term too (:class:`InputBox`), set up
with the others (:class:`~mpic.ocp.problem.Constraints`' ``|u| <= u_max`` is one, and more in
``terms`` tighten it), but it has no rows: it assembles into the solver's projection bounds
(:func:`input_box`, ``SolverOptions.u_min`` / ``u_max``: GRAMPC's umin / umax), which keep
every iterate inside the box, not only the converged one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpic._checks import finite_array, rotation_matrix
from mpic.ocp import layout as L
from mpic.so3 import unit_normal

__all__ = ["Row", "ConstraintTerm", "StateBox", "JointBox", "PoseBox", "WrenchBox",
           "HalfSpace", "InputBox", "input_box"]


@dataclass(frozen=True)
class Row:
    """One inequality ``coeffs · x[start : start + len(coeffs)] - bound <= 0`` (1-6
    coefficients), with a readable ``label`` (e.g. ``'q[3] <= -0.1198'``)."""

    start: int
    coeffs: tuple[float, ...]
    bound: float
    label: str


class ConstraintTerm:
    """A constraint term: :meth:`rows` lists its rows for a layout (none for an unbounded one)."""

    name: str = "constraint"

    def rows(self, lay: L.OcpLayout) -> list[Row]:
        raise NotImplementedError  # pragma: no cover - interface


def _fmt(v: float) -> str:
    return f"{v:.6g}"


def bound_vector(name: str, value, dim: int, default: float) -> np.ndarray:
    """Bounds (dim,) from None (``default`` everywhere), a scalar (broadcast) or a (dim,)
    array; ±inf = no bound, NaN rejected naming ``name``."""
    if value is None:
        return np.full(dim, default)
    arr = finite_array(name, value, allow_inf=True, why="+-inf: no bound")
    if arr.ndim == 0:
        arr = np.full(dim, float(arr))
    return finite_array(name, arr, (dim,), allow_inf=True, why="+-inf: no bound")


def box_bounds(name: str, lower: tuple[str, object], upper: tuple[str, object], dim: int,
               unit: str = "") -> tuple[np.ndarray, np.ndarray]:
    """A box's ``(lower, upper)`` (dim,) bounds from its two ``(field name, value)`` pairs
    (:func:`bound_vector`: None, a scalar or (dim,); ±inf: no bound), checked: no infinite
    bound on the wrong side, lower <= upper; errors name ``name.field[i]`` and ``unit``."""
    u = f" {unit}" if unit else ""
    (lo_name, lo), (hi_name, hi) = lower, upper
    lo = bound_vector(f"{name}.{lo_name}", lo, dim, -np.inf)
    hi = bound_vector(f"{name}.{hi_name}", hi, dim, np.inf)
    for which, arr, wrong in ((lo_name, lo, np.inf), (hi_name, hi, -np.inf)):
        bad = np.flatnonzero(arr == wrong)
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"{name}.{which}[{i}]: expected a finite bound or {-wrong} (no "
                             f"bound){u}, got {wrong}")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{name}: expected {lo_name} <= {hi_name}, got {lo_name}[{i}] = "
                         f"{lo[i]:.6g} > {hi_name}[{i}] = {hi[i]:.6g}{u}")
    return lo, hi


@dataclass(frozen=True, eq=False)
class StateBox(ConstraintTerm):
    """``lower <= Rᵀ x[block] <= upper`` componentwise on a state block of 6 (or n) entries;
    ``frame`` ``R_world_task`` (3, 3) for the pose or wrench blocks (its linear and angular
    halves alike; None: world). ±inf: no bound (no row). Rows: for each component the upper
    bound, then the lower one."""

    block: str  # "q", "p" or "F"
    lower: object = None
    upper: object = None
    frame: object = None
    name: str = "box"

    def rows(self, lay):
        sl = {"q": lay.q, "p": lay.p, "F": lay.F}.get(self.block)
        if sl is None:
            raise ValueError(f"{self.name}.block: expected 'q', 'p' or 'F', got {self.block!r}")
        dim = sl.stop - sl.start
        lo, hi = box_bounds(self.name, ("lower", self.lower), ("upper", self.upper), dim)
        R = None
        if self.frame is not None:
            if self.block == "q":
                raise ValueError(f"{self.name}.frame: expected None for the joint block, got "
                                 f"{self.frame!r}")
            R = rotation_matrix(f"{self.name}.frame", self.frame, tol=1e-9)  # R_world_task
        out = []
        tag = f"{self.block}_task" if R is not None else self.block
        for j in range(dim):
            if R is None:
                start, axis = sl.start + j, (1.0,)
            else:  # the task-frame component j of the linear (j < 3) or angular half
                half = 0 if j < 3 else 3
                start, axis = sl.start + half, tuple(float(v) for v in R[:, j - half])
            for sgn, b in ((1.0, float(hi[j])), (-1.0, float(lo[j]))):
                if np.isfinite(b):
                    out.append(Row(start, tuple(sgn * a for a in axis), sgn * b,
                                   f"{tag}[{j}] {'<=' if sgn > 0 else '>='} {_fmt(b)}"))
        return out


def JointBox(q_min=None, q_max=None, name: str = "joint_box") -> StateBox:
    """Joint limits (21a): ``q_min <= q <= q_max`` [rad]."""
    return StateBox("q", q_min, q_max, None, name)


def PoseBox(p_min=None, p_max=None, frame=None, name: str = "workspace_box") -> StateBox:
    """Workspace box (22a) on the pose state [m, rad], in the world or a task ``frame``."""
    return StateBox("p", p_min, p_max, frame, name)


def WrenchBox(F_min=None, F_max=None, frame=None, name: str = "wrench_box") -> StateBox:
    """Wrench bounds (22b) [N, N*m], in the world or a task ``frame`` (e.g. the contact's:
    the normal force bounded, the tangential ones free)."""
    return StateBox("F", F_min, F_max, frame, name)


@dataclass(frozen=True, eq=False)
class HalfSpace(ConstraintTerm):
    """Workspace half-space: the tool position stays on the inner side of the plane through
    ``point`` (3,) [m] with outward ``normal`` (3,): ``normal · (p - point) <= 0`` (any
    normal; normalised here)."""

    point: object
    normal: object
    name: str = "half_space"

    def rows(self, lay):
        c = finite_array(f"{self.name}.point", self.point, (3,), unit="m")
        n = unit_normal(f"{self.name}.normal", self.normal)
        return [Row(lay.p.start, tuple(float(v) for v in n), float(n @ c),
                    f"{self.name}: n.p <= {_fmt(float(n @ c))} (n = {np.round(n, 4).tolist()})")]


@dataclass(frozen=True, eq=False)
class InputBox(ConstraintTerm):
    """The input box ``u_min <= u <= u_max`` on u = q̇_d [rad/s] (a scalar or (n,) each; ±inf:
    that side unbounded, until another box bounds it). No rows of ``h``: the solver projects
    the input onto it (:func:`input_box` intersects every InputBox of a problem into
    ``SolverOptions.u_min`` / ``u_max``)."""

    u_min: object = None
    u_max: object = None
    name: str = "input_box"

    def rows(self, lay):
        self.limits(lay.n)  # checked where the other terms are
        return []

    def limits(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The box as ``(lower, upper)`` (n,) arrays [rad/s], checked: no NaN, lower <= upper,
        no infinite bound on the wrong side."""
        return box_bounds(self.name, ("u_min", self.u_min), ("u_max", self.u_max), n, "rad/s")


def input_box(terms, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The intersection of the :class:`InputBox` terms among ``terms`` as ``(u_min, u_max)``
    (n,) [rad/s], the solver's projection bounds; ValueError if it is empty or unbounded (the
    projection needs a finite box: the step size rules scale with it)."""
    lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
    names = []
    for t in terms:
        if isinstance(t, InputBox):
            a, b = t.limits(n)
            lo, hi = np.maximum(lo, a), np.minimum(hi, b)
            names.append(t.name)
    if not names:
        raise ValueError("constraints: expected an InputBox (the solver's input projection), "
                         "got none")
    bad = np.flatnonzero(~(np.isfinite(lo) & np.isfinite(hi)) | (lo > hi))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{', '.join(names)}: expected a finite, non-empty input box, got "
                         f"[{lo[i]:.6g}, {hi[i]:.6g}] rad/s for u[{i}]")
    return lo, hi


def row_data(rows: list[Row], nh: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows as constant data (:mod:`mpic.ocp.layout`): the floats (nh * ROW_SIZE,), per
    row ``bound, a_0 .. a_5``, and the integers (2 nh,), per row its first state index and
    coefficient count; rows past ``len(rows)`` zero (masked)."""
    if len(rows) > nh:
        raise ValueError(f"constraints: expected at most {nh} rows (the box rows plus "
                         f"{L.N_EXTRA_ROWS} more), got {len(rows)}")
    out = np.zeros((nh, L.ROW_SIZE))
    idx = np.zeros((nh, 2), dtype=np.int64)
    for k, r in enumerate(rows):
        m = len(r.coeffs)
        if not 1 <= m <= 6:
            raise ValueError(f"{r.label}: expected 1-6 coefficients, got {m}")
        idx[k] = r.start, m
        out[k, 0] = r.bound
        out[k, 1 : 1 + m] = r.coeffs
    return out.reshape(-1), idx.reshape(-1)
