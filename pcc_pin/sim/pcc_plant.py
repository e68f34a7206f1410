"""The PCC model (16) itself as a plant, one linearly implicit step per control period."""

from __future__ import annotations

import math

import numpy as np

from ..errors import DivergenceError, NonFiniteError, ParameterError
from ..model.arm import SoftArm
from ..validation import as_vector

#: Default largest step [s]: one step per period of a 1 kHz loop.
MAX_STEP = 1e-3

#: Largest accepted estimate of a step's local error in ``q`` [rad]; a step above it is
#: redone as two half steps (recursively, at most :data:`MAX_HALVINGS` times). Derived from
#: the two regimes it must separate: the lemniscate (22) under controller (17) on the Sec. VI
#: arm stays below 2.2e-6 rad at 1 ms steps (so it runs at one step per period), while an
#: undamped point-mass arm released from a bend excites modes of ~1e3 rad/s and
#: ~300 rad/s amplitude, whose estimate is ~2e-2 rad at 1 ms and which would grow unresolved.
STEP_TOLERANCE = 1e-5

#: Most halvings of one step (1 ms / 2^12 = 0.24 us).
MAX_HALVINGS = 12

#: ``gamma`` of the two-stage Rosenbrock method, the smaller root of ``g^2 - 2 g + 1/2``
#: (``kernels.ROS2_GAMMA``, here without loading the kernels).
ROS2_GAMMA = 1.0 - 1.0 / math.sqrt(2.0)


class HalvingSteps:
    """``step(dt)`` as ``ceil(dt / max_step)`` equal steps, each halved while its error
    estimate exceeds :data:`STEP_TOLERANCE` (at most :data:`MAX_HALVINGS` deep), for a plant
    whose :meth:`_attempt` takes one step; shared by :class:`PCCPlant` and
    :class:`~pcc_pin.sim.hybrid_plant.HybridPlant`."""

    q: np.ndarray
    v: np.ndarray
    max_step: float
    time: float
    steps: int

    def _attempt(self, q: np.ndarray, v: np.ndarray, h: float
                 ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """One step of ``h`` [s]: ``(q+, v+, error estimate [rad], largest bend [rad])``;
        a non-finite result has error ``inf``."""
        raise NotImplementedError

    def step(self, dt: float) -> None:
        """Advance by ``dt`` [s] in ``ceil(dt / max_step)`` equal steps (each halved while
        its error estimate exceeds :data:`STEP_TOLERANCE`).

        Raises:
            DivergenceError: the state became non-finite, or a segment bent past 2 pi (an
                input far outside the model's range).
        """
        if not 0 < dt < math.inf:
            raise ParameterError(f"dt must be a finite number > 0 [s], got {dt}")
        n = max(1, math.ceil(dt / self.max_step - 1e-9))
        h = dt / n
        for _ in range(n):
            self.q, self.v = self._advance(self.q, self.v, h, 0)
            self.time += h

    def _advance(self, q: np.ndarray, v: np.ndarray, h: float, depth: int
                 ) -> tuple[np.ndarray, np.ndarray]:
        """``(q, v)`` after ``h``: one step, or two halves while its error estimate is above
        :data:`STEP_TOLERANCE` (at most :data:`MAX_HALVINGS` deep)."""
        name = type(self).__name__
        q1, v1, err, bend = self._attempt(q, v, h)
        if bend >= 2 * math.pi:  # the map m jumps there (b changes sign): no model beyond
            raise DivergenceError(
                f"{name}: a segment bent by {bend:.2f} rad at t = {self.time:.4f} s, past "
                "2 pi, where the PCC model degenerates: the moments held are too large")
        if err <= STEP_TOLERANCE or (depth >= MAX_HALVINGS and err < math.inf):
            self.steps += 1
            return q1, v1
        if depth >= MAX_HALVINGS:
            raise DivergenceError(f"{name} diverged at t = {self.time:.4f} s")
        q1, v1 = self._advance(q, v, 0.5 * h, depth + 1)
        return self._advance(q1, v1, 0.5 * h, depth + 1)


class PCCPlant(HalvingSteps):
    """``B qdd + C qd + G + K q + D qd = A tau_a`` (16), one linearly implicit step a period.

    The step (``ArmState.step``) is the two-stage Rosenbrock method ROS2 (Verwer, Spee, Blom
    and Hundsdorfer 1999) on ``y = (q, v)``, ``y' = f(y) = (v, a(q, v))``, with the exact
    Jacobian ``J = df/dy`` from the analytic derivatives (one ``computeRNEADerivatives``,
    ``kernels.e_plant_jacobian``), ``g = 1 - 1/sqrt(2)``:

        (I - g h J) k1 = f(y),    (I - g h J) k2 = f(y + h k1) - 2 k1,
        y+ = y + h (3/2 k1 + 1/2 k2)

    One LU of the ``2n x 2n`` reduced matrix ``B + g h (dID/dv + D) + g^2 h^2 dR/dq`` serves
    both stages; the cost is one Jacobian and two forward dynamics. Second order, and
    L-stable: stable for any ``h`` however stiff the springs (the point-mass ``B`` has
    eigenvalues down to ~1e-7 of its largest) and the damping (overdamped modes to ~-1e7 1/s
    vanish in one step instead of ringing, as they would under the trapezoidal rule).
    Without damping the energy error is bounded and shrinks with ``h``
    (``tests/test_pcc_plant.py``). The state lives in the singularity-free ``theta_xy``
    coordinates whatever the arm's own (the physics is the same, and ``B`` stays full rank
    when straight).

    Args:
        arm: the model; its lengths, masses, stiffness, damping, base and gravity are used.
        max_step: largest step [s]; ``step(dt)`` takes ``ceil(dt / max_step)`` equal steps
            (default :data:`MAX_STEP`).
    """

    def __init__(self, arm: SoftArm, max_step: float = MAX_STEP) -> None:
        if not 0 < max_step < math.inf:
            raise ParameterError(f"max_step must be a finite number > 0 [s], got {max_step}")
        self.arm = arm.with_coordinates("theta_xy")
        self.n_segments = arm.n_segments
        self.max_step = float(max_step)
        self.base = arm.base
        self.time = 0.0
        #: Steps taken since :meth:`reset` (more than one per ``max_step`` where some were
        #: halved).
        self.steps = 0
        self.reset()

    def reset(self) -> None:
        """Straight, at rest, ``time = 0``, no moment held."""
        self.q = np.zeros(self.arm.nq)
        self.v = np.zeros(self.arm.nq)
        self.tau_a = np.zeros(self.arm.nq)
        self.time = 0.0
        self.steps = 0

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
        s = self.arm.evaluate(self.q, self.v)
        return s.kinetic_energy + s.potential_energy

    def _attempt(self, q: np.ndarray, v: np.ndarray, h: float
                 ) -> tuple[np.ndarray, np.ndarray, float, float]:
        try:
            return self.arm.evaluate(q, v).step(self.tau_a, h)
        except NonFiniteError:
            return q, v, math.inf, math.nan
