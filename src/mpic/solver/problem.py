"""The optimal control problem as a set of numba-compiled kernels with fixed signatures.

Every kernel writes its output first; ``t`` is the time [s], ``x`` (nx,) the state, ``u`` (nu,)
the input, ``p`` (np,) the parameter row of the current grid point (what varies along the
horizon, e.g. references), ``c`` (nc,) float64 and ``ci`` (nci,) int64 the problem's constant
data (the same at every grid point: :attr:`Problem.constants`, :attr:`Problem.int_constants`),
``w`` (nw,) a scratch row owned by the solver, ``vec`` the vector multiplied by a transposed
Jacobian::

    f(out, t, x, u, p, c, ci, w)                 out (nx,) = f(x, u, t)
    dfdx_vec(out, t, x, u, p, c, ci, w, vec)     out (nx,) = (∂f/∂x)ᵀ vec,  vec (nx,)
    dfdu_vec(out, t, x, u, p, c, ci, w, vec)     out (nu,) = (∂f/∂u)ᵀ vec,  vec (nx,)
    l(t, x, u, p, c, ci, w) -> float             integral cost
    dldx(out, t, x, u, p, c, ci, w)              out (nx,)
    dldu(out, t, x, u, p, c, ci, w)              out (nu,)
    V(t, x, p, c, ci, w) -> float                terminal cost
    dVdx(out, t, x, p, c, ci, w)                 out (nx,)
    g(out, t, x, u, p, c, ci, w)                 out (ng,)  equality path constraints g = 0
    dgdx_vec(out, t, x, u, p, c, ci, w, vec)     out (nx,) = (∂g/∂x)ᵀ vec,  vec (ng,)
    dgdu_vec(out, t, x, u, p, c, ci, w, vec)     out (nu,) = (∂g/∂u)ᵀ vec
    h, dhdx_vec, dhdu_vec                        as g, for inequalities h <= 0 (nh)
    gT(out, t, x, p, c, ci, w)                   out (ngT,) terminal equalities
    dgTdx_vec(out, t, x, p, c, ci, w, vec)       out (nx,) = (∂gT/∂x)ᵀ vec
    hT, dhTdx_vec                                as gT, for terminal inequalities (nhT)

Constant data (GRAMPC's ``userparam``, acados' ``p_global``) is given once, with the problem
(:class:`Problem` ``constants``, ``int_constants``), and held by reference: the solver passes
those very arrays to every call, so a caller that changes a constant between MPC steps (the
interaction OCP's equivalent stiffness) writes it in place, once, instead of into every grid
row.

Scratch contract
----------------
In every forward pass, at grid point i, the solver calls ``f(out, t_i, x_i, u_i, p_i, w_i)``
first, with that grid point's scratch row ``w_i``. Every other function evaluated at the same
(t_i, x_i, u_i) before x_i or u_i change -- l, g, h, the products in the adjoint and gradient,
and the terminal functions (at i = N - 1, with ``w_{N-1}``) -- receives the same ``w_i`` and may
read what f cached there. Integrator stages that are not grid states (Heun's predictor, RK4's
stages) are evaluated with their own per-stage rows: f is called first there too, and the
adjoint's products at that stage (which the exact discrete adjoint needs) get the same row.
Line-search trial rollouts use one separate temporary row (f first, then l, g, h at the same
point), so they never corrupt any ``w_i``. Functions must not write ``w`` except f.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from typing import Any

import numba as nb
import numpy as np

__all__ = ["Problem", "FUNCTION_NAMES", "SIGNATURES"]

_PATH = ("out", "t", "x", "u", "p", "c", "ci", "w")
_TERMINAL = ("out", "t", "x", "p", "c", "ci", "w")

#: The positional arguments the solver passes to each function (the table above), in order.
SIGNATURES: dict[str, tuple[str, ...]] = {
    "f": _PATH, "dfdx_vec": _PATH + ("vec",), "dfdu_vec": _PATH + ("vec",),
    "l": _PATH[1:], "dldx": _PATH, "dldu": _PATH,
    "V": _TERMINAL[1:], "dVdx": _TERMINAL,
    "g": _PATH, "dgdx_vec": _PATH + ("vec",), "dgdu_vec": _PATH + ("vec",),
    "h": _PATH, "dhdx_vec": _PATH + ("vec",), "dhdu_vec": _PATH + ("vec",),
    "gT": _TERMINAL, "dgTdx_vec": _TERMINAL + ("vec",),
    "hT": _TERMINAL, "dhTdx_vec": _TERMINAL + ("vec",),
}

FUNCTION_NAMES: tuple[str, ...] = tuple(SIGNATURES)


@nb.njit(cache=True)
def zero_path(out, t, x, u, p, c, ci, w):
    """No-op path function (absent constraint): out = 0."""
    out[:] = 0.0


@nb.njit(cache=True)
def zero_path_vec(out, t, x, u, p, c, ci, w, vec):
    """No-op path product: out = 0."""
    out[:] = 0.0


@nb.njit(cache=True)
def zero_terminal(out, t, x, p, c, ci, w):
    """No-op terminal function: out = 0."""
    out[:] = 0.0


@nb.njit(cache=True)
def zero_terminal_vec(out, t, x, p, c, ci, w, vec):
    """No-op terminal product: out = 0."""
    out[:] = 0.0


@nb.njit(cache=True)
def zero_terminal_cost(t, x, p, c, ci, w):
    """No terminal cost: V = 0."""
    return 0.0


def _is_dispatcher(obj: Any) -> bool:
    return hasattr(obj, "py_func") and hasattr(obj, "signatures")


def _check_signature(name: str, disp: Any) -> None:
    """ValueError unless ``disp`` can be called with the positional arguments of ``name``
    (names are free; further arguments need defaults; no ``*args``)."""
    py = disp.py_func
    expected = SIGNATURES[name]
    params = list(inspect.signature(py).parameters.values())
    positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    ok = (len(positional) >= len(expected)
          and not any(p.kind is p.VAR_POSITIONAL for p in params)
          and all(p.default is not p.empty for p in params[len(expected):]
                  if p.kind is not p.VAR_KEYWORD))
    if not ok:
        raise ValueError(
            f"{name}: expected {name}({', '.join(expected)}) ({len(expected)} positional "
            f"arguments, any further ones with defaults), got {py.__module__}."
            f"{py.__qualname__}{inspect.signature(py)}")


def _rate_weights(name: str, value: Any, nu: int) -> tuple[float, ...]:
    """``input_rate`` or ``input_rate_free`` checked: nu finite values >= 0, a float tuple."""
    try:
        w = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        w = None
    if w is None or len(w) != nu or not all(math.isfinite(v) and v >= 0.0 for v in w):
        raise ValueError(f"{name}: expected None or {nu} finite values >= 0 (one per "
                         f"input), got {value!r}")
    return w


@dataclass(frozen=True)
class Problem:
    """An optimal control problem for :class:`mpic.solver.Solver` (see the module docstring).

    Parameters
    ----------
    nx, nu : int
        State and input dimensions (>= 1).
    f, dfdx_vec, dfdu_vec, l, dldx, dldu : numba dispatchers
        Dynamics and integral cost with their derivative products (required).
    np : int
        Length of a parameter row (>= 0); the solver passes row i of the (N, np) parameter
        array at grid point i: what varies along the horizon (references).
    constants : 1-D float64 array or None
        The constant data ``c`` every function gets (None: none). Held by reference, not
        copied (it must be C-contiguous float64): write changes in place between MPC steps.
        Not part of the compiled step's cache key (its values and length are run-time data).
    int_constants : 1-D int64 array or None
        Integer constant data ``ci`` (counts, indices, mode switches), likewise.
    nw : int
        Length of a scratch row (>= 1).
    ng, nh, ngT, nhT : int
        Numbers of equality/inequality path and terminal constraints (>= 0). Functions of a
        count that is 0 are never called.
    V, dVdx, g, ..., dhTdx_vec : numba dispatchers
        Terminal cost and constraints; default to compiled no-ops.
    name : str
        Label (used in the compiled-kernel cache key together with the functions' code).
    nh_active : int or None
        Path inequalities the solver uses at run time: the first ``nh_active`` of the ``nh``
        rows (None: all). The compiled step depends on ``nh`` only, so problems that differ in
        ``nh_active`` share it; the other rows are never evaluated by the solver (zero
        multipliers, no cost or gradient terms).
    input_rate : tuple of nu floats >= 0, or None
        Weights ``W`` of the input-rate cost ½ Σ_j W_j ∫ (du_j/dt)² dt over the horizon and
        the step from the last applied input (:mod:`mpic.solver.input_rate`; [s³ per squared
        input unit]), which the solver evaluates itself (it couples neighbouring grid
        points). None or all zeros: no such cost. A run-time value: problems that differ
        only in it share one compiled step.
    input_rate_free : tuple of nu floats >= 0, or None
        The input-rate cost's free band ``a`` [input units/s]: only the rate's part beyond
        ``|du_j/dt| = a_j`` is penalised (a soft rate bound); None: 0 (the whole rate).

    Notes
    -----
    All functions must be ``numba.njit`` dispatchers; they are linked into one compiled MPC
    step per problem (see :mod:`mpic.solver._build`).
    """

    nx: int
    nu: int
    f: Any
    dfdx_vec: Any
    dfdu_vec: Any
    l: Any
    dldx: Any
    dldu: Any
    np: int = 0
    nw: int = 1
    ng: int = 0
    nh: int = 0
    ngT: int = 0
    nhT: int = 0
    V: Any = zero_terminal_cost
    dVdx: Any = zero_terminal
    g: Any = zero_path
    dgdx_vec: Any = zero_path_vec
    dgdu_vec: Any = zero_path_vec
    h: Any = zero_path
    dhdx_vec: Any = zero_path_vec
    dhdu_vec: Any = zero_path_vec
    gT: Any = zero_terminal
    dgTdx_vec: Any = zero_terminal_vec
    hT: Any = zero_terminal
    dhTdx_vec: Any = zero_terminal_vec
    name: str = field(default="problem")
    nh_active: int | None = None
    input_rate: tuple | None = None
    input_rate_free: tuple | None = None
    constants: Any = field(default=None, compare=False, hash=False, repr=False)
    int_constants: Any = field(default=None, compare=False, hash=False, repr=False)

    def __post_init__(self) -> None:
        for dim, lo in (("nx", 1), ("nu", 1), ("np", 0), ("nw", 1), ("ng", 0), ("nh", 0),
                        ("ngT", 0), ("nhT", 0)):
            v = getattr(self, dim)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ValueError(f"{dim}: expected an int >= {lo}, got {v!r}")
        na = self.nh_active
        if na is not None and (isinstance(na, bool) or not isinstance(na, int)
                               or not 0 <= na <= self.nh):
            raise ValueError(f"nh_active: expected None or an int in [0, nh = {self.nh}], "
                             f"got {na!r}")
        for name, dtype in (("constants", np.float64), ("int_constants", np.int64)):
            v = getattr(self, name)
            if v is None:
                object.__setattr__(self, name, np.zeros(0, dtype=dtype))
            elif not (isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype == dtype
                      and v.flags.c_contiguous):
                raise ValueError(
                    f"{name}: expected None or a 1-D C-contiguous {np.dtype(dtype).name} array "
                    f"(held by reference, written in place), got "
                    f"{type(v).__name__}{getattr(v, 'shape', '')} "
                    f"{getattr(v, 'dtype', '')}".rstrip())
        for name in ("input_rate", "input_rate_free"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _rate_weights(name, getattr(self, name),
                                                             self.nu))
        for fn in FUNCTION_NAMES:
            if not _is_dispatcher(getattr(self, fn)):
                raise ValueError(f"{fn}: expected a numba.njit dispatcher, got "
                                 f"{type(getattr(self, fn)).__name__}")
            _check_signature(fn, getattr(self, fn))

    @property
    def dims(self) -> dict[str, int]:
        """The dimensions as a dict (nx, nu, np, nw, ng, nh, ngT, nhT)."""
        return {k: getattr(self, k) for k in ("nx", "nu", "np", "nw", "ng", "nh", "ngT", "nhT")}
