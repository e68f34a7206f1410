"""A tip payload from step responses, on an arm whose impedance is known.

A point mass ``m_p`` [kg] at ``S_n``'s origin enters (16') linearly: with ``B_1, C_1, G_1``
the terms of a unit payload (an arm with ``payload = 1`` minus the same arm with none; the
point-mass model is linear in each mass),

    B_0 qdd + C_0 qd + G_0 + m_p (B_1 qdd + C_1 qd + G_1) + K q + D qd = alpha A tau_cmd.

Under the window weights of :mod:`~pcc_pin.identification.fit` (integrated, no accelerations)
every window gives one row per coordinate, ``m_p y_1 = k Phi_k + beta Phi_beta + alpha
Phi_alpha - y_0``, with ``y_0``, ``y_1`` the integrated inertial, Coriolis and gravity terms
of the arm without payload and of the unit payload, and ``k, beta, alpha`` the arm's (its
stiffness and damping, e.g. from :func:`~pcc_pin.identification.identify_from_steps` before
the payload was attached, and the actuator gain). One unknown, one linear least-squares
problem over all segments' rows, with the Newey-West interval of the fit.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..model.arm import SoftArm
from ..sim.plant import Plant
from ..validation import per_segment
from .experiments import (
    Progress,
    _check_options,
    _check_plant,
    _timing,
    amplitudes_for,
    parse_axes,
    run_staircase,
    schedule,
)
from .fit import (
    _bias_forces,
    _derivative,
    _integrated_rows,
    _model,
    _terms,
)
from .intervals import newey_west_lstsq

__all__ = ["PayloadFit", "identify_payload"]


@dataclass(frozen=True)
class PayloadFit:
    """What :func:`identify_payload` found.

    Attributes:
        payload: the estimate ``m_p`` [kg].
        se: its standard error [kg] (Newey-West).
        ci: ``(lo, hi)`` [kg] at ``confidence``.
        confidence: the level of ``ci``.
        arm: the arm given, with ``payload`` set to the estimate (clipped at 0).
        rows: equations used; wall_time: [s].
    """

    payload: float
    se: float
    ci: tuple[float, float]
    confidence: float
    arm: SoftArm
    rows: int
    wall_time: float

    def __str__(self) -> str:
        return (f"payload {self.payload:.5g} kg +- {self.payload - self.ci[0]:.2g} kg "
                f"({100 * self.confidence:g} %, {self.rows} equations)")


def identify_payload(
    plant: Plant,
    arm: SoftArm,
    amplitudes: Sequence[float] | float | None = None,
    axes: Sequence[str | Sequence[float]] | str = ("xy",),
    duration: float = 1.0,
    dt: float = 1e-3,
    *,
    segments: str = "each",
    gain: float | Sequence[float] = 1.0,
    window: float = 0.1,
    confidence: float = 0.95,
    progress: Callable[[int, int], object] | object | None = None,
) -> PayloadFit:
    """Fit the tip payload ``m_p`` [kg] of ``plant`` from moment steps (module docstring).

    The experiments are :func:`~pcc_pin.identification.identify_from_steps`' (staircases of
    ``amplitudes`` along ``axes``, ``duration`` [s] per level, sampled every ``dt`` [s]).

    Args:
        plant: any :class:`~pcc_pin.sim.plant.Plant` (``reset``, ``apply``, ``step``,
            ``frames``, ``n_segments``).
        arm: the model: lengths, masses, base, gravity, stiffness and damping known
            (inextensible segments); its own ``payload`` is ignored (it is what is fitted).
        gain: the actuator gain ``alpha_i`` (a number or ``n`` numbers, > 0; 1.0: an ideal
            moment source such as the simulated arms).
        window, confidence, segments, progress: as in ``identify_from_steps``.

    Raises:
        InputError, ShapeError, ParameterError: as ``identify_from_steps`` (an extensible arm
        is refused: the staircases hold bending moments only).
    """
    start = _time.perf_counter()
    n = _check_plant(plant, arm)
    if arm.extensible:
        raise InputError("identify_payload needs an inextensible arm (the staircases hold "
                         "bending moments only)")
    dt, steps, w = _timing(dt, duration, window)
    confidence = _check_options(confidence, segments)
    alpha = per_segment(gain, n, "gain", positive=True)
    plan = schedule(amplitudes_for(amplitudes, arm), parse_axes(axes), segments, n)
    a0 = arm.replace(coordinates="theta_xy", payload=0.0, stiffness=0.0, damping=0.0)
    a1 = a0.replace(payload=1.0)
    unit = a0.replace(stiffness=1.0, damping=1.0)
    K1 = unit.stiffness_matrix()
    impedance = [np.repeat(x, 2) for x in (arm.stiffnesses, arm.dampings, alpha)]
    lhs, rhs = [], []
    bar = Progress(progress, len(plan) * (len(plan[0]) * steps * 4))
    try:
        for levels in plan:
            Q, T = run_staircase(plant, arm, levels, steps, dt, bar)
            Qd = _derivative(Q, dt, steps)
            y = []
            for fa in (a0, a1):
                m = _model(fa, unit, Q, bar)
                y.append(_integrated_rows(_terms(Q, T, Qd, _bias_forces(fa, Q, Qd, bar), m,
                                                 K1), w, dt))
            (y0, Pk, Pb, Pa), y1 = y[0], y[1][0]
            lhs.append(y1 - y0)
            rhs.append(impedance[0] * Pk + impedance[1] * Pb + impedance[2] * Pa - y0)
    finally:
        bar.close()
    from scipy import stats

    X, Y = np.concatenate(lhs), np.concatenate(rhs)
    x, cov, r = newey_west_lstsq(X.reshape(-1, 1), Y.ravel(), 2 * n)
    se = float(np.sqrt(max(cov[0, 0], 0.0)))
    tq = float(stats.t.ppf(0.5 + confidence / 2, max(1, r.size - 1)))
    mp = float(x[0])
    return PayloadFit(payload=mp, se=se, ci=(mp - tq * se, mp + tq * se),
                      confidence=confidence, arm=arm.replace(payload=max(mp, 0.0)),
                      rows=int(r.size), wall_time=_time.perf_counter() - start)
