"""A tendon arm's actuation as the hardware loop sees it: segment moments -> motor angles.

The loop hands every tick's segment moments ``tau_a`` (nq,) [N m] to its actuation. For a
tendon arm they are turned into the generalised force ``tau = A(q) tau_a`` at the tick's
estimated ``q`` and allocated to motor angles by
:meth:`~pcc_pin.model.tendons.Transmission.allocate` (the closest reachable ``tau`` within
``|u_k| <= limits_k``, then the least ``||u||``). Unlike chambers, whose moments do not
depend on the posture, a tendon's moment arm and its stretch do: the allocation needs ``q``.

What the loop logs as the tick's command (its ``pressures`` column) are then the motor angles
[rad], and its ``tau_a`` the moments those angles give at ``q`` (tensions with slack,
:meth:`~pcc_pin.model.tendons.Transmission.tensions`, through
:meth:`~pcc_pin.model.tendons.TendonLayout.moments`).
"""

from __future__ import annotations

import numpy as np

from ...errors import ParameterError
from ...model.arm import SoftArm
from ...model.tendons import Transmission
from ...validation import as_vector
from ..valves.chambers import Allocation

__all__ = ["TendonDrive"]

_SAT_REL = 1e-9  # a segment is saturated when |error| > _SAT_REL * the largest moment


class TendonDrive:
    """Motors on the tendons of ``transmission`` driving ``arm`` (module docstring).

    Attributes:
        arm, transmission: as given.
        n_segments: the arm's segments; rows: entries of ``tau_a`` per segment.
        n_chambers: the loop's command channels, here the motors (the name the valves'
            backends and the log share).
        limits: ``|u_k| <= limits_k`` [rad]; p_min, p_max: ``-max(limits)``, ``max(limits)``
            (the symmetric range a backend accepts before the per-motor check).
    """

    def __init__(self, arm: SoftArm, transmission: Transmission) -> None:
        if transmission.layout.n_segments != arm.n_segments:
            raise ParameterError(f"the tendon layout has {transmission.layout.n_segments} "
                                 f"segments, the arm {arm.n_segments}")
        self.arm, self.transmission = arm, transmission
        self.n_segments = arm.n_segments
        self.rows = arm.layout.per_segment
        self.n_chambers = transmission.n_motors
        self.limits = transmission.limits.copy()
        self.p_max = float(self.limits.max())
        self.p_min = -self.p_max

    def __repr__(self) -> str:
        return (f"TendonDrive(n_segments={self.n_segments}, n_motors={self.n_chambers}, "
                f"limits_rad={self.limits.tolist()})")

    def moments(self, motors: object, q: object) -> np.ndarray:
        """The segment moments ``tau_a`` (nq,) [N m] of motor angles [rad] at ``q``:
        ``A(q) tau_a = A_T(q) f(q, u)`` (slack included)."""
        arm, tr = self.arm, self.transmission
        return tr.layout.moments(arm, q, tr.tensions(arm, q, motors))

    def allocate(self, tau_a: object, q: object) -> Allocation:
        """Motor angles [rad] for the segment moments ``tau_a`` (nq,) [N m] at ``q``
        (module docstring); ``achieved`` is :meth:`moments` of the answer, ``saturated``
        (n_segments,) where a segment's error exceeds ``1e-9`` of the largest moment."""
        arm, tr = self.arm, self.transmission
        t = as_vector(tau_a, arm.nq, "tau_a [N m]")
        q = as_vector(q, arm.nq, "q")
        A = arm.actuation_matrix(q)  # A(q), A_T(q) and the stretch: once per tick
        posture = tr.posture(arm, q)
        u = np.clip(tr.allocate(arm, q, A @ t, posture=posture).commands, -self.limits,
                    self.limits)
        achieved = tr.layout.moments(arm, q, tr.tensions(arm, q, u, posture=posture),
                                     matrices=(A, posture[0]))
        error = t - achieved
        seg = np.abs(error).reshape(self.n_segments, self.rows).max(axis=1)
        scale = max(float(np.abs(t).max()), float(np.abs(achieved).max()), 1e-300)
        return Allocation(pressures=u, saturated=seg > _SAT_REL * scale, achieved=achieved,
                          error=error)
