"""The cost terms: each passes the derivative checker by itself, weights in a task frame, a new
term added in one place, the generated cost functions match the terms' sum, bad input."""

import numpy as np
import pytest
from numba import njit

from mpic.interaction.plane import Plane
from mpic.ocp.problem import Constraints, InteractionOCP, Weights
from mpic.ocp.references import Constant, PoseReference, References
from mpic.ocp.terms import (
    KERNEL_OPTIONS,
    InputRate,
    JointTracking,
    PoseTracking,
    Stage,
    Term,
    WrenchTracking,
    frame_weight,
    weight_matrix,
)
from mpic.robot.chain import panda
from mpic.robot.panda import Q_READY
from mpic.solver.derivatives import check_derivatives

KP = np.array([300.0, 300, 300, 300, 50, 50, 50])
KD = np.array([80.0, 80, 80, 80, 10, 10, 10])
TOOL_DOWN = np.diag([1.0, -1.0, -1.0])


def _tilt(deg):
    """R_world_task of a plane tilted by ``deg`` about world x: z along its normal."""
    a = np.radians(deg)
    return np.array([[1.0, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _ocp(frame=None, terms=(), lag_s=0.0, force_rate="actual"):
    R = _tilt(10.0) if frame is None or frame is False else frame
    weights = Weights(7, q=0.3, p=[1e4, 1e4, 5, 10, 10, 10], F=[0.5, 0, 1, 0, 0, 0], u=0.1,
                      du=[1e-3, 2e-3, 1e-3, 1e-3, 5e-4, 5e-4, 5e-4], du_free=50.0,
                      q_T=0.1, p_T=1.0, F_T=0.2, p_free=[0, 0, 30, 0, 0, 0],
                      frame=None if frame is False else R)
    refs = References(q=Constant(Q_READY), F=Constant([0, 0, -2.0, 0, 0, 0]),
                      pose=PoseReference([0.5, 0.0, 0.3], TOOL_DOWN))
    contact = Plane([0.5, 0.0, 0.3], R[:, 2], margin=1e-3, band=0.02)
    return InteractionOCP(panda(), KP, KD, weights, Constraints(), refs, 0.3, 30,
                          contact=contact, force_rate=force_rate, lag_s=lag_s, terms=terms)


def _const(ocp):
    """The OCP's constant data, as the solver passes it."""
    return ocp.constants, ocp.int_constants


def _points(ocp, rng, k):
    lay = ocp.layout
    for trial in range(k):
        K = rng.normal(size=(6, 6))
        q = Q_READY + 0.2 * rng.normal(size=7)
        ocp.update(0.0, 300 * K @ K.T, np.eye(3), q, np.zeros(6), np.zeros(6))
        x = 0.3 * rng.normal(size=lay.nx)
        x[lay.q] = q
        x[lay.p.start : lay.p.start + 3] = [0.5, 0.0, 0.3 + (0.005 if trial % 2 else 0.03)]
        yield x, rng.normal(size=7), ocp.params[trial]


# ---------------------------------------------------------------------------------------------
# a new term, defined here: a joint-velocity penalty on the lagged model's velocity block
# ---------------------------------------------------------------------------------------------
@njit(inline="always", **KERNEL_OPTIONS)
def _vel_cost(t, x, u, p, c, w, b, m, ow):
    acc = 0.0
    for i in range(m):
        acc += c[ow + i] * x[b + i] * x[b + i]
    return 0.5 * acc


@njit(inline="always", **KERNEL_OPTIONS)
def _vel_grad_x(out, t, x, u, p, c, w, b, m, ow):
    for i in range(m):
        out[b + i] += c[ow + i] * x[b + i]


class JointVelocityPenalty(Term):
    """½ Σ W_i v_i², v the lagged model's joint velocities [rad/s]."""

    cost = _vel_cost
    grad_x = _vel_grad_x

    def __init__(self, weight, name="joint_velocity"):
        self.weight, self.name, self.stage = weight, name, Stage.RUNNING

    def data(self, lay):
        return np.full(lay.n, float(self.weight))

    def args(self, lay, offset):
        return (lay.v.start, lay.n, offset)


@pytest.mark.parametrize("frame", [None, False], ids=["task-frame", "world-diagonal"])
@pytest.mark.parametrize("force_rate", ["desired", "actual"])
def test_every_term_passes_the_derivative_checker_by_itself(force_rate, frame):
    ocp = _ocp(force_rate=force_rate, frame=frame)
    problems = ocp.term_problems()
    assert list(problems) == [t.name for t in ocp.terms]
    assert len(problems) == 8
    # the solver-level input-rate term is checked too (its gradient on a trajectory)
    assert problems["input_rate"].input_rate is not None
    assert all(p.input_rate is None for n, p in problems.items() if n != "input_rate")
    assert ocp.problem.input_rate == problems["input_rate"].input_rate
    rng = np.random.default_rng(5)
    for x, u, p in _points(ocp, rng, 4):
        for name, prob in problems.items():
            rep = check_derivatives(prob, x, u, p)
            assert rep.ok(1e-6), f"{name}: {rep}"
            assert ("input_rate" in rep.errors) == (name == "input_rate")


def test_a_new_term_is_one_unit_and_one_line():
    ocp = _ocp(lag_s=0.02, terms=[JointVelocityPenalty(0.5)])  # <- the one line
    assert ocp.terms[-1].name == "joint_velocity"
    base = _ocp(lag_s=0.02)
    lay = ocp.layout
    rng = np.random.default_rng(7)
    for (x, u, p), (_, _, pb) in zip(_points(ocp, rng, 3), _points(base, np.random.default_rng(7),
                                                                     3), strict=True):
        for name, prob in ocp.term_problems().items():
            assert check_derivatives(prob, x, u, p).ok(1e-6), name
        assert check_derivatives(ocp.problem, x, u, p).ok(1e-6)
        w = np.zeros(lay.nw)
        wb = np.zeros(base.layout.nw)
        out = np.zeros(lay.nx)
        ocp.problem.f(out, 0.0, x, u, p, *_const(ocp), w)
        base.problem.f(out, 0.0, x, u, pb, *_const(base), wb)
        v = x[lay.v]
        extra = (ocp.problem.l(0.0, x, u, p, *_const(ocp), w)
                 - base.problem.l(0.0, x, u, pb, *_const(base), wb))
        assert extra == pytest.approx(0.25 * v @ v, rel=1e-9)


def test_task_frame_weights_act_on_the_error_in_that_frame():
    R = _tilt(15.0)
    ocp = _ocp(frame=R)
    pose = next(t for t in ocp.terms if t.name == "pose")
    lay = ocp.layout
    x, u, p = next(_points(ocp, np.random.default_rng(2), 1))
    e = x[lay.p] - p[lay.g_p_ref]
    B = np.zeros((6, 6))
    B[:3, :3] = B[3:, 3:] = R
    et = B.T @ e  # the error in the task frame
    w = np.zeros(lay.nw)
    ocp.problem.f(np.zeros(lay.nx), 0.0, x, u, p, *_const(ocp), w)
    s = w[lay.w_s]
    D = np.diag(pose.weight) + (1 - s) * np.diag(pose.free)
    c = ocp.term_problems()["pose"]
    assert c.l(0.0, x, u, p, *_const(ocp), w) == pytest.approx(0.5 * et @ D @ et, rel=1e-12)
    # world-frame weights of the tilted frame are full: the normal couples y and z
    W = frame_weight(weight_matrix("w", [1.0, 1.0, 0.0, 0, 0, 0], 6), R)
    assert W[1, 2] != 0.0
    np.testing.assert_allclose(R.T @ W[:3, :3] @ R, np.diag([1.0, 1.0, 0.0]), atol=1e-15)


def test_world_frame_weights_give_the_diagonal_cost_exactly():
    ocp = _ocp(frame=False)
    lay = ocp.layout
    for x, u, p in _points(ocp, np.random.default_rng(9), 3):
        w = np.zeros(lay.nw)
        ocp.problem.f(np.zeros(lay.nx), 0.0, x, u, p, *_const(ocp), w)
        g = np.zeros(lay.nx)
        ocp.term_problems()["wrench"].dldx(g, 0.0, x, u, p, *_const(ocp), w)
        e = x[lay.F] - p[lay.g_f_ref]
        assert np.array_equal(g[lay.F], np.array([0.5, 0, 1, 0, 0, 0]) * e)


def test_generated_cost_is_the_sum_of_its_terms():
    ocp = _ocp()
    lay = ocp.layout
    probs = ocp.term_problems()
    for x, u, p in _points(ocp, np.random.default_rng(4), 3):
        w = np.zeros(lay.nw)
        ocp.problem.f(np.zeros(lay.nx), 0.0, x, u, p, *_const(ocp), w)
        total = ocp.problem.l(0.0, x, u, p, *_const(ocp), w)
        c, ci = _const(ocp)
        assert total == pytest.approx(sum(pr.l(0.0, x, u, p, c, ci, w) for pr in probs.values()),
                                      rel=1e-13)
        V = ocp.problem.V(0.0, x, p, *_const(ocp), w)
        assert pytest.approx(sum(pr.V(0.0, x, p, c, ci, w) for pr in probs.values()),
                             rel=1e-13) == V
        assert V > 0


@pytest.mark.parametrize("value, match", [
    (np.array([[1.0, 2.0], [0.0, 1.0]]), "shape"),
    (np.triu(np.ones((6, 6))), "symmetric"),
    (-np.eye(6), "positive semi-definite"),
    (np.diag([1.0, 1, 1, 1, 1, np.nan]), "finite"),
])
def test_bad_weight_matrices(value, match):
    with pytest.raises(ValueError, match=match):
        weight_matrix("pose.weight", value, 6)


def test_bad_terms_are_named():
    with pytest.raises(ValueError, match=r"terms\[0\]: expected a Term \(mpic.ocp.terms\) or a "):
        _ocp(terms=[object()])
    with pytest.raises(ValueError, match="frame: expected"):
        Weights(7, frame=np.ones((3, 3)))
    with pytest.raises(ValueError, match="joint.weight: expected a diagonal"):
        _ocp(terms=[JointTracking(np.ones((7, 7)))])
    with pytest.raises(ValueError, match="terminal pose term"):
        PoseTracking(1.0, free=1.0, stage=Stage.TERMINAL)
    WrenchTracking(np.eye(6))  # full weights are accepted by the terms


def test_input_rate_free_band_is_checked_as_a_rate_bound():
    lay = _ocp().layout
    n = lay.n
    W, free = InputRate(0.01, free=2.0).input_rate(lay)
    np.testing.assert_array_equal(free, np.full(n, 2.0))
    band = np.linspace(0.0, 3.0, n)
    np.testing.assert_array_equal(InputRate(0.01, free=band).input_rate(lay)[1], band)
    # a bound > W_MAX is fine (it is no weight)
    assert InputRate(0.01, free=1e12).input_rate(lay)[1][0] == 1e12
    for bad, match in ((-1.0, r"input_rate.free: expected values >= 0 rad/s\^2"),
                       (np.nan, r"input_rate.free: expected finite values"),
                       (np.zeros(n + 1), rf"input_rate.free: expected a number or shape \({n},\) "
                                         rf"\[rad/s\^2\], got shape \({n + 1},\)"),
                       ("x", r"input_rate.free: expected a number or 7 numbers")):
        with pytest.raises(ValueError, match=match) as e:
            InputRate(0.01, free=bad).input_rate(lay)
        assert "ratio" not in str(e.value) and "weight" not in str(e.value)
