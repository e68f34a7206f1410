"""The control loop, once for simulation and hardware: a rig, a pipeline, a clock, a recorder.

One tick (:func:`run_ticks`)::

    now = clock.next() -> rig.read(now) -> pipeline.tick -> rig.command(now, tick) (checked)
      -> recorder.add (before the send) -> rig.send -> rig.step(period) -> clock.end()

What differs between the simulated closed loop
(:func:`~pcc_pin.control.closed_loop.run_closed_loop`) and the hardware loop
(:func:`~pcc_pin.hardware.loop.run_loop`) is only what plugs in:

* the **rig**: a simulated plant driven by the moments themselves
  (:class:`~pcc_pin.control.closed_loop.TorqueRig`), or frames, watchdog, chamber allocation
  and valves (:mod:`pcc_pin.hardware.loop`); its ``step(dt)`` advances a simulated world by
  one period after the send (nothing on hardware);
* the **clock**: :class:`SimulatedClock` (``now = k / rate``, never waits), or the hardware
  loop's wall clock (deadlines, misses, the stop signals and the deadline timer);
* the **recorder**: one row per tick, written before the command is sent, so a command that
  may have reached the actuators is in the log.

Both check the command against one envelope, :func:`envelope_problem`: moments [N m] against
``max_moment``, the axial forces [N] of extensible segments against ``max_force``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from .pipeline import Tick

__all__ = ["Clock", "Recorder", "Rig", "SimulatedClock", "TickPipeline", "envelope_problem",
           "run_ticks"]


class TickPipeline(Protocol):
    """What the loop runs each tick: a :class:`~pcc_pin.control.pipeline.ControlPipeline`,
    or any object with its ``tick(t, frames[, stamp]) -> Tick``."""

    def tick(self, t: float, frames: Sequence[np.ndarray], stamp: float | None = None
             ) -> Tick: ...


class Rig(Protocol):
    """Where the frames come from and the command goes."""

    def read(self, now: float) -> tuple[float, float | None, Sequence[np.ndarray]]:
        """``(t, stamp, frames)`` at loop time ``now`` [s]: the pipeline's time, the frames'
        own timestamp (None: ``t``) and the (checked) frames ``S_0 .. S_n``."""

    def command(self, now: float, tick: Tick) -> tuple[Tick, Any]:
        """Check ``tick`` and turn it into the actuators' command (not sent yet); returns the
        tick as commanded (a new one if the command is not ``tick.tau_a``) and the command."""

    def send(self, now: float, command: Any) -> None:
        """Send the command to the actuators."""

    def step(self, dt: float) -> None:
        """Advance a simulated world by ``dt`` [s] under the last command (hardware: none)."""


class Clock(Protocol):
    """When the ticks run: ``next()`` waits for the next one (None: the run is over),
    ``end()`` is told when its work is done; ``period`` [s]."""

    period: float

    def next(self) -> float | None: ...

    def end(self) -> None: ...


class Recorder(Protocol):
    def add(self, t: float, tick: Tick, command: Any) -> None: ...


class SimulatedClock:
    """``n_ticks`` ticks at ``now = k * period``, one after the other, never waiting."""

    def __init__(self, rate_hz: float, n_ticks: int) -> None:
        self.period = 1.0 / rate_hz
        self.n_ticks = int(n_ticks)
        self.k = 0

    def next(self) -> float | None:
        return self.k * self.period if self.k < self.n_ticks else None

    def end(self) -> None:
        self.k += 1


def run_ticks(pipeline: TickPipeline, rig: Rig, clock: Clock, recorder: Recorder) -> None:
    """The control loop (module docstring): until ``clock.next()`` says the run is over.

    A pipeline without a ``stamp`` argument is called as ``tick(t, frames)`` when the rig
    has no timestamp of its own. Any exception ends the loop where it was raised: the caller
    (the hardware loop vents) decides what follows.
    """
    while (now := clock.next()) is not None:
        t, stamp, frames = rig.read(now)
        tick = (pipeline.tick(t, frames) if stamp is None
                else pipeline.tick(t, frames, stamp))
        tick, command = rig.command(now, tick)
        recorder.add(t, tick, command)
        rig.send(now, command)
        rig.step(clock.period)
        clock.end()


def envelope_problem(tau_a: np.ndarray, axial_index: np.ndarray, max_moment: float,
                     max_force: float) -> str | None:
    """Why ``tau_a`` leaves the envelope, or None: a non-finite entry, a moment above
    ``max_moment`` [N m], or an extensible segment's axial force (the entries
    ``axial_index``) above ``max_force`` [N]. Moments and forces are never compared with
    each other's limit."""
    tau = np.asarray(tau_a, dtype=float)
    moments = np.delete(tau, axial_index) if len(axial_index) else tau
    # the common case in one reduction each (NaN fails the comparisons); the message after
    peak = float(np.abs(moments).max())
    force = float(np.abs(tau[axial_index]).max()) if len(axial_index) else 0.0
    if peak <= max_moment and force <= max_force:
        return None
    if not np.isfinite(tau).all():
        return f"non-finite controller output: tau_a = {tau.tolist()}"
    if force > max_force:
        return f"|axial force| = {force:.4g} N above max_force {max_force:g} N"
    return f"|tau_a| = {peak:.4g} N m above max_moment {max_moment:g} N m"
