r"""Per-chain generated kinematics kernels: the chain's parameters as compile-time constants.

:func:`chain_kernels` writes the source text of
:func:`~mpic.robot.kinematics.fk_jacobian_flat_kernel` specialised to one
:class:`~mpic.robot.chain.SerialChain`'s arm -- every joint transform and the base as literals,
the loops over the joints unrolled -- and compiles it with numba (the on-disk cache
of the generated file makes later processes load it). In the straight-line code

- **structural zeros are exact**: an entry within :data:`SNAP_TOL` of 0 or ±1 (the modified-DH
  ``cos(±π/2) = 6.1e-17`` entries, ``d sin(±π/2)`` offsets of 1e-17 m) is taken as exactly 0 or
  ±1, so its product disappears or becomes a copy/sign change;
- **common subexpressions are shared**: every frame entry is computed once into a local, a
  product with ±1 is a renamed (or negated) local, not a new one;
- sums keep the generic kernel's order with the zero terms left out, so the results equal the
  generic kernel's up to the snapped entries (relative differences ~1e-16, tested to 1e-12).

The same module has the gradient products of :mod:`mpic.robot.kinematics` on that kernel's
Jacobian, ``grad_wjv`` and ``grad_wjv2`` (:func:`~mpic.robot.kinematics.grad_wjv_flat_kernel`,
:func:`~mpic.robot.kinematics.grad_wjv2_flat_kernel`, ``n`` fixed): the sweeps unrolled, the
Jacobian entries the generated FK writes as constants (:func:`jacobian_constants`: the first
joint's axis, the zero z-velocity about a vertical axis, ...) folded as such, every run-time entry
read once into a local shared by both gradients and both sweeps, every input read before any
output is written (so the compiler need not reload after a store). The sums are the generic
kernels' in their order with the exactly-zero terms left out: given the generated Jacobian the
gradients equal the generic kernels' bit for bit (up to the sign of a zero).

The tool transform stays a run-time value, read from the chain buffer at ``o_tool`` as in the
generic kernel: the scenarios of one arm with different tools share one compiled kernel (and one
compiled solver). Otherwise the generated kernel has the generic kernel's signature (``o_joint``
and ``o_base`` are accepted and ignored; ``n`` must be the chain's), so it is a drop-in
replacement in compiled callers such as the OCP's dynamics (:func:`mpic.ocp.model.f`).

The module is named ``chain_kinematics_<key>`` in ``<MPIC_CACHE_DIR>/kinematics``; ``<key>``
hashes the generated text and :mod:`mpic.robot.kinematics`' source (the ``sincos`` it calls), so
a different arm or base, or an edited generator or kernel module, gives a new file.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from mpic import _cache
from mpic.robot import kinematics as _kin
from mpic.robot.chain import SerialChain

__all__ = ["SNAP_TOL", "chain_kernels", "chain_kernels_source", "jacobian_constants"]

SNAP_TOL = 1e-14
"""Entries of the chain's transforms within this of 0, +1 or -1 are taken as exactly that
(rotation entries are dimensionless, offsets in m: 1e-14 m is far below any modelled length)."""

# ---------------------------------------------------------------------------------------------
# a tiny straight-line code emitter
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Val:
    """A value in the generated code: a constant (``name`` None, ``coef`` its value) or
    ``coef * name`` with ``coef`` = ±1 (a local of the generated function)."""

    name: str | None
    coef: float

    @property
    def is_zero(self) -> bool:
        return self.name is None and self.coef == 0.0

    def neg(self) -> _Val:
        return _Val(self.name, -self.coef)

    def text(self) -> str:
        if self.name is None:
            return repr(float(self.coef))
        return self.name if self.coef > 0 else f"-{self.name}"


def _snap(v: float) -> float:
    if abs(v) <= SNAP_TOL:
        return 0.0
    if abs(abs(v) - 1.0) <= SNAP_TOL:
        return math.copysign(1.0, v)
    return float(v)


def _const(v: float) -> _Val:
    return _Val(None, _snap(v))


class _Emitter:
    """Collects statements; :meth:`sum_of_products` returns a :class:`_Val`, emitting a new
    local only where the value is not a constant or a (signed) existing local."""

    def __init__(self):
        self.lines: list[str] = []
        self._memo: dict[str, _Val] = {}  # expression text -> its local (shared subexpressions)

    def local(self, expr: str) -> _Val:
        val = self._memo.get(expr)
        if val is None:
            val = _Val(f"t{len(self._memo)}", 1.0)
            self._memo[expr] = val
            self.lines.append(f"{val.name} = {expr}")
        return val

    def sum_of_products(self, pairs: list[tuple[_Val, _Val]], add: _Val | None = None) -> _Val:
        """``sum_k a_k * b_k (+ add)``, left to right as written, zero terms left out."""
        terms: list[tuple[float, list[str]]] = []  # (coefficient, factor names)
        for a, b in [*pairs, *([(add, _Val(None, 1.0))] if add is not None else [])]:
            if a.is_zero or b.is_zero:
                continue
            coef = a.coef * b.coef
            names = [v.name for v in (a, b) if v.name is not None]
            if not names:  # constant * constant: fold (the generic kernel does this at run time)
                terms.append((coef, []))
            else:
                terms.append((coef, names))
        if not terms:
            return _Val(None, 0.0)
        if all(not names for _, names in terms):
            return _Val(None, sum(c for c, _ in terms))
        if len(terms) == 1 and len(terms[0][1]) == 1 and abs(terms[0][0]) == 1.0:
            return _Val(terms[0][1][0], terms[0][0])
        parts = []
        for k, (coef, names) in enumerate(terms):
            factors = ([] if abs(coef) == 1.0 and names else [repr(abs(float(coef)))]) + names
            body = " * ".join(factors)
            if k == 0:
                parts.append(body if coef > 0 else f"-{body}")
            else:
                parts.append(f"+ {body}" if coef > 0 else f"- {body}")
        return self.local(" ".join(parts))


# ---------------------------------------------------------------------------------------------
# the generator
# ---------------------------------------------------------------------------------------------
def _matrix(T: np.ndarray) -> list[list[_Val]]:
    return [[_const(T[r, c]) for c in range(4)] for r in range(3)]


def _fk_jacobian_body(chain: SerialChain) -> list[str]:
    n = chain.n
    em = _Emitter()
    for i in range(n):
        em.lines.append(f"s{i}, c{i} = sincos(q[{i}])")
    A = _matrix(chain.base_transform)
    origins: list[list[_Val]] = []
    axes: list[list[_Val]] = []
    for i in range(n):
        B = _matrix(chain.joint_transforms[i])
        # M = A C_i (3 x 4 part), as the generic kernel's product, zero terms left out
        M = [[em.sum_of_products([(A[r][0], B[0][c]), (A[r][1], B[1][c]), (A[r][2], B[2][c])],
                                 add=A[r][3] if c == 3 else None)
              for c in range(4)] for r in range(3)]
        # A = M Rz(q_i): columns 0, 1 rotate, 2 and 3 are M's
        c, s = _Val(f"c{i}", 1.0), _Val(f"s{i}", 1.0)
        A = [[em.sum_of_products([(c, M[r][0]), (s, M[r][1])]),
              em.sum_of_products([(s.neg(), M[r][0]), (c, M[r][1])]),
              M[r][2], M[r][3]] for r in range(3)]
        axes.append([A[r][2] for r in range(3)])
        origins.append([A[r][3] for r in range(3)])
    # tool = A T_tool, T_tool read from the chain buffer (a run-time value: one compiled kernel
    # serves every tool of the arm)
    for k in range(12):
        em.lines.append(f"tool{k} = chain[o_tool + {k}]")
    Tt = [[_Val(f"tool{4 * r + c}", 1.0) for c in range(4)] for r in range(3)]
    tool = [[em.sum_of_products([(A[r][0], Tt[0][c]), (A[r][1], Tt[1][c]), (A[r][2], Tt[2][c])],
                                add=A[r][3] if c == 3 else None)
             for c in range(4)] for r in range(3)]
    body = list(em.lines)
    for r in range(3):
        for col in range(4):
            body.append(f"out[o_T + {4 * r + col}] = {tool[r][col].text()}")
    body += ["out[o_T + 12] = 0.0", "out[o_T + 13] = 0.0", "out[o_T + 14] = 0.0",
             "out[o_T + 15] = 1.0"]
    # Jacobian: J_i = [z_i x (p - o_i); z_i]
    em.lines = []
    p = [tool[r][3] for r in range(3)]
    one = _Val(None, 1.0)
    constant: dict[int, float] = {}
    for i in range(n):
        z = axes[i]
        rr = [em.sum_of_products([(p[k], one), (origins[i][k].neg(), one)]) for k in range(3)]
        lin = [em.sum_of_products([(z[1], rr[2]), (z[2].neg(), rr[1])]),
               em.sum_of_products([(z[2], rr[0]), (z[0].neg(), rr[2])]),
               em.sum_of_products([(z[0], rr[1]), (z[1].neg(), rr[0])])]
        body += em.lines
        em.lines = []
        for k in range(3):
            for slot, val in ((k * n + i, lin[k]), ((3 + k) * n + i, z[k])):
                body.append(f"out[o_J + {slot}] = {val.text()}")
                if val.name is None:
                    constant[slot] = val.coef
    return body, constant


def jacobian_constants(chain: SerialChain) -> dict[int, float]:
    """The Jacobian entries that are the same at every q and for every tool, as the generated
    kernel writes them: ``{k n + i: value}`` for ``J[k, i]`` (e.g. the first joint's axis and
    the zero z-velocity it gives, for a base with a vertical first axis)."""
    return _fk_jacobian_body(chain)[1]


# ---------------------------------------------------------------------------------------------
# the gradient products grad_q(w^T J v) on the generated Jacobian
# ---------------------------------------------------------------------------------------------
def _cross_dot(em: _Emitter, f: list[_Val], a: list[_Val], b: list[_Val]) -> list[_Val]:
    """The three terms of ``f . (a x b)`` as written in the generic kernel:
    ``[(a1 b2 - a2 b1), (a2 b0 - a0 b2), (a0 b1 - a1 b0)]`` paired with ``f``."""
    return [(f[0], em.sum_of_products([(a[1], b[2]), (a[2].neg(), b[1])])),
            (f[1], em.sum_of_products([(a[2], b[0]), (a[0].neg(), b[2])])),
            (f[2], em.sum_of_products([(a[0], b[1]), (a[1].neg(), b[0])]))]


def _grad_body(n: int, constant: dict[int, float], outs: list[tuple[str, str, str]]) -> list[str]:
    """Straight-line ``grad_q(w^T J v)`` for each ``(out, v, w)`` of ``outs`` (names of the
    generated function's arguments), in the generic kernel's arithmetic order
    (:func:`mpic.robot.kinematics.grad_wjv_flat_kernel`) with the Jacobian's constant entries
    folded. Every input is read once before any output is written."""
    em = _Emitter()
    one = _Val(None, 1.0)
    zero = _Val(None, 0.0)
    # the Jacobian: its run-time entries read once, shared by every gradient
    J: list[list[_Val]] = []
    for k in range(6):
        row = []
        for i in range(n):
            slot = k * n + i
            if slot in constant:
                row.append(_Val(None, constant[slot]))
            else:
                name = f"J{k}_{i}"
                em.lines.append(f"{name} = buf[o_J + {slot}]")
                row.append(_Val(name, 1.0))
        J.append(row)
    results = []
    for g, (_, vname, wname) in enumerate(outs):
        v = []
        for i in range(n):
            em.lines.append(f"v{g}_{i} = {vname}[{i}]")
            v.append(_Val(f"v{g}_{i}", 1.0))
        w = []
        for k in range(6):
            em.lines.append(f"w{g}_{k} = {wname}[{k}]")
            w.append(_Val(f"w{g}_{k}", 1.0))
        f, m = w[:3], w[3:]
        # forward sweep: P_j = sum_{i<=j} v_i z_i; out_j = f . (P_j x Jv_j)
        P = [zero, zero, zero]
        fwd = []
        for j in range(n):
            P = [em.sum_of_products([(P[k], one), (v[j], J[3 + k][j])]) for k in range(3)]
            fwd.append(em.sum_of_products(_cross_dot(em, f, P, [J[0][j], J[1][j], J[2][j]])))
        # backward sweep: S_j = sum_{i>j} v_i Jv_i, A_j = sum_{i>j} v_i z_i;
        # out_j += f . (z_j x S_j) + m . (z_j x A_j)
        S = [zero, zero, zero]
        A = [zero, zero, zero]
        res = [zero] * n
        for j in range(n - 1, -1, -1):
            z = [J[3][j], J[4][j], J[5][j]]
            back = em.sum_of_products(_cross_dot(em, f, z, S) + _cross_dot(em, m, z, A))
            res[j] = em.sum_of_products([(fwd[j], one), (back, one)])
            if j == 0:
                break
            S = [em.sum_of_products([(S[k], one), (v[j], J[k][j])]) for k in range(3)]
            A = [em.sum_of_products([(A[k], one), (v[j], z[k])]) for k in range(3)]
        results.append(res)
    body = list(em.lines)
    for (oname, _, _), res in zip(outs, results, strict=True):
        body += [f"{oname}[{j}] = {res[j].text()}" for j in range(n)]
    return body


def chain_kernels_source(chain: SerialChain) -> str:
    """The generated module's source text for ``chain`` (deterministic: same chain, same text)."""
    if not isinstance(chain, SerialChain):
        raise ValueError(f"chain: expected a SerialChain, got {type(chain).__name__}")
    n = chain.n
    fk_body, constant = _fk_jacobian_body(chain)
    body = "\n".join(f"    {line}" for line in fk_body)
    grad = "\n".join(f"    {line}" for line in _grad_body(n, constant, [("out", "v", "w")]))
    grad2 = "\n".join(f"    {line}" for line in _grad_body(
        n, constant, [("out_a", "va", "wa"), ("out_b", "vb", "wb")]))
    return f'''"""Generated by mpic.robot.codegen for the {n}-joint chain {chain.name!r}.

Do not edit: regenerated from the chain.
"""

from numba import njit

from mpic.robot.kinematics import sincos

N_JOINTS = {n}


@njit(inline="always", cache=True, fastmath=False, nogil=True, _nrt=False)
def fk_jacobian(out, o_T, o_J, chain, o_joint, o_tool, o_base, q, n):
    """mpic.robot.kinematics.fk_jacobian_flat_kernel for this arm: the joints and the base are
    compiled in (o_joint, o_base and n are ignored; n is {n}), the tool is read at o_tool."""
{body}


@njit(inline="always", cache=True, fastmath=False, nogil=True, _nrt=False)
def grad_wjv(out, buf, o_J, n, v, w):
    """mpic.robot.kinematics.grad_wjv_flat_kernel for this arm (n ignored; n is {n}): the
    Jacobian's constant entries folded; out must not overlap buf, v or w."""
{grad}


@njit(inline="always", cache=True, fastmath=False, nogil=True, _nrt=False)
def grad_wjv2(out_a, out_b, buf, o_J, n, va, wa, vb, wb):
    """mpic.robot.kinematics.grad_wjv2_flat_kernel for this arm (n ignored; n is {n}): the
    Jacobian read once, its constant entries folded; the outputs must not overlap the inputs."""
{grad2}
'''


def _key(source: str) -> str:
    h = hashlib.sha256(source.encode())
    h.update(Path(_kin.__file__).read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()[:20]


def chain_kernels(chain: SerialChain) -> ModuleType:
    """The generated kernel module of ``chain`` (built once per process, numba-cached on disk).

    The module has ``N_JOINTS``, ``fk_jacobian`` (the signature and outputs of
    :func:`~mpic.robot.kinematics.fk_jacobian_flat_kernel`, ``n`` fixed to the chain's; the
    tool read from the chain buffer), ``grad_wjv`` and ``grad_wjv2`` (those of
    :func:`~mpic.robot.kinematics.grad_wjv_flat_kernel` and
    :func:`~mpic.robot.kinematics.grad_wjv2_flat_kernel`, ``n`` fixed, on ``fk_jacobian``'s
    Jacobian). Chains that differ only in the tool share the module.
    """
    source = chain_kernels_source(chain)
    return _cache.import_generated("kinematics", f"chain_kinematics_{_key(source)}", source)
