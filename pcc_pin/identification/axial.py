"""Axial stiffness, damping and gain of extensible segments from axial force steps.

The axial row of (16') for segment ``i`` (``theta_xy`` with ``delta_L``; ``docs/model.md``,
"Extensible segments") is

    [B qdd + C qd + G]_i,axial + ka_i delta_L_i + ba_i delta_L_i' = alpha_a,i f_cmd,i

with ``f_cmd`` the commanded axial force [N] and ``alpha_a`` its gain (1: an ideal force
source; a pressure-driven rig: the chambers' ``beta`` is already in the allocation). It is
the bending rows' equation with other rows, so the same integrated, window-weighted least
squares of :mod:`~pcc_pin.identification.fit` applies row by row: per segment, its axial rows
over all windows give ``(ka_i, ba_i, alpha_a,i)``. The inertial, Coriolis and gravity terms
come from the whole model (the bending stiffness does not enter the axial rows), so this
needs the arm's lengths and masses only.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ParameterError
from ..model.arm import SoftArm
from ..sim.plant import Plant
from .experiments import DEFAULT_AMPLITUDE_FACTORS, Progress, _check_plant, _timing, run_staircase
from .fit import (
    _bias_forces,
    _derivative,
    _integrated_rows,
    _model,
    _terms,
)
from .intervals import newey_west_lstsq

__all__ = ["AxialFit", "identify_axial"]


@dataclass(frozen=True)
class AxialFit:
    """What :func:`identify_axial` found, per segment (``(n,)`` arrays).

    Attributes:
        ka, ba, gain: axial stiffness [N/m], damping [N s/m], force gain [1].
        ka_se, ba_se, gain_se: their standard errors (Newey-West).
        arm: the arm given with ``axial_stiffness = ka``, ``axial_damping = ba`` (clipped
            at 0).
        forces: the step forces [N] per segment ``(n, m)``; wall_time [s].
    """

    ka: np.ndarray
    ba: np.ndarray
    gain: np.ndarray
    ka_se: np.ndarray
    ba_se: np.ndarray
    gain_se: np.ndarray
    arm: SoftArm
    forces: np.ndarray
    wall_time: float

    def __str__(self) -> str:
        rows = [f"segment {i + 1}: ka {self.ka[i]:.5g} +- {self.ka_se[i]:.2g} N/m, ba "
                f"{self.ba[i]:.4g} +- {self.ba_se[i]:.2g} N s/m, gain {self.gain[i]:.4g}"
                for i in range(self.ka.size)]
        return "\n".join(rows)


def _forces(forces: object, arm: SoftArm) -> np.ndarray:
    """``(n, m)`` step forces [N]: given (the same for every segment), or
    :data:`~pcc_pin.identification.experiments.DEFAULT_AMPLITUDE_FACTORS` times each
    segment's weight ``mu_i |g|``."""
    n = arm.n_segments
    if forces is None:
        g = float(np.linalg.norm(arm.gravity_vector))
        if not g > 0:
            raise ParameterError("forces must be given [N]: the arm has no gravity to scale "
                                 "the default steps by")
        return np.outer(arm.masses * g, DEFAULT_AMPLITUDE_FACTORS)
    f = np.atleast_1d(np.asarray(forces, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or not np.any(f != 0):
        raise ParameterError(f"forces must be a sequence of finite axial forces [N], not all "
                             f"zero, got {forces!r}")
    return np.tile(f, (n, 1))


def identify_axial(
    plant: Plant,
    arm: SoftArm,
    forces: Sequence[float] | float | None = None,
    duration: float = 1.0,
    dt: float = 1e-3,
    *,
    window: float = 0.1,
    progress: Callable[[int, int], object] | object | None = None,
) -> AxialFit:
    """Fit ``ka_i``, ``ba_i`` and the axial gain from steps of axial force (module docstring).

    Each segment in turn is held at the axial forces ``forces`` and then 0, ``duration``
    seconds each, from a reset, sampled every ``dt`` (``delta_L`` from the chord of the
    frames, no bending moment).

    Args:
        plant: any :class:`~pcc_pin.sim.plant.Plant` of an extensible arm (inputs
            ``(tx, ty, f)`` per segment).
        arm: the extensible model: lengths, masses, base and gravity are used, the axial
            stiffness and damping are what is identified.
        forces: step forces [N]; default 0.5, 1, 1.5 times each segment's weight.
        duration, dt, window: [s], as in :func:`~pcc_pin.identification.identify_from_steps`.
        progress: as there.

    Raises:
        InputError: ``arm`` not extensible (or not a SoftArm, a plant not a Plant).
        ParameterError: bad ``forces``, ``dt``, ``duration`` or ``window``.
    """
    start = _time.perf_counter()
    n = _check_plant(plant, arm)
    if not arm.extensible:
        raise InputError("identify_axial needs an extensible arm (SoftArm(..., "
                         "extensible=True)); identify_from_steps fits the bending")
    dt, steps, w = _timing(dt, duration, window)
    amps = _forces(forces, arm)
    lay = arm.layout
    fa = arm.replace(coordinates="theta_xy", stiffness=0.0, damping=0.0, axial_stiffness=0.0,
                     axial_damping=0.0)
    unit = fa.replace(stiffness=1.0, damping=1.0, axial_stiffness=1.0, axial_damping=1.0)
    K1 = unit.stiffness_matrix()
    bar = Progress(progress, n * (amps.shape[1] + 1) * steps * 3)
    ka, ba, gain, se = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, 3))
    try:
        for i in range(n):
            levels = []
            for a in (*amps[i], 0.0):
                tau = np.zeros(arm.nq)
                tau[lay.axial_index[i]] = a
                levels.append(tau)
            Q, T = run_staircase(plant, arm, levels, steps, dt, bar)
            Qd = _derivative(Q, dt, steps)
            y, Pk, Pb, Pa = _integrated_rows(
                _terms(Q, T, Qd, _bias_forces(fa, Q, Qd, bar), _model(fa, unit, Q, bar), K1),
                w, dt)
            r = lay.axial_index[i]
            x, cov, _ = newey_west_lstsq(np.stack([Pk[:, r], Pb[:, r], Pa[:, r]], axis=1),
                                         y[:, r], 1)
            ka[i], ba[i], gain[i] = x
            se[i] = np.sqrt(np.maximum(np.diag(cov), 0.0))
    finally:
        bar.close()
    out = arm.replace(axial_stiffness=np.maximum(ka, 0.0), axial_damping=np.maximum(ba, 0.0))
    return AxialFit(ka=ka, ba=ba, gain=gain, ka_se=se[:, 0], ba_se=se[:, 1], gain_se=se[:, 2],
                    arm=out, forces=amps, wall_time=_time.perf_counter() - start)
