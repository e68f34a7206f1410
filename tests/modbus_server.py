"""A valve-terminal stand-in for tests: a real pymodbus TCP server on 127.0.0.1.

64 holding registers on unit 1, every write recorded as ``(function code, address, values)``.
(The same server as in ``tests/test_modbus.py``, importable by other test modules.)
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import threading

from pymodbus.constants import ExcCodes
from pymodbus.server import ModbusTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice


class TerminalServer:
    """Start on construction (a free port, :attr:`port`); :meth:`stop` shuts it down."""

    def __init__(self) -> None:
        self.writes: list[tuple[int, int, list[int]]] = []  # (function code, address, values)
        self.registers: list[int] = []
        self.refuse_nonzero = False  # answer non-zero writes with "device failure"
        self._stopped = False
        self._ready = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)
        self._thread.start()
        if not self._ready.wait(5.0):
            raise RuntimeError("Modbus test server did not start")

    async def _action(self, function_code: int, start_address: int, address: int, count: int,
                      current_registers: list[int], set_values: list[int] | None
                      ) -> ExcCodes | None:
        self.registers = current_registers  # the live block (written after this returns)
        if set_values is not None:
            if self.refuse_nonzero and any(set_values):
                return ExcCodes.DEVICE_FAILURE
            self.writes.append((function_code, address, list(set_values)))
        return None

    async def _main(self) -> None:
        device = SimDevice(id=1, simdata=[SimData(0, count=64, values=0,
                                                  datatype=DataType.REGISTERS)],
                           action=self._action)
        self._server = ModbusTcpServer(device, address=("127.0.0.1", 0))
        await self._server.serve_forever(background=True)
        self._loop = asyncio.get_running_loop()
        self.port = self._server.transport.sockets[0].getsockname()[1]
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
