"""The one place a study touches the control layer's gain rules and stability check.

``pcc_pin.control.default_gains(arm, rate_hz)`` gives the gains a run uses when its spec
names none; ``stability_margin`` (the spectral radius of the linearised sampled loop: below 1
stable) and ``gain_margin`` (the factor by which the gains may grow before it reaches 1) are
the predicted figures the simulated ones are compared with.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control import default_gains
from ..control.stability import LoopModel
from ..validation import as_vector


@dataclass(frozen=True)
class ControlFigures:
    """Gains used (2n,) [N m/rad], [N m s/rad]; the spectral radius of the sampled loop with
    them on the controller's model (``stability_margin``, below 1 stable) and their gain
    margin there (``gain_margin``, above 1 stable); and their gain margin on the true arm
    (the same linearisation of the plant's PCC parameters: what the controller cannot know)."""

    kp: np.ndarray
    kd: np.ndarray
    stability_margin: float
    gain_margin: float
    true_gain_margin: float


def gains(arm: Any, rate_hz: float, kp: Sequence[float] | None = None,
          kd: Sequence[float] | None = None, kp_scale: float = 1.0,
          kd_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The gains of a run: given ones (one number: the same for every coordinate) or
    ``default_gains(arm, rate_hz)`` where None, times the scales."""
    dkp, dkd = default_gains(arm, rate_hz) if kp is None or kd is None else (None, None)
    kp_v = np.asarray(dkp, float) if kp is None else _vector(kp, arm.nq, "kp")
    kd_v = np.asarray(dkd, float) if kd is None else _vector(kd, arm.nq, "kd")
    return kp_v * kp_scale, kd_v * kd_scale


def control_figures(model: Any, truth: Any, rate_hz: float, kp: np.ndarray,
                    kd: np.ndarray) -> ControlFigures:
    """The predicted figures of gains ``kp, kd`` on the controller's ``model`` and on the true
    arm ``truth`` (its chart may differ: the gains are read in the model's)."""
    lm = LoopModel(model, rate_hz)
    true_lm = lm if truth is model else LoopModel(truth.with_coordinates(model.coordinates),
                                                  rate_hz)
    return ControlFigures(kp, kd, lm.margin(kp, kd), lm.stable_scale(kp, kd),
                          true_lm.stable_scale(kp, kd))


def margin_grid(arm: Any, rate_hz: float, kp_scales: Sequence[float],
                kd_scales: Sequence[float]) -> np.ndarray:
    """``stability_margin`` of ``(a kp0, b kd0)`` for every ``a`` in ``kp_scales`` (rows) and
    ``b`` in ``kd_scales`` (columns), ``(kp0, kd0) = default_gains(arm, rate_hz)``: the
    spectral radius the gain map's contour at 1 is drawn from (one :class:`LoopModel`; about
    a millisecond a point at four segments)."""
    kp0, kd0 = default_gains(arm, rate_hz)
    lm = LoopModel(arm, rate_hz)
    return np.array([[lm.margin(a * kp0, b * kd0) for b in kd_scales] for a in kp_scales])


def _vector(v: Sequence[float], n: int, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).ravel()
    return np.repeat(a, n) if a.size == 1 else as_vector(a, n, name)

