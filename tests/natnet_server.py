"""A small OptiTrack NatNet server for loopback tests of NatNet clients (e.g. libmotioncapture).

It plays the part of OptiTrack Motive's streaming engine, as far as a rigid-body client needs:

* **Command channel** (UDP, ``command_port``, Motive's default 1510). Every message is
  ``uint16 message_id, uint16 payload_bytes, payload`` (little endian). Handled requests:

  ==========================  =====================================================
  request (client -> server)  reply (server -> client, to the requesting address)
  ==========================  =====================================================
  ``NAT_CONNECT`` (0)          ``NAT_SERVERINFO`` (1): server identity (below)
  ``NAT_REQUEST_MODELDEF`` (4)  ``NAT_MODELDEF`` (5): one rigid-body description each
  ``NAT_REQUEST_FRAMEOFDATA``   ``NAT_FRAMEOFDATA`` (7): the current frame
  (6)
  ``NAT_KEEPALIVE`` (10)       nothing
  anything else                ``NAT_UNRECOGNIZED_REQUEST`` (100), empty payload
  ==========================  =====================================================

  ``NAT_SERVERINFO`` payload (279 bytes): ``char app_name[256]`` (NUL padded),
  ``uint8 app_version[4]``, ``uint8 natnet_version[4]`` (major, minor, build, revision),
  ``uint64 high_res_clock_frequency`` [ticks/s], ``uint16 data_port``,
  ``uint8 is_multicast``, ``uint8 multicast_group[4]``.

* **Data channel** (UDP, ``data_port``, Motive's default 1511): ``NAT_FRAMEOFDATA`` packets at
  ``rate_hz``, sent unicast to every address that sent ``NAT_CONNECT`` (Motive's "Unicast"
  transmission type) or to ``multicast_group`` (its "Multicast" type).

Frame of data (``NAT_FRAMEOFDATA`` payload) as written here, for NatNet ``>= 3.0``; items
marked [4.1] only for NatNet 4.1 and later, where each list count is followed by an
``int32`` byte count of the list::

    int32 frame_number
    int32 n_marker_sets = 0        [4.1: int32 bytes = 0]
    int32 n_other_markers = 0      [4.1: int32 bytes = 0]      (deprecated list)
    int32 n_rigid_bodies           [4.1: int32 bytes = 38 n]
      per body: int32 id, float32 x, y, z, float32 qx, qy, qz, qw,
                float32 mean_marker_error, int16 params (bit 0: tracking valid)
    int32 n_skeletons = 0          [4.1: int32 bytes = 0]
    [4.1: int32 n_assets = 0, int32 bytes = 0]
    int32 n_labeled_markers = 0    [4.1: int32 bytes = 0]
    int32 n_force_plates = 0       [4.1: int32 bytes = 0]
    int32 n_devices = 0            [4.1: int32 bytes = 0]
    uint32 timecode, uint32 timecode_sub
    float64 timestamp [s]          (the server's clock: seconds since start())
    uint64 camera_mid_exposure, camera_data_received, transmit   [high-res clock ticks]
    int16 frame_params             (bit 1: tracked model list changed)
    int32 end_of_data = 0

Model definitions (``NAT_MODELDEF`` payload): ``int32 n_datasets`` then per rigid body
``int32 type = 1`` [4.1: ``int32 bytes`` of the rest of this description], ``name\\0``,
``int32 id, int32 parent_id = -1, float32 x_offset, y_offset, z_offset``, ``int32 n_markers``,
``float32 marker_xyz[n][3]``, ``int32 active_labels[n]`` and, for NatNet ``>= 4.0``,
``n`` marker names (``\\0`` terminated).

Units and conventions as Motive streams them: positions in metres, the orientation as a unit
quaternion sent in the order ``qx, qy, qz, qw`` (a client reading ``w`` first gets it wrong).

Written from the NatNet protocol's description (OptiTrack's NatNet data-type documentation,
message IDs and packet layout) and from what the libmotioncapture ``optitrack`` client parses;
standard library plus numpy only.

**Run it in another process than the client.** ``motioncapture.connect("optitrack", ...)``
holds the GIL while it waits (without a timeout) for the ``NAT_SERVERINFO`` reply, so a
server on Python threads in the client's process can never answer: a deadlock.
:class:`NatNetServerProcess` runs :class:`NatNetServer` in a child process (``spawn``) and
drives it over a pipe; the pose callback must then be picklable (a module-level function)::

    with NatNetServerProcess([RigidBodyDef("S_0", 1), RigidBodyDef("S_1", 2)], poses,
                             rate_hz=100) as server:     # command port chosen by the OS
        mc = motioncapture.connect("optitrack", {"hostname": "127.0.0.1",
                                                 "port_command": str(server.command_port)})
        mc.waitForNextFrame(); mc.rigidBodies            # {"S_0": RigidBody, ...}
        server.set_lost(["S_1"])                         # tracking-valid flag off
        sent = server.sent_frames()                      # what went on the wire
        server.stop()                                    # the server goes away
"""

from __future__ import annotations

import collections
import multiprocessing as mp
import socket
import struct
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST = 2
NAT_RESPONSE = 3
NAT_REQUEST_MODELDEF = 4
NAT_MODELDEF = 5
NAT_REQUEST_FRAMEOFDATA = 6
NAT_FRAMEOFDATA = 7
NAT_MESSAGESTRING = 8
NAT_KEEPALIVE = 10
NAT_UNRECOGNIZED_REQUEST = 100

SUPPORTED_VERSIONS = ((3, 0), (3, 1), (4, 0), (4, 1))
_RIGID_BODY_BYTES = 38  # int32 id, 7 float32 pose, float32 error, int16 params


@dataclass(frozen=True)
class RigidBodyDef:
    """A rigid body as Motive describes it: ``name``, streaming ``id`` (unique), parent offset.

    ``offset`` [m] is sent in the model definition; libmotioncapture *adds* it to every
    streamed position, so keep it zero unless a test wants to see that.
    """

    name: str
    id: int
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    markers: tuple[tuple[float, float, float], ...] = ()  # marker positions [m], body frame


@dataclass(frozen=True)
class BodyState:
    """The pose of one body in one frame: position [m], unit quaternion ``(w, x, y, z)``.

    ``tracked=False`` is a lost body: it is sent with the tracking-valid flag off (and a zero
    pose), as Motive does when it cannot solve the body.
    """

    position: tuple[float, float, float]
    quaternion_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    tracked: bool = True
    error: float = 0.0  # mean marker error [m]


PoseCallback = Callable[[int, float], Sequence[BodyState]]
"""``poses(frame_number, t_server [s]) -> one BodyState per RigidBodyDef, in order``."""


@dataclass
class SentFrame:
    """What the server sent: for tests to compare the client's view against."""

    frame_number: int
    t_server: float                # [s] the frame's timestamp field (server clock)
    t_sent: float                  # time.perf_counter() just before sendto
    states: tuple[BodyState, ...]
    wire_f32: np.ndarray = field(repr=False)  # (n, 7) x y z qw qx qy qz as float32 on the wire


class NatNetServer:
    """Stream rigid bodies over NatNet from a pose callback, on loopback by default.

    Args:
        bodies: the rigid bodies (names and ids) sent in the model definition.
        poses: ``poses(frame_number, t) -> [BodyState] * len(bodies)``, called once a frame,
            from the streaming thread, ``t`` [s] the server clock (time since :meth:`start`).
        rate_hz: frame rate [Hz] (Motive: the camera rate, e.g. 100..360).
        natnet_version: ``(major, minor)``, one of :data:`SUPPORTED_VERSIONS`; Motive 2.x
            streams 3.x, Motive 3.x streams 4.1.
        host: the address the command socket binds (and unicast source), ``127.0.0.1``.
        command_port: UDP command port; 0: the OS picks one (read :attr:`command_port`).
        data_port: UDP port the client binds for data and the server sends to; 0: a free
            port is picked (the client binds it after the handshake).
        multicast_group: ``None`` for unicast; e.g. ``"239.255.42.99"`` (Motive's default)
            to send to that group through the loopback interface.
        clock_frequency: high-resolution clock [ticks/s] for the three uint64 timestamps.
        camera_latency: simulated exposure-to-received latency [s] (in the uint64 stamps).
        keep_sent: how many sent frames :attr:`sent` keeps.
    """

    def __init__(self, bodies: Sequence[RigidBodyDef], poses: PoseCallback, *,
                 rate_hz: float = 100.0, natnet_version: tuple[int, int] = (4, 1),
                 host: str = "127.0.0.1", command_port: int = 0, data_port: int = 0,
                 multicast_group: str | None = None, clock_frequency: int = 10_000_000,
                 camera_latency: float = 0.004, app_name: str = "pcc-pin NatNet test server",
                 keep_sent: int = 100_000) -> None:
        if tuple(natnet_version) not in SUPPORTED_VERSIONS:
            raise ValueError(f"natnet_version must be one of {SUPPORTED_VERSIONS}, "
                             f"got {natnet_version}")
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        ids = [b.id for b in bodies]
        if len(set(ids)) != len(ids):
            raise ValueError(f"rigid body ids must be unique, got {ids}")
        self.bodies = list(bodies)
        self.poses = poses
        self.rate_hz = float(rate_hz)
        self.version = (int(natnet_version[0]), int(natnet_version[1]))
        self.host = host
        self.multicast_group = multicast_group
        self.clock_frequency = int(clock_frequency)
        self.camera_latency = float(camera_latency)
        self.app_name = app_name
        self._want_command_port = command_port
        self.data_port = data_port or _free_udp_port(host)
        self.command_port = 0
        self.sent: collections.deque[SentFrame] = collections.deque(maxlen=keep_sent)
        self.clients: set[str] = set()         # unicast destinations (IPs that connected)
        self.requests: list[tuple[int, tuple[str, int]]] = []  # (message id, from) log
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._streaming = threading.Event()
        self._threads: list[threading.Thread] = []
        self._cmd: socket.socket | None = None
        self._data: socket.socket | None = None
        self._t0 = 0.0
        self._frame = 0
        self._models_changed = False

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> NatNetServer:
        """Bind the sockets and start the command and streaming threads."""
        self._cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._cmd.bind((self.host, self._want_command_port))
        self._cmd.settimeout(0.05)
        self.command_port = self._cmd.getsockname()[1]
        self._data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if self.multicast_group is not None:
            self._data.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                                  socket.inet_aton(self.host))
            self._data.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            self._data.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
        self._data.bind((self.host, 0))
        self._t0 = time.perf_counter()
        self._stop.clear()
        self._streaming.set()
        self._threads = [threading.Thread(target=self._command_loop, name="natnet-cmd",
                                          daemon=True),
                         threading.Thread(target=self._stream_loop, name="natnet-data",
                                          daemon=True)]
        for th in self._threads:
            th.start()
        return self

    def stop(self) -> None:
        """The server goes away: threads end, sockets close, no more replies or frames."""
        self._stop.set()
        for th in self._threads:
            th.join(timeout=2.0)
        for s in (self._cmd, self._data):
            if s is not None:
                s.close()
        self._cmd = self._data = None

    def pause(self) -> None:
        """Stop streaming frames but keep answering commands (a frozen Motive)."""
        self._streaming.clear()

    def resume(self) -> None:
        """Stream frames again after :meth:`pause`."""
        self._streaming.set()

    def now(self) -> float:
        """The server clock [s]: time since :meth:`start`."""
        return time.perf_counter() - self._t0

    def __enter__(self) -> NatNetServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ encoding
    @property
    def _has_sizes(self) -> bool:
        """NatNet 4.1+: every list count is followed by an int32 byte count."""
        return self.version >= (4, 1)

    @staticmethod
    def _packet(message_id: int, payload: bytes) -> bytes:
        if len(payload) > 0xFFFF:
            raise ValueError(f"NatNet payload of {len(payload)} bytes does not fit uint16")
        return struct.pack("<HH", message_id, len(payload)) + payload

    def server_info(self) -> bytes:
        """The ``NAT_SERVERINFO`` packet."""
        name = self.app_name.encode()[:255].ljust(256, b"\0")
        group = socket.inet_aton(self.multicast_group or "0.0.0.0")
        payload = (name + bytes([1, 0, 0, 0]) + bytes([*self.version, 0, 0])
                   + struct.pack("<QH?", self.clock_frequency, self.data_port,
                                 self.multicast_group is not None) + group)
        return self._packet(NAT_SERVERINFO, payload)

    def model_def(self) -> bytes:
        """The ``NAT_MODELDEF`` packet: one rigid-body description per body."""
        out = [struct.pack("<i", len(self.bodies))]
        for b in self.bodies:
            n = len(b.markers)
            desc = (b.name.encode() + b"\0"
                    + struct.pack("<iifff", b.id, -1, *b.offset)
                    + struct.pack("<i", n)
                    + np.asarray(b.markers, dtype="<f4").reshape(n, 3).tobytes()
                    + struct.pack(f"<{n}i", *range(n)))
            if self.version[0] >= 4:
                desc += b"".join(f"{b.name}_m{k}".encode() + b"\0" for k in range(n))
            out.append(struct.pack("<i", 1))  # dataset type 1: rigid body
            if self._has_sizes:
                out.append(struct.pack("<i", len(desc)))
            out.append(desc)
        return self._packet(NAT_MODELDEF, b"".join(out))

    def _list(self, count: int, body: bytes = b"") -> bytes:
        head = struct.pack("<i", count)
        if self._has_sizes:
            head += struct.pack("<i", len(body))
        return head + body

    def frame_of_data(self, frame_number: int, t_server: float,
                      states: Sequence[BodyState]) -> tuple[bytes, np.ndarray]:
        """The ``NAT_FRAMEOFDATA`` packet for one frame, and the float32 poses it carries."""
        if len(states) != len(self.bodies):
            raise ValueError(f"poses() must return {len(self.bodies)} BodyState, "
                             f"got {len(states)}")
        wire = np.zeros((len(states), 7), dtype="<f4")  # x y z qw qx qy qz
        rbs = []
        for k, (b, s) in enumerate(zip(self.bodies, states)):
            if s.tracked:
                wire[k, :3] = s.position
                wire[k, 3:] = s.quaternion_wxyz
            else:
                wire[k] = (0, 0, 0, 1, 0, 0, 0)
            x, y, z, qw, qx, qy, qz = wire[k]
            rbs.append(struct.pack("<i8fh", b.id, x, y, z, qx, qy, qz, qw, s.error,
                                   0x01 if s.tracked else 0x00))
        parts = [struct.pack("<i", frame_number),
                 self._list(0),                      # marker sets
                 self._list(0),                      # other (unlabeled) markers, deprecated
                 self._list(len(rbs), b"".join(rbs)),
                 self._list(0)]                      # skeletons
        if self._has_sizes:
            parts.append(self._list(0))              # assets (NatNet 4.1)
        parts += [self._list(0),                     # labeled markers
                  self._list(0),                     # force plates
                  self._list(0)]                     # devices
        mid = int(round(t_server * self.clock_frequency))
        received = mid + int(round(self.camera_latency * self.clock_frequency))
        transmit = int(round(self.now() * self.clock_frequency))
        params = 0x02 if self._models_changed else 0x00
        parts.append(struct.pack("<IId3Qhi", 0, 0, t_server, mid, received,
                                 max(transmit, received), params, 0))
        return self._packet(NAT_FRAMEOFDATA, b"".join(parts)), wire

    # ------------------------------------------------------------------ threads
    def _command_loop(self) -> None:
        assert self._cmd is not None
        while not self._stop.is_set():
            try:
                data, addr = self._cmd.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            if len(data) < 4:
                continue
            message_id, _ = struct.unpack_from("<HH", data)
            with self._lock:
                self.requests.append((message_id, addr))
            if message_id == NAT_CONNECT:
                with self._lock:
                    self.clients.add(addr[0])
                reply = self.server_info()
            elif message_id == NAT_REQUEST_MODELDEF:
                reply = self.model_def()
            elif message_id == NAT_REQUEST_FRAMEOFDATA:
                reply = self._next_frame()[0]
            elif message_id == NAT_KEEPALIVE:
                continue
            else:
                reply = self._packet(NAT_UNRECOGNIZED_REQUEST, b"")
            try:
                self._cmd.sendto(reply, addr)
            except OSError:
                return

    def _next_frame(self) -> tuple[bytes, SentFrame]:
        t = self.now()
        with self._lock:
            self._frame += 1
            number = self._frame
        states = tuple(self.poses(number, t))
        packet, wire = self.frame_of_data(number, t, states)
        return packet, SentFrame(number, t, 0.0, states, wire)

    def _stream_loop(self) -> None:
        assert self._data is not None
        period = 1.0 / self.rate_hz
        next_t = time.perf_counter()
        while not self._stop.is_set():
            next_t += period
            delay = next_t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.perf_counter()  # late: do not burst to catch up
            if not self._streaming.is_set() or self._stop.is_set():
                continue
            with self._lock:
                targets = ([self.multicast_group] if self.multicast_group is not None
                           else sorted(self.clients))
            if not targets:
                continue
            packet, frame = self._next_frame()
            frame.t_sent = time.perf_counter()
            self.sent.append(frame)
            for ip in targets:
                try:
                    self._data.sendto(packet, (ip, self.data_port))
                except OSError:
                    if self._stop.is_set():
                        return


def _free_udp_port(host: str) -> int:
    """A UDP port that is free now on ``host`` (the OS's pick; may race, fine for tests)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def natnet_ping(host: str, command_port: int = 1510, timeout: float = 1.0) -> dict | None:
    """Ask a NatNet server for its ``NAT_SERVERINFO`` with a timeout (``None``: no answer).

    A client-side helper: ``motioncapture.connect("optitrack", ...)`` waits for this reply
    forever while holding the GIL, so probe first. Returns ``app_name``, ``natnet_version``,
    ``clock_frequency``, ``data_port``, ``multicast`` and ``multicast_group``.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(timeout)
        try:
            s.sendto(struct.pack("<HH", NAT_CONNECT, 0), (host, command_port))
            deadline = time.monotonic() + timeout
            while True:
                s.settimeout(max(deadline - time.monotonic(), 1e-3))
                data, _ = s.recvfrom(65535)
                if len(data) >= 4 + 279 and struct.unpack_from("<H", data)[0] == NAT_SERVERINFO:
                    break
        except (TimeoutError, OSError):
            return None
    p = data[4:]
    freq, port, multicast = struct.unpack_from("<QH?", p, 264)
    return {"app_name": p[:256].split(b"\0", 1)[0].decode(errors="replace"),
            "natnet_version": tuple(p[260:264]), "clock_frequency": freq,
            "data_port": port, "multicast": multicast,
            "multicast_group": socket.inet_ntoa(p[275:279])}


class _LosingPoses:
    """Wrap a pose callback: bodies named in ``lost`` are sent untracked."""

    def __init__(self, poses: PoseCallback, names: Sequence[str]) -> None:
        self.poses = poses
        self.names = list(names)
        self.lost: set[str] = set()

    def __call__(self, frame_number: int, t: float) -> list[BodyState]:
        states = list(self.poses(frame_number, t))
        return [BodyState(s.position, s.quaternion_wxyz, False, s.error)
                if name in self.lost else s for name, s in zip(self.names, states)]


def _server_main(conn, bodies, poses, kwargs) -> None:  # the child process
    wrapped = _LosingPoses(poses, [b.name for b in bodies])
    server = NatNetServer(bodies, wrapped, **kwargs)
    try:
        server.start()
    except Exception as exc:  # report the bind error to the parent
        conn.send(("error", repr(exc)))
        return
    conn.send(("ready", {"command_port": server.command_port, "data_port": server.data_port,
                         "t0": server._t0}))
    while True:
        try:
            cmd, arg = conn.recv()
        except EOFError:
            cmd, arg = "stop", None
        if cmd == "stop":
            server.stop()
            conn.send(("stopped", None))
            return
        if cmd == "pause":
            server.pause()
        elif cmd == "resume":
            server.resume()
        elif cmd == "set_lost":
            wrapped.lost = set(arg)
        elif cmd == "sent":
            conn.send(("sent", list(server.sent)))
            continue
        elif cmd == "requests":
            conn.send(("requests", list(server.requests)))
            continue
        conn.send(("ok", None))


class NatNetServerProcess:
    """A :class:`NatNetServer` in a child process, driven from the parent.

    Same arguments as :class:`NatNetServer`; ``poses`` must be picklable. After
    :meth:`start`: :attr:`command_port`, :attr:`data_port`, :attr:`t0` (the child's
    ``time.perf_counter()`` at its start: ``perf_counter`` is the system-wide monotonic clock
    on Linux, so the parent can compare it with its own readings).
    """

    def __init__(self, bodies: Sequence[RigidBodyDef], poses: PoseCallback, **kwargs) -> None:
        self.bodies = list(bodies)
        self.poses = poses
        self.kwargs = kwargs
        self.command_port = 0
        self.data_port = 0
        self.t0 = 0.0
        self._proc: mp.process.BaseProcess | None = None
        self._conn = None

    def start(self, timeout: float = 20.0) -> NatNetServerProcess:
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        self._proc = ctx.Process(target=_server_main, name="natnet-server",
                                 args=(child, self.bodies, self.poses, self.kwargs),
                                 daemon=True)
        self._proc.start()
        self._conn = parent
        if not parent.poll(timeout):
            self._proc.kill()
            raise RuntimeError(f"NatNet server process did not start in {timeout} s")
        tag, info = parent.recv()
        if tag != "ready":
            raise RuntimeError(f"NatNet server process failed: {info}")
        self.command_port = info["command_port"]
        self.data_port = info["data_port"]
        self.t0 = info["t0"]
        return self

    def _call(self, cmd: str, arg: object = None, timeout: float = 10.0):
        if self._conn is None:
            raise RuntimeError("the server process is not running")
        self._conn.send((cmd, arg))
        if not self._conn.poll(timeout):
            raise RuntimeError(f"server process did not answer {cmd!r} in {timeout} s")
        return self._conn.recv()[1]

    def pause(self) -> None:
        """Stop streaming, keep answering commands."""
        self._call("pause")

    def resume(self) -> None:
        self._call("resume")

    def set_lost(self, names: Sequence[str]) -> None:
        """From the next frame on, send these bodies untracked (``[]``: all tracked again)."""
        self._call("set_lost", list(names))

    def sent_frames(self) -> list[SentFrame]:
        """The frames streamed so far (the newest ``keep_sent``)."""
        return self._call("sent")

    def requests(self) -> list[tuple[int, tuple[str, int]]]:
        """Command-channel requests received: ``(message_id, (ip, port))``."""
        return self._call("requests")

    def stop(self) -> None:
        """The server goes away (idempotent)."""
        if self._proc is None:
            return
        try:
            self._call("stop")
        except (RuntimeError, OSError, EOFError):
            pass
        self._proc.join(timeout=5.0)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join()
        self._proc = None
        self._conn = None

    def __enter__(self) -> NatNetServerProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class TablePoses:
    """A picklable pose callback cycling through precomputed poses: ``positions`` (K, n, 3)
    [m] and ``quaternions`` (K, n, 4) ``(w, x, y, z)``; frame ``f`` gets row ``f % K``."""

    def __init__(self, positions: np.ndarray, quaternions: np.ndarray) -> None:
        self.positions = np.asarray(positions, dtype=float)
        self.quaternions = np.asarray(quaternions, dtype=float)

    def __call__(self, frame_number: int, t: float) -> list[BodyState]:
        k = frame_number % self.positions.shape[0]
        return [BodyState(tuple(p), tuple(q)) for p, q in zip(self.positions[k],
                                                                self.quaternions[k])]
