"""The two coordinate sets of a PCC segment and what differs between them.

- ``"phi_theta"``: the paper's ``(phi, theta)``; augmented robot = Table I's RRPRRRRPRR chain,
  built from URDF. ``K_i = diag(0, k)``, ``D_i = beta diag(theta^2, 1)`` (eq. 14).
- ``"theta_xy"``: the curvature vector ``theta (cos phi, sin phi)``; augmented robot =
  spherical-prismatic-spherical-prismatic-spherical, built in code. ``K_i = k I``,
  ``D_i = beta I``: the same energy and dissipation, with no singularity at ``theta = 0``.

A chart maps arm parameters to a Pinocchio model and ``q`` to an evaluation point (see
:class:`pcc_pin.model.augmented.PhiThetaPoint`), and gives the impedance and actuation blocks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
import pinocchio as pin

from ..augmented import PhiThetaBatch, PhiThetaPoint
from ..urdf import augmented_urdf

COORDINATES = ("phi_theta", "theta_xy")

#: From this many segments on, ``m`` and its derivatives are evaluated vectorised.
BATCH_FROM = 24


class Point(Protocol):
    """``m`` and its derivatives evaluated once at ``q`` (see ``PhiThetaPoint``)."""

    def xi(self) -> np.ndarray: ...
    def velocity(self, dq: list[float]) -> np.ndarray: ...
    def acceleration(self, dq: list[float], ddq: list[float]) -> np.ndarray: ...
    def rnea_inputs(self, dq: list[float], ddq: list[float]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    def pullback(self, f: np.ndarray) -> np.ndarray: ...
    def jacobian(self) -> np.ndarray: ...
    def jacobian_dot(self, dq: list[float]) -> np.ndarray: ...


class Chart(Protocol):
    name: str

    def build_model(self, lengths: Sequence[float], masses: Sequence[float],
                    base: np.ndarray) -> pin.Model: ...
    def point(self, q: list[float], lengths: list[float]) -> Point: ...
    def damping_blocks(self, q: list[float], beta: list[float]) -> np.ndarray: ...
    def stiffness_blocks(self, k: list[float]) -> np.ndarray: ...
    def actuation_blocks(self, q: list[float]) -> np.ndarray: ...


class PhiThetaChart:
    """The paper's coordinates ``q_i = (phi_i, theta_i)``."""

    name = "phi_theta"

    def build_model(self, lengths: Sequence[float], masses: Sequence[float],
                    base: np.ndarray) -> pin.Model:
        return pin.buildModelFromXML(augmented_urdf(lengths, masses, base))

    def point(self, q: list[float], lengths: list[float]) -> PhiThetaPoint | PhiThetaBatch:
        # Plain floats win while numpy's per-call overhead dominates (measured: up to ~20).
        return PhiThetaPoint(q, lengths) if len(q) < 2 * BATCH_FROM else PhiThetaBatch(q, lengths)

    def stiffness_blocks(self, k: list[float]) -> np.ndarray:
        """``K_i = diag(0, k_i)`` [N m / rad]: bending energy ``k theta^2 / 2``."""
        return np.array([[[0.0, 0.0], [0.0, ki]] for ki in k])

    def damping_blocks(self, q: list[float], beta: list[float]) -> np.ndarray:
        """``D_i = beta_i diag(theta_i^2, 1)`` [N m s / rad] (eq. 14)."""
        return np.array([[[b * q[2 * i + 1] ** 2, 0.0], [0.0, b]] for i, b in enumerate(beta)])

    def actuation_blocks(self, q: list[float]) -> np.ndarray:
        """``A_i`` by virtual work: rows (phi, theta), columns (x, y) of the moment in S_{i-1}.

        ``A_i = [[-cos(phi) sin(theta), -sin(phi) sin(theta)], [-sin(phi), cos(phi)]]``;
        eq. (15) as printed is its transpose. ``det A_i = -sin(theta_i)``.
        """
        out = []
        for i in range(len(q) // 2):
            c, s, st = math.cos(q[2 * i]), math.sin(q[2 * i]), math.sin(q[2 * i + 1])
            out.append([[-c * st, -s * st], [-s, c]])
        return np.array(out)


def get_chart(coordinates: str) -> Chart:
    """The chart called ``coordinates`` (one of :data:`COORDINATES`)."""
    if coordinates == "phi_theta":
        return PhiThetaChart()
    if coordinates == "theta_xy":
        from .theta_xy import ThetaXYChart  # the spherical model is built in code

        return ThetaXYChart()
    raise ValueError(f"coordinates must be one of {COORDINATES}, got {coordinates!r}")
