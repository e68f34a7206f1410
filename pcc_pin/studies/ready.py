"""Ready studies: gain map, Monte Carlo over the model's error, random arms; a CSV and a PNG
each.

- :func:`gain_map`: the loop over a grid of gain multipliers of ``default_gains(arm,
  rate_hz)``: which cells the simulation keeps stable and how well they track, against the
  linearised sampled loop's prediction (``stability_margin`` = 1 drawn over the grid).
- :func:`monte_carlo`: the controller's model has k, beta and alpha off by up to ``spread``
  (uniform, per segment), the plant is the true arm: the distribution of tip RMS.
- :func:`robustness`: random arms of :class:`ArmRanges` (issue 10's), each on its own plant
  with its default gains.

Every ready study takes the backend arguments of :func:`run_study` (``client``,
``workers``, ``progress``) and returns a :class:`ReadyStudy`: its rows, and ``write(folder)``
for ``<name>.csv`` and ``<name>.png``. Runs get a wall-clock budget of
:func:`default_timeout` unless ``timeout`` says otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .grids import ArmRanges, gain_grid, monte_carlo_specs, robustness_specs
from .spec import ArmSpec, RunSpec
from .study import StudyResult, run_study

#: A run's default budget is TIMEOUT_BASE + TIMEOUT_PER_SECOND x its simulated duration [s]:
#: the loop runs 3-30x faster than real time on one core (4-segment PCC plant about 3x, the
#: 48-joint discretized arm about 4x), so this is 20-600x what a healthy run needs.
TIMEOUT_BASE, TIMEOUT_PER_SECOND = 60.0, 20.0
#: Where :func:`robustness`'s tip RMS starts by default [s] (after the bends' transients).
ROBUSTNESS_SETTLE = 3.0
#: Points per axis of the grid on which the gain map's stability boundary is computed.
CONTOUR_POINTS = 41


def default_timeout(duration: float) -> float:
    """The default wall-clock budget of a run of ``duration`` simulated seconds [s]."""
    return TIMEOUT_BASE + TIMEOUT_PER_SECOND * float(duration)


def scales(lo: float, hi: float, num: int) -> np.ndarray:
    """``num`` multipliers from ``lo`` to ``hi``, evenly spaced in log (both > 0)."""
    if not (0.0 < lo <= hi < math.inf) or isinstance(num, bool) or not isinstance(num, int) \
            or num < 1 or (num == 1 and lo != hi):
        raise InputError(f"a scale range must be 0 < lo <= hi and num >= 1 (1 only for lo = "
                         f"hi), got {lo}, {hi}, {num}")
    return np.geomspace(lo, hi, num)


@dataclass
class ReadyStudy:
    """A ready study's rows (``result``), what its figure needs (``data``) and its name."""

    name: str
    result: StudyResult
    title: str
    data: dict[str, Any] = field(default_factory=dict)

    def plot(self, path: str | Path) -> Path:
        """Write the study's PNG."""
        from . import figures

        return figures.PLOTS[self.name](self, Path(path))

    def write(self, folder: str | Path) -> tuple[Path, Path]:
        """``<folder>/<name>.csv`` and ``<folder>/<name>.png`` (the folder is created)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        return (self.result.to_csv(folder / f"{self.name}.csv"),
                self.plot(folder / f"{self.name}.png"))


def describe(arm: ArmSpec) -> str:
    """A short line on an arm: segments, length, k, beta, up or hanging."""
    def vals(name: str) -> str:
        v = sorted({float(f"{x:.3g}") for x in arm.per_segment(name)})
        return f"{v[0]:g}" if len(v) == 1 else f"{v[0]:g}-{v[-1]:g}"

    hanging = np.reshape(arm.base, (4, 4))[2, 2] < -0.5
    return (f"{arm.n_segments} x {vals('length')} m, k {vals('stiffness')} N m/rad, "
            f"beta {vals('damping')} N m s/rad, {'hanging' if hanging else 'upright'}")


def _arm_spec(arm: Any) -> ArmSpec:
    if isinstance(arm, ArmSpec):
        return arm
    if hasattr(arm, "stiffnesses"):
        return ArmSpec.from_arm(arm)
    raise InputError(f"arm must be a SoftArm or an ArmSpec, got {type(arm).__name__}")


def _base(arm: ArmSpec, rate_hz: float, plant: str, reference: str, duration: float,
          timeout: float | None, settle: float | None) -> RunSpec:
    return RunSpec(arm=arm, plant=plant, reference=reference, duration=duration,
                   rate_hz=rate_hz, settle=settle,
                   timeout=default_timeout(duration) if timeout is None else timeout)


def gain_map(arm: Any, kp_range: Sequence[float], kd_range: Sequence[float],
             rate_hz: float = 1000.0, *, plant: str = "pcc", reference: str = "lemniscate",
             duration: float = 10.0, settle: float | None = None,
             timeout: float | None = None, client: Any = None, workers: int | None = None,
             progress: Any = True) -> ReadyStudy:
    """Stability and tracking over a grid of gains: ``(a K_P0, b K_D0)`` for every ``a`` in
    ``kp_range`` and ``b`` in ``kd_range`` (multipliers), ``(K_P0, K_D0) = default_gains(arm,
    rate_hz)``, each run ``duration`` s of ``reference`` on ``plant`` (the true arm is the
    controller's model). The figure draws each cell's tip RMS, marks the cells the
    simulation did not keep stable, and draws where the linearised sampled loop's spectral
    radius ``stability_margin`` crosses 1 on a finer grid, with the default gains marked.

    ``data``: ``kp_scales``, ``kd_scales``, ``kp0``, ``kd0``, ``margin_kp``, ``margin_kd``,
    ``margin`` (the radius on the finer grid, rows kp).
    """
    from .control_api import margin_grid

    spec_arm = _arm_spec(arm)
    kp_s, kd_s = (np.asarray(r, float).ravel() for r in (kp_range, kd_range))
    if not (kp_s.size and kd_s.size and np.all(kp_s > 0) and np.all(kd_s > 0)):
        raise InputError("kp_range and kd_range must be non-empty multipliers > 0")
    base = _base(spec_arm, rate_hz, plant, reference, duration, timeout, settle)
    result = run_study(gain_grid(base, kp_s, kd_s), client=client, workers=workers,
                       progress=progress)
    model = spec_arm.build()
    from ..control import default_gains

    kp0, kd0 = default_gains(model, rate_hz)
    mkp, mkd = (np.geomspace(s.min() / 1.5, s.max() * 1.5, CONTOUR_POINTS) for s in (kp_s, kd_s))
    title = (f"Gain map: {describe(spec_arm)}; {plant} plant, {reference} {duration:g} s at "
             f"{rate_hz:g} Hz")
    return ReadyStudy("gain_map", result, title, dict(
        kp_scales=kp_s, kd_scales=kd_s, kp0=kp0, kd0=kd0, margin_kp=mkp, margin_kd=mkd,
        margin=margin_grid(model, rate_hz, mkp, mkd), rate_hz=rate_hz))


def monte_carlo(arm: Any, spread: float, n: int, *, seed: int = 0, rate_hz: float = 1000.0,
                plant: str = "pcc", reference: str = "lemniscate", duration: float = 10.0,
                settle: float | None = None, timeout: float | None = None,
                client: Any = None, workers: int | None = None,
                progress: Any = True) -> ReadyStudy:
    """Tracking under parameter uncertainty: the plant is the true ``arm``; the controller's
    model has k, beta and alpha off by independent factors uniform in ``[1 - spread,
    1 + spread]`` per segment (its default gains come from that model). Row 0 is the exact
    model (the nominal run), rows 1..n the draws (:func:`monte_carlo_specs`)."""
    spec_arm = _arm_spec(arm)
    base = _base(spec_arm, rate_hz, plant, reference, duration, timeout, settle)
    specs = [base.replace(label="nominal")] + monte_carlo_specs(base, n, spread, seed)
    result = run_study(specs, client=client, workers=workers, progress=progress)
    title = (f"Monte Carlo: model k, beta, alpha off by up to {100 * spread:g} %, {n} draws; "
             f"{describe(spec_arm)}; {plant} plant, {reference} {duration:g} s at "
             f"{rate_hz:g} Hz")
    return ReadyStudy("monte_carlo", result, title, dict(spread=float(spread)))


def robustness(ranges: ArmRanges | None = None, n: int = 16, *, seed: int = 0,
               rate_hz: float = 1000.0, plant: str = "pcc", reference: str = "bend",
               duration: float = 4.0, settle: float | None = ROBUSTNESS_SETTLE,
               timeout: float | None = None, client: Any = None, workers: int | None = None,
               progress: Any = True) -> ReadyStudy:
    """``n`` random arms of ``ranges`` (default :class:`ArmRanges`: issue 10's), each on its
    own ``plant`` with its default gains at ``rate_hz``, following ``reference`` (default
    "bend": random bends of 0.2-0.5 rad and a 0.1 rad oscillation); tip RMS over ``t >=
    settle`` in % of each arm's length."""
    ranges = ArmRanges() if ranges is None else ranges
    base = _base(ArmSpec(), rate_hz, plant, reference, duration, timeout, settle)
    result = run_study(robustness_specs(base, ranges, n, seed), client=client,
                       workers=workers, progress=progress)
    title = (f"Robustness: {n} random arms (n {ranges.segments[0]}-{ranges.segments[1]}, "
             f"L_i {ranges.length[0]:g}-{ranges.length[1]:g} m, k {ranges.stiffness[0]:g}-"
             f"{ranges.stiffness[1]:g} N m/rad, beta/k {ranges.damping_ratio[0]:g}-"
             f"{ranges.damping_ratio[1]:g} s), own {plant} plant, default gains, {reference} "
             f"{duration:g} s at {rate_hz:g} Hz")
    return ReadyStudy("robustness", result, title, dict(ranges=ranges))
