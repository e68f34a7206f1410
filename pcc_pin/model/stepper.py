"""The plant's implicit step from any state, without building an :class:`~.state.ArmState`."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, NonFiniteError

if TYPE_CHECKING:
    from .arm import SoftArm

#: External forces of a step: ``forces(q, qd, stage)`` (:class:`PlantStepper`).
Forces = Callable[[np.ndarray, np.ndarray, int], np.ndarray]
#: One attempted step: ``attempt(q, qd, h, forces=None) -> (q+, qd+, err, bend)``.
Attempt = Callable[..., tuple[np.ndarray, np.ndarray, float, float]]


class PlantStepper:
    """:meth:`~.state.ArmState.step` (RA34PW2, or another of ``kernels.plant.METHODS``:
    ``kernels.e_plant_jacobian``) of one arm from
    any ``(q, qd)``, on a work array kept between calls (a plant's steps need none of the
    state's other quantities), with optional external forces: ``forces(q, qd, stage)``, the
    external generalised force ``[Q | dQ/dq | dQ/dqd]`` at the step's start (stage 0; flat,
    ``nq + 2 nq^2``) and ``Q`` at its later stages (at :attr:`nodes`), whose Jacobians enter
    the step matrix as ``-dQ/dq``, ``-dQ/dqd`` (``Engine.plant_step``).

    Args:
        arm: the model (its own coordinates; ``PCCPlant``'s is in ``theta_xy``).
        method: the step's method, one of ``kernels.plant.METHODS`` (``"ra34pw2"``,
            ``"ros2"``: ``PCCPlant``'s ``method``).

    Raises:
        InputError: ``method`` not one of them.
    """

    def __init__(self, arm: SoftArm, method: str = "ra34pw2") -> None:
        e = arm._engine
        K = e.kernels
        if method not in K.METHODS:
            raise InputError(f"method must be one of {K.METHODS}, got {method!r}")
        self._e, self._W = e, e.new_work()
        self._views = e.views(self._W)
        self.method = K.METHODS.index(method)
        #: The times of the step's stages at which ``forces`` is called, fractions of the
        #: step (``kernels.plant.METHOD_NODES``).
        self.nodes = K.METHOD_NODES[self.method]
        #: The order ``p`` of the step's error estimate, ``err ~ h^p``.
        self.error_order = K.METHOD_ERROR_ORDER[self.method]

    def attempts(self, tau_a: object, tolerance: float = 0.0) -> Attempt:
        """``attempt(q, qd, h, forces=None)``: ``(q+, qd+, err, bend)`` after ``h`` [s] under
        ``tau_a`` from ``(q, qd)`` (:meth:`~.state.ArmState.step`; ``forces`` as above), for
        a plant's states (contiguous float64 ``(nq,)``, as it returns them): one argument
        check for all its calls (a plant's period); a state the kernels refuse (not finite,
        a length ``L_i + delta_L_i <= 0``), a failed solve or forces that fail so give
        ``(q, qd, inf, nan)``. With ``tolerance > 0`` [rad] the first attempt takes the
        inertial terms' derivatives and the later ones reuse them (``Engine.plant_step``'s
        ``reuse``) until one's ``err`` exceeds ``tolerance``: the next takes them afresh.

        Raises:
            ShapeError, NonFiniteError: ``tau_a`` of the wrong shape or not finite.
        """
        e = self._e
        W, views, zero, inputs, chart = self._W, self._views, e.zero, e.k_inputs, e.chart_id
        tau, plant_step, method = e.vector(tau_a, "tau_a"), e.plant_step, self.method
        fresh = [True]

        def attempt(q: np.ndarray, dq: np.ndarray, h: float, forces: Forces | None = None
                    ) -> tuple[np.ndarray, np.ndarray, float, float]:
            try:
                if inputs(chart, q, dq, zero, W):
                    return q, dq, math.inf, math.nan
                out = plant_step(q, dq, tau, h, W, views, forces, not fresh[0], method)
            except (NonFiniteError, np.linalg.LinAlgError, ValueError):
                fresh[0] = True
                return q, dq, math.inf, math.nan
            fresh[0] = not out[2] <= tolerance or out[2] == math.inf or tolerance <= 0.0
            return out
        return attempt
