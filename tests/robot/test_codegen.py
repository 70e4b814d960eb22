"""The per-chain generated kernels: FK/Jacobian equal to the generic flat kernel's outputs to
1e-12 (and MuJoCo's), only its own slots written, structural zeros exact, one module per chain;
the gradient products equal to the generic ones bit for bit on that Jacobian and to central
differences of it."""

import re
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from robot_models import mujoco_fk_jac, mujoco_model_of_chain, random_q, urdf_chain

from mpic.robot import codegen
from mpic.robot import kinematics as kin
from mpic.robot.chain import Tool, homogeneous, iiwa14, panda, rot_z, ur5e

O_T, O_J = 5, 29  # deliberately unaligned offsets into a larger buffer

CHAINS = {
    "panda": panda(),
    "panda-chalk": panda(Tool.chalk(length=0.12)),
    "iiwa14": iiwa14(),
    "ur5e": ur5e(),
    "urdf": urdf_chain(),
}


def _row(chain):
    return np.concatenate([chain.joint_transforms.ravel(), chain.tool_transform.ravel(),
                           chain.base_transform.ravel()])


def _generic(chain, q):
    n = chain.n
    buf = np.full(O_J + 6 * n + 4, -7.0)
    kin.fk_jacobian_flat_kernel(buf, O_T, O_J, _row(chain), 0, 16 * n, 16 * n + 16, q, n)
    return buf


def _generated(chain, q):
    """The generated kernel, given only the tool (the joints and the base are compiled in)."""
    n = chain.n
    buf = np.full(O_J + 6 * n + 4, -7.0)
    row = np.concatenate([np.full(3, np.nan), chain.tool_transform.ravel()])
    codegen.chain_kernels(chain).fk_jacobian(buf, O_T, O_J, row, -1, 3, -1, q, n)
    return buf


@pytest.mark.parametrize("name", list(CHAINS))
def test_generated_fk_equals_the_generic_kernel_and_mujoco(name):
    chain = CHAINS[name]
    n = chain.n
    model = mujoco_model_of_chain(chain)
    data = mujoco.MjData(model)
    worst = 0.0
    for q in random_q(chain, np.random.default_rng(3), 40):
        gen, ref = _generated(chain, q), _generic(chain, q)
        worst = max(worst, float(np.max(np.abs(gen - ref))))
        untouched = np.r_[0:O_T, O_T + 16:O_J, O_J + 6 * n:gen.size]
        assert np.all(gen[untouched] == -7.0)
        T = gen[O_T:O_T + 16].reshape(4, 4)
        J = gen[O_J:O_J + 6 * n].reshape(6, n)
        p_mj, R_mj, J_mj = mujoco_fk_jac(model, data, q)
        assert np.allclose(T[:3, 3], p_mj, rtol=0, atol=1e-12)
        assert np.allclose(T[:3, :3], R_mj, rtol=0, atol=1e-12)
        assert np.allclose(J, J_mj, rtol=0, atol=1e-12)
        assert np.array_equal(T[3], [0.0, 0.0, 0.0, 1.0])
    assert worst <= 1e-12


def test_structural_zeros_are_exact_in_the_generated_kernel():
    chain = panda()
    # the DH cos(+-pi/2) entries are 6e-17, not 0, in the chain's transforms ...
    assert 0 < abs(chain.joint_transforms[1][1, 1]) < 1e-15
    # ... and exactly 0 in the generated code: at q = 0 joint 1's axis is exactly +-y
    gen = _generated(chain, np.zeros(7))
    n = chain.n
    z1 = [abs(gen[O_J + (3 + k) * n + 1]) for k in range(3)]
    assert z1 == [0.0, 1.0, 0.0]
    ref = _generic(chain, np.zeros(7))
    assert ref[O_J + 3 * n + 1] != 0.0 or ref[O_J + 5 * n + 1] != 0.0
    src = codegen.chain_kernels_source(chain)
    assert "e-17" not in src and "e-16" not in src


def test_the_generated_kernel_is_cheaper_in_operations():
    """Under half the generic kernel's multiplications (n (36 + 12) + 36 + 6 n)."""
    chain = panda(Tool.chalk())
    src = codegen.chain_kernels_source(chain)
    body = src.split("def fk_jacobian", 1)[1].split("def grad_wjv", 1)[0]
    generic = chain.n * (36 + 12) + 36 + chain.n * 6
    assert body.count(" * ") < 0.5 * generic


def test_one_module_per_arm_and_base_shared_by_its_tools():
    a = codegen.chain_kernels(panda())
    assert codegen.chain_kernels(panda()) is a
    assert codegen.chain_kernels(panda(Tool.chalk())) is a  # the tool is a run-time value
    moved = replace(panda(), base_transform=homogeneous(rot_z(0.3), [0.1, 0.0, 0.0]))
    b = codegen.chain_kernels(moved)
    assert b is not a and b.__name__ != a.__name__
    assert codegen.chain_kernels(iiwa14()) is not a
    q = random_q(moved, np.random.default_rng(1), 1)[0]
    assert np.max(np.abs(_generated(moved, q) - _generic(moved, q))) <= 1e-12


@pytest.mark.parametrize("name", list(CHAINS))
def test_generated_gradients_equal_the_generic_kernels_and_central_differences(name):
    chain = CHAINS[name]
    n = chain.n
    gen = codegen.chain_kernels(chain)
    rng = np.random.default_rng(8)
    g = [np.full(n + 2, -7.0) for _ in range(6)]
    for q in random_q(chain, rng, 20):
        buf = _generated(chain, q)
        va, vb = rng.standard_normal(n), rng.standard_normal(n)
        wa, wb = rng.standard_normal(6), rng.standard_normal(6)
        kin.grad_wjv_flat_kernel(g[0], buf, O_J, n, va, wa)
        gen.grad_wjv(g[1], buf, O_J, n, va, wa)
        kin.grad_wjv2_flat_kernel(g[2], g[3], buf, O_J, n, va, wa, vb, wb)
        gen.grad_wjv2(g[4], g[5], buf, O_J, n, va, wa, vb, wb)
        # the generic kernels' sums with exactly-zero terms left out: equal (0.0 == -0.0)
        assert np.array_equal(g[1], g[0]) and np.array_equal(g[4], g[2])
        assert np.array_equal(g[5], g[3]) and np.array_equal(g[2], g[0])
        assert all(np.all(gi[n:] == -7.0) for gi in g)  # only the first n entries written

        def wjv(qq, v=vb, w=wb):
            return w @ _generated(chain, qq)[O_J:O_J + 6 * n].reshape(6, n) @ v

        h = 1e-6
        fd = np.array([(wjv(q + h * e) - wjv(q - h * e)) / (2 * h) for e in np.eye(n)])
        assert np.max(np.abs(fd - g[5][:n])) < 1e-7 * max(1.0, np.max(np.abs(g[5])))


def test_the_jacobians_constant_entries_are_folded_into_the_gradients():
    chain = panda(Tool.chalk())
    n = chain.n
    const = codegen.jacobian_constants(chain)
    # a vertical first axis: z_0 = (0, 0, 1) and no z-velocity about it; joint 1's axis is
    # horizontal at every q
    assert const == {3 * n: 0.0, 4 * n: 0.0, 5 * n: 1.0, 2 * n: 0.0, 5 * n + 1: 0.0}
    for q in random_q(chain, np.random.default_rng(2), 5):
        buf = _generated(chain, q)
        assert all(buf[O_J + slot] == v for slot, v in const.items())
    src = codegen.chain_kernels_source(chain)
    grad2 = src.split("def grad_wjv2", 1)[1]
    reads = {int(m) for m in re.findall(r"buf\[o_J \+ (\d+)\]", grad2)}
    assert reads == set(range(6 * n)) - set(const)  # each run-time entry read, once
    assert all(grad2.count(f"buf[o_J + {k}]") == 1 for k in reads)


def test_rejects_a_non_chain():
    with pytest.raises(ValueError, match="chain: expected a SerialChain"):
        codegen.chain_kernels_source("panda")
