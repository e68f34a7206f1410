"""One owner per valve terminal or servo bus: an exclusive lock per ``host:port:unit``
(:class:`TerminalLock`) or serial device (:class:`BusLock`) on this machine.

Two loops commanding one terminal interleave their set-points (bar-sized jumps at the loop
rate) and override each other's vents; two on one servo bus interleave their goals and
re-enable the torque the other released. Each lock takes ``fcntl.flock(LOCK_EX | LOCK_NB)``
on a file named after the device, in :func:`lock_dir`; a second process (or a second backend
in the same process) is refused before it connects, so it writes nothing. The kernel drops
the lock when its holder exits in any way, SIGKILL included: no stale locks.

The lock sees only this machine: a client on another host is caught (if at all) by the
backend's read-back (``read_back_every``), which detects registers that changed under it.
"""

from __future__ import annotations

import fcntl
import ipaddress
import os
import re
import socket
import tempfile
from pathlib import Path

from ..errors import HardwareError

__all__ = ["BusLock", "TerminalLock", "lock_dir"]


def lock_dir() -> Path:
    """Where the lock files live: ``$PCC_PIN_LOCK_DIR``, else ``/run/lock`` (shared by all
    users, cleared at boot) if writable, else the temporary directory."""
    env = os.environ.get("PCC_PIN_LOCK_DIR")
    if env:
        return Path(env)
    run = Path("/run/lock")
    if run.is_dir() and os.access(run, os.W_OK | os.X_OK):
        return run
    return Path(tempfile.gettempdir())


def _address(host: str, port: int) -> str:
    """The host as an IP address when it resolves (``localhost`` and ``127.0.0.1`` are one
    terminal), else as given."""
    try:
        return str(ipaddress.ip_address(host))
    except ValueError:
        pass
    try:
        return str(socket.getaddrinfo(host, port, proto=socket.IPPROTO_TCP)[0][4][0])
    except (OSError, IndexError):
        return host.lower()


class _OwnerLock:
    """Hold the device ``what`` (lock file ``pcc-pin-KIND-KEY.lock``) until :meth:`release`.

    Raises:
        HardwareError: another process (named by its pid when known) holds it, or the lock
            file cannot be opened.
    """

    def __init__(self, kind: str, key: str, what: str) -> None:
        self.what = what
        self.path = lock_dir() / f"pcc-pin-{kind}-{re.sub(r'[^A-Za-z0-9.-]', '_', key)}.lock"
        try:
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        except PermissionError:  # another user's lock file: flock needs no write access
            self._fd = os.open(self.path, os.O_RDONLY)
        except OSError as exc:
            raise HardwareError(f"{self.what}: cannot open the lock file {self.path}: "
                                f"{exc.strerror}") from exc
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self._fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            raise HardwareError(f"{self.what} is in use by another pcc-pin process (pid "
                                f"{holder}, lock {self.path}): one owner per {kind}") from None
        try:
            os.ftruncate(self._fd, 0)
            os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)
        except OSError:
            pass  # read-only (another user's file): the lock holds all the same

    def release(self) -> None:
        """Drop the lock (idempotent)."""
        if self._fd >= 0:
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = -1


class TerminalLock(_OwnerLock):
    """Hold the terminal ``host:port`` unit ``unit_id`` for this process until :meth:`release`
    (``localhost`` and ``127.0.0.1`` are one terminal)."""

    def __init__(self, host: str, port: int, unit_id: int) -> None:
        super().__init__("terminal", f"{_address(host, port)}-{int(port)}-{int(unit_id)}",
                         f"Modbus/TCP {host}:{port} unit {unit_id}")


class BusLock(_OwnerLock):
    """Hold the serial bus ``device`` for this process until :meth:`release` (the device's
    real path: a symlink such as ``/dev/serial/by-id/...`` and its target are one bus)."""

    def __init__(self, device: str) -> None:
        super().__init__("bus", os.path.realpath(device), f"serial bus {device}")
