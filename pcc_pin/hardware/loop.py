"""The hardware loop: frames in, eq. (17), allocation, valves out, at a fixed rate, watched.

One tick, at 100 Hz to 1 kHz, is the one of :func:`~pcc_pin.control.loop.run_ticks` (the
simulated closed loop's too) with the valves' rig and the wall clock plugged in::

    stop signal? -> frames.read() -> checks (shape, finite, stale, plausible) -> pipeline.tick
      (estimator, reference/IK, controller (17)) -> checks -> layout.allocate -> checks
      (finite, slew) -> record -> backend.send -> world.step(period) (simulated only)

Scheduling (``realtime`` True or ``"required"``): tick ``k`` starts at the deadline ``start +
k * period`` (``time.perf_counter``), reached by ``time.sleep`` to ``spin`` seconds before it
and a busy spin after, in real time where permitted (:mod:`~pcc_pin.hardware.realtime`). A
tick whose work (including a simulated plant's step) ends after the next deadline is a
*deadline miss*; the deadlines already passed are skipped, never caught up in a burst.
``realtime=False`` (a simulated world only) runs as fast as possible on the nominal clock
``t = k * period``, for tests and simulations: no timing checks then.

Clocks: the watchdog (stale frames, slew) runs on the loop's clock (wall time since the
start; nominal ``k * period`` when not real time). The pipeline's time ``t`` (reference, and
the log's ``t``) is the loop's clock too, except with a simulated ``world``, where it is the
simulated world's own time, the frame timestamp: a tick that overran delays the simulated
arm and its reference alike. The estimator built by
:func:`~pcc_pin.hardware.pipelines.make_pipeline` differentiates on the frame timestamps
(``pipeline.tick(t, F, stamp)``), so a motion capture slower than the loop repeats its sample
without spoiling the velocity.

Simulated arms: the ``world`` argument, stepped once per tick after the send by exactly one
period, whatever the wall clock did: a :class:`~pcc_pin.hardware.rig.SimulatedArm` (the
pressures last sent act on the plant through ``layout.moments``) or
:class:`~pcc_pin.hardware.valves.SimulatedValves` (the valves apply their own, with lag and
dead time); its plant seen through :class:`~pcc_pin.hardware.frames.PlantFrames`.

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
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import replace
from typing import Protocol

import numpy as np

from ..control.log import HardwareLog
from ..control.loop import TickPipeline, run_ticks
from ..control.pipeline import Tick
from ..control.recorder import LogWriteError, TickRecorder
from ..errors import HardwareError, InputError, SafetyStop, SignalStop
from ..model.arm import SoftArm
from .config import RATE_RANGE
from .frames import FrameSource
from .motors.drive import TendonDrive
from .realtime import PRIORITY, RealtimeError, Scheduling, is_mode, realtime_scheduling
from .signals import StopRequest, stop_scope
from .valves import ChamberLayout, ValveBackend
from .valves.chambers import Allocation
from .watchdog import DeadlineTimer, FrameCheck, Limits, Trip, Watchdog, first_line, vent_quietly

__all__ = ["Command", "Pipeline", "run_loop", "wait_until"]

#: ``command(now [s], tick) -> Allocation``: a program's pressures for this tick.
Command = Callable[[float, Tick], Allocation]


class Pipeline(TickPipeline, Protocol):
    """What the loop runs each tick: a :class:`~pcc_pin.control.pipeline.ControlPipeline`,
    or any object with its ``arm`` and ``tick(t, frames, stamp) -> Tick``."""

    arm: SoftArm


def wait_until(deadline: float, spin: float) -> None:
    """Sleep until ``spin`` [s] before ``deadline`` (``time.perf_counter``), then busy-wait."""
    remaining = deadline - time.perf_counter()
    if remaining > spin:
        time.sleep(remaining - spin)
    while time.perf_counter() < deadline:
        pass


class _Signalled(Trip):
    """A stop signal arrived."""


def _check_args(pipeline: Pipeline, layout: ChamberLayout | TendonDrive, backend: ValveBackend,
                world: World | None, rate_hz: float, duration: float,
                realtime: bool | str) -> None:
    lo, hi = RATE_RANGE
    if not is_mode(realtime):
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
    if realtime is False and world is None:
        raise InputError("realtime=False needs a simulated world (world=...) to step")


class World(Protocol):
    """A simulated world: stepped by ``dt`` [s] once per tick, after the send."""

    def step(self, dt: float) -> None: ...


class _WallClock:
    """The hardware loop's clock (:class:`~pcc_pin.control.loop.Clock`): the grid
    ``start + k * period`` on ``time.perf_counter`` (``paced``), or the nominal ``k * period``
    as fast as possible; the stop signals, the log writer, the deadline timer and the timing
    checks at each tick's start and end (module docstring)."""

    def __init__(self, rate_hz: float, n_grid: int, paced: bool, spin: float,
                 watchdog: Watchdog, timer: DeadlineTimer, stop: StopRequest,
                 recorder: TickRecorder) -> None:
        self.period, self.n_grid, self.paced, self.spin = 1.0 / rate_hz, n_grid, paced, spin
        self.watchdog, self.timer, self.stop, self.recorder = watchdog, timer, stop, recorder
        self.start = self.begin = self.prev_begin = self.deadline = math.nan
        self.now = 0.0
        self.grid = self.skipped = 0

    def next(self) -> float | None:
        if self.grid >= self.n_grid:
            return None
        if math.isnan(self.start):
            self.start = self.deadline = time.perf_counter()
        if self.paced:
            wait_until(self.deadline, self.spin)
        if self.stop.requested:  # after the wait: a signal during it sends nothing more
            raise _Signalled(f"{self.stop.name} received")
        self.recorder.check()
        self.begin = time.perf_counter()
        if self.paced:
            self.now = self.begin - self.start
            if self.grid:
                self.watchdog.check_period(self.begin - self.prev_begin)
            self.timer.arm()
        else:
            self.now = self.grid * self.period
        return self.now

    def end(self) -> None:
        self.timer.disarm()
        end = time.perf_counter()
        self.grid += 1
        if self.paced:
            self.deadline += self.period
            missed = end > self.deadline
            if missed:  # skip the deadlines already passed: never catch up in a burst
                skip = math.ceil((end - self.deadline) / self.period)
                self.deadline += skip * self.period
                self.skipped += min(skip, self.n_grid - self.grid)
                self.grid += skip
        else:
            missed = end - self.begin > self.period
        self.recorder.set_missed(missed)
        self.prev_begin = self.begin
        if self.paced:
            self.watchdog.check_miss(missed)


class _ValveRig:
    """The hardware rig (:class:`~pcc_pin.control.loop.Rig`): frames checked by the
    watchdog, the tick's moments allocated to the chambers (or a program's pressures),
    checked, recorded, sent; a simulated ``world`` stepped after the send."""

    def __init__(self, layout: ChamberLayout | TendonDrive, backend: ValveBackend,
                 frames: FrameSource, world: World | None, watchdog: Watchdog, clock: _WallClock,
                 recorder: TickRecorder, command: Command | None) -> None:
        self.layout, self.backend, self.frames, self.world = layout, backend, frames, world
        self.watchdog, self.clock, self.recorder, self.program = watchdog, clock, recorder, \
            command
        self.timer = clock.timer
        # a tendon's moment arm and stretch depend on the posture: allocated at the tick's q;
        # decided once here, not per tick
        self._allocate: Callable[[np.ndarray, np.ndarray], Allocation] = (
            layout.allocate if isinstance(layout, TendonDrive)
            else lambda tau_a, q: layout.allocate(tau_a))

    def read(self, now: float) -> tuple[float, float, np.ndarray]:
        wd, clock = self.watchdog, self.clock
        self.timer.stage = "frames.read()"
        stamp, fr = self.frames.read()
        if clock.paced:
            wd.check_call("frames.read()", time.perf_counter() - clock.begin)
        F = wd.check_frames(now, float(stamp), fr)
        self.timer.stage = "the controller"
        # a simulated world's own time, the frame timestamp: an overrun delays the simulated
        # arm and its reference alike
        return (float(stamp) if self.world is not None else now), float(stamp), F

    def command(self, now: float, tick: Tick) -> tuple[Tick, Allocation]:
        wd = self.watchdog
        if self.program is None:
            wd.check_command(tick)
            tau_a = np.asarray(tick.tau_a, dtype=float)
            alloc = self._allocate(tau_a, tick.q)
        else:  # a program of pressures: their moments are this tick's tau_a
            alloc = self.program(now, tick)
            tick = replace(tick, tau_a=alloc.achieved)
            wd.check_command(tick)
        wd.check_pressures(now, alloc.pressures)
        return tick, alloc

    def send(self, now: float, alloc: Allocation) -> None:
        self.timer.stage = "valves.send()"
        t0 = time.perf_counter()
        self.backend.send(alloc.pressures)
        sent = time.perf_counter()
        self.watchdog.sent(now, alloc.pressures)
        self.recorder.set_compute(sent - self.clock.begin)
        if self.clock.paced:
            self.watchdog.check_call("valves.send()", sent - t0)

    def step(self, dt: float) -> None:
        if self.world is not None:
            self.timer.stage = "the simulated plant"
            self.world.step(dt)


class _Rows:
    """The engine's recorder: a :class:`TickRecorder` row with the clock's timing (its
    compute time, NaN until the send returns: a command that may have reached the valves is
    in the log)."""

    def __init__(self, recorder: TickRecorder, clock: _WallClock) -> None:
        self.recorder, self.clock = recorder, clock

    def add(self, t: float, tick: Tick, alloc: Allocation) -> None:
        c = self.clock
        self.recorder.add(t, tick, wall=c.begin - c.start, period=c.begin - c.prev_begin,
                          compute=math.nan, pressures=alloc.pressures,
                          saturated=alloc.saturated)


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


def run_loop(pipeline: Pipeline, layout: ChamberLayout | TendonDrive, backend: ValveBackend,
             frames: FrameSource, *, rate_hz: float, duration: float,
             world: World | None = None, limits: Limits | None = None,
             plausible: FrameCheck | None = None, realtime: bool | str = True, spin: float = 3e-4,
             recorder: TickRecorder | None = None, command: Command | None = None,
             priority: int = PRIORITY, cpu: int | None = None,
             say: Callable[[str], object] | None = None, stop: StopRequest | None = None
             ) -> HardwareLog:
    """Run the hardware loop on built objects (see the module docstring); always vents.

    Args:
        pipeline: estimator, reference and controller (its arm's segments = the layout's).
        layout: chamber allocation, or a tendon arm's
            :class:`~pcc_pin.hardware.motors.TendonDrive` (allocated at the tick's ``q``);
            backend: the valves or motors (``n_chambers`` = the layout's);
        frames: the frame source.
        world: a simulated world the frames see (:class:`~pcc_pin.hardware.rig.SimulatedArm`,
            or :class:`~pcc_pin.hardware.valves.SimulatedValves`, which model their own
            chambers), stepped by one period after each send; None on hardware.
        rate_hz: loop rate, 100 to 1000 [Hz]; duration [s].
        limits: the watchdog's limits (default :class:`Limits` ()).
        plausible: the frames' plausibility check (default: none).
        realtime: False runs as fast as possible (with a simulated ``world`` only); True on the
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
        stop: the caller's stop signals (:func:`~pcc_pin.hardware.signals.deferred_signals`);
            default: the loop's own scope.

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
    _check_args(pipeline, layout, backend, world, rate_hz, duration, realtime)
    arm = pipeline.arm
    paced = realtime is not False
    if recorder is None:
        recorder = TickRecorder(arm, layout.n_chambers, rate_hz, realtime=paced)
    watchdog = Watchdog(limits or Limits(), rate_hz, arm.n_segments + 1, plausible,
                        backend.last_sent, axial=arm.layout.axial_index)
    n_grid = max(1, int(round(duration * rate_hz)))
    cause: BaseException | None = None
    with stop_scope(stop) as stop, DeadlineTimer(watchdog.limits.max_period) as timer:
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
            clock = _WallClock(rate_hz, n_grid, paced, spin, watchdog, timer, stop, recorder)
            rig = _ValveRig(layout, backend, frames, world, watchdog, clock, recorder, command)
            try:
                try:
                    run_ticks(pipeline, rig, clock, _Rows(recorder, clock))
                finally:
                    timer.disarm()  # first: the one-shot alarm cannot cut the vent
            except BaseException as exc:  # noqa: BLE001 - every way out vents and is reported
                cause = exc
            finally:
                vent_error = vent_quietly(backend)
            return _finish(clock, recorder, cause, vent_error, stop, granted.line(),
                           motors=isinstance(layout, TendonDrive))


def _tell(scheduling: Scheduling, say: Callable[[str], object] | None) -> None:
    """The real-time line: to ``say``, else a refusal as a warning."""
    if say is not None:
        say(scheduling.line())
    elif scheduling.asked and scheduling.refused:
        warnings.warn(scheduling.line(), RuntimeWarning, stacklevel=3)


def _finish(run: _WallClock, recorder: TickRecorder, cause: BaseException | None,
            vent_error: str | None, stop: StopRequest, scheduling: str, motors: bool = False
            ) -> HardwareLog:
    """Close the log and turn the way the run ended into a return or an exception (a tendon
    arm's ``motors`` are relaxed where valves are vented)."""
    reason = "" if cause is None else _reason(cause)
    if motors:
        vent_text = ("motors relaxed" if vent_error is None
                     else f"RELAXING FAILED ({vent_error}): check the motors")
    else:
        vent_text = ("valves vented" if vent_error is None
                     else f"VENTING FAILED ({vent_error}): check the valves")
    stop_reason = f"{reason} at t = {run.now:.3f} s; {vent_text}" if reason else ""
    wall = time.perf_counter() - run.start if math.isfinite(run.start) else 0.0
    try:
        meta = {"scheduling": scheduling} if run.paced else {}
        if motors:
            meta["command"] = "motor angle [rad]"
        log = recorder.finish(wall_time=wall, stop_reason=stop_reason, skipped=run.skipped,
                              meta=meta or None)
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
