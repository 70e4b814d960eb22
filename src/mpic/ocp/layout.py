"""Memory layout of the interaction OCP: the state vector, the constant data, the grid rows,
the scratch row.

The solver hands every problem function (:mod:`mpic.solver.problem`) the *grid row* ``p`` of
the point it evaluates, the problem's *constant data* -- one float64 vector ``c`` and one int64
vector ``ci``, the same arrays at every grid point and every call -- and a *scratch row* ``w``.

* ``c`` (GRAMPC's ``userparam``, acados' ``p_global``) holds everything constant over the
  horizon: the chain's transforms, the gains ``a = K_P/D``, ``b = 1/D``, the equivalent stiffness
  K̄ (per MPC step: written once per step by :meth:`mpic.ocp.InteractionOCP.update`), the
  contact plane, the velocity lag, the constraint rows' coefficients and bounds, then the cost
  terms' weights (:attr:`OcpLayout.data_start`);
* ``ci`` holds the integers: the number of constraint rows in use, the mode switches (geometric
  contact, force-rate mode, lagged model) and each constraint row's first state index and
  coefficient count;
* ``p`` holds only what varies along the horizon: the references F_ref, p_ref, q_ref.

No offset is stored in the data: the fields sit at the fixed offsets below (the first ones
constant, the rest functions of the joint count ``n``). The compiled functions compute them
from ``n`` (``u.shape[0]``), which the per-chain copy of the model (:mod:`mpic.ocp.chain_model`)
has compiled in, so every offset there is a literal; the cost terms get theirs as literal
arguments (:mod:`mpic.ocp.assemble`).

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

from numba import njit

_INLINE = {"inline": "always", "cache": True, "fastmath": False, "error_model": "numpy",
           "_nrt": False}

# ---------------------------------------------------------------------------------------------
# constant data c (float64): fixed-size fields first, then those of n, then the rows and terms
# ---------------------------------------------------------------------------------------------
C_KBAR = 0  # (6, 6) equivalent stiffness, world frame, row-major [N/m, N*m/rad]
C_PLANE = 36  # (8,) contact plane: point (3) [m], outward normal (3), margin [m], band [m]
N_PLANE = 8
C_LAG = 44  # (1,) velocity lag tau_v [s] of the second-order robot model (0: first order (7))
C_TOOL_T = 45  # (4, 4) last joint -> tool
C_BASE_T = 61  # (4, 4) world -> base
C_A = 77  # (n,) K_P / D [1/s]; then b, the joint transforms, the rows (functions of n below)


@njit(**_INLINE)
def b_offset(n):
    """Offset of b = 1 / D (n,) [1/(N*m*s)] in ``c``."""
    return C_A + n


@njit(**_INLINE)
def joint_t_offset(n):
    """Offset of the chain's constant joint transforms (n, 4, 4) in ``c``."""
    return C_A + 2 * n


@njit(**_INLINE)
def rows_offset(n):
    """Offset of the constraint rows (nh, ROW_SIZE) in ``c``: per row the bound c_k and the
    coefficients a_k (6): h_k = a_k . x[s_k : s_k + m_k] - c_k <= 0 (s_k, m_k in ``ci``)."""
    return C_A + 18 * n


ROW_SIZE = 7
#: Constraint rows beyond the box rows (half-spaces, task-frame bounds, ... of your own).
N_EXTRA_ROWS = 8

# ---------------------------------------------------------------------------------------------
# integer constant data ci (int64)
# ---------------------------------------------------------------------------------------------
I_N_ACTIVE = 0  # constraint rows in use (the first ones; the others masked, see box_rows)
I_GEOMETRIC = 1  # 1: the geometric contact model (17) (the plane in c), 0: threshold / free
I_RATE = 2  # the force-rate mode: RATE_DESIRED (the paper's (14), K̄ J u) or RATE_ACTUAL (K̄ J q̇)
I_LAGGED = 3  # 1: the lagged (second-order) robot model (tau_v = c[C_LAG] > 0), 0: first order
I_ROWS = 4  # (nh, 2) per constraint row: its first state index s_k, its coefficient count m_k

RATE_DESIRED = 0
RATE_ACTUAL = 1

# ---------------------------------------------------------------------------------------------
# grid row p (float64): what varies along the horizon
# ---------------------------------------------------------------------------------------------
G_F_REF = 0  # (6,) [N, N*m]
G_P_REF = 6  # (6,) [m, rad]
G_Q_REF = 12  # (n,) [rad]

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


@dataclass(frozen=True)
class OcpLayout:
    """Offsets of the state, constant-data, grid-row and scratch blocks for an n-joint chain
    with nh constraint rows (``n_active`` of them in use, the rest masked); ``lag``: the state
    carries the joint velocities (second-order model)."""

    n: int
    nh: int
    lag: bool = False
    #: Box rows with a finite bound (the first ``n_active`` of ``nh``); None: all ``nh``.
    n_active: int | None = None
    #: Length of the cost terms' constant data at the end of ``c`` (:attr:`data_start`).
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

    @property
    def c_rows(self) -> slice:
        """The constraint rows (nh * ROW_SIZE) in the constant data ``c``."""
        start = rows_offset.py_func(self.n)
        return slice(start, start + self.nh * ROW_SIZE)

    @property
    def data_start(self) -> int:
        """Offset of the cost terms' constant data in ``c`` (after the rows)."""
        return self.c_rows.stop

    @property
    def nc(self) -> int:
        """Length of the constant data ``c``."""
        return self.data_start + self.n_data

    @property
    def nci(self) -> int:
        """Length of the integer constant data ``ci``."""
        return I_ROWS + 2 * self.nh

    @property
    def np(self) -> int:
        """Grid row length: the references F_ref (6), p_ref (6), q_ref (n)."""
        return G_Q_REF + self.n

    # the fields of ``c`` and ``p`` as slices (for the Python side: packing and updates)
    @property
    def c_kbar(self) -> slice:
        return slice(C_KBAR, C_KBAR + 36)

    @property
    def c_plane(self) -> slice:
        return slice(C_PLANE, C_PLANE + N_PLANE)

    @property
    def c_lag(self) -> slice:
        return slice(C_LAG, C_LAG + 1)

    @property
    def c_tool_t(self) -> slice:
        return slice(C_TOOL_T, C_TOOL_T + 16)

    @property
    def c_base_t(self) -> slice:
        return slice(C_BASE_T, C_BASE_T + 16)

    @property
    def c_a(self) -> slice:
        return slice(C_A, C_A + self.n)

    @property
    def c_b(self) -> slice:
        start = b_offset.py_func(self.n)
        return slice(start, start + self.n)

    @property
    def c_joint_t(self) -> slice:
        start = joint_t_offset.py_func(self.n)
        return slice(start, start + 16 * self.n)

    @property
    def ci_rows(self) -> slice:
        """The constraint rows' (first state index, coefficient count) pairs in ``ci``."""
        return slice(I_ROWS, I_ROWS + 2 * self.nh)

    @property
    def g_f_ref(self) -> slice:
        return slice(G_F_REF, G_F_REF + 6)

    @property
    def g_p_ref(self) -> slice:
        return slice(G_P_REF, G_P_REF + 6)

    @property
    def g_q_ref(self) -> slice:
        return slice(G_Q_REF, G_Q_REF + self.n)

    @property
    def w_s(self) -> int:
        """Scratch-row offset of the contact indicator s, followed by ds/dp (3,) [1/m]."""
        return W_J + 7 * self.n

    @property
    def nw(self) -> int:
        """Scratch row length: pose, Jacobian, qdot, indicator, rate and temporaries."""
        n = self.n
        return 16 + 6 * n + n + 4 + 6 + (5 * n + 12)

