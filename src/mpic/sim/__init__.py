"""MuJoCo plant: any serial arm (the robot layer's chain) with PD + gravity compensation at
1 kHz, environments, momentum observer.

This is the only layer that imports mujoco. Public API:

* :class:`PlantConfig`, :class:`Plant`, :class:`Measurement`, :class:`SimulationError`
* :class:`ObserverConfig`
* environments :class:`FoamBlock`, :class:`RigidSurface` (``table``, ``board``, any plane)
* :func:`build_mjcf`, :class:`LinkInertia`

Modules: :mod:`~mpic.sim.mjcf` (model generation from a SerialChain), :mod:`~mpic.sim.environments`
(foam block, rigid surfaces, contact parameters), :mod:`~mpic.sim.observer` (eq. (5), eqs.
(2)-(3) and the momentum observer, numba kernels with NumPy references),
:mod:`~mpic.sim.contact` (true contact wrench kernel), :mod:`~mpic.sim.plant` (the plant).

Sign convention: F_ext is the wrench the robot exerts on the environment, world frame, at the
tool point (pressing down on a table: F_z < 0).
"""

from mpic.sim.environments import FoamBlock, RigidSurface
from mpic.sim.mjcf import LinkInertia, build_mjcf
from mpic.sim.plant import (
    Measurement,
    ObserverConfig,
    Plant,
    PlantConfig,
    SimulationError,
)

__all__ = [
    "FoamBlock",
    "LinkInertia",
    "Measurement",
    "ObserverConfig",
    "Plant",
    "PlantConfig",
    "RigidSurface",
    "SimulationError",
    "build_mjcf",
]
