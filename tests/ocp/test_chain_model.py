"""The OCP's functions specialised to the chain: the generic model's values to 1e-12, the
generated kinematics compiled in, one module (and one solver cache key) per chain."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mpic.interaction.plane import Plane
from mpic.ocp import model as generic
from mpic.ocp.chain_model import (
    KINEMATICS_GLOBAL,
    KINEMATICS_GLOBALS,
    N_STATEMENT,
    chain_model,
    chain_model_source,
)
from mpic.ocp.problem import Constraints, InteractionOCP, Weights
from mpic.ocp.references import Constant, PoseReference, References
from mpic.robot.chain import Tool, homogeneous, panda, rot_z
from mpic.robot.codegen import chain_kernels
from mpic.robot.panda import Q_READY
from mpic.solver._build import build_key
from mpic.solver.options import Integrator

KP = np.array([300.0, 300, 300, 300, 50, 50, 50])
KD = np.array([80.0, 80, 80, 80, 10, 10, 10])


def _ocp(chain, force_rate="desired"):
    refs = References(q=Constant(Q_READY), F=Constant([0, 0, -2.0, 0, 0, 0]),
                      pose=PoseReference([0.5, 0.0, 0.3], np.diag([1.0, -1.0, -1.0])))
    contact = Plane([0.5, 0.0, 0.3], [0.0, 0.2, 1.0], margin=1e-3, band=0.02)
    w = Weights(7, q=0.3, p=[1e4, 1e4, 5, 10, 10, 10], F=[0.5, 0, 1, 0, 0, 0], u=0.1,
                q_T=0.1, p_T=1.0, F_T=0.2, p_free=[0, 0, 30, 0, 0, 0])
    return InteractionOCP(chain, KP, KD, w, Constraints(), refs, 0.3, 30, contact=contact,
                          force_rate=force_rate)


def test_the_ocp_uses_the_chains_generated_kinematics():
    chain = panda(Tool.chalk())
    ocp = _ocp(chain)
    mod = chain_model(chain)
    assert ocp.problem.f is mod.f and mod.f is not generic.f
    assert getattr(mod, KINEMATICS_GLOBAL) is chain_kernels(chain).fk_jacobian
    for name, generated in KINEMATICS_GLOBALS.items():
        assert getattr(mod, name) is getattr(chain_kernels(chain), generated)
        assert getattr(generic, name) is not getattr(mod, name)
    assert chain_model(chain) is mod


@pytest.mark.parametrize("force_rate", ["desired", "actual"])
def test_specialised_functions_equal_the_generic_ones(force_rate):
    chain = panda(Tool.chalk())
    ocp = _ocp(chain, force_rate)
    mod = chain_model(chain)
    lay = ocp.layout
    rng = np.random.default_rng(4)
    worst = 0.0
    for trial in range(20):
        K = rng.normal(size=(6, 6))
        q = Q_READY + 0.3 * rng.normal(size=7)
        ocp.update(0.0, 300 * K @ K.T, np.eye(3), q, np.zeros(6), np.zeros(6))
        x = 0.3 * rng.normal(size=lay.nx)
        x[lay.q] = q
        x[2 * 7 + 6:2 * 7 + 9] = [0.5, 0.0, 0.3 + 0.01 * rng.uniform(-1, 2)]
        u, vec = rng.normal(size=7), rng.normal(size=lay.nx)
        p, c, ci = ocp.params[trial % 30], ocp.constants, ocp.int_constants
        res = []
        for m in (mod, generic):
            w = np.zeros(lay.nw)
            fx, gx, gu, h = (np.empty(lay.nx), np.empty(lay.nx), np.empty(7),
                             np.empty(lay.nh))
            m.f(fx, 0.0, x, u, p, c, ci, w)
            m.dfdx_vec(gx, 0.0, x, u, p, c, ci, w, vec)
            m.dfdu_vec(gu, 0.0, x, u, p, c, ci, w, vec)
            m.h(h, 0.0, x, u, p, c, ci, w)
            res.append([fx, gx, gu, h[:ocp.n_active], w])
        for got, ref in zip(*res, strict=True):  # each output relative to its own scale
            worst = max(worst, float(np.max(np.abs(got - ref)) / max(np.max(np.abs(ref)), 1.0)))
    assert worst <= 1e-12


def _key(chain):
    return build_key(_ocp(chain).problem, Integrator.HEUN)


def test_one_module_and_solver_cache_key_per_arm_shared_by_its_tools():
    a, b = panda(Tool.chalk()), panda(Tool.pushing_tip())
    assert chain_model(a) is chain_model(b)  # the tool is a run-time value
    assert _key(a) == _key(b)
    moved = replace(a, base_transform=homogeneous(rot_z(0.3), [0.1, 0.0, 0.0]))
    assert chain_model(moved) is not chain_model(a)
    assert _key(moved) != _key(a)


def test_the_copy_has_the_joint_count_compiled_in():
    src = chain_model_source(panda())
    generic_src = Path(generic.__file__).read_text()
    assert N_STATEMENT in generic_src and N_STATEMENT not in src
    assert src.count("n = 7  #") == generic_src.count(N_STATEMENT)


def test_rejects_a_non_chain():
    with pytest.raises(ValueError, match="chain: expected a SerialChain"):
        chain_model(None)
