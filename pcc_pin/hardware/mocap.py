"""Live motion capture through libmotioncapture (PyPI ``motioncapture``, the ``[mocap]`` extra).

:class:`MotionCaptureFrames` is a :class:`~pcc_pin.hardware.frames.FrameSource`: rigid bodies
named in ``bodies`` are mapped in order to ``S_0 .. S_n``; ``read()`` returns the newest
sample at once, never blocking.

What libmotioncapture 1.1 gives, and what this source makes of it:

* **Systems**: the PyPI wheel is built with ``optitrack`` (its own NatNet client, no vendor
  SDK), ``vicon``, ``qualisys``, ``vrpn`` and ``mock`` only (NOKOV, Motion Analysis and
  FZMotion are off in its build).
* **Units**: positions in metres for every system (the library divides Vicon's and
  Qualisys' millimetres itself; NatNet streams Motive's metres). ``scale`` multiplies them
  (default 1: do not convert again).
* **Orientation**: the quaternion's named fields ``w, x, y, z``, normalised here (``mock``
  passes any quaternion through); a zero or non-finite one gives a NaN frame.
* **Lost bodies**: the library leaves them out of the frame (OptiTrack's tracking-valid flag,
  Vicon's occlusion, Qualisys' NaN); their ``T_i`` is NaN (4, 4): the loop stops on it.
* **Timestamps**: the 1.1 binding exposes none (no ``timeStamp()``, ``latency()``), so the
  stamp is ``time.perf_counter()`` [s] when ``waitForNextFrame`` returned in the reader: it
  advances exactly when a new frame arrives (the loop's staleness check works) and lags the
  exposure by the system's latency plus the network (about 0.1 ms over loopback).
* **Blocking**: ``connect`` holds the GIL and may wait forever; ``waitForNextFrame`` has no
  timeout. Hence a reader process (:mod:`~pcc_pin.hardware._mocap_child`) writes each frame
  into shared memory under a sequence lock and ``read()`` copies the newest (about 30 us);
  the server is probed first (NatNet ``NAT_CONNECT``, or a TCP connect) with a timeout, and
  the constructor waits ``connect_timeout`` [s] at most for the connection and a first frame.
  A server that goes away freezes the stamp (the loop's ``stale_timeout`` stops the run);
  :meth:`~MotionCaptureFrames.close` always ends the reader promptly.
* **Offsets** (:mod:`~pcc_pin.hardware.calibration`): markers never sit at ``S_i``; with
  ``offsets`` each frame is ``T_i = B_i O_i``, ``B_i`` the body's pose, ``O_i`` its fixed
  offset, recorded by ``pcc-pin mocap calibrate``.
"""

from __future__ import annotations

import importlib.util
import json
import mmap
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import HardwareError, InputError
from ._child import reap, stderr_tail, wait_ready
from .frames import FrameSource

__all__ = ["INSTALL_HINT", "OPTION_KEYS", "SYSTEMS", "MotionCaptureFrames", "natnet_probe",
           "quaternions_to_transforms"]

#: The systems of the PyPI wheel (``motioncapture`` 1.1) and the ``options`` each accepts
#: (passed to ``motioncapture.connect`` as strings; libmotioncapture ignores unknown keys
#: silently, so they are checked here).
OPTION_KEYS: dict[str, tuple[str, ...]] = {
    "optitrack": ("interface_ip", "port_command"),
    "vicon": ("enable_objects", "enable_pointclout"),  # sic: the library's spelling
    "qualisys": ("port", "enable_objects", "enable_pointcloud"),
    "vrpn": (),
    "mock": ("rigid_bodies", "pointcloud", "frequency"),
}
SYSTEMS = tuple(OPTION_KEYS)
INSTALL_HINT = "pip install 'pcc-pin[mocap]' (or pip install motioncapture)"
_CHILD = Path(__file__).with_name("_mocap_child.py")
_SEQLOCK_TRIES = 1000


def quaternions_to_transforms(pose: np.ndarray, seen: np.ndarray, scale: float = 1.0
                              ) -> np.ndarray:
    """``(n, 4, 4)`` transforms from rows ``x y z qw qx qy qz``; NaN where not ``seen``, or
    where the quaternion is zero or anything non-finite. Quaternions are normalised."""
    pose = np.asarray(pose, dtype=float)
    n = pose.shape[0]
    T = np.full((n, 4, 4), np.nan)
    q = pose[:, 3:]
    norm = np.linalg.norm(q, axis=1)
    ok = np.asarray(seen, dtype=bool) & np.isfinite(pose).all(axis=1) & (norm > 1e-6)
    w, x, y, z = (q[ok] / norm[ok, None]).T
    R = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                  2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                  2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
                 axis=-1).reshape(-1, 3, 3)
    Tk = np.zeros((int(ok.sum()), 4, 4))
    Tk[:, :3, :3] = R
    Tk[:, :3, 3] = scale * pose[ok, :3]
    Tk[:, 3, 3] = 1.0
    T[ok] = Tk
    return T


def natnet_probe(host: str, command_port: int, timeout: float) -> dict | None:
    """Ask a NatNet server for ``NAT_SERVERINFO`` within ``timeout`` [s]: its NatNet version,
    data port and multicast flag, or None (no server answered)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        deadline = time.monotonic() + timeout
        try:
            s.sendto(struct.pack("<HH", 0, 0), (host, command_port))  # NAT_CONNECT
            while True:
                s.settimeout(max(deadline - time.monotonic(), 1e-3))
                data, _ = s.recvfrom(65535)
                if len(data) >= 4 + 279 and struct.unpack_from("<H", data)[0] == 1:
                    break
        except OSError:  # timeout, refused, unreachable
            return None
    p = data[4:]
    port, multicast = struct.unpack_from("<H?", p, 272)
    return {"natnet_version": tuple(p[260:264]), "data_port": port,
            "multicast": bool(multicast)}


def _tcp_open(host: str, port: int, timeout: float) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


def check_options(system: str, options: Mapping[str, object] | None) -> dict[str, str]:
    """``options`` as the strings ``connect`` takes, after checking the keys for ``system``.

    Raises:
        InputError: unknown system or option (named), or a mock ``frequency`` above 1000 Hz
            (the mock then never sleeps: a busy loop).
    """
    if system not in OPTION_KEYS:
        raise InputError(f"system must be one of {', '.join(SYSTEMS)} (what the motioncapture "
                         f"1.1 wheel is built with), got {system!r}")
    known = OPTION_KEYS[system]
    out: dict[str, str] = {}
    for key, value in (options or {}).items():
        if key not in known:
            what = f"one of {', '.join(known)}" if known else "none"
            raise InputError(f"options.{key}: not an option of system {system!r} (known: "
                             f"{what})")
        out[key] = ("true" if value else "false") if isinstance(value, bool) else str(value)
    if system == "mock" and "frequency" in out:
        try:
            f = float(out["frequency"])
        except ValueError:
            f = -1.0
        if not 0 < f <= 1000:
            raise InputError(f"options.frequency: expected a number in (0, 1000] [Hz], got "
                             f"{out['frequency']!r}")
    return out


def _check_offsets(offsets: object, n: int) -> np.ndarray | None:
    if offsets is None:
        return None
    O = np.asarray(offsets, dtype=float)
    if O.shape != (n, 4, 4):
        raise InputError(f"offsets must have shape ({n}, 4, 4) (one per body), got {O.shape}")
    R = O[:, :3, :3]
    if not np.all(np.isfinite(O)) or np.abs(np.matmul(R.transpose(0, 2, 1), R) - np.eye(3)
                                            ).max() > 1e-6 or np.linalg.det(R).min() <= 0 \
            or np.abs(O[:, 3] - [0, 0, 0, 1]).max() > 0:
        raise InputError("offsets must be rigid transforms (rotation, translation, last row "
                         "0 0 0 1)")
    return O


class MotionCaptureFrames(FrameSource):
    """Frames ``S_0 .. S_n`` from a motion-capture system (see the module docstring).

    Args:
        system: one of :data:`SYSTEMS`.
        bodies: rigid-body names as the capture software calls them, mapped in order to
            ``S_0 .. S_n``.
        host: the server (``optitrack``: a numeric IPv4 address; ``mock``: unused).
        options: further ``connect`` keys of the system (:data:`OPTION_KEYS`), e.g.
            ``interface_ip`` for OptiTrack multicast (the interface facing the server: the
            default ``0.0.0.0`` joins the group on the default route's and may receive
            nothing), ``port_command`` (1510).
        scale: factor from the library's positions to metres (1: they are metres already).
        offsets: ``(n+1, 4, 4)`` body-to-frame offsets ``O_i`` (``T_i = B_i O_i``), or None.
        connect_timeout: [s] for the probe, the connection and the first frame together.

    Raises:
        InputError: bad arguments. HardwareError: ``motioncapture`` is not installed (with the
            install hint), the server does not answer, or no frame came in time.
    """

    def __init__(self, system: str, bodies: Sequence[str], host: str = "127.0.0.1", *,
                 options: Mapping[str, object] | None = None, scale: float = 1.0,
                 offsets: object = None, connect_timeout: float = 5.0) -> None:
        names = list(bodies)
        if not names or len(set(names)) != len(names) or not all(
                isinstance(b, str) and b for b in names):
            raise InputError(f"bodies must be distinct non-empty names (S_0..S_n), got {names!r}")
        if not (isinstance(scale, (int, float)) and np.isfinite(scale) and scale > 0):
            raise InputError(f"scale must be a number > 0, got {scale!r}")
        if not (isinstance(connect_timeout, (int, float)) and 0 < connect_timeout <= 600):
            raise InputError(f"connect_timeout must be in (0, 600] [s], got {connect_timeout!r}")
        cfg = {"hostname": str(host), **check_options(system, options)}
        self.system, self.host, self.bodies, self.scale = system, str(host), names, float(scale)
        self.offsets = _check_offsets(offsets, len(names))
        self._closed = True
        self._proc: subprocess.Popen | None = None
        if importlib.util.find_spec("motioncapture") is None:
            raise HardwareError(f"frames.kind = 'motioncapture' needs the motioncapture package:"
                                f" {INSTALL_HINT}")
        start = time.monotonic()
        self._probe(cfg, connect_timeout)
        n = len(names)
        size = 24 + 28 * n + n
        fd = os.memfd_create("pcc-pin-mocap") if hasattr(os, "memfd_create") else \
            os.dup(tempfile.TemporaryFile().fileno())
        os.ftruncate(fd, size)
        self._buf = mmap.mmap(fd, size)
        self._seq = np.ndarray((1,), dtype="<u8", buffer=self._buf, offset=0)
        self._raw = np.ndarray((size - 8,), dtype=np.uint8, buffer=self._buf, offset=8)
        self._n, self._last_seq = n, -1
        self._sample: tuple[float, np.ndarray] | None = None
        self.frames_received = 0  #: the reader's frame count at the newest sample
        self._err = tempfile.TemporaryFile()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, str(_CHILD),
                 json.dumps({"system": system, "cfg": cfg, "bodies": names, "fd": fd})],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._err, bufsize=0,
                pass_fds=(fd,), start_new_session=True)  # terminal signals go to the loop
        finally:
            os.close(fd)  # the mapping stays
        self._closed = False
        why = self._wait_ready(connect_timeout - (time.monotonic() - start))
        if why is not None:
            self.close()
            raise HardwareError(f"motion capture {system} at {host}: {why}")

    def _probe(self, cfg: Mapping[str, str], timeout: float) -> None:
        """Fail fast where the library would hang: no NatNet reply, no TCP listener."""
        host, wait = cfg["hostname"], min(timeout, 2.0)
        if self.system == "optitrack":
            port = int(cfg.get("port_command", 1510))
            if natnet_probe(host, port, wait) is None:
                raise HardwareError(f"motion capture optitrack: no NatNet server answered at "
                                    f"{host}:{port} within {wait:g} s (Motive streaming? "
                                    "frames.host must be a numeric IPv4 address)")
        elif self.system in ("vicon", "qualisys"):
            port = int(cfg.get("port", 22222)) if self.system == "qualisys" else 801
            if not _tcp_open(host, port, wait):
                raise HardwareError(f"motion capture {self.system}: nothing listens at "
                                    f"{host}:{port} (within {wait:g} s)")

    def _wait_ready(self, timeout: float) -> str | None:
        """None once connected with a first frame in; else why not."""
        deadline = time.monotonic() + max(timeout, 0.0)
        assert self._proc is not None
        why = wait_ready(self._proc, self._err, timeout, "the reader process",
                         "no connection within connect_timeout")
        if why is not None:
            return why
        while time.monotonic() < deadline:
            if self._snapshot() is not None:
                return None
            time.sleep(0.001)
        return "connected, but no frame arrived within connect_timeout"

    def _snapshot(self) -> tuple[float, np.ndarray] | None:
        """The newest consistent sample ``(t, (n, 4, 4))``, or the previous one."""
        for _ in range(_SEQLOCK_TRIES):
            s1 = int(self._seq[0])
            if s1 & 1:
                continue
            if s1 == self._last_seq:
                return self._sample
            raw = self._raw.copy()
            if int(self._seq[0]) == s1:
                break
        else:
            return self._sample  # the writer kept us out: the previous sample
        if s1 == 0:
            return None  # nothing written yet
        t, count = np.frombuffer(raw, dtype="<f8", count=2)
        pose = np.frombuffer(raw, dtype="<f4", count=7 * self._n, offset=16).reshape(-1, 7)
        seen = np.frombuffer(raw, dtype=np.uint8, count=self._n, offset=16 + 28 * self._n)
        T = quaternions_to_transforms(pose, seen, self.scale)
        if self.offsets is not None:
            T = np.matmul(T, self.offsets)  # NaN bodies stay NaN
        self._sample = (float(t), T)
        self._last_seq, self.frames_received = s1, int(count)
        return self._sample

    def read(self) -> tuple[float, list[np.ndarray]]:
        """The newest sample ``(t [s, perf_counter], [T_0 .. T_n])``, never blocking.

        Raises:
            HardwareError: the source is closed, or its reader process ended (a library
                failure: the message is its last line).
        """
        if self._closed:
            raise HardwareError(f"MotionCaptureFrames({self.system}) is closed")
        last = self._last_seq
        sample = self._snapshot()
        assert sample is not None  # the constructor waited for the first frame
        if self._last_seq == last and self._proc is not None and self._proc.poll() is not None:
            raise HardwareError(f"motion capture {self.system}: the reader process ended "
                                f"(status {self._proc.returncode}): {stderr_tail(self._err)}")
        return sample[0], list(sample[1].copy())

    def close(self) -> None:
        """End the reader process (idempotent; within about a second whatever it is doing)."""
        proc, self._proc = self._proc, None
        self._closed = True
        if proc is None:
            return
        if proc.stdin is not None:
            proc.stdin.close()  # the reader exits on EOF
        reap(proc, self._err, 0.5, terminate=True)  # SIGTERM: stuck in connect (the GIL held)
