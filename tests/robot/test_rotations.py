"""SO(3) kernels: log/exp round trips on every branch, Rodrigues, the orientation error at the
tool-down and tool-horizontal poses, its rate against central differences."""

from __future__ import annotations

import numpy as np
import pytest

from mpic.robot import rotations as rot


def _unit(rng):
    u = rng.standard_normal(3)
    return u / np.linalg.norm(u)


@pytest.mark.parametrize(
    "angle",
    [
        0.0,
        1e-12,
        1e-8,
        1e-5,
        1e-4,
        1.1e-4,
        0.3,
        1.5,
        2.0,
        2.1,
        3.0,
        np.pi - 1e-4,
        np.pi - 1e-8,
        np.pi - 1e-12,
    ],
)
def test_so3_log_exp_round_trip(angle):
    rng = np.random.default_rng(int(angle * 1e6) % 1000)
    for _ in range(20):
        w = angle * _unit(rng)
        R = rot.so3_exp(w)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-14)
        w2 = rot.so3_log(R)
        assert np.allclose(w2, w, atol=1e-9, rtol=0), (w, w2)
        assert np.allclose(rot.so3_exp(w2), R, atol=1e-12)


def test_so3_exp_matches_rodrigues_and_log_at_pi():
    w = np.array([0.3, -0.2, 0.9])
    t = np.linalg.norm(w)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / t
    R_ref = np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K
    assert np.allclose(rot.so3_exp(w), R_ref, atol=1e-15)
    # exactly pi: either sign is the same rotation
    R = np.diag([1.0, -1.0, -1.0])
    e = rot.so3_log(R)
    assert np.isclose(np.linalg.norm(e), np.pi) and np.allclose(np.abs(e), [np.pi, 0, 0])
    assert np.allclose(rot.so3_exp(e), R, atol=1e-15)


def test_orientation_error_tool_down_and_horizontal():
    # tool-down: R = Rx(pi) (Euler roll wraps here); the error to a nearby pose is small/smooth
    Rd = rot.so3_exp([np.pi, 0.0, 0.0])
    for d in ([1e-3, 0, 0], [-1e-3, 0, 0], [0, 2e-3, -1e-3]):
        R = rot.so3_exp(d) @ Rd
        assert np.allclose(rot.orientation_error(R, Rd), d, atol=1e-12)
    # tool-horizontal: pitch 90 deg (Euler ZYX singular)
    Rh = rot.so3_exp([0.0, np.pi / 2, 0.0])
    d = np.array([1e-3, -2e-3, 5e-4])
    assert np.allclose(rot.orientation_error(rot.so3_exp(d) @ Rh, Rh), d, atol=1e-12)
    # kernel twin equals the definition
    rng = np.random.default_rng(7)
    for _ in range(20):
        R, Rr = rot.so3_exp(2 * rng.standard_normal(3)), rot.so3_exp(rng.standard_normal(3))
        assert np.allclose(rot.orientation_error(R, Rr), rot.so3_log(R @ Rr.T), atol=1e-13)


def test_orientation_error_rate_is_left_jacobian_inverse_times_omega():
    rng = np.random.default_rng(8)
    for scale in (1e-4, 0.1, 1.0, 2.5):
        R_ref = rot.so3_exp(rng.standard_normal(3))
        e0 = scale * _unit(rng)
        R0 = rot.so3_exp(e0) @ R_ref
        omega = rng.standard_normal(3)
        h = 1e-6
        e_plus = rot.orientation_error(rot.so3_exp(h * omega) @ R0, R_ref)
        e_minus = rot.orientation_error(rot.so3_exp(-h * omega) @ R0, R_ref)
        rate_fd = (e_plus - e_minus) / (2 * h)
        rate = rot.so3_left_jacobian_inverse(e0) @ omega
        assert np.max(np.abs(rate - rate_fd)) / max(1.0, np.max(np.abs(rate_fd))) < 1e-6
        if scale <= 1e-4:  # small errors: d/dt e = omega to first order
            assert np.allclose(rate, omega, atol=1e-3 * np.linalg.norm(omega))
