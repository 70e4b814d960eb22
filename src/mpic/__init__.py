"""mpic: model predictive interaction control of robot arms.

One MPC tracks joint, end-effector pose and contact-force trajectories, in free motion and in
elastic-to-rigid contact, as the setpoint generator of a PD-controlled arm (Gold, Völz, Graichen,
"Model Predictive Position and Force Trajectory Tracking Control for Robot-Environment
Interaction"). See README.md for the notation table and the layer layout.

Layers (imports point downwards only)::

    cli -> scenarios -> control -> ocp -> solver
                     -> sim (the only user of mujoco)   ocp -> interaction -> robot
"""

from mpic import _numba_cache

__version__ = "0.1.0"

# before any subpackage defines a cache=True kernel: numba's disk cache keyed on every source a
# kernel reaches, not only its own file (see mpic._numba_cache)
_numba_cache.install()
