"""The PCC model (16) itself as a plant, integrated at a fixed step."""

from __future__ import annotations

import math

import numpy as np

from ..errors import DivergenceError, ParameterError
from ..model.arm import SoftArm
from ..validation import as_vector


class PCCPlant:
    """``B qdd + C qd + G + K q + D qd = A tau_a`` (16), stepped semi-implicitly.

    Per substep ``h``: damping implicit, the springs by the trapezoidal rule (energy-keeping
    and unconditionally stable: the point-mass ``B`` has eigenvalues down to ~1e-7, so the
    springs are stiff), Coriolis and gravity explicit::

        (B + h D + h^2 K / 4) v+ = B v + h (A tau_a - C v - G - K (q + h v / 4))
        q+ = q + h (v + v+) / 2

    ``C v + G`` is one RNEA. (Implicit Euler on the springs, ``h^2 K`` and ``q + h v+``,
    is stable too but bleeds the fast modes' energy at a rate ~ h omega^2: half of it in a
    second at h = 1e-5 on a light two-segment arm.) The state lives in the singularity-free
    ``theta_xy`` coordinates whatever the arm's own (the physics is the same, and ``B`` stays
    full rank when straight).

    Args:
        arm: the model; its lengths, masses, stiffness, damping, base and gravity are used.
        max_step: largest substep [s]; ``step(dt)`` takes ``ceil(dt / max_step)`` substeps.
    """

    def __init__(self, arm: SoftArm, max_step: float = 2e-4) -> None:
        self.arm = arm.with_coordinates("theta_xy")
        self.n_segments = arm.n_segments
        self.max_step = float(max_step)
        self.base = arm.base
        self.time = 0.0
        self.reset()

    def reset(self) -> None:
        """Straight, at rest, ``time = 0``, no moment held."""
        self.q = np.zeros(self.arm.nq)
        self.v = np.zeros(self.arm.nq)
        self.tau_a = np.zeros(self.arm.nq)
        self.time = 0.0

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set the state in ``theta_xy`` coordinates ``[theta_x1, theta_y1, ...]``."""
        self.q = as_vector(q, self.arm.nq, "q").copy()
        self.v = as_vector(v, self.arm.nq, "v").copy()

    def frames(self) -> list[np.ndarray]:
        return self.arm.frames(self.q)

    def apply(self, tau_a: np.ndarray) -> None:
        self.tau_a = as_vector(tau_a, self.arm.nq, "tau_a").copy()

    def energy(self) -> float:
        """Kinetic + gravity + elastic energy [J]."""
        return self.arm.kinetic_energy(self.q, self.v) + self.arm.potential_energy(self.q)

    def step(self, dt: float) -> None:
        if not 0 < dt < math.inf:
            raise ParameterError(f"dt must be a finite number > 0 [s], got {dt}")
        n = max(1, math.ceil(dt / self.max_step - 1e-9))
        h = dt / n
        arm, K = self.arm, self.arm.stiffness_matrix()
        D = arm.damping_matrix(self.q)  # constant in theta_xy
        for _ in range(n):
            B = arm.mass_matrix(self.q)
            rhs = B @ self.v + h * (arm.actuation_matrix(self.q) @ self.tau_a
                                    - arm.inverse_dynamics(self.q, self.v, np.zeros_like(self.v))
                                    - K @ (self.q + 0.25 * h * self.v))
            v = np.linalg.solve(B + h * D + 0.25 * h * h * K, rhs)
            if not np.all(np.isfinite(v)):
                raise DivergenceError(f"PCCPlant diverged at t = {self.time:.4f} s")
            self.q = self.q + 0.5 * h * (self.v + v)
            self.v = v
            self.time += h
