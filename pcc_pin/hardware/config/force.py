"""``[reference] kind = "force"``: a press, slide and lift of the tip on a flat surface.

Keys (units: m, s, N; :func:`~pcc_pin.control.force_task.press_and_slide` for the profile)::

    surface = [x, y, z]        a point of the surface's plane [m] (required)
    normal = [0, 0, 1]         its outward normal (any length; the arm presses along -normal)
    start = [x, y, z]          where the tip's approach starts [m] (required): above the
                               plane by more than the tip's radius (the tip ball's centre
                               touches the plane at that radius)
    force = 0.5                the normal force held in contact [N] (required)
    direction = [1, 0, 0]      the slide's direction (projected on the plane)
    distance = 0.05, speed = 0.01, depth = 0.005 [m], [m/s], [m]: the slide, and how far
                               below the touching level the approach aims (contact is
                               certain; in contact the normal is force-controlled)
    approach_time = 1.5, settle_time = 1.0, ramp_time = 0.5 [s]
    blend_time (the section's): the tip held at ``start`` (blended in from where the arm
                               is) for this long before the approach

The rig runs it with :class:`~pcc_pin.control.interaction.HybridForceControl` (the
configured controller and estimator); the log's ``force`` column has the observer's
estimate, and ``loop.max_tip_force`` (default :data:`TRIP_RATIO` x ``force``) stops the run on
it. A simulated plant (a dry run) touches the plane itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...control.force_task import ForceTask, press_and_slide
from ...errors import ConfigError, PccPinError
from ...model.arm import SoftArm
from .keys import Key, number, numbers

#: Default ``loop.max_tip_force`` over the task's force: the interaction issue's touch-down
#: bound (no spike above 2x the set point) with room for the estimate's own overshoot.
TRIP_RATIO = 3.0

_TIMES = {"approach_time": 1.5, "settle_time": 1.0, "ramp_time": 0.5}
FORCE_KEYS: dict[str, Key] = {
    "surface": numbers(size=3),
    "normal": numbers(size=3, default=[0.0, 0.0, 1.0]),
    "start": numbers(size=3),
    "force": number(0, 100, lo_open=True),
    "direction": numbers(size=3, default=[1.0, 0.0, 0.0]),
    "distance": number(0, 10, lo_open=True, default=0.05),
    "speed": number(0, 1, lo_open=True, default=0.01),
    "depth": number(0, 0.1, default=0.005),
    **{k: number(0, 600, lo_open=True, default=v) for k, v in _TIMES.items()},
}


@dataclass(frozen=True)
class ForceReference:
    """The validated keys of the module docstring and the task they give.

    Attributes:
        surface, normal: the plane's point [m] and unit outward normal.
        force: the set point [N]; task: the :class:`ForceTask`, delayed by the blend time.
    """

    surface: np.ndarray
    normal: np.ndarray
    force: float
    task: ForceTask


def parse_force(v: Mapping[str, Any], arm: SoftArm, blend_time: float) -> ForceReference:
    """The :class:`ForceReference` of the parsed ``[reference]`` values ``v`` for ``arm``.

    Raises:
        ConfigError: a zero normal, a start not above the plane by more than the tip's
            radius, a direction along the normal.
    """
    n = np.array(v["normal"], float)
    if not np.linalg.norm(n) > 0:
        raise ConfigError(f"reference.normal: expected a non-zero vector, got {v['normal']}")
    n = n / np.linalg.norm(n)
    surface, start = np.array(v["surface"], float), np.array(v["start"], float)
    radius = float(arm.radii[-1])
    height = float(n @ (start - surface)) - radius
    if not height > 0:
        raise ConfigError(f"reference.start: expected above the surface by more than the tip's "
                          f"radius ({radius:g} m) along reference.normal, got "
                          f"{height + radius:.4g} m")
    d = np.array(v["direction"], float)
    if not np.linalg.norm(d - (d @ n) * n) > 1e-9 * max(1.0, float(np.linalg.norm(d))):
        raise ConfigError(f"reference.direction: expected a direction along the surface (not "
                          f"along reference.normal), got {v['direction']}")
    try:
        task = press_and_slide(start, n, d, v["force"], distance=v["distance"],
                               speed=v["speed"], height=height, depth=v["depth"],
                               **{k: v[k] for k in _TIMES})
    except PccPinError as exc:
        raise ConfigError(f"reference.{str(exc).splitlines()[0]}") from None
    return ForceReference(surface, n, float(v["force"]), task.delayed(blend_time))
