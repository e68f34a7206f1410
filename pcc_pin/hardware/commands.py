"""The hardware commands of the CLI: ``pcc-pin run``, ``pcc-pin identify`` and ``pcc-pin
valves check`` (``pcc-pin mocap calibrate``: :mod:`~pcc_pin.hardware.calibration`).

All run inside one :func:`~pcc_pin.hardware.signals.deferred_signals` scope from the first
line to the last (the CLI's, handed down as ``stop``, or their own): SIGINT, SIGTERM or
SIGHUP at any point vent the valves (if open), keep the log (if any), and end in one
:class:`~pcc_pin.errors.SignalStop` line. Output is best effort: after a SIGHUP
(a closed ssh session) the terminal may be gone, and printing must not cost the log.
Third-party loggers (pymodbus' "Connection to ... failed", "No response received ...") are
silent unless ``verbose``.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, HardwareError, InputError, SafetyStop
from ..validation import output_file
from .config import Config, load_config
from .config.controller import ControllerConfig
from .motors import TendonDrive
from .rig import check_duration, check_log_path, run_hardware
from .signals import StopRequest, stop_scope
from .valves.check import check_valves

__all__ = ["configure_logging", "describe_io", "main_identify", "main_run",
           "main_valves_check"]


def configure_logging(verbose: bool = False) -> None:
    """Third-party log records to stderr (``verbose``: INFO and up) or nowhere.

    Without a handler anywhere, Python prints WARNING records of any library to stderr (its
    "last resort"); a :class:`logging.NullHandler` on the root logger ends that.
    """
    root = logging.getLogger()
    if verbose:
        logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    elif not root.handlers:
        root.addHandler(logging.NullHandler())


def _best_effort(out: Callable[[str], Any]) -> Callable[[str], None]:
    def say(text: str) -> None:
        try:
            out(text)
        except OSError:  # the terminal is gone (SIGHUP, a closed pipe): the log matters more
            pass
    return say


def main_run(config_path: str | Path, dry_run: bool = False, duration: float | None = None,
             log_path: str | Path | None = None, *, realtime: bool | str | None = None,
             csv_path: str | Path | None = None, verbose: bool = False,
             out: Callable[[str], Any] = print, stop: StopRequest | None = None) -> int:
    """``pcc-pin run CONFIG [--dry-run] [--csv FILE] [--duration S] [--log FILE]
    [--realtime | --realtime-required] [--verbose]``.

    Prints what runs, the real-time line (what was granted, or refused: ``realtime``
    overrides ``loop.realtime``, :mod:`~pcc_pin.hardware.realtime`), then the loop timing
    table and the tracking RMS (over the window of
    :func:`~pcc_pin.hardware.rig.rms_window`, and the whole run). With ``log_path`` the
    log is streamed to that file during the run (constant memory, crash-safe: see
    :class:`~pcc_pin.hardware.log.TickRecorder`); without, only its statistics are kept.
    Returns 0. On a watchdog stop or a signal prints the partial summary (the log file has
    every tick up to the stop) and re-raises the :class:`SafetyStop`, whose one line (the
    reason) the CLI prints: the summary leaves it out, so it is said once.

    Raises:
        ConfigError, InputError, HardwareError, SafetyStop (SignalStop): one-line messages for
            the CLI.
    """
    say = _best_effort(out)
    with stop_scope(stop) as stop:
        configure_logging(verbose)
        csv_path, log_path = _check_paths(csv_path, log_path, dry_run)
        cfg = load_config(config_path)
        shown = cfg.for_dry_run(csv_path) if dry_run else cfg
        dur = check_duration(cfg, duration)
        say(f"{'dry run' if dry_run else 'run'} {cfg.source}: {cfg.arm.n_segments} segments, "
            f"{cfg.layout.n_chambers} {_channels(cfg)}, reference {cfg.reference.kind}, "
            f"{cfg.loop.rate_hz:g} Hz for {dur:g} s; {describe_io(shown)}")
        say(describe_controller(cfg.controller))
        say(cfg.make_controller().stiffness_report())
        try:
            log = run_hardware(cfg, dry_run=dry_run, duration=dur, realtime=realtime,
                               csv_path=csv_path, log_path=log_path, keep=False, say=say,
                               stop=stop)
        except (SafetyStop, HardwareError) as exc:
            partial = getattr(exc, "log", None)
            if partial is not None:
                say(partial.summary(stop_reason=False))  # the reason: the CLI's error line
                if log_path is not None:
                    say(f"partial log written to {log_path}")
            raise
        say(log.summary())
        if log_path is not None:
            say(f"log written to {log_path}")
        stop.raise_if_requested("after the run (valves vented, log written)")
    return 0


def describe_controller(c: ControllerConfig) -> str:
    """One line: the feedback, its bandwidth, the learned residual if any and the checked
    loop's figures (of the loop without the residual)."""
    law = ("(17)" + (" alone" if c.policy is None else "") if c.feedback == "paper" else
           f"(17) + modal law, bandwidth {c.bandwidth:.3g} rad/s")
    if c.integral_time is not None:
        law += f", integral action tau_I {c.integral_time:.3g} s"
    if c.policy is not None:  # the figures are the loop's without it: a policy has none
        law += f" + the learned residual {c.policy}"
    return f"controller: {law}; {c.figures}"


def _check_paths(csv_path: str | Path | None, log_path: str | Path | None, dry_run: bool
                 ) -> tuple[Path | None, Path | None]:
    """The files a command writes (``~`` expanded), checked before it reads its configuration
    or says what runs."""
    if csv_path is not None and not dry_run:
        raise InputError("csv (--csv): only with --dry-run (otherwise the configured valves "
                         "are used)")
    return (None if csv_path is None else output_file(csv_path, "csv (--csv)"),
            None if log_path is None else check_log_path(log_path))


def describe_io(cfg: Config) -> str:
    """``valves -> ...; frames: ...`` of a configuration, for the first line of a command."""
    b, f = cfg.backend, cfg.frames
    what = "valves" if _channels(cfg) == "chambers" else "motors"
    if b.kind == "dynamixel":
        valves = f"Dynamixel {b['device']} ids {b['ids']}"
    elif b.kind == "modbus":
        valves = f"Modbus/TCP {b['host']}:{b['port']}"
    elif b.kind == "csv":
        valves = ("CSV (not kept: --csv FILE writes it)" if b["path"] == os.devnull
                  else f"CSV {b['path']}")
    else:
        valves = f"simulated valves ({b['plant']} plant)"
    frames = f.kind
    if f.kind == "simulated":
        frames += " (tendon plant)" if what == "motors" else f" ({f['plant']} plant)"
    elif f.kind == "motioncapture":
        frames += f" ({f['system']} at {f['host']}, bodies {', '.join(f['bodies'])})"
    return f"{what} -> {valves}; frames: {frames}"


def _channels(cfg: Config) -> str:
    """What the configuration's actuators are: "chambers", or a tendon arm's "motors"."""
    return "motors" if isinstance(cfg.layout, TendonDrive) else "chambers"


def main_valves_check(host: str | None = None, port: int | None = None, *,
                      config_path: str | Path | None = None, n_chambers: int | None = None,
                      ramp_to_bar: float = 0.3, ramp_time: float = 1.0, rate_hz: float = 50.0,
                      unit_id: int | None = None, register_map: Sequence[int] | None = None,
                      timeout: float | None = None, scale: float | None = None,
                      verbose: bool = False, out: Callable[[str], Any] = print,
                      stop: StopRequest | None = None) -> int:
    """``pcc-pin valves check [--host H] [--port P] [--config FILE] ...``: ramp each valve in
    turn (:func:`~pcc_pin.hardware.valves.check.check_valves`), vent. Settings not given come
    from the config's ``[backend]`` (kind ``modbus``) and ``[chambers]``, else the defaults
    (port 502, 12 chambers, unit 1, registers 0..n-1, timeout 0.5 s, 1000 counts/bar).

    Returns 0 if every valve read back what was sent and the terminal ended vented, else 1.

    Raises:
        ConfigError: bad config, or no host. HardwareError: the terminal failed (vented).
        SignalStop: a stop signal (vented).
    """
    with stop_scope(stop) as stop:
        configure_logging(verbose)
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
        stop.raise_if_requested("before the check: nothing sent")
        report = check_valves(d["host"], d["port"], d["n_chambers"], ramp_to_bar, ramp_time,
                              rate_hz, d["unit_id"], d["register_map"], _best_effort(out),
                              timeout=d["timeout"], scale=d["scale"], p_max=d["p_max"],
                              stop=stop)
    return 0 if report["ok"] else 1


def main_identify(config_path: str | Path, output: str | Path | None = None, *,
                  dry_run: bool = False, csv_path: str | Path | None = None,
                  log_path: str | Path | None = None, levels: Sequence[float] | None = None,
                  level_time: float = 1.0, segments: str = "all", verbose: bool = False,
                  out: Callable[[str], Any] = print, stop: StopRequest | None = None) -> int:
    """``pcc-pin identify CONFIG [--dry-run] [--output FILE] ...``: the paper's step experiments
    through the configured valves and frames (:func:`~pcc_pin.hardware.identify.identify_rig`),
    the fit's report, and the identified ``[arm] stiffness, damping`` and ``[chambers] alpha``
    written to ``output`` (TOML). Signals and stops as :func:`main_run`.

    Raises:
        ConfigError, InputError, HardwareError, SafetyStop (SignalStop): one-line messages.
    """
    from .identify import LEVELS, StepPlan, identify_rig

    say = _best_effort(out)
    with stop_scope(stop) as stop:
        configure_logging(verbose)
        csv_path, log_path = _check_paths(csv_path, log_path, dry_run)
        if output is not None:
            output = output_file(output, "output (--output)")
        plan = StepPlan(tuple(levels) if levels else LEVELS, level_time, segments)

        def started(cfg: Config, duration: float) -> None:
            say(f"identify {cfg.source}{' (dry run)' if dry_run else ''}: "
                f"{cfg.arm.n_segments} segments, {cfg.layout.n_chambers} chambers, "
                f"{cfg.loop.rate_hz:g} Hz for {duration:.3g} s; {describe_io(cfg)}")

        try:
            found = identify_rig(config_path, dry_run=dry_run, plan=plan, csv_path=csv_path,
                                 log_path=log_path, on_start=started, stop=stop)
        except (SafetyStop, HardwareError) as exc:
            partial = getattr(exc, "log", None)
            if partial is not None:
                say(partial.timing_table())
            raise
        stop.raise_if_requested("after the experiments (valves vented): nothing fitted")
        say(found.log.timing_table())
        say(found.report())
        cfg = load_config(config_path)
        if cfg.frames.kind == "simulated" or dry_run:  # the simulated arm's own values
            k, b, a = cfg.arm.stiffnesses, cfg.arm.dampings, [
                float(np.mean(cfg.layout.alpha[cfg.layout.chambers_of(i)]))
                for i in range(cfg.arm.n_segments)]
            err = [100 * np.max(np.abs(np.asarray(x) / np.asarray(y) - 1))
                   for x, y in ((found.k, k), (found.beta, b), (found.alpha, a))]
            say(f"simulated arm: k {_list(k)}, beta {_list(b)}, alpha {_list(a)}; largest "
                f"errors {err[0]:.2f} %, {err[1]:.2f} %, {err[2]:.2f} %")
        if output is not None:
            Path(output).write_text(found.toml(str(config_path)))
            say(f"wrote {output}: [arm] stiffness, damping and [chambers] alpha")
    return 0


def _list(x: Sequence[float]) -> str:
    return ", ".join(f"{float(v):.4g}" for v in x)
