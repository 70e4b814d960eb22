"""Memory layout of the interaction OCP: the state vector, the parameter row, the scratch row.

The solver hands every problem function one *parameter row* ``p`` (1-D float64) of the grid
point it evaluates, and one *scratch row* ``w``. The interaction OCP packs into ``p`` everything
its compiled functions read -- the chain, the gains, the equivalent stiffness, the contact
model, the references, the weights and the box constraints -- and writes a header of offsets at
its start, so the compiled functions never need a second copy of this layout: they read
``int(p[HEADER + FIELD])``. The cost terms' weights follow the fields (:attr:`OcpLayout.
data_start`); the generated cost functions hold their offsets as constants.

State ``x = [q, q_d, F_ext, p]`` (eq. (19)):

============  ===========  ==========  ================================================
block         slice        unit        meaning
============  ===========  ==========  ================================================
``q``         0 : n        rad         joint positions
``q_d``       n : 2n       rad         commanded joint positions
``F_ext``     2n : 2n+6    N, N*m      wrench the robot exerts on the environment, world frame
``p``         2n+6 : 2n+12 m, rad      tool position; orientation as a rotation vector
``v``         2n+12 : 3n+12 rad/s     joint velocities (only with the lagged robot model)
============  ===========  ==========  ================================================

The joint-velocity block ``v`` exists only when the OCP uses the lagged (second-order) robot
model (``lag_s > 0``, :class:`mpic.ocp.InteractionOCP`); the first four blocks never move.

Input ``u = dq_d/dt`` (n,) [rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Header: p[0] = n, p[1] = the number of box rows with a finite bound (the first ones; the
# other nh - p[1] rows are masked, see box_rows), then one offset per field (as float64).
N_HEADER = 2

# Field indices into the offset table (numba treats these module globals as constants).
F_JOINT_T = 0  # (n, 4, 4) chain constant joint transforms
F_TOOL_T = 1  # (4, 4) last joint -> tool
F_BASE_T = 2  # (4, 4) world -> base
F_A = 3  # (n,) K_P / D [1/s]
F_B = 4  # (n,) 1 / D [1/(N*m*s)]
F_KBAR = 5  # (6, 6) equivalent stiffness, world frame, row-major [N/m, N*m/rad]
F_CONTACT = 6  # (10,) geometric flag, plane point (3), outward normal (3), margin [m], band [m],
#               force-rate mode (0: K̄ J u, the paper's (14); 1: K̄ J q̇, the lagged variant)
F_Q_REF = 7  # (n,) [rad]
F_P_REF = 8  # (6,) [m, rad]
F_F_REF = 9  # (6,) [N, N*m]
F_H_ROWS = 10  # (nh, ROW_SIZE) the constraint rows (mpic.ocp.constraints): per row its first
#               state index s, its number of coefficients m (both as float), the bound c and
#               the coefficients a (6): h = a . x[s : s + m] - c <= 0
F_LAG = 11  # (1,) velocity lag tau_v [s] of the second-order robot model; 0: first order (7)
N_FIELDS = 12

ROW_SIZE = 9
#: Constraint rows beyond the box rows (half-spaces, task-frame bounds, ... of your own).
N_EXTRA_ROWS = 8
# After the fields: the cost terms' constant data (the weights, :mod:`mpic.ocp.terms`), at
# offsets the generated cost functions hold as constants (OcpLayout.data_start).

N_CONTACT = 10

# Scratch row (per grid point), filled by ``f`` at a grid state and read by the products, all
# row-major and read by index (no reshape in the compiled functions):
W_T = 0  # (4, 4) tool pose
W_J = 16  # (6, n) Jacobian (rows 3-5: the joint axes); then, from W_J + 6n: qdot (n,),
#           s, ds/dp (3,), the force-rate vector r (6,), and dfdx_vec's temporaries (5n + 12)


def box_rows(n: int) -> int:
    """Box-constraint rows of an n-joint OCP: an upper and a lower bound on each component of
    q (n), F_ext (6) and p (6)."""
    return 2 * (n + 12)


def constraint_rows(n: int) -> int:
    """Constraint rows of an n-joint OCP (its ``nh``): the box rows and :data:`N_EXTRA_ROWS`.
    Every OCP has all of them (the ones no constraint uses masked: after ``nh_active``, never
    evaluated), so the compiled solver step is shared by every choice of constraints."""
    return box_rows(n) + N_EXTRA_ROWS


def field_sizes(n: int, nh: int) -> list[int]:
    """Sizes of the parameter fields, in field-index order."""
    sizes = [0] * N_FIELDS
    sizes[F_JOINT_T] = 16 * n
    sizes[F_TOOL_T] = 16
    sizes[F_BASE_T] = 16
    sizes[F_A] = n
    sizes[F_B] = n
    sizes[F_KBAR] = 36
    sizes[F_CONTACT] = N_CONTACT
    sizes[F_Q_REF] = n
    sizes[F_P_REF] = 6
    sizes[F_F_REF] = 6
    sizes[F_H_ROWS] = nh * ROW_SIZE
    sizes[F_LAG] = 1
    return sizes


@dataclass(frozen=True)
class OcpLayout:
    """Offsets of the state, parameter and scratch blocks for an n-joint chain with nh box
    constraint rows (``n_active`` of them bounded, the rest masked); ``lag``: the state
    carries the joint velocities (second-order model)."""

    n: int
    nh: int
    lag: bool = False
    #: Box rows with a finite bound (the first ``n_active`` of ``nh``); None: all ``nh``.
    n_active: int | None = None
    #: Length of the cost terms' constant data at the end of the row (:attr:`data_start`).
    n_data: int = 0

    @property
    def nx(self) -> int:
        """State dimension 2n + 12 (3n + 12 with the joint-velocity block)."""
        return 2 * self.n + 12 + (self.n if self.lag else 0)

    @property
    def nu(self) -> int:
        """Input dimension n."""
        return self.n

    @property
    def q(self) -> slice:
        return slice(0, self.n)

    @property
    def q_d(self) -> slice:
        return slice(self.n, 2 * self.n)

    @property
    def F(self) -> slice:
        return slice(2 * self.n, 2 * self.n + 6)

    @property
    def p(self) -> slice:
        return slice(2 * self.n + 6, 2 * self.n + 12)

    @property
    def v(self) -> slice:
        """Joint-velocity block (empty without the lagged model)."""
        return slice(2 * self.n + 12, self.nx)

    def offsets(self) -> np.ndarray:
        """Start offset of each parameter field (N_FIELDS,)."""
        sizes = field_sizes(self.n, self.nh)
        starts = np.cumsum([0] + sizes[:-1]) + N_HEADER + N_FIELDS
        return starts.astype(int)

    def field(self, index: int) -> slice:
        """Slice of parameter field ``index`` in a parameter row."""
        start = int(self.offsets()[index])
        return slice(start, start + field_sizes(self.n, self.nh)[index])

    @property
    def data_start(self) -> int:
        """Offset of the cost terms' constant data in a parameter row (after the fields)."""
        return N_HEADER + N_FIELDS + sum(field_sizes(self.n, self.nh))

    @property
    def np(self) -> int:
        """Parameter row length."""
        return self.data_start + self.n_data

    @property
    def w_s(self) -> int:
        """Scratch-row offset of the contact indicator s, followed by ds/dp (3,) [1/m]."""
        return W_J + 7 * self.n

    @property
    def nw(self) -> int:
        """Scratch row length: pose, Jacobian, qdot, indicator, rate and temporaries."""
        n = self.n
        return 16 + 6 * n + n + 4 + 6 + (5 * n + 12)

    def header(self) -> np.ndarray:
        """The header every parameter row starts with."""
        h = np.empty(N_HEADER + N_FIELDS)
        h[0] = self.n
        h[1] = self.nh if self.n_active is None else self.n_active
        h[N_HEADER:] = self.offsets()
        return h
