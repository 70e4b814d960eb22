"""Constraint terms: rows of boxes, task-frame wrench bounds and half-spaces, their products
against central differences, labels, and that changing constraints never recompiles."""

import numpy as np
import pytest

from mpic.ocp import layout as L
from mpic.ocp.constraints import (
    HalfSpace,
    InputBox,
    PoseBox,
    Row,
    StateBox,
    WrenchBox,
    bound_vector,
    input_box,
    row_data,
)
from mpic.ocp.problem import Constraints, InteractionOCP, Weights
from mpic.ocp.references import References
from mpic.robot.chain import panda
from mpic.robot.panda import Q_READY
from mpic.solver._build import build_key
from mpic.solver.derivatives import check_derivatives
from mpic.solver.options import Integrator

KP = np.array([300.0, 300, 300, 300, 50, 50, 50])
KD = np.array([80.0, 80, 80, 80, 10, 10, 10])


def _tilt(deg):
    a = np.radians(deg)
    return np.array([[1.0, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _ocp(terms=(), constraints=None):
    cons = constraints or Constraints(F_min=[-np.inf, -np.inf, -8, -np.inf, -np.inf, -np.inf])
    return InteractionOCP(panda(), KP, KD, Weights(7, p=1.0), cons, References(), 0.3, 30,
                          terms=terms)


def _h(ocp, x):
    out = np.zeros(ocp.layout.nh)
    ocp.problem.h(out, 0.0, x, np.zeros(7), ocp.params[0], ocp.constants, ocp.int_constants,
                  np.zeros(ocp.layout.nw))
    return out[: ocp.n_active]


def test_task_frame_wrench_bound_and_half_space_rows():
    R = _tilt(15.0)
    n = R[:, 2]
    ocp = _ocp(terms=[WrenchBox(F_min=[-np.inf, -np.inf, -6.0, -np.inf, -np.inf, -np.inf],
                                F_max=[1.0, np.inf, np.inf, np.inf, np.inf, np.inf], frame=R,
                                name="normal_force"),
                      HalfSpace([0.5, 0.0, 0.2], -n, name="depth")])
    labels = ocp.constraint_labels()
    assert labels[-4:-1] == ["F[2] >= -8", "F_task[0] <= 1", "F_task[2] >= -6"]
    assert labels[-1].startswith("depth: n.p <= ")
    lay = ocp.layout
    x = np.zeros(lay.nx)
    x[lay.q] = Q_READY
    F = np.array([0.3, 0.2, -7.0])
    x[lay.F.start : lay.F.start + 3] = F
    x[lay.p.start : lay.p.start + 3] = [0.5, 0.01, 0.19]
    h = _h(ocp, x)
    Ft = R.T @ F
    assert h[-3] == pytest.approx(Ft[0] - 1.0, abs=1e-15)
    assert h[-2] == pytest.approx(-6.0 - Ft[2], abs=1e-15)  # -F_n <= 6 N
    assert h[-1] == pytest.approx(-n @ (x[lay.p.start : lay.p.start + 3] - [0.5, 0.0, 0.2]),
                                  abs=1e-15)
    rng = np.random.default_rng(0)
    for _ in range(3):
        x = 0.3 * rng.normal(size=lay.nx)
        x[lay.q] = Q_READY + 0.1 * rng.normal(size=7)
        rep = check_derivatives(ocp.problem, x, rng.normal(size=7), ocp.params[0])
        assert rep.ok(1e-6), str(rep)
        assert "dhdx_vec" in rep.errors


def test_world_boxes_give_the_old_rows_exactly():
    """A world-frame box row is sign * (x - bound), bit for bit."""
    ocp = _ocp(constraints=Constraints(p_min=[0.2, -0.5, 0.1, -np.inf, -np.inf, -np.inf],
                                       F_min=[-np.inf, -np.inf, -8, -np.inf, -np.inf, -np.inf]))
    lay = ocp.layout
    rng = np.random.default_rng(1)
    x = rng.normal(size=lay.nx)
    h = _h(ocp, x)
    for k, label in enumerate(ocp.constraint_labels()):
        block, rest = label.split("[")
        j = int(rest.split("]")[0])
        idx = {"q": lay.q, "p": lay.p, "F": lay.F}[block].start + j
        bound = float(label.split()[-1])
        sign = 1.0 if "<=" in label else -1.0
        if abs(bound) < 1e5:  # the labels round the bound: compare where they are exact
            b = ocp.bounds[f"{block}_{'max' if sign > 0 else 'min'}"][j]
            assert h[k] == sign * (x[idx] - b)


def test_changing_constraints_never_recompiles():
    keys = {build_key(o.problem, Integrator.HEUN) for o in (
        _ocp(),
        _ocp(constraints=Constraints(F_max=[np.inf, np.inf, 20.0, np.inf, np.inf, np.inf])),
        _ocp(terms=[HalfSpace([0.5, 0, 0.2], [0, 0, -1.0]), WrenchBox(-5.0, 5.0,
                                                                      frame=_tilt(10.0))]),
    )}
    assert len(keys) == 1


def test_bad_constraints_are_named():
    lay = L.OcpLayout(7, L.constraint_rows(7))
    with pytest.raises(ValueError, match=r"box.lower\[2\]: expected a finite bound or -inf"):
        StateBox("F", lower=[0, 0, np.inf, 0, 0, 0]).rows(lay)
    with pytest.raises(ValueError, match="expected lower <= upper"):
        PoseBox(1.0, 0.0).rows(lay)
    with pytest.raises(ValueError, match="frame: expected a rotation"):
        WrenchBox(-1.0, 1.0, frame=np.ones((3, 3))).rows(lay)
    with pytest.raises(ValueError, match=r"^half_space.normal: expected a non-zero vector of "
                                         r"finite length, got array\(\[0., 0., 0.\]\)$"):
        HalfSpace([0, 0, 0], [0, 0, 0]).rows(lay)
    with pytest.raises(ValueError, match=r"^wall.normal: expected finite values, got "):
        HalfSpace([0, 0, 0], [0, 0, np.nan], name="wall").rows(lay)
    with pytest.raises(ValueError, match=r"^wall.point: expected shape \(3,\) \[m\], got \(2,\)$"):
        HalfSpace([0, 0], [0, 0, 1.0], name="wall").rows(lay)
    with pytest.raises(ValueError, match=r"^wall.point: expected finite values \[m\], got "):
        HalfSpace([0, 0, np.inf], [0, 0, 1.0], name="wall").rows(lay)
    with pytest.raises(ValueError, match="expected at most"):
        row_data([Row(0, (1.0,), 0.0, "r")] * (lay.nh + 1), lay.nh)
    with pytest.raises(ValueError, match=r"expected at most 46 rows"):
        _ocp(terms=[HalfSpace([0.5, 0, 0.2], [0, 0, -1.0])] * 32)  # 15 box rows + 32 > 46


def test_bound_vector_takes_none_a_scalar_or_dim_values_and_names_a_bad_one():
    np.testing.assert_array_equal(bound_vector("b", None, 3, -np.inf), [-np.inf] * 3)
    np.testing.assert_array_equal(bound_vector("b", 2.0, 3, 0.0), [2.0] * 3)
    np.testing.assert_array_equal(bound_vector("b", [1, np.inf, -np.inf], 3, 0.0),
                                  [1.0, np.inf, -np.inf])
    with pytest.raises(ValueError, match=r"^b: expected shape \(3,\) \(\+-inf: no bound\), "
                                         r"got \(2,\)$"):
        bound_vector("b", [1.0, 2.0], 3, 0.0)
    with pytest.raises(ValueError, match=r"^b: expected no NaN \(\+-inf allowed\)"):
        bound_vector("b", np.nan, 3, 0.0)
    with pytest.raises(ValueError, match=r"^b: expected an array of numbers .*got 'x'$"):
        bound_vector("b", "x", 3, 0.0)


def test_the_input_box_is_a_constraint_term_of_the_solvers_projection():
    # Constraints' |u| <= u_max is an InputBox among the constraint terms, with no rows of h;
    # the OCP's input_box (the solver's projection bounds) is exactly that box
    chain = panda()
    ocp = _ocp(constraints=Constraints(u_scale=0.3))
    (box,) = [t for t in ocp.constraint_terms if isinstance(t, InputBox)]
    assert box.rows(ocp.layout) == []
    u_max = Constraints(u_scale=0.3).resolve(chain)["u_max"]
    np.testing.assert_array_equal(ocp.input_box[0], -u_max)
    np.testing.assert_array_equal(ocp.input_box[1], u_max)
    # no rows: another input box, the same rows
    assert ocp.n_active == _ocp(constraints=Constraints(u_scale=1.0)).n_active
    assert ocp.constraint_labels() == _ocp(constraints=Constraints(u_scale=1.0)).constraint_labels()
    # one more InputBox in terms tightens it (per side, per joint): the intersection
    tight = InputBox(u_min=-0.1, u_max=[0.2, 0.1, 5.0, 0.1, 0.1, 0.1, 0.1], name="slow")
    lo, hi = _ocp(terms=[tight], constraints=Constraints(u_scale=0.3)).input_box
    np.testing.assert_array_equal(lo, np.maximum(-u_max, -0.1))
    np.testing.assert_array_equal(hi, np.minimum(u_max, tight.u_max))
    assert hi[2] == u_max[2]


def test_the_input_box_reaches_the_solver_and_bad_boxes_are_named():
    from mpic.control import ContactModel, InteractionMPC
    from mpic.ocp.references import Constant
    from mpic.solver.options import SolverOptions

    chain = panda()
    refs = References(q=Constant(Q_READY))
    opts = SolverOptions(horizon=0.3, dt=0.01, n_hor=30, max_grad_iter=4)
    mpc = InteractionMPC(chain, KP, KD, Weights(7, q=1.0), Constraints(), refs,
                         ContactModel(kind="none"), options=opts,
                         terms=[InputBox(u_min=-0.05, u_max=0.07)])
    u_max = Constraints().resolve(chain)["u_max"]
    np.testing.assert_array_equal(mpc.options.u_min, np.maximum(-u_max, -0.05))
    np.testing.assert_array_equal(mpc.options.u_max, np.minimum(u_max, 0.07))
    for box, words in ((InputBox(u_min=0.2, u_max=0.1), r"input_box: expected u_min <= u_max"),
                       (InputBox(u_max=[0.1, np.nan, 0, 0, 0, 0, 0]), "no NaN"),
                       (InputBox(u_min=np.inf), r"u_min\[0\]: expected a finite bound"),
                       (InputBox(u_max=(1.0, 2.0)), r"u_max: expected shape \(7,\)")):
        with pytest.raises(ValueError, match=words):
            _ocp(terms=[box])
    with pytest.raises(ValueError, match="expected an InputBox"):
        input_box([], 7)
    with pytest.raises(ValueError, match=r"fast: expected a finite, non-empty input box"):
        input_box([InputBox(u_max=1.0, name="fast")], 7)
    with pytest.raises(ValueError, match=r"a, b: expected a finite, non-empty input box, got "
                                         r"\[0.5, 0.2\] rad/s for u\[0\]"):
        input_box([InputBox(-1.0, 0.2, "a"), InputBox(0.5, 1.0, "b")], 7)
