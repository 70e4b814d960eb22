r"""Online estimate of the environment along the contact normal: stiffness k and surface d0.

Model. Along the outward unit normal ``n`` of the modelled surface through the point ``c``, the
tool's *depth* is ``d = (c - p)·n`` (> 0 inside the modelled object) and the *pressing force*
``f = -F·n`` (> 0 pressing; ``F`` the wrench the robot exerts, world frame). In contact the
environment is a spring (the paper's eq. (8)) with a damper beside it (Kelvin-Voigt; a foam's
damping biases a pure spring fit while the tool moves)

.. math::
    f = k\,(d - d_0) + b\,\dot d \quad\Longleftrightarrow\quad
    d = d_0 + c\,f + \beta\,\dot d, \qquad c = 1/k,\ \beta = -b/k ,

with ``d0`` the depth of the real surface (0: where the model puts it). The estimator identifies
``θ = [c, d0, β]`` by recursive least squares with exponential forgetting on the *compliance
form* ``d = φᵀθ``, ``φ = [f, 1, ḋ]``. Why that form and not ``f = k d - k d0``: the rigid limit is
``c -> 0`` (no division, no overflow, the paper's K_e -> inf), and the regressor is the force,
which a force task always varies (it ramps the force in); on a rigid surface the depth does not
vary at all, which is exactly the information that ``c ≈ 0``.

Per accepted sample (one per MPC period):

* **Contact.** Only samples pressing with ``f >= contact_force_N`` carry information; others are
  skipped (the estimate is held, so a lost contact never moves the surface).
* **Sensing lag.** The force estimate of a momentum observer is a first-order lag (time constant
  ``force_lag_s``, 1/K_O) of the true force; the depth is passed through the same lag so that
  regressor and measurement refer to the same instant (ḋ is the lagged depth's difference).
* **Excitation.** The compliance is updated only from a sample whose force differs by at least
  ``excitation_N`` from that of the last sample it was updated from (send-on-delta: a new
  regressor, not a repeat; a force held constant adds none, a slowly varying one adds a sample
  per ``excitation_N``). Otherwise only ``d0``
  is updated (the constant regressor is always excited) with ``c`` held, and the compliance's
  covariance does not grow (no covariance wind-up). The damping term likewise only while the
  tool moves (``|ḋ| >= excitation_speed_m_s``). Held parameters get a zero gain (a
  Schmidt-Kalman update, Joseph form) and are not forgotten; no variance is let grow beyond
  the prior's. Before the compliance was first
  identified, an unexcited sample changes nothing (a wrong prior compliance would bias d0).
* **Outliers.** A sample whose normalised innovation ``|e| / sqrt(φᵀPφ + σ²)`` exceeds
  ``outlier_gate`` is rejected (φ with the measured force, or with the force the model
  predicts at the measured depth, whichever is the more certain); after ``outlier_reaccept``
  consecutive rejections the evidence is taken as a real change: the covariance is reset to
  the prior's and the sample is used.
* **Bounds.** ``k`` in [``k_min``, ``k_max``] (the compliance in [1/k_max, 1/k_min]; a
  parameter an update would push beyond its bound is pinned there and the update redone for
  the others); ``d0`` within ``±window_m`` of the modelled surface and never deeper than
  the (lagged) depth of the current contact sample (force is felt there, so the surface is not
  beyond it; where the two disagree -- force felt outside the window -- the depth of the
  contact wins: a surface is never assumed deeper than where the tool touches it).
* **Cautious until identified.** Before the compliance has been identified from excited
  contact data, the environment may be anything within the bounds; a controller that plans
  with the prior's stiffness approaches a rigid surface as if it were soft and hits it (the
  paper's Fig. 4, bottom). :attr:`EnvironmentEstimate.planning_stiffness` is therefore
  ``k_max`` until then (``cautious=True``, the default): the approach is planned for the
  stiffest environment the bounds allow, and the estimate takes over once the data say what
  the environment is.
* **Confidence** in [0, 1]: the fraction of the prior's uncertainty removed,
  ``1 - max(σ_c / σ_c,0, σ_d0 / σ_d0,0)`` from the covariance (the damping term is not
  counted; 0 before any contact; it decays again under forgetting as old data lose weight).

A stiffness at ``k_max`` means "as stiff as can be told apart from rigid"; a controller caps it
at what its own model resolves (:meth:`mpic.control.InteractionMPC._stiffness` with
``force_rate="actual"``), which is the paper's rigid limit of (12).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpic._checks import finite_array, integer, number
from mpic.so3 import unit_normal

__all__ = ["EstimatorConfig", "EnvironmentEstimate", "EnvironmentEstimator"]


def _pos(name: str, value, allow_inf: bool = False, allow_zero: bool = False) -> float:
    """``value`` as a float > 0 (>= 0 with ``allow_zero``), finite unless ``allow_inf``."""
    return number(name, value, lo=0.0, lo_open=not allow_zero, allow_inf=allow_inf)


@dataclass(frozen=True)
class EstimatorConfig:
    """Settings of :class:`EnvironmentEstimator` (SI units).

    Parameters
    ----------
    k_min, k_max : float
        Bounds of the stiffness estimate [N/m], 0 < k_min < k_max (k_max may be inf: the
        compliance may then reach 0).
    window_m : float
        ``d0`` stays within this distance of the modelled surface [m], > 0.
    forgetting : float
        Forgetting factor per sample, in (0, 1]; memory ~ 1 / (1 - forgetting) samples
        (0.97: ~0.33 s at 10 ms).
    depth_noise_m : float
        Standard deviation of the depth residual the model does not explain (kinematics,
        sensing) [m], > 0.
    force_noise_N : float
        Standard deviation of the force the model does not explain (sensing, the
        environment's inertia and nonlinearity) [N], >= 0; it enters the depth residual
        through the compliance.
    d0_prior_std_m : float
        Prior standard deviation of ``d0`` [m], > 0.
    compliance_prior_std : float
        Prior standard deviation of the compliance [m/N], > 0 (default 0.02 m/N: from rigid to
        ~50 N/m within 1 σ; None: three times the prior compliance, at least 1e-3 m/N).
    contact_force_N : float
        Pressing force from which a sample is a contact sample [N], > 0.
    excitation_N : float
        How far a sample's pressing force must lie from that of the last sample the
        compliance was updated from for it to be updated again [N], >= 0 (above the force
        noise).
    outlier_gate : float
        Normalised innovation beyond which a sample is rejected, > 0.
    outlier_reaccept : int
        Consecutive rejections after which the estimator re-opens (reset covariance), >= 1.
    force_lag_s : float
        First-order lag of the force sensing [s] (momentum observer: 1 / K_O), >= 0; the depth
        is lagged alike.
    excitation_speed_m_s : float
        Depth rate from which the damping term is updated [m/s], > 0.
    speed_max_m_s : float
        A depth rate beyond this is no contact's motion (a glitch): the damping regressor is 0
        for it, so that a depth spike stays an outlier [m/s], > excitation_speed_m_s.
    damping_max : float
        Upper bound of the damping estimate [N*s/m], >= 0 (0: a pure spring).
    damping_prior_std : float
        Prior standard deviation of β = -b/k [s], > 0.
    cautious : bool
        Plan with ``k_max`` until the compliance is identified (module docstring); False: with
        the prior's stiffness.
    blend_s : float
        After the identification the planning compliance moves from the cautious one to the
        estimate linearly over this time [s], >= 0 (0: at once).
    """

    k_min: float = 10.0
    k_max: float = 1e6
    window_m: float = 0.02
    forgetting: float = 0.97
    depth_noise_m: float = 5e-5
    force_noise_N: float = 0.1
    d0_prior_std_m: float = 0.01
    compliance_prior_std: float | None = 0.02
    contact_force_N: float = 0.3
    excitation_N: float = 0.02
    outlier_gate: float = 5.0
    outlier_reaccept: int = 3
    force_lag_s: float = 0.0
    excitation_speed_m_s: float = 0.002
    speed_max_m_s: float = 0.25
    damping_max: float = 100.0
    damping_prior_std: float = 0.05
    cautious: bool = True
    blend_s: float = 0.2

    def __post_init__(self):
        k_min = _pos("k_min", self.k_min)
        k_max = _pos("k_max", self.k_max, allow_inf=True)
        if not k_min < k_max:
            raise ValueError(f"k_min, k_max: expected k_min < k_max, got {k_min!r}, {k_max!r}")
        _pos("window_m", self.window_m)
        number("forgetting", self.forgetting, lo=0.0, lo_open=True, hi=1.0)
        _pos("depth_noise_m", self.depth_noise_m)
        _pos("force_noise_N", self.force_noise_N, allow_zero=True)
        _pos("d0_prior_std_m", self.d0_prior_std_m)
        if self.compliance_prior_std is not None:
            _pos("compliance_prior_std", self.compliance_prior_std)
        _pos("contact_force_N", self.contact_force_N)
        _pos("excitation_N", self.excitation_N, allow_zero=True)
        _pos("outlier_gate", self.outlier_gate)
        integer("outlier_reaccept", self.outlier_reaccept, lo=1)
        _pos("force_lag_s", self.force_lag_s, allow_zero=True)
        _pos("excitation_speed_m_s", self.excitation_speed_m_s)
        if not float(self.speed_max_m_s) > self.excitation_speed_m_s:
            raise ValueError(f"speed_max_m_s: expected a value > excitation_speed_m_s, got "
                             f"{self.speed_max_m_s!r}")
        _pos("damping_max", self.damping_max, allow_zero=True)
        _pos("damping_prior_std", self.damping_prior_std)
        _pos("blend_s", self.blend_s, allow_zero=True)


@dataclass(frozen=True)
class EnvironmentEstimate:
    """The estimator's view after a sample.

    Attributes
    ----------
    stiffness : float
        Normal stiffness k [N/m], in [k_min, k_max] (the prior's until data arrive).
    planning_stiffness : float
        The stiffness a controller should plan with [N/m]: ``stiffness`` once the compliance
        has been identified; before that ``k_max`` (cautious) or the prior's.
    identified : bool
        The compliance has been updated from excited contact data since the last reset.
    compliance : float
        1 / k [m/N] as estimated (0 allowed when k_max = inf).
    damping : float
        The environment's damping b [N*s/m] (0 for a rigid one).
    d0 : float
        Depth of the surface along the inward normal from the modelled surface [m] (> 0: the
        real surface lies beyond the modelled one).
    point : (3,) array
        A point of the estimated surface, ``c - d0 n`` [m], world frame.
    confidence : float
        In [0, 1] (module docstring).
    in_contact : bool
        This sample was a contact sample.
    updated : str
        Which parameters this sample updated, ``"+"``-joined from ``c``, ``d0``, ``damping``
        (e.g. ``"c+d0+damping"``, ``"d0"``), or ``"none"``.
    rejected : bool
        The sample was rejected as an outlier.
    samples : int
        Contact samples used so far.
    """

    stiffness: float
    planning_stiffness: float
    identified: bool
    compliance: float
    damping: float
    d0: float
    point: np.ndarray
    confidence: float
    in_contact: bool
    updated: str
    rejected: bool
    samples: int


class EnvironmentEstimator:
    """Recursive least squares with forgetting on d = d0 + f / k (module docstring).

    Parameters
    ----------
    normal : (3,) array
        Outward normal of the modelled surface, world frame (normalised here).
    point : (3,) array
        A point of the modelled surface [m].
    stiffness : float
        The model's stiffness, the prior [N/m], > 0 (inf: rigid, compliance 0).
    config : EstimatorConfig, optional
    """

    def __init__(self, normal, point, stiffness: float, config: EstimatorConfig | None = None):
        self.normal = unit_normal("normal", normal)
        self.point = finite_array("point", point, (3,)).copy()
        k0 = _pos("stiffness", stiffness, allow_inf=True)
        self.config = EstimatorConfig() if config is None else config
        if not isinstance(self.config, EstimatorConfig):
            raise ValueError(f"config: expected EstimatorConfig, got "
                             f"{type(self.config).__name__}")
        cfg = self.config
        self._c_lo = 0.0 if math.isinf(cfg.k_max) else 1.0 / cfg.k_max
        self._c_hi = 1.0 / cfg.k_min
        self.prior_compliance = float(np.clip(0.0 if math.isinf(k0) else 1.0 / k0,
                                              self._c_lo, self._c_hi))
        sc = cfg.compliance_prior_std
        if sc is None:
            sc = max(3.0 * self.prior_compliance, 1e-3)
        self._P0 = np.diag([sc * sc, cfg.d0_prior_std_m ** 2, cfg.damping_prior_std ** 2])
        self.reset()

    # ------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the prior: the model's stiffness and surface, no contact history."""
        self.theta = np.array([self.prior_compliance, 0.0, 0.0])
        self.P = self._P0.copy()
        self._t_prev: float | None = None
        self._d_lag: float | None = None
        self._f_excited: float | None = None
        self._rejections = 0
        self._identified = False
        self._t_id = 0.0
        self.samples = 0
        self.last = self._estimate(False, "none", False)

    def depth(self, p) -> float:
        """Depth of the point ``p`` (3,) [m] beyond the modelled surface along -normal [m]."""
        return float((self.point - np.asarray(p, dtype=float)) @ self.normal)

    def pressing(self, F) -> float:
        """Pressing force of the wrench ``F`` (6,) (or force (3,)) along -normal [N]."""
        return float(-(np.asarray(F, dtype=float)[:3] @ self.normal))

    @property
    def stiffness(self) -> float:
        """The current stiffness estimate [N/m]."""
        return self.last.stiffness

    def _estimate(self, in_contact: bool, updated: str, rejected: bool) -> EnvironmentEstimate:
        cfg = self.config
        c, d0 = float(self.theta[0]), float(self.theta[1])
        k = cfg.k_max if c <= self._c_lo else min(max(1.0 / c, cfg.k_min), cfg.k_max)
        s0 = np.sqrt(np.diag(self._P0))[:2]
        s = np.sqrt(np.maximum(np.diag(self.P), 0.0))[:2]
        conf = 0.0 if self.samples == 0 else float(np.clip(1.0 - np.max(s / s0), 0.0, 1.0))
        if not cfg.cautious:
            plan = k
        elif not self._identified:
            plan = cfg.k_max
        else:  # blend in compliance from the cautious (stiffest) one to the estimate
            w = 1.0 if cfg.blend_s == 0 else min(1.0, (self._t_prev - self._t_id) / cfg.blend_s)
            c_plan = self._c_lo + w * (max(c, self._c_lo) - self._c_lo)
            plan = cfg.k_max if c_plan <= 0 else min(max(1.0 / c_plan, cfg.k_min), cfg.k_max)
        damping = -float(self.theta[2]) / c if c > 0 else 0.0
        return EnvironmentEstimate(stiffness=float(k), planning_stiffness=float(plan),
                                   identified=self._identified, compliance=c, d0=d0,
                                   damping=damping,
                                   point=self.point - d0 * self.normal, confidence=conf,
                                   in_contact=in_contact, updated=updated, rejected=rejected,
                                   samples=self.samples)

    def update(self, t: float, p_tool, F) -> EnvironmentEstimate:
        """One sample: time ``t`` [s], tool position ``p_tool`` (3,) [m], wrench ``F`` (6,)
        the robot exerts (world frame) [N, N*m]. Non-finite input is ignored (estimate held).
        Returns the estimate after it (also in :attr:`last`)."""
        cfg = self.config
        p = np.asarray(p_tool, dtype=float)
        F = np.asarray(F, dtype=float)
        if not (np.isfinite(t) and np.isfinite(p).all() and np.isfinite(F[:3]).all()):
            self.last = self._estimate(False, "none", False)
            return self.last
        d = self.depth(p)
        f = self.pressing(F)
        # the depth through the force sensing's first-order lag
        dt = 0.0 if self._t_prev is None else max(float(t) - self._t_prev, 0.0)
        self._t_prev = float(t)
        y_prev = self._d_lag
        if self._d_lag is None or cfg.force_lag_s == 0.0:
            self._d_lag = d
        else:
            a = math.exp(-dt / cfg.force_lag_s)
            self._d_lag = a * self._d_lag + (1.0 - a) * d
        if f < cfg.contact_force_N:
            self.last = self._estimate(False, "none", False)
            return self.last
        y = self._d_lag
        v = (y - y_prev) / dt if (y_prev is not None and dt > 0) else 0.0
        if abs(v) > cfg.speed_max_m_s:  # not a contact's motion: a glitch, left unexplained
            v = 0.0
        lam = cfg.forgetting
        # excitation: the force has changed by excitation_N since the last sample the
        # compliance was updated from (a new regressor, not a repeat of the last one)
        if self._f_excited is None:
            self._f_excited = f
        excited = abs(f - self._f_excited) >= cfg.excitation_N
        if excited:
            self._f_excited = f
        if not excited and not self._identified:
            # d0 alone is only worth updating with a compliance that data have confirmed:
            # before that, a prior compliance that is wrong would bias the surface
            self.last = self._estimate(True, "none", False)
            return self.last
        moving = abs(v) >= cfg.excitation_speed_m_s
        phi = np.array([f, 1.0, v])
        e = y - float(phi @ self.theta)
        # residual variance: the depth's own plus the force model's error through the
        # compliance (a soft environment turns a small force error into a large depth one)
        r2 = cfg.depth_noise_m ** 2 + (max(self.theta[0], 0.0) * cfg.force_noise_N) ** 2
        Pphi = self.P @ phi
        S = float(phi @ Pphi) + r2  # predictive variance of the depth
        # the gate also reads the residual from the depth's side: at the force the model
        # predicts at this depth (a force spike at a depth that does not move is implausible
        # on a surface known to be compliant; on a rigid one f_hat is unbounded and this
        # side says nothing)
        c = self.theta[0]
        f_hat = (y - self.theta[1] - self.theta[2] * v) / c if c > 0 else math.inf
        S_gate = S
        if math.isfinite(f_hat):
            phi_hat = np.array([f_hat, 1.0, v])
            S_gate = min(S, float(phi_hat @ self.P @ phi_hat) + r2)
        if e * e > cfg.outlier_gate ** 2 * S_gate:
            self._rejections += 1
            if self._rejections < cfg.outlier_reaccept:
                self.last = self._estimate(True, "none", True)
                return self.last
            # persistent: a real change (a moved surface, another object) -> re-open
            self.P = self._P0.copy()
            Pphi = self.P @ phi
            S = float(phi @ Pphi) + r2
        self._rejections = 0
        # the excited parameters: d0 always, the compliance with a new force, the damping
        # term while moving; the others are held (their gain is zero: a Schmidt-Kalman update
        # in Joseph form keeps P positive definite), and only the excited ones are forgotten
        mask = np.array([excited, True, moving])
        # bounded least squares by an active set: a parameter the update would push out of
        # its bounds (the compliance's range, damping >= 0) is pinned at the bound and the
        # update redone for the others (clipping after a correlated update would move them
        # the wrong way)
        pinned = np.zeros(3, dtype=bool)
        theta = self.theta.copy()
        for _ in range(3):
            free = mask & ~pinned
            K = np.where(free, Pphi / S, 0.0)
            new = theta + K * (y - float(phi @ theta))
            lo = np.array([self._c_lo, -np.inf, -cfg.damping_max * max(new[0], 0.0)])
            hi = np.array([self._c_hi, np.inf, 0.0])
            out = free & ((new < lo) | (new > hi))
            out[1] = False  # d0's bounds are applied below
            if not out.any():
                break
            pinned |= out
            theta[out] = np.clip(new[out], lo[out], hi[out])
        self.theta = new
        A = np.eye(3) - np.outer(K, phi)
        P = A @ self.P @ A.T + r2 * np.outer(K, K)
        g = np.where(mask, 1.0 / math.sqrt(lam), 1.0)
        P = P * np.outer(g, g)
        # never more uncertain than the prior (bounded forgetting: no wind-up beyond it)
        g = np.minimum(1.0, np.sqrt(np.diag(self._P0) / np.maximum(np.diag(P), 1e-300)))
        P = P * np.outer(g, g)
        self.P = 0.5 * (P + P.T)
        if excited and not self._identified:
            self._identified, self._t_id = True, self._t_prev
        # bounds: compliance range, the surface window, never deeper than where force is felt,
        # damping >= 0 (beta = -b c <= 0) and at most damping_max
        self.theta[0] = min(max(self.theta[0], self._c_lo), self._c_hi)
        self.theta[1] = min(max(self.theta[1], -cfg.window_m), cfg.window_m, y)
        self.theta[2] = min(max(self.theta[2], -cfg.damping_max * self.theta[0]), 0.0)
        self.samples += 1
        names = [n for n, m in zip(("c", "d0", "damping"), mask) if m]
        self.last = self._estimate(True, "+".join(names), False)
        return self.last
