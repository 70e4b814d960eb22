"""The contact plane (17): depth, task frame, stiffness, the smooth indicator and its derivative."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpic.interaction.indicator import plane_depth
from mpic.interaction.plane import DEFAULT_BAND_M, DEFAULT_MARGIN_M, Plane, tip_clearance
from mpic.so3 import frame_from_normal, rot_x


def test_depth_sign_gradient_and_frame():
    table = Plane(point=[0.0, 0.0, 0.2], normal=[0.0, 0.0, 2.0], stiffness=500.0)
    assert np.array_equal(table.normal, [0.0, 0.0, 1.0])
    assert table.depth([0.4, 0.1, 0.195]) == pytest.approx(0.005)  # inside: positive
    assert table.depth([0.4, 0.1, 0.25]) == pytest.approx(-0.05)
    assert np.array_equal(table.R_world_obj, np.eye(3))
    assert table.K_e[2, 2] == 500.0 and np.count_nonzero(table.K_e) == 1
    assert table.normal_stiffness == 500.0
    # a tilted rigid plane: d depth / dp = -normal (central differences)
    tilted = Plane([0.1, 0, 0], rot_x(np.deg2rad(30))[:, 2], np.inf)
    p = np.array([0.3, 0.2, -0.1])
    h = 1e-7
    grad = [(tilted.depth(p + h * e) - tilted.depth(p - h * e)) / (2 * h) for e in np.eye(3)]
    assert np.allclose(grad, -tilted.normal, atol=1e-8)
    assert tilted.K_e[2, 2] == np.inf
    R = tilted.R_world_obj
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.array_equal(R[:, 2], tilted.normal)
    pt, n = tilted.point, tilted.normal
    assert plane_depth(*p, *pt, *n) == tilted.depth(p)


def test_the_one_frame_convention_for_table_board_and_tilt():
    """The simulator's surfaces and the MPC's plane share one task frame: a board facing the
    robot (normal -x) has x pointing down (world -z)."""
    board = Plane([0.5, 0.0, 0.9], [-1.0, 0.0, 0.0], np.inf)
    assert np.array_equal(board.R_world_obj[:, 0], [0.0, 0.0, -1.0])
    assert np.array_equal(board.R_world_obj, frame_from_normal([-1.0, 0.0, 0.0]))
    from mpic.sim.environments import FoamBlock, RigidSurface

    rs = RigidSurface.board(x=0.5)
    assert np.array_equal(rs.R_world_obj, rs.plane.R_world_obj)
    assert np.array_equal(rs.plane.R_world_obj, board.R_world_obj)
    foam = FoamBlock(normal=rot_x(0.2)[:, 2], stiffness=800.0)
    assert np.array_equal(foam.R_world_obj, foam.plane.R_world_obj)
    assert np.array_equal(foam.task_stiffness, [0, 0, 800.0, 0, 0, 0])
    # an x-axis hint replaces the convention (projected onto the plane)
    hinted = Plane([0, 0, 0], [0, 0, 1], x_axis=[0.0, 2.0, 0.3])
    assert np.allclose(hinted.R_world_obj[:, 0], [0, 1, 0])


def test_six_component_stiffness_and_replace():
    k = [100.0, 200.0, 500.0, 1.0, 2.0, 3.0]
    pl = Plane([0, 0, 0], [0, 0, 1], k)
    assert np.array_equal(pl.stiffness, k) and not pl.stiffness.flags.writeable
    moved = dataclasses.replace(pl, point=[0.0, 0.0, 0.01], stiffness=700.0)
    assert moved.depth([0, 0, 0]) == pytest.approx(0.01)
    assert np.array_equal(moved.stiffness, [0, 0, 700.0, 0, 0, 0])
    assert np.array_equal(moved.R_world_obj, pl.R_world_obj)


def test_indicator_defaults_shape_and_derivative():
    pl = Plane([0, 0, 0], [0, 0, 1])
    assert (pl.margin, pl.band) == (DEFAULT_MARGIN_M, DEFAULT_BAND_M) == (-0.5e-3, 1e-3)
    # centred ramp: s = 1/2 on the surface, 0 above band/2, 1 below -band/2
    assert pl.indicator([0, 0, 0])[0] == pytest.approx(0.5)
    assert pl.indicator([0, 0, 0.6e-3]) == (0.0, 0.0)
    assert pl.indicator([0, 0, -0.6e-3]) == (1.0, 0.0)


def test_bad_input_names_the_value():
    with pytest.raises(ValueError, match="normal: expected a non-zero"):
        Plane([0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match=r"point: expected shape \(3,\)"):
        Plane([0, 0], [0, 0, 1])
    with pytest.raises(ValueError, match="point: expected finite"):
        Plane([0, np.nan, 0], [0, 0, 1])
    with pytest.raises(ValueError, match="stiffness: expected a value >= 0 N/m"):
        Plane([0, 0, 0], [0, 0, 1], -1.0)
    with pytest.raises(ValueError, match="stiffness: expected a value >= 0"):
        Plane([0, 0, 0], [0, 0, 1], np.nan)
    with pytest.raises(ValueError, match=r"stiffness: expected the normal stiffness"):
        Plane([0, 0, 0], [0, 0, 1], [1.0, 2.0])
    with pytest.raises(ValueError, match="band: expected a finite value > 0 m"):
        Plane([0, 0, 0], [0, 0, 1], band=0.0)
    with pytest.raises(ValueError, match="margin: expected a finite value >= -band"):
        Plane([0, 0, 0], [0, 0, 1], margin=-2e-3, band=1e-3)
    with pytest.raises(ValueError, match="x_axis: expected a vector not parallel"):
        Plane([0, 0, 0], [0, 0, 1], x_axis=[0, 0, 3])
    with pytest.raises(ValueError, match="p: expected finite"):
        Plane([0, 0, 0], [0, 0, 1]).depth([0, np.inf, 0])


def _sphere_plane_distance(center, radius, plane_point, normal):
    """MuJoCo's distance between a sphere geom and a plane geom (the plane's z = ``normal``)."""
    import mujoco

    from mpic.so3 import frame_from_normal as _frame

    def fmt(v):
        return " ".join(f"{float(x):.17g}" for x in v)

    R = _frame(normal)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, R.reshape(-1))
    xml = f"""<mujoco><worldbody>
      <geom name="plane" type="plane" size="1 1 0.1" pos="{fmt(plane_point)}"
            quat="{fmt(quat)}"/>
      <geom name="tip" type="sphere" size="{radius!r}" pos="{fmt(center)}"/>
    </worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return mujoco.mj_geomDistance(m, d, 0, 1, 1.0, None)


@pytest.mark.parametrize("tilt_deg", [0.0, 5.0, 15.0, 20.0, 40.0])
def test_tip_clearance_is_where_mujoco_sees_the_sphere_touch(tilt_deg):
    # the tool points straight down (z = -world z); the plane is tilted about world x. With the
    # tool point at the clearance above the plane, MuJoCo's sphere-plane distance is zero.
    r = 0.01
    z = np.array([0.0, 0.0, -1.0])
    n = rot_x(np.deg2rad(tilt_deg))[:, 2]
    c = tip_clearance(r, z, n)
    assert c == pytest.approx(r * (1.0 - np.cos(np.deg2rad(tilt_deg))), abs=1e-15)
    point = np.array([0.5, 0.0, 0.2])
    p_tool = point + np.array([0.02, -0.01, 0.0]) - (np.array([0.02, -0.01, 0.0]) @ n) * n
    p_tool = p_tool + c * n  # the tool point `c` above the plane
    center = p_tool - r * z  # the tip sphere's centre (Tool: the tool point at its far end)
    assert _sphere_plane_distance(center, r, point, n) == pytest.approx(0.0, abs=1e-12)
    # the tool point on the plane itself would be `c` inside it already
    assert _sphere_plane_distance(center - c * n, r, point, n) == pytest.approx(-c, abs=1e-12)


def test_tip_clearance_is_exactly_zero_pointing_into_the_plane_and_checks_its_inputs():
    assert tip_clearance(0.01, [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]) == 0.0
    assert tip_clearance(0.005, [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]) == 0.0  # the chalk's board
    assert tip_clearance(0.0, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]) == 0.0  # a point tip
    # pointing along the surface: the sphere's side touches, r out
    assert tip_clearance(0.01, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]) == pytest.approx(0.01)
    with pytest.raises(ValueError, match="tip_radius"):
        tip_clearance(-0.01, [0.0, 0.0, -1.0], [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="tool_axis"):
        tip_clearance(0.01, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="normal"):
        tip_clearance(0.01, [0.0, 0.0, -1.0], [np.nan, 0.0, 1.0])
