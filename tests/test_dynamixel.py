"""Dynamixel servos through ``dynamixel-sdk`` against a protocol-2.0 emulator on a
pseudo-terminal in its own process (``tests/dynamixel_emulator.py``, whose write log is the
independent witness): goals written as ticks, positions read back, limits never exceeded on
the wire, torque released on every way the process stops (SIGTERM, SIGINT, SIGHUP, a bus that
stops answering, the bus gone), nothing sent for a bad command, one owner per bus."""

from __future__ import annotations

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import tomllib

pytest.importorskip("dynamixel_sdk")

from pcc_pin.errors import HardwareError, NonFiniteError, ParameterError  # noqa: E402
from pcc_pin.hardware.motors.dynamixel import DynamixelMotors  # noqa: E402

# wall-clock deadlines (servers, subprocesses, timers): make test runs these files alone
pytestmark = pytest.mark.wallclock

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
IDS = [3, 7, 11, 12, 20, 21]
MARGIN = 30.0  # [s] a loaded machine: bounds tell a stop from a hang
TIMEOUT = 0.2  # [s] the servos' answer timeout: the emulator is a process on a loaded machine
TICK_RAD = 2 * math.pi / 4096  # one position unit (written here: the X series' 4096 per turn)


class Emulator:
    """The emulator process and its write log."""

    def __init__(self, folder: Path, ids: list[int], stall_after: int | None = None) -> None:
        self.port_file, self.log = folder / "port", folder / "writes.jsonl"
        argv = [sys.executable, str(HERE / "dynamixel_emulator.py"), "--ids",
                ",".join(map(str, ids)), "--port-file", str(self.port_file), "--log",
                str(self.log)]
        if stall_after is not None:
            argv += ["--stall-after", str(stall_after)]
        self.proc = subprocess.Popen(argv)
        end = time.monotonic() + MARGIN
        while not self.port_file.exists():
            assert time.monotonic() < end and self.proc.poll() is None, "emulator did not start"
            time.sleep(0.02)
        self.device = self.port_file.read_text()

    def writes(self) -> list[dict]:
        if not self.log.exists():
            return []
        return [json.loads(line) for line in self.log.read_text().splitlines() if line]

    def stop(self) -> None:
        self.proc.kill()
        self.proc.wait()


@pytest.fixture
def emulator(tmp_path: Path) -> Iterator[Emulator]:
    emu = Emulator(tmp_path, IDS)
    yield emu
    emu.stop()


def _goals(writes: list[dict], dxl_id: int) -> list[int]:
    return [w["value"] for w in writes if w["id"] == dxl_id and w["addr"] == 116]


def _torque_last(writes: list[dict]) -> dict[int, int]:
    """Per servo, the value of its last accepted torque write."""
    return {w["id"]: w["value"] for w in writes if w["addr"] == 64 and "refused" not in w}


def test_goals_as_ticks_read_back_and_torque_released(emulator: Emulator) -> None:
    rng = np.random.default_rng(8)
    limits = rng.uniform(0.5, 2.5, len(IDS))
    zero = rng.integers(1700, 2400, len(IDS))
    signs = rng.choice([-1, 1], len(IDS))
    with DynamixelMotors(emulator.device, IDS, limits, zero_ticks=zero, signs=signs,
                         timeout=TIMEOUT) as m:
        # the emulated servos start at 2048 ticks: the first slew check starts there
        np.testing.assert_allclose(m.last_sent, signs * (2048 - zero) * 2 * math.pi / 4096)
        setup = emulator.writes()
        n_lim = np.floor(limits / (2 * math.pi / 4096)).astype(int)
        for k, i in enumerate(IDS):  # position mode, the EEPROM limits, torque off
            mine = {w["addr"]: w["value"] for w in setup if w["id"] == i}
            assert mine == {64: 0, 11: 3, 48: zero[k] + n_lim[k], 52: zero[k] - n_lim[k]}
        commands = [rng.uniform(-1, 1, len(IDS)) * limits for _ in range(20)]
        for u in commands:
            m.send(u)
        np.testing.assert_allclose(m.positions(), commands[-1], atol=0.5 * 2 * math.pi / 4096)
        assert np.all(m.currents() > 0)
    writes = emulator.writes()
    for k, i in enumerate(IDS):
        want = [int(zero[k] + signs[k] * round(u[k] * 4096 / (2 * math.pi))) for u in commands]
        assert _goals(writes, i) == want
    first_torque = min(j for j, w in enumerate(writes) if w["addr"] == 64 and w["value"] == 1)
    assert all(w["addr"] == 116 for w in writes[first_torque - len(IDS):first_torque])
    assert _torque_last(writes) == {i: 0 for i in IDS}
    assert not any("refused" in w for w in writes)


def test_bad_commands_never_reach_the_wire(emulator: Emulator) -> None:
    with DynamixelMotors(emulator.device, IDS, 1.0, timeout=TIMEOUT) as m:
        m.send(np.full(len(IDS), 0.5))
        before = len(emulator.writes())
        for bad, err in ((np.full(len(IDS), 1.0 + 1e-9), ParameterError),
                         (np.full(len(IDS), np.nan), NonFiniteError),
                         (np.zeros(len(IDS) - 1), Exception)):
            with pytest.raises(err):
                m.send(bad)
        assert len(emulator.writes()) == before
        # the wire's third line: the servos refuse a goal past their EEPROM limits
        lim = int(np.floor(1.0 / (2 * math.pi / 4096)))
        assert m._ph.write4ByteTxRx(m._port, IDS[0], 116, 2048 + lim + 1)[1] == 0x06


def test_a_transaction_cut_short_still_releases_every_servo(emulator: Emulator) -> None:
    """The loop's deadline (SIGALRM) raises inside whatever runs, an SDK transaction
    included: the request is out, its answer unread and the SDK's busy flag left set (it
    then refuses every packet). The relax must still reach every servo."""
    from pcc_pin.hardware.watchdog import Trip

    m = DynamixelMotors(emulator.device, IDS, 1.0, timeout=TIMEOUT)
    m.send(np.full(len(IDS), 0.5))
    read = m._port.readPort

    def cut(length: int) -> bytes:
        raise Trip("deadline: valves.send() did not return within max_period")

    m._port.readPort = cut
    with pytest.raises(Trip):
        m.positions()  # the sync read's request went out; the answers are not read
    m._port.readPort = read
    assert m._port.is_using  # what the SDK leaves behind
    m.close()
    assert _torque_last(emulator.writes()) == {i: 0 for i in IDS}
    assert not any("refused" in w for w in emulator.writes())


def test_a_failed_port_recovery_still_releases_every_servo(emulator: Emulator) -> None:
    """A transaction cut short, then flushing the port fails twice (pyserial raises): in
    the recovery and in the first torque write (the SDK flushes before each packet, with its
    busy flag set). The flag is cleared after each, every other servo is still told to
    relax, and the close reports both failures."""
    from pcc_pin.hardware.watchdog import Trip

    m = DynamixelMotors(emulator.device, IDS, 1.0, timeout=TIMEOUT)
    m.send(np.full(len(IDS), 0.5))
    read = m._port.readPort

    def cut(length: int) -> bytes:
        raise Trip("deadline: valves.send() did not return within max_period")

    clear, calls = m._port.clearPort, []

    def fail() -> None:
        calls.append(1)
        if len(calls) <= 2:
            raise OSError("the input buffer could not be flushed")
        clear()

    m._port.readPort = cut
    with pytest.raises(Trip):
        m.positions()
    m._port.readPort, m._port.clearPort = read, fail
    assert m._port.is_using
    with pytest.raises(HardwareError, match="recovering the port.*could not be flushed; "
                       f"servo {IDS[0]}: .*could not be flushed$"):
        m.close()
    assert m.closed
    assert _torque_last(emulator.writes()) == {IDS[0]: 1} | {i: 0 for i in IDS[1:]}
    assert not any("refused" in w for w in emulator.writes())


def test_a_bus_that_stops_answering_is_a_hardware_error_not_a_hang(tmp_path: Path) -> None:
    emu = Emulator(tmp_path, IDS[:2], stall_after=2 * 5 + 1 + 3)  # setup, one command
    try:
        m = DynamixelMotors(emu.device, IDS[:2], 1.0, timeout=TIMEOUT)
        m.send([0.1, 0.2])
        t0 = time.monotonic()
        with pytest.raises(HardwareError, match="servo"):
            m.currents()
        with pytest.raises(HardwareError, match="servo 3.*servo 7"):  # each one tried
            m.close()
        assert time.monotonic() - t0 < MARGIN and m.closed
    finally:
        emu.stop()


def test_one_owner_per_bus(emulator: Emulator, tmp_path: Path) -> None:
    """A second backend on the same bus (the device or a symlink to it) is refused before the
    port opens, so it sends nothing; another bus is another lock; closing releases it."""
    from pcc_pin.hardware.lock import BusLock

    link = tmp_path / "ttyDXL"
    link.symlink_to(emulator.device)
    with DynamixelMotors(emulator.device, IDS, 1.0, timeout=TIMEOUT) as first:
        first.send(np.full(len(IDS), 0.5))
        before = len(emulator.writes())
        for device in (emulator.device, str(link)):
            with pytest.raises(HardwareError, match=r"is in use by another pcc-pin process "
                               rf"\(pid {os.getpid()}, lock .*\): one owner per bus$"):
                DynamixelMotors(device, IDS, 1.0, timeout=TIMEOUT)
        assert len(emulator.writes()) == before  # nothing from the refused ones
        assert first.positions() == pytest.approx(np.full(len(IDS), 0.5), abs=TICK_RAD)
        BusLock(str(tmp_path / "another")).release()  # another bus: free
    with DynamixelMotors(str(link), IDS, 1.0, timeout=TIMEOUT):
        pass  # released by close()
    with pytest.raises(HardwareError, match="cannot open"):
        DynamixelMotors(str(tmp_path / "nothing"), [1], 1.0)
    BusLock(str(tmp_path / "nothing")).release()  # a failed open released it


def test_no_device_fails_fast(tmp_path: Path) -> None:
    with pytest.raises(HardwareError, match="cannot open"):
        DynamixelMotors(str(tmp_path / "nothing"), [1], 1.0)
    with pytest.raises(ParameterError, match="ids"):
        DynamixelMotors(str(tmp_path / "nothing"), [1, 1], 1.0)


def _config(tmp_path: Path, device: str) -> Path:
    raw = copy.deepcopy(tomllib.loads((ROOT / "examples" / "tendon_dry_run.toml").read_text()))
    raw["backend"] = {"kind": "dynamixel", "device": device, "ids": IDS, "timeout": TIMEOUT}
    # no SCHED_FIFO: a servo answers from the emulator, a process on this machine
    raw["loop"].update(realtime=True, realtime_priority=0, duration=60.0, max_period=0.5,
                       max_misses=100000,
                       max_call_time=0.5)
    path = tmp_path / "run.toml"
    lines = []
    for section, table in raw.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in table.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(tmp_path: Path, emu: Emulator) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "pcc_pin.cli", "run",
                             str(_config(tmp_path, emu.device)), "--log",
                             str(tmp_path / "run.log")], env=env, stderr=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)


def _wait_goals(emu: Emulator, proc: subprocess.Popen, n: int) -> None:
    end = time.monotonic() + 4 * MARGIN
    while len(_goals(emu.writes(), IDS[0])) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "no goals reached the bus"
        time.sleep(0.05)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_pcc_pin_run_stopped_by_a_signal_releases_every_servo(sig: signal.Signals,
                                                              tmp_path: Path) -> None:
    emu = Emulator(tmp_path, IDS)
    try:
        proc = _run(tmp_path, emu)
        _wait_goals(emu, proc, 20)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=MARGIN)
        writes = emu.writes()
        assert proc.returncode == 128 + sig, err
        assert _torque_last(writes) == {i: 0 for i in IDS}
        last_goal = max(j for j, w in enumerate(writes) if w["addr"] == 116)
        assert all(w["addr"] == 64 for w in writes[last_goal + 1:])  # nothing after relax
        n_lim = int(np.floor(math.radians(120.0) / (2 * math.pi / 4096)))
        for i in IDS:  # never past the limits on the wire
            assert all(abs(g - 2048) <= n_lim for g in _goals(writes, i))
        assert not any("refused" in w for w in writes)
        line = err.strip().splitlines()[-1]
        assert line.startswith("pcc-pin: ") and "motors relaxed" in line, line
        assert (tmp_path / "run.log").stat().st_size > 0
    finally:
        emu.stop()


def test_pcc_pin_frozen_releases_every_servo_when_it_wakes(tmp_path: Path) -> None:
    """pcc-pin stopped (SIGSTOP) for 2 s, four times the loop's max_period, then continued:
    its watchdog sees the missed deadline and relaxes every servo; nothing past the limits."""
    emu = Emulator(tmp_path, IDS)
    try:
        proc = _run(tmp_path, emu)
        _wait_goals(emu, proc, 20)
        proc.send_signal(signal.SIGSTOP)
        time.sleep(2.0)
        proc.send_signal(signal.SIGCONT)
        _, err = proc.communicate(timeout=MARGIN)
        writes = emu.writes()
        assert proc.returncode == 2, err
        line = err.strip().splitlines()[-1]
        assert "deadline" in line and "motors relaxed" in line, line
        assert _torque_last(writes) == {i: 0 for i in IDS}
        n_lim = int(np.floor(math.radians(120.0) / (2 * math.pi / 4096)))
        for i in IDS:
            assert all(abs(g - 2048) <= n_lim for g in _goals(writes, i))
    finally:
        emu.stop()


def test_pcc_pin_run_on_a_bus_that_stops_answering_says_the_relax_failed(tmp_path: Path
                                                                       ) -> None:
    emu = Emulator(tmp_path, IDS, stall_after=5 * len(IDS) + 2 * len(IDS) + 40)
    try:
        proc = _run(tmp_path, emu)
        _, err = proc.communicate(timeout=4 * MARGIN)
        assert proc.returncode != 0
        line = err.strip().splitlines()[-1]
        assert "RELAXING FAILED" in line and "sync read" in line, line
    finally:
        emu.stop()


def test_pcc_pin_run_when_the_bus_vanishes_says_the_relax_failed(tmp_path: Path) -> None:
    """The emulator killed mid-run (the USB adapter pulled): the run ends with one line
    saying the motors could not be relaxed, a non-zero exit, the log kept."""
    emu = Emulator(tmp_path, IDS)
    try:
        proc = _run(tmp_path, emu)
        _wait_goals(emu, proc, 20)
        emu.stop()
        _, err = proc.communicate(timeout=MARGIN)
        assert proc.returncode != 0
        line = err.strip().splitlines()[-1]
        assert line.startswith("pcc-pin: ") and "RELAXING FAILED" in line, line
        assert (tmp_path / "run.log").stat().st_size > 0
    finally:
        emu.stop()
