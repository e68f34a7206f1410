"""The hardware loop: frames in, eq. (17), allocation, valves out, at a fixed rate, watched.

One tick (:func:`run_loop`), at 100 Hz to 1 kHz::

    stop signal? -> frames.read() -> checks (shape, finite, stale, plausible) -> pipeline.tick
      (estimator, reference/IK, controller (17)) -> checks -> layout.allocate -> checks
      (finite, slew) -> record -> backend.send -> frames.advance(period) (simulated only)

Scheduling (``realtime=True``): tick ``k`` starts at the deadline ``start + k * period``
(``time.perf_counter``), reached by ``time.sleep`` to ``spin`` seconds before it and a busy
spin after. A tick whose work (including a simulated plant's step) ends after the next
deadline is a *deadline miss*; the deadlines already passed are skipped, never caught up in a
burst. ``realtime=False`` (simulated frames only) runs as fast as possible on the nominal
clock ``t = k * period``, for tests and simulations: no timing checks then.

Clocks: the watchdog (stale frames, slew) runs on the loop's clock (wall time since the
start; nominal ``k * period`` when not real time). The pipeline's time ``t`` (reference, and
the log's ``t``) is the loop's clock too, except with a simulated source (one with
``advance``), where it is the simulated world's own time, the frame timestamp: a tick that
overran delays the simulated arm and its reference alike. The estimator built by
:func:`~pcc_pin.hardware.rig.make_pipeline` differentiates on the frame timestamps
(``pipeline.tick(t, F, stamp)``), so a motion capture slower than the loop repeats its sample
without spoiling the velocity.

Simulated arms: :class:`~pcc_pin.hardware.rig.SimulatedRig` (a
:class:`~pcc_pin.hardware.frames.PlantFrames` with an ``advance(dt)`` hook). The loop calls
``frames.advance(period)`` once per tick, after the send: the pressures last sent act on the
plant through ``layout.moments`` (with :class:`~pcc_pin.hardware.valves.SimulatedValves` the
valves apply their own, with lag and dead time) and the plant steps by exactly one period,
whatever the wall clock did.

Stopping: any :class:`~pcc_pin.hardware.watchdog.Watchdog` condition, any exception (backend,
estimator, log writer, a bug), SIGINT/SIGTERM/SIGHUP (noted by
:func:`~pcc_pin.hardware.signals.deferred_signals`, acted on at the next tick) or Ctrl-C: the
loop stops, vents every chamber (0 bar, one attempt) in a ``finally``, closes its log, and
raises :class:`~pcc_pin.errors.SafetyStop` (:class:`~pcc_pin.errors.SignalStop` for a signal)
with a one-line reason: the cause chained, the partial :class:`HardwareLog` as ``exc.log``.
A normal end vents too. Nothing non-finite is ever sent: the backend would refuse it as well.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import replace
from typing import Any, Protocol

import numpy as np

from ..control.pipeline import Tick
from ..errors import HardwareError, InputError, SafetyStop, SignalStop
from ..model.arm import SoftArm
from .config import RATE_RANGE
from .frames import FrameSource
from .log import HardwareLog, LogWriteError, TickRecorder
from .realtime import PRIORITY, RealtimeError, Scheduling, realtime_scheduling
from .signals import StopRequest, deferred_signals
from .valves import ChamberLayout, ValveBackend
from .valves.chambers import Allocation
from .watchdog import DeadlineTimer, FrameCheck, Limits, Trip, Watchdog, first_line, vent_quietly

__all__ = ["Command", "Pipeline", "run_loop", "wait_until"]

#: ``command(now [s], tick) -> Allocation``: a program's pressures for this tick.
Command = Callable[[float, Tick], Allocation]


class Pipeline(Protocol):
    """What the loop runs each tick: a :class:`~pcc_pin.control.pipeline.ControlPipeline`,
    or any object with its ``arm`` and ``tick(t, frames, stamp) -> Tick``."""

    arm: SoftArm

    def tick(self, t: float, frames: Sequence[np.ndarray], stamp: float | None = None
             ) -> Tick: ...


def wait_until(deadline: float, spin: float) -> None:
    """Sleep until ``spin`` [s] before ``deadline`` (``time.perf_counter``), then busy-wait."""
    remaining = deadline - time.perf_counter()
    if remaining > spin:
        time.sleep(remaining - spin)
    while time.perf_counter() < deadline:
        pass


class _Signalled(Trip):
    """A stop signal arrived."""


def _check_args(pipeline: Pipeline, layout: ChamberLayout, backend: ValveBackend,
                frames: FrameSource, rate_hz: float, duration: float,
                realtime: bool | str) -> None:
    lo, hi = RATE_RANGE
    if not (realtime is True or realtime is False or realtime == "required"):
        raise InputError(f"realtime must be True, False or 'required', got {realtime!r}")
    if not (isinstance(rate_hz, (int, float)) and lo <= rate_hz <= hi):
        raise InputError(f"rate_hz must be in [{lo:g}, {hi:g}] Hz, got {rate_hz}")
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a finite number > 0, got {duration!r}")
    arm = pipeline.arm
    if layout.n_segments != arm.n_segments:
        raise InputError(f"layout has {layout.n_segments} segments, the arm {arm.n_segments}")
    if layout.rows != arm.layout.per_segment:
        raise InputError(f"layout allocates {layout.rows} entries of tau_a per segment, the "
                         f"arm has {arm.layout.per_segment} coordinates per segment (an "
                         "extensible arm needs the layout's axial_gain)")
    if backend.n_chambers != layout.n_chambers:
        raise InputError(f"backend has {backend.n_chambers} chambers, the layout "
                         f"{layout.n_chambers}")
    if realtime is False and getattr(frames, "advance", None) is None:
        raise InputError("realtime=False needs a simulated frame source (with advance(dt))")


class _Run:
    """The state of one run of the loop (see the module docstring)."""

    def __init__(self, pipeline: Pipeline, layout: ChamberLayout, backend: ValveBackend,
                 frames: FrameSource, watchdog: Watchdog, recorder: TickRecorder,
                 timer: DeadlineTimer, stop: StopRequest, rate_hz: float, realtime: bool,
                 spin: float, command: Command | None = None) -> None:
        self.pipeline, self.layout, self.backend, self.frames = pipeline, layout, backend, frames
        self.command = command
        self.watchdog, self.recorder, self.timer, self.stop = watchdog, recorder, timer, stop
        self.advance: Callable[[float], Any] | None = getattr(frames, "advance", None)
        self.period, self.realtime, self.spin = 1.0 / rate_hz, realtime, spin
        self.start = self.prev_begin = math.nan
        self.now = 0.0
        self.skipped = 0

    def tick(self, begin: float, now: float) -> None:
        """One tick's work, from reading the frames to stepping a simulated world."""
        wd, timer, rt = self.watchdog, self.timer, self.realtime
        timer.stage = "frames.read()"
        stamp, fr = self.frames.read()
        t1 = time.perf_counter()
        if rt:
            wd.check_call("frames.read()", t1 - begin)
        F = wd.check_frames(now, float(stamp), fr)
        t = float(stamp) if self.advance is not None else now  # a simulated world's own time
        timer.stage = "the controller"
        tick = self.pipeline.tick(t, F, float(stamp))
        if self.command is None:
            wd.check_command(tick)
            alloc = self.layout.allocate(np.asarray(tick.tau_a, dtype=float))
        else:  # a program of pressures: their moments are this tick's tau_a
            alloc = self.command(now, tick)
            tick = replace(tick, tau_a=alloc.achieved)
            wd.check_command(tick)
        p = alloc.pressures
        wd.check_pressures(now, p)
        # recorded before the send: a command that may have reached the valves is in the log
        # (its compute time stays NaN if the send never returns)
        self.recorder.add(t, tick, wall=begin - self.start, period=begin - self.prev_begin,
                          compute=math.nan, pressures=p, saturated=alloc.saturated)
        timer.stage = "valves.send()"
        t2 = time.perf_counter()
        self.backend.send(p)
        sent = time.perf_counter()
        wd.sent(now, p)
        self.recorder.set_compute(sent - begin)
        if rt:
            wd.check_call("valves.send()", sent - t2)
        if self.advance is not None:
            timer.stage = "the simulated plant"
            self.advance(self.period)

    def run(self, n_grid: int) -> None:
        """Ticks on the grid ``start + k * period`` until ``n_grid`` are done or skipped."""
        period, rt = self.period, self.realtime
        self.start = deadline = time.perf_counter()
        grid = 0
        while grid < n_grid:
            if rt:
                wait_until(deadline, self.spin)
            if self.stop.requested:  # after the wait: a signal during it sends nothing more
                raise _Signalled(f"{self.stop.name} received")
            self.recorder.check()
            begin = time.perf_counter()
            if rt:
                self.now = begin - self.start
                if grid:
                    self.watchdog.check_period(begin - self.prev_begin)
            else:
                self.now = grid * period
            if rt:
                self.timer.arm()
            self.tick(begin, self.now)
            self.timer.disarm()
            end = time.perf_counter()
            grid += 1
            if rt:
                deadline += period
                missed = end > deadline
                if missed:
                    skip = math.ceil((end - deadline) / period)
                    deadline += skip * period
                    self.skipped += min(skip, n_grid - grid)
                    grid += skip
            else:
                missed = end - begin > period
            self.recorder.set_missed(missed)
            self.prev_begin = begin
            if rt:
                self.watchdog.check_miss(missed)


def _reason(exc: BaseException) -> str:
    if isinstance(exc, Trip):
        return str(exc)
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (Ctrl-C)"
    if isinstance(exc, (SafetyStop, LogWriteError)):  # e.g. a backend's own slew check
        return first_line(exc)
    if isinstance(exc, HardwareError):
        return f"hardware error: {first_line(exc)}"
    return f"{type(exc).__name__}: {first_line(exc)}"


def run_loop(pipeline: Pipeline, layout: ChamberLayout, backend: ValveBackend,
             frames: FrameSource, *, rate_hz: float, duration: float,
             limits: Limits | None = None, plausible: FrameCheck | None = None,
             realtime: bool | str = True, spin: float = 3e-4,
             recorder: TickRecorder | None = None, command: Command | None = None,
             priority: int = PRIORITY, cpu: int | None = None,
             say: Callable[[str], object] | None = None) -> HardwareLog:
    """Run the hardware loop on built objects (see the module docstring); always vents.

    Args:
        pipeline: estimator, reference and controller (its arm's segments = the layout's).
        layout: chamber allocation; backend: the valves (``n_chambers`` = the layout's);
        frames: the frame source (stepped with ``advance(period)`` if it has one).
        rate_hz: loop rate, 100 to 1000 [Hz]; duration [s].
        limits: the watchdog's limits (default :class:`Limits` ()).
        plausible: the frames' plausibility check (default: none).
        realtime: False runs as fast as possible (frames with ``advance`` only); True on the
            wall clock, in real time where permitted
            (:func:`~pcc_pin.hardware.realtime.realtime_scheduling` at ``priority`` on core
            ``cpu``), ``"required"``: refused (:class:`RealtimeError`, nothing sent) where not.
        spin: busy-wait this long [s] before each deadline (sleep before that).
        recorder: where the rows go (default: kept in memory).
        command: ``command(now, tick) -> Allocation``: the pressures of a program (e.g. the
            identification's steps, :mod:`~pcc_pin.hardware.identify`) instead of the
            allocation of ``tick.tau_a``; ``now`` is the watchdog's clock [s]. Their moments
            (the allocation's ``achieved``) are the tick's ``tau_a`` (checked against
            ``max_moment`` and logged); every other check, the vent and the log are the same.
        say: where the real-time line goes (what was granted, or refused); default: a
            refusal is a :class:`RuntimeWarning`. The log's ``meta["scheduling"]`` has it.

    Returns:
        The log; its ``stop_reason`` is empty.

    Raises:
        SafetyStop: the watchdog stopped the loop (valves vented unless the message says the
            vent failed); SignalStop (a SafetyStop) for a stop signal; the partial log is
            ``exc.log``.
        HardwareError: the run completed but the final vent failed.
        RealtimeError: ``realtime="required"`` and not permitted (nothing sent, the log
            discarded).
        InputError: bad arguments (nothing sent).
    """
    _check_args(pipeline, layout, backend, frames, rate_hz, duration, realtime)
    arm = pipeline.arm
    paced = realtime is not False
    if recorder is None:
        recorder = TickRecorder(arm, layout.n_chambers, rate_hz, realtime=paced)
    watchdog = Watchdog(limits or Limits(), rate_hz, arm.n_segments + 1, plausible,
                        backend.last_sent, axial=arm.layout.axial_index)
    n_grid = max(1, int(round(duration * rate_hz)))
    cause: BaseException | None = None
    with deferred_signals() as stop, DeadlineTimer(watchdog.limits.max_period) as timer:
        try:
            scheduling = ExitStack()
            granted = scheduling.enter_context(
                realtime_scheduling(realtime, priority=priority, cpu=cpu))
        except RealtimeError:
            recorder.discard()
            raise
        with scheduling:
            if realtime is not False:
                _tell(granted, say)
            run = _Run(pipeline, layout, backend, frames, watchdog, recorder, timer, stop,
                       rate_hz, paced, spin, command)
            try:
                try:
                    run.run(n_grid)
                finally:
                    timer.disarm()  # first: the one-shot alarm cannot cut the vent
            except BaseException as exc:  # noqa: BLE001 - every way out vents and is reported
                cause = exc
            finally:
                vent_error = vent_quietly(backend)
            return _finish(run, recorder, cause, vent_error, stop, granted.line())


def _tell(scheduling: Scheduling, say: Callable[[str], object] | None) -> None:
    """The real-time line: to ``say``, else a refusal as a warning."""
    if say is not None:
        say(scheduling.line())
    elif scheduling.asked and scheduling.refused:
        warnings.warn(scheduling.line(), RuntimeWarning, stacklevel=3)


def _finish(run: _Run, recorder: TickRecorder, cause: BaseException | None,
            vent_error: str | None, stop: StopRequest, scheduling: str) -> HardwareLog:
    """Close the log and turn the way the run ended into a return or an exception."""
    reason = "" if cause is None else _reason(cause)
    vent_text = ("valves vented" if vent_error is None
                 else f"VENTING FAILED ({vent_error}): check the valves")
    stop_reason = f"{reason} at t = {run.now:.3f} s; {vent_text}" if reason else ""
    wall = time.perf_counter() - run.start if math.isfinite(run.start) else 0.0
    try:
        log = recorder.finish(wall_time=wall, stop_reason=stop_reason, skipped=run.skipped,
                              meta={"scheduling": scheduling} if run.realtime else None)
    except LogWriteError as exc:
        log = exc.log  # type: ignore[attr-defined]
        if not reason:
            reason = stop_reason = f"{first_line(exc)}; {vent_text}"
            log.stop_reason, cause = stop_reason, exc
    if reason:
        if isinstance(cause, _Signalled):
            err: SafetyStop = SignalStop(f"stopped: {stop_reason}", stop.signum or 0)
        else:
            err = SafetyStop(f"watchdog: {stop_reason}")
        err.log = log  # type: ignore[attr-defined]
        raise err from cause
    if vent_error is not None:
        err2 = HardwareError(f"run completed but {vent_text}")
        err2.log = log  # type: ignore[attr-defined]
        raise err2
    return log
