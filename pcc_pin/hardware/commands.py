"""The hardware commands of the CLI: ``pcc-pin run`` and ``pcc-pin valves check``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..errors import ConfigError, HardwareError, SafetyStop
from .config import load_config
from .rig import run_hardware
from .valves.check import check_valves

__all__ = ["main_run", "main_valves_check"]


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
    """``pcc-pin valves check [--host H] [--port P] [--config FILE] ...``: ramp each valve in turn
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
