"""The flat-buffer kernels (the one kernel set): :class:`KinematicsData`'s results at any
offsets, only their own slots written, the fused double gradient equal to two single ones, and
the gradient against central differences of the Jacobian."""

import numpy as np
import pytest
from robot_models import random_q, urdf_chain

from mpic.robot import kinematics as kin
from mpic.robot.chain import Tool, panda

O_T, O_J = 5, 29  # deliberately unaligned offsets into a larger buffer


def _chain_row(chain, lead=3):
    """The chain's transforms packed into one row after ``lead`` other entries."""
    row = np.concatenate([np.full(lead, np.nan), chain.joint_transforms.ravel(),
                          chain.tool_transform.ravel(), chain.base_transform.ravel()])
    n = chain.n
    return row, lead, lead + 16 * n, lead + 16 * n + 16


def _flat_fk(chain, q, fill=-7.0):
    row, oj, ot, ob = _chain_row(chain)
    n = chain.n
    buf = np.full(O_J + 6 * n + 4, fill)
    kin.fk_jacobian_flat_kernel(buf, O_T, O_J, row, oj, ot, ob, q, n)
    return buf


@pytest.mark.parametrize("chain", [panda(), panda(Tool.chalk(length=0.12)), urdf_chain()],
                         ids=["panda", "panda-chalk", "urdf"])
def test_flat_fk_at_any_offsets_writes_only_its_slots(chain):
    rng = np.random.default_rng(11)
    n = chain.n
    kd = kin.KinematicsData(chain)
    for q in random_q(chain, rng, 25):
        buf = _flat_fk(chain, q)
        kd.update(q)
        assert np.array_equal(buf[O_T:O_T + 16].reshape(4, 4), kd.T)
        assert np.array_equal(buf[O_J:O_J + 6 * n].reshape(6, n), kd.J)
        untouched = np.r_[0:O_T, O_T + 16:O_J, O_J + 6 * n:buf.size]
        assert np.all(buf[untouched] == -7.0)


def test_flat_fk_reads_only_the_first_n_entries_of_q():
    chain = panda()
    q = random_q(chain, np.random.default_rng(2), 1)[0]
    x = np.concatenate([q, np.full(5, np.nan)])  # q is the first block of a longer state
    assert np.array_equal(_flat_fk(chain, x), _flat_fk(chain, q))


def test_flat_gradients_equal_the_array_kernel_and_central_differences():
    chain = panda(Tool.chalk(length=0.12))
    n = chain.n
    rng = np.random.default_rng(5)
    kd = kin.KinematicsData(chain)
    ga, gb, g1 = np.empty(n), np.empty(n), np.empty(n)
    for q in random_q(chain, rng, 10):
        va, vb = rng.standard_normal(n), rng.standard_normal(n)
        wa, wb = rng.standard_normal(6), rng.standard_normal(6)
        buf = _flat_fk(chain, q)
        kin.grad_wjv_flat_kernel(g1, buf, O_J, n, va, wa)
        kin.grad_wjv2_flat_kernel(ga, gb, buf, O_J, n, va, wa, vb, wb)
        kd.update(q)
        assert np.array_equal(g1, kd.grad_wjv(va, wa))
        assert np.array_equal(ga, g1)
        assert np.array_equal(gb, kd.grad_wjv(vb, wb))

        def wjv(qq, v=vb, w=wb):
            b = _flat_fk(chain, qq)
            return w @ b[O_J:O_J + 6 * n].reshape(6, n) @ v

        h = 1e-6
        fd = np.array([(wjv(q + h * e) - wjv(q - h * e)) / (2 * h) for e in np.eye(n)])
        assert np.max(np.abs(fd - gb)) < 1e-7 * max(1.0, np.max(np.abs(gb)))


def test_flat_kernels_pure_python_path_equals_compiled():
    chain = panda()
    n = chain.n
    q = random_q(chain, np.random.default_rng(8), 1)[0]
    row, oj, ot, ob = _chain_row(chain)
    buf = np.zeros(O_J + 6 * n)
    kin.fk_jacobian_flat_kernel.py_func(buf, O_T, O_J, row, oj, ot, ob, q, n)
    assert np.array_equal(buf[O_J:], _flat_fk(chain, q)[O_J:O_J + 6 * n])
    v, w = np.linspace(-1, 1, n), np.array([0.3, -0.1, 0.7, 0.2, 0.0, -0.5])
    g, ga, gb = np.empty(n), np.empty(n), np.empty(n)
    kin.grad_wjv_flat_kernel.py_func(g, buf, O_J, n, v, w)
    kin.grad_wjv2_flat_kernel.py_func(ga, gb, buf, O_J, n, v, w, v[::-1].copy(), -w)
    kd = kin.KinematicsData(chain)
    kd.update(q)
    assert np.allclose(g, kd.grad_wjv(v, w), atol=1e-14)
    assert np.allclose(ga, g, atol=1e-14)
    assert np.allclose(gb, kd.grad_wjv(v[::-1], -w), atol=1e-14)


def test_flat_kernel_signatures_are_pinned():
    import inspect

    expected = {
        "fk_jacobian_flat_kernel": ["out", "o_T", "o_J", "chain", "o_joint", "o_tool", "o_base",
                                    "q", "n"],
        "grad_wjv_flat_kernel": ["out", "buf", "o_J", "n", "v", "w"],
        "grad_wjv2_flat_kernel": ["out_a", "out_b", "buf", "o_J", "n", "va", "wa", "vb", "wb"],
    }
    for name, params in expected.items():
        assert list(inspect.signature(getattr(kin, name).py_func).parameters) == params, name
