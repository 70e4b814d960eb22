"""Serial-chain kinematics: FK, geometric Jacobian, derivative products; Panda data."""
