"""Interaction model: controller and equivalent stiffness (10)-(13), contact models (16)-(17)."""
