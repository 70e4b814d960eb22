"""The interaction OCP: prediction model (19), cost terms (20), constraint terms (21)-(22),
references."""

from mpic.ocp.constraints import (
    ConstraintTerm,
    HalfSpace,
    InputBox,
    JointBox,
    PoseBox,
    StateBox,
    WrenchBox,
)
from mpic.ocp.problem import Constraints, InteractionOCP, Weights
from mpic.ocp.references import (
    Constant,
    Function,
    PoseReference,
    Reference,
    References,
    Sampled,
)
from mpic.ocp.terms import (
    InputPenalty,
    JointTracking,
    PoseTracking,
    Stage,
    Term,
    WrenchTracking,
)

__all__ = [
    "Constant",
    "ConstraintTerm",
    "Constraints",
    "Function",
    "HalfSpace",
    "InputBox",
    "InputPenalty",
    "InteractionOCP",
    "JointBox",
    "JointTracking",
    "PoseBox",
    "PoseReference",
    "PoseTracking",
    "Reference",
    "References",
    "Sampled",
    "Stage",
    "StateBox",
    "Term",
    "Weights",
    "WrenchBox",
    "WrenchTracking",
]
