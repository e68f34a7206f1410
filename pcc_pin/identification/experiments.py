"""The step experiments of an identification: staircases of held moments on any plant.

Each experiment resets the plant and holds the moments ``a_1, ..., a_m`` and then 0 (the
release), ``steps`` samples each, recording the configuration from the frames (eqs. 19-20, in
``theta_xy``) and the moment held over every interval. Only the
:class:`~pcc_pin.sim.plant.Plant` protocol is used (``reset``, ``apply``, ``step``,
``frames``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np

from ..control.estimation import estimate_configuration
from ..errors import DivergenceError, InputError, ParameterError, ShapeError
from ..model.arm import SoftArm
from ..sim.plant import Plant
from ..validation import positive_number

__all__ = ["AXES", "DEFAULT_AMPLITUDE_FACTORS", "MAX_BEND", "Progress", "amplitudes_for",
           "REFINE", "parse_axes", "refinable", "run_refined", "run_staircase", "schedule"]

#: Default step amplitudes, as multiples of each segment's gravity moment ``mu_i |g| L_i``
#: [N m] (0.16 N m for the Sec. VII arm, 0.61 N m for Sec. VI's): for both arms (``k`` about
#: 3-4 ``mu |g| L``) they bend the actuated segment by about 0.1-0.5 rad hanging, more upright.
DEFAULT_AMPLITUDE_FACTORS = (0.5, 1.0, 1.5)

#: A simulated plant's step is divided by this for the run that measures its integration
#: error (:func:`run_refined`): below the steps its error control halves to in the transients
#: (a refinement that stays above them changes nothing there: 1 ms and 0.25 ms gave the same
#: biased torsional damping, 62.5 us a quarter of it).
REFINE = 16

#: Directions of the moment in ``S_{i-1}``'s x-y plane, by name (unit vectors).
AXES: dict[str, tuple[float, float]] = {
    "x": (1.0, 0.0), "y": (0.0, 1.0), "-x": (-1.0, 0.0), "-y": (0.0, -1.0),
    "xy": (math.sqrt(0.5), math.sqrt(0.5)), "-xy": (-math.sqrt(0.5), -math.sqrt(0.5))}

#: A segment bent beyond this [rad] stops the run: the estimator (eqs. 19-20) is exact only
#: below pi, where the rotation's logarithm wraps.
MAX_BEND = 0.9 * math.pi


def parse_axes(axes: object) -> tuple[tuple[float, float], ...]:
    """Unit ``(x, y)`` directions from names of :data:`AXES` or pairs."""
    if isinstance(axes, str):
        axes = (axes,)
    try:
        items = list(axes)  # type: ignore[call-overload]
    except TypeError as exc:
        raise InputError(f"axes must be a sequence of {sorted(AXES)} or (x, y) pairs, "
                         f"got {axes!r}") from exc
    out = []
    for a in items:
        if isinstance(a, str):
            if a not in AXES:
                raise InputError(f"axes: unknown axis {a!r}; known: {sorted(AXES)}")
            out.append(AXES[a])
            continue
        try:
            v = np.asarray(a, dtype=float)
        except (TypeError, ValueError):
            v = np.zeros(0)
        if v.shape != (2,) or not np.all(np.isfinite(v)) or not np.hypot(*v) > 0:
            raise InputError(f"axes: each axis must be a name in {sorted(AXES)} or a nonzero "
                             f"(x, y) pair, got {a!r}")
        v = v / np.hypot(*v)
        out.append((float(v[0]), float(v[1])))
    if not out:
        raise InputError("axes must name at least one direction")
    return tuple(out)


def amplitudes_for(amplitudes: object, arm: SoftArm) -> np.ndarray:
    """``(n, m)`` step moments [N m] per segment."""
    n = arm.n_segments
    if amplitudes is None:
        g = float(np.linalg.norm(arm.gravity_vector))
        if g > 0:
            scale = arm.masses * g * arm.lengths
        elif np.all(arm.stiffnesses > 0):
            scale = arm.stiffnesses / 3.0  # k ~ 3 mu g L on both of the paper's arms
        else:
            raise ParameterError("amplitudes must be given: the arm has neither gravity nor "
                                 "stiffness to scale the default steps by")
        return np.outer(scale, DEFAULT_AMPLITUDE_FACTORS)
    try:
        a = np.asarray(amplitudes, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"amplitudes must be moments [N m], got {amplitudes!r}") from exc
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim != 1 or a.size == 0:
        raise ShapeError(f"amplitudes must be a non-empty sequence of moments [N m], "
                         f"got shape {a.shape}")
    if not np.all(np.isfinite(a)) or not np.any(a != 0):
        raise ParameterError(f"amplitudes must be finite and not all zero, got {a.tolist()}")
    return np.tile(a, (n, 1))


class Progress:
    """Report work done to a callable ``f(done, total)``, a tqdm-like bar, or nothing."""

    def __init__(self, progress: object, total: int) -> None:
        self.total, self.done = total, 0
        self._bar: object | None = None
        self._fn: Callable[[int, int], object] | None = None
        self._own = False
        if progress is True:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc="identification", unit="step",
                             mininterval=0.5, leave=False)
            self._own = True
        elif progress is None or progress is False:
            pass
        elif hasattr(progress, "update"):
            self._bar = progress
            if getattr(progress, "total", 0) is None:
                progress.total = total  # type: ignore[attr-defined]
        elif callable(progress):
            self._fn = progress
        else:
            raise InputError(f"progress must be None, True, a callable f(done, total) or a "
                             f"tqdm bar, got {progress!r}")

    def add(self, k: int) -> None:
        if k <= 0:
            return
        self.done += k
        if self._bar is not None:
            self._bar.update(k)  # type: ignore[attr-defined]
        elif self._fn is not None:
            self._fn(self.done, self.total)

    def close(self) -> None:
        if self._own:
            self._bar.close()  # type: ignore[union-attr]


def schedule(amps: np.ndarray, axes: Sequence[tuple[float, float]], segments: str,
              n: int) -> list[list[np.ndarray]]:
    """Experiments, each a staircase of held moments ``a_1, .., a_m, 0`` (one reset each)."""
    groups = [[i] for i in range(n)] if segments == "each" else [list(range(n))]
    out = []
    for group in groups:
        for ax in axes:
            levels = []
            for j in range(amps.shape[1]):
                tau = np.zeros(2 * n)
                for i in group:
                    tau[2 * i: 2 * i + 2] = amps[i, j] * np.asarray(ax)
                levels.append(tau)
            levels.append(np.zeros(2 * n))
            out.append(levels)
    return out


def run_staircase(plant: Plant, arm: SoftArm, levels: list[np.ndarray], steps: int, dt: float,
         bar: Progress) -> tuple[np.ndarray, np.ndarray]:
    """Reset, hold each level for ``steps`` steps: ``q`` at every sample ``(N, nq)`` (in
    ``theta_xy``, with ``delta_L`` from the chord when ``arm`` is extensible) and the input
    held over every interval ``(N - 1, nq)``."""
    plant.reset()
    frames = plant.frames()
    arm.check_base(frames[0], "the plant")
    lengths = arm.lengths if arm.extensible else None
    Q = np.empty((len(levels) * steps + 1, arm.nq))
    Q[0] = estimate_configuration(frames, "theta_xy", lengths=lengths, twist=arm.twist)
    # a twisting model's levels have a (zero) entry per psi: a plant without it takes pairs
    pairs = arm.twist and not getattr(getattr(plant, "arm", None), "twist", False)
    k = 1
    for tau in levels:
        plant.apply(arm.layout.bending(tau) if pairs else tau.copy())
        for _ in range(steps):
            plant.step(dt)
            Q[k] = estimate_configuration(plant.frames(), "theta_xy", lengths=lengths,
                                          twist=arm.twist)
            k += 1
        bend = np.linalg.norm(arm.layout.pairs(Q[k - steps: k]), axis=-1).max()
        if not bend < MAX_BEND:
            raise DivergenceError(
                f"a segment bent by {bend:.2f} rad (> {MAX_BEND:.2f}) under the moments "
                f"{np.round(tau, 4).tolist()} N m: the estimate is no longer unique; "
                "give smaller amplitudes")
        bar.add(steps)
    T = np.repeat(np.asarray(levels), steps, axis=0)
    return Q, T


_R = TypeVar("_R")


def refinable(plant: object) -> bool:
    """``plant`` is a simulation whose integration step can be refined (a float
    ``max_step`` [s] > 0)."""
    h = getattr(plant, "max_step", None)
    return isinstance(h, float) and h > 0


def run_refined(plant: object, experiments: Callable[[], _R]) -> tuple[_R, _R | None]:
    """``(fine, coarse)``: what ``experiments()`` returns run on ``plant`` as it is
    (``coarse``) and again with its ``max_step`` divided by :data:`REFINE` (``fine``; restored
    afterwards, whatever happens); ``(experiments(), None)`` for a plant without one.

    An estimate from the runs has, on top of its sampling and noise errors, the plant's own
    integration error; ``|x(fine) - x(coarse)|`` bounds that of ``x(coarse)`` and, for a
    method of order ``p >= 1``, exceeds that of ``x(fine)`` (the one to report) by
    ``16^p - 1`` times: the identifications add it to their intervals.
    """
    coarse = experiments()
    if not refinable(plant):
        return coarse, None
    h = plant.max_step  # type: ignore[attr-defined]
    plant.max_step = h / REFINE  # type: ignore[attr-defined]
    try:
        return experiments(), coarse
    finally:
        plant.max_step = h  # type: ignore[attr-defined]


def _timing(dt: object, duration: object, window: object) -> tuple[float, int, int]:
    """``(dt [s], steps per level, window in samples)``, checked (``w`` a multiple of 4: the
    windows hop by ``w/2``, the ``2 dt`` refit's by ``w/4``)."""
    dt = positive_number(dt, "dt")
    steps = int(round(positive_number(duration, "duration") / dt))
    if steps < 4:
        raise ParameterError(f"duration must hold at least 4 steps of dt = {dt:g} s, "
                             f"got {duration:g} s")
    return dt, steps, _window(window, dt)


def _window(window: object, dt: float) -> int:
    """The window [s] in samples of ``dt`` [s], a multiple of 4 (at least 4), checked."""
    w = 4 * int(round(positive_number(window, "window") / (4 * dt)))
    if w < 4:
        raise ParameterError(f"window must span at least 4 samples of dt = {dt:g} s, "
                             f"got {window:g} s")
    return w


def _check_options(confidence: object, segments: object) -> float:
    """The step fits' ``confidence`` (in (0, 1)) and ``segments`` ("each" or "all"),
    checked."""
    confidence = float(confidence)  # type: ignore[arg-type]
    if not 0 < confidence < 1:
        raise ParameterError(f"confidence must be in (0, 1), got {confidence}")
    if segments not in ("each", "all"):
        raise InputError(f"segments must be 'each' or 'all', got {segments!r}")
    return confidence


def _check_plant(plant: object, arm: object) -> int:
    """The number of segments, after checking ``plant`` and ``arm`` fit together."""
    if not isinstance(arm, SoftArm):
        raise InputError(f"arm must be a SoftArm, got {type(arm).__name__}")
    if not isinstance(plant, Plant):
        raise InputError("plant must meet the Plant protocol (reset, frames, apply, step, "
                         f"n_segments, time), got {type(plant).__name__}")
    if plant.n_segments != arm.n_segments:
        raise ShapeError(f"plant has {plant.n_segments} segments but arm has "
                         f"{arm.n_segments}: identify with an arm of the plant's segment count")
    return arm.n_segments
