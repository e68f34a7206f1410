"""The sections of the run configuration: their keys, their validated values, their checks.

One ``parse_*`` function per section (``[arm]``, ``[chambers]``, ``[controller]``,
``[reference]``, ``[loop]``, ``[backend]`` with ``[frames]``), each returning a built, checked
object (:class:`~pcc_pin.model.arm.SoftArm`, :class:`~pcc_pin.hardware.valves.ChamberLayout`)
or a frozen dataclass. The key tables (``MODBUS_KEYS``, ``PLANT_KEYS``, ...) are the
documentation of what each kind accepts.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...control.ik import MAX_ELONGATION
from ...errors import ConfigError, PccPinError
from ...model.arm import SoftArm
from ...model.charts import COORDINATES, DEFAULT_COORDINATES
from ...model.presets import BASE_SPELLING, PRESETS, base_frame, load_arm
from ..motors.drive import TendonDrive
from ..realtime import PRIORITY, is_mode
from ..valves.chambers import ChamberLayout
from ..watchdog import FrameCheck, Limits
from .force import FORCE_KEYS, parse_force
from .keys import (
    Key,
    boolean,
    choice,
    integer,
    is_number,
    kinded,
    names,
    number,
    numbers,
    register_pairs,
    registers,
    scalar_table,
    section_table,
    string,
    take,
)
from .tendons import DYNAMIXEL_KEYS

RATE_RANGE = (100.0, 1000.0)  # [Hz] the loop's accepted rates
SECTIONS = ("arm", "chambers", "tendons", "controller", "reference", "loop", "backend", "frames",
            "obstacles")


def parse_base(v: Any) -> np.ndarray:
    """``arm.base``: :func:`~pcc_pin.model.presets.base_frame`'s spelling (the CLI's)."""
    if not (isinstance(v, str) or (isinstance(v, list) and all(
            is_number(x) or (isinstance(x, list) and all(is_number(y) for y in x))
            for x in v))):
        raise ValueError
    try:
        return base_frame(v)
    except PccPinError:
        raise ValueError from None


# ------------------------------------------------------------------------------ sections
MODBUS_KEYS = {
    "host": string(),
    "port": integer(1, 65535, default=502),
    "unit_id": integer(0, 255, default=1),
    "register_map": Key("a list of integer register addresses in [0, 65535]", registers,
                        default=None),
    "scale": number(0, 1e6, lo_open=True, default=1000.0),
    "byte_order": choice("big", "little", default="big"),
    "timeout": number(0, 10, lo_open=True, default=0.5),
    "watchdog_writes": Key("a list of [address, value] pairs of integers in [0, 65535]",
                           register_pairs, default=[]),
    "heartbeat_register": integer(0, 0xFFFF, default=None),
    "read_back_every": integer(0, 1_000_000, default=0),
}
PLANT_KEYS = {
    "plant": choice("pcc", "discretized", default="pcc"),
    "links_per_segment": integer(1, 50, default=6),
    "max_step": number(0, 0.01, lo_open=True, default=1e-3),
}
BACKEND_KEYS: dict[str, dict[str, Key]] = {
    "modbus": MODBUS_KEYS,
    "csv": {"path": string(default="dry_run.csv")},
    "dynamixel": DYNAMIXEL_KEYS,
    "simulated": {**PLANT_KEYS, "lag": number(0, 10, default=0.0),
                  "dead_time": number(0, 10, default=0.0)},
}
FRAME_KEYS: dict[str, dict[str, Key]] = {
    "simulated": dict(PLANT_KEYS),
    "replay": {"path": string(), "units": choice("m", "mm", default="m")},
    "motioncapture": {  # see hardware.mocap
        "system": choice("optitrack", "vicon", "qualisys", "vrpn", "mock"),
        "host": string(default="127.0.0.1"),
        "bodies": names(),
        "options": scalar_table(default={}),
        "scale": number(0, 1e6, lo_open=True, default=1.0),
        "connect_timeout": number(0, 600, lo_open=True, default=5.0),
        "offsets": string(default=None),
    },
}
FRAME_CHECK_KEYS: dict[str, Key] = {  # plausibility (any kind): see hardware.watchdog
    "base_tolerance": number(0, 1, lo_open=True, default=0.01),
    "base_tolerance_deg": number(0, 180, lo_open=True, default=5.0),
    "chord_tolerance": number(0, 1, default=0.05),
}


@dataclass(frozen=True)
class ReferenceConfig:
    kind: str  # "posture" | "lemniscate" | "hold" | "file" | "force"
    blend_time: float  # [s]
    q: np.ndarray | None = None  # "hold": the configuration held (2n,)
    waypoints: Any = None  # "file": the control.waypoints.Waypoints read (checked) from path
    force: Any = None  # "force": the config.force.ForceReference (surface, task)


@dataclass(frozen=True)
class LoopConfig:
    rate_hz: float
    duration: float  # [s]
    stale_timeout: float  # [s] frames without a newer timestamp for longer -> stop
    max_slew_bar_per_s: float  # any chamber's command changing faster -> stop
    max_pressure: float  # [bar] the backend's hard ceiling (>= chambers.p_max)
    max_moment: float  # [N m] |tau_a| above this -> stop
    max_force: float  # [N] |axial force| of an extensible segment above this -> stop
    # False: as fast as possible (simulated frames only); True: on the wall clock, real-time
    # scheduling asked for (hardware.realtime); "required": refused unless granted
    realtime: bool | str
    max_period: float = 0.1  # [s] tick start to tick start longer -> stop (real time)
    max_misses: int = 10  # this many consecutive deadline misses -> stop (real time)
    max_call_time: float = 0.1  # [s] one frame read or valve write longer -> stop
    realtime_priority: int = PRIORITY  # SCHED_FIFO priority of the loop; 0: none asked
    realtime_cpu: int | None = None  # the loop's core (default: the last allowed one)
    # [N] the momentum observer's estimated tip force above this -> stop (inf: no observer
    # unless the reference runs one; reference.kind = "force": config.force.TRIP_RATIO x force)
    max_tip_force: float = float("inf")


@dataclass(frozen=True)
class SectionConfig:
    """A section with a ``kind`` and its validated options."""

    kind: str
    options: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> Any:
        return self.options[key]


def parse_arm(raw: Mapping[str, Any]) -> SoftArm:
    table = section_table(raw, "arm", required=True)
    specs = {
        "preset": choice(*sorted(PRESETS), default=None),
        "n_segments": integer(1, 64, default=None),
        "length": numbers(0, lo_open=True, scalar=True, default=None),
        "mass": numbers(0, lo_open=True, scalar=True, default=None),
        "stiffness": numbers(0, scalar=True, default=None),
        "damping": numbers(0, scalar=True, default=None),
        "base": Key(BASE_SPELLING, parse_base, default=None),
        "gravity": numbers(size=3, default=None),
        "coordinates": choice(*COORDINATES, default=None),
        "extensible": boolean(default=None),
        "axial_stiffness": numbers(0, scalar=True, default=None),
        "axial_damping": numbers(0, scalar=True, default=None),
        "payload": number(0, None, default=None),
    }
    v = take(table, "arm", specs)
    if v["coordinates"] is None:  # the default, unless numbers elsewhere are in coordinates
        given = [f"{s}.{k}" for s, k in (("controller", "kp"), ("controller", "kd"),
                                          ("reference", "q"))
                 if isinstance(raw.get(s), Mapping) and k in raw[s]]
        if given:
            raise ConfigError(f"arm.coordinates: required with {' and '.join(given)} (their "
                              "numbers are in the arm's coordinates): add coordinates = "
                              "\"phi_theta\" (the paper's) or \"theta_xy\"")
        v["coordinates"] = DEFAULT_COORDINATES
    kw = {k: v[k] for k in ("base", "gravity", "coordinates") if v[k] is not None}
    if v["preset"] is not None:
        if v["n_segments"] is not None:
            raise ConfigError(f"arm.n_segments: not allowed with arm.preset = {v['preset']!r} "
                              "(the preset fixes it)")
        arm = load_arm(v["preset"], **kw)
        n = arm.n_segments
    else:
        for key in ("n_segments", "length", "mass"):
            if v[key] is None:
                raise ConfigError(f"arm.{key}: missing (expected {specs[key].what}), or give "
                                  f"arm.preset (one of {', '.join(sorted(PRESETS))})")
        n = v["n_segments"]
        arm = None
    for key in ("length", "mass", "stiffness", "damping", "axial_stiffness", "axial_damping"):
        x = v[key]
        if isinstance(x, list) and len(x) != n:
            raise ConfigError(f"arm.{key}: expected a number or {n} numbers (one per segment), "
                              f"got {len(x)} numbers")
    try:
        if arm is None:
            return SoftArm(n, v["length"], v["mass"], v["stiffness"] or 0.0,
                           v["damping"] or 0.0, **kw, **{
                               k: v[k] for k in ("extensible", "axial_stiffness",
                                                 "axial_damping", "payload")
                               if v[k] is not None})
        changes = {k: v[k] for k in ("length", "mass", "stiffness", "damping", "extensible",
                                     "axial_stiffness", "axial_damping", "payload")
                   if v[k] is not None}
        return arm.replace(**changes) if changes else arm
    except PccPinError as exc:
        raise ConfigError(f"arm: {str(exc).splitlines()[0]}") from None


def parse_layout(raw: Mapping[str, Any], arm: SoftArm) -> ChamberLayout:
    table = section_table(raw, "chambers", required=True)
    v = take(table, "chambers", {
        "angles_deg": numbers(nested=True, default=[0.0, 90.0, 180.0, 270.0]),
        "alpha": numbers(0, lo_open=True, scalar=True, nested=True),
        "p_min": number(-1.0, 10.0, default=0.0),
        "p_max": number(0.0, 10.0, lo_open=True, default=2.0),
        "bias": number(0.0, 10.0, default=0.0),
        "axial_gain": numbers(0, lo_open=True, scalar=True, nested=True, default=None),
    })
    if arm.extensible and v["axial_gain"] is None:
        raise ConfigError("chambers.axial_gain: missing (expected each chamber's axial force "
                          "per bar [N/bar], one number or one per chamber): the arm is "
                          "extensible")
    if not arm.extensible and v["axial_gain"] is not None:
        raise ConfigError("chambers.axial_gain: only for an extensible arm (arm.extensible = "
                          "true)")
    try:
        return ChamberLayout(arm.n_segments, v["angles_deg"], v["alpha"], v["p_min"],
                             v["p_max"], v["bias"], axial_gain=v["axial_gain"])
    except PccPinError as exc:
        msg = str(exc).splitlines()[0]
        key = msg.split(" ", 1)[0]
        if key in v:
            raise ConfigError(f"chambers.{msg}") from None
        raise ConfigError(f"chambers: {msg}") from None


def parse_reference(raw: Mapping[str, Any], arm: SoftArm, base_dir: Path | None = None
                    ) -> ReferenceConfig:
    v = kinded(raw, "reference", {"blend_time": number(0, 600, default=5.0)}, {
        "posture": {}, "lemniscate": {}, "hold": {"q": numbers(size=arm.nq, default=None)},
        "file": {"path": string()}, "force": FORCE_KEYS})
    if v["kind"] == "posture" and "blend_time" in section_table(raw, "reference"):
        raise ConfigError("reference.blend_time: not used with reference.kind = 'posture' "
                          "(it starts straight)")
    q = None if v.get("q") is None else np.array(v["q"])
    waypoints = None
    if v["kind"] == "file":
        from ...control.waypoints import load_waypoints

        path = resolve_path(v["path"], Path.cwd() if base_dir is None else base_dir)
        try:
            waypoints = load_waypoints(path)
        except PccPinError as exc:
            raise ConfigError(f"reference.path: {str(exc).splitlines()[0]}") from None
        if waypoints.kind == "configuration" and waypoints.dim != arm.nq:
            raise ConfigError(f"reference.path: {path.name} has configurations of "
                              f"{waypoints.n_segments} segments, the arm {arm.n_segments}")
    force = parse_force(v, arm, v["blend_time"]) if v["kind"] == "force" else None
    return ReferenceConfig(v["kind"], v["blend_time"], q, waypoints, force)


def _realtime_mode(v: Any) -> bool | str:
    if is_mode(v):
        return v
    raise ValueError


def parse_loop(raw: Mapping[str, Any], layout: ChamberLayout | TendonDrive) -> LoopConfig:
    lo, hi = RATE_RANGE
    v = take(section_table(raw, "loop", required=True), "loop", {
        "rate_hz": number(lo, hi),
        "duration": number(0, 86400, lo_open=True),
        "stale_timeout": number(0, 10, lo_open=True, default=0.1),
        "max_slew_bar_per_s": number(0, 1e5, lo_open=True, default=100.0),
        "max_pressure": number(0, 10, lo_open=True, default=layout.p_max),
        "max_moment": number(0, 1e4, lo_open=True, default=100.0),
        "max_force": number(0, 1e5, lo_open=True, default=100.0),
        "realtime": Key("true, false or 'required'", _realtime_mode, default=True),
        "realtime_priority": integer(0, 99, default=PRIORITY),
        "realtime_cpu": integer(0, 4095, default=None),
        "max_period": number(0, 10, lo_open=True, default=None),
        "max_misses": integer(1, 1_000_000, default=None),
        "max_call_time": number(0, 10, lo_open=True, default=None),
        "max_tip_force": number(0, 1e4, lo_open=True, default=float("inf")),
    })
    given = Limits(max_period=v["max_period"], max_misses=v["max_misses"],
                   max_call_time=v["max_call_time"]).resolved(v["rate_hz"])
    v.update(max_period=given.max_period, max_misses=given.max_misses,
             max_call_time=given.max_call_time)
    if v["max_period"] <= 1.0 / v["rate_hz"]:
        raise ConfigError(f"loop.max_period: expected > one period ({1.0 / v['rate_hz']:g} s), "
                          f"got {v['max_period']:g}")
    if v["max_call_time"] > v["max_period"]:
        raise ConfigError(f"loop.max_call_time: expected <= loop.max_period "
                          f"({v['max_period']:g} s), got {v['max_call_time']:g}")
    if v["max_pressure"] < layout.p_max:
        if isinstance(layout, TendonDrive):
            raise ConfigError(f"tendons.limits_deg: expected <= loop.max_pressure "
                              f"({v['max_pressure']:g} rad), got "
                              f"{np.rad2deg(layout.p_max):g} deg")
        raise ConfigError(f"chambers.p_max: expected <= loop.max_pressure "
                          f"({v['max_pressure']:g} bar), got {layout.p_max:g}")
    if v["stale_timeout"] < 1.0 / v["rate_hz"]:
        raise ConfigError(f"loop.stale_timeout: expected >= one period "
                          f"({1.0 / v['rate_hz']:g} s), got {v['stale_timeout']:g}")
    return LoopConfig(**v)


def resolve_path(path: str, base_dir: Path) -> Path:
    p = Path(path).expanduser()
    return p if p.is_absolute() else base_dir / p


def parse_backend_frames(raw: Mapping[str, Any], arm: SoftArm,
                         layout: ChamberLayout | TendonDrive,
                         loop: LoopConfig, base_dir: Path) -> tuple[SectionConfig, SectionConfig]:
    b = kinded(raw, "backend", {}, BACKEND_KEYS, required=True)
    bkind = b.pop("kind")
    _check_actuation(bkind, b, layout)
    if bkind == "modbus":
        regs = b["register_map"]
        if regs is not None and len(regs) != layout.n_chambers:
            raise ConfigError(f"backend.register_map: expected {layout.n_chambers} register "
                              f"addresses (one per chamber), got {len(regs)}")
        if regs is not None and len(set(regs)) != len(regs):
            raise ConfigError(f"backend.register_map: expected distinct addresses, got {regs}")
        if layout.p_min < 0:
            raise ConfigError(f"chambers.p_min: expected >= 0 with backend.kind = 'modbus' "
                              f"(the registers are unsigned), got {layout.p_min:g}")
        if round(loop.max_pressure * b["scale"]) > 0xFFFF:
            raise ConfigError(f"backend.scale: max_pressure * scale = "
                              f"{loop.max_pressure * b['scale']:g} must fit an unsigned 16-bit "
                              "register (<= 65535)")
        if b["heartbeat_register"] in (regs or range(layout.n_chambers)):
            raise ConfigError(f"backend.heartbeat_register: expected a register that is not a "
                              f"valve's, got {b['heartbeat_register']}")
    table = section_table(raw, "frames")
    f = kinded(raw, "frames", FRAME_CHECK_KEYS, FRAME_KEYS, required=True)
    fkind = f.pop("kind")
    if bkind == "simulated":
        if fkind != "simulated":
            raise ConfigError(f"frames.kind: expected 'simulated' with backend.kind = "
                              f"'simulated' (the frames are its plant's), got {fkind!r}")
        extra = [k for k in table if k != "kind" and k not in FRAME_CHECK_KEYS]
        if extra:
            raise ConfigError(f"frames.{extra[0]}: not used with backend.kind = 'simulated' "
                              f"(set backend.{extra[0]})")
    if fkind == "replay":
        f["path"] = str(_check_recording(f, arm, base_dir))
    if fkind == "motioncapture":
        _check_motioncapture(f, arm, base_dir)
    return SectionConfig(bkind, b), SectionConfig(fkind, f)


def _check_actuation(bkind: str, b: dict[str, Any], layout: ChamberLayout | TendonDrive
                     ) -> None:
    """Motors for tendons, valves for chambers; one bus id per motor."""
    tendons = isinstance(layout, TendonDrive)
    if tendons and bkind in ("modbus", "simulated"):
        raise ConfigError(f"backend.kind: expected 'csv' or 'dynamixel' for a tendon arm "
                          f"([tendons]), got {bkind!r}")
    if not tendons and bkind == "dynamixel":
        raise ConfigError("backend.kind: 'dynamixel' drives a tendon arm's motors: give "
                          "[tendons] instead of [chambers]")
    if bkind == "dynamixel" and len(b["ids"]) != layout.n_chambers:
        raise ConfigError(f"backend.ids: expected {layout.n_chambers} bus ids (one per "
                          f"motor), got {len(b['ids'])}")


def _check_motioncapture(f: dict[str, Any], arm: SoftArm, base_dir: Path) -> None:
    """One body per frame, options of the system, a numeric OptiTrack host, the offsets file
    (resolved from the config's folder) matching the bodies."""
    import ipaddress

    from ..calibration import load_offsets
    from ..mocap import check_options

    n1 = arm.n_segments + 1
    if len(f["bodies"]) != n1:
        raise ConfigError(f"frames.bodies: expected {n1} rigid-body names (S_0..S_"
                          f"{arm.n_segments}, the base first), got {len(f['bodies'])}")
    try:
        check_options(f["system"], f["options"])
    except PccPinError as exc:
        raise ConfigError(f"frames.{str(exc).splitlines()[0]}") from None
    if f["system"] == "optitrack":
        try:
            ipaddress.IPv4Address(f["host"])
        except ValueError:
            raise ConfigError(f"frames.host: expected a numeric IPv4 address with system "
                              f"'optitrack' (libmotioncapture does not resolve names), got "
                              f"{f['host']!r}") from None
    if f["offsets"] is not None:
        path = resolve_path(f["offsets"], base_dir)
        try:
            load_offsets(path, f["bodies"])
        except PccPinError as exc:
            raise ConfigError(f"frames.offsets: {str(exc).splitlines()[0]}") from None
        f["offsets"] = str(path)


def frame_check(arm: SoftArm, frames: SectionConfig | Mapping[str, Any]) -> FrameCheck:
    """The plausibility check of the ``[frames]`` options for ``arm`` (an extensible arm's
    arcs as long as the IK lets them grow, ``(1 + MAX_ELONGATION) L_i``)."""
    opts = frames.options if isinstance(frames, SectionConfig) else frames
    kind = frames.kind if isinstance(frames, SectionConfig) else None
    arcs = arm.lengths * (1.0 + MAX_ELONGATION) if arm.extensible else arm.lengths
    return FrameCheck(arm.base, arcs, **{k: opts.get(k, spec.default)
                                                for k, spec in FRAME_CHECK_KEYS.items()},
                      **({"units_key": "frames.scale", "units_fix": "0.001"}
                         if kind == "motioncapture" else {}))


def _check_recording(f: Mapping[str, Any], arm: SoftArm, base_dir: Path) -> Path:
    """A replayed recording exists, has the arm's frames, and its first sample is plausible
    (in ``frames.units``)."""
    from ..frames import UNITS, load_frames

    path = resolve_path(f["path"], base_dir)
    if not path.is_file():
        raise ConfigError(f"frames.path: file {str(path)!r} does not exist")
    try:
        _, frames = load_frames(path)
    except (PccPinError, OSError, ValueError) as exc:
        raise ConfigError(f"frames.path: {str(exc).splitlines()[0]}") from None
    if frames.shape[0] == 0:
        raise ConfigError(f"frames.path: {path.name} has no samples")
    if frames.shape[1] != arm.n_segments + 1:
        raise ConfigError(f"frames.path: expected {arm.n_segments + 1} frames per sample "
                          f"(S_0..S_{arm.n_segments}), got {frames.shape[1]}")
    first = frames[0].copy()
    first[:, :3, 3] *= UNITS[f["units"]]
    if np.all(np.isfinite(first)):
        why = frame_check(arm, f).problem(first)
        if why is not None:
            raise ConfigError(f"frames.path: the recording's first sample is implausible: {why}")
    return path
