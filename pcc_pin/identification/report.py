"""What an identification found: parameters, intervals, residuals (Sec. VII.B.1)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..model.arm import SoftArm

__all__ = ["EquationSetFit", "IdentificationReport", "IdentificationResult", "equation_set"]


@dataclass(frozen=True)
class EquationSetFit:
    """How well one set of equations is met by the identified parameters, per segment.

    Attributes:
        name: ``"integrated"`` (the fit) or ``"level ends"`` (the pointwise check).
        unit: unit of a row: ``"N m s"`` (weighted integral over a window) or ``"N m"``.
        rms: ``(n,)`` root mean square of the residual rows.
        r2: ``(n,)`` ``1 - sum(residual^2) / sum((alpha A tau_cmd)^2)`` over the rows: the
            share of the applied (generalised) moment the model accounts for.
        n_rows: rows per segment (two per window, or per level end).
    """

    name: str
    unit: str
    rms: np.ndarray
    r2: np.ndarray
    n_rows: int


@dataclass(frozen=True)
class IdentificationReport:
    """What :func:`~pcc_pin.identification.identify_from_steps` found.

    Attributes:
        k, beta, alpha: ``(n,)`` stiffness [N m/rad], damping [N m s/rad], gain [1].
        k_se, beta_se, alpha_se: ``(n,)`` standard errors (Newey-West covariance of the
            least squares; 0 for a fixed gain).
        k_disc, beta_disc, alpha_disc: ``(n,)`` bounds on the sampling's discretization
            error (the change when refitted at ``2 dt``).
        k_plant, beta_plant, alpha_plant: ``(n,)`` bounds on a simulated plant's integration
            error (the change from the run at ``max_step / 16``; 0 for other plants and for
            recordings).
        confidence: level of the intervals.
        k_ci, beta_ci, alpha_ci: ``(n, 2)`` intervals ``x -+ (t se + disc + plant)``, ``t``
            Student's quantile on the residual degrees of freedom.
        covariance: ``(n, 3, 3)`` covariance of ``(k_i, beta_i, alpha_i)``.
        fits: the equation sets (``integrated``: the fit; ``level ends``: the check).
        gain_fixed: the gain was given, not fitted.
        n_samples: frames recorded over all experiments.
        n_experiments: step experiments run (one ``reset`` each).
        amplitudes: ``(n, m)`` step moments used per segment [N m].
        axes: directions of the moments, unit ``(x, y)`` in ``S_{i-1}``.
        segments: ``"each"`` or ``"all"`` (see :func:`identify_from_steps`).
        duration, dt, window: level duration, sampling period, window length [s].
        simulated_time, wall_time: plant time stepped and time taken [s].
    """

    k: np.ndarray
    beta: np.ndarray
    alpha: np.ndarray
    k_se: np.ndarray
    beta_se: np.ndarray
    alpha_se: np.ndarray
    k_disc: np.ndarray
    beta_disc: np.ndarray
    alpha_disc: np.ndarray
    k_plant: np.ndarray
    beta_plant: np.ndarray
    alpha_plant: np.ndarray
    confidence: float
    k_ci: np.ndarray
    beta_ci: np.ndarray
    alpha_ci: np.ndarray
    covariance: np.ndarray = field(repr=False)
    fits: tuple[EquationSetFit, ...] = ()
    gain_fixed: bool = False
    n_samples: int = 0
    n_experiments: int = 0
    amplitudes: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    axes: tuple[tuple[float, float], ...] = ()
    segments: str = "each"
    duration: float = 0.0
    dt: float = 0.0
    window: float = 0.0
    simulated_time: float = 0.0
    wall_time: float = 0.0

    def fit(self, name: str) -> EquationSetFit:
        """The equation set called ``name`` (``"integrated"`` or ``"level ends"``)."""
        for f in self.fits:
            if f.name == name:
                return f
        raise InputError(f"no equation set {name!r}; have {[f.name for f in self.fits]}")

    def __str__(self) -> str:
        pm = f"+-{100 * self.confidence:g}%"
        head = (f"{'seg':>3} | {'k [N m/rad]':>11} {pm:>9} | {'beta [N m s/rad]':>16} "
                f"{pm:>9} | {'alpha':>7} {pm:>9}")
        lines = ["PCC identification from step responses (Sec. VII.B.1)", head,
                 "-" * len(head)]

        def half(ci: np.ndarray) -> np.ndarray:
            return 0.5 * (ci[:, 1] - ci[:, 0])

        hk, hb, ha = half(self.k_ci), half(self.beta_ci), half(self.alpha_ci)
        for i in range(self.k.size):
            a = f"{'(fixed)':>9}" if self.gain_fixed else f"{ha[i]:>9.2g}"
            lines.append(f"{i + 1:>3} | {self.k[i]:>11.4g} {hk[i]:>9.2g} | {self.beta[i]:>16.4g}"
                         f" {hb[i]:>9.2g} | {self.alpha[i]:>7.4g} {a}")
        lines.append("")
        for f in self.fits:
            rms = ", ".join(f"{x:.2g}" for x in f.rms)
            r2 = ", ".join(f"{x:.4f}" for x in f.r2)
            lines.append(f"{f.name + ' equations':>21}: {f.n_rows} rows/segment, "
                         f"RMS residual [{f.unit}] {rms}; R^2 {r2}")
        who = "one segment at a time" if self.segments == "each" else "all segments at once"
        lines.append(f"{self.n_experiments} experiments ({who}, {self.amplitudes.shape[1]} "
                     f"levels + release, {self.duration:g} s each), "
                     f"{self.n_samples} samples at dt = {self.dt:g} s, windows of "
                     f"{self.window:g} s; {self.simulated_time:.1f} s simulated in "
                     f"{self.wall_time:.1f} s")
        return "\n".join(lines)


@dataclass(frozen=True)
class IdentificationResult:
    """The identified arm and how it was found.

    Attributes:
        arm: the model with the identified stiffness and damping (negative estimates clipped
            to 0), in the coordinates of the arm it started from.
        report: the :class:`IdentificationReport` (``print`` it for a table).
    """

    arm: SoftArm
    report: IdentificationReport

    def __str__(self) -> str:
        return str(self.report)


def _r2(residual: np.ndarray, actuation: np.ndarray) -> float:
    den = float(actuation @ actuation)
    return 1.0 - float(residual @ residual) / den if den > 0 else float("nan")


def equation_set(name: str, unit: str, res: Sequence[np.ndarray],
                  act: Sequence[np.ndarray]) -> EquationSetFit:
    return EquationSetFit(
        name=name, unit=unit, rms=np.array([math.sqrt(float(np.mean(r * r))) for r in res]),
        r2=np.array([_r2(r, a) for r, a in zip(res, act)]), n_rows=int(res[0].size))
