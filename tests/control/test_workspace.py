"""Keeping the command's tool point inside half-spaces (workspace box, planes)."""

import numpy as np
import pytest

from mpic.control.workspace import HalfSpaces, project_command
from mpic.robot.chain import panda
from mpic.robot.kinematics import KinematicsData, forward_kinematics
from mpic.robot.panda import Q_READY

CHAIN = panda()


def test_box_faces_and_violation():
    hs = HalfSpaces.box([-np.inf, -np.inf, 0.2], [0.6, np.inf, np.inf])
    assert len(hs) == 2
    assert hs.violation(np.array([0.5, 0.0, 0.3])) == pytest.approx(-0.1)
    assert hs.violation(np.array([0.7, 0.0, 0.1])) == pytest.approx(0.1)


def test_project_onto_box_and_tilted_plane():
    hs = HalfSpaces(np.array([[0, 0, -1.0], [1.0, 0, 1.0]]), np.array([-0.2, 0.8]))
    p = hs.project(np.array([0.7, 0.0, 0.15]))
    assert hs.violation(p) <= 1e-9
    # a point inside stays
    inside = np.array([0.3, 0.1, 0.3])
    np.testing.assert_allclose(hs.project(inside), inside)


def test_bad_half_spaces():
    with pytest.raises(ValueError, match="A: expected non-zero face normals"):
        HalfSpaces(np.zeros((1, 3)), [0.0])
    with pytest.raises(ValueError, match="A: expected finite values"):
        HalfSpaces([[0.0, np.nan, 1.0]], [0.0])
    with pytest.raises(ValueError, match=r"^b: expected no NaN \[m\] \(\+-inf allowed\), got "
                                         r"array\(\[nan\]\)$"):
        HalfSpaces([[0.0, 0.0, 1.0]], [np.nan])
    with pytest.raises(ValueError, match=r"^b: expected an array of numbers, got 'x'$"):
        HalfSpaces([[0.0, 0.0, 1.0]], "x")
    assert len(HalfSpaces([[0.0, 0.0, 1.0]], [np.inf])) == 1  # an inf offset never binds
    with pytest.raises(ValueError, match="rows"):
        HalfSpaces(np.eye(3), [0.0, 1.0])


def test_command_moved_to_the_floor_keeping_orientation():
    kin = KinematicsData(CHAIN)
    p0 = forward_kinematics(CHAIN, Q_READY)
    floor = p0.position[2] - 0.01
    hs = HalfSpaces.box([-np.inf, -np.inf, floor], [np.inf] * 3)
    # a command 3 cm lower than the ready pose (joint 4 and 2 moved)
    q_next = Q_READY + np.array([0, -0.0203, 0, -0.0897, 0, 0.0694, 0])
    assert forward_kinematics(CHAIN, q_next).position[2] < floor
    q, changed = project_command(kin, CHAIN, Q_READY, q_next, hs)
    pose = forward_kinematics(CHAIN, q)
    assert changed and pose.position[2] >= floor - 1e-5
    assert pose.position[2] == pytest.approx(floor, abs=1e-4)
    R_next = forward_kinematics(CHAIN, q_next).rotation
    assert np.linalg.norm(pose.rotation - R_next) < 1e-3


def test_inside_command_unchanged():
    kin = KinematicsData(CHAIN)
    hs = HalfSpaces.box([-np.inf] * 3, [np.inf, np.inf, 2.0])
    q, changed = project_command(kin, CHAIN, Q_READY, Q_READY + 0.01, hs)
    assert not changed
    np.testing.assert_array_equal(q, Q_READY + 0.01)


def test_compiled_violation_is_the_numpy_expression():
    from mpic.control.workspace import violation_kernel

    rng = np.random.default_rng(2)
    for m in (1, 2, 5):
        for _ in range(300):
            hs = HalfSpaces(rng.normal(size=(m, 3)), rng.normal(size=m))
            p = rng.normal(size=3)
            assert hs.violation(p) == np.max(hs.A @ p - hs.b)
    assert violation_kernel(np.zeros((0, 3)), np.zeros(0), np.zeros(3)) == -np.inf
    hs = HalfSpaces(np.eye(3), [1.0, 1.0, np.inf])
    assert hs.violation(np.zeros(3)) == np.max(hs.A @ np.zeros(3) - hs.b) == -1.0
