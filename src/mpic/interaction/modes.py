"""The named choices of the interaction model: which contact model the prediction uses and
what drives its force model.

Both are ``StrEnum``: a member equals its string (``ContactKind.NONE == "none"``), so that
configuration files and the command line keep their words, and a wrong word fails once, where
the enum is made (:func:`contact_kind`, :func:`force_rate`), naming the choices.
"""

from __future__ import annotations

from enum import StrEnum

from mpic._checks import member

__all__ = ["DEFAULT_CONTACT_KIND", "DEFAULT_FORCE_RATE", "ContactKind", "ForceRate",
           "contact_kind", "force_rate"]


class ContactKind(StrEnum):
    """The MPC's contact model."""

    #: The geometric model (17): a :class:`~mpic.interaction.plane.Plane`; the prediction
    #: switches K_e on (smoothly) as the predicted tool reaches it.
    GEOMETRIC = "geometric"
    #: The threshold model (16): K_e per task-frame direction, switched by the measured force
    #: and held over the horizon.
    THRESHOLD = "threshold"
    #: Free motion: no contact (K̄ = 0).
    NONE = "none"


class ForceRate(StrEnum):
    """What drives the force model."""

    #: The paper's (14): Ḟ = K̄ J(q) q̇_d (the desired joint velocity, the input).
    DESIRED = "desired"
    #: Ḟ = K J(q) q̇ with q̇ the prediction's joint velocity (7): the force also follows the PD
    #: loop's lag behind q_d (tuned: the paper's force scenarios use it).
    ACTUAL = "actual"


#: The defaults of :class:`mpic.control.ContactModel`, :class:`mpic.ocp.InteractionOCP` and the
#: scenario configuration's ``model.contact`` / ``model.force_rate``: the tuned ones (the paper's
#: five scenarios use the geometric model and the actual rate; the desired rate overshoots the
#: foam by 200-400 %, README "How mpic differs from the paper").
DEFAULT_CONTACT_KIND = ContactKind.GEOMETRIC
DEFAULT_FORCE_RATE = ForceRate.ACTUAL


def contact_kind(value, name: str = "kind") -> ContactKind:
    """``value`` (a :class:`ContactKind` or its string) as a ContactKind; ValueError naming
    ``name`` and the choices otherwise."""
    return member(name, value, ContactKind)


def force_rate(value, name: str = "force_rate") -> ForceRate:
    """``value`` (a :class:`ForceRate` or its string) as a ForceRate; ValueError naming
    ``name`` and the choices otherwise."""
    return member(name, value, ForceRate)
