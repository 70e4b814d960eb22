"""The scratch row of the interaction OCP: its length covers everything the compiled functions
touch, and the products only read what f cached there (the Jacobian, q̇, s, r)."""

import numpy as np
import pytest
from test_ocp_model import _ocp

from mpic.ocp import layout as L
from mpic.ocp import model
from mpic.robot.kinematics import jacobian
from mpic.robot.panda import Q_READY


@pytest.mark.parametrize("force_rate", ["desired", "actual"])
def test_functions_stay_inside_the_scratch_row_and_cache_the_jacobian(force_rate):
    ocp = _ocp(force_rate, True)
    lay = ocp.layout
    rng = np.random.default_rng(4)
    ocp.update(0.0, 300 * np.eye(6), np.eye(3), Q_READY, np.zeros(6), np.zeros(6))
    x = 0.1 * rng.normal(size=lay.nx)
    x[lay.q] = Q_READY + 0.1 * rng.normal(size=7)
    x[2 * 7 + 6:2 * 7 + 9] = [0.5, 0.0, 0.305]  # inside the indicator's band
    u = rng.normal(size=7)
    vec = rng.normal(size=lay.nx)
    extra = 17
    w = np.full(lay.nw + extra, 123.0)
    out = np.empty(lay.nx)
    p, c, ci = ocp.params[0], ocp.constants, ocp.int_constants
    model.f(out, 0.0, x, u, p, c, ci, w)
    J = w[L.W_J:L.W_J + 6 * 7].reshape(6, 7)
    np.testing.assert_allclose(J, jacobian(ocp.chain, x[lay.q]), rtol=0, atol=1e-15)
    cached = w[:L.W_J + 6 * 7 + 7 + 4 + 6].copy()
    model.dfdx_vec(out, 0.0, x, u, p, c, ci, w, vec)
    model.dfdu_vec(np.empty(7), 0.0, x, u, p, c, ci, w, vec)
    ocp.problem.l(0.0, x, u, p, c, ci, w)
    ocp.problem.dldx(out, 0.0, x, u, p, c, ci, w)
    assert np.all(w[lay.nw:] == 123.0)
    assert np.array_equal(w[:cached.size], cached)  # the products leave f's cache alone
