"""Metrics of a closed-loop run, computed from its log (the keys of ``metrics.json``).

The run log (:data:`LOG_KEYS`) has one row per MPC step: ``t`` (K,) [s]; ``q``, ``q_d`` (K, n)
[rad] (n joints); ``F_true``, ``F_est``, ``F_ref`` (K, 6) [N, N*m] (world frame, wrench the
robot exerts on the environment); ``F_min``, ``F_max`` (6,) [N, N*m]; ``tool_pos``,
``pos_ref`` (K, 3) [m] (the references the MPC tracked: on its clock, ``reference_delay_s``
(K,) [s] behind ``t``, and the position reference moved with a moved contact plane);
``solve_ms``, ``step_ms`` (K,) [ms]; ``fallback``, ``clamped`` (K,) bool; ``events`` (K,) int
(:class:`mpic.control.SafetyEvent` bits); ``limited`` (K,) bool (the 1 kHz command stream
could not reach the MPC's target within the period); ``contact_axis`` (int, 0-2: the world
axis nearest to the contact normal); ``contact_normal`` (3,) (the environment's outward unit
normal, world frame).

And one row per 1 kHz sample (M of them, K * substeps for a simulated run; M = 0: none
recorded): ``t_1k`` (M,) [s], the time at the end of the physics step; ``q_d_1k`` (M, n) [rad],
the joint command the robot received for that step; ``F_true_1k`` (M, 6) [N, N*m], the true
contact wrench after it. ``q0`` (n,) [rad] is where the run starts at rest (the command held
before the first sample); ``dq_max``, ``ddq_max``, ``dddq_max`` (n,) the robot's velocity
[rad/s], acceleration [rad/s^2] and jerk [rad/s^3] limits the command stream is judged by.
Optional: ``F_ref_period`` (K, 6), the reference averaged over the same physics steps as
``F_true`` (the control period before row k), which the rms force error compares ``F_true``
with (``F_ref`` otherwise).

Every force metric uses the TRUE contact force along the contact normal ``n``
(``contact_normal``), not along a world axis: a force task's ``F = F_true[:, :3] @ n`` with its
reference ``r = F_ref[:, :3] @ n`` (outward: pressing is negative, as ``reference.force``); the
chalk task's force into the board, along ``-n`` (pressing is positive, as
``reference.board_force``). Its path error lies in the plane normal to ``n``
(:func:`plane_basis`). For a normal along a world axis these are that axis' components.
Contact is ``|F| > cfg.metrics.contact_threshold_N`` (0.1 N by default). A metric that
cannot be computed (never in contact, never settled) is None (``null`` in JSON) and a sentence
saying why is appended to ``metrics["notes"]``.
"""

from __future__ import annotations

import math

import numpy as np

from mpic.robot import panda as _panda
from mpic.scenarios.config import ScenarioConfig

__all__ = [
    "LOG_KEYS",
    "check_log",
    "make_log",
    "force_metrics",
    "chalk_metrics",
    "common_metrics",
    "compute_metrics",
    "FORCE_KEYS",
    "CHALK_KEYS",
    "COMMON_KEYS",
    "SAFETY_KEYS",
    "safety_metrics",
    "command_rates",
    "plane_basis",
    "force_along",
    "axis_of",
    "setpoint",
]

#: Log entry -> expected shape ("K" = number of MPC steps, "M" = number of 1 kHz samples,
#: "n" = number of joints, () = scalar).
LOG_KEYS: dict[str, tuple] = {
    "t": ("K",),
    "q": ("K", "n"),
    "q_d": ("K", "n"),
    "F_true": ("K", 6),
    "F_est": ("K", 6),
    "F_ref": ("K", 6),
    "F_min": (6,),
    "F_max": (6,),
    "F_setpoint": (6,),
    "tool_pos": ("K", 3),
    "pos_ref": ("K", 3),
    "solve_ms": ("K",),
    "step_ms": ("K",),
    "fallback": ("K",),
    "clamped": ("K",),
    "events": ("K",),
    "limited": ("K",),
    "reference_delay_s": ("K",),
    "contact_axis": (),
    "contact_normal": (3,),
    "t_1k": ("M",),
    "q_d_1k": ("M", "n"),
    "F_true_1k": ("M", 6),
    "q0": ("n",),
    "dq_max": ("n",),
    "ddq_max": ("n",),
    "dddq_max": ("n",),
}

#: metrics.json keys of a force scenario, of the chalk scenario, and of every scenario.
FORCE_KEYS = (
    "contact_time_s",
    "settling_time_after_contact_s",
    "overshoot_pct",
    "steady_state_error_N",
    "force_min_N",
    "force_max_N",
    "constraint_violation_N",
    "rms_force_error_N",
    "rms_force_error_all_N",
    "drift_inplane_mm",
)
CHALK_KEYS = (
    "contact_time_s",
    "position_rms_mm",
    "position_max_mm",
    "force_mean_N",
    "force_rms_error_N",
    "contact_lost_s",
)
COMMON_KEYS = (
    "solve_ms_median",
    "solve_ms_p99",
    "solve_ms_max",
    "step_ms_median",
    "step_ms_max",
    "fallbacks",
    "clamped",
    "duration_s",
    "reference_delay_s",
)
#: metrics.json keys of every scenario from the 1 kHz log: force peak and command-rate limits.
SAFETY_KEYS = (
    "force_peak_N",
    "velocity_violations",
    "accel_violations",
    "jerk_violations",
    "stream_limited",
)


def check_log(log, keys=None) -> int:
    """Check that ``log`` has the entries ``keys`` (default all of :data:`LOG_KEYS`) with the
    right shapes; return K, the number of rows.

    The 1 kHz entries (shape ``"M"``) must share one length M (``t_1k``'s; 0 = none recorded);
    the per-joint entries (``"n"``) one number of joints n (``q0``'s, else ``q``'s).
    ``contact_normal`` must be finite and non-zero.

    Raises
    ------
    ValueError
        Naming the missing entry or the entry with the wrong shape.
    """
    keys = LOG_KEYS if keys is None else {k: LOG_KEYS[k] for k in keys}
    if "t" not in log:
        raise ValueError("log: missing entry 't' (K,) [s]")
    t = np.asarray(log["t"])
    if t.ndim != 1 or t.shape[0] < 1:
        raise ValueError(f"log['t']: expected shape (K,) with K >= 1, got {t.shape}")
    K = t.shape[0]
    M = None
    if any("M" in shape for shape in keys.values()):
        if "t_1k" not in log:
            raise ValueError("log: missing entry 't_1k' (M,) [s] (M = 0: no 1 kHz samples)")
        t1 = np.asarray(log["t_1k"])
        if t1.ndim != 1:
            raise ValueError(f"log['t_1k']: expected shape (M,), got {t1.shape}")
        M = t1.shape[0]
    n = None
    if any("n" in shape for shape in keys.values()):
        src = "q0" if "q0" in log else "q" if "q" in log else None
        if src is None:
            raise ValueError("log: missing entry 'q0' (n,) [rad] (the number of joints n)")
        n = np.shape(log[src])[-1] if np.ndim(log[src]) else None
    dims = {"K": K, "M": M, "n": n}
    for k, shape in keys.items():
        if k not in log:
            raise ValueError(f"log: missing entry {k!r}, expected shape {shape}")
        want = tuple(dims.get(s, s) if isinstance(s, str) else s for s in shape)
        got = np.shape(log[k])
        if got != want:
            raise ValueError(f"log[{k!r}]: expected shape {want}, got {got}")
    if "contact_axis" in keys and int(log["contact_axis"]) not in (0, 1, 2):
        raise ValueError(f"log['contact_axis']: expected 0, 1 or 2, got {log['contact_axis']!r}")
    if "contact_normal" in keys:
        c = np.asarray(log["contact_normal"], dtype=float)
        if not (np.all(np.isfinite(c)) and np.linalg.norm(c) > 0):
            raise ValueError(f"log['contact_normal']: expected a finite non-zero vector, got "
                             f"{c.tolist()!r}")
    return K


def _unit_normal(log) -> np.ndarray:
    n = np.asarray(log["contact_normal"], dtype=float)
    return n / np.linalg.norm(n)


def force_along(F, d) -> np.ndarray:
    """The force components of the wrenches ``F`` (..., 6) [N] along the unit vector ``d``
    (3,): ``F[..., :3] @ d`` (..,) [N]."""
    return np.asarray(F, dtype=float)[..., :3] @ np.asarray(d, dtype=float)


def axis_of(d) -> tuple[int, float] | None:
    """``(a, sign)`` if the unit vector ``d`` (3,) is exactly ``sign * e_a`` (a world axis),
    else None."""
    d = np.asarray(d, dtype=float)
    a = int(np.argmax(np.abs(d)))
    if abs(d[a]) == 1.0 and np.count_nonzero(d) == 1:
        return a, float(np.sign(d[a]))
    return None


def plane_basis(normal) -> np.ndarray:
    """Two orthonormal vectors spanning the plane normal to ``normal`` (3,), as rows (2, 3):
    the two world axes other than the one nearest the normal (in their order, x before y before
    z), projected into the plane and orthonormalised. For a normal along a world axis they are
    exactly the other two world axes (the board's y, z)."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    a = int(np.argmax(np.abs(n)))
    i, j = (k for k in range(3) if k != a)
    t1 = np.eye(3)[i] - n[i] * n
    t1 = t1 / np.linalg.norm(t1)
    t2 = np.eye(3)[j] - n[j] * n - (t1[j]) * t1
    t2 = t2 / np.linalg.norm(t2)
    return np.vstack([t1, t2])


def force_bounds_along(F_min, F_max, d) -> tuple[float, float]:
    """The wrench box's bounds ``(lo, hi)`` [N] on the force along ``d`` when ``d`` is a world
    axis (``sign * e_a``: the box's bounds of component a, swapped and negated for a negative
    sign); ``(-inf, inf)`` otherwise (a world box bounds no single oblique component)."""
    ax = axis_of(d)
    if ax is None:
        return -math.inf, math.inf
    a, sign = ax
    lo, hi = float(np.asarray(F_min)[a]), float(np.asarray(F_max)[a])
    return (lo, hi) if sign > 0 else (-hi, -lo)


_LOG_DTYPES = {"fallback": bool, "clamped": bool, "events": np.int64, "limited": bool}
_1K = ("t_1k", "q_d_1k", "F_true_1k")


def make_log(t, contact_axis: int, n_joints: int = 7, **entries) -> dict:
    """A complete run log from ``t`` (K,) [s] and any subset of the other entries.

    Missing entries get neutral values: zeros for the (K, .) arrays, an unbounded force box
    (``F_min = -inf``, ``F_max = +inf``), zero solve and step times, no fallback, clamp or
    stream limit; ``contact_normal`` the unit vector along ``contact_axis``; the per-joint
    entries with ``n_joints`` columns (unless ``q``, ``q_d``, ``q_d_1k`` or ``q0`` is given);
    no 1 kHz samples
    (M = 0) unless ``q_d_1k`` or ``F_true_1k`` is given (then ``t_1k`` defaults to M samples
    evenly over the run, the other one to zeros); ``q0`` the first row of ``q`` (else of
    ``q_d_1k``); the rate limits the Panda's (:mod:`mpic.robot.panda`). Useful for metrics and
    plots of logs from elsewhere (a real robot, another simulator) and in tests. (The Panda's
    rate limits for a 7-joint log; another arm's must be given.)

    Raises
    ------
    ValueError
        If an entry is unknown or has the wrong shape (:func:`check_log`).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] < 1:
        raise ValueError(f"t: expected shape (K,) with K >= 1, got {t.shape}")
    unknown = set(entries) - set(LOG_KEYS)
    if unknown:
        raise ValueError(f"entries: unknown log entries {sorted(unknown)}; known: {list(LOG_KEYS)}")
    K = t.shape[0]
    given_1k = [k for k in _1K if k in entries]
    M = np.shape(entries[given_1k[0]])[0] if given_1k else 0
    for key in ("q0", "q", "q_d", "q_d_1k"):
        if key in entries and np.ndim(entries[key]):
            n_joints = int(np.shape(entries[key])[-1])
            break
    log: dict = {"t": t, "contact_axis": int(contact_axis)}
    for k, shape in LOG_KEYS.items():
        if k in ("t", "contact_axis"):
            continue
        if k in entries:
            log[k] = np.asarray(entries[k], dtype=_LOG_DTYPES.get(k, float))
        elif k == "F_min":
            log[k] = np.full(6, -np.inf)
        elif k == "F_max":
            log[k] = np.full(6, np.inf)
        elif k == "F_setpoint":  # the task's final value: by default the reference's
            log[k] = np.asarray(log["F_ref"], dtype=float)[-1].copy()
        elif k == "contact_normal":
            log[k] = np.eye(3)[int(contact_axis) if int(contact_axis) in (0, 1, 2) else 0]
        elif k == "t_1k":
            log[k] = t[0] + (np.arange(M) + 1.0) * (_sample_dt(t) * K / M if M else 0.0)
        elif k == "q0":
            log[k] = (np.asarray(entries["q"], dtype=float)[0] if "q" in entries else
                      np.asarray(entries["q_d_1k"], dtype=float)[0] if "q_d_1k" in entries
                      and M else np.zeros(n_joints))
        elif k in ("dq_max", "ddq_max", "dddq_max"):
            if n_joints != _panda.N_JOINTS:
                raise ValueError(f"{k}: expected the robot's limits ({n_joints} values) for a "
                                 f"log of {n_joints} joints (the default is the Panda's, 7)")
            log[k] = np.array(getattr(_panda, k.upper()), dtype=float)
        else:
            dims = {"K": K, "M": M, "n": n_joints}
            want = tuple(dims.get(d, d) if isinstance(d, str) else d for d in shape)
            log[k] = np.zeros(want, dtype=_LOG_DTYPES.get(k, float))
    check_log(log)
    return log


def setpoint(log) -> np.ndarray:
    """The task's final wrench (6,) [N, N*m]: the log's ``F_setpoint`` (the task's reference
    at the end of the run, on the run's clock), else the logged reference's last row."""
    if "F_setpoint" in log:
        return np.asarray(log["F_setpoint"], dtype=float)
    return np.asarray(log["F_ref"], dtype=float)[-1]


def _num(x) -> float | None:
    """A JSON-friendly float (None for NaN / missing)."""
    if x is None:
        return None
    x = float(x)
    return None if math.isnan(x) else x


def _sample_dt(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if t.shape[0] > 1 else 0.01


def _contact_index(F_axis: np.ndarray, threshold: float) -> int | None:
    idx = np.flatnonzero(np.abs(F_axis) > threshold)
    return int(idx[0]) if idx.size else None


def inplane_drift_mm(log, c: int) -> float | None:
    """The largest distance [mm] the tool moves in the surface plane (normal to
    ``contact_normal``, :func:`plane_basis`) from its position at row ``c`` (the contact) to
    the end of the run."""
    pos = np.asarray(log["tool_pos"], dtype=float)
    d = (pos[c:] - pos[c]) @ plane_basis(log["contact_normal"]).T
    return _num(1e3 * np.max(np.linalg.norm(d, axis=1)))


def force_metrics(log, cfg: ScenarioConfig) -> dict:
    """Metrics of a force scenario (constant or sine force reference).

    With ``F``, ``r`` the true force and its reference along the outward contact normal
    (``contact_normal``), ``c`` the first
    row in contact and ``t_c = t[c]``:

    * ``contact_time_s`` -- ``t_c``: the first time ``|F| > contact_threshold_N`` (0.1 N) [s].
    * ``settling_time_after_contact_s`` -- ``t_s - t_c`` where ``t_s`` is the first time from
      which ``|F - r| <= settle_band_pct/100 * |r|`` (5 %) holds for every later row until the
      end of the run; None if the last row is outside the band [s].
    * ``overshoot_pct`` -- ``100 * max(0, max_{i >= c} sign(r_i) (F_i - r_i)) / max_{i >= c}|r_i|``:
      the largest excess beyond the reference in the reference's direction after contact, in %
      of |reference| (0 if the force never passes the reference).
    * ``steady_state_error_N`` -- mean ``|F - r|`` over the last ``steady_window_s`` (1 s) [N].
    * ``force_min_N``, ``force_max_N`` -- extremes of ``F`` over the run [N].
    * ``constraint_violation_N`` -- ``max(0, max_{i,j} F_true[i,j] - F_max[j],
      F_min[j] - F_true[i,j])`` over all rows and the six components with a finite bound: the
      largest excess of the true wrench beyond the force box [N] (0 if none).
    * ``rms_force_error_N`` -- rms of ``F - r̄`` over the rows from contact on, from
      ``metrics.force_rms_from_s`` on, where the reference wrench lies inside the box,
      ``F_min <= F_ref <= F_max`` [N]; ``rms_force_error_all_N`` the same from contact on.
      ``r̄`` is the reference averaged over the period ``F`` is (``F_ref_period``; ``r``
      without it): ``F_true`` is the mean over the control period before ``t``, centred
      half a period earlier, so against ``r(t)`` a force that tracks its reference exactly
      showed a half-period lag (force-sine: 0.05 N rms of 5 N sin(pi t)).

    For a constant-force task (``reference.kind == "force"``) ``r`` is the setpoint, the task's
    final value (:func:`setpoint`), not the ramp towards it the MPC may be given: settling and
    overshoot are those of the setpoint, also when a guarded approach delayed the reference.

    Parameters
    ----------
    log : mapping
        The run log (:data:`LOG_KEYS`).
    cfg : ScenarioConfig
        The run's config (its ``metrics`` section sets the thresholds).

    Returns
    -------
    dict
        The keys :data:`FORCE_KEYS` (float or None) and ``notes`` (list of str).
    """
    K = check_log(log, ("t", "F_true", "F_ref", "F_min", "F_max", "contact_normal", "tool_pos"))
    mc = cfg.metrics
    n = _unit_normal(log)
    t = np.asarray(log["t"], dtype=float)
    F_all = np.asarray(log["F_true"], dtype=float)
    F = force_along(F_all, n)
    R_all = np.asarray(log["F_ref"], dtype=float)
    r = force_along(R_all, n)
    if cfg.reference.kind == "force":
        # a constant-force task is judged against its setpoint (the task's final value, on
        # the run's clock: a reference a guarded approach delayed may not have reached it),
        # not the ramp towards it the MPC may be given
        r = np.full_like(r, float(force_along(setpoint(log)[None, :], n)[0]))
    F_min = np.asarray(log["F_min"], dtype=float)
    F_max = np.asarray(log["F_max"], dtype=float)
    notes: list[str] = []
    out: dict = dict.fromkeys(FORCE_KEYS)

    out["force_min_N"] = _num(np.min(F))
    out["force_max_N"] = _num(np.max(F))
    with np.errstate(invalid="ignore"):
        excess = np.maximum(F_all - F_max[None, :], F_min[None, :] - F_all)
    excess = excess[:, np.isfinite(F_min) | np.isfinite(F_max)]
    out["constraint_violation_N"] = float(max(0.0, np.max(excess))) if excess.size else 0.0

    window = t > t[-1] - mc.steady_window_s + 0.5 * _sample_dt(t)  # the last window/dt rows
    if t[-1] - t[0] < mc.steady_window_s:
        notes.append(
            f"steady_state_error_N: run shorter than steady_window_s = {mc.steady_window_s} s; "
            "averaged over the whole run"
        )
    out["steady_state_error_N"] = _num(np.mean(np.abs(F[window] - r[window])))

    c = _contact_index(F, mc.contact_threshold_N)
    if c is None:
        notes.append(
            f"never in contact: |F_true . n| (n = contact_normal {np.round(n, 6).tolist()}) "
            f"never exceeded contact_threshold_N = {mc.contact_threshold_N} N; contact, "
            f"settling, overshoot "
            "and rms metrics are undefined"
        )
        out["notes"] = notes
        return out
    out["contact_time_s"] = float(t[c])
    out["drift_inplane_mm"] = inplane_drift_mm(log, c)

    # settling: first row from which |F - r| stays within the band to the end
    band = mc.settle_band_pct / 100.0 * np.abs(r)
    outside = np.flatnonzero(np.abs(F[c:] - r[c:]) > band[c:])
    if outside.size == 0:
        out["settling_time_after_contact_s"] = 0.0
    elif outside[-1] == K - 1 - c:
        notes.append(
            f"never settled: the force is outside +-{mc.settle_band_pct} % of the reference at "
            "the end of the run"
        )
    else:
        out["settling_time_after_contact_s"] = float(t[c + outside[-1] + 1] - t[c])

    ref_mag = float(np.max(np.abs(r[c:])))
    if ref_mag > 0:
        over = np.max(np.sign(r[c:]) * (F[c:] - r[c:]))
        out["overshoot_pct"] = float(100.0 * max(0.0, over) / ref_mag)
    else:
        notes.append("overshoot_pct: the reference is zero after contact")

    if cfg.reference.kind == "force_sine":
        for key in ("settling_time_after_contact_s", "overshoot_pct", "steady_state_error_N"):
            out[key] = None
        notes.append("settling, overshoot and steady-state error are those of a setpoint; the "
                     "sine reference has none (see constraint_violation_N, rms_force_error_N)")
    inside = np.all((R_all >= F_min[None, :]) & (R_all <= F_max[None, :]), axis=1)
    inside[:c] = False
    after = inside & (t >= t[0] + mc.force_rms_from_s)
    r_bar = r
    if "F_ref_period" in log and cfg.reference.kind != "force":
        r_bar = force_along(np.asarray(log["F_ref_period"], dtype=float), n)
    if np.any(inside):
        out["rms_force_error_all_N"] = float(np.sqrt(np.mean((F[inside] - r_bar[inside]) ** 2)))
    if np.any(after):
        out["rms_force_error_N"] = float(np.sqrt(np.mean((F[after] - r_bar[after]) ** 2)))
    else:
        notes.append("rms_force_error_N: the reference never lies inside the force box")
    out["notes"] = notes
    return out


def chalk_metrics(log, cfg: ScenarioConfig) -> dict:
    """Metrics of the chalk (hybrid force/motion) scenario.

    The path error lies in the plane normal to the contact normal ``n`` (``contact_normal``;
    :func:`plane_basis`: y, z for the board); the force is the one into the board, along
    ``-n``. Position and force metrics are taken over the rows with
    ``t >= cfg.metrics.settle_s`` (2 s: after the initial offset is corrected):

    * ``contact_time_s`` -- first time ``|F| > contact_threshold_N`` [s].
    * ``position_rms_mm`` -- ``1000 * sqrt(mean ||e||^2)``, ``e`` the in-plane error
      ``tool_pos - pos_ref`` [mm]; ``position_max_mm`` -- ``1000 * max ||e||`` [mm].
    * ``force_mean_N`` -- mean of ``F`` [N]; ``force_rms_error_N`` -- rms of ``F - r`` [N].
    * ``contact_lost_s`` -- time with ``|F| < contact_lost_N`` (0.5 N) after the first contact,
      the number of such rows times the sample period [s].

    Returns
    -------
    dict
        The keys :data:`CHALK_KEYS` (float or None) and ``notes`` (list of str).
    """
    check_log(log, ("t", "F_true", "F_ref", "tool_pos", "pos_ref", "contact_normal"))
    mc = cfg.metrics
    n = _unit_normal(log)
    t = np.asarray(log["t"], dtype=float)
    F = force_along(log["F_true"], -n)
    r = force_along(log["F_ref"], -n)
    e = (np.asarray(log["tool_pos"], dtype=float) - np.asarray(log["pos_ref"], dtype=float)
         ) @ plane_basis(n).T
    notes: list[str] = []
    out: dict = dict.fromkeys(CHALK_KEYS)

    after = t >= mc.settle_s - 1e-12
    if not np.any(after):
        notes.append(
            f"run ends before metrics.settle_s = {mc.settle_s} s: position and force metrics "
            "are undefined"
        )
    else:
        dist = np.linalg.norm(e[after], axis=1)
        out["position_rms_mm"] = float(1000.0 * np.sqrt(np.mean(dist**2)))
        out["position_max_mm"] = float(1000.0 * np.max(dist))
        out["force_mean_N"] = float(np.mean(F[after]))
        out["force_rms_error_N"] = float(np.sqrt(np.mean((F[after] - r[after]) ** 2)))

    c = _contact_index(F, mc.contact_threshold_N)
    if c is None:
        notes.append(
            f"never in contact: |F_true . n| (n = contact_normal {np.round(n, 6).tolist()}) "
            f"never exceeded contact_threshold_N = {mc.contact_threshold_N} N; "
            "contact_lost_s is undefined"
        )
    else:
        out["contact_time_s"] = float(t[c])
        lost = int(np.count_nonzero(np.abs(F[c:]) < mc.contact_lost_N))
        out["contact_lost_s"] = float(lost * _sample_dt(t))
    out["notes"] = notes
    return out


def common_metrics(log) -> dict:
    """Timing and safety metrics of any run.

    * ``solve_ms_median``, ``solve_ms_p99``, ``solve_ms_max`` -- median, 99th percentile
      (linear interpolation) and maximum of the MPC solve time per step [ms], NaN rows (steps
      without a solve) ignored; ``step_ms_median``, ``step_ms_max`` -- the same for the whole
      controller step [ms].
    * ``fallbacks`` -- number of steps whose command came from a fallback; ``clamped`` --
      number of steps whose command was rate- or limit-clamped.
    * ``duration_s`` -- simulated time covered, K rows times the sample period [s].
    * ``reference_delay_s`` -- how far the MPC's references ran behind the run's clock at the
      end [s] (0 without a guarded approach; the log's ``reference_delay_s``, 0 when absent):
      the log's ``F_ref`` and ``pos_ref`` are on the MPC's clock, so the tracking metrics judge
      what it tracked, and this says how late the task is.
    """
    K = check_log(log, ("t", "solve_ms", "step_ms", "fallback", "clamped"))
    t = np.asarray(log["t"], dtype=float)
    out: dict = {}
    for name in ("solve_ms", "step_ms"):
        x = np.asarray(log[name], dtype=float)
        x = x[np.isfinite(x)]
        if x.size == 0:
            out.update({f"{name}_median": None, f"{name}_max": None})
            if name == "solve_ms":
                out["solve_ms_p99"] = None
            continue
        out[f"{name}_median"] = float(np.median(x))
        if name == "solve_ms":
            out["solve_ms_p99"] = float(np.percentile(x, 99))
        out[f"{name}_max"] = float(np.max(x))
    out["fallbacks"] = int(np.count_nonzero(np.asarray(log["fallback"], dtype=bool)))
    out["clamped"] = int(np.count_nonzero(np.asarray(log["clamped"], dtype=bool)))
    out["duration_s"] = float(K * _sample_dt(t))
    delay = log.get("reference_delay_s")
    out["reference_delay_s"] = 0.0 if delay is None or len(delay) == 0 else float(delay[-1])
    return {k: out[k] for k in COMMON_KEYS}


def command_rates(q_d_1k, q0, dt: float):
    """The command stream as libfranka sees it: finite differences of consecutive commands
    ``q_d_1k`` (M, n) [rad] sampled every ``dt`` [s], the robot at rest at ``q0`` (n,) before
    the first: ``dq = Δq/dt``, ``ddq = Δdq/dt``, ``dddq = Δddq/dt``, each (M, n) [rad/s, rad/s^2,
    rad/s^3] (row i at sample i)."""
    q = np.asarray(q_d_1k, dtype=float)
    q0 = np.asarray(q0, dtype=float)
    X = np.vstack([np.tile(q0, (3, 1)), q])
    dq = np.diff(X, axis=0) / dt
    ddq = np.diff(dq, axis=0) / dt
    dddq = np.diff(ddq, axis=0) / dt
    return dq[2:], ddq[1:], dddq


def safety_metrics(log, cfg: ScenarioConfig | None = None) -> dict:
    """Whole-run metrics from the 1 kHz log (every sample, transitions included).

    * ``force_peak_N`` -- ``max_i |F_true_1k[i, :3] . contact_normal|``: the largest true force
      along the environment normal at any physics step [N] (an impact the 10 ms means hide).
    * ``velocity_violations``, ``accel_violations``, ``jerk_violations`` -- the number of 1 kHz
      samples at which some joint's commanded velocity, acceleration or jerk
      (:func:`command_rates` of ``q_d_1k`` from rest at ``q0``, ``dt`` the spacing of ``t_1k``,
      or ``cfg.physics_dt`` for a single sample) exceeds ``dq_max``, ``ddq_max``,
      ``dddq_max``: what a real Panda would reject.
    * ``stream_limited`` -- MPC steps whose target the command stream could not reach within
      the period (``limited``).

    Without 1 kHz samples (M = 0) the first four are None, with a note.

    Returns
    -------
    dict
        The keys :data:`SAFETY_KEYS` and ``notes`` (list of str).
    """
    check_log(log, ("t", "limited", "contact_normal", "t_1k", "q_d_1k", "F_true_1k", "q0",
                    "dq_max", "ddq_max", "dddq_max"))
    out: dict = dict.fromkeys(SAFETY_KEYS)
    notes: list[str] = []
    out["stream_limited"] = int(np.count_nonzero(np.asarray(log["limited"], dtype=bool)))
    t1 = np.asarray(log["t_1k"], dtype=float)
    M = t1.shape[0]
    if M == 0:
        notes.append("no 1 kHz samples in the log: force_peak_N and the rate violations are "
                     "undefined")
        out["notes"] = notes
        return out
    n = np.asarray(log["contact_normal"], dtype=float)
    norm = np.linalg.norm(n)
    F = np.asarray(log["F_true_1k"], dtype=float)[:, :3]
    out["force_peak_N"] = float(np.max(np.abs(F @ (n / norm)))) if norm > 0 else None
    if norm == 0:
        notes.append("force_peak_N: contact_normal is zero")
    if M > 1:
        dt = float(np.median(np.diff(t1)))
    elif cfg is not None:
        dt = float(cfg.physics_dt)
    else:
        dt = 1e-3
    rates = command_rates(log["q_d_1k"], log["q0"], dt)
    for key, x, lim in zip(("velocity_violations", "accel_violations", "jerk_violations"),
                           rates, (log["dq_max"], log["ddq_max"], log["dddq_max"])):
        over = np.abs(x) > np.asarray(lim, dtype=float)[None, :]
        out[key] = int(np.count_nonzero(over.any(axis=1)))
    out["notes"] = notes
    return out


def compute_metrics(log, cfg: ScenarioConfig) -> dict:
    """All metrics of a run: the scenario's own (by ``cfg.reference.kind``: ``force`` and
    ``force_sine`` -> :func:`force_metrics`, ``lissajous`` -> :func:`chalk_metrics`) followed
    by :func:`common_metrics` and :func:`safety_metrics`, plus ``scenario`` (the name) and
    ``notes``.

    Returns
    -------
    dict
        JSON-serialisable: floats, ints, None, str and a list of str.
    """
    if not isinstance(cfg, ScenarioConfig):
        raise ValueError(f"cfg: expected a ScenarioConfig, got {type(cfg).__name__}")
    check_log(log)
    kind = cfg.reference.kind
    own = chalk_metrics(log, cfg) if kind == "lissajous" else force_metrics(log, cfg)
    notes = own.pop("notes")
    safety = safety_metrics(log, cfg)
    notes += safety.pop("notes")
    out = {"scenario": cfg.name}
    out.update(own)
    out.update(common_metrics(log))
    out.update(safety)
    out["notes"] = notes
    return out
