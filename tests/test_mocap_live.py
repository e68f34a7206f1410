"""Motion capture through libmotioncapture, against a real part: a NatNet server (OptiTrack
Motive's protocol, tests/natnet_server.py) in its own process on loopback, received by the
library's own ``optitrack`` client inside :class:`MotionCaptureFrames`; its ``mock``
backend for the mapping. References: what the server logged it sent (float32 on the wire),
poses from the conftest's first-principles arcs, scipy's quaternions.
"""

from __future__ import annotations

import importlib.util
import socket
import statistics
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import chain
from natnet_server import NatNetServerProcess, RigidBodyDef, TablePoses
from scipy.spatial.transform import Rotation

from pcc_pin.errors import ConfigError, HardwareError, InputError
from pcc_pin.hardware.calibration import calibrate_offsets, load_offsets, write_offsets
from pcc_pin.hardware.config import parse_config
from pcc_pin.hardware.mocap import MotionCaptureFrames, quaternions_to_transforms
from pcc_pin.hardware.watchdog import FrameCheck
from pcc_pin.model.presets import hanging_base

# wall-clock deadlines (servers, subprocesses, timers): make test runs these files alone
pytestmark = pytest.mark.wallclock

needs_mc = pytest.mark.skipif(importlib.util.find_spec("motioncapture") is None,
                              reason="needs the motioncapture package (pip install "
                              "'pcc-pin[mocap]')")

L = (0.11, 0.11, 0.11)
BASE = hanging_base()
NAMES = ["base", "seg1", "seg2", "tip"]  # S_0..S_3 ...
SERVER_BODIES = [RigidBodyDef("tip", 14), RigidBodyDef("base", 3), RigidBodyDef("seg2", 9),
                 RigidBodyDef("seg1", 21)]  # ... streamed in another order, other ids
SERVER_ORDER = [NAMES.index(b.name) for b in SERVER_BODIES]
RATE = 200.0
K = 200  # the moving arm's cycle, in frames


def _poses(frames: np.ndarray) -> TablePoses:
    """The server's table of (K, 4 bodies) poses, in its body order."""
    F = frames[:, SERVER_ORDER]
    quat = Rotation.from_matrix(F[..., :3, :3].reshape(-1, 3, 3)).as_quat()  # x y z w
    wxyz = np.roll(quat, 1, axis=1).reshape(F.shape[0], F.shape[1], 4)
    return TablePoses(F[..., :3, 3], wxyz)


def _moving_q(k: np.ndarray) -> np.ndarray:
    """(K, 6) (phi, theta) per segment: bent 0.1..0.5 rad, turning."""
    s = 2 * np.pi * k / K
    return np.stack([v for i in range(3) for v in
                     (0.3 + i + 0.8 * np.sin(s + i), 0.3 + 0.2 * np.sin(2 * s + i))], axis=1)


Q_MOVING = _moving_q(np.arange(K))
F_MOVING = np.array([chain(q, L, BASE) for q in Q_MOVING])


@pytest.fixture(scope="module")
def moving():
    with NatNetServerProcess(SERVER_BODIES, _poses(F_MOVING), rate_hz=RATE) as server:
        yield server


def _open(server: NatNetServerProcess, **kw) -> MotionCaptureFrames:
    return MotionCaptureFrames("optitrack", NAMES, "127.0.0.1",
                               options={"port_command": server.command_port, **kw.pop(
                                   "options", {})}, connect_timeout=5.0, **kw)


def _collect(src: MotionCaptureFrames, seconds: float) -> tuple[list, list[float]]:
    """Distinct samples over ``seconds`` polled at about 1 kHz, and every read's duration."""
    samples, reads, last = [], [], -np.inf
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        t0 = time.perf_counter()
        stamp, F = src.read()
        reads.append(time.perf_counter() - t0)
        if stamp > last:
            samples.append((stamp, np.array(F)))
            last = stamp
        time.sleep(1e-3)
    return samples, reads


# ----------------------------------------------------------------------------- units
def test_quaternions_are_scipys_normalised() -> None:
    rng = np.random.default_rng(3)
    q = rng.normal(size=(20, 4)) * rng.uniform(0.1, 5, (20, 1))  # w x y z, not unit
    p = rng.normal(size=(20, 3))
    seen = np.ones(20, bool)
    seen[4] = False
    q[7] = 0.0
    T = quaternions_to_transforms(np.column_stack([p, q]), seen, scale=2.0)
    R = Rotation.from_quat(np.roll(q, -1, axis=1)[[k for k in range(20) if k not in (4, 7)]])
    good = [k for k in range(20) if k not in (4, 7)]
    np.testing.assert_allclose(T[good, :3, :3], R.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(T[good, :3, 3], 2.0 * p[good])
    assert np.isnan(T[4]).all() and np.isnan(T[7]).all()  # unseen; a zero quaternion


def test_bad_arguments_are_named() -> None:
    with pytest.raises(InputError, match="system must be one of optitrack, vicon"):
        MotionCaptureFrames("nokov", NAMES)
    with pytest.raises(InputError, match=r"options.port: not an option of system 'optitrack'"):
        MotionCaptureFrames("optitrack", NAMES, options={"port": 1})
    with pytest.raises(InputError, match="bodies must be distinct"):
        MotionCaptureFrames("mock", ["a", "a"])
    with pytest.raises(InputError, match=r"options.frequency: expected a number in \(0, 1000\]"):
        MotionCaptureFrames("mock", ["a"], options={"frequency": 5000})


def _mc_config(tmp_path: Path, frames: dict) -> dict:
    return {"arm": {"preset": "katzschmann2019", "base": "hanging"},
            "chambers": {"alpha": 0.4}, "reference": {"kind": "hold", "blend_time": 0.0},
            "loop": {"rate_hz": 200, "duration": 0.5},
            "backend": {"kind": "csv", "path": str(tmp_path / "valves.csv")},
            "frames": {"kind": "motioncapture", "system": "optitrack", "host": "127.0.0.1",
                       "bodies": NAMES, **frames}}


@pytest.mark.parametrize("frames, message", [
    ({"bodies": NAMES[:3]}, r"frames.bodies: expected 4 rigid-body names \(S_0..S_3"),
    ({"host": "localhost"}, "frames.host: expected a numeric IPv4 address"),
    ({"options": {"interface": "lo"}}, "frames.options.interface: not an option of system"),
    ({"bodies": ["a", "a", "b", "c"]}, "frames.bodies: expected a list of distinct"),
    ({"offsets": "nope.toml"}, "frames.offsets: offsets file .* does not exist"),
    ({"units": "mm"}, r"frames.units: not a key of frames.kind = .motioncapture."),
])
def test_config_checks_before_anything_opens(tmp_path: Path, frames: dict, message: str
                                             ) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_config(_mc_config(tmp_path, frames), base_dir=tmp_path)


# ----------------------------------------------------------------------------- mock
@needs_mc
def test_mock_maps_bodies_by_name_normalises_and_reports_missing() -> None:
    spec = "tip(0.1,0.2,-0.3,0,2,0,0);base(0,0,0,1,0,0,0);extra(9,9,9,1,0,0,0)"
    with MotionCaptureFrames("mock", ["base", "seg1", "tip"],
                             options={"rigid_bodies": spec, "frequency": 100}) as src:
        samples, _ = _collect(src, 0.3)
    stamp, F = samples[-1]
    np.testing.assert_array_equal(F[0], np.eye(4))
    assert np.isnan(F[1]).all()  # not streamed: NaN, the loop stops on it
    np.testing.assert_allclose(F[2][:3, :3], Rotation.from_quat([1, 0, 0, 0]).as_matrix(),
                               atol=1e-7)  # (w, x, y, z) = (0, 2, 0, 0) normalised: Rx(pi)
    np.testing.assert_allclose(F[2][:3, 3], [0.1, 0.2, -0.3], atol=1e-7)  # float32
    assert 15 <= len(samples) <= 35  # 100 Hz for 0.3 s: a new stamp per frame


# ----------------------------------------------------------------------------- loopback
@needs_mc
@pytest.mark.parametrize("multicast", [False, True], ids=["natnet4.1-unicast",
                                                          "natnet3.1-multicast"])
def test_loopback_frames_are_what_the_server_sent(moving, multicast: bool) -> None:
    if multicast:  # another server: NatNet 3.1 to a group on the loopback interface
        ctx = NatNetServerProcess(SERVER_BODIES, _poses(F_MOVING), rate_hz=RATE,
                                  natnet_version=(3, 1), multicast_group="239.255.42.99")
        server = ctx.start()
    else:
        server = moving
    try:
        opts = {"interface_ip": "127.0.0.1"} if multicast else {}
        with _open(server, options=opts) as src:
            samples, reads = _collect(src, 0.6)
            sent = server.sent_frames()
    finally:
        if multicast:
            server.stop()
    by_pos = {s.wire_f32[:, :3].tobytes(): s for s in sent}
    check = FrameCheck(BASE, np.array(L))
    latency = []
    for stamp, F in samples:
        pos = F[SERVER_ORDER, :3, 3].astype(np.float32)
        frame = by_pos.get(pos.tobytes())
        assert frame is not None  # bit for bit a frame the server sent
        np.testing.assert_array_equal(F[SERVER_ORDER, :3, 3], frame.wire_f32[:, :3])
        xyzw = np.roll(frame.wire_f32[:, 3:].astype(float), -1, axis=1)
        np.testing.assert_allclose(F[SERVER_ORDER, :3, :3],
                                   Rotation.from_quat(xyzw).as_matrix(), atol=1e-6)
        truth = F_MOVING[frame.frame_number % K]  # the arcs the server was fed
        np.testing.assert_allclose(F, truth, atol=2e-6)
        assert check.problem(F) is None  # the loop's plausibility check passes
        latency.append(stamp - frame.t_sent)
    rate = len(samples) / 0.6
    print(f"{'multicast' if multicast else 'unicast'}: {len(samples)} samples, {rate:.0f} "
          f"new/s of {RATE:g}; latency median {1e3 * statistics.median(latency):.3f} ms, max "
          f"{1e3 * max(latency):.2f} ms; read() median {1e6 * statistics.median(reads):.0f} "
          f"us, max {1e3 * max(reads):.2f} ms")
    assert rate > 0.5 * RATE
    assert min(latency) >= 0 and statistics.median(latency) < 5e-3  # same monotonic clock
    assert statistics.median(reads) < 5e-4 and max(reads) < 0.02  # never waits for a frame


@needs_mc
def test_a_lost_body_is_nan_in_its_frame_only(moving) -> None:
    with _open(moving) as src:
        _collect(src, 0.05)
        moving.set_lost(["seg2"])
        try:
            lost, _ = _collect(src, 0.15)
        finally:
            moving.set_lost([])
        back, _ = _collect(src, 0.15)
    nan = [np.isnan(F).all(axis=(1, 2)) for _, F in lost[-10:]]
    assert all(list(m) == [False, False, True, False] for m in nan)
    assert np.isfinite(back[-1][1]).all()


@needs_mc
def test_server_gone_freezes_the_stamp_read_stays_instant() -> None:
    server = NatNetServerProcess(SERVER_BODIES, _poses(F_MOVING), rate_hz=RATE).start()
    src = _open(server)
    try:
        _collect(src, 0.05)
        server.stop()
        time.sleep(0.05)
        samples, reads = _collect(src, 0.2)
        assert len(samples) <= 2 and max(reads) < 0.02  # the stamp froze; no wait
    finally:
        t0 = time.perf_counter()
        src.close()  # the reader is blocked in waitForNextFrame: ended all the same
        assert time.perf_counter() - t0 < 10  # ended, not blocked (a loaded machine: s)
        server.stop()
    with pytest.raises(HardwareError, match="closed"):
        src.read()


@needs_mc
def test_no_server_fails_within_connect_timeout() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound and silent
        t0 = time.perf_counter()
        with pytest.raises(HardwareError, match=f"no NatNet server answered at 127.0.0.1:{port}"):
            MotionCaptureFrames("optitrack", NAMES, options={"port_command": port},
                                connect_timeout=1.0)
    assert time.perf_counter() - t0 < 1.0 + 9  # the 1 s connect timeout, not a hang


# ----------------------------------------------------------------------------- offsets
def _offsets(seed: int = 5) -> np.ndarray:
    """Marker bodies up to 4 cm and 40 deg from their frames."""
    rng = np.random.default_rng(seed)
    O = np.tile(np.eye(4), (4, 1, 1))
    O[:, :3, :3] = Rotation.from_rotvec(rng.uniform(-0.7, 0.7, (4, 3))).as_matrix()
    O[:, :3, 3] = rng.uniform(-0.04, 0.04, (4, 3))
    return O


def test_offsets_file_round_trips_and_is_checked(tmp_path: Path) -> None:
    O = _offsets()
    path = write_offsets(tmp_path / "off.toml", NAMES, O, ["a header"])
    np.testing.assert_array_equal(load_offsets(path, NAMES), O)  # repr floats: exact
    with pytest.raises(InputError, match=r"offsets.bodies must be \['base', 'seg1'"):
        load_offsets(path, ["base", "seg1", "seg2", "end"])
    bad = O.copy()
    bad[2, 0, 0] = 2.0
    write_offsets(tmp_path / "bad.toml", NAMES, bad)
    with pytest.raises(InputError, match=r"offsets.S_2: expected a 4x4 rigid transform"):
        load_offsets(tmp_path / "bad.toml", NAMES)


@needs_mc
def test_calibration_recovers_the_markers_offsets_and_the_loop_closes(tmp_path: Path,
                                                                       capsys) -> None:
    """The straight arm, bodies streamed at ``S_i O_i^-1`` (markers off their frames):
    ``pcc-pin mocap calibrate`` finds ``O_i``; a run with them sees the arm straight and
    its frames pass every check of the loop."""
    import tomllib

    from pcc_pin.cli import main
    from pcc_pin.hardware.log import load_log

    O = _offsets()
    straight = np.array(chain(np.zeros(6), L, BASE))
    bodies = np.array([straight[i] @ np.linalg.inv(O[i]) for i in range(4)])
    with NatNetServerProcess(SERVER_BODIES, _poses(bodies[None]), rate_hz=RATE) as server:
        raw = _mc_config(tmp_path, {"options": {"port_command": server.command_port}})
        cfg_path = tmp_path / "mocap.toml"
        cfg_path.write_text(_toml(raw))
        assert main(["mocap", "calibrate", str(cfg_path), "--output",
                     str(tmp_path / "off.toml"), "--duration", "0.3"]) == 0
        found = load_offsets(tmp_path / "off.toml", NAMES)
        np.testing.assert_allclose(found, O, atol=2e-6)  # float32 poses on the wire
        raw["frames"]["offsets"] = "off.toml"  # relative to the config's folder
        cfg_path.write_text(_toml(raw))
        assert main(["run", str(cfg_path), "--duration", "0.4", "--log",
                     str(tmp_path / "run.log")]) == 0
        with _open(server, offsets=found) as src:  # the source applies them: S_i again
            stamp, F = src.read()
        np.testing.assert_allclose(np.array(F), straight, atol=2e-6)
    out = capsys.readouterr().out
    assert "frames: motioncapture (optitrack at 127.0.0.1, bodies base, seg1, seg2, tip)" in out
    log = load_log(tmp_path / "run.log")
    assert log.t.size >= 40 and not log.stop_reason
    np.testing.assert_allclose(log.tip, np.tile(straight[-1][:3, 3], (log.t.size, 1)),
                               atol=1e-5)  # the straight arm's tip, through the offsets
    assert tomllib.loads((tmp_path / "off.toml").read_text())["offsets"]["bodies"] == NAMES


def _toml(raw: dict) -> str:
    from pcc_pin.hardware.tomltext import dumps

    return dumps(raw)


@needs_mc
def test_the_loop_estimates_the_moving_arm(moving, tmp_path: Path) -> None:
    """200 Hz on the streamed moving arm: every tick's q is one the server was fed."""
    from pcc_pin.hardware.rig import run_hardware
    from pcc_pin.model.charts import get_chart

    raw = _mc_config(tmp_path, {"options": {"port_command": moving.command_port}})
    raw["arm"]["coordinates"] = "theta_xy"
    raw["loop"]["max_moment"] = 1000.0  # the arm moves on its own: the moments are big
    raw["loop"]["max_slew_bar_per_s"] = 1e4
    log = run_hardware(parse_config(raw), duration=0.4)
    assert log.t.size >= 60 and log.meta["frames"] == "motioncapture"
    fed = get_chart("phi_theta").to_curvature(Q_MOVING)
    dist = np.abs(log.q[:, None, :] - fed[None]).max(axis=2).min(axis=1)
    assert dist.max() < 1e-5


@needs_mc
def test_calibration_refuses_a_moving_arm(moving) -> None:
    from pcc_pin.model.presets import load_arm

    arm = load_arm("katzschmann2019", base=BASE)
    with _open(moving) as src, pytest.raises(HardwareError,
                                             match=r"S_1's body moved by .* hold the arm"):
        calibrate_offsets(src, arm, duration=0.2)


def test_the_example_config_loads_and_dry_runs(tmp_path: Path) -> None:
    """examples/mocap.toml: OptiTrack frames, Modbus valves, a tip path from square.csv
    (found next to it); its dry run needs neither (nor the motioncapture package)."""
    from pcc_pin.hardware.config import load_config
    from pcc_pin.hardware.rig import run_hardware

    example = Path(__file__).resolve().parents[1] / "examples" / "mocap.toml"
    cfg = load_config(example)
    assert cfg.frames.kind == "motioncapture" and cfg.frames["bodies"] == NAMES
    assert cfg.reference.kind == "file" and cfg.reference.waypoints.kind == "tip"
    log = run_hardware(cfg, dry_run=True, duration=0.3, realtime=False)
    assert log.t.size == 60 and not log.stop_reason


@needs_mc
def test_a_dead_reader_is_an_error_not_a_frozen_arm() -> None:
    src = MotionCaptureFrames("mock", ["a"], options={"rigid_bodies": "a(0,0,0,1,0,0,0)"})
    try:
        src._proc.kill()  # the library crashed the reader  # type: ignore[union-attr]
        src._proc.wait()  # type: ignore[union-attr]
        with pytest.raises(HardwareError, match=r"motion capture mock: the reader process "
                                                r"ended \(status -9\)"):
            for _ in range(100):  # the last sample may still be new once
                src.read()
    finally:
        src.close()
