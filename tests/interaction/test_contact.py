"""Contact models: threshold with hysteresis (16), geometric environment (17), smooth indicator."""

from __future__ import annotations

import numpy as np
import pytest

from mpic.interaction import contact as ct
from mpic.robot.chain import rot_x, rot_z


# ------------------------------------------------------------------------------------------
# threshold (16)
# ------------------------------------------------------------------------------------------
def test_threshold_with_hysteresis_sequence():
    eps = np.array([1.0, 1.0, 1.0, 0.1, 0.1, 0.1])
    hys = np.array([0.5, 0.5, 0.5, 0.05, 0.05, 0.05])
    tc = ct.ThresholdContact(eps, hys)
    z = lambda fz: np.array([0.0, 0.0, fz, 0.0, 0.0, 0.0])
    # pressing down gives negative F_z: |F_z| is what counts
    seq = [(-0.9, False), (-1.1, True), (-0.7, True), (-0.51, True), (-0.49, False),
           (-0.9, False), (1.2, True), (0.4, False)]  # fmt: skip
    for fz, expected in seq:
        mask = tc.update(z(fz))
        assert mask[2] == expected, (fz, mask)
        assert not mask[[0, 1, 3, 4, 5]].any()
    tc.reset()
    assert not tc.in_contact.any()
    # moments use their own thresholds
    assert tc.update(np.array([0, 0, 0, 0.0, 0.2, 0]))[4]


def test_threshold_without_hysteresis_is_eq16():
    tc = ct.ThresholdContact(np.full(6, 2.0))
    F = np.array([2.5, -1.0, -3.0, 0.0, 2.0, -2.1])
    assert tc.update(F).tolist() == [True, False, True, False, False, True]
    assert tc.update(np.zeros(6)).tolist() == [False] * 6


def test_masked_stiffness():
    K = np.diag([1.0, 2.0, np.inf, 4.0, 5.0, 6.0])
    K[0, 1] = K[1, 0] = 0.5
    m = np.array([True, False, True, False, False, False])
    Km = ct.masked_stiffness(K, m)
    assert Km[0, 0] == 1.0 and Km[2, 2] == np.inf
    assert Km[0, 1] == 0.0 and Km[1, 1] == 0.0 and Km[3, 3] == 0.0


def test_threshold_bad_input():
    with pytest.raises(ValueError, match=r"epsilon: expected shape \(6,\)"):
        ct.ThresholdContact(np.ones(3))
    with pytest.raises(ValueError, match="epsilon: expected values > 0"):
        ct.ThresholdContact(np.zeros(6))
    with pytest.raises(ValueError, match="hysteresis: expected hysteresis <= epsilon"):
        ct.ThresholdContact(np.ones(6), np.full(6, 2.0))
    with pytest.raises(ValueError, match="hysteresis: expected finite values >= 0"):
        ct.ThresholdContact(np.ones(6), -np.ones(6))
    tc = ct.ThresholdContact(np.ones(6))
    with pytest.raises(ValueError, match=r"F_ext_task: expected shape \(6,\)"):
        tc.update(np.zeros(3))
    with pytest.raises(ValueError, match="F_ext_task: expected finite"):
        tc.update(np.full(6, np.nan))
    with pytest.raises(ValueError, match="mask: expected a bool array"):
        ct.masked_stiffness(np.eye(6), np.ones(6))


# ------------------------------------------------------------------------------------------
# smooth indicator
# ------------------------------------------------------------------------------------------
def test_contact_indicator_shape_and_derivative():
    band = 4e-3
    assert ct.contact_indicator(-band, band) == (0.0, 0.0)
    assert ct.contact_indicator(band, band) == (1.0, 0.0)
    s0, ds0 = ct.contact_indicator(0.0, band)
    assert s0 == pytest.approx(0.5) and ds0 == pytest.approx(1.5 / band)
    d = np.linspace(-band, band, 401)
    s = np.array([ct.contact_indicator(x, band)[0] for x in d])
    assert np.all(np.diff(s) >= 0) and s[0] == 0.0 and s[-1] == 1.0
    h = 1e-8
    for x in np.linspace(-0.6 * band, 0.6 * band, 36):
        fd = (ct.contact_indicator(x + h, band)[0] - ct.contact_indicator(x - h, band)[0]) / (2 * h)
        assert ct.contact_indicator(x, band)[1] == pytest.approx(fd, rel=1e-6, abs=1e-6)
    # continuity of the derivative at the band edges (C1)
    assert ct.contact_indicator(-band / 2 + 1e-12, band)[1] < 1e-6
    assert ct.contact_indicator(band / 2 - 1e-12, band)[1] < 1e-6
    # band 0 is the hard switch of (17)
    assert ct.contact_indicator(-1e-9, 0.0) == (0.0, 0.0)
    assert ct.contact_indicator(0.0, 0.0) == (1.0, 0.0)


# ------------------------------------------------------------------------------------------
# geometry (17)
# ------------------------------------------------------------------------------------------
def test_plane_depth_and_frame():
    table = ct.Plane(point=[0.0, 0.0, 0.2], normal=[0.0, 0.0, 2.0], stiffness=500.0)
    d, R = table.depth_and_frame(np.array([0.4, 0.1, 0.195]))
    assert d == pytest.approx(0.005)
    assert np.allclose(R[:, 2], [0, 0, 1]) and np.allclose(R.T @ R, np.eye(3))
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert table.K_e[2, 2] == 500.0 and np.count_nonzero(table.K_e) == 1
    # tilted plane and the depth gradient -normal
    tilted = ct.Plane([0.1, 0, 0], rot_x(np.deg2rad(30))[:, 2], np.inf)
    p = np.array([0.3, 0.2, -0.1])
    h = 1e-7
    grad = [
        (ct.plane_depth(p + h * e, tilted.point, tilted.normal)
         - ct.plane_depth(p - h * e, tilted.point, tilted.normal)) / (2 * h)
        for e in np.eye(3)
    ]  # fmt: skip
    assert np.allclose(grad, -tilted.normal, atol=1e-8)
    assert tilted.K_e[2, 2] == np.inf


def test_box_depth_faces_and_outside_distance():
    R = rot_z(0.3)
    box = ct.Box(center=[0.5, 0.0, 0.1], half_extents=[0.2, 0.3, 0.1], R_world_box=R,
                 stiffness=2000.0)  # fmt: skip
    top = box.center + R @ np.array([0.05, 0.0, 0.1])
    d, F = box.depth_and_frame(top - [0, 0, 0.01])  # 1 cm below the top face
    assert d == pytest.approx(0.01) and np.allclose(F[:, 2], [0, 0, 1])
    d, F = box.depth_and_frame(top + [0, 0, 0.03])  # 3 cm above the top face
    assert d == pytest.approx(-0.03) and np.allclose(F[:, 2], [0, 0, 1])
    side = box.center + R @ np.array([0.0, -0.3, 0.0])
    d, F = box.depth_and_frame(side + R @ np.array([0.0, 0.002, 0.0]))
    assert d == pytest.approx(0.002) and np.allclose(F[:, 2], -R[:, 1])
    # outside a corner: Euclidean distance
    corner = box.center + R @ np.array([0.2, 0.3, 0.1])
    d, _ = box.depth_and_frame(corner + R @ np.array([0.03, 0.04, 0.0]))
    assert d == pytest.approx(-0.05)
    assert np.allclose(F.T @ F, np.eye(3)) and np.linalg.det(F) == pytest.approx(1.0)


def test_environment_model_picks_the_deepest_object():
    table = ct.Plane([0, 0, 0.0], [0, 0, 1], 1e4)
    board = ct.Plane([0.6, 0, 0], [-1, 0, 0], 500.0)
    env = ct.EnvironmentModel([table, board])
    q = env.query([0.3, 0.0, 0.05])
    assert q.index == 0 and not q.in_contact and q.depth == pytest.approx(-0.05)
    q = env.query([0.61, 0.0, 0.2])
    assert q.index == 1 and q.in_contact and q.depth == pytest.approx(0.01)
    assert np.allclose(q.normal, [-1, 0, 0]) and q.K_e[2, 2] == 500.0
    assert np.allclose(q.R_world_obj[:, 2], q.normal)


def test_geometry_bad_input():
    with pytest.raises(ValueError, match="normal: expected a non-zero"):
        ct.Plane([0, 0, 0], [0, 0, 0], 1.0)
    with pytest.raises(ValueError, match=r"point: expected shape \(3,\)"):
        ct.Plane([0, 0], [0, 0, 1], 1.0)
    with pytest.raises(ValueError, match="stiffness: expected a value >= 0"):
        ct.Plane([0, 0, 0], [0, 0, 1], -1.0)
    with pytest.raises(ValueError, match="stiffness: expected a value >= 0"):
        ct.Plane([0, 0, 0], [0, 0, 1], np.nan)
    with pytest.raises(ValueError, match="x_axis: expected a vector not parallel"):
        ct.Plane([0, 0, 0], [0, 0, 1], 1.0, x_axis=[0, 0, 3])
    with pytest.raises(ValueError, match="half_extents: expected values > 0"):
        ct.Box([0, 0, 0], [0.1, 0, 0.1], np.eye(3), 1.0)
    with pytest.raises(ValueError, match="R_world_box: expected a rotation"):
        ct.Box([0, 0, 0], [0.1, 0.1, 0.1], 2 * np.eye(3), 1.0)
    with pytest.raises(ValueError, match="objects: expected at least one"):
        ct.EnvironmentModel([])
    with pytest.raises(ValueError, match=r"objects\[0\]: expected a Plane or Box"):
        ct.EnvironmentModel(["table"])
    env = ct.EnvironmentModel([ct.Plane([0, 0, 0], [0, 0, 1], 1.0)])
    with pytest.raises(ValueError, match="p_world: expected finite"):
        env.query([0, np.nan, 0])
