"""What a coordinate chart of a PCC segment provides: everything that depends on the coordinates.

A chart maps arm parameters to a Pinocchio model (whose map ``xi = m(q)`` the compiled
kernels evaluate, :mod:`pcc_pin.model.kernels`); it gives the stiffness and actuation blocks,
the conversions to and from the curvature vector (the estimator, the IK, the plots and the
logs all go through these), and the coordinate-specific parts of the controller (names, what
its gains mean). Nothing
outside :mod:`pcc_pin.model.charts` branches on the coordinates.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar, Literal

import numpy as np
import pinocchio as pin

from ...errors import ShapeError

Coordinates = Literal["phi_theta", "theta_xy"]


class Chart(ABC):
    """One coordinate set of a PCC segment, two coordinates per segment."""

    name: ClassVar[str]
    #: ``D(q)`` does not depend on ``q`` (a controller may compute it once).
    constant_damping: ClassVar[bool]
    #: The chart's number in :mod:`pcc_pin.model.kernels` (which evaluates its map).
    kernel_id: ClassVar[int]
    #: Velocity rows (Pinocchio ``nv``) and joints of the augmented robot per segment.
    dofs_per_segment: ClassVar[int]
    joints_per_segment: ClassVar[int]
    #: The two coordinates of segment ``i`` by name, as ``format`` templates (``{i}``: 1..n).
    coordinate_names: ClassVar[tuple[str, ...]]

    def names(self, n_segments: int) -> list[str]:
        """The coordinate names, e.g. ``["phi_1", "theta_1", ...]`` (``delta_L1`` after each
        pair of an extensible arm)."""
        return [f.format(i=i) for i in range(1, n_segments + 1) for f in self.coordinate_names]

    @abstractmethod
    def from_phi_theta_gains(self, kp: np.ndarray, kd: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """Gains (2n,) written for ``(phi, theta)`` (eq. 23's) as this chart's gains with the
        same feedback to first order about a bent state."""

    # -- the model ----------------------------------------------------------------------------
    @abstractmethod
    def build_model(self, lengths: Sequence[float], masses: Sequence[float],
                    base: np.ndarray, payload: float = 0.0,
                    polar: Sequence[float] | None = None) -> pin.Model:
        """The augmented rigid robot (gravity left at Pinocchio's default), with a point mass
        ``payload`` [kg] at the origin of ``S_n`` if it is not zero; ``polar`` [kg m^2] (n),
        for twisting segments, puts the inertia ``diag(0, 0, J_i)`` on each segment's last
        joint (the body of ``S_i``)."""

    def model_size(self, n_segments: int) -> tuple[int, int]:
        """``(nv, njoints)`` of the augmented robot of ``n_segments`` (universe included),
        known before it is built (``SoftArm`` checks its memory first)."""
        return self.dofs_per_segment * n_segments, self.joints_per_segment * n_segments + 1

    @abstractmethod
    def stiffness_blocks(self, k: list[float]) -> np.ndarray:
        """``K_i``, shape ``(n, 2, 2)`` [N m / rad]."""

    def actuation_blocks(self, q: np.ndarray) -> np.ndarray:
        """``A_i(q)``, shape ``(n, 2, 2)``: rows the coordinates, columns (x, y) of the
        segment moment in ``S_{i-1}`` (virtual work; ``kernels.impedance`` has the maths)."""
        from .. import kernels
        from ..engine import status_error

        q = _vec(q)
        if not q.size or q.size % 2:
            raise ShapeError(f"q must hold the bending pairs (2n,), got {q.size} numbers")
        out = np.empty((q.size // 2, 2, 2))
        code = kernels.e_actuation_blocks(self.kernel_id, q, out)
        if code:
            raise status_error(code, ("q",), q.size)
        return out

    def inertia_floor(self, masses: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Per-coordinate inertia [kg m^2] added to ``B``'s diagonal where the chart is
        singular, so that the forward dynamics stays defined (default: none)."""
        return np.zeros(2 * len(masses))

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


def _vec(x: object) -> np.ndarray:
    """``x`` as a contiguous float64 vector (the kernels check its size and finiteness)."""
    return np.array(x, dtype=np.float64).reshape(-1)  # a writable copy
