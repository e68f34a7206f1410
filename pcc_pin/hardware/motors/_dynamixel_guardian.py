"""The guardian process of :class:`pcc_pin.hardware.motors.dynamixel.DynamixelMotors`: it
relaxes the servos when the process that owns the bus dies without closing it (SIGKILL, the
OOM killer, a segfault), which no code in that process can do.

Run as a script (``python _dynamixel_guardian.py '<json>'``, not ``-m``: it must not import
pcc_pin, whose model layer takes a second to load and much memory) with ``{"device",
"baudrate", "ids", "timeout_ms", "lock"}``. It imports the SDK, writes ``b"R"`` to its stdout
(or ``b"E"``, a uint32 length and a UTF-8 message), then blocks reading its stdin, the write
end of which only the owner holds; it does nothing else while the owner runs:

- ``b"X"`` (the owner's clean close, after its own relax): exit at once, nothing sent;
- EOF without it (the owner died: the kernel closed the pipe): take the bus lock ``lock``
  (free once the owner is gone; polled for up to ``LOCK_WAIT``, so a new owner that took the
  bus meanwhile is left alone), open the port and write Torque Enable (64) = 0 to every
  servo, each one tried whatever an earlier one did, the failed ones retried ``ROUNDS``
  times (the owner may have died mid-packet: the servos resynchronise on the next header);
  then exit (status 0 when all were relaxed, else 1 with the failures on stderr). It never
  writes anything but a 0 to Torque Enable: no goal, no setting.

It ignores SIGINT, SIGTERM and SIGHUP (``systemctl stop`` signals the whole group): it leaves
on the owner's word or its death, so it never dies before the owner and leaves it unguarded.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import struct
import sys
import time
from typing import Any

TORQUE_ENABLE = 64  # X-series control table: 1 on, 0 off (relaxed)
LOCK_WAIT = 5.0  # [s] how long the owner's lock may take to free after its death
ROUNDS = 3  # attempts per servo


def port_class(sdk: Any) -> Any:
    """The SDK's port with the answer timeout ``timeout_ms`` instead of its fixed one."""

    class Port(sdk.PortHandler):  # type: ignore[misc, name-defined]
        def __init__(self, name: str, timeout_ms: float) -> None:
            super().__init__(name)
            self.timeout_ms = timeout_ms

        def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - the SDK's
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = self.tx_time_per_byte * packet_length + self.timeout_ms

        def recover(self) -> None:
            """After a transaction cut short (the loop's deadline, a ``SIGALRM``, raises in
            whatever runs, the SDK included): the SDK's busy flag is still set, so it would
            refuse every later packet ("Port is in use!"), and the servos' answers may be on
            their way. Wait one answer time, drop what arrived, clear the flag (also when
            dropping fails, the device gone: the caller still tries every servo)."""
            if self.is_using:
                time.sleep(1e-3 * self.timeout_ms)
                self.drop_answers()

        def drop_answers(self) -> None:
            """Drop the answers that came too late and clear the SDK's busy flag, also when
            dropping raises (the device gone: the error is the caller's)."""
            try:
                self.clearPort()
            finally:
                self.is_using = False

    return Port


def torque_off(sdk: Any, ph: Any, port: Any, ids: list[int]) -> dict[int, str]:
    """Write Torque Enable = 0 to every servo in ``ids``, each one tried; the failures
    ``{id: message}`` (empty: all relaxed)."""
    failed = {}
    for i in ids:
        what = f"servo {i}: write torque = 0"
        try:
            result, error = ph.write1ByteTxRx(port, i, TORQUE_ENABLE, 0)
        except OSError as exc:  # pyserial's SerialException is one: the device gone
            failed[i] = f"{what}: the serial port failed: {exc}"
            port.is_using = False  # the SDK raised mid-packet with its busy flag set
            continue
        if result != sdk.COMM_SUCCESS:
            failed[i] = f"{what}: {ph.getTxRxResult(result)}"
        elif error:
            failed[i] = f"{what}: {ph.getRxPacketError(error)}"
    return failed


def _take_lock(path: str) -> int | None:
    """The bus lock's descriptor once the dead owner's lock is gone, else None."""
    fd = os.open(path, os.O_RDONLY)
    end = time.monotonic() + LOCK_WAIT
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return fd
        except BlockingIOError:
            if time.monotonic() > end:
                os.close(fd)
                return None
            time.sleep(0.005)


def relax(args: dict[str, Any], sdk: Any) -> int:
    """The owner died: relax every servo (module docstring); the exit status."""
    lock = _take_lock(args["lock"])
    if lock is None:
        print(f"dynamixel guardian: {args['device']} still locked {LOCK_WAIT:g} s after its "
              "owner died (a new owner?): nothing sent", file=sys.stderr)
        return 1
    port = port_class(sdk)(args["device"], float(args["timeout_ms"]))
    try:
        if not (port.openPort() and port.setBaudRate(int(args["baudrate"]))):
            raise OSError(f"cannot open {args['device']} at {args['baudrate']} bit/s")
    except Exception as exc:  # noqa: BLE001 - pyserial's errors, as a message
        print(f"dynamixel guardian: {exc}", file=sys.stderr)
        return 1
    ph, pending = sdk.PacketHandler(2.0), list(args["ids"])
    failed: dict[int, str] = {}
    for _ in range(ROUNDS):
        failed = torque_off(sdk, ph, port, pending)
        pending = list(failed)
        if not pending:
            break
        try:
            port.drop_answers()
        except OSError:  # the next round's packets say whether the port still works
            pass
    try:
        port.closePort()
    except OSError:
        pass
    os.close(lock)
    if failed:
        print("dynamixel guardian: " + "; ".join(failed.values()), file=sys.stderr)
    return 1 if failed else 0


def main() -> int:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # a service's stop signals
        signal.signal(sig, signal.SIG_IGN)  # every process: the owner relaxes, then says X
    args = json.loads(sys.argv[1])
    out = os.fdopen(os.dup(1), "wb", buffering=0)  # messages to the owner
    try:
        import dynamixel_sdk as sdk
    except Exception as exc:  # noqa: BLE001 - reported to the owner as text
        msg = f"{type(exc).__name__}: {exc}".encode()
        out.write(b"E" + struct.pack("<I", len(msg)) + msg)
        return 1
    out.write(b"R")
    out.close()
    word = sys.stdin.buffer.read(1)  # blocks while the owner runs
    return 0 if word == b"X" else relax(args, sdk)


if __name__ == "__main__":
    sys.exit(main())
