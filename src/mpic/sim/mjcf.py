"""MJCF generation: a MuJoCo model of any :class:`~mpic.robot.chain.SerialChain`.

The body tree follows the chain exactly: body ``link{i+1}`` sits at ``joint_transforms[i]``
relative to its parent, with a hinge about its local z axis, so the MJCF's kinematics equal the
robot layer's (tested to 1e-9). The flange/tool body ``tool`` sits at ``flange_transform`` in the
last link and carries the tool's inertia, a visual rod, a spherical collision tip and two sites:
``tool`` (the tool frame, ``chain.tool_transform`` from the last joint) and ``ft`` (the wrist,
where the optional F/T sensor measures). Link geometry is simple capsules between joint origins,
visual only: the only contacts are explicit pairs of the tool tip with the environments' geoms
(:mod:`mpic.sim.environments`).

Inertias come from a :class:`~mpic.robot.inertia.LinkInertia` table in the link (= joint-after-
rotation) frames -- the robot layer's, re-exported here -- usually ``chain.inertia`` (for the
Panda, Gaz et al. 2019 in the modified-DH frames: ``panda().inertia``).
Torques are applied by one motor actuator per joint with ``ctrlrange = +-tau_max``.
"""

from __future__ import annotations

import numpy as np

from mpic._checks import finite_array
from mpic.robot.chain import SerialChain
from mpic.robot.inertia import LinkInertia
from mpic.sim.environments import _fmt
from mpic.so3 import matrix_to_quat as _quat


def _link_geom(name: str, p_end: np.ndarray, radius: float) -> str:
    vis = 'contype="0" conaffinity="0" group="1" rgba="0.92 0.92 0.95 1"'
    if np.linalg.norm(p_end) < 1e-6:
        return f'<geom name="{name}" type="sphere" size="{radius:.17g}" {vis}/>'
    return (
        f'<geom name="{name}" type="capsule" fromto="0 0 0 {_fmt(p_end)}" '
        f'size="{radius:.17g}" {vis}/>'
    )


def build_mjcf(
    chain: SerialChain,
    inertia: LinkInertia,
    *,
    environments=(),
    armature=None,
    joint_damping=None,
    physics_dt: float = 1e-3,
    link_radius: float = 0.045,
    ft_sensor: bool = False,
) -> str:
    """MJCF text of the robot ``chain`` with ``inertia`` in a world with ``environments``.

    Parameters
    ----------
    chain : SerialChain
        Kinematics, limits and tool.
    inertia : LinkInertia
        Inertia of the chain's n links.
    environments : sequence of FoamBlock | RigidSurface
        Objects placed in the world.
    armature : (n,) array or None
        Reflected rotor inertia per joint [kg*m^2] (default 0).
    joint_damping : (n,) array or None
        Viscous joint damping [N*m*s/rad] (default 0).
    physics_dt : float
        MuJoCo time step [s].
    link_radius : float
        Radius of the visual capsules [m].
    ft_sensor : bool
        Add MuJoCo force and torque sensors ``ft_force``, ``ft_torque`` at the ``ft`` site.

    Returns
    -------
    str
        The MJCF document.
    """
    n = chain.n
    if inertia.n != n:
        raise ValueError(f"inertia: expected {n} links to match the chain, got {inertia.n}")
    arm = (np.zeros(n) if armature is None
           else finite_array("armature", armature, (n,), nonnegative=True))
    damp = (np.zeros(n) if joint_damping is None
            else finite_array("joint_damping", joint_damping, (n,), nonnegative=True))
    Tj = chain.joint_transforms
    Tb = chain.base_transform
    tool = chain.tool

    # Robot tree.
    lines = [
        f'    <body name="link0" pos="{_fmt(Tb[:3, 3])}" quat="{_fmt(_quat(Tb[:3, :3]))}">',
        "      " + _link_geom("link0_geom", Tj[0, :3, 3], link_radius),
    ]
    indent = "      "
    for i in range(n):
        T = Tj[i]
        p_next = Tj[i + 1, :3, 3] if i + 1 < n else chain.flange_transform[:3, 3]
        I = inertia.inertia[i]
        full = (I[0], I[1], I[2], I[3], I[4], I[5])
        lines += [
            f'{indent}<body name="link{i + 1}" pos="{_fmt(T[:3, 3])}" '
            f'quat="{_fmt(_quat(T[:3, :3]))}">',
            f'{indent}  <joint name="joint{i + 1}" type="hinge" axis="0 0 1" '
            f'range="{chain.q_min[i]:.17g} {chain.q_max[i]:.17g}" limited="true" '
            f'armature="{arm[i]:.17g}" damping="{damp[i]:.17g}"/>',
            f'{indent}  <inertial pos="{_fmt(inertia.com[i])}" mass="{inertia.mass[i]:.17g}" '
            f'fullinertia="{_fmt(full)}"/>',
            f"{indent}  " + _link_geom(f"link{i + 1}_geom", p_next, link_radius * (0.9**i)),
        ]
        indent += "  "
    # Tool body at the flange.
    F = chain.flange_transform
    Tt = tool.transform
    tip_r = tool.tip_radius
    z_tool = Tt[:3, 2]
    tip_center = Tt[:3, 3] - tip_r * z_tool
    tool_lines = [
        f'{indent}<body name="tool" pos="{_fmt(F[:3, 3])}" quat="{_fmt(_quat(F[:3, :3]))}">',
    ]
    if tool.mass > 0:
        r_g = max(np.linalg.norm(Tt[:3, 3]), 0.01) / 2
        i_g = tool.mass * r_g**2 / 3
        tool_lines.append(
            f'{indent}  <inertial pos="{_fmt(tool.com)}" mass="{tool.mass:.17g}" '
            f'diaginertia="{i_g:.17g} {i_g:.17g} {tool.mass * 1e-4:.17g}"/>'
        )
    if np.linalg.norm(tip_center) > 1e-6:
        tool_lines.append(
            f'{indent}  <geom name="tool_rod" type="capsule" fromto="0 0 0 {_fmt(tip_center)}" '
            f'size="{max(tip_r * 0.8, 0.004):.17g}" contype="0" conaffinity="0" group="1" '
            'rgba="0.2 0.2 0.2 1"/>'
        )
    if tip_r > 0:
        tool_lines.append(
            f'{indent}  <geom name="tool_tip" type="sphere" pos="{_fmt(tip_center)}" '
            f'size="{tip_r:.17g}" contype="0" conaffinity="0" rgba="0.95 0.95 0.95 1"/>'
        )
    tool_lines += [
        f'{indent}  <site name="tool" pos="{_fmt(Tt[:3, 3])}" quat="{_fmt(_quat(Tt[:3, :3]))}" '
        'size="0.004" rgba="1 0 0 1"/>',
        f'{indent}  <site name="ft" pos="0 0 0" size="0.004" rgba="0 1 0 1"/>',
        f"{indent}</body>",
    ]
    lines += tool_lines
    for i in range(n, -1, -1):
        lines.append("    " + "  " * i + "</body>")

    env_xml = "".join(e.mjcf() for e in environments)
    pairs = "".join(e.contact_pairs() for e in environments) if tip_r > 0 else ""
    contact = f"  <contact>\n{pairs}  </contact>\n" if pairs else ""
    actuators = "\n".join(
        f'    <motor name="motor{i + 1}" joint="joint{i + 1}" gear="1" ctrllimited="true" '
        f'ctrlrange="{-chain.tau_max[i]:.17g} {chain.tau_max[i]:.17g}"/>'
        for i in range(n)
    )
    sensors = ""
    if ft_sensor:
        sensors = (
            '  <sensor>\n    <force name="ft_force" site="ft"/>\n'
            '    <torque name="ft_torque" site="ft"/>\n  </sensor>\n'
        )
    return f"""<mujoco model="{chain.name}">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{physics_dt:.17g}" integrator="Euler" cone="elliptic" gravity="0 0 -9.81"/>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="2 2 0.01" pos="0 0 -0.2" contype="0" conaffinity="0"
          rgba="0.3 0.35 0.4 1"/>
{chr(10).join(lines)}
{env_xml}
  </worldbody>
  <actuator>
{actuators}
  </actuator>
{contact}{sensors}</mujoco>
"""
