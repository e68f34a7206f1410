"""The rig a configuration describes: valves, frames and plant built from a
:class:`~pcc_pin.hardware.config.Config`, and :func:`run_hardware`, which runs the loop on them
with the configuration's pipeline or the caller's (:mod:`~pcc_pin.hardware.pipelines`).

:class:`SimulatedArm` is the simulated stand-in for an arm driven by valves: a simulated
plant the loop steps, seen as frames through :class:`~pcc_pin.hardware.frames.PlantFrames`.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..control.log import HardwareLog
from ..control.loop import check_pipeline
from ..control.recorder import TickRecorder, row_bytes
from ..errors import ConfigError, HardwareError, InputError
from ..sim.plant import Plant
from ..validation import output_file
from .config import Config, SectionConfig, load_config
from .config.sections import frame_check
from .frames import FrameSource, PlantFrames, ReplayFrames
from .loop import Command, Pipeline, World, run_loop
from .motors import CsvMotors, SimulatedTendonArm, TendonDrive
from .pipelines import make_pipeline, own_pipeline
from .realtime import is_mode
from .signals import StopRequest, stop_scope
from .valves import ChamberLayout, CsvValves, ModbusValves, SimulatedValves, ValveBackend
from .watchdog import Limits, first_line

__all__ = ["MAX_DURATION", "SimulatedArm", "check_log_path", "make_limits", "make_plant",
           "open_backend", "open_frames", "open_recorder", "prepare", "rms_window",
           "run_configured", "run_hardware"]

MAX_DURATION = 86400.0  # [s] the longest run (loop.duration's range, and --duration's)


class SimulatedArm:
    """A simulated plant driven by valves that do not model it: the moments of the pressures
    last sent, ``layout.moments(backend.last_sent)``, act on ``plant`` while the loop steps it
    (its ``world``; :class:`SimulatedValves` are their own world, with lag and dead time)."""

    def __init__(self, plant: Plant, layout: ChamberLayout, backend: ValveBackend) -> None:
        self.plant, self.layout, self.backend = plant, layout, backend

    def step(self, dt: float) -> None:
        """Apply the last command's moments and step the plant by ``dt`` [s]."""
        self.plant.apply(self.layout.moments(self.backend.last_sent))
        self.plant.step(dt)


def make_plant(config: Config, options: SectionConfig | dict | None = None) -> Plant:
    """The simulated plant of ``options`` (``plant``, ``links_per_segment``, ``max_step``;
    default: the config's simulated backend or frames) for the configured arm.

    ``"discretized"``: :class:`~pcc_pin.sim.DiscretizedArm` with the arm's lengths, masses,
    base and gravity and ``links_per_segment`` links per segment; in each bending direction
    its joints are in series, so each has ``links_per_segment`` times the PCC stiffness and
    damping (then its PCC fit gives back the arm's). Both touch the config's ``scene`` (the
    links then with the arm's tube radius); the PCC plant records its contacts (saved beside
    the log by :func:`run_configured`). With ``reference.kind = "force"`` the PCC plant also
    touches the reference's surface (a plane).
    """
    from ..sim import DiscretizedArm, PCCPlant

    if options is None:
        options = config.backend if config.backend.kind == "simulated" else config.frames
    opts = options.options if isinstance(options, SectionConfig) else dict(options)
    arm = config.arm
    surface = config.reference.force
    if isinstance(config.layout, TendonDrive):  # the tendons' stiffness needs a PCC plant
        from ..sim.tendon_plant import TendonPlant

        if surface is not None:
            raise ConfigError("reference.kind: 'force' is not simulated on a tendon arm's "
                              "plant (no surface there)")
        return TendonPlant(arm, config.layout.transmission, max_step=opts["max_step"])
    scene = config.scene
    if opts["plant"] == "pcc":
        if surface is not None:  # a force reference's surface: the plant presses on it
            from ..sim.scene import Scene, plane

            scene = Scene([plane(surface.surface, surface.normal, "surface"),
                           *(() if scene is None else scene.obstacles)])
        return PCCPlant(arm, max_step=opts["max_step"], scene=scene,
                        record_contacts=scene is not None)
    if surface is not None:
        raise ConfigError("frames.plant: reference.kind = 'force' simulates its surface on the "
                          "PCC plant only (plant = 'pcc')")
    n = opts["links_per_segment"]
    tube = {} if scene is None else {"radius": float(arm.radii.max()), "record_contacts": True}
    return DiscretizedArm(arm.n_segments, arm.lengths, arm.masses, links_per_segment=n,
                          stiffness=n * arm.stiffnesses, damping=n * arm.dampings,
                          base=arm.base, gravity=arm.gravity_vector, max_step=opts["max_step"],
                          scene=scene, **tube)


def open_backend(config: Config, plant: Plant | None = None) -> ValveBackend:
    """Open the configured valves (a Modbus terminal is locked, connected and its watchdog
    armed here). ``plant``: the simulated plant (needed by ``simulated``; gives ``csv`` its
    clock)."""
    b, layout = config.backend, config.layout
    if isinstance(layout, TendonDrive):
        return _open_motors(config, plant)
    p_min, p_max = layout.p_min, config.loop.max_pressure
    if b.kind == "modbus":
        return ModbusValves(b["host"], b["port"], n_chambers=layout.n_chambers,
                            register_map=b["register_map"], unit_id=b["unit_id"],
                            scale=b["scale"], byte_order=b["byte_order"], timeout=b["timeout"],
                            p_min=p_min, p_max=p_max, watchdog_writes=b["watchdog_writes"],
                            heartbeat_register=b["heartbeat_register"],
                            read_back_every=b["read_back_every"])
    if b.kind == "csv":
        clock = (lambda: float(plant.time)) if plant is not None else time.monotonic
        return CsvValves(b["path"], layout.n_chambers, p_min=p_min, p_max=p_max, clock=clock)
    if plant is None:
        raise InputError("the simulated backend needs its plant")
    return SimulatedValves(plant, layout, lag=b["lag"], dead_time=b["dead_time"])


def _open_motors(config: Config, plant: Plant | None) -> ValveBackend:
    """A tendon arm's motors: CSV (dry run) or Dynamixel servos, within the tendons'
    limits (checked <= ``loop.max_pressure`` [rad] by the loader)."""
    b, limits = config.backend, config.layout.limits  # type: ignore[union-attr]
    if b.kind == "csv":
        clock = (lambda: float(plant.time)) if plant is not None else time.monotonic
        return CsvMotors(b["path"], limits, clock=clock)
    from .motors.dynamixel import DynamixelMotors

    return DynamixelMotors(b["device"], b["ids"], limits, baudrate=b["baudrate"],
                           zero_ticks=np.rint(b["zero_ticks"]).astype(int),
                           signs=np.sign(b["signs"]).astype(int),
                           read_back_every=b["read_back_every"], timeout=b["timeout"],
                           guardian=b["guardian"])


def open_frames(config: Config, plant: Plant | None = None) -> FrameSource:
    """The configured frame source: :class:`~pcc_pin.hardware.frames.PlantFrames` of the
    simulated ``plant``, a :class:`~pcc_pin.hardware.frames.ReplayFrames` or a
    :class:`~pcc_pin.hardware.mocap.MotionCaptureFrames` (connected here)."""
    f = config.frames
    if f.kind == "replay":
        return ReplayFrames(f["path"], f["units"])
    if f.kind == "motioncapture":
        from .calibration import load_offsets
        from .mocap import MotionCaptureFrames

        offsets = load_offsets(f["offsets"], f["bodies"]) if f["offsets"] else None
        return MotionCaptureFrames(f["system"], f["bodies"], f["host"], options=f["options"],
                                   scale=f["scale"], offsets=offsets,
                                   connect_timeout=f["connect_timeout"])
    if plant is None:
        raise InputError("simulated frames need a plant")
    return PlantFrames(plant)


def make_limits(config: Config) -> Limits:
    """The watchdog limits of ``config.loop``."""
    lc = config.loop
    return Limits(stale_timeout=lc.stale_timeout, max_slew=lc.max_slew_bar_per_s,
                  max_moment=lc.max_moment, max_force=lc.max_force,
                  max_tip_force=lc.max_tip_force, max_period=lc.max_period,
                  max_misses=lc.max_misses, max_call_time=lc.max_call_time)


def _memory_limit() -> int:
    """Bytes of log a run may keep in memory: a quarter of the RAM, at most 2 GiB."""
    try:
        ram = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        ram = 8 << 30
    return min(2 << 30, ram // 4)


def open_recorder(config: Config, duration: float, *, log_path: str | Path | None = None,
                  keep: bool = True, realtime: bool | str | None = None,
                  meta: dict | None = None) -> TickRecorder:
    """The run's recorder, checked against what ``duration`` [s] needs: memory for the kept
    rows (``keep``), disk space for the streamed ones (``log_path``, created now, so an
    unwritable path fails before anything is opened).

    Raises:
        ConfigError: the rows would not fit (the message says how much, and what to do).
        InputError: ``log_path`` cannot be created, or ends in ``.npz`` (the streamed log is
            not a zip archive).
    """
    arm, lc = config.arm, config.loop
    need = math.ceil(duration * lc.rate_hz) * row_bytes(arm.nq, config.layout.n_chambers,
                                                        arm.n_segments)
    if keep and need > _memory_limit():
        raise ConfigError(f"duration: {duration:g} s at {lc.rate_hz:g} Hz keeps "
                          f"{need / 2**30:.1f} GiB of log in memory (at most "
                          f"{_memory_limit() / 2**30:.1f} GiB): stream it to a file instead "
                          "(pcc-pin run --log FILE), or shorten the run")
    path = None if log_path is None else check_log_path(log_path)
    if path is not None:
        folder = path.parent if str(path.parent) else Path(".")
        free = shutil.disk_usage(folder).free if folder.is_dir() else math.inf
        if need + (64 << 20) > free:
            raise ConfigError(f"duration: {duration:g} s at {lc.rate_hz:g} Hz writes "
                              f"{need / 2**30:.1f} GiB of log, {free / 2**30:.1f} GiB free in "
                              f"{folder}")
    try:
        rt = lc.realtime if realtime is None else realtime
        return TickRecorder(arm, config.layout.n_chambers, lc.rate_hz, realtime=rt is not False,
                            path=path,
                            keep=keep, meta=meta)
    except OSError as exc:
        raise InputError(f"log_path (--log): cannot create {str(path)!r}: "
                         f"{exc.strerror or exc}") from None


def check_log_path(log_path: str | Path) -> Path:
    """``log_path`` (``--log``) as the streamed log's file: writable
    (:func:`~pcc_pin.validation.output_file`), and not an ``.npz`` (the hardware log is
    streamed, not a zip archive).

    Raises:
        InputError: naming ``log_path (--log)``.
    """
    path = output_file(log_path, "log_path (--log)")
    if path.suffix.lower() == ".npz":
        raise InputError(f"log_path (--log): {str(path)!r}: the hardware log is streamed to "
                         "disk as it grows, not an .npz archive: give another name, e.g. "
                         "run.log (pcc-pin view and Log.load read it)")
    return path


def check_duration(config: Config, duration: float | None) -> float:
    """``duration`` (default ``loop.duration``) [s], checked: a number in (0, 86400]."""
    dur = config.loop.duration if duration is None else duration
    if not (isinstance(dur, (int, float)) and not isinstance(dur, bool)
            and math.isfinite(dur) and 0 < dur <= MAX_DURATION):
        raise ConfigError(f"duration (--duration): expected a number in (0, {MAX_DURATION:g}] "
                          f"[s], got {dur!r}")
    return float(dur)


def _open_io(cfg: Config, plant: Plant | None, recorder: TickRecorder, stop: StopRequest
             ) -> tuple[FrameSource, ValveBackend, World | None]:
    """Open the frames, then the valves (last: nothing is sent before everything else is
    ready), and the simulated world the loop steps (simulated frames: the simulated valves
    themselves, else a :class:`SimulatedArm` driven by the valves); on any failure close what
    was opened and discard the log (the run never started)."""
    try:
        frames = open_frames(cfg, plant)
        try:
            stop.raise_if_requested("before the run: nothing sent")
            backend = open_backend(cfg, plant)
        except BaseException:
            frames.close()
            raise
    except BaseException:
        recorder.discard()
        raise
    world: World | None = None
    if plant is not None:  # simulated valves model their chambers on the plant themselves
        if isinstance(cfg.layout, TendonDrive):
            world = SimulatedTendonArm(plant, backend)  # type: ignore[arg-type]
        else:
            world = backend if cfg.backend.kind == "simulated" else \
                SimulatedArm(plant, cfg.layout, backend)  # type: ignore[assignment]
    return frames, backend, world


def rms_window(config: Config, duration: float, reference: bool = True) -> tuple[float, str]:
    """Start [s] of the summary's RMS window for a run of ``duration`` [s], and why there:
    :func:`~pcc_pin.control.metrics.default_settle`'s rule (10 s in, or half a run shorter
    than 20 s), or later, after the reference's blend (``reference.blend_time``) if that ends
    before the run does (``reference``: the configuration's runs, not the caller's
    pipeline)."""
    from types import SimpleNamespace

    from ..control.metrics import default_settle

    settle = default_settle(SimpleNamespace(t=np.array([0.0, duration])))  # type: ignore[arg-type]
    why = "10 s in: metrics.default_settle" if duration >= 20 else \
        "the second half: metrics.default_settle"
    ref = config.reference
    if reference and ref.kind != "posture" and settle < ref.blend_time < duration:
        return float(ref.blend_time), "after the blend: reference.blend_time"
    return float(settle), why


def run_configured(cfg: Config, pipeline: Pipeline, duration: float, *, realtime: bool | str,
                   log_path: str | Path | None = None, keep: bool = True,
                   meta: dict | None = None, command: Command | None = None,
                   say: Callable[[str], object] | None = None, stop: StopRequest | None = None
                   ) -> HardwareLog:
    """Open the log, the frames and then the valves of ``cfg`` (checked already), run
    :func:`~pcc_pin.hardware.loop.run_loop` on ``pipeline`` (and ``command``, a program of
    pressures), close everything: ``run`` and ``identify`` both go through here. ``say``:
    where the real-time line goes (see :func:`~pcc_pin.hardware.loop.run_loop`); ``stop``:
    the caller's stop signals (default: a scope of its own).

    Raises:
        as :func:`run_hardware`.
    """
    with stop_scope(stop) as stop:
        plant = make_plant(cfg) if cfg.frames.kind == "simulated" else None
        recorder = open_recorder(cfg, duration, log_path=log_path, keep=keep, realtime=realtime,
                                 meta=meta)
        frames, backend, world = _open_io(cfg, plant, recorder, stop)
        ok = False
        try:
            try:
                log = run_loop(pipeline, cfg.layout, backend, frames, rate_hz=cfg.loop.rate_hz,
                               duration=duration, world=world, limits=make_limits(cfg),
                               realtime=realtime,
                               plausible=frame_check(cfg.arm, cfg.frames), recorder=recorder,
                               command=command, priority=cfg.loop.realtime_priority,
                               cpu=cfg.loop.realtime_cpu, say=say, stop=stop)
                ok = True
            finally:
                frames.close()
                record = getattr(plant, "contact_record", None)
                if record is not None and log_path is not None:
                    record.save(record.beside(log_path))  # with the plant's scene and model
        finally:
            try:
                backend.close()  # the loop vented already: no second attempt
            except Exception as exc:  # noqa: BLE001 - after a stop, the stop is the news
                if ok:
                    raise HardwareError(f"closing the valves failed: {first_line(exc)}") \
                        from exc
    return log


def prepare(config: Config | str | Path, *, dry_run: bool = False,
            duration: float | None = None, realtime: bool | str | None = None,
            csv_path: str | Path | None = None) -> tuple[Config, float, bool | str]:
    """The configuration of a run (``dry_run``: CSV valves, simulated frames), its duration
    and mode, checked: what :func:`run_hardware` (and ``identify``) do before opening
    anything.

    Raises:
        ConfigError: bad configuration, duration or mode.
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    if dry_run:
        cfg = cfg.for_dry_run(csv_path)
    dur = check_duration(cfg, duration)
    if realtime is not None and not is_mode(realtime):
        raise ConfigError(f"realtime (--realtime): expected true, false or 'required', got "
                          f"{realtime!r}")
    rt = cfg.loop.realtime if realtime is None else realtime
    if rt is False and cfg.frames.kind != "simulated":
        raise ConfigError("loop.realtime: false needs frames.kind = 'simulated'")
    if rt is False and cfg.backend.kind in ("modbus", "dynamixel"):
        raise ConfigError(f"loop.realtime: false is not allowed with backend.kind = "
                          f"{cfg.backend.kind!r}")
    return cfg, dur, rt


def run_hardware(config: Config | str | Path, *, dry_run: bool = False,
                 duration: float | None = None, realtime: bool | str | None = None,
                 csv_path: str | Path | None = None, log_path: str | Path | None = None,
                 keep: bool = True, say: Callable[[str], object] | None = None,
                 stop: StopRequest | None = None, pipeline: Pipeline | None = None
                 ) -> HardwareLog:
    """Validate ``config`` (a :class:`Config` or a TOML path), open the log, the valves and
    the frames, run :func:`~pcc_pin.hardware.loop.run_loop`, close everything.

    Everything that can be checked is checked before the valves are opened: the
    configuration, ``duration``, the reference (reach, curvature limit), the memory or disk
    space the log needs, ``log_path``.

    Args:
        dry_run: CSV valves (``csv_path``, default ``os.devnull``: no file) and simulated
            frames of the configured arm, stepped with the commanded pressures through the
            chamber layout (the loop closes).
        duration, realtime: override ``loop.duration`` / ``loop.realtime``.
        log_path: stream the log to this file (:class:`~pcc_pin.hardware.log.TickRecorder`).
        keep: keep the rows in memory (the returned log has them; else only its statistics).
        say: where the real-time line goes (:func:`~pcc_pin.hardware.loop.run_loop`).
        stop: the caller's stop signals (default: a scope of its own, from here on).
        pipeline: a controller of the caller's in place of the configuration's
            ``[controller]`` and ``[reference]`` (:func:`~.pipelines.own_pipeline`: the law
            :func:`~pcc_pin.control.closed_loop.run_closed_loop` ran in simulation, a fresh
            instance of it (a used one carries its estimator's and its own state over)); its
            commands pass the same watchdog, limits and chamber allocation. Any pipeline's
            rate and reference are checked first (:func:`~pcc_pin.control.loop.check_pipeline`).

    Returns:
        The log; its summary's RMS window is :func:`rms_window` (``meta["rms_window"]``).

    Raises:
        ConfigError, InputError: bad configuration or arguments (nothing opened, nothing sent).
        HardwareError: the valves cannot be opened (nothing sent).
        SafetyStop: the watchdog stopped the run (see :func:`~pcc_pin.hardware.loop.run_loop`);
            SignalStop: a stop signal (also before the run: then nothing was sent).
    """
    cfg, dur, rt = prepare(config, dry_run=dry_run, duration=duration, realtime=realtime,
                           csv_path=csv_path)
    with stop_scope(stop) as stop:
        meta = {"config": cfg.source, "dry_run": dry_run, "backend": cfg.backend.kind,
                "frames": cfg.frames.kind,
                "rms_window": list(rms_window(cfg, dur, reference=pipeline is None))}
        if pipeline is None:
            pipeline = make_pipeline(cfg)
        else:
            meta["pipeline"] = f"{type(pipeline).__module__}.{type(pipeline).__qualname__}"
            pipeline = own_pipeline(cfg, pipeline)
        check_pipeline(pipeline, cfg.loop.rate_hz, dur)  # before anything opens
        return run_configured(cfg, pipeline, dur, realtime=rt, log_path=log_path, keep=keep,
                              meta=meta, say=say, stop=stop)
