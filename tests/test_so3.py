"""SO(3) helpers: elementary rotations, quaternions both ways, the task-frame convention."""

import numpy as np
import pytest

from mpic.so3 import (
    frame_from_normal,
    matrix_to_quat,
    quat_to_matrix,
    rot_x,
    rot_z,
    rpy_to_matrix,
    unit_normal,
)


def test_quaternion_round_trip_on_every_branch():
    rng = np.random.default_rng(0)
    mats = [np.eye(3), rot_x(np.pi), rot_z(np.pi), rot_x(np.pi) @ rot_z(np.pi / 2),
            np.diag([-1.0, 1.0, -1.0])]
    mats += [rpy_to_matrix(rng.uniform(-np.pi, np.pi, 3)) for _ in range(20)]
    for R in mats:
        q = matrix_to_quat(R)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(quat_to_matrix(q), R, atol=1e-12)
    # MuJoCo order (w, x, y, z): a quarter turn about z
    np.testing.assert_allclose(matrix_to_quat(rot_z(np.pi / 2)),
                               [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-15)


def test_quaternions_match_mujoco():
    mujoco = pytest.importorskip("mujoco")
    rng = np.random.default_rng(1)
    for _ in range(10):
        R = rpy_to_matrix(rng.uniform(-np.pi, np.pi, 3))
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, R.reshape(-1))
        q_ours = matrix_to_quat(R)
        np.testing.assert_allclose(q_ours * np.sign(q_ours @ q), q, atol=1e-12)
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q)
        np.testing.assert_allclose(quat_to_matrix(q), m.reshape(3, 3), atol=1e-12)


def test_frame_from_normal_is_right_handed_with_z_the_normal():
    rng = np.random.default_rng(2)
    normals = [[0, 0, 1], [-1, 0, 0], [1, 0, 0], [0, 1, 0], [0.95, 0, 0.31]]
    normals += list(rng.normal(size=(20, 3)))
    for n in normals:
        R = frame_from_normal(n)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R[:, 2], np.asarray(n) / np.linalg.norm(n), atol=1e-15)
    # the convention: world x projected; world -z for a normal near +-x
    assert np.array_equal(frame_from_normal([0, 0, 1]), np.eye(3))
    assert np.array_equal(frame_from_normal([-1, 0, 0])[:, 0], [0, 0, -1])
    tilt = rot_x(np.deg2rad(10))[:, 2]
    assert np.allclose(frame_from_normal(tilt)[:, 0], [1, 0, 0])


def test_bad_normals_fail_by_name():
    with pytest.raises(ValueError, match="normal: expected a non-zero vector"):
        frame_from_normal([0, 0, 0])
    with pytest.raises(ValueError, match="normal: expected finite"):
        unit_normal("normal", [0, np.nan, 1])
    with pytest.raises(ValueError, match="x_axis: expected a vector not parallel"):
        frame_from_normal([0, 0, 1], x_axis=[0, 0, -2])
