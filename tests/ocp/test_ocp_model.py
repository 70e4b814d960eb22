"""The interaction OCP's compiled functions: every derivative product against central
differences (the solver's own checker), the layout, and input validation."""

import numpy as np
import pytest

from mpic.interaction.plane import Plane
from mpic.ocp import layout as L
from mpic.ocp import model
from mpic.ocp.problem import (
    W_MAX,
    Constraints,
    InteractionOCP,
    Weights,
    grid_step_limit,
)
from mpic.ocp.references import (
    Constant,
    Function,
    PoseReference,
    Reference,
    References,
    Sampled,
)
from mpic.robot.chain import panda
from mpic.robot.panda import Q_READY
from mpic.solver.derivatives import check_derivatives
from mpic.solver.options import Integrator

KP = np.array([300.0, 300, 300, 300, 50, 50, 50])
KD = np.array([80.0, 80, 80, 80, 10, 10, 10])
TOOL_DOWN = np.diag([1.0, -1.0, -1.0])


def _ocp(force_rate="desired", geometric=True, **kw):
    chain = panda()
    weights = kw.pop("weights", Weights(7, q=0.3, p=[1e4, 1e4, 5, 10, 10, 10],
                                        F=[0.5, 0, 1, 0, 0, 0], u=0.1, q_T=0.1, p_T=1.0,
                                        F_T=0.2, p_free=[0, 0, 30, 0, 0, 0]))
    refs = References(q=Constant(Q_READY), F=Constant([0, 0, -2.0, 0, 0, 0]),
                      pose=PoseReference([0.5, 0.0, 0.3], TOOL_DOWN))
    contact = Plane([0.5, 0.0, 0.3], [0.0, 0.2, 1.0], margin=1e-3, band=0.02) \
        if geometric else None
    cons = Constraints(F_min=[-np.inf, -np.inf, -8, -np.inf, -np.inf, -np.inf],
                       p_min=[0.2, -0.5, 0.1, -np.inf, -np.inf, -np.inf])
    return InteractionOCP(chain, KP, KD, weights, cons, refs, 0.3, 30, contact=contact,
                          force_rate=force_rate, **kw)


@pytest.mark.parametrize("force_rate", ["desired", "actual"])
@pytest.mark.parametrize("geometric", [True, False])
def test_every_product_passes_the_derivative_checker(force_rate, geometric):
    rng = np.random.default_rng(3)
    ocp = _ocp(force_rate, geometric)
    lay = ocp.layout
    for trial in range(4):
        K = rng.normal(size=(6, 6))
        q = Q_READY + 0.2 * rng.normal(size=7)
        ocp.update(0.0, 300 * K @ K.T, np.eye(3), q, np.zeros(6), np.zeros(6))
        x = 0.3 * rng.normal(size=lay.nx)
        x[lay.q] = q
        x[lay.q_d] = q + 0.05 * rng.normal(size=7)
        # put the predicted tool inside the indicator's band half the time
        x[2 * 7 + 6 : 2 * 7 + 9] = [0.5, 0.0, 0.3 + (0.005 if trial % 2 else 0.03)]
        u = rng.normal(size=7)
        rep = check_derivatives(ocp.problem, x, u, ocp.params[trial], t=0.0)
        assert rep.ok(1e-6), str(rep)


def test_free_motion_dynamics_follow_the_first_order_model():
    """With K̄ = 0 and F = 0: q' = K_P/D (q_d - q), q_d' = u, F' = 0, p' = J q'."""
    ocp = _ocp(geometric=False)
    ocp.update(0.0, np.zeros((6, 6)), np.eye(3), Q_READY, np.zeros(6), np.zeros(6))
    lay = ocp.layout
    x = np.zeros(lay.nx)
    x[lay.q] = Q_READY
    x[lay.q_d] = Q_READY + 0.01
    u = np.arange(7.0)
    out = np.zeros(lay.nx)
    w = np.zeros(lay.nw)
    model.f(out, 0.0, x, u, ocp.params[0], ocp.constants, ocp.int_constants, w)
    qdot = KP / KD * 0.01
    np.testing.assert_allclose(out[lay.q], qdot, rtol=1e-12)
    np.testing.assert_allclose(out[lay.q_d], u)
    np.testing.assert_allclose(out[lay.F], 0.0)
    from mpic.robot.kinematics import jacobian

    np.testing.assert_allclose(out[lay.p], jacobian(panda(), Q_READY) @ qdot, rtol=1e-10)


def test_box_constraints_and_labels():
    ocp = _ocp()
    labels = ocp.constraint_labels()
    assert len(labels) == ocp.n_active == ocp.problem.nh_active == 14 + 1 + 3
    assert ocp.layout.nh == ocp.problem.nh == 2 * (7 + 6 + 6) + L.N_EXTRA_ROWS  # every row
    assert "F[2] >= -8" in labels and "p[0] >= 0.2" in labels
    out = np.zeros(ocp.layout.nh)
    x = np.zeros(ocp.layout.nx)
    x[2 * 7 + 2] = -9.0  # F_z = -9 N violates F_z >= -8 N by 1 N
    model.h(out, 0.0, x, np.zeros(7), ocp.params[0], ocp.constants, ocp.int_constants,
            np.zeros(ocp.layout.nw))
    assert out[labels.index("F[2] >= -8")] == pytest.approx(1.0)


def test_the_constant_data_fields_tile_the_vector():
    """c's fields follow each other without gap or overlap up to the terms' data; the grid row
    holds only the references; the integers are int64."""
    ocp = _ocp()
    lay = ocp.layout
    assert lay.nx == 26 and lay.nu == 7
    fields = [lay.c_kbar, lay.c_plane, lay.c_lag, lay.c_tool_t, lay.c_base_t, lay.c_a, lay.c_b,
              lay.c_joint_t, lay.c_rows]
    assert fields[0].start == 0
    for a, b in zip(fields, fields[1:], strict=False):
        assert a.stop == b.start
    assert lay.data_start == fields[-1].stop and lay.nc == lay.data_start + lay.n_data
    assert ocp.constants.shape == (lay.nc,) and ocp.problem.constants is ocp.constants
    assert ocp.int_constants.dtype == np.int64 and ocp.problem.int_constants is ocp.int_constants
    assert ocp.int_constants.shape == (lay.ci_rows.stop,)
    refs = [lay.g_f_ref, lay.g_p_ref, lay.g_q_ref]
    assert refs[0].start == 0 and refs[0].stop == refs[1].start and refs[1].stop == refs[2].start
    assert ocp.params.shape == (30, refs[-1].stop) == (30, 19)
    # the chain and gains where the compiled functions read them
    np.testing.assert_array_equal(ocp.constants[lay.c_a], KP / KD)
    np.testing.assert_array_equal(ocp.constants[lay.c_b], 1.0 / KD)
    np.testing.assert_array_equal(ocp.constants[lay.c_joint_t],
                                  ocp.chain.joint_transforms.reshape(-1))


@pytest.mark.parametrize("force_rate, geometric, lag_s", [
    ("desired", True, 0.0), ("actual", False, 0.0), ("actual", True, 0.02)])
def test_mode_switches_are_integers(force_rate, geometric, lag_s):
    ocp = _ocp(force_rate, geometric, lag_s=lag_s)
    ci = ocp.int_constants
    assert ci[L.I_N_ACTIVE] == ocp.n_active
    assert ci[L.I_GEOMETRIC] == int(geometric)
    assert ci[L.I_RATE] == (L.RATE_ACTUAL if force_rate == "actual" else L.RATE_DESIRED)
    assert ci[L.I_LAGGED] == int(lag_s > 0)
    assert ocp.constants[L.C_LAG] == lag_s
    rows = ci[ocp.layout.ci_rows].reshape(-1, 2)
    assert np.all(rows[: ocp.n_active, 1] >= 1) and np.all(rows[ocp.n_active:] == 0)


def test_update_writes_the_stiffness_once_and_the_references_per_row():
    ocp = _ocp()
    K = np.arange(36.0).reshape(6, 6)
    before = ocp.constants.copy()
    P = ocp.update(0.0, K, TOOL_DOWN, Q_READY, np.zeros(6), np.zeros(6))
    lay = ocp.layout
    np.testing.assert_array_equal(ocp.constants[lay.c_kbar], K.reshape(-1))
    changed = np.flatnonzero(ocp.constants != before)
    assert set(changed) <= set(range(lay.c_kbar.start, lay.c_kbar.stop))
    assert P is ocp.params and P.shape[1] == lay.np
    np.testing.assert_array_equal(P[:, lay.g_q_ref], np.broadcast_to(Q_READY, (30, 7)))


def test_references_on_the_grid():
    ocp = _ocp()
    ref = References(F=Function(lambda t: np.outer(np.sin(t), [0, 0, 1, 0, 0, 0]), 6, "sine"),
                     pose=PoseReference(Sampled([0.0, 1.0], [[0.5, 0, 0.3], [0.5, 0, 0.2]]),
                                        TOOL_DOWN))
    ocp = InteractionOCP(panda(), KP, KD, Weights(7), Constraints(), ref, 0.3, 30)
    P = ocp.update(0.5, np.zeros((6, 6)), TOOL_DOWN, Q_READY, np.zeros(6), np.zeros(6))
    lay = ocp.layout
    t = 0.5 + np.linspace(0, 0.3, 30)
    np.testing.assert_allclose(P[:, lay.g_f_ref][:, 2], np.sin(t))
    np.testing.assert_allclose(P[:, lay.g_p_ref][:, 2], 0.3 - 0.1 * t)
    np.testing.assert_allclose(P[:, lay.g_p_ref][:, 3:], 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"q": -1.0}, "positive semi-definite"),
        ({"p": np.ones((6, 6))}, "diagonal"),
        ({"F": [1.0, 2.0]}, "shape"),
        ({"u": np.nan}, "finite"),
    ],
)
def test_bad_weights(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Weights(7, **kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"F_min": [0, 0, 5, 0, 0, 0], "F_max": [0, 0, 1, 0, 0, 0]}, r"F_min\[2\] = 5 > F_max"),
        ({"p_min": [np.nan] * 6}, "NaN"),
        ({"u_max": -np.ones(7)}, "u_max"),
        ({"u_scale": 2.0}, r"^u_scale: expected a finite value in \(0, 1\] \(of the joint speed "
                           r"limits\), got 2.0$"),
        ({"u_scale": np.nan}, r"^u_scale: expected a finite value in \(0, 1\]"),
        ({"q_margin": -0.1}, r"^q_margin: expected a finite value in \[0, \d\.\d+\) rad \(below "
                             r"half the narrowest joint range\), got -0.1$"),
        ({"q_margin": 2.0}, r"^q_margin: expected a finite value in \[0, "),
        ({"u_max": np.inf}, r"^u_max: expected finite values \[rad/s\], got "),
        ({"u_max": np.r_[1.0, 0.0, np.ones(5)]}, r"^u_max: expected values > 0 rad/s, got "),
    ],
)
def test_bad_constraints(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Constraints(**kwargs).resolve(panda())


def test_bad_references_and_gains():
    with pytest.raises(ValueError, match="expected shape"):
        Function(lambda t: np.zeros((t.shape[0], 5)), 6, "bad")
    with pytest.raises(ValueError, match="dimension 7"):
        InteractionOCP(panda(), KP, KD, Weights(7), Constraints(),
                       References(q=Constant(np.zeros(6))), 0.3, 30)
    with pytest.raises(ValueError, match="kd"):
        InteractionOCP(panda(), KP, -KD, Weights(7), Constraints(), References(), 0.3, 30)
    with pytest.raises(ValueError, match="n_hor"):
        InteractionOCP(panda(), KP, KD, Weights(7), Constraints(), References(), 0.3, 1)
    with pytest.raises(ValueError, match="force_rate"):
        InteractionOCP(panda(), KP, KD, Weights(7), Constraints(), References(), 0.3, 30,
                       force_rate="fast")
    with pytest.raises(ValueError, match="contact: expected a Plane or None"):
        InteractionOCP(panda(), KP, KD, Weights(7), Constraints(), References(), 0.3, 30,
                       contact=([0, 0, 0], [0, 0, 1]))


def test_grid_step_limit_is_the_integrators_stability_bound():
    """Heun/Euler: 2 D/K_P free, D/K_P with the contact spring at its cap; the lagged model's
    fast root; Euler with the lagged model and a spring has no stable step."""
    tau = np.min(KD / KP)  # 0.2 s (joints 5-7)
    assert grid_step_limit(KP, KD) == pytest.approx(2 * tau, rel=1e-6)
    assert grid_step_limit(KP, KD, integrator=Integrator.EULER) == pytest.approx(2 * tau,
                                                                                 rel=1e-6)
    assert grid_step_limit(KP, KD, contact_spring=True) == pytest.approx(tau, rel=1e-6)
    assert grid_step_limit(KP, KD, integrator=Integrator.RK4) == pytest.approx(
        2.785293563 * tau, rel=1e-6)
    lag = 0.0266  # real roots of lag s^2 + s + K_P/D: joints 1-4 (3.75 1/s) have the fastest
    fast = (1 + np.sqrt(1 - 4 * lag * 3.75)) / (2 * lag)
    assert grid_step_limit(KP, KD, lag) == pytest.approx(2 / fast, rel=1e-6)
    assert grid_step_limit(KP, KD, lag, Integrator.EULER, contact_spring=True) == 0.0


def test_an_unstable_grid_step_is_refused_naming_the_arguments():
    chain = panda()
    with pytest.raises(ValueError, match=r"horizon, n_hor: expected a grid step horizon / "
                                         r"\(n_hor - 1\) <= 0.4 s.*got 100 / 29 = 3.448 s; use "
                                         r"n_hor >= 251 or horizon <= 11.6 s"):
        InteractionOCP(chain, KP, KD, Weights(7), Constraints(), References(), 100.0, 30)
    with pytest.raises(ValueError, match=r"horizon, n_hor, lag_s: .* <= 0.05994 s .*"
                                         r"lag_s = 0.0266 s"):
        InteractionOCP(chain, KP, KD, Weights(7), Constraints(), References(), 0.3, 3,
                       lag_s=0.0266)
    with pytest.raises(ValueError, match=r"n_hor: expected an int >= 3"):
        InteractionOCP(chain, KP, KD, Weights(7), Constraints(), References(), 0.3, 2,
                       lag_s=0.2)
    with pytest.raises(ValueError, match=r"^n_hor: expected an int >= 3 \(at least two grid "
                                         r"intervals\), got 30.0$"):
        InteractionOCP(chain, KP, KD, Weights(7), Constraints(), References(), 0.3, 30.0)
    for bad in (0.0, np.nan, np.inf, "x"):
        with pytest.raises(ValueError, match=r"^horizon: expected (a finite value > 0 s|a "
                                             r"number), got "):
            InteractionOCP(chain, KP, KD, Weights(7), Constraints(), References(), bad, 30)
    for bad in (-0.01, np.nan):
        with pytest.raises(ValueError, match=r"^lag_s: expected a finite value >= 0 s \(0: the "
                                             r"first-order model \(7\), > 0: the lagged one\), "
                                             r"got "):
            InteractionOCP(chain, KP, KD, Weights(7), Constraints(), References(), 0.3, 30,
                           lag_s=bad)
    with pytest.raises(ValueError, match=r"^n: expected an int >= 1, got 7.0$"):
        Weights(7.0)
    # at the limit itself (2 D/K_P = 0.4 s) it is accepted
    InteractionOCP(chain, KP, KD, Weights(7), Constraints(), References(), 4.0, 11)


class _WrongShape(Reference):
    """A reference that claims dimension 6 but returns (m, 3)."""

    dim = 6

    def __call__(self, t):
        return np.zeros((np.asarray(t).shape[0], 3))


def test_references_are_evaluated_on_the_horizon_grid_at_construction():
    def ocp(refs):
        return InteractionOCP(panda(), KP, KD, Weights(7), Constraints(), refs, 0.3, 30)

    with pytest.raises(ValueError, match=r"^references.F: expected shape \(30, 6\) "
                                         r"\[N, N\*m\] \(on the horizon grid\), got "
                                         r"\(30, 3\)$"):
        ocp(References(F=_WrongShape()))
    # right for Function's own 2-point check, wrong for the 30-point grid
    with pytest.raises(ValueError, match=r"references.F: .*\(30, 6\).*got \(2, 6\)"):
        ocp(References(F=Function(lambda t: np.zeros((2, 6)), 6, "fixed")))
    with pytest.raises(ValueError, match=r"references.pose.position: expected finite values"):
        ocp(References(pose=PoseReference(Function(
            lambda t: np.where(t[:, None] > 0.1, np.nan, 0.3) * np.ones((1, 3)), 3))))
    with pytest.raises(ValueError, match=r"references.q: evaluating the reference on the "
                                         r"horizon grid .* raised ZeroDivisionError"):
        ocp(References(q=Function(lambda t: np.zeros((t.shape[0], 7)) + (1 / 0 if t.size > 2
                                                                          else 0), 7)))
    with pytest.raises(ValueError, match=r"references.pose.rotation: expected rotation "
                                         r"matrices"):
        ocp(References(pose=PoseReference([0.5, 0, 0.3],
                                          lambda t: np.tile(2 * np.eye(3), (t.shape[0], 1, 1)))))
    with pytest.raises(ValueError, match=r"F: expected a Reference .* got ndarray"):
        References(F=np.zeros(6))


def test_weights_are_bounded_where_the_solver_steps_meaningfully():
    Weights(7, F=W_MAX, p=[W_MAX] * 6)
    for bad in (1e200, np.inf, 1.01 * W_MAX):
        with pytest.raises(ValueError, match=r"F: expected .*finite values in \[0, 1e\+06\]"):
            Weights(7, F=[0, 0, bad, 0, 0, 0])


def test_an_infinite_bound_on_the_wrong_side_is_refused():
    inf = np.inf
    with pytest.raises(ValueError, match=r"F_min\[2\]: expected a lower bound < inf"):
        Constraints(F_min=[-inf, -inf, inf, -inf, -inf, -inf]).resolve(panda())
    with pytest.raises(ValueError, match=r"p_max\[0\]: expected an upper bound > -inf"):
        Constraints(p_max=[-inf, inf, inf, inf, inf, inf]).resolve(panda())


@pytest.mark.parametrize("force_rate, lag", [("actual", 0.03), ("actual", 0.0),
                                             ("desired", 0.03)])
def test_lead_wrench_advances_the_wrench_along_the_models_force_rate(force_rate, lag):
    # F += lag_s * s K̄ J(q) r, r = v (lagged model), q' of (7) (first order) or u (desired);
    # J from the kinematics checked against MuJoCo's, s from the plane's own indicator
    from mpic.robot.kinematics import forward_kinematics, jacobian

    base = _ocp(force_rate)
    rng = np.random.default_rng(5)
    K = rng.normal(size=(6, 6))
    K = 300 * K @ K.T
    q = Q_READY + 0.1 * rng.normal(size=7)
    pose = forward_kinematics(base.chain, q)
    # the tool 10 mm out of a plane whose indicator ramps over 20 mm: 0 < s < 1
    p_tool = pose.position
    n = np.array([0.0, 0.2, 1.0]) / np.linalg.norm([0.0, 0.2, 1.0])
    ocp_plane = Plane(p_tool - 0.01 * n, n, margin=1e-3, band=0.02)
    ocp = InteractionOCP(base.chain, KP, KD, base.weights, Constraints(), base.references,
                         0.3, 30, contact=ocp_plane, force_rate=force_rate, lag_s=lag)
    lay = ocp.layout
    F_meas = np.array([0.1, -0.2, -1.5, 0.01, 0.0, -0.02])
    dq = 0.1 * rng.normal(size=7)
    q_d = q + 0.01 * rng.normal(size=7)
    x = ocp.initial_state(q, q_d, F_meas, pose.rotation, dq=dq if lag else None)
    ocp.update(0.0, K, pose.rotation, q, F_meas, x[lay.p])
    s, _ = ocp_plane.indicator(p_tool)
    assert 0.2 < s < 0.8
    J = jacobian(ocp.chain, q)
    u = rng.normal(size=7)
    if force_rate == "desired":
        r = J @ u
    elif lag:
        r = J @ dq
    else:
        r = J @ ((KP * (q_d - q) - J.T @ F_meas) / KD)
    x0 = x.copy()
    out = ocp.lead_wrench(x, u, 0.01)
    assert out is x
    np.testing.assert_allclose(x[lay.F], F_meas + 0.01 * s * (K @ r), rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(np.delete(x, np.arange(lay.F.start, lay.F.stop)),
                                  np.delete(x0, np.arange(lay.F.start, lay.F.stop)))
    # no lag, no change
    y = x0.copy()
    np.testing.assert_array_equal(ocp.lead_wrench(y, u, 0.0), x0)


@pytest.mark.parametrize("force_rate", ["desired", "actual"])
def test_dynamics_and_constraints_read_only_the_constant_data(force_rate):
    """The grid row holds only the references: f, its products and the constraint rows give
    the same bits with a NaN-filled row (all their data is in c and ci)."""
    ocp = _ocp(force_rate)
    lay = ocp.layout
    rng = np.random.default_rng(11)
    K = rng.normal(size=(6, 6))
    ocp.update(0.0, 300 * K @ K.T, TOOL_DOWN, Q_READY, np.zeros(6), np.zeros(6))
    x = 0.3 * rng.normal(size=lay.nx)
    x[lay.q] = Q_READY
    x[lay.p.start : lay.p.start + 3] = [0.5, 0.0, 0.305]  # inside the indicator's band
    u, vec, vh = rng.normal(size=7), rng.normal(size=lay.nx), rng.normal(size=lay.nh)
    c, ci = ocp.constants, ocp.int_constants
    res = []
    for p in (ocp.params[0], np.full(lay.np, np.nan)):
        w = np.zeros(lay.nw)
        fx, gx, gu = np.empty(lay.nx), np.empty(lay.nx), np.empty(7)
        hx, ghx = np.empty(lay.nh), np.empty(lay.nx)
        ocp.problem.f(fx, 0.0, x, u, p, c, ci, w)
        ocp.problem.dfdx_vec(gx, 0.0, x, u, p, c, ci, w, vec)
        ocp.problem.dfdu_vec(gu, 0.0, x, u, p, c, ci, w, vec)
        ocp.problem.h(hx, 0.0, x, u, p, c, ci, w)
        ocp.problem.dhdx_vec(ghx, 0.0, x, u, p, c, ci, w, vh)
        res.append([fx, gx, gu, hx[: ocp.n_active], ghx, w])
    for got, ref in zip(*res, strict=True):
        assert np.all(np.isfinite(ref))
        np.testing.assert_array_equal(got, ref)


def test_lead_wrench_rejects_bad_input():
    ocp = _ocp("actual")
    nx, n = ocp.layout.nx, ocp.chain.n
    x, u = np.zeros(nx), np.zeros(n)
    cases = [
        (dict(x=np.zeros(nx - 1)), rf"x: expected a float64 array of shape \({nx},\) .*got a "
                                   rf"float64 array of shape \({nx - 1},\)"),
        (dict(x=np.zeros(nx, dtype=np.float32)), r"x: expected a float64 array .*float32"),
        (dict(x=list(x)), r"x: expected a float64 array .*got a list"),
        (dict(x=np.full(nx, np.nan)), r"x: expected finite values"),
        (dict(u=np.zeros(n + 1)), rf"u: expected shape \({n},\) \[rad/s\], got \({n + 1},\)"),
        (dict(u=np.full(n, np.inf)), r"u: expected finite values"),
        (dict(lag_s=-0.01), r"lag_s: expected a finite value >= 0 s, got -0.01"),
        (dict(lag_s=np.nan), r"lag_s: expected a finite value >= 0 s, got nan"),
    ]
    for kw, match in cases:
        args = dict(x=x.copy(), u=u, lag_s=0.01) | kw
        with pytest.raises(ValueError, match=match):
            ocp.lead_wrench(args["x"], args["u"], args["lag_s"])


def test_set_plane_point_moves_the_contact_model_too():
    base = _ocp("actual")
    plane = Plane(np.array([0.5, 0.0, 0.2]), np.array([0.0, 0.2, 1.0]), margin=1e-3, band=0.02)
    ocp = InteractionOCP(base.chain, KP, KD, base.weights, Constraints(), base.references,
                         0.3, 30, contact=plane)
    p = np.array([0.45, 0.05, 0.23])
    ocp.set_plane_point(p)
    np.testing.assert_array_equal(ocp.plane_point, p)
    np.testing.assert_array_equal(ocp.contact.point, p)
    # the same plane otherwise (Plane renormalises its normal: to the last bit)
    np.testing.assert_allclose(ocp.contact.normal, plane.normal, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ocp.contact.R_world_obj, plane.R_world_obj, rtol=0, atol=1e-15)
    assert (ocp.contact.margin, ocp.contact.band) == (plane.margin, plane.band)
    with pytest.raises(ValueError, match=r"point: expected shape \(3,\) \[m\], got \(2,\)"):
        ocp.set_plane_point([0.0, 0.0])
    np.testing.assert_array_equal(ocp.contact.point, p)
    with pytest.raises(ValueError, match="has no geometric contact"):
        _ocp("actual", geometric=False).set_plane_point(p)


def test_a_position_reference_shift_moves_the_grid_rows_reference_only():
    """shift_position_reference adds its (3,) shift to the position reference of every grid
    row from the next update (the orientation's rows untouched); zeros give the reference
    back to the last bit; a bad shift is refused by name."""
    ocp = _ocp("actual")
    args = (0.0, np.eye(6), np.eye(3), Q_READY, np.zeros(6), np.zeros(6))
    s = ocp._s_pref
    before = ocp.update(*args)[:, s].copy()
    shift = np.array([0.0, 0.001, -0.0098])
    ocp.shift_position_reference(shift)
    after = ocp.update(*args)[:, s].copy()
    np.testing.assert_array_equal(after[:, :3], before[:, :3] + shift)
    np.testing.assert_array_equal(after[:, 3:], before[:, 3:])
    ocp.shift_position_reference(np.zeros(3))
    np.testing.assert_array_equal(ocp.update(*args)[:, s], before)
    with pytest.raises(ValueError, match=r"shift_m: expected shape \(3,\) \[m\]"):
        ocp.shift_position_reference([0.0, 0.01])
    with pytest.raises(ValueError, match="shift_m"):
        ocp.shift_position_reference([0.0, np.nan, 0.0])


def test_the_input_rate_free_band_is_checked_as_a_rate_not_a_weight():
    from mpic.ocp.problem import W_MAX, Weights

    # a band beyond W_MAX is a rate [rad/s^2], not a weight ratio: accepted as it is
    w = Weights(7, du_free=2.0 * W_MAX)
    assert np.all(w.du_free == 2.0 * W_MAX) and not w.du_free.flags.writeable
    np.testing.assert_array_equal(Weights(7, du_free=[1.0, 2, 3, 4, 5, 6, 7]).du_free,
                                  [1.0, 2, 3, 4, 5, 6, 7])
    for bad, words in ((-1.0, r"du_free.*rad/s\^2"), (np.nan, "du_free"),
                       (np.eye(7), r"du_free: expected a number or shape \(7,\)")):
        with pytest.raises(ValueError, match=words):
            Weights(7, du_free=bad)
