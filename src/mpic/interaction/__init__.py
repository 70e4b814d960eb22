"""Interaction model: controller and equivalent stiffness (10)-(13), contact models (16)-(17).

:mod:`~mpic.interaction.stiffness`: ``cartesian_stiffness`` (11), ``equivalent_stiffness``
(12)-(13) (series springs, ``np.inf`` = rigid) and their njit kernels.
:mod:`~mpic.interaction.plane`: ``Plane``, the contact geometry of (17) (point, outward normal,
task frame, stiffness, the prediction's indicator) and ``tip_clearance`` (where a spherical
tip's tool point meets it); its njit kernels ``plane_depth`` and
``contact_indicator`` in :mod:`~mpic.interaction.indicator`.
:mod:`~mpic.interaction.contact`: ``ThresholdContact`` (16) with hysteresis.
:mod:`~mpic.interaction.modes`: the enums ``ContactKind`` and ``ForceRate``.

The names below are loaded on first use (PEP 562), so that importing the numba-free modules
(``plane``, ``modes``, ``contact``) -- as the scenario configuration does for its defaults --
does not import numba.
"""

from importlib import import_module

_WHERE = {
    "ContactKind": "modes",
    "ForceRate": "modes",
    "Plane": "plane",
    "ThresholdContact": "contact",
    "tip_clearance": "plane",
    "masked_stiffness": "contact",
    "contact_indicator": "indicator",
    "plane_depth": "indicator",
    "cartesian_stiffness": "stiffness",
    "equivalent_stiffness": "stiffness",
    "rotate_stiffness": "stiffness",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module 'mpic.interaction' has no attribute {name!r}")
    return getattr(import_module(f"mpic.interaction.{_WHERE[name]}"), name)


def __dir__():
    return __all__
