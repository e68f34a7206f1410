"""Run configuration: a TOML file loaded and validated *completely* before anything is sent.

Sections (units: m, kg, s, rad, N m, N, bar)::

    [arm]         preset = "katzschmann2019"   (or n_segments, length, mass, stiffness, damping)
                  base = "upright" | "hanging" | 4x4 rows;  coordinates;  gravity;
                  payload [kg]; extensible = true with axial_stiffness [N/m], axial_damping
                  [N s/m] (then q, kp, kd hold 3 numbers per segment: ..., delta_L [m])
    [chambers]    angles_deg, alpha [N m/bar] (required), p_min, p_max, bias [bar];
                  axial_gain [N/bar] (required for an extensible arm: the axial row)
    [tendons]     instead of [chambers], a tendon arm: anchors, radius, angles_deg, pairs,
                  pulley_radius, stiffness, pretension, limits_deg (hardware.config.tendons)
    [controller]  kp, kd (nq numbers each; default default_gains at loop.rate_hz, checked
                  for stability at that rate with the estimator's filter), eps,
                  velocity_cutoff_hz (the estimator's low-pass on qd [Hz]; 0: raw differences);
                  kind = "pcc" (17) | "policy" (policy: a control.policy.LinearResidual .npz
                  added to (17)); feedback = "modal" (default: (17) plus control.feedback's
                  law) | "paper" ((17) alone), bandwidth (the modal law's w [rad/s]; default
                  the softest meeting the settling target), integral (the integral action;
                  default on with "modal" where the loop with it is stable)
    [reference]   kind = "posture" (24) | "lemniscate" (22) | "hold" (q, default straight) |
                  "file" (path: tip or configuration waypoints, control.waypoints) |
                  "force" (surface, normal, start, force [N], the slide: config.force);
                  blend_time [s]
    [loop]        rate_hz (100..1000), duration, stale_timeout, max_slew_bar_per_s,
                  max_pressure, max_moment [N m], max_force [N] (axial forces of an
                  extensible arm), max_tip_force [N] (the momentum observer's estimated tip
                  force: the run runs one when given, or with reference.kind = "force");
                  realtime = false (as fast as possible, simulated frames) | true (the
                  wall clock; SCHED_FIFO, a core, locked memory, no gc where permitted) |
                  "required", realtime_priority, realtime_cpu
                  (hardware.realtime); the deadline watchdog: max_period, max_misses,
                  max_call_time (defaults from the rate: hardware.watchdog)
    [backend]     kind = "modbus" (host, port, unit_id, register_map, scale, byte_order,
                  timeout, watchdog_writes, heartbeat_register, read_back_every: see
                  hardware.valves.modbus) | "csv" (path; a tendon arm's: CsvMotors) |
                  "dynamixel" (a tendon arm's servos: device, ids, baudrate, zero_ticks,
                  signs, read_back_every, timeout, guardian: hardware.motors.dynamixel) |
                  "simulated" (plant = "pcc" | "discretized", lag, dead_time,
                  links_per_segment, max_step)
    [frames]      kind = "simulated" (plant, links_per_segment, max_step; ignored by a simulated
                  backend, whose plant it observes) | "replay" (path, units = "m" | "mm") |
                  "motioncapture" (system, host, bodies, options, scale, connect_timeout,
                  offsets: see hardware.mocap, hardware.calibration);
                  for any kind, the plausibility tolerances base_tolerance [m],
                  base_tolerance_deg, chord_tolerance (relative)
    [[obstacles]] the scene a simulated plant touches (``pcc_pin.sim.scene``: kind, ...)

Every problem is one :class:`~pcc_pin.errors.ConfigError` line naming the key, e.g.
``loop.rate_hz: expected a number in [100, 1000], got 5000`` or
``unknown key backend.hots (did you mean host?)``. Relative ``frames.path`` is taken from the
config file's folder (also ``reference.path``, ``frames.offsets``); the CSV ``backend.path``
(an output) from the working directory.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...control.controller import PccController
from ...control.trajectories import Reference, blend, lemniscate, posture_reference
from ...errors import ConfigError, ParameterError, ShapeError
from ...model.arm import SoftArm
from ...sim.scene import Scene, scene_from_dict
from ...validation import tomllib
from ..motors.drive import TendonDrive
from ..valves.chambers import ChamberLayout
from .controller import ControllerConfig, parse_controller
from .force import TRIP_RATIO
from .keys import show, unknown_key
from .sections import (
    PLANT_KEYS,
    RATE_RANGE,
    SECTIONS,
    LoopConfig,
    ReferenceConfig,
    SectionConfig,
    parse_arm,
    parse_backend_frames,
    parse_layout,
    parse_loop,
    parse_reference,
)
from .tendons import parse_tendons

__all__ = ["RATE_RANGE", "Config", "ControllerConfig", "LoopConfig", "ReferenceConfig",
           "SectionConfig", "load_config", "parse_config"]


@dataclass(frozen=True)
class Config:
    """A validated run configuration (build with :func:`load_config` / :func:`parse_config`).

    ``arm`` and ``layout`` are built (and so checked) already; the reference, controller,
    backend and frames are built by :func:`pcc_pin.hardware.rig.run_hardware`.
    """

    arm: SoftArm
    layout: ChamberLayout | TendonDrive
    controller: ControllerConfig
    reference: ReferenceConfig
    loop: LoopConfig
    backend: SectionConfig
    frames: SectionConfig
    source: str = "<dict>"
    base_dir: Path = field(default_factory=Path.cwd)
    scene: Scene | None = None

    def make_reference(self) -> Reference:
        """The reference callable ``t -> (x, dx, ddx)``."""
        ref, n = self.reference, self.arm.n_segments
        if ref.kind == "posture":  # (24) bends; an extensible arm holds its rest length
            lay = self.arm.layout
            return lambda t: tuple(lay.join(x) for x in posture_reference(
                t, n, self.arm.coordinates))  # type: ignore[return-value]
        if ref.kind == "lemniscate":
            return lemniscate
        if ref.kind == "force":
            return ref.force.task.path
        if ref.kind == "file":
            from ...control.waypoints import waypoint_reference

            target = waypoint_reference(ref.waypoints, self.arm.coordinates)
            if ref.waypoints.kind == "tip":
                return target  # the pipeline blends a tip target in over blend_time
            q = np.asarray(target(0.0)[0], dtype=float)
        else:
            q = np.zeros(self.arm.nq) if ref.q is None else ref.q.copy()
            zero = np.zeros(self.arm.nq)

            def target(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
                return q.copy(), zero.copy(), zero.copy()

        if ref.blend_time <= 0:
            return target
        # from straight (the arm at rest, vented), named nearest the target: only the bend moves
        start = self.arm.chart.from_curvature(np.zeros(self.arm.nq), previous=q)
        return blend(target, start, ref.blend_time)

    def make_controller(self) -> PccController:
        c = self.controller
        # checked by the loader already, with the estimator's filter (which raises the bound)
        return PccController(self.arm, c.kp, c.kd, c.eps, rate_hz=self.loop.rate_hz,
                             check=False, feedback=c.feedback,  # type: ignore[arg-type]
                             bandwidth=c.bandwidth, integral=c.integral_time is not None,
                             integral_time=c.integral_time, time_constant=c.time_constant,
                             stiffness_floor=c.stiffness_floor)

    def for_dry_run(self, csv_path: str | Path | None = None) -> Config:
        """This configuration with the CSV backend writing to ``csv_path`` (default
        ``os.devnull``: a dry run leaves no file behind unless asked; its log has the
        pressures) and simulated frames: the configured simulated plant (of ``[backend]`` or
        ``[frames]``), else a PCC plant of the arm."""
        if csv_path is None:
            csv_path = os.devnull
        if self.backend.kind == "simulated":  # keep its plant (pcc or discretized)
            plant = {k: self.backend[k] for k in PLANT_KEYS}
        elif self.frames.kind == "simulated":
            plant = dict(self.frames.options)
        else:
            plant = {k: s.default for k, s in PLANT_KEYS.items()}
        frames = SectionConfig("simulated", plant)
        return dataclasses.replace(self, backend=SectionConfig("csv", {"path": str(csv_path)}),
                                   frames=frames)


def parse_config(raw: Mapping[str, Any], *, source: str = "<dict>",
                 base_dir: str | Path | None = None) -> Config:
    """Validate a configuration given as nested dicts (as TOML parses them).

    Raises:
        ConfigError: one line naming the first bad key (missing, unknown, wrong type, out of
            range, or inconsistent with another key).
    """
    try:
        return _parse(raw, source, base_dir)
    except RecursionError:
        raise ConfigError("configuration nested too deeply (a value holds lists or tables "
                          "inside one another hundreds deep)") from None


def _parse(raw: Mapping[str, Any], source: str, base_dir: str | Path | None) -> Config:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"expected a table of sections, got {show(raw)}")
    for name in raw:
        if name not in SECTIONS:
            raise unknown_key("", name, list(SECTIONS))
    base = Path.cwd() if base_dir is None else Path(base_dir)
    arm = parse_arm(raw)
    layout = parse_tendons(raw, arm) if "tendons" in raw else parse_layout(raw, arm)
    loop = parse_loop(raw, layout)
    controller = parse_controller(raw, arm, loop.rate_hz)
    reference = parse_reference(raw, arm, base)
    if reference.kind == "force" and "max_tip_force" not in raw["loop"]:
        loop = dataclasses.replace(loop, max_tip_force=TRIP_RATIO * reference.force.force)
    backend, frames = parse_backend_frames(raw, arm, layout, loop, base)
    try:
        scene = scene_from_dict(raw, base) if "obstacles" in raw else None
    except (ParameterError, ShapeError) as exc:
        raise ConfigError(str(exc)) from None
    return Config(arm=arm, layout=layout, controller=controller, reference=reference, loop=loop,
                  backend=backend, frames=frames, source=source, base_dir=base, scene=scene)


def load_config(path: str | Path) -> Config:
    """Read and validate a TOML configuration file.

    Raises:
        ConfigError: unreadable file, invalid TOML, or any bad key (one line, naming it).
    """
    path = Path(path)
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"config file {str(path)!r} does not exist") from None
    except OSError as exc:
        raise ConfigError(f"cannot read config file {str(path)!r}: {exc}") from None
    try:
        raw = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path.name}: invalid TOML: {str(exc).splitlines()[0]}") from None
    except RecursionError:
        raise ConfigError(f"{path.name}: invalid TOML: nested too deeply") from None
    return parse_config(raw, source=str(path), base_dir=path.resolve().parent)
