"""Closed-loop force control of the simulated Panda by the InteractionMPC (slow: MuJoCo runs).

Every run is short (<= 1.5 s simulated, 150 MPC steps) and uses the TRUE contact force of the
simulator for its assertions; the MPC itself is fed the plant's momentum-observer estimate
(``Measurement.F_ext``) and the measured joint velocities. The configuration is the tuned one
of the force scenarios: the lagged robot model (``lag_s`` from :func:`_lag`), the force rate of
the actual motion, a geometric contact model whose indicator ramp (1 mm) is centred on the
surface, a pose reference that lands on the surface with zero velocity at 0.45 s (weighted only
out of contact), and a force reference that ramps smoothly from 0 to its value from 0.45 s on.
"""

import mujoco
import numpy as np
import pytest

from mpic.control.controller import ContactModel, InteractionMPC, velocity_lag
from mpic.interaction.plane import Plane
from mpic.ocp.problem import Constraints, Weights
from mpic.ocp.references import Function, PoseReference, References
from mpic.robot.chain import Tool, panda
from mpic.robot.ik import inverse_kinematics
from mpic.robot.panda import KD as PANDA_KD
from mpic.robot.panda import KP as PANDA_KP
from mpic.robot.panda import Q_READY
from mpic.sim.environments import FoamBlock, RigidSurface
from mpic.sim.plant import Plant, PlantConfig
from mpic.solver.options import SolverOptions

pytestmark = pytest.mark.slow

SURF = np.array([0.5, 0.0, 0.2])
TOOL_DOWN = np.diag([1.0, -1.0, -1.0])
T_LAND = 0.45  # the approach reference reaches the surface [s]
RAMP_S = 0.4  # duration of the force reference's ramp [s]


def _smooth(r):
    r = np.clip(r, 0.0, 1.0)
    return r * r * r * (10.0 - 15.0 * r + 6.0 * r * r)


def _lag(plant: Plant, q) -> float:
    """The PD loop's inertial lag along world z from the plant's M(q) at ``q`` [s]."""
    m = plant.model
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, plant.data, M)
    n = plant.n
    lag = velocity_lag(plant.tool_jacobian(q), M[:n, :n], PANDA_KD)
    Jz = plant.tool_jacobian(q)[2]  # the same by hand
    assert lag == pytest.approx((Jz @ (Jz / PANDA_KD)) / (Jz @ np.linalg.solve(M[:n, :n], Jz)))
    return lag


def run(env: str, *, model_k: float = 500.0, kind: str = "geometric", gap: float = 0.02,
        F_target: float = -2.0, ramp: bool = True, land_below: float = 0.0, qz: float = 1e5,
        F_min: float | None = None, steps: int = 150, pose_in_contact: bool = False,
        lag_s: float | None = None, penalty_min: float = 1.0):
    """One closed-loop run; returns (t, F_true_z, dz_tool, fallbacks) arrays (K,)."""
    chain = panda(Tool.pushing_tip())
    z0 = SURF[2] + gap
    q0 = inverse_kinematics(chain, np.array([SURF[0], SURF[1], z0]), TOOL_DOWN, Q_READY)
    e = (FoamBlock(surface_point=SURF, stiffness=500.0) if env == "foam"
         else RigidSurface.table(height=SURF[2], center=(SURF[0], SURF[1])))
    plant = Plant(PlantConfig(chain=chain, kp=PANDA_KP, kd=PANDA_KD, environment=e, q0=q0))
    meas = plant.reset(q0)
    lag = _lag(plant, q0) if lag_s is None else lag_s

    def zpath(t):
        out = np.empty((t.shape[0], 3))
        out[:, 0], out[:, 1] = SURF[0], SURF[1]
        z_end = SURF[2] - land_below
        out[:, 2] = z_end + (z0 - z_end) * (1.0 - _smooth(t / T_LAND))
        return out

    def fref(t):
        out = np.zeros((t.shape[0], 6))
        out[:, 2] = F_target * (_smooth((t - T_LAND) / RAMP_S) if ramp else 1.0)
        return out

    refs = References(F=Function(fref, 6), pose=PoseReference(Function(zpath, 3), TOOL_DOWN))
    pz, pz_free = (qz, 0.0) if pose_in_contact else (0.0, qz)
    w = Weights(7, p=[1e4, 1e4, pz, 10, 10, 10], p_free=[0, 0, pz_free, 0, 0, 0],
                F=[0, 0, 1.0, 0, 0, 0], u=0.1)
    k = np.array([0, 0, model_k, 0, 0, 0])
    if kind == "geometric":
        cm = ContactModel(kind="geometric", force_rate="actual",
                          plane=Plane(SURF, [0, 0, 1.0], k, band=1e-3, margin=-0.5e-3))
    else:  # the plane gives the task frame (the identity) and the stiffness
        cm = ContactModel(kind="threshold", plane=Plane(SURF, [0, 0, 1.0], k),
                          force_rate="actual")
    cons = Constraints() if F_min is None else Constraints(
        F_min=[-np.inf, -np.inf, F_min, -np.inf, -np.inf, -np.inf])
    u_max = tuple(chain.dq_max * 0.5)
    opts = SolverOptions(horizon=0.3, dt=0.01, n_hor=30, max_grad_iter=4, max_mult_iter=1,
                         u_min=tuple(-np.array(u_max)), u_max=u_max, penalty_min=penalty_min)
    mpc = InteractionMPC(chain, PANDA_KP, PANDA_KD, w, cons, refs, cm, options=opts,
                         deadline_s=1.0, lag_s=lag)
    mpc.reset(q0)
    t, F, dz, fb = [], [], [], 0
    for _ in range(steps):
        cmd = mpc.step(meas.t, meas.q, meas.F_ext, dq=meas.dq)
        fb += cmd.fallback is not None
        t.append(meas.t)
        F.append(meas.F_ext_true[2])
        dz.append((plant.tool_jacobian(meas.q) @ meas.dq)[2])
        meas = plant.step(cmd.q_d)
    return np.array(t), np.array(F), np.array(dz), fb


def _contact(F):
    idx = np.flatnonzero(np.abs(F) > 0.1)
    assert idx.size, "never in contact"
    return int(idx[0])


def test_foam_force_settles_without_overshoot():
    t, F, _, fb = run("foam")
    c = _contact(F)
    assert fb == 0
    assert 0.4 <= t[c] <= 0.6
    # measured: peak |F| 2.045 N (2.3 % over the target), final error < 1e-3 N
    assert np.max(-F) <= 2.0 * 1.05
    assert np.mean(np.abs(F[-30:] + 2.0)) <= 0.01 * 2.0
    # settled within 5 % by 0.6 s after contact and staying (measured: 0.12 s)
    outside = np.flatnonzero(np.abs(F + 2.0) > 0.1)
    assert t[outside[-1]] - t[c] <= 0.6


def test_rigid_force_reaches_the_target():
    t, F, _, fb = run("table", model_k=np.inf)
    c = _contact(F)
    assert fb == 0
    assert 0.4 <= t[c] <= 0.7
    # measured: peak |F| 2.98 N (49 %) -- the paper's bound (5 %) is NOT met (the impact of
    # the 4.4 kg Cartesian mass at 3.6 mm/s plus the ramp already under way); final mean
    # error 0.014 N (0.7 %), ripple from the stick-slip of the tip on the table
    assert np.max(-F) <= 2.0 * 1.75
    assert abs(np.mean(F[-30:]) + 2.0) <= 0.02 * 2.0


def test_wrong_stiffness_on_rigid_overshoots():
    """The paper's third case: the table, modelled as 500 N/m foam: a large overshoot."""
    _, F_right, _, _ = run("table", model_k=np.inf)
    _, F_wrong, _, fb = run("table", model_k=500.0)
    assert fb == 0
    over_right = np.max(-F_right) / 2.0 - 1.0
    over_wrong = np.max(-F_wrong) / 2.0 - 1.0
    assert over_wrong >= 0.5  # measured ~ 2.2 (220 %)
    assert over_wrong >= 3.0 * over_right


def test_force_box_holds_while_the_reference_asks_more():
    """F_z >= -8 N in the MPC while the reference asks -12 N on foam, from the surface."""
    t, F, _, fb = run("foam", gap=0.0, F_target=-12.0, ramp=False, qz=0.0, F_min=-8.0,
                      penalty_min=1e3)
    assert fb == 0
    # measured: min F_z = -8.067 N (excess 0.067 N), final mean -8.04 N
    assert np.min(F) >= -8.0 - 0.1
    assert np.mean(F[-30:]) <= -7.5  # and it does press up to the bound


def test_geometric_model_anticipates_the_contact():
    """Same approach reference (ending 1 cm inside the foam, force reference 0): the geometric
    model predicts the force and slows the tool before the contact, lowering the peak; the
    threshold model sees nothing until the force is measured."""
    kw = {"gap": 0.02, "land_below": 0.01, "ramp": False, "qz": 1e4, "pose_in_contact": True,
          "F_target": 0.0}
    _, F_g, dz_g, fb_g = run("foam", kind="geometric", **kw)
    _, F_t, dz_t, fb_t = run("foam", kind="threshold", **kw)
    assert fb_g == fb_t == 0
    cg, ct = _contact(F_g), _contact(F_t)
    v_g, v_t = abs(dz_g[cg - 1]), abs(dz_t[ct - 1])
    # measured: 25 mm/s vs 109 mm/s; peaks 0.38 N vs 2.03 N
    assert v_g < 0.5 * v_t
    assert np.max(-F_g) < 0.5 * np.max(-F_t)
