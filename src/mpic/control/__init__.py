"""InteractionMPC: measurement -> OCP -> solver -> q_d command stream, with safety fallbacks;
CommandStream: the MPC's 10 ms targets as a 1 kHz joint command inside the rate limits;
the Controller protocol the MPC and the baselines (:mod:`mpic.control.baselines`) share."""

from mpic.control.baselines import (
    AdmittanceController,
    ImpedanceController,
    PIForceController,
)
from mpic.control.controller import TABLE_I, Command, ContactModel, InteractionMPC
from mpic.control.events import SafetyEvent
from mpic.control.protocol import Controller, TorqueCommand
from mpic.control.stream import CommandStream
from mpic.interaction.modes import ContactKind, ForceRate
from mpic.interaction.plane import Plane

__all__ = ["TABLE_I", "AdmittanceController", "Command", "CommandStream", "ContactKind",
           "ContactModel", "Controller", "ForceRate", "ImpedanceController", "InteractionMPC",
           "PIForceController", "Plane", "SafetyEvent", "TorqueCommand"]
