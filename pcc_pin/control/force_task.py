"""A force task at the tip: a flat surface, a tip path along it and a normal-force profile.

:class:`ForceTask` is what :class:`~pcc_pin.control.interaction.HybridForceControl` follows:
``path(t) -> (p, dp, ddp)`` (a tip :data:`~pcc_pin.control.trajectories.Reference`, world
[m]) whose component along the surface's outward ``normal`` is tracked only in free motion
(in contact that direction is force-controlled), and ``force(t)`` [N] >= 0, the normal force
to hold while in contact (0: release; the controller leaves contact where it falls to 0).

:func:`press_and_slide` builds the press, slide and lift of a tip on a plane::

    approach   the tip from p0 (``height`` above the touching level, where the tip's ball of
               radius r touches the surface) along -normal to ``depth`` below that level,
               a minimum-jerk move over ``approach_time``; with a ``touch_speed`` ``v_t``
               the move stops ``z = v_t ramp_time`` above the touching level and the
               rest (``z + depth``) is a cruise at ``v_t`` (minimum-jerk speed ramps of
               ``ramp_time``, the first covering ``z / 2``): the tip meets the surface at
               ``v_t``, e.g. :func:`~pcc_pin.control.contact_mode.touch_speed`'s, which bounds
               the impact (the press and what follows start that much later);
    press      hold ``settle_time`` (the controller ramps the force up on touch-down) while
               the path's normal part returns to the touching level (in contact the
               controller ignores it; the lift starts from there, not from inside);
    slide      ``distance`` along ``direction`` at ``speed``: the speed reached and left by
               minimum-jerk ramps of ``ramp_time`` (constant in between);
    release    hold ``settle_time``, the force falls to 0 over ``ramp_time`` (minimum jerk);
    lift       the path back to ``height`` above the touching level over ``approach_time``.

The minimum-jerk step ``s(u) = 10 u^3 - 15 u^4 + 6 u^5`` has continuous position, velocity
and acceleration (zero at both ends).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..validation import as_vector
from .trajectories import Reference, smooth_step


@dataclass(frozen=True)
class ForceTask:
    """The task of the module docstring.

    Attributes:
        path: the tip reference ``t -> (p, dp, ddp)`` [m, m/s, m/s^2].
        force: ``t -> F_d`` [N] >= 0, the normal force to hold in contact.
        normal: (3,) unit normal out of the surface.
        duration: the task's length [s] (after it, the path holds its end).
        level: ``n . p`` [m] of the tip (the centre of its ball) touching the surface, or
            None (unknown: :func:`~pcc_pin.control.press_check.check_press` has nothing to
            plan on); the path is in contact where it is at or below it.
    """

    path: Reference
    force: Callable[[float], float]
    normal: np.ndarray
    duration: float
    level: float | None = None

    def __post_init__(self) -> None:
        n = as_vector(self.normal, 3, "normal")
        if not np.linalg.norm(n) > 0:
            raise InputError("normal must be a non-zero vector")
        object.__setattr__(self, "normal", n / np.linalg.norm(n))

    def delayed(self, delay: float) -> ForceTask:
        """This task starting ``delay`` [s] >= 0 later: before that its path and force take
        their values at 0 (:func:`press_and_slide`'s: the start point at rest, the set
        force)."""
        if not 0.0 <= delay < math.inf:
            raise InputError(f"delay must be finite and >= 0 [s], got {delay}")
        path, force = self.path, self.force
        return ForceTask(lambda t: path(max(t - delay, 0.0)),
                         lambda t: force(max(t - delay, 0.0)), self.normal,
                         self.duration + delay, self.level)


def _move(t: float, t0: float, duration: float, size: float) -> tuple[float, float, float]:
    """A minimum-jerk move of ``size`` over ``[t0, t0 + duration]``: ``(x, dx, ddx)``."""
    s, ds, dds = smooth_step((t - t0) / duration)
    return size * s, size * ds / duration, size * dds / duration ** 2


def _cruise(t: float, t0: float, distance: float, speed: float, ramp: float
            ) -> tuple[float, float, float]:
    """``distance`` at ``speed`` from ``t0``, the speed ramped up and down by minimum-jerk
    steps over ``ramp`` each (the position is the integral of the speed, in closed form:
    ``int_0^u s = 5/2 u^4 - 3 u^5 + u^6``)."""
    total = distance / speed + ramp  # each ramp covers half its time at full speed

    def up(u: float) -> float:
        return 2.5 * u ** 4 - 3 * u ** 5 + u ** 6

    tau = min(max(t - t0, 0.0), total)
    if tau < ramp:
        s, ds, _ = smooth_step(tau / ramp)
        return speed * ramp * up(tau / ramp), speed * s, speed * ds / ramp
    if tau <= total - ramp:
        return speed * (0.5 * ramp + tau - ramp), speed, 0.0
    r = total - tau
    s, ds, _ = smooth_step(r / ramp)
    return distance - speed * ramp * up(r / ramp), speed * s, -speed * ds / ramp


def press_and_slide(start: object, normal: object, direction: object, force: float = 0.5, *,
                    distance: float = 0.05, speed: float = 0.01,
                    height: float = 0.01, depth: float = 0.005, approach_time: float = 1.5,
                    settle_time: float = 1.0, ramp_time: float = 0.5,
                    touch_speed: float | None = None) -> ForceTask:
    """The press, slide and lift of the module docstring for a tip starting at ``start`` [m],
    ``height`` above the touching level along the plane's ``normal`` (the tip ball's centre
    touches the plane ``height`` below ``start``); ``direction`` (3,) is projected on the
    plane. Lengths [m], times [s], ``speed`` and ``touch_speed`` [m/s] (None: the tip
    meets the surface at the approach's own speed), ``force`` [N].

    Raises:
        InputError: a non-positive size or time, a direction along the normal.
    """
    p0 = as_vector(start, 3, "start [m]")
    n = as_vector(normal, 3, "normal")
    n = n / np.linalg.norm(n)
    d = as_vector(direction, 3, "direction")
    d = d - (d @ n) * n
    if not np.linalg.norm(d) > 1e-9:
        raise InputError("direction must not be along the normal")
    d = d / np.linalg.norm(d)
    for name, v in (("force", force), ("distance", distance),
                    ("speed", speed), ("height", height), ("approach_time", approach_time),
                    ("settle_time", settle_time), ("ramp_time", ramp_time)):
        if not 0.0 < v < math.inf:
            raise InputError(f"{name} must be finite and > 0, got {v}")
    if not 0.0 <= depth < math.inf:
        raise InputError(f"depth must be finite and >= 0 [m], got {depth}")
    if touch_speed is not None and not 0.0 < touch_speed < math.inf:
        raise InputError(f"touch_speed must be finite and > 0 [m/s] or None, got {touch_speed}")
    sink = height + depth
    zone = 0.0 if touch_speed is None else min(touch_speed * ramp_time, height)
    first = sink if touch_speed is None else height - zone  # the minimum-jerk move's size
    t_press = approach_time + (0.0 if touch_speed is None
                               else (zone + depth) / touch_speed + ramp_time)
    t_slide = t_press + settle_time
    t_release = t_slide + distance / speed + ramp_time + settle_time
    t_lift = t_release + ramp_time
    duration = t_lift + approach_time

    def path(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a = (np.array(_move(t, 0.0, approach_time, first))
             + (np.array(_cruise(t, approach_time, zone + depth, touch_speed, ramp_time))
                if touch_speed is not None else 0.0)
             - np.array(_move(t, t_press, settle_time, depth))
             - np.array(_move(t, t_lift, approach_time, height)))
        b = np.array(_cruise(t, t_slide, distance, speed, ramp_time))
        return p0 - a[0] * n + b[0] * d, -a[1] * n + b[1] * d, -a[2] * n + b[2] * d

    def force_of(t: float) -> float:
        return force * (1.0 - smooth_step((t - t_release) / ramp_time)[0])

    return ForceTask(path, force_of, n, duration, float(n @ p0) - height)
