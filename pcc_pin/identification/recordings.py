"""The fit of :mod:`.fit` on recorded staircases: step experiments run elsewhere (on the rig,
through the valves and the motion capture), fitted here.

:func:`~pcc_pin.identification.fit.identify_from_steps` runs its experiments on a
:class:`~pcc_pin.sim.plant.Plant` and fits them; :func:`fit_recordings` is the second half
alone, for recordings of the same shape: per experiment, the configuration ``Q`` (N, 2n) in
``theta_xy`` at the samples ``t_k = k dt`` and the commanded moment ``T`` (N - 1, 2n) held
over each interval, for ``levels`` levels of ``steps`` intervals each (``N = levels * steps +
1``; the levels switch at multiples of ``steps``, where the fit differences one-sidedly).

The gain ``alpha_i`` multiplies ``T``: with ``T`` the moments of the pressures through unit
chamber gains (``ChamberLayout(..., alpha=1).moments(p)``), it is the chambers' gain in
N m/bar.
"""

from __future__ import annotations

import dataclasses
import time as _time
from collections.abc import Sequence

import numpy as np

from ..errors import InputError, ParameterError, ShapeError
from ..model.arm import SoftArm
from ..validation import per_segment, positive_number
from .experiments import Progress, _window
from .fit import _report, _Rows, _work_per_experiment
from .report import IdentificationResult

__all__ = ["fit_recordings"]


def fit_recordings(arm: SoftArm, recordings: Sequence[tuple[np.ndarray, np.ndarray]],
                   dt: float, steps: int, *, window: float = 0.1,
                   gain: float | Sequence[float] | None = None, confidence: float = 0.95,
                   segments: str = "each", amplitudes: np.ndarray | None = None,
                   progress: object = None) -> IdentificationResult:
    """``k_i``, ``beta_i`` and ``alpha_i`` from recorded staircases (module docstring).

    Args:
        arm: the model (lengths, masses, base, gravity; not its stiffness and damping).
        recordings: ``(Q, T)`` per experiment, ``Q`` (levels * steps + 1, 2n) [rad] in
            ``theta_xy``, ``T`` (levels * steps, 2n) [N m per unit gain].
        dt: sampling period [s]; steps: intervals per level (>= 4).
        window, gain, confidence, progress: as for
            :func:`~pcc_pin.identification.fit.identify_from_steps`.
        segments, amplitudes: what the experiments were (for the report only): ``"each"`` or
            ``"all"``, and the ``(n, m)`` step levels.

    Returns:
        An :class:`~pcc_pin.identification.report.IdentificationResult` (``.arm`` with the
        identified stiffness and damping, negative estimates clipped to 0).

    Raises:
        ShapeError: recordings of the wrong shapes; ParameterError: bad ``dt``, ``steps``,
            ``window``, ``confidence`` or ``gain``; InputError: no recordings, non-finite
            values.
    """
    start = _time.perf_counter()
    if not isinstance(arm, SoftArm):
        raise InputError(f"arm must be a SoftArm, got {type(arm).__name__}")
    dt = positive_number(dt, "dt")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 4:
        raise ParameterError(f"steps must be an integer >= 4 (intervals per level), got "
                             f"{steps!r}")
    w = _window(window, dt)
    if not 0 < float(confidence) < 1:
        raise ParameterError(f"confidence must be in (0, 1), got {confidence}")
    if not recordings:
        raise InputError("recordings: expected at least one (Q, T) experiment")
    n, nq = arm.n_segments, arm.nq
    fixed = None if gain is None else per_segment(gain, n, "gain", positive=True)
    checked = []
    for e, (Q, T) in enumerate(recordings):
        Q, T = np.asarray(Q, dtype=float), np.asarray(T, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != nq or (Q.shape[0] - 1) % steps or Q.shape[0] < steps + 1:
            raise ShapeError(f"recordings[{e}]: Q must have shape (levels * {steps} + 1, {nq}), "
                             f"got {Q.shape}")
        if T.shape != (Q.shape[0] - 1, nq):
            raise ShapeError(f"recordings[{e}]: T must have shape ({Q.shape[0] - 1}, {nq}), "
                             f"got {T.shape}")
        if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(T))):
            raise InputError(f"recordings[{e}]: Q and T must be finite")
        checked.append((Q, T))
    rows = _Rows(arm, steps, w, dt)
    levels = [(Q.shape[0] - 1) // steps for Q, _ in checked]
    bar = Progress(progress, sum(_work_per_experiment(m, steps) for m in levels))
    try:
        for Q, T in checked:
            rows.add(Q, T, bar)
    finally:
        bar.close()
    report = _report(rows, fixed, float(confidence))
    amps = np.zeros((n, 0)) if amplitudes is None else np.asarray(amplitudes, dtype=float)
    report = dataclasses.replace(
        report, n_samples=sum(Q.shape[0] for Q, _ in checked), n_experiments=len(checked),
        amplitudes=amps, segments=segments, duration=steps * dt, dt=dt, window=w * dt,
        simulated_time=0.0, wall_time=_time.perf_counter() - start)
    out = arm.replace(stiffness=np.maximum(report.k, 0.0), damping=np.maximum(report.beta, 0.0))
    return IdentificationResult(out, report)
