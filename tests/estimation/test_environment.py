"""The online environment estimator on synthetic data with a known stiffness and surface."""

import math

import numpy as np
import pytest

from mpic.estimation.environment import EnvironmentEstimator, EstimatorConfig

N = np.array([0.0, 0.0, 1.0])  # outward normal
C = np.array([0.5, 0.0, 0.2])  # modelled surface point


def _wrench(f):
    """The wrench of a pressing force f [N] along -N (robot-on-environment sign)."""
    return np.array([0.0, 0.0, -f, 0.0, 0.0, 0.0])


def _press(est, k, d0, forces, dt=0.01, t0=0.0, depth_noise=0.0, force_noise=0.0, seed=0):
    """Feed samples of a spring f = k (d - d0) at the given pressing forces; return the last
    estimate and the list of all."""
    rng = np.random.default_rng(seed)
    out = []
    for i, f in enumerate(forces):
        d = d0 + (0.0 if math.isinf(k) else f / k) + depth_noise * rng.standard_normal()
        fm = f + force_noise * rng.standard_normal()
        out.append(est.update(t0 + i * dt, C - d * N, _wrench(fm)))
    return out[-1], out


def _ramp(n=80, f_max=2.0, rise=40):
    return np.minimum(f_max, f_max * np.arange(1, n + 1) / rise)


@pytest.mark.parametrize("k_true", [50.0, 150.0, 500.0, 1500.0, 5000.0])
@pytest.mark.parametrize("d0_true", [0.0, -0.01, 0.004])
def test_converges_to_the_true_stiffness_and_surface(k_true, d0_true):
    est = EnvironmentEstimator(N, C, stiffness=500.0)
    forces = _ramp()
    last, all_ = _press(est, k_true, d0_true, forces, depth_noise=1e-5, force_noise=0.005)
    assert last.identified and last.in_contact
    assert abs(last.stiffness - k_true) / k_true < 0.05
    # the model predicts the depth at the operating force; d0 itself is as good as the
    # residual model error (0.1 N through the compliance) lets it be on a soft surface
    assert abs(last.d0 + last.compliance * 2.0 - (d0_true + 2.0 / k_true)) < 2e-4
    assert abs(last.d0 - d0_true) < max(2e-4, 0.03 * 2.0 / k_true)
    assert np.allclose(last.point, C - last.d0 * N)
    assert last.planning_stiffness == pytest.approx(last.stiffness)
    assert last.confidence > (0.8 if k_true >= 150 else 0.4)
    # within 20 % after 0.3 s of contact
    assert abs(all_[30].stiffness - k_true) / k_true < 0.2


def test_damping_is_identified_and_removes_its_bias():
    """A Kelvin-Voigt surface (k = 150 N/m, b = 5 N*s/m, the foam's) pressed with a varying
    speed: the damping term is estimated and the stiffness is not biased by it."""
    k, b, dt = 150.0, 5.0, 0.01
    t = np.arange(100) * dt
    d = 0.013 * (1 - np.cos(np.pi * np.minimum(t / 0.6, 1.0))) / 2  # to 13 mm and stop
    v = np.gradient(d, dt)
    f = k * d + b * v
    for damping_max, tol in ((100.0, 0.05), (0.0, None)):
        est = EnvironmentEstimator(N, C, 500.0, EstimatorConfig(damping_max=damping_max))
        for ti, di, fi in zip(t, d, f):
            e = est.update(ti, C - di * N, _wrench(fi))
        if tol is not None:
            assert abs(e.stiffness - k) / k < tol and e.damping == pytest.approx(b, rel=0.2)
            with_damping = e.stiffness
        else:
            assert e.damping == 0.0
    assert abs(with_damping - k) < abs(e.stiffness - k)  # the spring-only fit is biased


def test_rigid_surface_reaches_the_stiffness_bound():
    est = EnvironmentEstimator(N, C, stiffness=500.0, config=EstimatorConfig(k_max=1e6))
    last, _ = _press(est, math.inf, 0.0, _ramp(), depth_noise=1e-6)
    assert last.stiffness > 5e4  # beyond what any MPC grid resolves: the rigid limit
    assert last.compliance < 2e-5
    # compliance form: a rigid prior (inf) is a compliance of 0, no division
    est = EnvironmentEstimator(N, C, stiffness=math.inf, config=EstimatorConfig(k_max=math.inf))
    assert est.last.compliance == 0.0 and math.isinf(est.last.stiffness)


def test_no_update_out_of_contact_and_without_excitation():
    est = EnvironmentEstimator(N, C, stiffness=500.0)
    # free motion, far from and beyond the surface: nothing changes
    for i in range(50):
        e = est.update(0.01 * i, C - (0.02 - 0.001 * i) * N, _wrench(0.0))
        assert not e.in_contact and e.updated == "none"
    assert e.stiffness == 500.0 and e.d0 == 0.0 and e.confidence == 0.0
    assert e.samples == 0
    # a constant force (no excitation) at a depth the prior does not explain: the compliance
    # is never updated from it, its covariance does not grow (no wind-up)
    P0 = est.P.copy()
    last, all_ = _press(est, 100.0, 0.0, np.full(200, 1.0), t0=1.0)
    assert all(e.updated == "none" for e in all_)
    assert last.stiffness == 500.0 and not last.identified
    assert last.planning_stiffness == est.config.k_max  # cautious until identified
    assert np.array_equal(est.P, P0)


def test_held_compliance_does_not_wind_up_after_identification():
    est = EnvironmentEstimator(N, C, stiffness=500.0)
    _press(est, 800.0, 0.0, _ramp())
    k = est.last.stiffness
    p00, rejected = [], []
    for i in range(300):  # the force held: once the mean has caught up, no new direction
        e = est.update(1.0 + 0.01 * i, C - (2.0 / 800.0) * N, _wrench(2.0))
        rejected.append(e.rejected)
        if e.updated == "d0":
            p00.append(est.P[0, 0])
        assert np.all(np.linalg.eigvalsh(est.P) > 0)  # stays positive definite
    assert e.updated == "d0" and len(p00) > 200 and not any(rejected)
    assert np.ptp(p00) == 0.0  # the compliance's variance does not grow
    assert e.stiffness == pytest.approx(k, rel=1e-6)
    assert abs(e.d0) < 1e-5


def test_bounds_hold():
    cfg = EstimatorConfig(k_min=100.0, k_max=2000.0, window_m=0.005)
    est = EnvironmentEstimator(N, C, stiffness=500.0, config=cfg)
    last, all_ = _press(est, 20.0, 0.0, _ramp())  # softer than k_min
    assert all(100.0 <= e.stiffness <= 2000.0 for e in all_)
    assert last.stiffness == pytest.approx(100.0)
    est.reset()
    last, all_ = _press(est, 500.0, -0.003, _ramp())  # 3 mm before the model's: inside
    assert all(-0.005 <= e.d0 <= 0.005 for e in all_) and last.d0 == pytest.approx(-0.003,
                                                                                abs=1e-4)
    est.reset()
    last, all_ = _press(est, 500.0, 0.02, _ramp())  # 20 mm beyond: the window holds
    assert all(-0.005 <= e.d0 <= 0.005 for e in all_)
    est.reset()  # 20 mm before: force is felt outside the window, that depth wins
    last, all_ = _press(est, 500.0, -0.02, _ramp())
    assert all(e.d0 <= -0.02 + f / 500.0 + 1e-12 for e, f in zip(all_, _ramp()) if e.samples)
    est.reset()
    last, all_ = _press(est, math.inf, 0.0, _ramp())
    assert last.stiffness == pytest.approx(2000.0)
    # never deeper than where force is felt: d0 <= the depth of the contact sample
    est = EnvironmentEstimator(N, C, stiffness=500.0)
    for e, f in zip(_press(est, 300.0, 0.002, _ramp())[1], _ramp()):
        assert e.d0 <= 0.002 + f / 300.0 + 1e-12


def test_outliers_are_rejected_and_a_persistent_change_accepted():
    est = EnvironmentEstimator(N, C, stiffness=500.0)
    _press(est, 1000.0, 0.0, _ramp())
    k, d0 = est.last.stiffness, est.last.d0
    # one spike of the depth (a kinematic glitch) and one of the force
    e = est.update(0.80, C - 0.01 * N, _wrench(2.0))
    assert e.rejected and e.stiffness == k and e.d0 == d0
    e = est.update(0.81, C - 0.002 * N, _wrench(9.0))
    assert e.rejected and e.stiffness == k
    last, _ = _press(est, 1000.0, 0.0, np.full(20, 2.0), t0=0.82)
    assert last.stiffness == pytest.approx(k, rel=0.01) and abs(last.d0) < 5e-5
    # the surface really moves by 3 mm: after outlier_reaccept samples the estimator re-opens
    last, all_ = _press(est, 1000.0, 0.003, 2.0 + 0.3 * np.sin(np.arange(60) / 3.0), t0=1.02)
    assert any(e.rejected for e in all_[:3])
    assert abs(last.d0 - 0.003) < 2e-4


def test_force_lag_is_matched_on_the_depth():
    """A lagged force sensor (first order, 10 ms) during a fast press: with force_lag_s the
    depth is lagged alike and the estimate stays unbiased."""
    k, lag, dt = 2000.0, 0.01, 0.01
    t = np.arange(60) * dt
    d = 0.002 * np.minimum(t / 0.2, 1.0)
    f_true = k * d
    f_meas = np.zeros_like(f_true)
    a = math.exp(-dt / lag)
    for i in range(1, len(t)):  # exact sampled first-order lag of a piecewise-linear input
        f_meas[i] = a * f_meas[i - 1] + (1 - a) * f_true[i]
    for lag_s, tol in ((lag, 0.03), (0.0, None)):
        est = EnvironmentEstimator(N, C, 500.0, EstimatorConfig(force_lag_s=lag_s))
        for ti, di, fi in zip(t, d, f_meas):
            e = est.update(ti, C - di * N, _wrench(fi))
        if tol is not None:
            assert abs(e.stiffness - k) / k < tol
            matched = e.stiffness
    assert abs(matched - k) <= abs(e.stiffness - k) + 1e-9


def test_cautious_planning_and_blend():
    cfg = EstimatorConfig(k_max=1e5, blend_s=0.1)
    est = EnvironmentEstimator(N, C, stiffness=500.0, config=cfg)
    assert est.last.planning_stiffness == 1e5 and est.last.stiffness == 500.0
    _, all_ = _press(est, 800.0, 0.0, _ramp())
    ident = [i for i, e in enumerate(all_) if e.identified]
    i0 = ident[0]
    assert all(e.planning_stiffness == 1e5 for e in all_[:i0])
    # the planning compliance moves linearly to the estimate over blend_s
    assert all_[i0].planning_stiffness > 3 * all_[i0].stiffness
    assert all_[i0 + 12].planning_stiffness == pytest.approx(all_[i0 + 12].stiffness)
    est2 = EnvironmentEstimator(N, C, 500.0, EstimatorConfig(cautious=False))
    assert est2.last.planning_stiffness == 500.0


def test_reset_and_input_checks():
    est = EnvironmentEstimator(N, C, stiffness=500.0)
    _press(est, 1000.0, 0.001, _ramp())
    est.reset()
    assert est.last.stiffness == 500.0 and est.last.d0 == 0.0 and est.samples == 0
    e = est.update(0.0, np.array([np.nan, 0, 0]), _wrench(1.0))
    assert not e.in_contact and e.updated == "none"
    with pytest.raises(ValueError, match="normal"):
        EnvironmentEstimator([0, 0, 0], C, 500.0)
    with pytest.raises(ValueError, match=r"stiffness: expected a value > 0 \(inf allowed\), got"):
        EnvironmentEstimator(N, C, -1.0)
    with pytest.raises(ValueError, match=r"window_m: expected a finite value > 0, got 0.0"):
        EstimatorConfig(window_m=0.0)
    with pytest.raises(ValueError, match=r"force_noise_N: expected a finite value >= 0, got"):
        EstimatorConfig(force_noise_N=-1.0)
    with pytest.raises(ValueError, match="k_min, k_max"):
        EstimatorConfig(k_min=10.0, k_max=5.0)
    with pytest.raises(ValueError, match=r"^forgetting: expected a finite value in \(0, 1\], "
                                         r"got 1.5$"):
        EstimatorConfig(forgetting=1.5)
    with pytest.raises(ValueError, match=r"^outlier_reaccept: expected an int >= 1, got 0$"):
        EstimatorConfig(outlier_reaccept=0)
    with pytest.raises(ValueError, match=r"^outlier_reaccept: expected an int >= 1, got 2.0$"):
        EstimatorConfig(outlier_reaccept=2.0)
    with pytest.raises(ValueError, match=r"^normal: expected a non-zero vector of finite length, "
                                         r"got array\(\[0., 0., 0.\]\)$"):
        EnvironmentEstimator([0, 0, 0], C, 500.0)
    with pytest.raises(ValueError, match=r"^normal: expected shape \(3,\), got \(2,\)$"):
        EnvironmentEstimator([0, 1.0], C, 500.0)
