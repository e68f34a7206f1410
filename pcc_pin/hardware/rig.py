"""The rig a configuration describes: valves, frames, pipeline and plant built from a
:class:`~pcc_pin.hardware.config.Config`, and :func:`run_hardware`, which runs the loop on them.

:class:`SimulatedRig` is the simulated stand-in for an arm with its motion capture: a
simulated plant seen as frames and driven by the valves' pressures.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from ..control.estimation import ConfigurationEstimator
from ..control.pipeline import ControlPipeline
from ..errors import ConfigError, HardwareError, InputError
from ..sim.plant import Plant
from .config import Config, SectionConfig, load_config
from .frames import FrameSource, PlantFrames, ReplayFrames
from .log import HardwareLog
from .loop import run_loop
from .valves import ChamberLayout, CsvValves, ModbusValves, SimulatedValves, ValveBackend
from .watchdog import first_line

__all__ = ["SimulatedRig", "make_pipeline", "make_plant", "open_backend", "open_frames",
           "run_hardware"]


class SimulatedRig(PlantFrames):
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
    """The configured frame source: a :class:`SimulatedRig` on ``plant`` driven by
    ``backend``, or a :class:`~pcc_pin.hardware.frames.ReplayFrames`."""
    if config.frames.kind == "replay":
        return ReplayFrames(config.frames["path"])
    if plant is None:
        raise InputError("simulated frames need a plant")
    return SimulatedRig(plant, config.layout, backend)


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
                raise HardwareError(f"closing the valves failed: {first_line(exc)}") from exc
    log.meta.update(config=cfg.source, dry_run=dry_run, backend=cfg.backend.kind,
                    frames=cfg.frames.kind)
    return log
