"""The dry run's world for a tendon arm: a :class:`~pcc_pin.sim.TendonPlant` held at the
motor angles a backend last sent (the tendons' tensions, slack included, recomputed every
plant step)."""

from __future__ import annotations

from ...sim.tendon_plant import TendonPlant
from .backends import MotorBackend

__all__ = ["SimulatedTendonArm"]


class SimulatedTendonArm:
    """``plant`` driven by ``backend.last_sent`` [rad] (the loop's ``world``). Before the
    first command and after a relax the backend's last command is 0: the simulated motors
    then sit at their rest angle (the tendons at their pretension); the loop does not step
    the world after it relaxed the motors."""

    def __init__(self, plant: TendonPlant, backend: MotorBackend) -> None:
        self.plant, self.backend = plant, backend

    def step(self, dt: float) -> None:
        """Hold the last angles sent and step the plant by ``dt`` [s]."""
        self.plant.apply_motors(self.backend.last_sent)
        self.plant.step(dt)
