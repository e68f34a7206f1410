"""Dynamixel-class servos (protocol 2.0, X-series control table) through ROBOTIS's
``dynamixel-sdk`` (optional extra: ``pip install pcc-pin[dynamixel]``), in position mode.

Control table used (X-series, e.g. XM430/XL430; bytes little-endian)::

    11  Operating Mode        1   3 = position control (written with the torque off)
    48  Max Position Limit    4   zero + n_lim  [ticks]  (EEPROM: the servo's own limit)
    52  Min Position Limit    4   zero - n_lim
    64  Torque Enable         1   1 on / 0 off (relaxed)
    116 Goal Position         4   ticks
    126 Present Current       2   signed, 2.69 mA per unit
    132 Present Position      4   signed ticks

Angles: ``ticks = zero_k + s_k round(u_k / TICK)``, ``TICK = 2 pi / 4096`` [rad], the offset
clipped to ``n_lim = floor(limits_k / TICK)``; so a goal on the wire never leaves
``[zero_k - n_lim, zero_k + n_lim]`` (the command was checked against ``limits`` before, and
the servo refuses anything outside its EEPROM limits, a third line).

Opening pings every servo, turns its torque off, sets position mode and the limits, reads
the present positions (:attr:`last_sent` then: the loop's slew check of the first command
starts from where the servos are, not from 0) and leaves them relaxed. The first command
writes the goals (one sync write) *then* enables the torque, so a servo starts toward the
new goal, never an old one; every ``read_back_every``-th command reads the positions back
(a sync write has no answer: a dead bus shows there).
:meth:`vent` (every way the loop stops, ``close``) turns the torque off on every servo, each
one tried even if an earlier one failed, also after a transaction the loop's deadline cut
short (the SDK's busy flag cleared, the late answers dropped). A servo that does not answer
within ``timeout`` (default the SDK's ``2 * LATENCY_TIMER + 2`` ms, 34 ms, plus the packet's
time on the wire) is a :class:`~pcc_pin.errors.HardwareError`.
One owner per bus: a :class:`~pcc_pin.hardware.lock.BusLock` on the device is taken before
the port opens (a second loop on the bus is refused and sends nothing).

A process killed outright (SIGKILL, the OOM killer, a segfault) runs no code, so the backend
starts a *guardian* (``guardian=True``, the default; ``_dynamixel_guardian.py``) before the
port opens: a small process (the interpreter and the SDK, no pcc_pin) that holds the port
settings and the ids and blocks on a pipe from this process. ``close`` tells it to leave; the
pipe's EOF without that word means this process died: the guardian takes the bus lock (free
once the owner is gone), opens the port and writes Torque Enable = 0 to every servo, each one
tried, never a goal (``tests/test_dynamixel_guardian.py``: after a SIGKILL mid-run every
servo is relaxed within 5 s, nothing else written; 96 ms at worst over 10 kills on the
emulator, six servos). It costs nothing per command (one ``waitpid`` at
each read-back checks that it still runs: a guardian that died ends the run); a guardian
that does not start is a :class:`~pcc_pin.errors.HardwareError` before anything is sent.
It cannot cover the computer losing power or freezing, the USB cable pulled, nor a
``fork()`` without ``exec`` that outlives this process (the copy holds the pipe and the
lock). The servos' own Bus Watchdog (X series, register 98: torque off when no packet
arrives within N x 20 ms) would be the line for those; it is not armed here: the emulator
the tests use does not model it, so nothing would test it. Valves have no such guardian.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import HardwareError, ParameterError
from .._child import reap, stderr_tail, wait_ready
from ..lock import BusLock
from ._dynamixel_guardian import port_class, torque_off
from .backends import MotorBackend

__all__ = ["ADDR", "TICK", "DynamixelMotors"]

TICK = 2.0 * math.pi / 4096  # [rad] one position unit of the X series
CURRENT_UNIT = 2.69e-3  # [A] one Present Current unit
ADDR = {"operating_mode": 11, "max_position": 48, "min_position": 52, "torque": 64,
        "goal_position": 116, "present_current": 126, "present_position": 132}
POSITION_MODE = 3
SDK_TIMEOUT = 0.034  # [s] the SDK's own: 2 * LATENCY_TIMER (16 ms) + 2 ms
_GUARDIAN = Path(__file__).with_name("_dynamixel_guardian.py")
GUARDIAN_START = 30.0  # [s] the guardian's start-up bound (an interpreter on a loaded machine)


def _sdk() -> Any:
    try:
        import dynamixel_sdk
    except ImportError:
        raise HardwareError("the Dynamixel backend needs ROBOTIS's dynamixel-sdk: "
                            "pip install 'pcc-pin[dynamixel]'") from None
    return dynamixel_sdk


def _le(value: int, size: int) -> list[int]:
    return list(int(value).to_bytes(size, "little", signed=value < 0))


class DynamixelMotors(MotorBackend):
    """Position-mode servos on one protocol-2.0 bus (module docstring).

    Args:
        device: serial device, e.g. ``/dev/ttyUSB0`` (a pseudo-terminal in the tests).
        ids: the servos' bus ids (1..252), one per motor, in motor order.
        limits: ``|u_k| <= limits_k`` [rad] (> 0, below pi), one number or one per motor.
        baudrate: the bus rate [bit/s] (one the SDK knows).
        zero_ticks: each servo's position at ``u = 0`` [ticks] (a number or one per motor).
        signs: +1 / -1 per motor: the servo's direction relative to ``u``.
        read_back_every: read the present positions back after every this many commands
            (0: never): the goals go out as sync writes, which no servo answers, so without
            it a bus that stopped answering shows only when the torque is released.
        timeout: how long a servo may take to answer [s] (> 0), besides the packet's time on
            the wire.
        max_slew: see :class:`~pcc_pin.hardware.motors.MotorBackend` [rad/s].
        guardian: start the guardian process that relaxes the servos if this process dies
            without closing (module docstring); False: a SIGKILL leaves them holding.

    Raises:
        ParameterError: bad arguments (nothing opened).
        HardwareError: the SDK is missing, the device cannot be opened, or a servo does not
            answer or refuses a setting (the bus is closed again, servos relaxed if possible),
            or another process holds the bus, or the guardian does not start (nothing sent).
    """

    def __init__(self, device: str, ids: Sequence[int], limits: object, *,
                 baudrate: int = 57600, zero_ticks: object = 2048, signs: object = 1,
                 read_back_every: int = 10, timeout: float = SDK_TIMEOUT,
                 max_slew: float | None = None, guardian: bool = True) -> None:
        lim = np.asarray(limits, dtype=float)
        super().__init__(np.full(len(ids), float(lim)) if lim.ndim == 0 else lim,
                         max_slew=max_slew)
        m = self.n_motors
        if len(ids) != m or len(set(ids)) != m or not all(
                isinstance(i, (int, np.integer)) and 1 <= i <= 252 for i in ids):
            raise ParameterError(f"ids must be {m} distinct bus ids in [1, 252] (one per "
                                 f"motor), got {list(ids)}")
        if np.any(self.limits >= math.pi):
            raise ParameterError(f"limits [rad] must be below pi (one turn of the servo), got "
                                 f"{self.limits.tolist()}")
        zero = np.broadcast_to(np.asarray(zero_ticks), (m,)).astype(int)
        self.signs = np.broadcast_to(np.asarray(signs), (m,)).astype(int)
        if not set(self.signs.tolist()) <= {1, -1}:
            raise ParameterError(f"signs must be +1 or -1 per motor, got {self.signs.tolist()}")
        self.n_lim = np.floor(self.limits / TICK).astype(int)
        if np.any(zero - self.n_lim < 0) or np.any(zero + self.n_lim > 4095):
            raise ParameterError(f"zero_ticks +- the limits must stay in [0, 4095], got "
                                 f"zero_ticks {zero.tolist()}, limits {self.n_lim.tolist()} "
                                 "ticks")
        if isinstance(read_back_every, bool) or not isinstance(read_back_every, int) \
                or read_back_every < 0:
            raise ParameterError(f"read_back_every must be an integer >= 0, got "
                                 f"{read_back_every!r}")
        if not (isinstance(timeout, (int, float)) and 0 < timeout <= 10):
            raise ParameterError(f"timeout must be a number in (0, 10] [s], got {timeout!r}")
        self.read_back_every, self._sent = read_back_every, 0
        self.ids, self.zero = [int(i) for i in ids], zero
        self.device = str(device)
        sdk = _sdk()
        self._sdk = sdk
        self._port = port_class(sdk)(self.device, 1e3 * float(timeout))
        self._ph = sdk.PacketHandler(2.0)
        self._guard: subprocess.Popen | None = None
        self._lock = BusLock(self.device)  # before the port opens: a second owner sends nothing
        try:
            if guardian:  # before the port opens: a failure sends nothing
                self._start_guardian(int(baudrate), 1e3 * float(timeout))
            try:
                opened = self._port.openPort() and self._port.setBaudRate(int(baudrate))
            except Exception as exc:  # noqa: BLE001 - pyserial's errors, as ours
                raise HardwareError(f"cannot open {self.device}: {exc}") from None
            if not opened:
                raise HardwareError(f"cannot open {self.device} at {baudrate} bit/s")
            try:
                self._setup()
            except BaseException:
                self._port.closePort()
                raise
        except BaseException:
            self._closed = True
            self._dismiss_guardian()
            self._lock.release()
            raise
        self._goals = sdk.GroupSyncWrite(self._port, self._ph, ADDR["goal_position"], 4)
        self._positions = sdk.GroupSyncRead(self._port, self._ph, ADDR["present_position"], 4)
        for i in self.ids:
            self._positions.addParam(i)
        self._needs_vent = False  # relaxed by _setup
        try:  # where the servos are: what the slew checks of the first command start from
            self._last = self.positions()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------------- guardian
    def _start_guardian(self, baudrate: int, timeout_ms: float) -> None:
        """Start the guardian and wait for its ``R`` (within ``GUARDIAN_START``)."""
        args = {"device": self.device, "baudrate": baudrate, "ids": self.ids,
                "timeout_ms": timeout_ms, "lock": str(self._lock.path)}
        self._guard_err = tempfile.TemporaryFile()
        try:
            self._guard = subprocess.Popen(
                [sys.executable, str(_GUARDIAN), json.dumps(args)], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, stderr=self._guard_err, bufsize=0,
                start_new_session=True)  # terminal signals go to the loop, which closes
        except OSError as exc:
            self._guard_err.close()
            raise HardwareError(f"{self.device}: cannot start the guardian process: {exc}"
                                ) from None
        why = wait_ready(self._guard, self._guard_err, GUARDIAN_START, "it",
                         f"no word from it within {GUARDIAN_START:g} s")
        if why is None:
            return
        self._guard.kill()  # it relaxes nothing before its R
        self._dismiss_guardian()
        raise HardwareError(f"{self.device}: the guardian process (which relaxes the servos "
                            f"if this process is killed) did not start: {why}; "
                            "guardian=False runs without it")

    def _check_guardian(self) -> None:
        """Raise if the guardian ended (one ``waitpid``, at the read-backs only)."""
        if self._guard is not None and self._guard.poll() is not None:
            why = stderr_tail(self._guard_err)
            raise HardwareError(f"{self.device}: the guardian process ended (status "
                                f"{self._guard.returncode}: {why}): a kill would leave the "
                                "servos holding")

    def _dismiss_guardian(self) -> None:
        """Tell the guardian to leave without sending anything, and wait for it."""
        proc, self._guard = self._guard, None
        if proc is None:
            return
        for step in (lambda: proc.stdin.write(b"X"), proc.stdin.close):  # type: ignore[union-attr]
            try:
                step()
            except OSError:  # it is gone already
                pass
        reap(proc, self._guard_err, GUARDIAN_START, terminate=False)  # it ignores SIGTERM

    # ----------------------------------------------------------------------------- wire
    def _check(self, what: str, dxl_id: int, result: int, error: int) -> None:
        if result != self._sdk.COMM_SUCCESS:
            raise HardwareError(f"servo {dxl_id}: {what}: {self._ph.getTxRxResult(result)}")
        if error:
            raise HardwareError(f"servo {dxl_id}: {what}: {self._ph.getRxPacketError(error)}")

    def _wire(self, what: str, fn: Any, *args: Any) -> Any:
        """``fn(*args)`` of the SDK, its serial port's failures (a device gone) as ours."""
        try:
            return fn(*args)
        except OSError as exc:  # pyserial's SerialException is one
            raise HardwareError(f"{what}: the serial port failed: {exc}") from None

    def _write_table(self, dxl_id: int, name: str, value: int, size: int) -> None:
        fn = {1: self._ph.write1ByteTxRx, 4: self._ph.write4ByteTxRx}[size]
        what = f"write {name} = {value}"
        self._check(what, dxl_id, *self._wire(f"servo {dxl_id}: {what}", fn, self._port, dxl_id,
                                              ADDR[name], int(value) & ((1 << 8 * size) - 1)))

    def _setup(self) -> None:
        for k, i in enumerate(self.ids):
            _, result, error = self._wire(f"servo {i}: ping", self._ph.ping, self._port, i)
            self._check("ping", i, result, error)
            self._write_table(i, "torque", 0, 1)
            self._write_table(i, "operating_mode", POSITION_MODE, 1)
            self._write_table(i, "max_position", int(self.zero[k] + self.n_lim[k]), 4)
            self._write_table(i, "min_position", int(self.zero[k] - self.n_lim[k]), 4)

    def ticks(self, motors_rad: np.ndarray) -> np.ndarray:
        """Goal positions [ticks] of checked angles [rad] (module docstring)."""
        off = np.clip(np.rint(np.asarray(motors_rad) / TICK).astype(int), -self.n_lim,
                      self.n_lim)
        return self.zero + self.signs * off

    def _write(self, motors_rad: np.ndarray) -> None:
        self._goals.clearParam()
        for i, t in zip(self.ids, self.ticks(motors_rad)):
            self._goals.addParam(i, _le(int(t), 4))
        result = self._wire("sync write of the goals", self._goals.txPacket)
        if result != self._sdk.COMM_SUCCESS:
            raise HardwareError(f"sync write of the goals: {self._ph.getTxRxResult(result)}")
        if self.relaxed:
            for i in self.ids:
                self._write_table(i, "torque", 1, 1)
        self._sent += 1
        if self.read_back_every and self._sent % self.read_back_every == 0:
            self.positions()  # raises if the bus stopped answering
            self._check_guardian()

    def _relax(self) -> None:
        problems: list[str] = []
        try:  # a send cut short by the deadline
            self._wire("recovering the port", self._port.recover)
        except HardwareError as exc:  # the busy flag is cleared all the same: carry on
            problems.append(str(exc))
        failed = torque_off(self._sdk, self._ph, self._port, self.ids)  # each one tried
        problems += failed.values()
        if problems:
            raise HardwareError("; ".join(problems))

    def _release(self) -> None:
        try:
            self._wire("closing the port", self._port.closePort)
        finally:
            self._lock.release()
            self._dismiss_guardian()  # after the relax (close vents first)

    # ------------------------------------------------------------------------- read back
    def positions(self) -> np.ndarray:
        """The servos' present angles (n_motors,) [rad] (one sync read)."""
        result = self._wire("sync read of the positions", self._positions.txRxPacket)
        if result != self._sdk.COMM_SUCCESS:
            raise HardwareError(f"sync read of the positions: {self._ph.getTxRxResult(result)}")
        raw = [self._positions.getData(i, ADDR["present_position"], 4) for i in self.ids]
        ticks = np.array([int(r) - (1 << 32) if int(r) >= 1 << 31 else int(r) for r in raw])
        return self.signs * (ticks - self.zero) * TICK

    def currents(self) -> np.ndarray:
        """The servos' present currents (n_motors,) [A] (one read each)."""
        out = np.empty(self.n_motors)
        for k, i in enumerate(self.ids):
            value, result, error = self._wire(f"servo {i}: read present current",
                                              self._ph.read2ByteTxRx, self._port, i,
                                              ADDR["present_current"])
            self._check("read present current", i, result, error)
            out[k] = (value - 65536 if value >= 32768 else value) * CURRENT_UNIT
        return out
