"""The hardware loop: frames in, eq. (17), allocation, valves out, at a fixed rate, watched.

One tick (:func:`run_loop`), at 100 Hz to 1 kHz::

    frames.read() -> checks -> pipeline.tick (estimator, reference/IK, controller (17))
      -> checks -> layout.allocate -> checks (finite, slew) -> backend.send
      -> frames.advance(period)   (simulated sources only: the plant moves one period)

Scheduling (``realtime=True``): tick ``k`` starts at the deadline ``start + k * period``
(``time.perf_counter``), reached by ``time.sleep`` to ``spin`` seconds before it and a busy
spin after. A tick whose work (including a simulated plant's step) ends after the next
deadline is a *deadline miss*; the deadlines already passed are skipped, never caught up in a
burst. ``realtime=False`` (simulated frames only) runs as fast as possible on the nominal
clock ``t = k * period``, for tests.

Clocks: the watchdog (stale frames, slew) runs on the loop's clock (wall time since the
start; nominal ``k * period`` when not real time). The pipeline's time ``t`` (reference, and
the log's ``t``) is the loop's clock too, except with a simulated source (one with
``advance``), where it is the simulated world's own time, the frame timestamp: a tick that
overran delays the simulated arm and its reference alike. The estimator built by
:func:`make_pipeline` differentiates on the frame timestamps (``pipeline.tick(t, F, stamp)``), so
a motion capture slower than the loop repeats its sample without spoiling the velocity.

Simulated arms: :class:`~pcc_pin.hardware.rig.SimulatedRig` (a
:class:`~pcc_pin.hardware.frames.PlantFrames` with an ``advance(dt)`` hook). The loop calls
``frames.advance(period)`` once per tick, after the send: the pressures last sent act on the
plant through ``layout.moments`` (with :class:`~pcc_pin.hardware.valves.SimulatedValves` the
valves apply their own, with lag and dead time) and the plant steps by exactly one period,
whatever the wall clock did. Any frame source with an ``advance(dt)`` method is stepped the
same way.

Watchdog: any exception (backend, estimator, a bug), NaN/inf in the frames, moments or
pressures, frames whose timestamp has not advanced for ``stale_timeout`` s, a moment above
``max_moment``, a chamber command moving faster than ``max_slew`` bar/s (checked *before*
sending, on the loop's clock), or Ctrl-C: the loop stops, vents every chamber (0 bar) in a
``finally``, and raises :class:`~pcc_pin.errors.SafetyStop` with a one-line reason (the cause
chained, the partial :class:`HardwareLog` as ``exc.log``). A normal end vents too. Nothing
non-finite is ever sent: the backend would refuse it as well.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import fields
from typing import Any

import numpy as np

from ..control.closed_loop import Log, _Recorder
from ..control.pipeline import ControlPipeline
from ..errors import HardwareError, InputError, SafetyStop
from .config import RATE_RANGE
from .frames import FrameSource
from .log import HardwareLog
from .valves import ChamberLayout, ValveBackend
from .watchdog import Trip, finite, first_line, vent_quietly

__all__ = ["run_loop", "wait_until"]


def wait_until(deadline: float, spin: float) -> None:
    """Sleep until ``spin`` [s] before ``deadline`` (``time.perf_counter``), then busy-wait."""
    remaining = deadline - time.perf_counter()
    if remaining > spin:
        time.sleep(remaining - spin)
    while time.perf_counter() < deadline:
        pass


def run_loop(pipeline: ControlPipeline, layout: ChamberLayout, backend: ValveBackend,
             frames: FrameSource, *, rate_hz: float, duration: float,
             stale_timeout: float = 0.1, max_slew: float = 100.0, max_moment: float = 100.0,
             realtime: bool = True, spin: float = 3e-4) -> HardwareLog:
    """Run the hardware loop on built objects (see the module docstring); always vents.

    Args:
        pipeline: estimator, reference and controller (its arm's segments = the layout's).
        layout: chamber allocation; backend: the valves (``n_chambers`` = the layout's);
        frames: the frame source (stepped with ``advance(period)`` if it has one).
        rate_hz: loop rate, 100 to 1000 [Hz]; duration [s].
        stale_timeout: longest time [s] without a frame newer than the last one.
        max_slew: largest accepted change of any chamber's command [bar/s].
        max_moment: largest accepted ``|tau_a|`` component [N m].
        realtime: False runs as fast as possible (frames with ``advance`` only).
        spin: busy-wait this long [s] before each deadline (sleep before that).

    Returns:
        The log; its ``stop_reason`` is empty.

    Raises:
        SafetyStop: the watchdog stopped the loop (valves vented unless the message says the
            vent failed); the partial log is ``exc.log``.
        HardwareError: the run completed but the final vent failed.
        InputError: bad arguments (nothing sent).
    """
    lo, hi = RATE_RANGE
    if not (isinstance(rate_hz, (int, float)) and lo <= rate_hz <= hi):
        raise InputError(f"rate_hz must be in [{lo:g}, {hi:g}] Hz, got {rate_hz}")
    for name, v in (("duration", duration), ("stale_timeout", stale_timeout),
                    ("max_slew", max_slew), ("max_moment", max_moment)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a finite number > 0, got {v!r}")
    arm = pipeline.arm
    if layout.n_segments != arm.n_segments:
        raise InputError(f"layout has {layout.n_segments} segments, the arm {arm.n_segments}")
    if backend.n_chambers != layout.n_chambers:
        raise InputError(f"backend has {backend.n_chambers} chambers, the layout "
                         f"{layout.n_chambers}")
    advance: Callable[[float], Any] | None = getattr(frames, "advance", None)
    if not realtime and advance is None:
        raise InputError("realtime=False needs a simulated frame source (with advance(dt))")

    period = 1.0 / rate_hz
    n_grid = max(1, int(round(duration * rate_hz)))
    n_frames = arm.n_segments + 1
    rec = _Recorder(n_grid, arm.nq)
    wall = np.zeros(n_grid)
    periods = np.full(n_grid, np.nan)
    compute = np.zeros(n_grid)
    missed = np.zeros(n_grid, bool)
    pressures = np.zeros((n_grid, layout.n_chambers))
    saturated = np.zeros((n_grid, layout.n_segments), bool)

    last_p = backend.last_sent
    t_cmd: float | None = None
    last_stamp = -math.inf
    t_fresh: float | None = None
    t = now = 0.0
    k = 0
    reason = ""
    cause: BaseException | None = None
    gc_was_enabled = gc.isenabled()
    if realtime:
        gc.disable()  # no collector pauses inside the loop (everything is preallocated)
    start = time.perf_counter()
    deadline = start
    prev_begin = math.nan
    grid = 0
    skipped = 0
    try:
        while grid < n_grid:
            if realtime:
                wait_until(deadline, spin)
                begin = time.perf_counter()
                now = begin - start
            else:
                begin = time.perf_counter()
                now = grid * period
            # ---- frames in
            stamp, fr = frames.read()
            F = np.asarray(fr, dtype=float)
            if F.shape != (n_frames, 4, 4):
                raise Trip(f"frames: expected {n_frames} 4x4 transforms, got shape {F.shape}")
            if not (finite(F) and math.isfinite(stamp)):
                raise Trip(f"non-finite frames (lost markers?) at stamp {stamp}")
            if stamp > last_stamp:
                last_stamp, t_fresh = stamp, now
            elif t_fresh is not None and now - t_fresh > stale_timeout:
                raise Trip(f"stale frames: no timestamp newer than {last_stamp:.4f} for "
                            f"{now - t_fresh:.3f} s (stale_timeout {stale_timeout:g} s)")
            t = stamp if advance is not None else now  # a simulated world's own time
            # ---- estimator, reference, controller
            tick = pipeline.tick(t, F, stamp)  # checked above; the estimator takes the stack as is
            tau = np.asarray(tick.tau_a, dtype=float)
            if not finite(tau, tick.q, tick.dq, tick.q_des):
                raise Trip(f"non-finite controller output: tau_a = {tau.tolist()}")
            if np.abs(tau).max() > max_moment:
                raise Trip(f"|tau_a| = {np.abs(tau).max():.4g} N m above max_moment "
                            f"{max_moment:g} N m")
            # ---- allocation, checks, valves out
            alloc = layout.allocate(tau)
            p = alloc.pressures
            if not finite(p):
                raise Trip(f"non-finite pressures {p.tolist()}")
            dt_cmd = period if t_cmd is None else now - t_cmd
            jump = np.abs(p - last_p)
            if jump.max() > max_slew * dt_cmd + 1e-9:
                j = int(np.argmax(jump))
                raise Trip(f"slew limit {max_slew:g} bar/s: chamber {j} would jump "
                            f"{last_p[j]:.4g} -> {p[j]:.4g} bar in {dt_cmd:.4g} s")
            backend.send(p)
            sent = time.perf_counter()
            last_p, t_cmd = p, now
            # ---- log
            rec.add(t, tick)
            wall[k] = begin - start
            periods[k] = begin - prev_begin
            prev_begin = begin
            compute[k] = sent - begin
            pressures[k] = p
            saturated[k] = alloc.saturated
            # ---- the (simulated) world moves one period
            if advance is not None:
                advance(period)
            end = time.perf_counter()
            if realtime:
                deadline += period
                grid += 1
                if end > deadline:
                    missed[k] = True
                    skip = math.ceil((end - deadline) / period)
                    deadline += skip * period
                    skipped += min(skip, n_grid - grid)
                    grid += skip
            else:
                missed[k] = end - begin > period
                grid += 1
            k += 1
    except Trip as exc:
        reason = str(exc)
    except KeyboardInterrupt as exc:
        reason, cause = "interrupted (Ctrl-C)", exc
    except SafetyStop as exc:  # e.g. a backend's own slew check (it vented)
        reason, cause = first_line(exc), exc
    except HardwareError as exc:
        reason, cause = f"hardware error: {first_line(exc)}", exc
    except Exception as exc:  # noqa: BLE001 - anything else stops the loop too
        reason, cause = f"{type(exc).__name__}: {first_line(exc)}", exc
    finally:
        vent_error = vent_quietly(backend)
        if gc_was_enabled:
            gc.enable()
    wall_time = time.perf_counter() - start
    base = rec.log(arm, wall_time)
    log = HardwareLog(**{f.name: getattr(base, f.name) for f in fields(Log)},
                      wall=wall[:k], period=periods[:k], compute=compute[:k], missed=missed[:k],
                      pressures=pressures[:k], saturated=saturated[:k], rate_hz=float(rate_hz),
                      realtime=realtime, skipped=skipped)
    vent_text = ("valves vented" if vent_error is None
                 else f"VENTING FAILED ({vent_error}): check the valves")
    if reason:
        log.stop_reason = f"{reason} at t = {now:.3f} s; {vent_text}"
        err = SafetyStop(f"watchdog: {log.stop_reason}")
        err.log = log  # type: ignore[attr-defined]
        raise err from cause
    if vent_error is not None:
        err2 = HardwareError(f"run completed but {vent_text}")
        err2.log = log  # type: ignore[attr-defined]
        raise err2
    return log
