r"""Baseline force controllers beside the MPC: the laws users pick today.

Each is a small :class:`~mpic.control.protocol.Controller` for the same task the MPC gets -- a
pose reference (the approach path, or the chalk's path), a force reference and the contact
normal ``n`` (outward, world frame) -- stepped every ``dt`` with the same measurements (q, dq,
the observer's wrench). Notation: ``f = -F·n`` the measured pressing force, ``f_d = -F_d·n`` its
reference (the task's force reference, ramped like the MPC's), ``e_f = f_d - f``, ``J`` the tool
Jacobian at the measured q, ``p``, ``R`` the measured tool pose, ``p_ref``, ``R_ref`` its
reference. *In contact* means ``f >= contact_force_N`` has been measured once (latched).

* :class:`PIForceController` -- libfranka's ``examples/force_control.cpp`` (feed-forward + PI on
  the force error through the Jacobian transpose, k_p = 5, k_i = 10 there) on the robot's joint
  impedance (the joint PD loop with its damping, at 1 kHz). Torque level.
* :class:`AdmittanceController` -- a virtual mass-damper driven by the force error moves the
  commanded pose along the normal; q_d for the same PD loop the MPC drives. Position level.
* :class:`ImpedanceController` -- Cartesian impedance with a force feed-forward, torque level
  (the joint PD loop off; the law is the whole torque besides gravity compensation).

The torque-level laws are evaluated once per ``dt`` and held (the simulated robot's torque
interface, :meth:`mpic.sim.plant.Plant.step`); the joint PD loop the position-level commands
go to runs at 1 kHz. The baselines have none of the MPC's safety layer (force limit, contact
supervision): they are the plain laws. A non-finite measurement holds the last command.

Joint commands from a Cartesian target (:meth:`_Baseline._joint_target`): one damped
least-squares step per period from the previous IK solution, ``q_ik+ = q_ik + J⁺ e``, with the
redundancy pulled towards the start configuration in the exact null space (as
:mod:`mpic.robot.ik`); then, because the robot's joint PD loop (7) lags its command by
``D/K_P`` (0.27 s for the default gains), the command leads by the target's velocity through
that lag, ``q_d = q_ik + (D/K_P) ∘ J⁺ [v_target; 0]`` (the model's inverse: in free motion the
tool then follows the target without the lag; ``pd_lag=None`` turns it off); then the MPC's rate
limit ``|Δq_d| <= dq_max dt`` and the joint limits. ``v_target`` is the reference's velocity
(a difference over the period) plus the law's own (the admittance's offset rate); it never
contains the measured motion (that would cancel the PD loop's damping).
"""

from __future__ import annotations

import math
import time

import numpy as np

from mpic._checks import finite_array, number
from mpic.control.controller import Command
from mpic.control.events import SafetyEvent
from mpic.control.protocol import TorqueCommand
from mpic.ocp.references import References
from mpic.robot.chain import SerialChain
from mpic.robot.kinematics import KinematicsData, orientation_error
from mpic.so3 import unit_normal
from mpic.solver.options import Status

__all__ = ["PIForceController", "AdmittanceController", "ImpedanceController", "BASELINES"]


def _gain(name: str, value, allow_zero: bool = True) -> float:
    """``value`` as a finite float >= 0 (> 0 without ``allow_zero``)."""
    return number(name, value, lo=0.0, lo_open=not allow_zero)


class _Baseline:
    """What the baselines share: the task's references, the contact latch, kinematics, the
    command limits and the :class:`Command` they return.

    Parameters
    ----------
    chain : SerialChain
    references : References
        The task: ``pose`` (required) and ``F`` (optional, zero without) references.
    normal : (3,) array
        Outward contact normal, world frame (the force-controlled direction).
    dt : float
        Control period [s].
    contact_force_N : float
        Pressing force from which the tool is in contact (latched) [N].
    nullspace_gain : float
        Pull of the joint command towards the start configuration in the null space, per
        period, in [0, 1].
    pd_lag : (n,) array or None
        The joint PD loop's lag ``D/K_P`` per joint [s] for the position commands' lead (module
        docstring); None: no lead.
    F_min, F_max : (6,) arrays or None
        The task's wrench box [N, N*m]: the force reference is clipped to it before the law sees
        it (a bound the MPC's OCP enforces by prediction; a baseline can only not ask beyond it).
    """

    kind = "baseline"

    def __init__(self, chain: SerialChain, references: References, normal, dt: float = 0.01,
                 contact_force_N: float = 0.3, nullspace_gain: float = 0.05, pd_lag=None,
                 F_min=None, F_max=None):
        if not isinstance(chain, SerialChain):
            raise ValueError(f"chain: expected a SerialChain, got {type(chain).__name__}")
        if not isinstance(references, References) or references.pose is None:
            raise ValueError("references: expected References with a pose reference")
        self.chain, self.references = chain, references
        self.normal = unit_normal("normal", normal)
        self.dt = _gain("dt", dt, allow_zero=False)
        self.contact_force_N = _gain("contact_force_N", contact_force_N, allow_zero=False)
        self.nullspace_gain = _gain("nullspace_gain", nullspace_gain)
        self._kin = KinematicsData(chain)
        self._kin_cmd = KinematicsData(chain)
        self._rate = chain.dq_max * self.dt
        if pd_lag is not None:
            pd_lag = finite_array("pd_lag", pd_lag, (chain.n,), nonnegative=True, unit="s")
        self.pd_lag = pd_lag
        box = [np.full(6, fill) if v is None else finite_array(
            name, v, (6,), allow_inf=True, unit="N, N*m", why="+-inf: no bound")
            for name, v, fill in (("F_min", F_min, -np.inf), ("F_max", F_max, np.inf))]
        if np.any(box[0] > box[1]):  # inline: cross-field (each side is checked above)
            raise ValueError(f"F_min, F_max: expected F_min <= F_max, got {box[0]!r}, {box[1]!r}")
        self.F_min, self.F_max = box
        self.q_d: np.ndarray | None = None

    # -------------------------------------------------------------------------------------
    def reset(self, q0, t0: float = 0.0) -> None:
        """Start from rest at ``q0`` (n,) [rad]: q_d := q0, no contact, states zero."""
        q0 = self.chain.check_q(q0, "q0")
        self.q0, self.q_d, self._q_ik = q0.copy(), q0.copy(), q0.copy()
        self.in_contact = False
        self._reset_state()

    def _reset_state(self) -> None:
        """The law's own states (override)."""

    def _references(self, t: float):
        """(p_ref (3,), v_ref (3,), R_ref (3, 3), F_ref (6,)) at ``t``; ``v_ref`` [m/s] is the
        position reference's difference over the coming period, ``F_ref`` clipped to the
        wrench box."""
        tt = np.array([float(t), float(t) + self.dt])
        pose = self.references.pose
        p = np.asarray(pose.position(tt), dtype=float)
        R_ref = np.asarray(pose.rotations(tt[:1]), dtype=float)[0] if callable(
            pose.rotation) else np.asarray(pose.rotation, dtype=float)
        F = self.references.F
        F_ref = np.zeros(6) if F is None else np.asarray(F(tt[:1]), dtype=float)[0]
        F_ref = np.clip(F_ref, self.F_min, self.F_max)
        return p[0], (p[1] - p[0]) / self.dt, R_ref, F_ref

    def pressing(self, F) -> float:
        """Pressing force of a wrench (6,) along the inward normal [N]."""
        return float(-(np.asarray(F, dtype=float)[:3] @ self.normal))

    def _joint_target(self, p_target, R_target, v_target) -> np.ndarray:
        """The joint command for the tool pose (``p_target`` (3,) [m], ``R_target`` (3, 3))
        moving at ``v_target`` (3,) [m/s]: one damped least-squares IK step from the previous
        solution (null-space pull towards q0), plus the PD loop's lead (module docstring)."""
        kin = self._kin_cmd
        q = self._q_ik
        kin.update(q)
        e = np.concatenate([p_target - kin.position, orientation_error(R_target, kin.rotation)])
        J = kin.J
        J_pinv = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), np.eye(6))
        N = np.eye(self.chain.n) - J_pinv @ J
        q = np.clip(q + J_pinv @ e + self.nullspace_gain * N @ (self.q0 - q), self.chain.q_min,
                    self.chain.q_max)
        self._q_ik = q
        if self.pd_lag is None:
            return q.copy()
        return q + self.pd_lag * (J_pinv @ np.concatenate([v_target, np.zeros(3)]))

    def _limit(self, q_d_next) -> tuple[np.ndarray, str | None, SafetyEvent]:
        """The MPC's command limits: rate ``|Δq_d| <= dq_max dt``, then the joint limits."""
        reasons, events = [], SafetyEvent(0)
        step = q_d_next - self.q_d
        if np.any(np.abs(step) > self._rate):
            step = np.clip(step, -self._rate, self._rate)
            reasons.append("rate limit")
            events |= SafetyEvent.RATE_LIMIT
        out = self.q_d + step
        lo, hi = self.chain.q_min, self.chain.q_max
        if np.any((out < lo) | (out > hi)):
            out = np.clip(out, lo, hi)
            reasons.append("joint limit")
            events |= SafetyEvent.JOINT_LIMIT
        return out, ("; ".join(reasons) or None), events

    def _command(self, t, q_d_next, t_start, tau_ff=None, position=True, fallback=None,
                 clamped=None, events=None) -> Command:
        events = SafetyEvent(0) if events is None else events
        dq_d = (q_d_next - self.q_d) / self.dt if position else np.zeros(self.chain.n)
        self.q_d = q_d_next.copy()
        elapsed = time.perf_counter() - t_start
        kw = dict(t=float(t), q_d=q_d_next.copy(), dq_d=dq_d, fallback=fallback,
                  clamped=clamped, events=events, status=Status(0), cost=float("nan"),
                  solve_time_s=elapsed, step_time_s=elapsed, K_bar_zz=float("nan"))
        if tau_ff is None:
            return Command(**kw)
        return TorqueCommand(**kw, tau_ff=np.asarray(tau_ff, dtype=float), position=position)

    def step(self, t: float, q, F_ext, dq=None, q_d=None) -> Command:
        """One period (:class:`~mpic.control.protocol.Controller`)."""
        t_start = time.perf_counter()
        if self.q_d is None:
            raise RuntimeError(f"{type(self).__name__}.step: call reset(q0) first")
        n = self.chain.n
        q = np.asarray(q, dtype=float)
        F = np.asarray(F_ext, dtype=float)
        if q.shape != (n,) or F.shape != (6,):  # inline, shape only: non-finite = a hold below
            raise ValueError(f"q, F_ext: expected shapes ({n},), (6,), got {q.shape}, {F.shape}")
        dq = np.zeros(n) if dq is None else np.asarray(dq, dtype=float)
        if q_d is not None:
            self.q_d = np.asarray(q_d, dtype=float).copy()
        if not (np.isfinite(q).all() and np.isfinite(F).all() and np.isfinite(dq).all()
                and math.isfinite(t)):
            return self._command(t, self.q_d.copy(), t_start, fallback="non-finite measurement: "
                                 "holding", events=SafetyEvent.NONFINITE_MEASUREMENT,
                                 **self._hold())
        f = self.pressing(F)
        if f >= self.contact_force_N:
            self.in_contact = True
        self._kin.update(q)
        p_ref, v_ref, R_ref, F_ref = self._references(t)
        return self._law(t, q, dq, F, f, p_ref, v_ref, R_ref, F_ref, t_start)

    def _hold(self) -> dict:
        """Extra command fields when holding (override for torque-level laws)."""
        return {}

    def _law(self, t, q, dq, F, f, p_ref, v_ref, R_ref, F_ref, t_start) -> Command:
        raise NotImplementedError  # pragma: no cover


class PIForceController(_Baseline):
    r"""PI force control on a joint impedance, after libfranka's ``examples/force_control.cpp``.

    Law (torque level; gravity compensated by the robot)::

        tau = K_P (q_d - q) - D dq                       joint impedance (the robot's PD, 1 kHz)
            + J^T [-u n; 0],   u = f_d + k_p e_f + k_i ∫ e_f dt          feed-forward + PI

    libfranka applies the same feed-forward + PI in joint-torque space (``tau_d + k_p (tau_d -
    tau_ext) + k_i ∫(tau_d - tau_ext)``, ``tau_d = J^T F_d``); here it acts on the task's
    force-controlled direction (the normal) only, as hybrid force/position control selects it.
    The integral runs only in contact (no wind-up on the approach) and is clamped to
    ``|k_i ∫e| <= integral_limit_N``. The impedance's set point ``q_d`` follows the pose
    reference (the approach path, the chalk's path) by :meth:`_joint_target`; in contact its normal
    coordinate is the measured one, so the joint stiffness does not push against the force loop
    along n (statically) while holding the tangential path and the orientation.

    Parameters
    ----------
    k_p : float
        Proportional gain on the force error [1] (libfranka: 5).
    k_i : float
        Integral gain [1/s] (libfranka: 10).
    integral_limit_N : float
        Clamp of the integral term [N].
    Other parameters as :class:`_Baseline`.
    """

    kind = "pi"

    def __init__(self, chain, references, normal, k_p: float = 5.0, k_i: float = 10.0,
                 integral_limit_N: float = 20.0, **kw):
        super().__init__(chain, references, normal, **kw)
        self.k_p, self.k_i = _gain("k_p", k_p), _gain("k_i", k_i)
        self.integral_limit_N = _gain("integral_limit_N", integral_limit_N)

    def _reset_state(self):
        self.integral = 0.0

    def force_command(self, f_d: float, f: float) -> float:
        """The pressing force command u [N] for reference ``f_d`` and measurement ``f`` [N]
        (advances the integral by one period when in contact)."""
        e = f_d - f
        if self.in_contact and self.k_i > 0:
            lim = self.integral_limit_N / self.k_i
            self.integral = min(max(self.integral + e * self.dt, -lim), lim)
        if not self.in_contact:
            return f_d  # feed-forward only until the contact
        return f_d + self.k_p * e + self.k_i * self.integral

    def _law(self, t, q, dq, F, f, p_ref, v_ref, R_ref, F_ref, t_start):
        n = self.normal
        u = self.force_command(self.pressing(F_ref), f)
        tau = self._kin.J.T @ np.concatenate([-u * n, np.zeros(3)])
        target, v = p_ref, v_ref
        if self.in_contact:  # normal coordinate: where the tool is (no lead along n)
            target = p_ref + ((self._kin.position - p_ref) @ n) * n
            v = v_ref - (v_ref @ n) * n
        q_d, clamped, events = self._limit(self._joint_target(target, R_ref, v))
        return self._command(t, q_d, t_start, tau_ff=tau, position=True, clamped=clamped,
                             events=events)

    def _hold(self):
        return {"tau_ff": np.zeros(self.chain.n), "position": True}


class AdmittanceController(_Baseline):
    r"""Cartesian admittance: a virtual mass-damper on the force error along the normal.

    Law (position level; the PD loop the MPC drives)::

        m δ'' + d δ' = e_f                        offset δ along the inward normal -n [m]
        p_cmd = p_ref - δ n,   R_cmd = R_ref      the commanded tool pose
        q_d from p_cmd, R_cmd moving at v_ref - δ' n      (:meth:`_joint_target`)

    With no spring the offset integrates the force error, so the force settles on its
    reference with no steady-state error (the force-tracking impedance of Jung, Hsia and Bonitz,
    the paper's ref. [12]); before the force reference rises the tool follows the pose
    reference (the approach), after it the offset carries it into the contact. The velocity
    equation is integrated exactly for the force error held over a period,
    ``δ'+ = e/d + (δ' - e/d) exp(-d dt/m)``, then ``δ+ = δ + dt δ'+``.

    Parameters
    ----------
    mass : float
        Virtual mass m [kg], > 0.
    damping : float
        Virtual damping d [N*s/m], > 0.
    Other parameters as :class:`_Baseline`.
    """

    kind = "admittance"

    def __init__(self, chain, references, normal, mass: float = 2.0, damping: float = 400.0,
                 **kw):
        super().__init__(chain, references, normal, **kw)
        self.mass = _gain("mass", mass, allow_zero=False)
        self.damping = _gain("damping", damping, allow_zero=False)

    def _reset_state(self):
        self.offset, self.offset_rate = 0.0, 0.0

    def advance(self, e_f: float) -> float:
        """One period of the mass-damper driven by the force error ``e_f`` [N]; returns the
        offset δ [m]."""
        v_inf = e_f / self.damping
        a = math.exp(-self.damping * self.dt / self.mass)
        self.offset_rate = v_inf + (self.offset_rate - v_inf) * a
        self.offset += self.dt * self.offset_rate
        return self.offset

    def _law(self, t, q, dq, F, f, p_ref, v_ref, R_ref, F_ref, t_start):
        delta = self.advance(self.pressing(F_ref) - f)
        target = p_ref - delta * self.normal
        v = v_ref - self.offset_rate * self.normal
        q_d, clamped, events = self._limit(self._joint_target(target, R_ref, v))
        return self._command(t, q_d, t_start, clamped=clamped, events=events)


class ImpedanceController(_Baseline):
    r"""Cartesian impedance with a force feed-forward (torque level, the joint PD loop off).

    Law (gravity compensated by the robot)::

        W   = [K_p e_p - D_p (v - v_ref) + F_ref;  K_r e_r - D_r ω]
        e_p = p_ref - p,   e_r = log(R_ref Rᵀ)
        tau = J^T W + (I - J^T J^T⁺) (K_ns (q0 - q) - D_ns dq)  null-space posture
        K_p = k_t (I - n nᵀ) + k_n n nᵀ,   D_p = d_t (I - n nᵀ) + d_n n nᵀ

    with ``[v; ω] = J dq`` and ``v_ref`` the reference's velocity. The normal stiffness ``k_n``
    acts only until the contact (it brings the tool along the approach); in contact it is 0, so
    along n the law is the feed-forward ``F_ref`` with the damping ``d_n`` (no force feedback:
    the wrench the robot exerts is F_ref at rest). Tangentially and in orientation it holds the
    pose reference.

    Parameters
    ----------
    k_t, k_n : float
        Tangential and (approach) normal stiffness [N/m].
    d_t, d_n : float
        Tangential and normal damping [N*s/m].
    k_r, d_r : float
        Rotational stiffness [N*m/rad] and damping [N*m*s/rad].
    k_ns, d_ns : float
        Null-space stiffness [N*m/rad] and damping [N*m*s/rad].
    Other parameters as :class:`_Baseline`.
    """

    kind = "impedance"

    def __init__(self, chain, references, normal, k_t: float = 2000.0, k_n: float = 1000.0,
                 d_t: float = 100.0, d_n: float = 100.0, k_r: float = 50.0, d_r: float = 5.0,
                 k_ns: float = 10.0, d_ns: float = 2.0, **kw):
        super().__init__(chain, references, normal, **kw)
        for name, v in (("k_t", k_t), ("k_n", k_n), ("d_t", d_t), ("d_n", d_n), ("k_r", k_r),
                        ("d_r", d_r), ("k_ns", k_ns), ("d_ns", d_ns)):
            setattr(self, name, _gain(name, v))

    def wrench(self, e_p, e_r, v, w, F_ref) -> np.ndarray:
        """The impedance wrench W (6,) [N, N*m] for the pose errors ``e_p`` (3,) [m], ``e_r``
        (3,) [rad], the velocity errors ``v = v - v_ref``, ``w`` (3,) and the force reference
        (6,)."""
        n = self.normal
        k_n = 0.0 if self.in_contact else self.k_n
        e_n, v_n = (e_p @ n) * n, (v @ n) * n
        force = (self.k_t * (e_p - e_n) + k_n * e_n - self.d_t * (v - v_n) - self.d_n * v_n
                 + F_ref[:3])
        moment = self.k_r * e_r - self.d_r * w + F_ref[3:]
        return np.concatenate([force, moment])

    def _law(self, t, q, dq, F, f, p_ref, v_ref, R_ref, F_ref, t_start):
        kin = self._kin
        J = kin.J
        e_p = p_ref - kin.position
        e_r = orientation_error(R_ref, kin.rotation)
        vel = J @ dq
        W = self.wrench(e_p, e_r, vel[:3] - v_ref, vel[3:], F_ref)
        JT_pinv = np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), J)  # (J^T)^+ = (J J^T)^-1 J
        N = np.eye(self.chain.n) - J.T @ JT_pinv
        tau = J.T @ W + N @ (self.k_ns * (self.q0 - q) - self.d_ns * dq)
        return self._command(t, q.copy(), t_start, tau_ff=tau, position=False)

    def _hold(self):
        return {"tau_ff": np.zeros(self.chain.n), "position": False}


#: Controller kind -> baseline class.
BASELINES = {"pi": PIForceController, "admittance": AdmittanceController,
             "impedance": ImpedanceController}
