"""The plant's implicit step from any state, without building an :class:`~.state.ArmState`."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import InputError, NonFiniteError

if TYPE_CHECKING:
    from .arm import SoftArm
    from .engine import Engine

#: External forces of a step: ``forces(q, qd, stage)`` (:class:`PlantStepper`).
Forces = Callable[[np.ndarray, np.ndarray, int], np.ndarray]
#: One attempted step: ``attempt(q, qd, h, forces=None) -> (q+, qd+, err, bend)``.
Attempt = Callable[..., tuple[np.ndarray, np.ndarray, float, float]]
#: The stages of one step from the state the work array holds: ``stages(q, qd, h, forces,
#: reuse, carry) -> (q+, qd+, err, bend)`` (:meth:`PlantStepper.step`; ``carry`` the
#: stepper's, ``kernels.carry_size``).
Stages = Callable[[np.ndarray, np.ndarray, float, Forces | None, bool, np.ndarray],
                  tuple[np.ndarray, np.ndarray, float, float]]


class PlantStepper:
    """:meth:`~.state.ArmState.step` (RA34PW2, or another of ``kernels.plant.METHODS``:
    ``kernels.e_plant_jacobian``) of one arm from
    any ``(q, qd)``, on the work array of its arm's engine (``kernels.plant_work``: the
    step's start and stage points, the step matrix, the stages; every stepper of the engine
    writes it within each step before it reads it, as it does the engine's Pinocchio
    ``Data``) and a carry of its own kept between calls (``kernels.carry_size``: the moments,
    the inertial derivatives a later step may reuse; so many plants of one arm, a vector
    environment's, keep ~0.6 kB each in the caches, not ~10.5 kB), with optional external
    forces: ``forces(q, qd, stage)``, the
    external generalised force ``[Q | dQ/dq | dQ/dqd]`` at the step's start (stage 0; flat,
    ``nq + 2 nq^2``) and ``Q`` at its later stages (at :attr:`nodes`), whose Jacobians enter
    the step matrix as ``-dQ/dq``, ``-dQ/dqd``.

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
        self._e = e
        self.method = K.METHODS.index(method)
        #: The times of the step's stages at which ``forces`` is called, fractions of the
        #: step (``kernels.plant.METHOD_NODES``).
        self.nodes = K.METHOD_NODES[self.method]
        #: The order ``p`` of the step's error estimate, ``err ~ h^p``.
        self.error_order = K.METHOD_ERROR_ORDER[self.method]
        if e.plant_work is None:
            e.plant_work = K.plant_work(e.chart_id, e.template, e.P, e.n, e.d)
        self._PW = e.plant_work
        self._carry = np.zeros(K.carry_size(e.m))
        self._tau = self._carry[: e.m]
        #: ``[fresh]``: whether the next attempt with ``carry`` takes the derivatives afresh.
        self._fresh = [True]
        stages = e.plant_stages.get(self.method)
        if stages is None:  # one per engine and method: its bindings stay in the caches
            stages = e.plant_stages[self.method] = _bind(e, self.method)
        self._stages = stages

    def step(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, h: float,
             forces: Forces | None = None, reuse: bool = False
             ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """``(q+, qd+, err, bend)``: one step of ``h`` [s] under ``tau`` (contiguous float64
        ``(nq,)``) from ``(q, qd)`` (checked: the kernels' status errors; ``forces`` as
        above; ``reuse``: the inertial derivatives of the last step taken without it,
        ``kernels.e_plant_reuse``; :meth:`attempts` with ``carry`` takes them afresh after it); a
        stage's point that is not a state gives ``err = inf``.

        Raises:
            ShapeError, NonFiniteError, ParameterError: ``q``, ``qd`` or ``tau`` of the wrong
                shape or not finite, a length ``L_i + delta_L_i <= 0``.
        """
        e = self._e
        self._tau[:] = tau
        e.check(e.kernels.k_plant_start(e.chart_id, q, dq, self._PW, self._carry), ("q", "dq"),
                (q, dq))
        self._fresh[0] = True  # the work array's derivatives are no attempts' from here on
        return self._stages(q, dq, h, forces, reuse, self._carry)

    def attempts(self, tau_a: object, tolerance: float = 0.0, carry: bool = False) -> Attempt:
        """``attempt(q, qd, h, forces=None)``: ``(q+, qd+, err, bend)`` after ``h`` [s] under
        ``tau_a`` from ``(q, qd)`` (:meth:`~.state.ArmState.step`; ``forces`` as above), for
        a plant's states (contiguous float64 ``(nq,)``, as it returns them): one argument
        check for all its calls (a plant's period); a state the kernels refuse (not finite,
        a length ``L_i + delta_L_i <= 0``), a failed solve or forces that fail so give
        ``(q, qd, inf, nan)``. With ``tolerance > 0`` [rad] the first attempt takes the
        inertial terms' derivatives and the later ones reuse them (:meth:`step`'s
        ``reuse``) until one's ``err`` exceeds ``tolerance``: the next takes them afresh.
        With ``carry`` the first attempt goes on from the last attempts built with it (it
        reuses their derivatives if the last one's ``err`` was within ``tolerance``, and
        :meth:`forget` drops them); without, it takes them afresh, and so does the first
        attempt with ``carry`` after these.

        Raises:
            ShapeError, NonFiniteError: ``tau_a`` of the wrong shape or not finite.
        """
        e = self._e
        self._tau[:] = e.vector(tau_a, "tau_a")
        start, chart, PW, stages = e.kernels.k_plant_start, e.chart_id, self._PW, self._stages
        kept = self._carry
        inf, nan, always = math.inf, math.nan, tolerance <= 0.0
        fresh = always or (self._fresh[0] if carry else True)
        self._fresh[0] = True  # carried only from attempts built with carry (below)
        cell = self._fresh if carry else [True]

        def attempt(q: np.ndarray, dq: np.ndarray, h: float, forces: Forces | None = None
                    ) -> tuple[np.ndarray, np.ndarray, float, float]:
            nonlocal fresh
            try:
                if start(chart, q, dq, PW, kept):
                    return q, dq, inf, nan
                out = stages(q, dq, h, forces, not fresh, kept)
            except (NonFiniteError, np.linalg.LinAlgError, ValueError):
                fresh = cell[0] = True
                return q, dq, inf, nan
            err = out[2]
            fresh = cell[0] = always or not err <= tolerance or err == inf
            return out
        return attempt

    def forget(self) -> None:
        """The next attempt of :meth:`attempts` with ``carry`` takes the inertial derivatives
        afresh (a state, load or model set from outside)."""
        self._fresh[0] = True


def _bind(e: Engine, method: int) -> Stages:
    """The stages of a step (:data:`Stages`) of ``method`` (an index of
    ``kernels.plant.METHODS``) on ``e``'s shared work array, with everything they read bound
    once: the Pinocchio passes at the start's ``(xi, v, 0)`` (views of the work array's
    ``W``) and at each later stage's point (of ``W1``; the point itself in the buffer's
    ``Y``), the kernels between them (``Engine``'s flat views of ``Data``)."""
    K, PW, m = e.kernels, e.plant_work, e.m
    o = K.work_offsets(e.chart_id, e.n, e.d)
    xi, v, a = e.views(PW[o[K.START]: o[K.POINT]])
    xi1, v1, a1 = e.views(PW[o[K.POINT]: o[K.PARAMS]])
    o_y = o[K.BUFFER] + K.PLANT_Y * m * m
    model, data, check = e.model, e.data, e.check
    rnea, jacobians = pin.rnea, pin.computeJointJacobians
    derivatives = pin.computeRNEADerivatives
    first, reused, later = K.e_plant_jacobian, K.e_plant_reuse, K.e_plant_next
    chart, n_stages = e.chart_id, K.METHOD_STAGES[method]
    f, J1, Rq1, Rv1, MT1, none = e.tau, e.J1, e.Rq1, e.Rv1, e.MT1, e.none
    Yq, Yv = PW[o_y: o_y + m], PW[o_y + m: o_y + 2 * m]
    names, later_stages = ("q", "dq", "", "tau_a"), range(1, n_stages)
    inf, nan, empty, size, m2 = math.inf, math.nan, np.empty, 2 * m + 2, 2 * m

    def stages(q: np.ndarray, dq: np.ndarray, h: float, forces: Forces | None,
               reuse: bool, carry: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
        e.stamp += 1  # data.J and the placements are the step's from here on
        ext = none if forces is None else forces(q, dq, 0)
        if reuse:
            rnea(model, data, xi, v, a)
            jacobians(model, data, xi)
            st = reused(chart, method, h, f, J1, PW, ext)
        else:
            derivatives(model, data, xi, v, a)
            st = first(chart, method, h, f, Rq1, Rv1, MT1, PW, carry, ext)
        if st:
            if st > 0:
                check(st, names, (q, dq, None, carry[:m]))
            return Yq.copy(), Yv.copy(), inf, nan  # a stage's point is not a state
        out = empty(size)
        for i in later_stages:
            rnea(model, data, xi1, v1, a1)  # its result: data.tau, the view f
            jacobians(model, data, xi1)
            if forces is not None:
                ext = forces(Yq, Yv, i)
            if later(chart, method, i, h, f, J1, PW, ext, out):
                return Yq.copy(), Yv.copy(), inf, nan
        return out[:m], out[m: m2], out.item(m2), out.item(m2 + 1)
    return stages
