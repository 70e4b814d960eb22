"""Serial chains from robot description files: URDF and MJCF.

Both loaders return a :class:`~mpic.robot.chain.SerialChain` from a named base to a named tip:
kinematics, joint limits and the links' inertia (:class:`~mpic.robot.inertia.LinkInertia`) in
the chain's link frames, so that the simulator can build the same robot from the chain.

* **URDF** is parsed here with the standard library's ``xml.etree`` (no MuJoCo): URDF is a small,
  fully specified format, and MuJoCo's URDF import would drop what the chain needs (joint
  velocity limits; it also fuses fixed links by default). This keeps the project rule that only
  ``mpic.sim`` imports MuJoCo.
* **MJCF** is compiled by MuJoCo itself, imported lazily inside :func:`chain_from_mjcf` only:
  MJCF's defaults classes, the five ways of writing an orientation, ``<compiler angle/eulerseq>``,
  includes and frames are MuJoCo's semantics, and re-implementing them would be a second,
  subtly different MJCF compiler. ``import mpic.robot`` never imports MuJoCo.

What a chain may contain (both formats): revolute joints (URDF ``revolute``, MJCF ``hinge``) with
finite position limits, and fixed connections (URDF ``fixed`` joints, MJCF bodies without
joints), which are folded into the neighbouring constant transforms; a fixed link's inertia is
added to the moving link it is welded to (as is every link welded to it off the path, e.g. a
sensor or the links beyond the tip). Refused with an error naming the element: a missing link or
body, a tip not below the base, a loop (a link with two parent joints, or a cycle), prismatic /
continuous / floating / planar (URDF) or slide / ball / free (MJCF) joints on the path, a body
with two joints, a revolute joint without position limits (or, URDF, without velocity / effort
limits), and a moving link with no inertia (``require_inertia=False`` loads the kinematics
only). Branches that hang off the path through a moving joint (gripper fingers) are ignored.

Keyword overrides (``q_min``, ``q_max``, ``dq_max``, ``tau_max``, ``ddq_max``, ``dddq_max``,
``default_kp``, ``default_kd``, ``base_transform``), each (n,) (or (4, 4)), replace or supply
what the file does not give: URDF has no acceleration or jerk limits and no gains; MJCF has no
velocity limits.
"""

from __future__ import annotations

import difflib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from mpic._checks import finite_array, number
from mpic.robot.chain import SerialChain, Tool, _align_z_to, homogeneous
from mpic.robot.inertia import LinkInertia, combine, inertia_six, inertia_tensor
from mpic.so3 import quat_to_matrix, rpy_to_matrix

__all__ = ["RobotFileError", "chain_from_mjcf", "chain_from_urdf"]

_OVERRIDES = ("q_min", "q_max", "dq_max", "tau_max", "ddq_max", "dddq_max", "default_kp",
              "default_kd", "base_transform")


class RobotFileError(ValueError):
    """A robot description file cannot be turned into a serial chain; the message names the
    file and the element."""


def _hint(name: str, known) -> str:
    close = difflib.get_close_matches(name, list(known), n=3, cutoff=0.5)
    return f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""


def _check_overrides(limits: dict) -> None:
    unknown = sorted(set(limits) - set(_OVERRIDES))
    if unknown:
        raise TypeError(f"unknown keyword(s) {unknown}; expected some of {list(_OVERRIDES)}")


# ---------------------------------------------------------------------------------------- URDF
def _floats(src: str, what: str, text: str | None, n: int, default) -> np.ndarray:
    if text is None:
        return np.asarray(default, dtype=float)
    return finite_array(f"{src}: {what}", text.split(), (n,), why=f"{n} numbers in {text!r}",
                        error=RobotFileError)


def _origin(src: str, what: str, el) -> np.ndarray:
    """The 4x4 transform of an ``<origin xyz rpy>`` child of ``el`` (identity if absent)."""
    o = el.find("origin")
    if o is None:
        return np.eye(4)
    xyz = _floats(src, f"{what} <origin xyz>", o.get("xyz"), 3, np.zeros(3))
    rpy = _floats(src, f"{what} <origin rpy>", o.get("rpy"), 3, np.zeros(3))
    return homogeneous(rpy_to_matrix(rpy), xyz)


def _attr_float(src: str, what: str, el, attr: str) -> float | None:
    text = el.get(attr) if el is not None else None
    if text is None:
        return None
    return number(f"{src}: {what}", text, error=RobotFileError)


def _urdf_inertial(src: str, link) -> tuple[float, np.ndarray, np.ndarray]:
    """``(mass, com, I_com)`` of a ``<link>`` in its own frame (mass 0 without ``<inertial>``)."""
    name = link.get("name")
    el = link.find("inertial")
    if el is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    what = f'link "{name}" <inertial>'
    T = _origin(src, what, el)
    m_el = el.find("mass")
    mass = _attr_float(src, f"{what} <mass value>", m_el, "value")
    if mass is None:
        raise RobotFileError(f"{src}: {what}: expected <mass value=...>")
    i_el = el.find("inertia")
    if i_el is None:
        raise RobotFileError(f"{src}: {what}: expected <inertia ixx=... iyy=... izz=...>")
    six = []
    for a in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
        v = _attr_float(src, f"{what} <inertia {a}>", i_el, a)
        six.append(0.0 if v is None else v)
    I = inertia_tensor(six)
    R = T[:3, :3]
    return mass, T[:3, 3].copy(), R @ I @ R.T


def chain_from_urdf(path, base_link: str, tip_link: str, *, tool: Tool | None = None,
                    name: str | None = None, require_inertia: bool = True,
                    **limits) -> SerialChain:
    """The serial chain from ``base_link`` to ``tip_link`` of the URDF file ``path``.

    Parameters
    ----------
    path : str or Path
        The URDF file.
    base_link, tip_link : str
        Link names: the chain's base frame and its flange (the frame the tool sits on).
    tool : Tool, optional
        The tool on the flange (default: none, :meth:`Tool.flange`).
    name : str, optional
        The chain's name (default: the ``<robot name>``).
    require_inertia : bool
        Refuse a moving link without inertia (default); False loads the kinematics only
        (``chain.inertia`` is then None).
    **limits
        Overrides, see the module docstring.

    Raises
    ------
    RobotFileError
        Naming the file and the offending element (module docstring).
    """
    _check_overrides(limits)
    src = str(path)
    try:
        root = ET.parse(src).getroot()
    except FileNotFoundError:
        raise RobotFileError(f"{src}: no such file") from None
    except ET.ParseError as e:
        raise RobotFileError(f"{src}: not well-formed XML ({e})") from None
    if root.tag != "robot":
        raise RobotFileError(f"{src}: expected a URDF <robot> root element, got <{root.tag}>")
    links = {}
    for el in root.findall("link"):
        ln = el.get("name")
        if ln is None:
            raise RobotFileError(f"{src}: a <link> without a name")
        if ln in links:
            raise RobotFileError(f'{src}: link "{ln}" is defined twice')
        links[ln] = el
    joints, parent_joint, children = {}, {}, {}
    for el in root.findall("joint"):
        jn = el.get("name")
        if jn is None:
            raise RobotFileError(f"{src}: a <joint> without a name")
        if jn in joints:
            raise RobotFileError(f'{src}: joint "{jn}" is defined twice')
        p_el, c_el = el.find("parent"), el.find("child")
        if p_el is None or c_el is None:
            raise RobotFileError(f'{src}: joint "{jn}": expected <parent link=...> and '
                                 "<child link=...>")
        parent, child = p_el.get("link"), c_el.get("link")
        for role, ln in (("parent", parent), ("child", child)):
            if ln not in links:
                raise RobotFileError(f'{src}: joint "{jn}": {role} link "{ln}" is not defined '
                                     f"(no <link name=\"{ln}\">){_hint(str(ln), links)}")
        if child in parent_joint:
            raise RobotFileError(
                f'{src}: link "{child}" is the child of joints "{parent_joint[child]}" and '
                f'"{jn}": a kinematic loop (URDF describes trees only)')
        joints[jn] = el
        parent_joint[child] = jn
        children.setdefault(parent, []).append(jn)
    for role, ln in (("base_link", base_link), ("tip_link", tip_link)):
        if ln not in links:
            raise RobotFileError(f'{src}: {role} "{ln}": no such link{_hint(ln, links)}')

    # the path, tip -> base
    path_joints, seen, link = [], {tip_link}, tip_link
    while link != base_link:
        jn = parent_joint.get(link)
        if jn is None:
            raise RobotFileError(f'{src}: tip_link "{tip_link}" is not below base_link '
                                 f'"{base_link}" (walking up from it ends at the root "{link}")')
        link = joints[jn].find("parent").get("link")
        if link in seen:
            raise RobotFileError(f'{src}: a kinematic loop through link "{link}" (joint "{jn}")')
        seen.add(link)
        path_joints.append(jn)
    path_joints.reverse()

    def fixed_subtree(link_name: str, T_link: np.ndarray, out: list) -> None:
        """Inertias of ``link_name`` and every link welded to it, in the frame of ``T_link``'s
        reference (T_link: reference <- link_name)."""
        m, c, I = _urdf_inertial(src, links[link_name])
        R = T_link[:3, :3]
        out.append((m, R @ c + T_link[:3, 3], R @ I @ R.T))
        for jn in children.get(link_name, []):
            el = joints[jn]
            if el.get("type") == "fixed":
                fixed_subtree(el.find("child").get("link"), T_link @ _origin(src, f'joint "{jn}"',
                                                                             el), out)

    transforms, q_lo, q_hi, vel, eff, masses, coms, tensors = [], [], [], [], [], [], [], []
    pending = np.eye(4)  # previous chain frame (or base) -> current link frame
    for jn in path_joints:
        el = joints[jn]
        kind = el.get("type")
        origin = _origin(src, f'joint "{jn}"', el)
        if kind == "fixed":
            pending = pending @ origin
            continue
        if kind in ("prismatic", "continuous", "floating", "planar"):
            why = {"continuous": "it has no position limits",
                   "prismatic": "only revolute joints are supported"}.get(
                       kind, "only revolute joints are supported")
            raise RobotFileError(f'{src}: joint "{jn}" is {kind}: not supported in a serial '
                                 f"chain ({why})")
        if kind != "revolute":
            raise RobotFileError(f'{src}: joint "{jn}": unknown type "{kind}"')
        axis = _floats(src, f'joint "{jn}" <axis xyz>',
                       el.find("axis").get("xyz") if el.find("axis") is not None else None,
                       3, [1.0, 0.0, 0.0])
        if not np.linalg.norm(axis) > 1e-12:
            raise RobotFileError(f'{src}: joint "{jn}" <axis xyz>: expected a non-zero axis')
        A = homogeneous(_align_z_to(axis / np.linalg.norm(axis)))
        transforms.append(pending @ origin @ A)
        lim = el.find("limit")
        if lim is None:
            raise RobotFileError(f'{src}: joint "{jn}": a revolute joint needs <limit lower= '
                                 "upper= effort= velocity=>")
        lo, hi = (_attr_float(src, f'joint "{jn}" <limit {a}>', lim, a)
                  for a in ("lower", "upper"))
        v, f = (_attr_float(src, f'joint "{jn}" <limit {a}>', lim, a)
                for a in ("velocity", "effort"))
        for a, val, key in (("lower", lo, "q_min"), ("upper", hi, "q_max"),
                            ("velocity", v, "dq_max"), ("effort", f, "tau_max")):
            if val is None and key not in limits:
                raise RobotFileError(f'{src}: joint "{jn}" <limit>: no {a}= (or give {key}=)')
        q_lo.append(lo)
        q_hi.append(hi)
        vel.append(v)
        eff.append(f)
        # this link and everything welded to it, in the chain's link frame (= link frame @ A)
        child = el.find("child").get("link")
        bodies: list = []
        fixed_subtree(child, A.T, bodies)
        m, c, I = combine(bodies)
        if m <= 0 and require_inertia:
            raise RobotFileError(
                f'{src}: link "{child}" (moved by joint "{jn}") has no inertia (no <inertial> '
                "with mass > 0 on it or on a link welded to it); the simulator needs every "
                "moving link's inertia (require_inertia=False loads the kinematics only)")
        if m > 0 and np.min(np.linalg.eigvalsh(I)) <= 0:
            raise RobotFileError(f'{src}: link "{child}": the inertia tensor (with the links '
                                 f"welded to it) is not positive definite: {inertia_six(I)}")
        masses.append(m)
        coms.append(c)
        tensors.append(inertia_six(I))
        pending = A.T  # undo the axis alignment in the next constant transform
    if not transforms:
        raise RobotFileError(f'{src}: no revolute joint between "{base_link}" and '
                             f'"{tip_link}"')
    inertia = None
    if all(m > 0 for m in masses):
        inertia = LinkInertia(np.array(masses), np.array(coms), np.array(tensors))
    n = len(transforms)
    kw = {k: limits.get(k) for k in ("ddq_max", "dddq_max", "default_kp", "default_kd")}

    def pick(key, from_file):
        if key in limits:
            return limits[key]
        return np.array(from_file, dtype=float)

    try:
        return SerialChain(
            name or root.get("name") or Path(src).stem,
            np.array(transforms),
            pending,
            Tool.flange() if tool is None else tool,
            pick("q_min", q_lo),
            pick("q_max", q_hi),
            pick("dq_max", vel),
            pick("tau_max", eff),
            np.eye(4) if limits.get("base_transform") is None else limits["base_transform"],
            inertia=inertia,
            **kw,
        )
    except ValueError as e:
        raise RobotFileError(f"{src} ({n} joints {', '.join(j for j in path_joints)}): "
                             f"{e}") from None


# ---------------------------------------------------------------------------------------- MJCF
def chain_from_mjcf(path, base_body: str, tip_body: str, *, tool: Tool | None = None,
                    name: str | None = None, require_inertia: bool = True,
                    **limits) -> SerialChain:
    """The serial chain from ``base_body`` to ``tip_body`` of the MJCF file ``path``, compiled
    by MuJoCo (imported here, lazily).

    Read from the compiled model: body frames (``body_pos``, ``body_quat``), hinge positions
    and axes (``jnt_pos``, ``jnt_axis``), position limits (``jnt_range``, required), torque
    limits (the joint's ``actuatorfrcrange``, else a motor on it with a ``ctrlrange`` times its
    gear; else give ``tau_max=``), and the bodies' inertia (``body_mass``, ``body_ipos``,
    ``body_iquat``, ``body_inertia``; a MuJoCo-inferred inertia from geoms counts as given).
    MJCF has no velocity limits: give ``dq_max=`` (n,) [rad/s]. Other parameters and errors as
    :func:`chain_from_urdf`.
    """
    _check_overrides(limits)
    src = str(path)
    if not Path(src).is_file():
        raise RobotFileError(f"{src}: no such file")
    import mujoco  # lazily: only this loader needs MuJoCo's compiler

    try:
        m = mujoco.MjModel.from_xml_path(src)
    except ValueError as e:
        raise RobotFileError(f"{src}: MuJoCo could not compile it: {e}") from None
    body_names = [m.body(i).name for i in range(m.nbody)]
    for role, bn in (("base_body", base_body), ("tip_body", tip_body)):
        if bn not in body_names:
            raise RobotFileError(f'{src}: {role} "{bn}": no such body{_hint(bn, body_names)}')
    base, tip = body_names.index(base_body), body_names.index(tip_body)
    path_bodies, b = [], tip
    while b != base:
        if b == 0:
            raise RobotFileError(f'{src}: tip_body "{tip_body}" is not below base_body '
                                 f'"{base_body}"')
        path_bodies.append(b)
        b = int(m.body_parentid[b])
    path_bodies.reverse()

    def body_T(i: int) -> np.ndarray:
        return homogeneous(quat_to_matrix(m.body_quat[i]), m.body_pos[i])

    def welded_subtree(i: int, T: np.ndarray, out: list) -> None:
        """Inertia of body i and every joint-less body below it, in T's reference frame."""
        R = T[:3, :3] @ quat_to_matrix(m.body_iquat[i])
        out.append((float(m.body_mass[i]), T[:3, :3] @ m.body_ipos[i] + T[:3, 3],
                    R @ np.diag(m.body_inertia[i]) @ R.T))
        for k in range(i + 1, m.nbody):
            if int(m.body_parentid[k]) == i and m.body_jntnum[k] == 0:
                welded_subtree(k, T @ body_T(k), out)

    hinge, slide = mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE
    kinds = {int(mujoco.mjtJoint.mjJNT_FREE): "free", int(mujoco.mjtJoint.mjJNT_BALL): "ball",
             int(slide): "slide (prismatic)"}
    transforms, q_lo, q_hi, eff, masses, coms, tensors, jnames = [], [], [], [], [], [], [], []
    pending = np.eye(4)
    for i in path_bodies:
        bname = body_names[i]
        nj = int(m.body_jntnum[i])
        if nj == 0:
            pending = pending @ body_T(i)
            continue
        if nj > 1:
            names = [m.joint(int(m.body_jntadr[i]) + k).name for k in range(nj)]
            raise RobotFileError(f'{src}: body "{bname}" has {nj} joints {names}: a serial chain '
                                 "needs one revolute joint per body")
        j = int(m.body_jntadr[i])
        jname = m.joint(j).name or f"<joint of body {bname}>"
        if int(m.jnt_type[j]) != int(hinge):
            raise RobotFileError(f'{src}: joint "{jname}" (body "{bname}") is '
                                 f"{kinds.get(int(m.jnt_type[j]), 'not a hinge')}: only hinge "
                                 "(revolute) joints are supported in a serial chain")
        p = np.array(m.jnt_pos[j], dtype=float)
        A = homogeneous(_align_z_to(m.jnt_axis[j] / np.linalg.norm(m.jnt_axis[j])))
        transforms.append(pending @ body_T(i) @ homogeneous(t=p) @ A)
        undo = A.T @ homogeneous(t=-p)  # chain link frame -> body frame
        if not m.jnt_limited[j] and not ("q_min" in limits and "q_max" in limits):
            raise RobotFileError(f'{src}: joint "{jname}" has no range (limited="false"): a '
                                 "serial chain needs position limits (or give q_min=, q_max=)")
        q_lo.append(float(m.jnt_range[j, 0]))
        q_hi.append(float(m.jnt_range[j, 1]))
        eff.append(_mjcf_torque_limit(m, j))
        if eff[-1] is None and "tau_max" not in limits:
            raise RobotFileError(f'{src}: joint "{jname}" has no torque limit (no '
                                 "actuatorfrcrange, no motor with a ctrlrange): give tau_max=")
        bodies: list = []
        welded_subtree(i, undo, bodies)
        mass, c, I = combine(bodies)
        if mass <= 0 and require_inertia:
            raise RobotFileError(
                f'{src}: body "{bname}" (moved by joint "{jname}") has no inertia (mass 0); '
                "the simulator needs every moving link's inertia (require_inertia=False loads "
                "the kinematics only)")
        masses.append(mass)
        coms.append(c)
        tensors.append(inertia_six(I))
        jnames.append(jname)
        pending = undo
    if not transforms:
        raise RobotFileError(f'{src}: no hinge joint between "{base_body}" and "{tip_body}"')
    if "dq_max" not in limits:
        raise RobotFileError(f"{src}: MJCF has no joint velocity limits: give dq_max= "
                             f"({len(transforms)} values [rad/s], joints {jnames})")
    inertia = None
    if all(x > 0 for x in masses):
        inertia = LinkInertia(np.array(masses), np.array(coms), np.array(tensors))
    kw = {k: limits.get(k) for k in ("ddq_max", "dddq_max", "default_kp", "default_kd")}
    try:
        return SerialChain(
            name or Path(src).stem,
            np.array(transforms),
            pending,
            Tool.flange() if tool is None else tool,
            limits.get("q_min", np.array(q_lo)),
            limits.get("q_max", np.array(q_hi)),
            limits["dq_max"],
            limits.get("tau_max", np.array([np.nan if e is None else e for e in eff])),
            np.eye(4) if limits.get("base_transform") is None else limits["base_transform"],
            inertia=inertia,
            **kw,
        )
    except ValueError as e:
        raise RobotFileError(f"{src} (joints {jnames}): {e}") from None


def _mjcf_torque_limit(m, j: int) -> float | None:
    if m.jnt_actfrclimited[j]:
        return float(max(abs(m.jnt_actfrcrange[j, 0]), abs(m.jnt_actfrcrange[j, 1])))
    for a in range(m.nu):
        if int(m.actuator_trnid[a, 0]) == j and m.actuator_ctrllimited[a]:
            gear = abs(float(m.actuator_gear[a, 0]))
            return gear * float(max(abs(m.actuator_ctrlrange[a, 0]),
                                    abs(m.actuator_ctrlrange[a, 1])))
    return None
