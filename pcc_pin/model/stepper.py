"""The plant's implicit step from any state, without building an :class:`~.state.ArmState`."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .arm import SoftArm


class PlantStepper:
    """:meth:`~.state.ArmState.step` (ROS2, ``kernels.e_plant_jacobian``) of one arm from
    any ``(q, qd)``, on a work array kept between calls (a plant's steps need none of the
    state's other quantities), with optional external forces.

    Args:
        arm: the model (its own coordinates; ``PCCPlant``'s is in ``theta_xy``).
    """

    def __init__(self, arm: SoftArm) -> None:
        e = arm._engine
        self._e, self._W = e, e.new_work()
        self._views = e.views(self._W)

    def step(self, q: object, dq: object, tau_a: object, h: float,
             forces: Callable[[np.ndarray, np.ndarray, int], np.ndarray] | None = None
             ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """``(q+, qd+, err, bend)`` after ``h`` [s] under ``tau_a`` from ``(q, qd)``
        (:meth:`~.state.ArmState.step`). ``forces(q, qd, stage)``: the external generalised
        force ``[Q | dQ/dq | dQ/dqd]`` at the step's start (stage 0; flat, ``nq + 2 nq^2``)
        and ``Q`` at its second stage (1), whose Jacobians enter the step matrix as
        ``-dQ/dq``, ``-dQ/dqd`` (``Engine.plant_step``).

        Raises:
            ShapeError, NonFiniteError, ParameterError: a state or moment of the wrong shape,
                not finite, or a length ``L_i + delta_L_i <= 0``.
        """
        e = self._e
        q, dq = e.vector(q, "q"), e.vector(dq, "dq")
        e.inputs(self._W, q, dq, e.zero)
        return e.plant_step(q, dq, e.vector(tau_a, "tau_a"), float(h), self._W, self._views,
                            forces)

    def run(self, q: object, dq: object, tau_a: object, h: float, n: int, tolerance: float
            ) -> tuple[np.ndarray, np.ndarray, int]:
        """Up to ``n`` free steps of ``h`` [s] (:meth:`step` without forces) while each
        one's error estimate is within ``tolerance`` [rad] and no segment bends past 2 pi:
        ``(q, qd, steps taken)``, the state after the last one taken (a plant redoes the
        next one its own way; none if ``(q, qd)`` is not a state). One argument check for
        all of them.

        Raises:
            ShapeError, NonFiniteError: ``tau_a`` of the wrong shape or not finite.
        """
        e = self._e
        W, views, zero, inputs = self._W, self._views, e.zero, e.k_inputs
        try:
            q, dq = e.vector(q, "q"), e.vector(dq, "dq")
            e.inputs(W, q, dq, zero)
        except ValueError:  # a length <= 0 or a bad state: the plant's own way decides
            return q, dq, 0  # type: ignore[return-value]
        tau = e.vector(tau_a, "tau_a")
        for k in range(n):
            # the previous step's result: contiguous and finite, only a length may fail
            if k and inputs(e.chart_id, q, dq, zero, W):
                return q, dq, k
            q1, v1, err, bend = e.plant_step(q, dq, tau, h, W, views)
            if not (err <= tolerance and bend < 2 * math.pi):
                return q, dq, k
            q, dq = q1, v1
        return q, dq, n
