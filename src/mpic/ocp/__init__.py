"""The interaction OCP: prediction model (19), cost (20), constraints (21)-(22), references."""

from mpic.ocp.problem import Constraints, InteractionOCP, Weights
from mpic.ocp.references import (
    Constant,
    Function,
    PoseReference,
    Reference,
    References,
    Sampled,
)

__all__ = [
    "Constant",
    "Constraints",
    "Function",
    "InteractionOCP",
    "PoseReference",
    "Reference",
    "References",
    "Sampled",
    "Weights",
]
