"""Rigid-body inertia of a chain's moving links, in the chain's own link frames.

Link i's frame is joint i's frame *after* its rotation (the frame ``joint_transforms[i] @
RotZ(q_i)``, z along the joint axis), the frame the kinematic kernels and the simulator's bodies
use. Loaders that read another convention (URDF's child-link frames, MJCF bodies, a DH table)
convert into it (:mod:`mpic.robot.loaders`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpic._checks import finite_array


def inertia_tensor(i6) -> np.ndarray:
    """(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) [kg*m^2] -> the symmetric (3, 3) tensor."""
    ixx, iyy, izz, ixy, ixz, iyz = np.asarray(i6, dtype=float)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def inertia_six(I: np.ndarray) -> np.ndarray:
    """The symmetric (3, 3) tensor -> (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) [kg*m^2]."""
    I = np.asarray(I, dtype=float)
    return np.array([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])


@dataclass(frozen=True)
class LinkInertia:
    """Rigid-body inertia of the n moving links, each in its own link frame.

    Parameters
    ----------
    mass : (n,) array
        Link masses [kg], > 0.
    com : (n, 3) array
        Centres of mass in the link frames [m].
    inertia : (n, 6) array
        Inertia tensors about the centre of mass, link frame, as (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)
        [kg*m^2], positive definite.
    """

    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self):
        if np.ndim(self.mass) != 1 or np.size(self.mass) < 1:
            raise ValueError(f"mass: expected shape (n,) with n >= 1, got {np.shape(self.mass)}")
        m = finite_array("mass", self.mass, positive=True, unit="kg")
        n = m.size
        c = finite_array("com", self.com, (n, 3))
        inertia = finite_array("inertia", self.inertia, (n, 6))
        for i in range(n):
            I = inertia_tensor(inertia[i])
            if np.min(np.linalg.eigvalsh(I)) <= 0:
                raise ValueError(f"inertia[{i}]: expected a positive-definite tensor, got {I!r}")
        for name, v in (("mass", m), ("com", c), ("inertia", inertia)):
            v = v.copy()
            v.setflags(write=False)
            object.__setattr__(self, name, v)

    @property
    def n(self) -> int:
        """Number of links."""
        return self.mass.size

    def tensor(self, i: int) -> np.ndarray:
        """Link ``i``'s inertia tensor (3, 3) about its centre of mass [kg*m^2]."""
        return inertia_tensor(self.inertia[i])


def combine(bodies) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass [kg], centre of mass (3,) [m] and tensor about it (3, 3) [kg*m^2] of rigidly joined
    bodies, each given as ``(mass, com, I_com)`` in one common frame (parallel-axis theorem)."""
    bodies = [(float(m), np.asarray(c, dtype=float), np.asarray(I, dtype=float))
              for m, c, I in bodies if m > 0]
    if not bodies:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    m = sum(b[0] for b in bodies)
    c = sum(b[0] * b[1] for b in bodies) / m
    I = np.zeros((3, 3))
    for mi, ci, Ii in bodies:
        r = ci - c
        I += Ii + mi * (float(r @ r) * np.eye(3) - np.outer(r, r))
    return m, c, I
