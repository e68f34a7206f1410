"""Bench check of a Modbus/TCP valve terminal: read back, slow ramp per valve, vent.

Run with the arm's chambers free to inflate (or disconnected): every valve, one at a time,
ramps 0 -> ``ramp_to_bar`` -> 0 [bar] as a triangle over ``ramp_time`` [s]; all the others
stay at 0. The valves are vented at the end, on any error, and on a stop signal (polled
before every command when a :class:`~pcc_pin.hardware.signals.StopRequest` is given).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ...errors import HardwareError, ParameterError, SignalStop
from ..signals import StopRequest
from .modbus import ModbusValves


def _ramp(ramp_to_bar: float, ramp_time: float, rate_hz: float) -> np.ndarray:
    """Triangle 0 -> peak -> 0 sampled at ``rate_hz``; starts and ends at exactly 0.

    The number of steps is rounded up to an even one so the peak itself is commanded.
    """
    n = 2 * max(1, math.ceil(ramp_time * rate_hz / 2))
    s = np.linspace(0.0, 1.0, n + 1)
    return ramp_to_bar * (1.0 - np.abs(2.0 * s - 1.0))


def _ramp_one(valves: ModbusValves, j: int, ramp: np.ndarray, step: float, tol: float,
              sleep: Callable[[float], Any], stop: StopRequest | None) -> dict[str, Any]:
    """Ramp valve ``j`` (the others at 0), one command every ``step`` [s]; its report entry."""
    peak_k = int(np.argmax(ramp))
    command = np.zeros(valves.n_chambers)
    peak_read = float("nan")
    for k, p in enumerate(ramp):
        if stop is not None:
            stop.raise_if_requested(f"valves check stopped at valve {j + 1}")
        command[j] = p
        valves.send(command)
        if k == peak_k:
            peak_read = float(valves.read_back()[j])
        sleep(step)
    end_read = float(valves.read_back()[j])
    return {"chamber": j, "register": valves.register_map[j],
            "peak_sent_bar": float(ramp[peak_k]), "peak_read_bar": peak_read,
            "end_read_bar": end_read,
            "ok": abs(peak_read - ramp[peak_k]) <= tol and abs(end_read) <= tol}


def check_valves(host: str, port: int = 502, n_chambers: int = 12, ramp_to_bar: float = 0.3,
                 ramp_time: float = 1.0, rate_hz: float = 50, unit_id: int = 1,
                 register_map: Sequence[int] | None = None,
                 progress: Callable[[str], Any] | None = print, *, timeout: float = 0.5,
                 scale: float = 1000.0, p_max: float = 2.0,
                 sleep: Callable[[float], Any] = time.sleep,
                 stop: StopRequest | None = None) -> dict[str, Any]:
    """Connect, read back, ramp each valve in turn, vent; return what was read.

    Args:
        host, port, n_chambers, unit_id, register_map, timeout, scale: see
            :class:`~pcc_pin.hardware.valves.modbus.ModbusValves`.
        ramp_to_bar: peak of each valve's ramp [bar], in (0, p_max].
        ramp_time: duration of one valve's ramp [s].
        rate_hz: command rate during the ramp [Hz].
        progress: called with one line per step (None: silent).
        sleep: waits between commands (tests pass a no-op).
        stop: polled before every command; once set, the check vents and raises.

    Returns:
        ``{"host", "port", "unit_id", "registers", "initial_bar", "valves", "final_bar",
        "vented", "ok"}`` where ``valves`` holds per chamber ``{"chamber", "register",
        "peak_sent_bar", "peak_read_bar", "end_read_bar", "ok"}`` (read-backs [bar]; ``ok``:
        the register held the peak, to one count, and returned to 0; ``vented``: the final
        read-back is all 0).

    Raises:
        ParameterError: bad ramp arguments. HardwareError: the terminal failed; valves were
            vented if it still answered, and the partial report is on the exception's
            ``report`` attribute. SignalStop: ``stop`` was set (valves vented).
    """
    if not 0 < ramp_to_bar <= p_max:
        raise ParameterError(f"ramp_to_bar must be in (0, {p_max}] bar, got {ramp_to_bar}")
    if not (ramp_time > 0 and rate_hz > 0):
        raise ParameterError(f"ramp_time [s] and rate_hz [Hz] must be > 0, got {ramp_time}, "
                             f"{rate_hz}")
    say = progress if progress is not None else (lambda _msg: None)
    ramp = _ramp(ramp_to_bar, ramp_time, rate_hz)
    tol = 1.0 / scale  # one register count [bar]
    report: dict[str, Any] = {"host": host, "port": port, "unit_id": unit_id, "valves": [],
                              "vented": False, "ok": False}
    say(f"connecting to {host}:{port} (unit {unit_id})")
    valves = ModbusValves(host, port, n_chambers=n_chambers, register_map=register_map,
                          unit_id=unit_id, scale=scale, timeout=timeout, p_max=p_max)
    stopped: SignalStop | None = None
    try:
        report["registers"] = list(valves.register_map)
        report["initial_bar"] = valves.read_back().tolist()
        say(f"read back {n_chambers} registers: {report['initial_bar']} bar")
        for j in range(n_chambers):
            say(f"valve {j + 1}/{n_chambers} (register {valves.register_map[j]}): ramp 0 -> "
                f"{ramp_to_bar} -> 0 bar over {ramp_time} s")
            entry = _ramp_one(valves, j, ramp, 1.0 / rate_hz, tol, sleep, stop)
            report["valves"].append(entry)
            say(f"  read {entry['peak_read_bar']:.3f} bar at the peak, "
                f"{entry['end_read_bar']:.3f} bar at the end: "
                f"{'ok' if entry['ok'] else 'MISMATCH'}")
        valves.vent()
        report["final_bar"] = valves.read_back().tolist()
        report["vented"] = bool(all(abs(p) <= tol for p in report["final_bar"]))
    except HardwareError as exc:
        exc.report = report  # type: ignore[attr-defined]
        say(f"error: {exc}; venting")
        raise
    except SignalStop as exc:
        stopped = exc
    finally:
        try:
            valves.close()  # vents (unless the check's own vent was the last command)
            vented = "valves vented"
        except HardwareError as exc:
            say(f"could not vent: {exc}")
            vented = f"VENTING FAILED ({str(exc).splitlines()[0]}): check the valves"
    if stopped is not None:
        err = SignalStop(f"{stopped}; {vented}", stopped.signum)
        err.report = report  # type: ignore[attr-defined]
        raise err
    report["ok"] = bool(report["vented"] and all(v["ok"] for v in report["valves"]))
    say(f"vented; read back {report['final_bar']} bar; {'OK' if report['ok'] else 'FAILED'}")
    return report
