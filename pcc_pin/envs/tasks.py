"""What an episode asks of the tip: a target drawn per episode, as a tip reference
``t -> (x, dx, ddx)`` (world [m], [m/s], [m/s^2], :data:`~pcc_pin.control.trajectories.Reference`).

Targets are tips of configurations (reachable by construction, within the controller's
curvature limit): a segment's bend ``theta_i`` uniform in ``[0, theta_max]`` and its direction
``phi_i`` uniform in ``(-pi, pi]``, read as the curvature vector
``(theta_i cos phi_i, theta_i sin phi_i)`` (``theta_xy``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.trajectories import Reference
from ..errors import InputError
from ..model.arm import SoftArm


def random_curvature(rng: np.random.Generator, n_segments: int, theta_max: float
                     ) -> np.ndarray:
    """``[theta_x1, theta_y1, ...]`` [rad]: per segment ``theta ~ U(0, theta_max)``,
    ``phi ~ U(-pi, pi)`` (draws in that order, segment by segment)."""
    c = np.empty(2 * n_segments)
    for i in range(n_segments):
        theta, phi = rng.uniform(0.0, theta_max), rng.uniform(-math.pi, math.pi)
        c[2 * i], c[2 * i + 1] = theta * math.cos(phi), theta * math.sin(phi)
    return c


def _check_angle(value: float, name: str, hi: float = math.pi) -> float:
    if not 0.0 < value < hi:
        raise InputError(f"{name} must be in (0, {hi:.4g}) [rad], got {value}")
    return float(value)


@dataclass(frozen=True)
class Reach:
    """Reach a fixed target: the tip of a random configuration (module docstring) with
    ``theta_i <= theta_max`` [rad]; the target holds still for the whole episode."""

    theta_max: float = math.pi / 3
    name = "reach"

    def __post_init__(self) -> None:
        _check_angle(self.theta_max, "theta_max")

    def draw(self, rng: np.random.Generator, arm: SoftArm) -> Reference:
        """The episode's reference for ``arm`` (in ``theta_xy`` coordinates)."""
        x = arm.tip(random_curvature(rng, arm.n_segments, self.theta_max)).copy()
        zero = np.zeros(3)

        def hold(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return x, zero, zero

        return hold


@dataclass(frozen=True)
class Track:
    """Follow a moving target: the tip of a configuration path

        c(t) = c_0 + a sin(w t + p)      (per coordinate, [rad])

    with ``c_0`` random (``theta_i <= theta_max``, module docstring), amplitudes ``a`` [rad],
    rates ``w ~ U(w_min, w_max)`` [rad/s] and phases ``p ~ U(-pi, pi)`` per coordinate. The
    tip's velocity and acceleration are exact: ``dx = J dc``, ``ddx = J ddc + dJ/dt dc``
    (``ArmState.J``, ``ArmState.tip_bias``).
    """

    theta_max: float = math.pi / 4
    amplitude: float = 0.25
    w_min: float = 0.5
    w_max: float = 1.5
    name = "track"

    def __post_init__(self) -> None:
        _check_angle(self.theta_max, "theta_max")
        _check_angle(self.amplitude, "amplitude")
        if not 0.0 < self.w_min <= self.w_max < math.inf:
            raise InputError(f"rates must be 0 < w_min <= w_max [rad/s], got {self.w_min}, "
                             f"{self.w_max}")

    def draw(self, rng: np.random.Generator, arm: SoftArm) -> Reference:
        """The episode's reference for ``arm`` (in ``theta_xy`` coordinates)."""
        m = 2 * arm.n_segments
        c0 = random_curvature(rng, arm.n_segments, self.theta_max)
        w = rng.uniform(self.w_min, self.w_max, m)
        p = rng.uniform(-math.pi, math.pi, m)
        a = self.amplitude
        last_t, last = None, ()  # the last time [s] and its reference

        def path(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            # a residual env asks twice a tick (its observation, its default controller):
            # the arm evaluated once (~20 us), each caller handed its own arrays
            nonlocal last_t, last
            if t != last_t:
                s, co = np.sin(w * t + p), np.cos(w * t + p)
                state = arm.evaluate(c0 + a * s, a * w * co)
                J = state.J
                last_t, last = t, (state.tip.copy(), J @ (a * w * co),
                                   J @ (-a * w * w * s) + state.tip_bias)
            x, dx, ddx = last
            return x.copy(), dx.copy(), ddx.copy()

        return path


TASKS = {"reach": Reach, "track": Track}
