"""Run configuration: a TOML file loaded and validated *completely* before anything is sent.

Sections (units: m, kg, s, rad, N m, bar)::

    [arm]         preset = "katzschmann2019"   (or n_segments, length, mass, stiffness, damping)
                  base = "upright" | "hanging" | 4x4 rows;  coordinates;  gravity
    [chambers]    angles_deg, alpha [N m/bar] (required), p_min, p_max, bias [bar]
    [controller]  kp, kd (2n numbers each; default eq. 23 / default_gains), eps,
                  velocity_cutoff_hz (the estimator's low-pass on qd [Hz]; 0: raw differences)
    [reference]   kind = "posture" (24) | "lemniscate" (22) | "hold" (q, default straight);
                  blend_time [s]
    [loop]        rate_hz (100..1000), duration, stale_timeout, max_slew_bar_per_s,
                  max_pressure, max_moment, realtime
    [backend]     kind = "modbus" (host, port, unit_id, register_map, scale, byte_order,
                  timeout) | "csv" (path) | "simulated" (plant = "pcc" | "discretized", lag,
                  dead_time, links_per_segment, max_step)
    [frames]      kind = "simulated" (plant, links_per_segment, max_step; ignored by a simulated
                  backend, whose plant it observes) | "replay" (path)

Every problem is one :class:`~pcc_pin.errors.ConfigError` line naming the key, e.g.
``loop.rate_hz: expected a number in [100, 1000], got 5000`` or
``unknown key backend.hots (did you mean host?)``. Relative ``frames.path`` is taken from the
config file's folder; the CSV ``backend.path`` (an output) from the working directory.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..control.controller import PccController, default_gains
from ..control.trajectories import Reference, blend, lemniscate, posture_reference
from ..errors import ConfigError, PccPinError
from ..model.arm import SoftArm
from ..model.presets import PRESETS, hanging_base, load_arm
from .valves.chambers import ChamberLayout

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = ["Config", "load_config", "parse_config", "RATE_RANGE"]

RATE_RANGE = (100.0, 1000.0)  # [Hz] the loop's accepted rates
_REQUIRED = object()
SECTIONS = ("arm", "chambers", "controller", "reference", "loop", "backend", "frames")
_REQUIRED_SECTIONS = ("arm", "chambers", "loop", "backend", "frames")


# ---------------------------------------------------------------------------- key checkers
def _show(value: object) -> str:
    text = repr(value)
    if isinstance(value, bool):
        text = "true" if value else "false"
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class _Key:
    """One key: a description of what it accepts, a test/converter, and a default."""

    what: str
    convert: Callable[[Any], Any]  # returns the value, or raises ValueError
    default: Any = _REQUIRED

    def parse(self, name: str, value: object) -> Any:
        try:
            return self.convert(value)
        except (ValueError, TypeError):
            raise ConfigError(f"{name}: expected {self.what}, got {_show(value)}") from None


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    def f(x: float) -> str:
        return f"{x:g}"

    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{f(lo)}, {f(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {f(lo)}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {f(hi)}"
    return ""


def _in_range(x: float, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool
              ) -> bool:
    if lo is not None and (x < lo or (lo_open and x == lo)):
        return False
    return not (hi is not None and (x > hi or (hi_open and x == hi)))


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
           hi_open: bool = False, default: Any = _REQUIRED) -> _Key:
    rng = _range_text(lo, hi, lo_open, hi_open)

    def conv(v: Any) -> float:
        if not _is_number(v) or not _in_range(float(v), lo, hi, lo_open, hi_open):
            raise ValueError
        return float(v)

    return _Key(f"a number {rng}".strip(), conv, default)


def integer(lo: int | None = None, hi: int | None = None, *, default: Any = _REQUIRED) -> _Key:
    rng = _range_text(lo, hi, False, False)

    def conv(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not _in_range(v, lo, hi, False, False):
            raise ValueError
        return int(v)

    return _Key(f"an integer {rng}".strip(), conv, default)


def choice(*options: str, default: Any = _REQUIRED) -> _Key:
    def conv(v: Any) -> str:
        if v not in options:
            raise ValueError
        return str(v)

    return _Key("one of " + ", ".join(repr(o) for o in options), conv, default)


def string(default: Any = _REQUIRED) -> _Key:
    def conv(v: Any) -> str:
        if not isinstance(v, str) or not v:
            raise ValueError
        return v

    return _Key("a non-empty string", conv, default)


def boolean(default: Any = _REQUIRED) -> _Key:
    def conv(v: Any) -> bool:
        if not isinstance(v, bool):
            raise ValueError
        return v

    return _Key("true or false", conv, default)


def numbers(lo: float | None = None, *, lo_open: bool = False, size: int | None = None,
            scalar: bool = False, nested: bool = False, default: Any = _REQUIRED) -> _Key:
    """A list of numbers (``scalar``: or one number; ``nested``: or a list of such lists)."""
    rng = _range_text(lo, None, lo_open, False)
    each = f"numbers {rng}".strip() if rng else "numbers"
    what = f"a list of {size} {each}" if size else f"a list of {each}"
    if scalar:
        what = f"a number {rng} or {what}".replace("  ", " ")
    if nested:
        what += " (or one such list per segment)"

    def ok(x: Any) -> bool:
        return _is_number(x) and _in_range(float(x), lo, None, lo_open, False)

    def conv(v: Any) -> Any:
        if scalar and ok(v):
            return float(v)
        if not isinstance(v, list) or not v:
            raise ValueError
        if nested and all(isinstance(r, list) for r in v):
            if not all(r and all(ok(x) for x in r) for r in v):
                raise ValueError
            return [[float(x) for x in r] for r in v]
        if not all(ok(x) for x in v) or (size is not None and len(v) != size):
            raise ValueError
        return [float(x) for x in v]

    return _Key(what, conv, default)


def _base(v: Any) -> np.ndarray:
    if v == "upright":
        return np.eye(4)
    if v == "hanging":
        return hanging_base()
    if not (isinstance(v, list) and len(v) == 4 and all(
            isinstance(r, list) and len(r) == 4 and all(_is_number(x) for x in r) for r in v)):
        raise ValueError
    from ..validation import as_transform

    try:
        return as_transform(np.array(v, dtype=float), "base")
    except PccPinError:
        raise ValueError from None


def _unknown(name: str, key: str, known: list[str], other: Mapping[str, str] | None = None
             ) -> ConfigError:
    full = f"{name}.{key}" if name else key
    if other and key in other:
        return ConfigError(f"{full}: not a key of {other[key]}")
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]}?)" if close else f" (known keys: {', '.join(known)})"
    kind = "key" if name else "section"
    return ConfigError(f"unknown {kind} {full}{hint}")


def _take(table: Mapping[str, Any], name: str, specs: Mapping[str, _Key], *,
          other: Mapping[str, str] | None = None, missing_hint: str = "") -> dict[str, Any]:
    """Check ``table`` (section ``name``) against ``specs``: unknown keys, types, ranges,
    missing required keys; return the converted values with defaults filled in."""
    for key in table:
        if key not in specs:
            raise _unknown(name, key, list(specs), other)
    out: dict[str, Any] = {}
    for key, spec in specs.items():
        full = f"{name}.{key}"
        if key in table:
            out[key] = spec.parse(full, table[key])
        elif spec.default is _REQUIRED:
            raise ConfigError(f"{full}: missing (expected {spec.what}{missing_hint})")
        else:
            out[key] = spec.default
    return out


def _section(raw: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    if name not in raw:
        if name in _REQUIRED_SECTIONS:
            raise ConfigError(f"{name}: missing section [{name}]")
        return {}
    table = raw[name]
    if not isinstance(table, dict):
        raise ConfigError(f"{name}: expected a table [{name}], got {_show(table)}")
    return table


def _kinded(raw: Mapping[str, Any], name: str, common: dict[str, _Key],
            kinds: dict[str, dict[str, _Key]]) -> dict[str, Any]:
    """A section whose keys depend on its ``kind``."""
    table = _section(raw, name)
    kind_key = choice(*kinds)
    if "kind" not in table:
        raise ConfigError(f"{name}.kind: missing (expected {kind_key.what})")
    kind = kind_key.parse(f"{name}.kind", table["kind"])
    other = {k: f"{name}.kind = {kind!r} (it belongs to {name}.kind = {o!r})"
             for o, spec in kinds.items() if o != kind for k in spec
             if k not in kinds[kind] and k not in common}
    values = _take(table, name, {"kind": kind_key, **common, **kinds[kind]}, other=other)
    return values


def _registers(v: Any) -> list[int]:
    if not (isinstance(v, list) and v and all(
            isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= 0xFFFF for x in v)):
        raise ValueError
    return [int(x) for x in v]


# ------------------------------------------------------------------------------ sections
_MODBUS = {
    "host": string(),
    "port": integer(1, 65535, default=502),
    "unit_id": integer(0, 255, default=1),
    "register_map": _Key("a list of integer register addresses in [0, 65535]", _registers,
                         default=None),
    "scale": number(0, 1e6, lo_open=True, default=1000.0),
    "byte_order": choice("big", "little", default="big"),
    "timeout": number(0, 10, lo_open=True, default=0.5),
}
_PLANT = {
    "plant": choice("pcc", "discretized", default="pcc"),
    "links_per_segment": integer(1, 50, default=6),
    "max_step": number(0, 0.01, lo_open=True, default=1e-3),
}
_BACKENDS: dict[str, dict[str, _Key]] = {
    "modbus": _MODBUS,
    "csv": {"path": string(default="dry_run.csv")},
    "simulated": {**_PLANT, "lag": number(0, 10, default=0.0),
                  "dead_time": number(0, 10, default=0.0)},
}
_FRAMES: dict[str, dict[str, _Key]] = {
    "simulated": dict(_PLANT),
    "replay": {"path": string()},
}


@dataclass(frozen=True)
class ControllerConfig:
    """Eq. (17)'s gains (2n,) [N m/rad], [N m s/rad] and ``1/sin`` regularisation."""

    kp: np.ndarray
    kd: np.ndarray
    eps: float
    velocity_cutoff_hz: float | None = 200.0  # estimator's low-pass on qd; None: raw


@dataclass(frozen=True)
class ReferenceConfig:
    kind: str  # "posture" | "lemniscate" | "hold"
    blend_time: float  # [s]
    q: np.ndarray | None = None  # "hold": the configuration held (2n,)


@dataclass(frozen=True)
class LoopConfig:
    rate_hz: float
    duration: float  # [s]
    stale_timeout: float  # [s] frames without a newer timestamp for longer -> stop
    max_slew_bar_per_s: float  # any chamber's command changing faster -> stop
    max_pressure: float  # [bar] the backend's hard ceiling (>= chambers.p_max)
    max_moment: float  # [N m] |tau_a| above this -> stop
    realtime: bool  # False: as fast as possible (simulated frames only)


@dataclass(frozen=True)
class SectionConfig:
    """A section with a ``kind`` and its validated options."""

    kind: str
    options: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> Any:
        return self.options[key]


@dataclass(frozen=True)
class Config:
    """A validated run configuration (build with :func:`load_config` / :func:`parse_config`).

    ``arm`` and ``layout`` are built (and so checked) already; the reference, controller,
    backend and frames are built by :func:`pcc_pin.hardware.loop.run_hardware`.
    """

    arm: SoftArm
    layout: ChamberLayout
    controller: ControllerConfig
    reference: ReferenceConfig
    loop: LoopConfig
    backend: SectionConfig
    frames: SectionConfig
    source: str = "<dict>"
    base_dir: Path = field(default_factory=Path.cwd)

    @property
    def period(self) -> float:
        """Control period [s]."""
        return 1.0 / self.loop.rate_hz

    def make_reference(self) -> Reference:
        """The reference callable ``t -> (x, dx, ddx)``."""
        ref, n = self.reference, self.arm.n_segments
        if ref.kind == "posture":
            return lambda t: posture_reference(t, n, self.arm.coordinates)
        if ref.kind == "lemniscate":
            return lemniscate
        q = np.zeros(self.arm.nq) if ref.q is None else ref.q.copy()
        zero = np.zeros(self.arm.nq)

        def hold(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return q.copy(), zero.copy(), zero.copy()

        if ref.blend_time <= 0:
            return hold
        # from straight (the arm at rest, vented), named nearest the target: only the bend moves
        start = self.arm.chart.from_curvature(np.zeros(self.arm.nq), previous=q)
        return blend(hold, start, ref.blend_time)

    def make_controller(self) -> PccController:
        c = self.controller
        return PccController(self.arm, c.kp, c.kd, c.eps)

    def for_dry_run(self, csv_path: str | Path | None = None) -> Config:
        """This configuration with the CSV backend (``csv_path``, else ``backend.path`` of a
        CSV config, else ``dry_run.csv``) and simulated frames: the configured simulated plant
        (of ``[backend]`` or ``[frames]``), else a PCC plant of the arm."""
        if csv_path is None:
            csv_path = self.backend["path"] if self.backend.kind == "csv" else "dry_run.csv"
        if self.backend.kind == "simulated":  # keep its plant (pcc or discretized)
            plant = {k: self.backend[k] for k in _PLANT}
        elif self.frames.kind == "simulated":
            plant = dict(self.frames.options)
        else:
            plant = {k: s.default for k, s in _PLANT.items()}
        frames = SectionConfig("simulated", plant)
        return dataclasses.replace(self, backend=SectionConfig("csv", {"path": str(csv_path)}),
                                   frames=frames)


def _arm(raw: Mapping[str, Any]) -> SoftArm:
    table = _section(raw, "arm")
    specs = {
        "preset": choice(*sorted(PRESETS), default=None),
        "n_segments": integer(1, 64, default=None),
        "length": numbers(0, lo_open=True, scalar=True, default=None),
        "mass": numbers(0, lo_open=True, scalar=True, default=None),
        "stiffness": numbers(0, scalar=True, default=None),
        "damping": numbers(0, scalar=True, default=None),
        "base": _Key("'upright', 'hanging' or a 4x4 homogeneous transform (4 rows of 4)",
                     _base, default=None),
        "gravity": numbers(size=3, default=None),
        "coordinates": choice("phi_theta", "theta_xy", default=None),
    }
    v = _take(table, "arm", specs)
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
    for key in ("length", "mass", "stiffness", "damping"):
        x = v[key]
        if isinstance(x, list) and len(x) != n:
            raise ConfigError(f"arm.{key}: expected a number or {n} numbers (one per segment), "
                              f"got {len(x)} numbers")
    try:
        if arm is None:
            return SoftArm(n, v["length"], v["mass"], v["stiffness"] or 0.0,
                           v["damping"] or 0.0, **kw)
        changes = {k: v[k] for k in ("length", "mass", "stiffness", "damping")
                   if v[k] is not None}
        return arm.replace(**changes) if changes else arm
    except PccPinError as exc:
        raise ConfigError(f"arm: {str(exc).splitlines()[0]}") from None


def _layout(raw: Mapping[str, Any], arm: SoftArm) -> ChamberLayout:
    table = _section(raw, "chambers")
    v = _take(table, "chambers", {
        "angles_deg": numbers(nested=True, default=[0.0, 90.0, 180.0, 270.0]),
        "alpha": numbers(0, lo_open=True, scalar=True, nested=True),
        "p_min": number(-1.0, 10.0, default=0.0),
        "p_max": number(0.0, 10.0, lo_open=True, default=2.0),
        "bias": number(0.0, 10.0, default=0.0),
    })
    try:
        return ChamberLayout(arm.n_segments, v["angles_deg"], v["alpha"], v["p_min"],
                             v["p_max"], v["bias"])
    except PccPinError as exc:
        msg = str(exc).splitlines()[0]
        key = msg.split(" ", 1)[0]
        if key in v:
            raise ConfigError(f"chambers.{msg}") from None
        raise ConfigError(f"chambers: {msg}") from None


def _controller(raw: Mapping[str, Any], arm: SoftArm) -> ControllerConfig:
    n2 = arm.nq
    kp0, kd0 = default_gains(arm)
    v = _take(_section(raw, "controller"), "controller", {
        "kp": numbers(0, size=n2, default=None),
        "kd": numbers(0, size=n2, default=None),
        "eps": number(0, 1, lo_open=True, default=0.05),
        "velocity_cutoff_hz": number(0, 1e5, default=200.0),
    })
    return ControllerConfig(kp=np.array(v["kp"]) if v["kp"] is not None else kp0,
                            kd=np.array(v["kd"]) if v["kd"] is not None else kd0, eps=v["eps"],
                            velocity_cutoff_hz=v["velocity_cutoff_hz"] or None)


def _reference(raw: Mapping[str, Any], arm: SoftArm) -> ReferenceConfig:
    v = _kinded(raw, "reference", {"blend_time": number(0, 600, default=5.0)}, {
        "posture": {}, "lemniscate": {}, "hold": {"q": numbers(size=arm.nq, default=None)}})
    if v["kind"] == "posture" and "blend_time" in _section(raw, "reference"):
        raise ConfigError("reference.blend_time: not used with reference.kind = 'posture' "
                          "(it starts straight)")
    q = None if v.get("q") is None else np.array(v["q"])
    return ReferenceConfig(v["kind"], v["blend_time"], q)


def _loop(raw: Mapping[str, Any], layout: ChamberLayout) -> LoopConfig:
    lo, hi = RATE_RANGE
    v = _take(_section(raw, "loop"), "loop", {
        "rate_hz": number(lo, hi),
        "duration": number(0, 86400, lo_open=True),
        "stale_timeout": number(0, 10, lo_open=True, default=0.1),
        "max_slew_bar_per_s": number(0, 1e5, lo_open=True, default=100.0),
        "max_pressure": number(0, 10, lo_open=True, default=layout.p_max),
        "max_moment": number(0, 1e4, lo_open=True, default=100.0),
        "realtime": boolean(default=True),
    })
    if v["max_pressure"] < layout.p_max:
        raise ConfigError(f"chambers.p_max: expected <= loop.max_pressure "
                          f"({v['max_pressure']:g} bar), got {layout.p_max:g}")
    if v["stale_timeout"] < 1.0 / v["rate_hz"]:
        raise ConfigError(f"loop.stale_timeout: expected >= one period "
                          f"({1.0 / v['rate_hz']:g} s), got {v['stale_timeout']:g}")
    return LoopConfig(**v)


def _resolve(path: str, base_dir: Path) -> Path:
    p = Path(path).expanduser()
    return p if p.is_absolute() else base_dir / p


def _backend_frames(raw: Mapping[str, Any], arm: SoftArm, layout: ChamberLayout,
                    loop: LoopConfig, base_dir: Path) -> tuple[SectionConfig, SectionConfig]:
    b = _kinded(raw, "backend", {}, _BACKENDS)
    bkind = b.pop("kind")
    if bkind == "modbus":
        regs = b["register_map"]
        if regs is not None and len(regs) != layout.n_chambers:
            raise ConfigError(f"backend.register_map: expected {layout.n_chambers} register "
                              f"addresses (one per chamber), got {len(regs)}")
        if regs is not None and len(set(regs)) != len(regs):
            raise ConfigError(f"backend.register_map: expected distinct addresses, got {regs}")
        if round(loop.max_pressure * b["scale"]) > 0xFFFF or layout.p_min < 0:
            raise ConfigError(f"backend.scale: [p_min, max_pressure] * scale = "
                              f"[{layout.p_min * b['scale']:g}, {loop.max_pressure * b['scale']:g}]"
                              " must fit an unsigned 16-bit register")
    table = _section(raw, "frames")
    f = _kinded(raw, "frames", {}, _FRAMES)
    fkind = f.pop("kind")
    if bkind == "simulated":
        if fkind != "simulated":
            raise ConfigError(f"frames.kind: expected 'simulated' with backend.kind = "
                              f"'simulated' (the frames are its plant's), got {fkind!r}")
        extra = [k for k in table if k != "kind"]
        if extra:
            raise ConfigError(f"frames.{extra[0]}: not used with backend.kind = 'simulated' "
                              f"(set backend.{extra[0]})")
    if fkind == "replay":
        from .frames import load_frames

        path = _resolve(f["path"], base_dir)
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
        if np.all(np.isfinite(frames[0, 0])):
            try:
                arm.check_base(frames[0, 0], "the recording")
            except PccPinError as exc:
                raise ConfigError(f"frames.path: {exc} (set arm.base)") from None
        f["path"] = str(path)
    return SectionConfig(bkind, b), SectionConfig(fkind, f)


def parse_config(raw: Mapping[str, Any], *, source: str = "<dict>",
                 base_dir: str | Path | None = None) -> Config:
    """Validate a configuration given as nested dicts (as TOML parses them).

    Raises:
        ConfigError: one line naming the first bad key (missing, unknown, wrong type, out of
            range, or inconsistent with another key).
    """
    if not isinstance(raw, Mapping):
        raise ConfigError(f"expected a table of sections, got {_show(raw)}")
    for name in raw:
        if name not in SECTIONS:
            raise _unknown("", name, list(SECTIONS))
    base = Path.cwd() if base_dir is None else Path(base_dir)
    arm = _arm(raw)
    layout = _layout(raw, arm)
    controller = _controller(raw, arm)
    reference = _reference(raw, arm)
    loop = _loop(raw, layout)
    backend, frames = _backend_frames(raw, arm, layout, loop, base)
    return Config(arm=arm, layout=layout, controller=controller, reference=reference, loop=loop,
                  backend=backend, frames=frames, source=source, base_dir=base)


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
    return parse_config(raw, source=str(path), base_dir=path.resolve().parent)
