"""Interaction model: controller and equivalent stiffness (10)-(13), contact models (16)-(17).

:mod:`~mpic.interaction.stiffness`: ``cartesian_stiffness`` (11), ``equivalent_stiffness``
(12)-(13) (series springs, ``np.inf`` = rigid) and their njit kernels.
:mod:`~mpic.interaction.plane`: ``Plane``, the contact geometry of (17) (point, outward normal,
task frame, stiffness) with the prediction's smooth njit ``contact_indicator``.
:mod:`~mpic.interaction.contact`: ``ThresholdContact`` (16) with hysteresis.
:mod:`~mpic.interaction.modes`: the enums ``ContactKind`` and ``ForceRate``.
"""

from mpic.interaction.contact import ThresholdContact, masked_stiffness
from mpic.interaction.modes import ContactKind, ForceRate
from mpic.interaction.plane import Plane, contact_indicator, plane_depth
from mpic.interaction.stiffness import (
    cartesian_stiffness,
    equivalent_stiffness,
    rotate_stiffness,
)

__all__ = [
    "ContactKind",
    "ForceRate",
    "Plane",
    "ThresholdContact",
    "cartesian_stiffness",
    "contact_indicator",
    "equivalent_stiffness",
    "masked_stiffness",
    "plane_depth",
    "rotate_stiffness",
]
