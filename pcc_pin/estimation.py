"""State estimation from motion capture (eqs. 19-20, robust form of MODEL.md).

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

from .errors import NonFiniteError, ShapeError

TWO_PI = 2 * math.pi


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


def curvature_from_frames(frames: Sequence[np.ndarray], n_segments: int | None = None) -> np.ndarray:
    """``[theta_x1, theta_y1, ...]`` from the ``n+1`` world frames."""
    F = _check_frames(frames, n_segments)
    out = np.empty(2 * (F.shape[0] - 1))
    for i in range(F.shape[0] - 1):
        R = F[i, :3, :3].T @ F[i + 1, :3, :3]
        w = pin.log3(R)
        out[2 * i], out[2 * i + 1] = w[1], -w[0]
    return out


def nearest_representative(phi: float, theta: float, ref_phi: float, ref_theta: float
                           ) -> tuple[float, float]:
    """Of the shape's equal names ``(phi + 2 pi k, theta)`` and ``(phi + pi + 2 pi k, -theta)``,
    the one nearest ``(ref_phi, ref_theta)``, weighting the phi distance by theta^2 (phi means
    less the straighter the segment)."""
    p1 = phi + TWO_PI * math.floor((ref_phi - phi) / TWO_PI + 0.5)
    p2 = phi + math.pi
    p2 += TWO_PI * math.floor((ref_phi - p2) / TWO_PI + 0.5)
    w = max(abs(theta), abs(ref_theta)) ** 2
    d1 = (theta - ref_theta) ** 2 + w * (p1 - ref_phi) ** 2
    d2 = (theta + ref_theta) ** 2 + w * (p2 - ref_phi) ** 2
    return (p1, theta) if d1 <= d2 else (p2, -theta)


def xy_to_phi_theta(c: np.ndarray, previous: np.ndarray | None = None,
                    straight_below: float = 1e-9) -> np.ndarray:
    """``(phi, theta)`` of curvature vectors ``c``, continuous with ``previous`` if given.

    A segment straighter than ``straight_below`` [rad] keeps its previous phi (0 without one).
    """
    q = np.empty_like(c)
    for i in range(c.size // 2):
        tx, ty = c[2 * i], c[2 * i + 1]
        theta = math.hypot(tx, ty)
        prev_phi = 0.0 if previous is None else float(previous[2 * i])
        if theta < straight_below:
            q[2 * i], q[2 * i + 1] = prev_phi, 0.0
            continue
        phi = math.atan2(ty, tx)
        if previous is not None:
            phi, theta = nearest_representative(phi, theta, prev_phi, float(previous[2 * i + 1]))
        q[2 * i], q[2 * i + 1] = phi, theta
    return q


def estimate_configuration(frames: Sequence[np.ndarray], coordinates: str = "phi_theta",
                           previous: np.ndarray | None = None) -> np.ndarray:
    """``q`` (2n,) from the ``n+1`` world frames ``S_0..S_n``.

    In ``phi_theta`` with ``previous``, the representative nearest it is returned (no jumps of
    pi or 2 pi in phi as theta passes 0); without, theta is in [0, pi) and phi in (-pi, pi].
    """
    c = curvature_from_frames(frames)
    if coordinates == "theta_xy":
        return c
    return xy_to_phi_theta(c, previous)


class ConfigurationEstimator:
    """``q`` and ``qd`` from successive motion-capture frames.

    Velocity: finite differences of successive estimates through a first-order low-pass
    filter (cutoff ``cutoff_hz``). Chosen over a Kalman filter because the differences of
    motion capture at 100 Hz-1 kHz are already good and the filter has one obvious knob; set
    ``cutoff_hz=None`` for raw differences (noise-free simulation).
    """

    def __init__(self, n_segments: int, coordinates: str = "phi_theta",
                 cutoff_hz: float | None = None) -> None:
        self.n_segments = n_segments
        self.coordinates = coordinates
        self.cutoff_hz = cutoff_hz
        self.reset()

    def reset(self) -> None:
        self.q: np.ndarray | None = None
        self.dq = np.zeros(2 * self.n_segments)
        self.t: float | None = None

    def update(self, t: float, frames: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Take the frames seen at time ``t`` [s]; return ``(q, qd)``."""
        c = curvature_from_frames(frames, self.n_segments)
        q = c if self.coordinates == "theta_xy" else xy_to_phi_theta(c, self.q)
        if self.q is not None and self.t is not None and t > self.t:
            dt = t - self.t
            raw = (q - self.q) / dt
            if self.cutoff_hz is None:
                self.dq = raw
            else:
                a = dt / (dt + 1.0 / (2 * math.pi * self.cutoff_hz))
                self.dq = self.dq + a * (raw - self.dq)
        self.q, self.t = q, t
        return q.copy(), self.dq.copy()
