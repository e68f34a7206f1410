"""State estimation from motion capture (eqs. 19-20 in a robust form, ``docs/model.md``).

From the world frames ``T_0 .. T_n`` of ``S_0 .. S_n``: ``T^i_{i-1} = T_{i-1}^-1 T_i`` (19),
its rotation ``R = exp([w])`` with ``w = (-theta_y, theta_x, 0)`` gives the curvature vector
(``pinocchio.log3``, exact for theta in [0, pi)); then ``theta = |(theta_x, theta_y)|`` and
``phi = atan2(theta_y, theta_x)`` (eq. 20 as printed uses arcsin and arctan, which lose range
and quadrant). On a body that is not constant-curvature the estimate is the rotation's
projection; the translation is not used.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import NonFiniteError, ShapeError
from ..model.charts import Coordinates, get_chart


def _check_frames(frames: Sequence[np.ndarray], n_segments: int | None) -> np.ndarray:
    try:
        F = np.asarray(frames, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError("frames must be a sequence of 4x4 transforms") from exc
    if F.ndim != 3 or F.shape[1:] != (4, 4) or F.shape[0] < 2:
        raise ShapeError(f"frames must have shape (n+1, 4, 4) with n >= 1, got {F.shape}")
    if n_segments is not None and F.shape[0] != n_segments + 1:
        raise ShapeError(f"frames must hold {n_segments + 1} transforms (S_0..S_{n_segments}), "
                         f"got {F.shape[0]}")
    if not np.all(np.isfinite(F)):
        raise NonFiniteError("frames hold NaN or inf (lost markers?)")
    return F


def curvature_from_frames(frames: Sequence[np.ndarray], n_segments: int | None = None
                          ) -> np.ndarray:
    """``[theta_x1, theta_y1, ...]`` from the ``n+1`` world frames."""
    return _curvatures(_check_frames(frames, n_segments))


def _curvatures(F: np.ndarray) -> np.ndarray:
    """:func:`curvature_from_frames` of frames already checked, ``(n+1, 4, 4)``."""
    out = np.empty(2 * (F.shape[0] - 1))
    for i in range(F.shape[0] - 1):
        R = F[i, :3, :3].T @ F[i + 1, :3, :3]
        w = pin.log3(R)
        out[2 * i], out[2 * i + 1] = w[1], -w[0]
    return out


def estimate_configuration(frames: Sequence[np.ndarray], coordinates: Coordinates = "phi_theta",
                           previous: np.ndarray | None = None) -> np.ndarray:
    """``q`` (2n,) from the ``n+1`` world frames ``S_0..S_n``.

    Where the chart has several names for a shape (``phi_theta``), the one nearest
    ``previous`` is returned (no jumps of pi or 2 pi in phi as theta passes 0); without it,
    theta is in [0, pi) and phi in (-pi, pi].
    """
    return get_chart(coordinates).from_curvature(curvature_from_frames(frames),
                                                 previous=previous)


class ConfigurationEstimator:
    """``q`` and ``qd`` from successive motion-capture frames.

    Velocity: finite differences of the curvature vectors of successive frames (smooth through
    straight, unlike phi; the tip's too, as :attr:`tip_velocity`), optionally through a
    first-order low-pass filter (``cutoff_hz``; None: raw differences, right for noise-free
    simulation; set one for real motion capture). A plain filter rather than a Kalman filter:
    the differences of motion capture at 100 Hz-1 kHz are already good, and it has one obvious
    knob. The curvature vectors and their rates are handed to the chart
    (``chart.from_curvature``): in ``phi_theta`` under the name nearest the last estimate, with
    regularised phi rates (differencing phi itself would spike each time the estimate renames
    the shape near straight).
    """

    def __init__(self, n_segments: int, coordinates: Coordinates = "phi_theta",
                 cutoff_hz: float | None = None) -> None:
        self.n_segments = n_segments
        self.chart = get_chart(coordinates)
        self.coordinates = self.chart.name
        self.cutoff_hz = cutoff_hz
        self.reset()

    def reset(self) -> None:
        self.q: np.ndarray | None = None
        self.dq = np.zeros(2 * self.n_segments)
        self.tip = np.zeros(3)
        self.tip_velocity = np.zeros(3)  # of S_n's origin [m/s], same filter and clock
        self._x: np.ndarray | None = None  # curvature vectors and tip, as last seen
        self._dx = np.zeros(2 * self.n_segments + 3)
        self.t: float | None = None

    def update(self, t: float, frames: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Take the frames seen at time ``t`` [s]; return ``(q, qd)``.

        Frames that repeat a time (a motion capture slower than the loop) change nothing.
        """
        F = _check_frames(frames, self.n_segments)
        c = _curvatures(F)
        x = np.concatenate([c, F[-1, :3, 3]])
        if self.t is not None and t > self.t:
            dt = t - self.t
            raw = (x - self._x) / dt
            if self.cutoff_hz is None:
                self._dx = raw
            else:
                a = dt / (dt + 1.0 / (2 * math.pi * self.cutoff_hz))
                self._dx = self._dx + a * (raw - self._dx)
        self._x, self.t = x, t
        dc = self._dx[:-3]
        self.tip = x[-3:].copy()  # S_n's origin [m], as seen
        self.tip_velocity = self._dx[-3:].copy()
        self.q, self.dq = self.chart.from_curvature(c, dc, previous=self.q)
        return self.q.copy(), self.dq.copy()
