"""Gradient-based augmented Lagrangian MPC solver (GRAMPC's algorithm), compiled with numba."""
