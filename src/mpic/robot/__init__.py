"""Serial-chain kinematics: forward kinematics, geometric Jacobian, derivative products; Panda data."""
