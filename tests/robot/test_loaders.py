"""Chains from URDF and MJCF files: the in-tree arms against MuJoCo's own reading of the same
file, the Panda round trip, and every refused file with the element it names."""

import subprocess
import sys
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from mpic.robot import chain as C
from mpic.robot.chain import DATA_DIR, SerialChain, Tool, fr3, iiwa14, panda, ur5e
from mpic.robot.kinematics import forward_kinematics, jacobian
from mpic.robot.loaders import RobotFileError, chain_from_mjcf, chain_from_urdf
from mpic.robot.panda import Q_READY
from mpic.sim import Plant, PlantConfig

#: in-tree arms: (factory, URDF file, base link, tip link)
ARMS = {
    "panda": (lambda: chain_from_urdf(DATA_DIR / "panda.urdf", "panda_link0", "panda_link8"),
              "panda.urdf", "panda_link0", "panda_link8"),
    "iiwa14": (iiwa14, "iiwa14.urdf", "iiwa_link_0", "iiwa_link_ee"),
    "ur5e": (ur5e, "ur5e.urdf", "base_link", "tool0"),
}
N_CONFIGS = 200


def _random_q(chain, rng, k):
    lo = np.maximum(chain.q_min, -np.pi)
    hi = np.minimum(chain.q_max, np.pi)
    return rng.uniform(lo, hi, size=(k, chain.n))


def _mujoco_fk_jac(m, d, body, q):
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, jp, jr, body)
    return d.xpos[body].copy(), d.xmat[body].reshape(3, 3).copy(), np.vstack([jp, jr])


def _agreement(chain, path, tip):
    """Largest |FK| and |J| differences between the chain and MuJoCo's model of ``path``."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    assert m.nq == chain.n
    body = m.body(tip).id
    err_p = err_R = err_J = 0.0
    for q in _random_q(chain, np.random.default_rng(7), N_CONFIGS):
        p, R, J = _mujoco_fk_jac(m, d, body, q)
        pose = forward_kinematics(chain, q)
        err_p = max(err_p, np.abs(pose.position - p).max())
        err_R = max(err_R, np.abs(pose.rotation - R).max())
        err_J = max(err_J, np.abs(jacobian(chain, q) - J).max())
    return err_p, err_R, err_J


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_urdf_chain_matches_mujoco(arm, record_property):
    factory, fname, _base, tip = ARMS[arm]
    chain = factory()
    err = _agreement(chain, DATA_DIR / fname, tip)
    record_property("fk_jac_max_err", err)
    print(f"{arm} URDF: |dp| {err[0]:.1e} m, |dR| {err[1]:.1e}, |dJ| {err[2]:.1e}")
    assert max(err) < 1e-9, err


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_mjcf_chain_matches_mujoco(arm, tmp_path, record_property):
    """MuJoCo's own MJCF of the arm (saved from its URDF import), read by ``from_mjcf``."""
    factory, fname, base, tip = ARMS[arm]
    ref = factory()
    m = mujoco.MjModel.from_xml_path(str(DATA_DIR / fname))
    xml = tmp_path / f"{arm}.xml"
    mujoco.mj_saveLastXML(str(xml), m)
    chain = SerialChain.from_mjcf(xml, base, tip, dq_max=ref.dq_max, tau_max=ref.tau_max)
    err = _agreement(chain, xml, tip)
    record_property("fk_jac_max_err", err)
    print(f"{arm} MJCF: |dp| {err[0]:.1e} m, |dR| {err[1]:.1e}, |dJ| {err[2]:.1e}")
    assert max(err) < 1e-9, err
    # mj_saveLastXML writes 6 significant digits
    np.testing.assert_allclose(chain.q_min, ref.q_min, rtol=1e-5)
    np.testing.assert_allclose(chain.inertia.mass, ref.inertia.mass, rtol=1e-5)


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_inertia_gives_mujocos_mass_matrix(arm):
    """The plant built from the chain (its LinkInertia in the chain's frames) has the mass
    matrix MuJoCo computes from the URDF itself: the inertia frame conversion is right."""
    factory, fname, _base, _tip = ARMS[arm]
    chain = factory()
    m = mujoco.MjModel.from_xml_path(str(DATA_DIR / fname))
    d = mujoco.MjData(m)
    plant = Plant(PlantConfig(chain=chain, kp=np.ones(chain.n), kd=np.ones(chain.n),
                              armature=np.zeros(chain.n)))
    M = np.zeros((m.nv, m.nv))
    worst = 0.0
    for q in _random_q(chain, np.random.default_rng(3), 20):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        worst = max(worst, np.abs(plant.mass_matrix(q) - M).max())
        g_ref = d.qfrc_bias.copy()  # qvel = 0: gravity only
        np.testing.assert_allclose(plant.gravity_torque(q), g_ref, atol=1e-9)
    assert worst < 1e-9


def test_panda_urdf_round_trip():
    """A Panda URDF written from the DH table loads to the chain panda() builds from it."""
    tool = Tool.pushing_tip()
    a = panda(tool)
    b = SerialChain.from_urdf(DATA_DIR / "panda.urdf", "panda_link0", "panda_link8", tool=tool)
    for q in _random_q(a, np.random.default_rng(1), N_CONFIGS):
        pa, pb = forward_kinematics(a, q), forward_kinematics(b, q)
        np.testing.assert_allclose(pb.position, pa.position, atol=1e-12)
        np.testing.assert_allclose(pb.rotation, pa.rotation, atol=1e-12)
        np.testing.assert_allclose(jacobian(b, q), jacobian(a, q), atol=1e-12)
    for name in ("q_min", "q_max", "dq_max", "tau_max"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name))
    for name in ("mass", "com", "inertia"):
        np.testing.assert_allclose(getattr(b.inertia, name), getattr(a.inertia, name),
                                   atol=1e-15)
    assert b.name == "panda" and b.ddq_max is None and b.default_kp is None


@pytest.mark.parametrize("factory, q_ref", [(panda, Q_READY), (iiwa14, C.IIWA14_Q_REF),
                                             (ur5e, C.UR5E_Q_REF)])
def test_default_gains_follow_the_panda_rule(factory, q_ref):
    """Well damped for model (7): D^2 / (4 K_P M_ii) >= 3.3 and 0.15 s <= D / K_P <= 0.3 s at
    the reference pose, with the simulator's default armature (0.1 kg*m^2)."""
    chain = factory()
    kp, kd = chain.default_gains()
    plant = Plant(PlantConfig(chain=chain, kp=kp, kd=kd, q0=q_ref))
    M = np.diag(plant.mass_matrix(q_ref))
    assert np.all(kd**2 / (4 * kp * M) >= 3.3), kd**2 / (4 * kp * M)
    assert np.all((kd / kp >= 0.15) & (kd / kp <= 0.3))
    assert np.all(kd * 0.5 < 0.6 * chain.tau_max)


def test_factories_carry_limits_inertia_and_gains():
    for chain, n in ((panda(), 7), (fr3(), 7), (iiwa14(), 7), (ur5e(), 6)):
        assert chain.n == n and chain.inertia.n == n
        kp, kd = chain.default_gains()
        assert kp.shape == kd.shape == (n,)
    for chain in (panda(), fr3()):  # Franka publishes acceleration and jerk limits
        _dq, ddq, dddq = chain.rate_limits()
        assert np.all(ddq > 0) and np.all(dddq > 0)
    for chain in (iiwa14(), ur5e()):  # published (iiwa) or assumed, documented in the module
        _dq, ddq, dddq = chain.rate_limits()
        assert np.all(ddq > 0) and np.all(dddq > 0)
    with pytest.raises(ValueError, match="ddq_max: chain 'bare' has no joint acceleration"):
        replace(ur5e(), name="bare", ddq_max=None).rate_limits()
    assert fr3().q_min[5] == pytest.approx(0.5445)  # FR3 limits, not the Panda's
    c = panda().with_tool(Tool.flange())
    np.testing.assert_array_equal(c.inertia.mass, panda().inertia.mass)
    assert c.default_kp is not None and c.ddq_max is not None


def test_robot_layer_does_not_import_mujoco():
    code = ("import sys, mpic.robot, mpic.robot.loaders; from mpic.robot.chain import iiwa14, "
            "ur5e; iiwa14(); ur5e(); print('mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ---------------------------------------------------------------------------- bad files
def _urdf(tmp_path, body: str, name="bad.urdf"):
    p = tmp_path / name
    p.write_text(f'<?xml version="1.0"?>\n<robot name="bad">\n{body}\n</robot>\n')
    return p


_INERTIAL = ('<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"/>'
             '</inertial>')


def _link(name, inertial=True):
    return f'<link name="{name}">{_INERTIAL if inertial else ""}</link>'


def _joint(name, parent, child, kind="revolute", xyz="0 0 0.1", limit=True):
    lim = '<limit lower="-1" upper="1" effort="10" velocity="1"/>' if limit else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="0 1 0"/>{lim}</joint>')


def _two_link(j2="revolute", l2_inertial=True, extra=""):
    return "\n".join([_link("base"), _link("l1"), _link("l2", l2_inertial),
                      _joint("j1", "base", "l1"), _joint("j2", "l1", "l2", kind=j2), extra])


def test_good_two_link_file_with_fixed_joints(tmp_path):
    """Fixed joints fold into the transforms; a welded link's mass joins its moving link."""
    body = _two_link() + "\n" + _link("flange") + "\n" + _joint("jf", "l2", "flange", "fixed")
    chain = chain_from_urdf(_urdf(tmp_path, body), "base", "flange")
    assert chain.n == 2
    np.testing.assert_allclose(chain.inertia.mass, [1.0, 2.0])  # l2 + the welded flange
    pose = forward_kinematics(chain, np.zeros(2))
    np.testing.assert_allclose(pose.position, [0, 0, 0.3], atol=1e-15)


@pytest.mark.parametrize(
    "body, base, tip, message",
    [
        (_two_link(extra=_joint("j3", "l2", "ghost")), "base", "l2",
         'joint "j3": child link "ghost" is not defined'),
        (_two_link(), "base", "tip", 'tip_link "tip": no such link'),
        (_two_link(), "bas", "l2", "base_link \"bas\": no such link; did you mean 'base'?"),
        (_two_link(extra=_joint("j3", "base", "l2")), "base", "l2",
         'link "l2" is the child of joints "j2" and "j3": a kinematic loop'),
        (_two_link(j2="prismatic"), "base", "l2", 'joint "j2" is prismatic: not supported'),
        (_two_link(j2="continuous"), "base", "l2",
         'joint "j2" is continuous: not supported in a serial chain (it has no position limits)'),
        (_two_link(j2="floating"), "base", "l2", 'joint "j2" is floating: not supported'),
        (_two_link(l2_inertial=False), "base", "l2",
         'link "l2" (moved by joint "j2") has no inertia'),
        (_two_link(), "l2", "base", 'tip_link "base" is not below base_link "l2"'),
        (_two_link(j2="fixed"), "l1", "l2", 'no revolute joint between "l1" and "l2"'),
        ("\n".join([_link("base"), _link("l1"), _joint("j1", "base", "l1", limit=False)]),
         "base", "l1", 'joint "j1": a revolute joint needs <limit'),
        ("\n".join([_link("base"), _link("l1"), _joint("j1", "base", "l1", xyz="0 0")]),
         "base", "l1", 'joint "j1" <origin xyz>: expected shape (3,) (3 numbers in \'0 0\'), '
                       'got (2,)'),
        ("\n".join([_link("base"), _link("l1"), _joint("j1", "base", "l1", xyz="0 a 0")]),
         "base", "l1", 'joint "j1" <origin xyz>: expected an array of numbers (3 numbers in '
                       '\'0 a 0\'), got [\'0\', \'a\', \'0\']'),
        ("\n".join([_link("base"), _link("l1"), _joint("j1", "base", "l1", xyz="0 nan 0")]),
         "base", "l1", 'joint "j1" <origin xyz>: expected finite values (3 numbers in '
                       '\'0 nan 0\'), got array([ 0., nan,  0.])'),
        ("\n".join([_link("base"), _link("l1"), _joint("j1", "base", "l1").replace(
            'velocity="1"', 'velocity="fast"')]),
         "base", "l1", 'joint "j1" <limit velocity>: expected a number, got \'fast\''),
        ("\n".join([_link("base"), _link("l1"), _joint("j1", "base", "l1").replace(
            'upper="1"', 'upper="inf"')]),
         "base", "l1", 'joint "j1" <limit upper>: expected a finite value, got \'inf\''),
    ],
    ids=["missing-link", "missing-tip", "typo-base", "loop", "prismatic", "continuous",
         "floating", "no-inertia", "tip-above-base", "only-fixed", "no-limit", "bad-origin",
         "origin-not-numbers", "origin-nan", "velocity-not-a-number", "upper-inf"],
)
def test_bad_urdf_names_the_element(tmp_path, body, base, tip, message):
    path = _urdf(tmp_path, body)
    with pytest.raises(RobotFileError) as e:
        chain_from_urdf(path, base, tip)
    assert message in str(e.value)
    assert str(path) in str(e.value)


def test_bad_urdf_files(tmp_path):
    with pytest.raises(RobotFileError, match="no such file"):
        chain_from_urdf(tmp_path / "none.urdf", "a", "b")
    p = tmp_path / "x.urdf"
    p.write_text("<robot><link name='a'></robot>")
    with pytest.raises(RobotFileError, match="not well-formed XML"):
        chain_from_urdf(p, "a", "b")
    p.write_text("<mujoco/>")
    with pytest.raises(RobotFileError, match="expected a URDF <robot> root element, got <mujoco>"):
        chain_from_urdf(p, "a", "b")
    with pytest.raises(TypeError, match="unknown keyword"):
        chain_from_urdf(p, "a", "b", velocity=1.0)


def test_require_inertia_false_loads_kinematics_only(tmp_path):
    chain = chain_from_urdf(_urdf(tmp_path, _two_link(l2_inertial=False)), "base", "l2",
                            require_inertia=False, ddq_max=[5, 5], dddq_max=[100, 100])
    assert chain.inertia is None and chain.n == 2
    np.testing.assert_array_equal(chain.ddq_max, [5, 5])


def _mjcf(tmp_path, bodies: str):
    p = tmp_path / "bad.xml"
    p.write_text(f'<mujoco><worldbody><body name="base">{bodies}</body></worldbody></mujoco>')
    return p


_MJ_INERTIAL = '<inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'


@pytest.mark.parametrize(
    "bodies, tip, kw, message",
    [
        (f'<body name="b1"><joint name="s1" type="slide" range="-1 1"/>{_MJ_INERTIAL}</body>',
         "b1", {"dq_max": [1.0], "tau_max": [1.0]}, 'joint "s1" (body "b1") is slide'),
        (f'<body name="b1"><joint name="h1" range="-1 1"/>{_MJ_INERTIAL}</body>', "b2",
         {"dq_max": [1.0], "tau_max": [1.0]}, 'tip_body "b2": no such body'),
        (f'<body name="b1"><joint name="h1" range="-1 1"/>{_MJ_INERTIAL}</body>', "b1",
         {"tau_max": [1.0]}, "MJCF has no joint velocity limits: give dq_max="),
        (f'<body name="b1"><joint name="h1" range="-1 1"/>{_MJ_INERTIAL}</body>', "b1",
         {"dq_max": [1.0]}, 'joint "h1" has no torque limit'),
        (f'<body name="b1"><joint name="h1"/>{_MJ_INERTIAL}</body>', "b1",
         {"dq_max": [1.0], "tau_max": [1.0]}, 'joint "h1" has no range'),
        (f'<body name="b1"><joint name="h1" range="-1 1"/><joint name="h2" range="-1 1"/>'
         f'{_MJ_INERTIAL}</body>', "b1", {"dq_max": [1.0], "tau_max": [1.0]},
         'body "b1" has 2 joints'),
        ('<body name="b1"><joint name="h1" range="-1 1"/></body>', "b1",
         {"dq_max": [1.0], "tau_max": [1.0]}, "MuJoCo could not compile it"),
    ],
    ids=["slide", "missing-body", "no-velocity", "no-torque", "no-range", "two-joints",
         "no-inertia"],
)
def test_bad_mjcf_names_the_element(tmp_path, bodies, tip, kw, message):
    with pytest.raises(RobotFileError) as e:
        chain_from_mjcf(_mjcf(tmp_path, bodies), "base", tip, **kw)
    assert message in str(e.value)


def test_mjcf_torque_limit_from_motor_and_welded_inertia(tmp_path):
    p = tmp_path / "arm.xml"
    p.write_text(
        '<mujoco><worldbody><body name="base"><body name="b1" pos="0 0 0.1">'
        f'<joint name="h1" axis="0 1 0" range="-1 1"/>{_MJ_INERTIAL}'
        f'<body name="f" pos="0 0 0.2">{_MJ_INERTIAL}</body></body></body></worldbody>'
        '<actuator><motor joint="h1" gear="2" ctrlrange="-5 5"/></actuator></mujoco>')
    chain = chain_from_mjcf(p, "base", "f", dq_max=[1.0])
    assert chain.tau_max[0] == 10.0
    assert chain.inertia.mass[0] == 2.0
    np.testing.assert_allclose(forward_kinematics(chain, [0.0]).position, [0, 0, 0.3],
                               atol=1e-15)


def test_readme_your_robot_example_runs():
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = text[text.index("## Your robot"):text.index("## Running on a Franka")]
    block = re.findall(r"```python\n(.*?)```", section, flags=re.S)[0]
    ns: dict = {}
    exec(compile(block, "README.md", "exec"), ns)  # noqa: S102 - our own README
    assert ns["arm"].n == 6 and ns["arm"].inertia is not None
