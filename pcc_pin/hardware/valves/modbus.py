"""Valve terminal on Modbus/TCP (Festo MPA style): one holding register per valve, in mbar.

Each chamber's set-point is written as an unsigned 16-bit integer ``round(p * scale)``
(``scale = 1000``: bar -> mbar) into its holding register. Contiguous register maps go out as
one "write multiple registers" request (one request per command, so the chambers change
together); other maps as one "write single register" per chamber, in chamber order, stopping
at the first failure.

Bounded time: the synchronous pymodbus client runs with ``retries=0`` and ``timeout`` for both
connecting and waiting for an answer, so a call returns or raises within about
``2 * timeout`` (connect + one request) for a contiguous map. Refused connections, timeouts,
closed sockets and Modbus exception responses all raise
:class:`~pcc_pin.errors.HardwareError`; the socket is then dropped (also when anything else
interrupts a request, e.g. the loop's deadline timer) so the next call starts from a fresh
connection, never reading a late answer to an old request.

Safety around the terminal (all optional but the lock):

* one owner: a :class:`~pcc_pin.hardware.lock.TerminalLock` on ``host:port:unit`` is taken
  before connecting and held until :meth:`close`: a second backend on the same terminal, in
  this or another process on this machine, is refused before it writes anything;
* ``watchdog_writes``: ``(address, value)`` pairs written once, right after connecting and
  before any set-point, to arm the terminal's own communication watchdog (the only thing that
  vents when this process is killed, the machine loses power or the cable is pulled: see your
  terminal's manual for the registers, e.g. a timeout in ms). It stays armed after
  :meth:`close` (it then fires on the silence: harmless once vented; some terminals then want
  a fault reset);
* ``heartbeat_register``: a counter (0..65535, wrapping) written after every command, for
  terminals whose watchdog watches a register rather than any traffic;
* ``read_back_every = N``: before every N-th command, the valve registers are read back and
  must still hold what this process last wrote (to one count); anything else means another
  client is writing to the terminal, and :meth:`send` raises HardwareError.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np

from ...errors import HardwareError, ParameterError
from ..lock import TerminalLock
from .backends import ValveBackend

_U16_MAX = 0xFFFF


def _unit_keyword(client: Any) -> str:
    """The client's device-id keyword: ``device_id`` (pymodbus >= 3.10) or ``slave`` (older)."""
    params = inspect.signature(client.write_register).parameters
    return "device_id" if "device_id" in params else "slave"


def _terminal_settings(valve_registers: list[int], watchdog_writes: Sequence[tuple[int, int]],
                       heartbeat_register: int | None, read_back_every: int
                       ) -> list[tuple[int, int]]:
    """The checked watchdog writes (module docstring), or ParameterError naming the setting."""
    arm_writes = [(int(a), int(v)) for a, v in watchdog_writes]
    extra = [a for a, _ in arm_writes] + ([] if heartbeat_register is None
                                          else [int(heartbeat_register)])
    if not all(0 <= a <= _U16_MAX for a in extra) or not all(
            0 <= v <= _U16_MAX for _, v in arm_writes):
        raise ParameterError(f"watchdog_writes and heartbeat_register must be addresses and "
                             f"values in [0, 65535], got {arm_writes}, {heartbeat_register}")
    if heartbeat_register is not None and heartbeat_register in valve_registers:
        raise ParameterError(f"heartbeat_register {heartbeat_register} is a valve's register")
    if not (isinstance(read_back_every, (int, np.integer)) and read_back_every >= 0):
        raise ParameterError(f"read_back_every must be an integer >= 0, got "
                             f"{read_back_every!r}")
    return arm_writes


class ModbusValves(ValveBackend):
    """Proportional valves behind a Modbus/TCP valve terminal.

    Args:
        host, port: the terminal's address.
        n_chambers: number of valves (the paper's arm: 12).
        register_map: holding-register address per chamber (default ``0 .. n-1``).
        unit_id: Modbus unit/device id.
        scale: register counts per bar (1000: the register holds mbar).
        byte_order: ``"big"`` (the Modbus standard) or ``"little"`` for terminals that expect
            the two bytes of a register swapped. Word order does not arise: one register
            per valve.
        timeout: bound [s] on connecting and on each request.
        p_min, p_max, max_slew: see :class:`~pcc_pin.hardware.valves.backends.ValveBackend`;
            ``p_min * scale >= 0`` and ``p_max * scale <= 65535``.
        watchdog_writes, heartbeat_register, read_back_every: see the module docstring.
        lock: take the terminal's lock (see the module docstring).

    Raises:
        HardwareError: the terminal is locked by another owner, cannot be reached within
            ``timeout``, or refuses the watchdog writes (nothing else was written).
    """

    def __init__(self, host: str, port: int = 502, *, n_chambers: int = 12,
                 register_map: Sequence[int] | None = None, unit_id: int = 1,
                 scale: float = 1000.0, byte_order: Literal["big", "little"] = "big",
                 timeout: float = 0.5, p_min: float = 0.0, p_max: float = 2.0,
                 max_slew: float | None = None,
                 watchdog_writes: Sequence[tuple[int, int]] = (),
                 heartbeat_register: int | None = None, read_back_every: int = 0,
                 lock: bool = True) -> None:
        super().__init__(n_chambers, p_min=p_min, p_max=p_max, max_slew=max_slew)
        if not (np.isfinite(scale) and scale > 0):
            raise ParameterError(f"scale must be > 0 [counts/bar], got {scale}")
        if self.p_min * scale < 0 or round(self.p_max * scale) > _U16_MAX:
            raise ParameterError(f"[p_min, p_max] * scale = [{self.p_min * scale}, "
                                 f"{self.p_max * scale}] must fit an unsigned 16-bit register")
        if byte_order not in ("big", "little"):
            raise ParameterError(f"byte_order must be 'big' or 'little', got {byte_order!r}")
        if not (np.isfinite(timeout) and timeout > 0):
            raise ParameterError(f"timeout must be > 0 [s], got {timeout}")
        if not 0 <= int(unit_id) <= 255:
            raise ParameterError(f"unit_id must be in [0, 255], got {unit_id}")
        regs = list(range(self.n_chambers)) if register_map is None else list(register_map)
        if len(regs) != self.n_chambers or not all(
                isinstance(r, (int, np.integer)) and 0 <= r <= _U16_MAX for r in regs):
            raise ParameterError(f"register_map must list {self.n_chambers} register addresses "
                                 f"in [0, 65535], got {register_map!r}")
        if len(set(regs)) != len(regs):
            raise ParameterError(f"register_map has repeated addresses: {regs}")
        arm_writes = _terminal_settings(regs, watchdog_writes, heartbeat_register,
                                        read_back_every)
        self.host, self.port, self.unit_id = host, int(port), int(unit_id)
        self.register_map = [int(r) for r in regs]
        self.contiguous = all(r == regs[0] + k for k, r in enumerate(regs))
        self.scale, self.byte_order, self.timeout = float(scale), byte_order, float(timeout)
        self.heartbeat_register = None if heartbeat_register is None else int(heartbeat_register)
        self.read_back_every = int(read_back_every)
        self._heartbeat = self._sends = 0

        from pymodbus.client import (
            ModbusTcpClient,  # lazy: only this backend needs pymodbus
        )

        self._lock = TerminalLock(host, self.port, self.unit_id) if lock else None
        self._client = ModbusTcpClient(host, port=self.port, timeout=self.timeout, retries=0)
        self._unit = {_unit_keyword(self._client): self.unit_id}
        try:
            if not self._client.connect():
                raise HardwareError(f"cannot connect to the Modbus/TCP valve terminal at "
                                    f"{host}:{self.port} within {self.timeout} s")
            for addr, value in arm_writes:
                self._call(f"arming the terminal's watchdog (register {addr} = {value})",
                           self._client.write_register, addr, value)
        except BaseException:
            self._closed = True
            self._release()
            raise

    # --------------------------------------------------------------------- encoding
    def encode(self, pressures_bar: np.ndarray) -> list[int]:
        """Register values of a (validated) command: ``round(p * scale)``, byte order applied."""
        counts = np.rint(np.asarray(pressures_bar, dtype=float) * self.scale).astype(int)
        counts = np.clip(counts, 0, _U16_MAX)  # the range check already holds; belt and braces
        if self.byte_order == "little":
            counts = ((counts & 0xFF) << 8) | (counts >> 8)
        return [int(c) for c in counts]

    def decode(self, registers: Sequence[int]) -> np.ndarray:
        """Pressures [bar] from register values."""
        counts = np.asarray(registers, dtype=int)
        if self.byte_order == "little":
            counts = ((counts & 0xFF) << 8) | (counts >> 8)
        return counts / self.scale

    # ------------------------------------------------------------------------- wire
    def _call(self, what: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """Run one client request; every failure becomes HardwareError (socket dropped)."""
        from pymodbus.exceptions import ModbusException

        where = f"Modbus/TCP {self.host}:{self.port} unit {self.unit_id}"
        try:
            response = fn(*args, **kwargs, **self._unit)
        except (ModbusException, OSError) as exc:
            self._client.close()
            raise HardwareError(f"{where}: {what} failed (timeout {self.timeout} s): {exc}") \
                from exc
        except BaseException:  # interrupted mid-request: its answer must not be read later
            self._client.close()
            raise
        if response is None or response.isError():
            self._client.close()
            code = getattr(response, "exception_code", None)
            raise HardwareError(f"{where}: {what} refused with Modbus exception code {code}")
        return response

    def send(self, pressures_bar: object) -> None:
        """See :meth:`ValveBackend.send`; every ``read_back_every``-th command first checks
        that the registers still hold the last one (HardwareError naming the register if
        not: another client writes to the terminal)."""
        self._sends += 1
        if self.read_back_every and self._sends > 1 \
                and (self._sends - 1) % self.read_back_every == 0:
            self._check_owner()
        super().send(pressures_bar)

    def _check_owner(self) -> None:
        held = self.read_back()
        ours = self.decode(self.encode(self._last))
        bad = np.flatnonzero(np.abs(held - ours) > 0.5 / self.scale)
        if bad.size:
            j = int(bad[0])
            raise HardwareError(
                f"Modbus/TCP {self.host}:{self.port} unit {self.unit_id}: another client is "
                f"writing to the terminal: register {self.register_map[j]} holds "
                f"{held[j]:.4g} bar, this process wrote {ours[j]:.4g} bar")

    def _write(self, pressures_bar: np.ndarray) -> None:
        values = self.encode(pressures_bar)
        if self.contiguous:
            self._call(f"writing registers {self.register_map[0]}..{self.register_map[-1]}",
                       self._client.write_registers, self.register_map[0], values)
        else:
            for addr, value in zip(self.register_map, values):
                self._call(f"writing register {addr}", self._client.write_register, addr, value)
        if self.heartbeat_register is not None:
            self._heartbeat = (self._heartbeat + 1) & _U16_MAX
            self._call(f"writing the heartbeat register {self.heartbeat_register}",
                       self._client.write_register, self.heartbeat_register, self._heartbeat)

    def read_back(self) -> np.ndarray:
        """The set-points [bar] the terminal holds, read from its registers ``(n_chambers,)``."""
        if self._closed:
            raise HardwareError("ModbusValves is closed: cannot read back")
        if self.contiguous:
            r = self._call(f"reading registers {self.register_map[0]}..{self.register_map[-1]}",
                           self._client.read_holding_registers, self.register_map[0],
                           count=self.n_chambers)
            registers = list(r.registers)
        else:
            registers = [self._call(f"reading register {a}", self._client.read_holding_registers,
                                    a, count=1).registers[0] for a in self.register_map]
        return self.decode(registers)

    def _release(self) -> None:
        self._client.close()
        if self._lock is not None:
            self._lock.release()

    def __repr__(self) -> str:
        return (f"ModbusValves({self.host}:{self.port}, unit {self.unit_id}, "
                f"{self.n_chambers} chambers, registers {self.register_map})")
