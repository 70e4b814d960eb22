"""Interaction model: controller and equivalent stiffness (10)-(13), contact models (16)-(17).

:mod:`~mpic.interaction.stiffness`: ``cartesian_stiffness`` (11), ``equivalent_stiffness``
(12)-(13) (series springs, ``np.inf`` = rigid) and their njit kernels.
:mod:`~mpic.interaction.contact`: ``ThresholdContact`` (16) with hysteresis, ``Plane``, ``Box``,
``EnvironmentModel`` (17) and the smooth njit ``contact_indicator`` for the prediction.
"""

from mpic.interaction.contact import (
    Box,
    ContactQuery,
    EnvironmentModel,
    Plane,
    ThresholdContact,
    contact_indicator,
    masked_stiffness,
    plane_depth,
)
from mpic.interaction.stiffness import (
    cartesian_stiffness,
    equivalent_stiffness,
    rotate_stiffness,
)

__all__ = [
    "Box",
    "ContactQuery",
    "EnvironmentModel",
    "Plane",
    "ThresholdContact",
    "cartesian_stiffness",
    "contact_indicator",
    "equivalent_stiffness",
    "masked_stiffness",
    "plane_depth",
    "rotate_stiffness",
]
