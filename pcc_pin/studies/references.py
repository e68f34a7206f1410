"""The references a run spec names, built inside the task for the controller's model."""

from __future__ import annotations

import importlib
import math
from typing import Any

import numpy as np

from ..control.trajectories import Reference, lemniscate_for, posture_reference
from ..control.trajectories import blend as trajectory_blend
from ..errors import InputError

#: The "bend" reference: bends drawn in [BEND_LOW, BEND_HIGH] rad, reached over BEND_BLEND s,
#: then oscillating by BEND_AMPLITUDE rad with period BEND_PERIOD s (issue 10's robustness
#: study's configuration reference).
BEND_LOW, BEND_HIGH, BEND_BLEND, BEND_AMPLITUDE, BEND_PERIOD = 0.2, 0.5, 1.5, 0.1, 2.0


def build_reference(name: str, arm: Any, rng: np.random.Generator) -> Reference:
    """The reference ``name`` (see :attr:`RunSpec.reference`) for the model ``arm``; "bend"
    draws its ``2 n`` numbers (bends, then directions) from ``rng``."""
    n = arm.n_segments
    if name == "posture":
        coordinates = arm.coordinates

        def posture(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return posture_reference(t, n, coordinates)

        return posture
    if name == "lemniscate":
        return lemniscate_for(arm)
    if name == "bend":
        theta = rng.uniform(BEND_LOW, BEND_HIGH, n)
        phi = rng.uniform(-math.pi, math.pi, n)
        return bend_reference(arm, np.column_stack([theta * np.cos(phi),
                                                    theta * np.sin(phi)]).ravel())
    module, _, func = name.partition(":")
    try:
        factory = getattr(importlib.import_module(module), func)
    except (ImportError, AttributeError) as exc:
        raise InputError(f"reference {name!r} does not import here: {exc}") from exc
    return factory(arm)


def bend_reference(arm: Any, target: np.ndarray, blend: float = BEND_BLEND,
                   amp: float = BEND_AMPLITUDE, period: float = BEND_PERIOD) -> Reference:
    """From straight to the curvature vectors ``target`` (2n,) [rad] (quintic over ``blend``
    s: :func:`~pcc_pin.control.trajectories.blend`), each segment's bend oscillating by
    ``amp sin(2 pi t / period)`` along its direction; handed out in the arm's coordinates
    (continuous names)."""
    target = np.asarray(target, dtype=float)
    theta = np.hypot(target[0::2], target[1::2])
    er = np.column_stack([target[0::2] / theta, target[1::2] / theta]).ravel()
    theta2 = np.repeat(theta, 2)
    w = 2 * math.pi / period
    chart = arm.chart
    previous = chart.from_curvature(target)

    def oscillation(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return ((theta2 + amp * math.sin(w * t)) * er, amp * w * math.cos(w * t) * er,
                -amp * w * w * math.sin(w * t) * er)

    curvature = trajectory_blend(oscillation, np.zeros(target.size), blend)

    def ref(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return chart.from_curvature(*curvature(t), previous=previous)

    return ref
