"""The reader process of :class:`pcc_pin.hardware.mocap.MotionCaptureFrames`.

Run as a script (``python _mocap_child.py '<json>'``, not ``-m``: it must not import pcc_pin,
whose model layer takes a second to load) with ``{"system", "cfg", "bodies", "fd"}``; ``fd``
is an inherited descriptor of the shared sample buffer. It connects through libmotioncapture,
writes ``b"R"`` (or ``b"E"``, a uint32 length and a UTF-8 message) to its stdout, then loops
``waitForNextFrame(); rigidBodies`` and writes every frame into the buffer under a sequence
lock (``seq`` odd while writing)::

    offset 0: uint64 seq | 8: float64 t, float64 count | 24: float32 pose[n][7] | uint8 seen[n]

``t`` is ``time.perf_counter()`` when ``waitForNextFrame`` returned (CLOCK_MONOTONIC on
Linux, the same in every process); ``pose`` rows are ``x y z qw qx qy qz`` as the library
gives them (float32, metres); ``seen[i] = 0`` where body ``i`` was not in the frame (lost,
or not defined on the server).

Why a process and not a thread: ``motioncapture.connect`` holds the GIL and may wait forever,
``waitForNextFrame`` has no timeout, and a reader thread would need the GIL for every frame
while the control loop computes. The library prints to ``std::cout``, so fd 1 is moved to
fd 2 before it is imported. The process ends when its stdin reaches EOF (the parent closed
it, or died).
"""

from __future__ import annotations

import json
import mmap
import os
import struct
import sys
import threading
import time


def main() -> None:
    args = json.loads(sys.argv[1])
    out = os.fdopen(os.dup(1), "wb", buffering=0)  # messages to the parent
    os.dup2(2, 1)  # the library's std::cout now goes to stderr

    def watch_stdin() -> None:  # the parent closed stdin or died: leave at once
        try:
            sys.stdin.buffer.read()
        finally:
            os._exit(0)

    threading.Thread(target=watch_stdin, daemon=True).start()

    import numpy as np

    names: list[str] = args["bodies"]
    n = len(names)
    index = {name: i for i, name in enumerate(names)}
    size = 24 + 28 * n + n
    buf = mmap.mmap(args["fd"], size)
    seq = np.ndarray((1,), dtype="<u8", buffer=buf, offset=0)
    head = np.ndarray((2,), dtype="<f8", buffer=buf, offset=8)
    pose = np.ndarray((n, 7), dtype="<f4", buffer=buf, offset=24)
    seen = np.ndarray((n,), dtype=np.uint8, buffer=buf, offset=24 + 28 * n)
    try:
        import motioncapture

        mc = motioncapture.connect(args["system"], {k: str(v) for k, v in args["cfg"].items()})
    except Exception as exc:  # noqa: BLE001 - reported to the parent as text
        msg = f"{type(exc).__name__}: {exc}".encode()
        out.write(b"E" + struct.pack("<I", len(msg)) + msg)
        return
    out.write(b"R")
    new_pose = np.zeros((n, 7), dtype="<f4")
    new_seen = np.zeros(n, dtype=np.uint8)
    count = 0
    while True:
        mc.waitForNextFrame()
        t = time.perf_counter()
        new_pose[:] = 0.0
        new_seen[:] = 0
        for name, rb in mc.rigidBodies.items():
            i = index.get(name)
            if i is None:
                continue
            q = rb.rotation
            new_pose[i, :3] = rb.position
            new_pose[i, 3:] = (q.w, q.x, q.y, q.z)
            new_seen[i] = 1
        count += 1
        seq[0] += 1  # odd: a write is under way
        head[:] = (t, count)
        pose[:] = new_pose
        seen[:] = new_seen
        seq[0] += 1  # even: consistent


if __name__ == "__main__":
    main()
