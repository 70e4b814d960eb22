"""The MuJoCo plant behind the bridge's :class:`~mpic.bridge.loop.Robot` calls (``--dry-run``).

The same loop that drives a Franka drives :class:`mpic.sim.Plant`: ``send`` advances the plant
by one control period, one command-stream sample per physics step (the plant's own 1 kHz PD +
gravity compensation, eq. (5)), as fast as the computer allows (no wall-clock pacing: the
simulated physics is deterministic, see the scenario runner).
"""

from __future__ import annotations

import numpy as np

from mpic.bridge.loop import RobotError, Sample
from mpic.sim.plant import Plant, SimulationError


class SimRobot:
    """A :class:`~mpic.sim.Plant` as a bridge robot.

    Parameters
    ----------
    plant : Plant
        The simulated robot (its control period must be the controller's).
    use_ft_sensor : bool
        Report the wrist F/T sensor instead of the momentum observer's estimate.
    """

    def __init__(self, plant: Plant, use_ft_sensor: bool = False):
        self.plant = plant
        #: one reference per physics step [s]
        self.servo_dt = plant.config.physics_dt
        self.use_ft_sensor = use_ft_sensor
        self._meas = None
        self.stopped = False

    def _sample(self) -> Sample:
        m = self._meas
        F = m.F_ft if self.use_ft_sensor else m.F_ext
        return Sample(m.t, m.q, m.dq, np.asarray(F, dtype=float))

    def start(self, q0) -> Sample:
        self._meas = self.plant.reset(q0)
        self.stopped = False
        return self._sample()

    def read(self) -> Sample:
        return self._sample()

    def send(self, samples) -> bool:
        """Advance the plant by one control period, ``samples`` (N, n) one per physics step
        (N = the plant's substeps)."""
        try:
            self._meas = self.plant.step(np.asarray(samples, dtype=float))
        except SimulationError as e:
            raise RobotError(f"simulator: {e}") from None
        return True

    def stop(self) -> None:
        self.stopped = True

    @property
    def true_wrench(self) -> np.ndarray:
        """The simulator's true contact wrench over the last period (for logs) [N, N*m]."""
        return self._meas.F_ext_true.copy()


def fr3_mjcf(chain=None, armature: float = 0.1) -> str:
    """MJCF text of the FR3 for franka-sim's ``$FR3_MJCF`` (offline): mpic's own model of the
    arm (:func:`mpic.robot.chain.fr3`, the Panda's DH with the FR3's limits and the Panda's
    inertias), joints ``joint1..7`` and bodies ``link0..7`` as franka-sim expects, no meshes."""
    from mpic.robot.chain import fr3
    from mpic.sim.mjcf import build_mjcf

    chain = fr3() if chain is None else chain
    return build_mjcf(chain, chain.inertia, armature=np.full(chain.n, float(armature)))
