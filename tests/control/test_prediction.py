"""Open loop: the MPC's prediction model against the simulated plant in quasi-static contact
on foam (the issue's model-mismatch measurement).

From -2 N steady contact, q_d moves the tool down at 1 cm/s for 0.3 s (one horizon). The
prediction (the OCP's dynamics, Heun at 1 ms) and the plant agree to 0.016 N / 0.05 mm with the
paper's first-order model (7) and 0.026 N / 0.03 mm with the inertial-lag model, against a force
change of 0.48 N and 0.95 mm of motion. Stated tolerance: 0.05 N and 0.1 mm.
"""

from dataclasses import replace

import numpy as np
import pytest

from mpic.ocp import model
from mpic.scenarios import runner as R
from mpic.scenarios.registry import force_foam

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("lag", [0.0, None], ids=["first-order", "inertial-lag"])
def test_prediction_matches_the_plant_in_quasi_static_contact(lag):
    cfg = force_foam()
    cfg = replace(cfg, model=replace(cfg.model, lag_s=lag))
    st = R.build(cfg)
    plant, mpc, meas = st.plant, st.mpc, st.meas
    for _ in range(150):  # closed loop into steady contact at -2 N
        meas = plant.step(mpc.step(meas.t, meas.q, meas.F_ext, dq=meas.dq).q_d)
    assert meas.F_ext_true[2] == pytest.approx(-2.0, abs=0.01)

    u = np.linalg.pinv(plant.tool_jacobian(meas.q)[:3]) @ np.array([0.0, 0.0, -0.01])
    ocp = mpc.ocp
    mpc._kin.update(meas.q)
    anchor = ocp.anchor(meas.t, mpc._kin.rotation)
    extra = {"dq": meas.dq} if ocp.layout.lag else {}
    x = ocp.initial_state(meas.q, mpc.q_d, meas.F_ext, anchor, mpc._kin.T, **extra)
    P = ocp.update(meas.t, mpc._stiffness(meas.q, meas.F_ext), anchor, meas.q, meas.F_ext,
                   x[ocp.layout.p])
    lay = ocp.layout
    w, k1, k2 = np.zeros(lay.nw), np.zeros(lay.nx), np.zeros(lay.nx)
    pred = []
    for i in range(300):  # Heun, 1 ms
        model.f(k1, 0.0, x, u, P[0], ocp.constants, ocp.int_constants, w)
        model.f(k2, 0.0, x + 1e-3 * k1, u, P[0], ocp.constants, ocp.int_constants, w)
        x = x + 0.5e-3 * (k1 + k2)
        if (i + 1) % 10 == 0:
            pred.append((x[lay.F][2], x[lay.p][2]))
    pred = np.array(pred)

    q_d, act = mpc.q_d.copy(), []
    for _ in range(30):
        q_d = q_d + 0.01 * u
        m = plant.step(q_d)
        act.append((m.F_ext_true[2], m.p_tool[2]))
    act = np.array(act)
    dF = act[-1, 0] - meas.F_ext_true[2]
    assert dF < -0.3  # the push is real: about -0.48 N
    assert np.max(np.abs(act[:, 0] - pred[:, 0])) < 0.05
    assert np.max(np.abs(act[:, 1] - pred[:, 1])) < 1e-4
