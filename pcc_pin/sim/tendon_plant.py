"""A tendon-driven PCC arm as a plant: motor angles in, the tensions recomputed every step."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..model.arm import SoftArm
from ..model.tendons import TendonLayout, Transmission
from ..validation import as_vector
from .pcc_plant import PCCPlant

__all__ = ["TendonPlant", "default_transmission"]

#: Default step [s] between tension updates. The tendons' stiffness enters explicitly (the
#: plant's linearly implicit step sees the arm's own), which is stable while
#: ``h sum k_t r^2 / beta`` stays well below 2: ~3e-2 for the trunk-like arms of the tests.
TENSION_STEP = 1e-3


def default_transmission(arm: SoftArm, limits: float = 0.5 * math.pi) -> Transmission:
    """A trunk-like transmission derived from ``arm`` (the studies' tendon plant): per
    segment ``i`` two antagonistic pairs anchored at its tip disk, in quadrature at
    ``30 i`` and ``30 i + 90`` deg (each disk's set turned 30 deg from the one below), at the
    radius ``r = min(L) / 4`` (a tendon's own radius of curvature stays positive to a bend of
    4 rad), on pulleys of radius ``rho = 2 r`` (a motor turns half the bend summed along its
    tendons: within +-pi/2 to summed bends of pi); the tendon stiffness ``k_t`` makes a pair
    add ``2 k_t r^2 = max(mean k, 0.1)`` [N m/rad] to a segment it crosses (the tendons as stiff
    as the segments); the pretension ``k_t (rho limits + r n)`` keeps every tendon taut to the
    motor ``limits`` [rad] and a bend of 1 rad per segment."""
    n = arm.n_segments
    r = float(np.min(arm.lengths)) / 4.0
    layout, pairs = TendonLayout.antagonistic(n, r, 30.0 * np.arange(n)[:, None] + [0.0, 90.0])
    kt = max(float(np.mean(arm.stiffnesses)), 0.1) / (2.0 * r * r)
    rho = 2.0 * r
    return Transmission(layout, pairs, rho, kt,
                        pretension=kt * (rho * limits + r * n), limits=limits)


class TendonPlant:
    """:class:`~pcc_pin.sim.pcc_plant.PCCPlant` driven by motors through a
    :class:`~pcc_pin.model.tendons.Transmission`: every ``max_step`` the tensions
    ``f(q, u)`` (slack included) are turned into the segment moments the PCC plant holds
    (:meth:`~pcc_pin.model.tendons.TendonLayout.moments`).

    Args:
        arm: the model (any coordinates; the plant runs in ``theta_xy``).
        transmission: the motors and tendons.
        max_step: step between tension updates [s] (default :data:`TENSION_STEP`).
    """

    def __init__(self, arm: SoftArm, transmission: Transmission,
                 max_step: float = TENSION_STEP) -> None:
        if not 0 < max_step < math.inf:
            raise ParameterError(f"max_step must be a finite number > 0 [s], got {max_step}")
        if transmission.layout.n_segments != arm.n_segments:
            raise ParameterError(f"the transmission's layout has "
                                 f"{transmission.layout.n_segments} segments, the arm "
                                 f"{arm.n_segments}")
        self.pcc = PCCPlant(arm, max_step=max_step)
        self.arm = self.pcc.arm
        self.transmission = transmission
        self.n_segments = arm.n_segments
        self.max_step = float(max_step)
        self.motors = np.zeros(transmission.n_motors)

    @property
    def time(self) -> float:
        return self.pcc.time

    @property
    def q(self) -> np.ndarray:
        """The state's ``q`` in ``theta_xy``."""
        return self.pcc.q

    def reset(self) -> None:
        """Straight, at rest, motors at 0."""
        self.pcc.reset()
        self.motors = np.zeros(self.transmission.n_motors)

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        self.pcc.set_state(q, v)

    def frames(self) -> np.ndarray:
        return self.pcc.frames()

    def apply(self, tau_a: np.ndarray) -> None:
        """The :class:`~pcc_pin.sim.plant.Plant` protocol's segment moments ``tau_a`` [N m]:
        their generalised force ``A(q) tau_a`` allocated to motor angles at the current
        ``q`` (:meth:`~pcc_pin.model.tendons.Transmission.allocate`: the closest reachable
        within the motors' limits, then the least effort), held until the next call (the
        tendons' stiffness then acts on the motion within the period)."""
        tau = self.arm.actuation_matrix(self.pcc.q) @ as_vector(tau_a, self.arm.nq, "tau_a")
        self.apply_motors(self.transmission.allocate(self.arm, self.pcc.q, tau).commands)

    def apply_motors(self, motors: object) -> None:
        """Hold the motor angles [rad] (clipped to nothing: the caller keeps the limits)."""
        self.motors = as_vector(motors, self.transmission.n_motors, "motors [rad]").copy()

    def step(self, dt: float) -> None:
        """Advance by ``dt`` [s] in steps of at most ``max_step``, tensions updated each."""
        if not 0 < dt < math.inf:
            raise ParameterError(f"dt must be a finite number > 0 [s], got {dt}")
        n = max(1, math.ceil(dt / self.max_step - 1e-9))
        h = dt / n
        tr, arm = self.transmission, self.arm
        for _ in range(n):
            # the tensions at the step's midpoint, predicted: the force held over the step is
            # then its mean to O(h^2) (at the step's start, the lag of h/2 q' in the tendon
            # stretch shows as a velocity error ~ h c r^2 q' / beta on light, damped arms)
            q = self.pcc.q + 0.5 * h * self.pcc.v
            self.pcc.apply(tr.layout.moments(arm, q, tr.tensions(arm, q, self.motors)))
            self.pcc.step(h)
