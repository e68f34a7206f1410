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

Both check the command against one envelope, :class:`Envelope` (a compiled test a tick, the
message of :func:`envelope_problem` on failure): moments [N m] against ``max_moment``, the
axial forces [N] of extensible segments against ``max_force`` (the simulated loop also the
tip's distance from the base).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from ..errors import InputError
from .pipeline import Tick

__all__ = ["Clock", "Envelope", "Recorder", "Rig", "SimulatedClock", "TickPipeline",
           "check_pipeline", "envelope_problem", "run_ticks"]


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


def check_pipeline(pipeline: TickPipeline, rate_hz: float, duration: float) -> None:
    """Before a run of ``duration`` [s] at ``rate_hz`` [Hz] (the simulated loop's and the
    rig's): the pipeline's controller designed for that rate (its gains are a sampled
    loop's; a pipeline without a controller's ``rate_hz`` passes), then the pipeline's own
    ``check_reference(duration)``, if it has one (reach, curvature limit).

    Raises:
        InputError: designed for another rate; the reference's refusal.
    """
    designed = getattr(getattr(pipeline, "controller", None), "rate_hz", rate_hz)
    if not math.isclose(designed, rate_hz, rel_tol=1e-9):
        raise InputError(f"the controller was designed for {designed:g} Hz but the loop runs "
                         f"at {rate_hz:g} Hz: build it with PccController(..., "
                         f"rate_hz={rate_hz:g})")
    check = getattr(pipeline, "check_reference", None)
    if check is not None:
        check(duration)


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


class Envelope:
    """The envelope of :func:`envelope_problem` (and, with a ``reach``, the tip's distance
    from ``base``), built once and tested each tick in one compiled call
    (``kernels.e_envelope``, ~0.3 us where the numpy reductions take ~1.5 us); the message
    is built only when the test fails.

    Args:
        axial_index: the entries of ``tau_a`` that are axial forces [N] (extensible
            segments); the others are moments [N m].
        max_moment [N m], max_force [N]: the limits.
        base: the base's position (3,) [m] and reach: the farthest the tip may be from it
            [m]; None (both): no tip test.
    """

    def __init__(self, axial_index: np.ndarray, max_moment: float, max_force: float,
                 base: np.ndarray | None = None, reach: float | None = None) -> None:
        from ..model import kernels  # compiled: loaded on first use

        self.axial_index = np.asarray(axial_index, dtype=int).reshape(-1)
        self.max_moment, self.max_force = float(max_moment), float(max_force)
        self.reach = None if reach is None else float(reach)
        self.base = np.zeros(3) if base is None else np.array(base, dtype=float)[:3]
        # kernels.e_envelope's [max_moment, max_force, reach, base | axial mask]: the mask
        # sized on the first command (the watchdog is not told nq)
        self._head = np.concatenate([(self.max_moment, self.max_force,
                                      np.inf if self.reach is None else self.reach),
                                     self.base])
        self._E = self._head
        self._outside = kernels.e_envelope

    def problem(self, tau_a: np.ndarray, tip: np.ndarray | None = None) -> str | None:
        """Why ``tau_a`` (nq,) or the ``tip`` (3,) [m] leaves the envelope, or None (the tip
        not tested without a reach or a tip)."""
        E = self._E
        if E.size != 6 + len(tau_a):
            m = len(tau_a)
            if self.axial_index.size and not 0 <= self.axial_index.min() <= \
                    self.axial_index.max() < m:
                return (f"tau_a has {m} entries, the axial forces' indices "
                        f"{self.axial_index.tolist()} do not fit")
            mask = np.zeros(m)
            mask[self.axial_index] = 1.0
            self._E = E = np.concatenate([self._head, mask])
        point = self.base if self.reach is None or tip is None else tip
        if not self._outside(tau_a, point, E):
            return None
        tau = np.asarray(tau_a, dtype=float)
        if tau.ndim != 1:
            return f"tau_a must be a vector, got shape {tau.shape}"
        why = envelope_problem(tau, self.axial_index, self.max_moment, self.max_force)
        if why is not None:
            return why
        p = np.asarray(point, dtype=float)
        if p.shape != (3,):
            return f"the tip must be a 3-vector [m], got shape {p.shape}"
        # what the kernel judged outside is the reach (a NaN tip included): never silent
        return (f"the tip farther than {self.reach:.3g} m from the base "
                f"({float(np.linalg.norm(p - self.base)):.4g} m)")
