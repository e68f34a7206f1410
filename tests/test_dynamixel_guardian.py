"""The Dynamixel backend's guardian process (``pcc_pin/hardware/motors/_dynamixel_guardian.py``)
against the protocol-2.0 emulator on a pseudo-terminal, whose write log is the witness: the
owning process SIGKILLed while it writes goals leaves every servo relaxed within ``BOUND``
and nothing but torque-off written after the kill; a clean close leaves no guardian and sends
nothing more; a guardian that does not start is a HardwareError before anything is sent; a
guardian that ended under a running loop stops it at the next read-back."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

from test_dynamixel import IDS, MARGIN, ROOT, TIMEOUT, Emulator, _goals, _run  # noqa: E402

from pcc_pin.errors import HardwareError  # noqa: E402
from pcc_pin.hardware.lock import BusLock  # noqa: E402
from pcc_pin.hardware.motors import dynamixel  # noqa: E402
from pcc_pin.hardware.motors.dynamixel import DynamixelMotors  # noqa: E402

# wall-clock deadlines (servers, subprocesses, timers): make test runs these files alone
pytestmark = pytest.mark.wallclock

BOUND = 5.0  # [s] from the kill to the last servo relaxed (a loaded machine: generous)
LIMIT = 1.0  # [rad] the owner's limits
N_LIM = int(np.floor(LIMIT / (2 * math.pi / 4096)))  # [ticks]

OWNER = """
import sys, time
import numpy as np
from pcc_pin.hardware.motors.dynamixel import DynamixelMotors
m = DynamixelMotors(sys.argv[1], [int(i) for i in sys.argv[2].split(",")], float(sys.argv[3]),
                    timeout=float(sys.argv[4]), read_back_every=5)
print(m._guard.pid, flush=True)
rng = np.random.default_rng(3)
while True:
    m.send(rng.uniform(-1, 1, m.n_motors) * m.limits)
    time.sleep(0.002)
"""


def _owner(emu: Emulator) -> tuple[subprocess.Popen, int]:
    """The backend in its own process, writing goals; and its guardian's pid."""
    proc = subprocess.Popen([sys.executable, "-c", OWNER, emu.device, ",".join(map(str, IDS)),
                             str(LIMIT), str(TIMEOUT)], env={**os.environ,
                                                             "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    return proc, int(proc.stdout.readline())


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"  # a zombie (reparented to an init that does not reap) has ended


def _after_kill(emu: Emulator, proc: subprocess.Popen, guardian: Callable[[], int],
                n_lim: int = N_LIM) -> None:
    """SIGKILL the owner after 20 goals; check the witness (module docstring)."""
    end = time.monotonic() + 4 * MARGIN
    while len(_goals(emu.writes(), IDS[0])) < 20:
        assert proc.poll() is None and time.monotonic() < end, "no goals reached the bus"
        time.sleep(0.02)
    guard = guardian()
    t_kill = time.time()
    proc.kill()
    proc.wait()
    while time.time() < t_kill + BOUND + MARGIN and _alive(guard):
        time.sleep(0.05)
    assert not _alive(guard), "the guardian did not end"
    writes = emu.writes()
    later = [w for w in writes if w["t"] > t_kill]
    off = [j for j, w in enumerate(later) if w["addr"] == 64]
    assert off, "the guardian wrote nothing"
    # at most the sync write in flight at the kill, then torque-off only: no goal after it
    assert len(_goals(later[:off[0]], IDS[0])) <= 1
    assert all(w["addr"] == 64 and w["value"] == 0 for w in later[off[0]:]), later[off[0]:]
    relaxed = {w["id"]: w["t"] - t_kill for w in later[off[0]:]}
    assert sorted(relaxed) == sorted(IDS) and max(relaxed.values()) <= BOUND, relaxed
    assert not any("refused" in w for w in writes)
    for i in IDS:  # never past the limits on the wire
        assert all(abs(g - 2048) <= n_lim for g in _goals(writes, i))


def test_a_sigkilled_owner_leaves_every_servo_relaxed(tmp_path: Path) -> None:
    emu = Emulator(tmp_path, IDS)
    try:
        proc, guard = _owner(emu)
        _after_kill(emu, proc, lambda: guard)
        BusLock(emu.device).release()  # the guardian let the bus go
    finally:
        emu.stop()


def _guardian_pid(run: subprocess.Popen) -> int:
    """The guardian of ``pcc-pin run``: its child running the guardian script."""
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                cmd = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if int(stat[1]) == run.pid and b"_dynamixel_guardian.py" in cmd:
                return int(entry.name)
    raise AssertionError("pcc-pin run has no guardian")


def test_pcc_pin_run_sigkilled_leaves_every_servo_relaxed(tmp_path: Path) -> None:
    """The same through ``pcc-pin run`` (the configuration's default: guardian on), limits
    120 degrees (examples/tendon_dry_run.toml)."""
    emu = Emulator(tmp_path, IDS)
    try:
        proc = _run(tmp_path, emu)
        _after_kill(emu, proc, lambda: _guardian_pid(proc),
                    int(np.floor(math.radians(120.0) / (2 * math.pi / 4096))))
    finally:
        emu.stop()


def test_a_clean_close_leaves_no_guardian_and_sends_nothing_more(tmp_path: Path) -> None:
    emu = Emulator(tmp_path, IDS)
    try:
        with DynamixelMotors(emu.device, IDS, LIMIT, timeout=TIMEOUT) as m:
            guard = m._guard
            assert guard is not None and guard.poll() is None
            os.kill(guard.pid, signal.SIGTERM)  # a service's stop: ignored, the owner runs
            m.send(np.full(len(IDS), 0.5))
            assert guard.poll() is None
        assert guard.returncode == 0 and m._guard is None  # waited for: no process left
        n = len(emu.writes())
        time.sleep(0.5)
        assert len(emu.writes()) == n  # nothing from the guardian
        assert {w["id"]: w["value"] for w in emu.writes() if w["addr"] == 64} == \
            {i: 0 for i in IDS}
    finally:
        emu.stop()


def test_a_guardian_that_does_not_start_is_refused_before_anything_is_sent(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    emu = Emulator(tmp_path, IDS)
    try:
        monkeypatch.setattr(dynamixel, "_GUARDIAN", tmp_path / "missing.py")
        with pytest.raises(HardwareError, match=r"the guardian process .* did not start: it "
                           r"ended: .*missing\.py.*; guardian=False runs without it$"):
            DynamixelMotors(emu.device, IDS, LIMIT, timeout=TIMEOUT)
        monkeypatch.undo()
        fake = tmp_path / "fake"
        fake.mkdir()
        (fake / "dynamixel_sdk.py").write_text("raise ImportError('a broken install')\n")
        monkeypatch.setenv("PYTHONPATH", str(fake))  # the guardian's SDK fails to import
        with pytest.raises(HardwareError, match="did not start: ImportError: a broken install"):
            DynamixelMotors(emu.device, IDS, LIMIT, timeout=TIMEOUT)
        assert emu.writes() == []  # nothing sent
        BusLock(emu.device).release()  # and the bus is free again
        with DynamixelMotors(emu.device, IDS, LIMIT, timeout=TIMEOUT, guardian=False) as m:
            assert m._guard is None
    finally:
        emu.stop()


def test_a_guardian_that_ended_stops_the_loop_at_the_next_read_back(tmp_path: Path) -> None:
    emu = Emulator(tmp_path, IDS)
    try:
        m = DynamixelMotors(emu.device, IDS, LIMIT, timeout=TIMEOUT, read_back_every=3)
        assert m._guard is not None
        m._guard.kill()
        m._guard.wait()
        m.send(np.full(len(IDS), 0.1))
        m.send(np.full(len(IDS), 0.2))
        with pytest.raises(HardwareError, match="guardian process ended .*leave the servos"):
            m.send(np.full(len(IDS), 0.3))
        m.close()
        assert {w["id"]: w["value"] for w in emu.writes() if w["addr"] == 64} == \
            {i: 0 for i in IDS}
    finally:
        emu.stop()
