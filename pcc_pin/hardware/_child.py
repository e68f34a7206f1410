"""The helper processes' protocol, parent side (the motion-capture reader
``_mocap_child.py``, the Dynamixel guardian ``motors/_dynamixel_guardian.py``): the child
writes ``b"R"`` to its stdout once ready, or ``b"E"``, a uint32 length and a UTF-8 message;
its stderr goes to a temporary file, whose last line explains an unexpected end; it ends on
its stdin's EOF (or a word before it)."""

from __future__ import annotations

import select
import struct
import subprocess
from typing import IO


def wait_ready(proc: subprocess.Popen, err: IO[bytes], timeout: float, what: str, late: str
               ) -> str | None:
    """None once ``proc`` said ``R`` within ``timeout`` [s]; else why not: its message,
    ``late`` (no word in time), or ``what`` (the child, as the message names it) ended and
    its last line on stderr."""
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], max(timeout, 0.0))
    tag = proc.stdout.read(1) if ready else b""
    if tag == b"R":
        return None
    if tag == b"E":
        (length,) = struct.unpack("<I", proc.stdout.read(4))
        return proc.stdout.read(length).decode(errors="replace")
    return late if not ready else f"{what} ended: {stderr_tail(err)}"


def stderr_tail(err: IO[bytes]) -> str:
    """The last line the child wrote to its stderr file."""
    err.seek(0)
    lines = err.read().decode(errors="replace").strip().splitlines()
    return lines[-1] if lines else "no message"


def reap(proc: subprocess.Popen, err: IO[bytes], timeout: float, *, terminate: bool) -> None:
    """Wait ``timeout`` [s] for ``proc`` (its stdin closed), then SIGTERM it (``terminate``)
    and wait again, then SIGKILL it; close its stdout and ``err``."""
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        if terminate:
            proc.terminate()
            try:
                proc.wait(timeout=timeout)
                return
            except subprocess.TimeoutExpired:
                pass
        proc.kill()
        proc.wait()
    finally:
        if proc.stdout is not None:
            proc.stdout.close()
        err.close()
