"""Fixtures of the robot-layer tests (the helpers live in robot_models.py)."""

from robot_models import panda_chain  # noqa: F401  (a pytest fixture)
