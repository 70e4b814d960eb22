"""Environments: foam force law, rigid table penetration, board friction, tilted planes."""

import importlib

import numpy as np
import pytest
from sim_helpers import ik

from mpic.robot.chain import Tool, panda, rot_x, rot_z
from mpic.sim import FoamBlock, ObserverConfig, Plant, PlantConfig, RigidSurface
from mpic.so3 import frame_from_normal

P = importlib.import_module("mpic.robot.panda")  # the parameter module, not chain.panda()


def _settle(plant, q_d, seconds):
    m = None
    for _ in range(int(round(seconds / plant.config.control_dt))):
        m = plant.step(q_d)
    return m


def _press(env, depth, q_init=P.Q_READY, tool=None, seconds=1.5, **cfg):
    """Put the tool just above ``env``'s surface point, then command it ``depth`` [m] below."""
    chain = panda(tool)
    plant = Plant(PlantConfig(chain=chain, environment=env, **cfg))
    point = env.surface_point if isinstance(env, FoamBlock) else env.point
    n = env.normal
    R = plant.tool_pose(q_init)[1]
    q_above = ik(plant, point + 0.002 * n, q_init, R)
    plant.reset(q_above)
    q_in = ik(plant, point - depth * n, q_above, R)
    return plant, _settle(plant, q_in, seconds)


def test_frame_from_normal_is_a_right_handed_task_frame():
    for nrm in ([0, 0, 1], [-1, 0, 0], [0.3, -0.2, 0.9], [1, 0, 0], [0, 1, 0]):
        R = frame_from_normal(nrm)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(R[:, 2], np.asarray(nrm) / np.linalg.norm(nrm))
    assert np.allclose(frame_from_normal([0, 0, 1]), np.eye(3))
    with pytest.raises(ValueError, match="normal"):
        frame_from_normal([0, 0, 0])


def test_environment_validation_and_model_stiffness():
    with pytest.raises(ValueError, match="stiffness"):
        FoamBlock(stiffness=-1.0)
    with pytest.raises(ValueError, match="half_size"):
        FoamBlock(half_size=(0.1,))
    with pytest.raises(ValueError, match="friction"):
        RigidSurface(friction=np.nan)
    with pytest.raises(ValueError, match="normal"):
        RigidSurface(normal=(0, 0, 0))
    assert FoamBlock(stiffness=800.0).task_stiffness[2] == 800.0
    assert np.isinf(RigidSurface.table().task_stiffness[2])
    assert np.allclose(RigidSurface.board().R_world_obj[:, 2], [-1, 0, 0])
    with pytest.raises(ValueError, match="unique"):
        PlantConfig(environment=(RigidSurface.table(), RigidSurface.table()))


@pytest.mark.parametrize("k", [500.0, 2000.0])
def test_foam_static_push_gives_linear_force(k):
    foam = FoamBlock(surface_point=(0.45, 0.0, 0.25), stiffness=k)
    plant, m = _press(foam, 0.012, seconds=3.0)
    compression = -plant.data.qpos[plant.model.joint(foam.joint_name).qposadr[0]]
    indentation = foam.surface_point[2] - m.p_tool[2]
    assert compression > 2e-3
    # Force on the foam along -z (pressing down: F_z < 0).
    assert m.F_ext_true[2] == pytest.approx(-k * compression, rel=1e-2)
    # the indentation also holds the contact's own compliance (~2.5e-6 m/N), in series
    assert m.F_ext_true[2] == pytest.approx(-k * indentation, rel=1e-2)
    assert abs(m.F_ext_true[2]) > 1.0


def test_table_penetration_below_half_a_millimetre_at_ten_newton():
    table = RigidSurface.table(height=0.2, center=(0.45, 0.0))
    plant, m = _press(table, 0.015)
    assert m.F_ext_true[2] < -10.0
    # lowest point of the tip sphere (the tool frame sits on it, up to the tool's tilt)
    r = plant.config.chain.tool.tip_radius
    lowest = m.p_tool[2] - r * m.R_tool[2, 2] - r
    penetration = table.point[2] - lowest
    assert 0.0 < penetration < 5e-4


def test_tilted_plane_force_is_along_its_normal_when_frictionless():
    nrm = rot_x(-0.4) @ np.array([0.0, 0.0, 1.0])
    plane = RigidSurface(point=(0.45, 0.0, 0.22), normal=nrm, friction=0.0, name="tilted")
    plant, m = _press(plane, 0.005)
    f = m.F_ext_true[:3]
    assert np.linalg.norm(f) > 2.0
    assert np.allclose(f / np.linalg.norm(f), -nrm, atol=1e-3)
    assert np.allclose(plane.R_world_obj.T @ f, [0, 0, -np.linalg.norm(f)], atol=2e-3 * 10)


@pytest.mark.parametrize("mu", [0.4, 0.8])
def test_board_sliding_friction_ratio_equals_mu(mu):
    board = RigidSurface.board(x=0.5, center=(0.0, 0.9), friction=mu)
    chalk = Tool.chalk()
    plant = Plant(PlantConfig(chain=panda(chalk), environment=board,
                              observer=ObserverConfig()))
    # tool z along +x (towards the board)
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]) @ rot_z(0.75 * np.pi)
    q_guess = np.array([0.866, -0.646, -0.539, -1.779, -1.076, 2.685, -0.098])
    q_above = ik(plant, [0.495, -0.05, 0.9], q_guess, R)
    plant.reset(q_above)
    ratios = []
    q_d = q_above
    for i in range(200):
        y = -0.05 + 0.1 * min(max(i - 60, 0) / 100.0, 1.0)
        q_d = ik(plant, [0.503, y, 0.9], q_d, R, iters=20)  # 3 mm into the board
        m = plant.step(q_d)
        if 90 <= i < 160:
            f = m.F_ext_true[:3]
            ratios.append(np.hypot(f[1], f[2]) / f[0])
            assert f[0] > 1.0  # pressing on the board in +x (averaged over the period)
            assert f[1] > 0  # friction drags the board along the motion
    assert np.mean(ratios) == pytest.approx(mu, rel=0.05)
    assert np.max(np.abs(np.array(ratios) - mu)) < 0.05 * mu


def test_contact_wrench_kernel_matches_mj_contact_force_reference():
    from mpic.sim.contact import contact_wrench_ref

    nrm = rot_x(-0.3) @ np.array([0.0, 0.0, 1.0])
    plane = RigidSurface(point=(0.45, 0.0, 0.22), normal=nrm, friction=0.6, name="tilted")
    plant, m = _press(plane, 0.005, seconds=0.3)
    assert plant.data.ncon >= 1
    ref = contact_wrench_ref(plant.model, plant.data, plant.model.site("tool").id,
                             plant.model.geom("tool_tip").id)
    got = plant.contact_wrench()
    assert np.linalg.norm(ref[:3]) > 1.0
    assert np.allclose(got, ref, atol=1e-12 * np.abs(ref).max())
    # the pure-Python path of the kernel
    from mpic.sim.contact import accumulate_contact_wrench

    d, out = plant.data, np.zeros(6)
    c = d.contact
    accumulate_contact_wrench.py_func(out, c.geom, c.efc_address, c.dim, c.frame, c.pos,
                                      d.efc_force, d.site_xpos, plant.model.site("tool").id,
                                      plant.model.geom("tool_tip").id)
    assert np.allclose(out, ref, atol=1e-12 * np.abs(ref).max())
