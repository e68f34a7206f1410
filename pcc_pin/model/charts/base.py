"""What a coordinate chart of a PCC segment provides: everything that depends on the coordinates.

A chart maps arm parameters to a Pinocchio model and ``q`` to an evaluation point of the map
``xi = m(q)``; it gives the impedance and actuation blocks, the conversions to and from the
curvature vector (the estimator, the IK, the plots and the logs all go through these), and
the coordinate-specific parts of the controller (names, what its gains mean). Nothing
outside :mod:`pcc_pin.model.charts` branches on the coordinates.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar, Literal, Protocol

import numpy as np
import pinocchio as pin

Coordinates = Literal["phi_theta", "theta_xy"]

#: From this many segments on, ``m`` and its derivatives are evaluated vectorised, and
#: ``Jm^T X Jm`` is formed block by block (measured: dense products win below).
BATCH_FROM = 24


class Point(Protocol):
    """``m`` and its derivatives evaluated once at ``q`` (plain lists in, arrays out)."""

    def xi(self) -> np.ndarray: ...
    def velocity(self, dq: list[float]) -> np.ndarray: ...
    def acceleration(self, dq: list[float], ddq: list[float]) -> np.ndarray: ...
    def rnea_inputs(self, dq: list[float], ddq: list[float]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    def pullback(self, f: np.ndarray) -> np.ndarray: ...
    def jacobian(self) -> np.ndarray: ...
    def jacobian_dot(self, dq: list[float]) -> np.ndarray: ...
    def jacobian_blocks(self) -> np.ndarray: ...
    def jacobian_dot_blocks(self, dq: list[float]) -> np.ndarray: ...


class Chart(ABC):
    """One coordinate set of a PCC segment, two coordinates per segment."""

    name: ClassVar[str]
    #: ``D(q)`` does not depend on ``q`` (a controller may compute it once).
    constant_damping: ClassVar[bool]

    # -- the model ----------------------------------------------------------------------------
    @abstractmethod
    def build_model(self, lengths: Sequence[float], masses: Sequence[float],
                    base: np.ndarray) -> pin.Model:
        """The augmented rigid robot (gravity left at Pinocchio's default)."""

    @abstractmethod
    def point(self, q: list[float], lengths: list[float]) -> Point:
        """``m`` and its derivatives at ``q``."""

    @abstractmethod
    def stiffness_blocks(self, k: list[float]) -> np.ndarray:
        """``K_i``, shape ``(n, 2, 2)`` [N m / rad]."""

    @abstractmethod
    def damping_blocks(self, q: list[float], beta: list[float]) -> np.ndarray:
        """``D_i(q)``, shape ``(n, 2, 2)`` [N m s / rad]."""

    @abstractmethod
    def actuation_blocks(self, q: list[float]) -> np.ndarray:
        """``A_i(q)``, shape ``(n, 2, 2)``: rows the coordinates, columns (x, y) of the
        segment moment in ``S_{i-1}``."""

    def regularize_mass_matrix(self, B: np.ndarray, masses: np.ndarray,  # noqa: B027
                               lengths: np.ndarray) -> None:
        """Make ``B`` invertible in place where the chart is singular (default: nothing)."""

    # -- conversions --------------------------------------------------------------------------
    @abstractmethod
    def to_curvature(self, q: np.ndarray, dq: np.ndarray | None = None,
                     ddq: np.ndarray | None = None) -> np.ndarray | tuple[np.ndarray, ...]:
        """Curvature vectors ``[theta_x1, theta_y1, ...]`` of ``q`` (with rates if given)."""

    @abstractmethod
    def from_curvature(self, c: np.ndarray, dc: np.ndarray | None = None,
                       ddc: np.ndarray | None = None, previous: np.ndarray | None = None
                       ) -> np.ndarray | tuple[np.ndarray, ...]:
        """``q`` (with rates if given) of curvature vectors ``c``, continuous with
        ``previous`` (a ``q`` of this chart) where the chart has several names for a shape;
        rates regularised for online use near its singularities."""

    # -- control ------------------------------------------------------------------------------
    def align(self, q: np.ndarray, dq: np.ndarray, reference: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """``(q, dq)`` under the name nearest ``reference`` (default: one name per shape)."""
        return q, dq

    @abstractmethod
    def curvature_gains(self, kp: np.ndarray, kd: np.ndarray, stiffness: np.ndarray,
                        c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """PD gains ``kp, kd`` (2n,) given in this chart, as curvature-vector gain blocks
        ``(Kp_i, Kd_i)``, each ``(n, 2, 2)``, at the curvature vectors ``c`` (2n,): the
        controller acting with ``K_i c_d + Kp_i (c_d - c) + Kd_i (c_d' - c')`` is, to first
        order in the error, (17)'s ``K q_d + K_P (q_d - q) + K_D (q_d' - q')`` in this
        chart (``stiffness``: the segments' ``k_i``, in ``K``)."""

    def difference(self, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """``q - reference`` per coordinate (angles that wind are wrapped)."""
        return np.asarray(q, float) - np.asarray(reference, float)
