"""A valve-terminal stand-in for tests: a real pymodbus TCP server on 127.0.0.1.

64 holding registers on unit 1, every write recorded as ``(function code, address, values)``.
In process (:class:`TerminalServer`, a thread) or in its own process::

    python tests/modbus_server.py --writes FILE [--delay S] [--watchdog-register R]

prints ``port N`` on stdout once listening, appends one JSON line per write to ``FILE``
(``{"t": monotonic s, "fc", "addr", "values"}``, flushed at once: the witness survives
whatever happens to the client), and serves until SIGTERM. ``--delay`` answers every request
that much later (a slow terminal); SIGSTOP on the process is a stalled one, SIGKILL a dead one.
``--watchdog-register R`` emulates a terminal's communication watchdog: writing ``v > 0`` to
``R`` arms it with a ``v`` ms timeout; once armed, ``v`` ms without any request set every valve
register (``--valves``, default 12, from 0) to 0 and record ``{"t", "event": "watchdog"}``.
"""

from __future__ import annotations

import argparse
import asyncio
import concurrent.futures
import json
import logging
import signal
import sys
import threading
import time

from pymodbus.constants import ExcCodes
from pymodbus.server import ModbusTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice


class TerminalServer:
    """Start on construction (a free port, :attr:`port`); :meth:`stop` shuts it down.

    Args:
        delay: answer each request this much later [s].
        log_path: also append every write (and watchdog event) to this JSON-lines file.
        watchdog_register, valves: the emulated communication watchdog (module docstring).
    """

    def __init__(self, *, delay: float = 0.0, log_path: str | None = None,
                 watchdog_register: int | None = None, valves: int = 12) -> None:
        self.writes: list[tuple[int, int, list[int]]] = []  # (function code, address, values)
        self.registers: list[int] = []
        self.refuse_nonzero = False  # answer non-zero writes with "device failure"
        self.delay = delay
        self.watchdog_register, self.valves = watchdog_register, valves
        self._watchdog_ms = 0
        self._last_request = time.monotonic()
        self._log = open(log_path, "a", buffering=1) if log_path else None  # noqa: SIM115
        self._stopped = False
        self._ready = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)
        self._thread.start()
        if not self._ready.wait(5.0):
            raise RuntimeError("Modbus test server did not start")

    def _record(self, entry: dict) -> None:
        if self._log is not None:
            self._log.write(json.dumps({"t": time.monotonic(), **entry}) + "\n")

    async def _action(self, function_code: int, start_address: int, address: int, count: int,
                      current_registers: list[int], set_values: list[int] | None
                      ) -> ExcCodes | None:
        self.registers = current_registers  # the live block (written after this returns)
        self._last_request = time.monotonic()
        if self.delay:
            await asyncio.sleep(self.delay)
        if set_values is not None:
            if self.refuse_nonzero and any(set_values):
                return ExcCodes.DEVICE_FAILURE
            self.writes.append((function_code, address, list(set_values)))
            self._record({"fc": function_code, "addr": address, "values": list(set_values)})
            if address == self.watchdog_register:
                self._watchdog_ms = int(set_values[0])
        return None

    async def _watchdog(self) -> None:
        fired = False
        while True:
            await asyncio.sleep(0.002)
            silent = time.monotonic() - self._last_request
            if self._watchdog_ms and silent > self._watchdog_ms / 1000 and not fired:
                for k in range(self.valves):
                    self.registers[k] = 0
                self._record({"event": "watchdog", "silent": silent})
                fired = True
            elif silent <= self._watchdog_ms / 1000:
                fired = False

    async def _main(self) -> None:
        device = SimDevice(id=1, simdata=[SimData(0, count=64, values=0,
                                                  datatype=DataType.REGISTERS)],
                           action=self._action)
        self._server = ModbusTcpServer(device, address=("127.0.0.1", 0))
        await self._server.serve_forever(background=True)
        self._loop = asyncio.get_running_loop()
        self.port = self._server.transport.sockets[0].getsockname()[1]
        if self.watchdog_register is not None:
            self._task = asyncio.create_task(self._watchdog())
        self._ready.set()
        await self._server.serving

    def stop(self) -> None:
        """Shut the server down; idempotent (a test may stop it mid-run, the fixture again)."""
        if self._stopped:
            return
        self._stopped = True
        if self._thread.is_alive():
            try:
                asyncio.run_coroutine_threadsafe(self._server.shutdown(), self._loop).result(5.0)
            except (concurrent.futures.CancelledError, RuntimeError):
                pass  # the loop was already winding down: nothing left to stop
            self._thread.join(5.0)
        if self._log is not None:
            self._log.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="a pymodbus valve terminal for fault tests")
    ap.add_argument("--writes", required=True, help="append every write here (JSON lines)")
    ap.add_argument("--delay", type=float, default=0.0, help="answer each request later [s]")
    ap.add_argument("--watchdog-register", type=int, help="emulate a comm watchdog here")
    ap.add_argument("--valves", type=int, default=12, help="valve registers 0..N-1")
    args = ap.parse_args(argv)
    logging.getLogger().addHandler(logging.NullHandler())  # pymodbus' own lines: not ours
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    server = TerminalServer(delay=args.delay, log_path=args.writes,
                            watchdog_register=args.watchdog_register, valves=args.valves)
    print(f"port {server.port}", flush=True)
    done.wait()
    server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
