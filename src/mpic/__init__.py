"""mpic: model predictive interaction control of robot arms.

One MPC tracks joint, end-effector pose and contact-force trajectories, in free motion and in
elastic-to-rigid contact, as the setpoint generator of a PD-controlled arm (Gold, Völz, Graichen,
"Model Predictive Position and Force Trajectory Tracking Control for Robot-Environment
Interaction"). See README.md for the notation table and the layer layout.

Layers (imports point downwards only)::

    cli -> scenarios -> control -> ocp -> solver
                     -> sim (the only user of mujoco)   ocp -> interaction -> robot
"""

__version__ = "0.1.0"
