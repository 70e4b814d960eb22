"""The true contact wrench of the tool tip, summed over MuJoCo's contacts (numba kernel).

All contacts in a plant's model are explicit pairs ``tool_tip`` (geom1) <-> environment geom
(geom2), so every contact's force is the tip's force on the environment. With the elliptic
friction cone MuJoCo stores each contact's force directly in its constraint rows: ``efc_force``
at ``efc_address`` holds (normal, tangent 1, tangent 2) in the contact frame, whose rows are the
frame's axes (normal first, pointing from geom1 to geom2), and that force is the one geom1
exerts on geom2.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def accumulate_contact_wrench(out, geom, efc_address, dim, frame, pos, efc_force, site_xpos,
                              site, tip):
    """Add the tip's wrench on the environment about the tool point to ``out`` (6,) [N, N*m].

    Parameters
    ----------
    out : (6,) array
        Accumulator, world frame: force [N], then moment about ``site_xpos[site]`` [N*m].
    geom : (ncon, 2) int array
        MuJoCo's ``contact.geom``.
    efc_address, dim : (ncon,) int arrays
        MuJoCo's ``contact.efc_address``, ``contact.dim``.
    frame : (ncon, 9) array
        MuJoCo's ``contact.frame`` (rows: normal, tangent 1, tangent 2).
    pos : (ncon, 3) array
        Contact points, world frame [m].
    efc_force : (nefc,) array
        Constraint forces (elliptic cone).
    site_xpos : (nsite, 3) array
        Site positions [m]; ``site`` is the tool site's id.
    tip : int
        Geom id of the tool tip.
    """
    for i in range(geom.shape[0]):
        if efc_address[i] < 0:
            continue
        if geom[i, 0] == tip:
            sign = 1.0
        elif geom[i, 1] == tip:
            sign = -1.0
        else:
            continue
        a = efc_address[i]
        f0 = f1 = f2 = 0.0
        for r in range(min(dim[i], 3)):
            fr = sign * efc_force[a + r]
            f0 += frame[i, 3 * r] * fr
            f1 += frame[i, 3 * r + 1] * fr
            f2 += frame[i, 3 * r + 2] * fr
        rx = pos[i, 0] - site_xpos[site, 0]
        ry = pos[i, 1] - site_xpos[site, 1]
        rz = pos[i, 2] - site_xpos[site, 2]
        out[0] += f0
        out[1] += f1
        out[2] += f2
        out[3] += ry * f2 - rz * f1
        out[4] += rz * f0 - rx * f2
        out[5] += rx * f1 - ry * f0


def contact_wrench_ref(model, data, site: int, tip: int) -> np.ndarray:
    """NumPy/MuJoCo reference of :func:`accumulate_contact_wrench` via ``mj_contactForce``."""
    import mujoco

    out = np.zeros(6)
    cf = np.zeros(6)
    p_tool = data.site_xpos[site]
    for i in range(data.ncon):
        c = data.contact[i]
        if c.efc_address < 0 or tip not in (c.geom1, c.geom2):
            continue
        sign = 1.0 if c.geom1 == tip else -1.0
        mujoco.mj_contactForce(model, data, i, cf)
        f = sign * (c.frame.reshape(3, 3).T @ cf[:3])
        out[:3] += f
        out[3:] += np.cross(c.pos - p_tool, f)
    return out
