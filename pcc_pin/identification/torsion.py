"""Torsional stiffness and damping of twisting segments from the twist's response to bending
steps.

The twist row of (16') for segment ``i`` (``theta_xy`` with ``psi``; ``docs/model.md``,
"Twisting segments") is

    [B qdd + C qd + G]_i,psi + kt_i psi_i + bt_i psi_i' = [A tau_cmd]_i,psi

where the right-hand side is the work of the segment's own moment on its twist (``A``'s psi
row, ``(R_i e_z)_{x,y}``; the chambers have no torsional input). A segment bent in its
moment's plane is not twisted by it (the moment is normal to the tip's axis): the twist comes
from bends out of that plane, so the experiment bends neighbouring segments about different
axes at once (segment ``j`` about x for even ``j``, y for odd), and gravity, hanging or
upright, adds the rest. The window-weighted, integrated least squares of
:mod:`~pcc_pin.identification.fit` applies to these rows (the bending impedance does not
enter them): per segment, ``(kt_i, bt_i)`` with 95 % intervals.

Intervals. Three terms: 1.96 Newey-West standard errors; the sampling's discretisation, the
change on a refit at every other sample (``2 dt``; at 1 ms the error's order in ``dt`` is
1.5-2, not yet the asymptotic 2, so a third of the change fell short); and, on a simulated
plant (one with a ``max_step`` [s]), its own integration error, the change when the
experiment is run again at ``max_step / 16`` (:func:`~.experiments.run_refined`; the finer
run's estimate is returned): the plant halves its steps in the transients (local error
``<= 1e-5`` rad), so a smaller refinement may not reach below those steps (one draw: the
same ``bt`` bias at 1 and 0.25 ms, a quarter of it at 62.5 us). The last two are
:func:`~.intervals.bias_bounds`, shared with the bending fit.

Measured on the exact twisting PCC plant without the last two terms: errors up to 2.9x the
intervals; with the plant at ``max_step`` 1 -> 0.25 ms at fixed ``dt`` the ``bt`` bias fell
7-10x on the preset (the plant's integration error) and, on another draw, with the sampling
``dt`` 1 -> 0.5 -> 0.25 ms at a converged plant the ``kt`` bias fell 2.9x, then 4.2x (the
sampling's; orders 1.5, 2.1). The rows themselves are exact (both biases go to zero). With
them, 27 random draws (2-4 segments, hanging or upright, both coordinate sets, the preset
included): every estimate inside its interval (at most 0.95 of it, errors <= 0.75 %),
intervals <= 2.1 %. The plant runs twice: 2-11 s per identification (loaded machine).
On ``DiscretizedArm`` the lumped model's psi row is not the link chain's (the moment does
work on every link's twist axis, not the tip's), and the fit is a model fit: ``twist_stiffness
= 20`` per joint (3.3 N m/rad in series) gave ``kt`` 2.6-6.2 N m/rad. The psi estimate
is the frames' swing-twist split (:mod:`pcc_pin.control.estimation`).
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ParameterError
from ..model.arm import SoftArm
from ..sim.plant import Plant
from .experiments import (
    DEFAULT_AMPLITUDE_FACTORS,
    Progress,
    _check_plant,
    _timing,
    run_refined,
    run_staircase,
)
from .fit import (
    _bias_forces,
    _derivative,
    _integrated_rows,
    _model,
    _terms,
)
from .intervals import bias_bounds, newey_west_lstsq

__all__ = ["TorsionFit", "identify_torsion"]

@dataclass(frozen=True)
class TorsionFit:
    """What :func:`identify_torsion` found, per segment (``(n,)`` arrays).

    Attributes:
        kt, bt: torsional stiffness [N m/rad] and damping [N m s/rad].
        kt_ci, bt_ci: half-widths of their 95 % intervals: 1.96 Newey-West standard errors
            plus the sampling's discretisation (a refit at ``2 dt``) plus a simulated plant's
            integration error (the run at ``max_step / 16``; module docstring).
        arm: the arm given with ``torsional_stiffness = kt``, ``torsional_damping = bt``
            (clipped at 0).
        twist: the largest twist seen per segment [rad]; wall_time [s].
    """

    kt: np.ndarray
    bt: np.ndarray
    kt_ci: np.ndarray
    bt_ci: np.ndarray
    arm: SoftArm
    twist: np.ndarray
    wall_time: float

    def __str__(self) -> str:
        return "\n".join(
            f"segment {i + 1}: kt {self.kt[i]:.5g} +- {self.kt_ci[i]:.2g} N m/rad, bt "
            f"{self.bt[i]:.4g} +- {self.bt_ci[i]:.2g} N m s/rad (95 %; twist up to "
            f"{np.degrees(self.twist[i]):.2g} deg)" for i in range(self.kt.size))


def identify_torsion(
    plant: Plant,
    arm: SoftArm,
    amplitudes: Sequence[float] | None = None,
    duration: float = 1.0,
    dt: float = 1e-3,
    *,
    window: float = 0.1,
    progress: Callable[[int, int], object] | object | None = None,
) -> TorsionFit:
    """Fit ``kt_i``, ``bt_i`` from the twist under bending steps (module docstring).

    One staircase: all segments at once, segment ``j`` held at ``amplitudes`` times its
    ``mu_j |g| L_j`` about x (``j`` even) or y (odd), then released, ``duration`` seconds
    each, sampled every ``dt``; moments act as the plant's actuator delivers them (gain 1).
    A plant with a ``max_step`` attribute (a simulation) runs the staircase twice, the second
    time at ``max_step / 16`` (restored afterwards), for its integration error.

    Args:
        plant: any :class:`~pcc_pin.sim.plant.Plant` (a twisting one).
        arm: the twisting model (``twist=True``): lengths, masses, polar inertias, base and
            gravity are used, its torsion is what is identified.
        amplitudes: step factors (default 0.5, 1, 1.5).
        duration, dt, window, progress: as in :func:`~.fit.identify_from_steps`.

    Raises:
        InputError: ``arm`` does not twist (or is not a SoftArm, a plant not a Plant).
        ParameterError: bad ``amplitudes``, ``dt``, ``duration`` or ``window``; no twist
            seen (nothing to fit).
    """
    start = _time.perf_counter()
    _check_plant(plant, arm)
    if not arm.twist:
        raise InputError("identify_torsion needs a twisting arm (SoftArm(..., twist=True))")
    dt, steps, w = _timing(dt, duration, window)
    f = np.asarray(DEFAULT_AMPLITUDE_FACTORS if amplitudes is None else amplitudes, float)
    if f.ndim != 1 or not f.size or not np.all(np.isfinite(f)) or not np.any(f != 0):
        raise ParameterError(f"amplitudes must be finite step factors, not all zero, got "
                             f"{amplitudes!r}")
    lay = arm.layout
    g = float(np.linalg.norm(arm.gravity_vector)) or 9.81
    scale = arm.masses * g * arm.lengths
    levels = []
    for a in (*f, 0.0):
        tau = np.zeros(arm.nq)
        tau[lay.bend_index[0::2][0::2]] = a * scale[0::2]  # x moments on even segments
        tau[lay.bend_index[1::2][1::2]] = a * scale[1::2]  # y moments on odd ones
        levels.append(tau)
    fa = arm.replace(coordinates="theta_xy", torsional_stiffness=0.0, torsional_damping=0.0)
    unit = fa.replace(torsional_stiffness=1.0, torsional_damping=1.0)
    bar = Progress(progress, len(levels) * steps * 10)
    try:
        (Q, T), coarse = run_refined(
            plant, lambda: run_staircase(plant, fa, levels, steps, dt, bar))
        x, se = _solve(fa, unit, Q, T, steps, w, dt, bar)
        # the sampling's discretisation: the refit at every other sample
        x2, _ = _solve(fa, unit, Q[::2], T[::2], steps // 2, w // 2, 2 * dt, bar)
        xc = None if coarse is None else _solve(fa, unit, *coarse, steps, w, dt, bar)[0]
    finally:
        bar.close()
    twist = np.abs(Q[:, lay.twist_index]).max(axis=0)
    if not twist.max() > 0:
        raise ParameterError("no twist seen under the steps: nothing to fit kt, bt from")
    half = 1.96 * se + sum(bias_bounds(x, x2, xc))
    kt, bt = x[:, 0], x[:, 1]
    out = arm.replace(torsional_stiffness=np.maximum(kt, 0.0),
                      torsional_damping=np.maximum(bt, 0.0))
    return TorsionFit(kt=kt, bt=bt, kt_ci=half[:, 0], bt_ci=half[:, 1], arm=out, twist=twist,
                      wall_time=_time.perf_counter() - start)


def _solve(fa: SoftArm, unit: SoftArm, Q: np.ndarray, T: np.ndarray, steps: int, w: int,
           dt: float, bar: Progress) -> tuple[np.ndarray, np.ndarray]:
    """``(kt, bt)`` per segment ``(n, 2)`` and their standard errors from the twist rows of
    the integrated (16') (gain 1: ``y - Phi_alpha = kt Phi_k + bt Phi_beta``)."""
    Qd = _derivative(Q, dt, steps)
    y, Pk, Pb, Pa = _integrated_rows(
        _terms(Q, T, Qd, _bias_forces(fa, Q, Qd, bar), _model(fa, unit, Q, bar),
               unit.stiffness_matrix()), w, dt)
    idx = fa.layout.twist_index
    x, se = np.zeros((idx.size, 2)), np.zeros((idx.size, 2))
    for i, r in enumerate(idx):
        x[i], cov, _ = newey_west_lstsq(np.stack([Pk[:, r], Pb[:, r]], axis=1),
                                        y[:, r] - Pa[:, r], 1)
        se[i] = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return x, se
