r"""Constant-curvature kinematics in Table I's convention (eqs. 1-5; ``docs/model.md``).

A segment of length ``L`` [m] bent by ``theta`` [rad] in the plane turned by ``phi`` [rad]
about the base z axis has the relative transform

.. math::

    T = \begin{bmatrix} R_z(\phi) R_y(\theta) R_z(-\phi) &
        \frac{L}{\theta} \begin{bmatrix} \cos\phi \, (1 - \cos\theta) \\
        \sin\phi \, (1 - \cos\theta) \\ \sin\theta \end{bmatrix} \\
        0 & 1 \end{bmatrix}

so ``theta > 0`` bends the tip toward +x of the turned plane. Everything here is written in the
curvature vector ``(theta_x, theta_y) = theta (cos phi, sin phi)``, in which the map is smooth
and exact at ``theta = 0``: ``R = exp([w])`` with ``w = (-theta_y, theta_x, 0)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def sinc(t: float) -> float:
    """``sin(t) / t``, exact at 0."""
    return math.sin(t) / t if abs(t) > 1e-8 else 1.0 - t * t / 6.0


def versine_over_square(t: float) -> float:
    """``(1 - cos t) / t^2 = sinc(t/2)^2 / 2``, computed without cancellation."""
    s = sinc(0.5 * t)
    return 0.5 * s * s


def segment_transform_xy(theta_x: float, theta_y: float, length: float) -> np.ndarray:
    """Relative transform ``T^i_{i-1}`` (4x4) of a segment given its curvature vector."""
    t = math.hypot(theta_x, theta_y)
    a = sinc(t)
    c = versine_over_square(t)
    wx, wy = -theta_y, theta_x
    # Rodrigues with w = (wx, wy, 0): R = I + a [w] + c [w]^2.
    return np.array(
        [
            [1.0 - c * wy * wy, c * wx * wy, a * wy, length * theta_x * c],
            [c * wx * wy, 1.0 - c * wx * wx, -a * wx, length * theta_y * c],
            [-a * wy, a * wx, 1.0 - c * t * t, length * a],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def chain_frames(c: np.ndarray, lengths: Sequence[float], base: np.ndarray,
                 twists: Sequence[float] | None = None) -> list[np.ndarray]:
    """World transforms of ``S_0 .. S_n`` of curvature vectors ``c = [theta_x1, theta_y1,
    ...]``: ``S_i = base T^1_0 ... T^i_{i-1}``, each ``T^i_{i-1}`` followed by ``Rz(psi_i)``
    when ``twists`` are given (the end cross-section's turn about its axis)."""
    frames = [np.array(base, dtype=float)]
    v = np.asarray(c, dtype=float).tolist()
    for i, length in enumerate(lengths):
        T = segment_transform_xy(v[2 * i], v[2 * i + 1], float(length))
        if twists is not None:
            cz, sz = math.cos(twists[i]), math.sin(twists[i])
            T[:3, :2] = T[:3, :2] @ np.array([[cz, -sz], [sz, cz]])
        frames.append(frames[-1] @ T)
    return frames
