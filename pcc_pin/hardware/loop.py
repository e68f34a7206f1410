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

Simulated arms: :class:`SimulatedArm` (a :class:`~pcc_pin.hardware.frames.PlantFrames` with an
``advance(dt)`` hook). The loop calls ``frames.advance(period)`` once per tick, after the
send: the pressures last sent act on the plant through ``layout.moments`` (with
:class:`~pcc_pin.hardware.valves.SimulatedValves` the valves apply their own, with lag and dead time)
and the plant steps by exactly one period, whatever the wall clock did. Any frame source with
an ``advance(dt)`` method is stepped the same way.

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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..control.closed_loop import Log, _Recorder
from ..control.estimation import ConfigurationEstimator
from ..control.pipeline import ControlPipeline
from ..model.charts import get_chart
from ..errors import ConfigError, HardwareError, InputError, SafetyStop
from ..sim.plant import Plant
from .config import RATE_RANGE, Config, SectionConfig, load_config
from .frames import FrameSource, PlantFrames, ReplayFrames
from .valves import (
    ChamberLayout,
    CsvValves,
    ModbusValves,
    SimulatedValves,
    ValveBackend,
)
from .valves.check import check_valves

__all__ = ["HardwareLog", "SimulatedArm", "main_run", "main_valves_check",
           "make_pipeline", "make_plant", "open_backend", "open_frames", "run_hardware",
           "run_loop"]

_EXTRA = ("wall", "period", "compute", "missed", "pressures", "saturated")


# ------------------------------------------------------------------------------- pieces
class SimulatedArm(PlantFrames):
    """A simulated plant seen as motion capture and driven by the valves (see the module doc).

    Args:
        plant: the simulated arm; ``read()`` returns ``(plant.time, plant.frames())``.
        layout: chambers: pressures -> moments.
        backend: where the pressures come from (``last_sent``); may be attached later with
            :meth:`attach`. A :class:`SimulatedValves` on the same plant applies its own.
    """

    def __init__(self, plant: Plant, layout: ChamberLayout,
                 backend: ValveBackend | None = None) -> None:
        super().__init__(plant)
        self.layout = layout
        self.backend = backend

    def attach(self, backend: ValveBackend) -> None:
        self.backend = backend

    def advance(self, dt: float) -> None:
        """Apply the valves' moments and step the plant by ``dt`` [s]."""
        b = self.backend
        if isinstance(b, SimulatedValves) and b.plant is self.plant:
            b.update()
        elif b is not None:
            self.plant.apply(self.layout.moments(b.last_sent))
        self.plant.step(dt)


@dataclass
class HardwareLog(Log):
    """:class:`~pcc_pin.control.closed_loop.Log` plus, per tick: ``wall`` start [s] since the loop's start,
    ``period`` [s] since the previous tick's start (NaN for the first), ``compute`` [s] from
    the tick's start to the send returning, ``missed`` (the work ended after the next
    deadline), ``pressures`` (T, m) [bar] sent, ``saturated`` (T, n)."""

    wall: np.ndarray = field(default_factory=lambda: np.zeros(0))
    period: np.ndarray = field(default_factory=lambda: np.zeros(0))
    compute: np.ndarray = field(default_factory=lambda: np.zeros(0))
    missed: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    pressures: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    saturated: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    rate_hz: float = 0.0
    realtime: bool = True
    stop_reason: str = ""
    skipped: int = 0  # deadlines skipped after misses (real time): ticks + skipped = grid

    ARRAY_FIELDS: ClassVar[tuple[str, ...]] = Log.ARRAY_FIELDS + _EXTRA
    META_FIELDS: ClassVar[dict[str, Any]] = {**Log.META_FIELDS, "rate_hz": float,
                                             "realtime": bool, "stop_reason": str,
                                             "skipped": int}

    # -------------------------------------------------------------------- statistics
    def timing(self) -> dict[str, float]:
        """Loop timing [s]: median/p99/max period and compute time, jitter (std of the
        period), misses (count)."""
        per = self.period[np.isfinite(self.period)]
        comp = self.compute

        def q(a: np.ndarray, p: float) -> float:
            return float(np.percentile(a, p)) if a.size else math.nan

        return {"period_median": q(per, 50), "period_p99": q(per, 99),
                "period_max": float(per.max()) if per.size else math.nan,
                "jitter": float(per.std()) if per.size else math.nan,
                "compute_median": q(comp, 50), "compute_p99": q(comp, 99),
                "compute_max": float(comp.max()) if comp.size else math.nan,
                "misses": int(self.missed.sum()), "skipped": int(self.skipped),
                "ticks": int(self.t.size)}

    def tracking_rms(self) -> dict[str, float]:
        """RMS tip error [m] and RMS configuration error [rad] over the log (in
        ``phi_theta`` on the curvature vectors ``theta (cos phi, sin phi)``, where phi is
        meaningless when straight)."""
        if not self.t.size:
            return {"tip": math.nan, "q": math.nan}
        chart = get_chart(self.coordinates)
        q, qd = chart.to_curvature(self.q), chart.to_curvature(self.q_des)
        return {"tip": float(np.sqrt(np.mean(self.tip_error ** 2))),
                "q": float(np.sqrt(np.mean((q - qd) ** 2)))}

    def timing_table(self) -> str:
        s = self.timing()
        nominal = 1e3 / self.rate_hz if self.rate_hz else math.nan
        mode = "real time" if self.realtime else "as fast as possible (not real time)"
        miss = s["misses"] / s["ticks"] * 100 if s["ticks"] else 0.0
        return "\n".join([
            f"loop timing: {self.rate_hz:g} Hz ({nominal:.3f} ms), {s['ticks']} ticks, {mode}",
            "  [ms]          median      p99      max",
            f"  period      {1e3 * s['period_median']:8.3f} {1e3 * s['period_p99']:8.3f} "
            f"{1e3 * s['period_max']:8.3f}",
            f"  compute     {1e3 * s['compute_median']:8.3f} {1e3 * s['compute_p99']:8.3f} "
            f"{1e3 * s['compute_max']:8.3f}",
            f"  jitter (std) {1e3 * s['jitter']:.3f} ms; deadline misses {s['misses']} "
            f"({miss:.2f} %), periods skipped {s['skipped']}"])

    def summary(self) -> str:
        """Timing table, tracking RMS, pressures, and the stop reason if any."""
        r = self.tracking_rms()
        peak = float(self.pressures.max()) if self.pressures.size else math.nan
        sat = 100 * float(self.saturated.any(axis=1).mean()) if self.saturated.size else 0.0
        lines = [self.timing_table(),
                 f"tracking RMS: tip {1e3 * r['tip']:.2f} mm, q {r['q']:.4f} rad; "
                 f"peak pressure {peak:.3f} bar; saturated {sat:.1f} % of ticks"]
        if self.stop_reason:
            lines.append(f"stopped: {self.stop_reason}")
        return "\n".join(lines)

class _Trip(Exception):
    """A watchdog condition (internal)."""


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _vent(backend: ValveBackend) -> str | None:
    """Vent; return None, or why it failed (never raises)."""
    try:
        backend.vent()
        return None
    except Exception as exc:  # noqa: BLE001 - reported in the stop message
        return f"{type(exc).__name__}: {_first_line(exc)}"


def _wait_until(deadline: float, spin: float) -> None:
    remaining = deadline - time.perf_counter()
    if remaining > spin:
        time.sleep(remaining - spin)
    while time.perf_counter() < deadline:
        pass


def _finite(*arrays: np.ndarray) -> bool:
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


# ------------------------------------------------------------------------------ the loop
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
                _wait_until(deadline, spin)
                begin = time.perf_counter()
                now = begin - start
            else:
                begin = time.perf_counter()
                now = grid * period
            # ---- frames in
            stamp, fr = frames.read()
            F = np.asarray(fr, dtype=float)
            if F.shape != (n_frames, 4, 4):
                raise _Trip(f"frames: expected {n_frames} 4x4 transforms, got shape {F.shape}")
            if not (_finite(F) and math.isfinite(stamp)):
                raise _Trip(f"non-finite frames (lost markers?) at stamp {stamp}")
            if stamp > last_stamp:
                last_stamp, t_fresh = stamp, now
            elif t_fresh is not None and now - t_fresh > stale_timeout:
                raise _Trip(f"stale frames: no timestamp newer than {last_stamp:.4f} for "
                            f"{now - t_fresh:.3f} s (stale_timeout {stale_timeout:g} s)")
            t = stamp if advance is not None else now  # a simulated world's own time
            # ---- estimator, reference, controller
            tick = pipeline.tick(t, F, stamp)  # checked above; the estimator takes the stack as is
            tau = np.asarray(tick.tau_a, dtype=float)
            if not _finite(tau, tick.q, tick.dq, tick.q_des):
                raise _Trip(f"non-finite controller output: tau_a = {tau.tolist()}")
            if np.abs(tau).max() > max_moment:
                raise _Trip(f"|tau_a| = {np.abs(tau).max():.4g} N m above max_moment "
                            f"{max_moment:g} N m")
            # ---- allocation, checks, valves out
            alloc = layout.allocate(tau)
            p = alloc.pressures
            if not _finite(p):
                raise _Trip(f"non-finite pressures {p.tolist()}")
            dt_cmd = period if t_cmd is None else now - t_cmd
            jump = np.abs(p - last_p)
            if jump.max() > max_slew * dt_cmd + 1e-9:
                j = int(np.argmax(jump))
                raise _Trip(f"slew limit {max_slew:g} bar/s: chamber {j} would jump "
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
    except _Trip as exc:
        reason = str(exc)
    except KeyboardInterrupt as exc:
        reason, cause = "interrupted (Ctrl-C)", exc
    except SafetyStop as exc:  # e.g. a backend's own slew check (it vented)
        reason, cause = _first_line(exc), exc
    except HardwareError as exc:
        reason, cause = f"hardware error: {_first_line(exc)}", exc
    except Exception as exc:  # noqa: BLE001 - anything else stops the loop too
        reason, cause = f"{type(exc).__name__}: {_first_line(exc)}", exc
    finally:
        vent_error = _vent(backend)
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


# ---------------------------------------------------------------------- from a config
def make_pipeline(config: Config) -> ControlPipeline:
    """The pipeline of ``config``: its estimator differentiates on frame timestamps, through
    a low-pass of ``controller.velocity_cutoff_hz`` (default 200 Hz: raw differences spike
    when a segment passes through straight, where phi jumps, and the spike reaches the
    valves)."""
    arm = config.arm
    est = ConfigurationEstimator(arm.n_segments, arm.coordinates,
                                 cutoff_hz=config.controller.velocity_cutoff_hz)
    return ControlPipeline(arm, config.make_reference(), controller=config.make_controller(),
                           estimator=est, blend_time=config.reference.blend_time)


def make_plant(config: Config, options: SectionConfig | dict | None = None) -> Plant:
    """The simulated plant of ``options`` (``plant``, ``links_per_segment``, ``max_step``;
    default: the config's simulated backend or frames) for the configured arm.

    ``"discretized"``: :class:`~pcc_pin.sim.DiscretizedArm` with the arm's lengths, masses,
    base and gravity and ``links_per_segment`` links per segment; in each bending direction
    its joints are in series, so each has ``links_per_segment`` times the PCC stiffness and
    damping (then its PCC fit gives back the arm's).
    """
    from ..sim import DiscretizedArm, PCCPlant

    if options is None:
        options = config.backend if config.backend.kind == "simulated" else config.frames
    opts = options.options if isinstance(options, SectionConfig) else dict(options)
    arm = config.arm
    if opts["plant"] == "pcc":
        return PCCPlant(arm, max_step=opts["max_step"])
    n = opts["links_per_segment"]
    return DiscretizedArm(arm.n_segments, arm.lengths, arm.masses, links_per_segment=n,
                          stiffness=n * arm.stiffnesses, damping=n * arm.dampings,
                          base=arm.base, gravity=arm.gravity_vector, max_step=opts["max_step"])


def open_backend(config: Config, plant: Plant | None = None) -> ValveBackend:
    """Open the configured valves (a Modbus terminal connects here). ``plant``: the simulated
    plant (needed by ``simulated``; gives ``csv`` its clock)."""
    b, layout = config.backend, config.layout
    p_min, p_max = layout.p_min, config.loop.max_pressure
    if b.kind == "modbus":
        return ModbusValves(b["host"], b["port"], n_chambers=layout.n_chambers,
                            register_map=b["register_map"], unit_id=b["unit_id"],
                            scale=b["scale"], byte_order=b["byte_order"], timeout=b["timeout"],
                            p_min=p_min, p_max=p_max)
    if b.kind == "csv":
        clock = (lambda: float(plant.time)) if plant is not None else time.monotonic
        return CsvValves(b["path"], layout.n_chambers, p_min=p_min, p_max=p_max, clock=clock)
    if plant is None:
        raise InputError("the simulated backend needs its plant")
    return SimulatedValves(plant, layout, lag=b["lag"], dead_time=b["dead_time"])


def open_frames(config: Config, plant: Plant | None = None,
                backend: ValveBackend | None = None) -> FrameSource:
    """The configured frame source: a :class:`SimulatedArm` on ``plant`` driven by
    ``backend``, or a :class:`~pcc_pin.hardware.frames.ReplayFrames`."""
    if config.frames.kind == "replay":
        return ReplayFrames(config.frames["path"])
    if plant is None:
        raise InputError("simulated frames need a plant")
    return SimulatedArm(plant, config.layout, backend)


def run_hardware(config: Config | str | Path, *, dry_run: bool = False,
                 duration: float | None = None, realtime: bool | None = None,
                 csv_path: str | Path | None = None) -> HardwareLog:
    """Validate ``config`` (a :class:`Config` or a TOML path), open the valves and frames,
    run :func:`run_loop`, close everything (closing vents again).

    Args:
        dry_run: CSV valves (``csv_path``, else the config's CSV ``path``, else
            ``dry_run.csv``) and simulated frames of the configured arm, stepped with the
            commanded pressures through the chamber layout (the loop closes).
        duration, realtime: override ``loop.duration`` / ``loop.realtime``.

    Raises:
        ConfigError: bad configuration (nothing opened, nothing sent).
        HardwareError: the valves cannot be opened (nothing sent).
        SafetyStop: the watchdog stopped the run (see :func:`run_loop`).
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    if dry_run:
        cfg = cfg.for_dry_run(csv_path)
    dur = cfg.loop.duration if duration is None else duration
    if not (isinstance(dur, (int, float)) and math.isfinite(dur) and dur > 0):
        raise ConfigError(f"duration: expected a number > 0, got {dur!r}")
    rt = cfg.loop.realtime if realtime is None else bool(realtime)
    if not rt and cfg.frames.kind != "simulated":
        raise ConfigError("loop.realtime: false needs frames.kind = 'simulated'")
    if not rt and cfg.backend.kind == "modbus":
        raise ConfigError("loop.realtime: false is not allowed with backend.kind = 'modbus'")
    pipeline = make_pipeline(cfg)
    plant = make_plant(cfg) if cfg.frames.kind == "simulated" else None
    backend = open_backend(cfg, plant)
    ok = False
    try:
        frames = open_frames(cfg, plant, backend)
        try:
            log = run_loop(pipeline, cfg.layout, backend, frames, rate_hz=cfg.loop.rate_hz,
                           duration=dur, stale_timeout=cfg.loop.stale_timeout,
                           max_slew=cfg.loop.max_slew_bar_per_s,
                           max_moment=cfg.loop.max_moment, realtime=rt)
            ok = True
        finally:
            frames.close()
    finally:
        try:
            backend.close()
        except Exception as exc:  # noqa: BLE001
            if ok:
                raise HardwareError(f"closing the valves failed: {_first_line(exc)}") from exc
    log.meta.update(config=cfg.source, dry_run=dry_run, backend=cfg.backend.kind,
                    frames=cfg.frames.kind)
    return log


# --------------------------------------------------------------------- CLI entry points
def main_run(config_path: str | Path, dry_run: bool = False, duration: float | None = None,
             log_path: str | Path | None = None, *, realtime: bool | None = None,
             csv_path: str | Path | None = None, out: Callable[[str], Any] = print) -> int:
    """``pcc-pin run CONFIG [--dry-run] [--duration S] [--log FILE.npz]``.

    Prints what runs, then the loop timing table and the tracking RMS; saves the log if
    ``log_path``. Returns 0. On a watchdog stop prints the partial summary, saves the
    partial log, and re-raises the :class:`SafetyStop` (one line: the reason).

    Raises:
        ConfigError, HardwareError, SafetyStop: one-line messages for the CLI.
    """
    cfg = load_config(config_path)
    shown = cfg.for_dry_run(csv_path) if dry_run else cfg
    dur = cfg.loop.duration if duration is None else duration
    target = {"modbus": lambda b: f"Modbus/TCP {b['host']}:{b['port']}",
              "csv": lambda b: f"CSV {b['path']}",
              "simulated": lambda b: f"simulated valves ({b['plant']} plant)"}[shown.backend.kind]
    plant = f" ({shown.frames['plant']} plant)" if shown.frames.kind == "simulated" else ""
    out(f"{'dry run' if dry_run else 'run'} {cfg.source}: {cfg.arm.n_segments} segments, "
        f"{cfg.layout.n_chambers} chambers, reference {cfg.reference.kind}, "
        f"{cfg.loop.rate_hz:g} Hz for {dur:g} s; valves -> {target(shown.backend)}; "
        f"frames: {shown.frames.kind}{plant}")
    try:
        log = run_hardware(cfg, dry_run=dry_run, duration=duration, realtime=realtime,
                           csv_path=csv_path)
    except (SafetyStop, HardwareError) as exc:
        partial = getattr(exc, "log", None)
        if partial is not None:
            out(partial.summary())
            if log_path is not None:
                out(f"partial log written to {partial.save(log_path)}")
        raise
    out(log.summary())
    if log_path is not None:
        out(f"log written to {log.save(log_path)}")
    return 0


def main_valves_check(host: str | None = None, port: int | None = None, *,
                      config_path: str | Path | None = None, n_chambers: int | None = None,
                      ramp_to_bar: float = 0.3, ramp_time: float = 1.0, rate_hz: float = 50.0,
                      unit_id: int | None = None, register_map: Sequence[int] | None = None,
                      timeout: float | None = None, scale: float | None = None,
                      out: Callable[[str], Any] = print) -> int:
    """``pcc-pin valves-check [HOST] [--port P] [--config FILE] ...``: ramp each valve in turn
    (:func:`~pcc_pin.hardware.valves.check.check_valves`), vent. Settings not given come from the
    config's ``[backend]`` (kind ``modbus``) and ``[chambers]``, else the defaults (port 502,
    12 chambers, unit 1, registers 0..n-1, timeout 0.5 s, 1000 counts/bar).

    Returns 0 if every valve read back what was sent and the terminal ended vented, else 1.

    Raises:
        ConfigError: bad config, or no host. HardwareError: the terminal failed (vented).
    """
    d: dict[str, Any] = {"port": 502, "n_chambers": 12, "unit_id": 1, "register_map": None,
                         "timeout": 0.5, "scale": 1000.0, "p_max": 2.0, "host": None}
    if config_path is not None:
        cfg = load_config(config_path)
        if cfg.backend.kind != "modbus":
            raise ConfigError(f"backend.kind: expected 'modbus' for a valves check, got "
                              f"{cfg.backend.kind!r}")
        d.update({k: cfg.backend[k] for k in ("host", "port", "unit_id", "register_map",
                                             "timeout", "scale")},
                 n_chambers=cfg.layout.n_chambers, p_max=cfg.loop.max_pressure)
    given = {"host": host, "port": port, "n_chambers": n_chambers, "unit_id": unit_id,
             "register_map": register_map, "timeout": timeout, "scale": scale}
    d.update({k: v for k, v in given.items() if v is not None})
    if not d["host"]:
        raise ConfigError("host: missing (give a host or a config with backend.host)")
    report = check_valves(d["host"], d["port"], d["n_chambers"], ramp_to_bar, ramp_time,
                          rate_hz, d["unit_id"], d["register_map"], out, timeout=d["timeout"],
                          scale=d["scale"], p_max=d["p_max"])
    return 0 if report["ok"] else 1
