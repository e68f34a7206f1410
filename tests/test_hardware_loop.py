"""The hardware loop: Modbus on the wire, watchdog stops (always vented), closed loop through
simulated valves, dry run.

Timing: assertions use the loop's own nominal clock (``realtime=False``) or the terminal's
write log; where the wall clock enters (real-time runs), bounds are generous (a loaded
2-core machine), and what is checked is what cannot depend on load (e.g. no tick starts
before its deadline).
"""

from __future__ import annotations

import copy
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import tomllib
from modbus_server import TerminalServer

from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.pipeline import ControlPipeline, Tick
from pcc_pin.control.trajectories import posture_reference
from pcc_pin.errors import SafetyStop
from pcc_pin.hardware.commands import main_run, main_valves_check
from pcc_pin.hardware.config import parse_config
from pcc_pin.hardware.frames import FrameSource, PlantFrames
from pcc_pin.hardware.log import HardwareLog
from pcc_pin.hardware.loop import run_loop
from pcc_pin.hardware.rig import run_hardware
from pcc_pin.hardware.valves import ChamberLayout, SimulatedValves, read_csv_pressures
from pcc_pin.hardware.watchdog import Limits
from pcc_pin.model.arm import SoftArm
from pcc_pin.sim import DiscretizedArm, PCCPlant

# wall-clock deadlines (servers, subprocesses, timers): make test runs these files alone
pytestmark = pytest.mark.wallclock

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TIMEOUT = 0.3  # [s] Modbus client timeout
MARGIN = 5.0  # [s] scheduling slack on a loaded machine (bounds tell a stop from a hang)
VENT = [[0] * 12]  # the loop's one vent (close() does not vent again)


@pytest.fixture
def server() -> Iterator[TerminalServer]:
    srv = TerminalServer()
    yield srv
    srv.stop()


def _modbus_config(port: int, **loop: object):
    """examples/modbus.toml on the test terminal; lenient deadlines (a shared machine)."""
    raw = tomllib.loads((EXAMPLES / "modbus.toml").read_text())
    raw["backend"].update(port=port, timeout=TIMEOUT)
    raw["loop"].update({"max_period": 0.5, "max_misses": 1000, **loop})
    return parse_config(raw)


def _dry_raw() -> dict:
    return copy.deepcopy(tomllib.loads((EXAMPLES / "dry_run.toml").read_text()))


def _paper_setup(alpha: float = 0.4, **valves: float):
    """The paper's arm hanging, on a PCC plant behind simulated valves."""
    plant = PCCPlant(SoftArm(3, 0.11, 0.15, 0.626, 0.029, base=np.diag([1.0, -1, -1, 1])),
                     max_step=1e-3)
    arm = SoftArm(3, 0.11, 0.15, 0.626, 0.029, base=plant.base)
    layout = ChamberLayout(3, alpha=alpha)
    backend = SimulatedValves(plant, layout, **valves)
    frames = PlantFrames(plant)  # the valves step the plant (the loop's world)
    pipe = ControlPipeline(arm, lambda t: posture_reference(t, 3))
    return pipe, layout, backend, frames


def _patch_tick(monkeypatch: pytest.MonkeyPatch, at: int, action: str) -> None:
    """From call ``at`` on (once for "nan"), the pipeline's tick returns NaN moments or
    raises KeyboardInterrupt."""
    real = ControlPipeline.tick
    calls = {"n": 0}

    def tick(self: ControlPipeline, t: float, frames: list[np.ndarray],
             stamp: float | None = None) -> Tick:
        calls["n"] += 1
        out = real(self, t, frames, stamp)
        if calls["n"] == at:
            if action == "interrupt":
                raise KeyboardInterrupt
            if action == "jump":  # +0.2 N m on segment 1: 0.5 bar more at 0.4 N m/bar
                out.tau_a = out.tau_a + np.array([0.2, 0, 0, 0, 0, 0])
            else:
                out.tau_a = np.full_like(out.tau_a, np.nan)
        return out

    monkeypatch.setattr(ControlPipeline, "tick", tick)


# ------------------------------------------------------------------------- Modbus wire
def _mbar(p: np.ndarray) -> list[list[int]]:
    return np.rint(np.asarray(p) * 1000).astype(int).tolist()


def test_registers_receive_the_allocated_mbar(server: TerminalServer) -> None:
    log = run_hardware(_modbus_config(server.port), duration=0.3)
    assert isinstance(log, HardwareLog) and not log.stop_reason
    assert log.t.size + log.skipped == 30 and log.t.size >= 10  # 0.3 s at 100 Hz
    writes = [w for w in server.writes]
    assert all(w[0] == 16 and w[1] == 0 for w in writes)  # one 12-register write per command
    n = log.t.size
    assert [w[2] for w in writes[:n]] == _mbar(log.pressures)  # in order, = the log's
    assert [w[2] for w in writes[n:]] == VENT  # the loop's vent; close() does not repeat it
    assert server.registers[:12] == [0] * 12
    assert log.pressures.max() > 0.05  # the arm was actually driven
    # the pressures on the wire produce the controller's moments (none saturated here)
    layout = ChamberLayout(3, alpha=0.4)
    assert not log.saturated.any()
    wire = np.array([w[2] for w in writes[:n]]) / 1000.0  # mbar -> bar, as received
    np.testing.assert_allclose(np.array([layout.moments(p) for p in wire]), log.tau_a,
                               atol=0.4 * 1e-3 * 2)  # alpha x the mbar rounding, two chambers


def test_nan_never_reaches_the_wire(server: TerminalServer, monkeypatch) -> None:
    _patch_tick(monkeypatch, 6, "nan")
    with pytest.raises(SafetyStop, match=r"^watchdog: non-finite controller output.*vented$"):
        run_hardware(_modbus_config(server.port), duration=1.0)
    values = [w[2] for w in server.writes]
    assert len(values) == 5 + 1  # five good ticks, then only the vent
    assert values[-1:] == VENT
    assert server.registers[:12] == [0] * 12


def test_dead_terminal_vents_and_stops_within_the_timeout(server: TerminalServer) -> None:
    """The terminal dies mid-run: the failed request, one vent attempt, stop. The bound is
    the documented 2 x timeout + 50 ms, plus a generous scheduling margin."""
    stopped: dict[str, float] = {}

    def kill() -> None:  # once the loop runs (its set-up may take seconds on a loaded machine)
        deadline = time.monotonic() + 20.0
        while len(server.writes) < 50 and time.monotonic() < deadline:
            time.sleep(0.005)
        stopped["t"] = time.perf_counter()
        server.stop()

    threading.Thread(target=kill, daemon=True).start()
    with pytest.raises(SafetyStop, match=r"^watchdog: hardware error: Modbus/TCP 127\.0\.0\.1") \
            as info:
        run_hardware(_modbus_config(server.port), duration=30.0)  # far beyond the bound
    t_end = time.perf_counter()
    assert "t" in stopped and t_end - stopped["t"] < 2 * TIMEOUT + 0.05 + MARGIN
    assert "\n" not in str(info.value)
    assert "VENTING FAILED" in str(info.value)  # honest: the terminal cannot be reached
    assert info.value.log.t.size > 0


# ------------------------------------------------------------------------------ watchdog
class FreezingFrames(FrameSource):
    """A simulated arm whose timestamp stops advancing after ``n`` reads."""

    def __init__(self, inner: FrameSource, n: int) -> None:
        self.inner, self.n, self.k = inner, n, 0
        self.frozen_at: float | None = None
        self.last: tuple[float, list[np.ndarray]] | None = None

    def read(self) -> tuple[float, list[np.ndarray]]:
        self.k += 1
        if self.k > self.n and self.last is not None:
            if self.frozen_at is None:
                self.frozen_at = time.perf_counter()
            return self.last
        self.last = self.inner.read()
        return self.last


def test_stale_frames_vent_and_stop_within_stale_timeout() -> None:
    """On the loop's nominal clock: the last fresh sample is read at tick 19 (t = 0.095 s);
    the first tick more than 0.05 s later, tick 30, stops."""
    pipe, layout, backend, inner = _paper_setup()
    frames = FreezingFrames(inner, 20)
    with pytest.raises(SafetyStop, match=r"^watchdog: stale frames: .*stale_timeout 0\.05 s"
                       r".* at t = 0\.150 s; valves vented$") as info:
        run_loop(pipe, layout, backend, frames, rate_hz=200, duration=5.0, world=backend,
                 limits=Limits(stale_timeout=0.05), realtime=False)
    assert info.value.log.t.size == 30  # ticks 0..29 ran; tick 30 stopped before sending
    np.testing.assert_array_equal(backend.last_sent, 0.0)  # vented


def test_slew_above_the_limit_stops_before_sending(monkeypatch) -> None:
    pipe, layout, backend, frames = _paper_setup()
    sent: list[np.ndarray] = []
    real_send = backend.send
    backend.send = lambda p: (sent.append(np.array(p)), real_send(p))  # type: ignore[method-assign]
    _patch_tick(monkeypatch, 50, "jump")
    with pytest.raises(SafetyStop, match=r"^watchdog: slew limit 100 bar/s: chamber \d would "
                       r"jump .* in 0\.001 s at t = 0\.049 s; valves vented$") as info:
        run_loop(pipe, layout, backend, frames, rate_hz=1000, duration=2.0, world=backend,
                 limits=Limits(max_slew=100.0), realtime=False)
    log = info.value.log
    assert len(sent) == log.t.size == 49  # the offending command was not sent
    steps = np.abs(np.diff(np.vstack([np.zeros(12), *sent]), axis=0)).max()
    assert steps <= 100.0 * 1e-3 + 1e-9
    np.testing.assert_array_equal(backend.last_sent, 0.0)
    np.testing.assert_array_equal(backend.pressures, 0.0)  # vented (no lag)


def test_keyboard_interrupt_vents_and_stops_cleanly(monkeypatch, tmp_path: Path) -> None:
    _patch_tick(monkeypatch, 10, "interrupt")
    raw = _dry_raw()
    raw["loop"]["realtime"] = False
    csv = tmp_path / "ctrl_c.csv"
    with pytest.raises(SafetyStop, match=r"^watchdog: interrupted \(Ctrl-C\) at t = .*vented$") \
            as info:
        run_hardware(parse_config(raw), dry_run=True, csv_path=csv)
    assert isinstance(info.value.__cause__, KeyboardInterrupt)
    assert info.value.log.t.size == 9
    t, P = read_csv_pressures(csv)
    np.testing.assert_array_equal(P[:9], info.value.log.pressures)
    np.testing.assert_array_equal(P[9:], 0.0)  # vented, once
    assert len(P) == 10


def test_non_finite_frames_stop() -> None:
    pipe, layout, backend, inner = _paper_setup()

    class Lost(FrameSource):
        k = 0

        def read(self):  # type: ignore[override]
            self.k += 1
            stamp, fr = inner.read()
            if self.k == 4:
                fr[2] = np.full((4, 4), np.nan)
            return stamp, fr

    with pytest.raises(SafetyStop, match=r"non-finite frames"):
        run_loop(pipe, layout, backend, Lost(), rate_hz=500, duration=1.0, world=backend,
                 realtime=False)
    np.testing.assert_array_equal(backend.last_sent, 0.0)


# ------------------------------------------------------------------ closed loop, dry run
def test_valves_on_discretized_arm_track_like_the_torque_loop() -> None:
    """Posture (24) on the discretized arm (6 links per segment: joint k, beta = 6 x PCC's):
    torque loop vs the hardware loop through simulated valves (lag 10 ms, dead time 2 ms)."""
    def plant() -> DiscretizedArm:
        return DiscretizedArm(n_segments=3, length=0.11, mass=0.15, links_per_segment=6,
                              stiffness=6 * 0.626, damping=6 * 0.029)

    p0 = plant()
    arm = SoftArm(3, 0.11, 0.15, 0.626, 0.029, base=p0.base)
    ref = lambda t: posture_reference(t, 3)  # noqa: E731
    torque = run_closed_loop(p0, arm, ref, 4.0, 1000.0, progress=False)
    p1 = plant()
    layout = ChamberLayout(3, alpha=0.4)
    valves = SimulatedValves(p1, layout, lag=0.01, dead_time=0.002)
    log = run_loop(ControlPipeline(arm, ref), layout, valves, PlantFrames(p1), world=valves,
                   rate_hz=1000, duration=4.0, realtime=False)
    rms_t = float(np.sqrt(np.mean(torque.tip_error ** 2)))
    rms_v = log.tracking_rms()["tip"]
    print(f"tip RMS: torque loop {1e3 * rms_t:.2f} mm, through valves {1e3 * rms_v:.2f} mm "
          f"(ratio {rms_v / rms_t:.2f}); peak pressure {log.pressures.max():.3f} bar")
    assert log.t.size == 4000 and not log.saturated.any()
    assert log.pressures.max() < 2.0
    np.testing.assert_allclose(log.t, torque.t, atol=1e-9)
    assert rms_v < 2 * rms_t
    assert rms_t < 0.01  # and the torque loop itself tracks (< 1 cm)


def test_dry_run_csv_replays_to_the_logged_pressures(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # without --csv, a dry run leaves no file in the folder
    lines: list[str] = []
    assert main_run(EXAMPLES / "dry_run.toml", dry_run=True, duration=0.5,
                    log_path=tmp_path / "run.log", realtime=False, out=lines.append) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.log"]
    assert "valves -> CSV (not kept: --csv FILE writes it)" in lines[0]
    assert main_run(EXAMPLES / "dry_run.toml", dry_run=True, duration=0.5,
                    log_path=tmp_path / "run.log", realtime=False, csv_path="valves.csv",
                    out=lines.append) == 0
    assert any("loop timing" in line for line in lines)
    # the RMS over the second half of the run (the start-up transient left out), and all
    assert "tracking RMS over [0.25, 0.499] s (the second half: metrics.default_settle)" \
        in lines[-2]
    log = HardwareLog.load(tmp_path / "run.log")  # streamed during the run
    assert log.t.size == 500 and log.rate_hz == 1000
    rms = log.tracking_rms(0.25)["tip"]
    assert f"tip {1e3 * rms:.2f} mm" in lines[-2]
    assert f"whole run: tip {1e3 * log.tracking_rms()['tip']:.2f} mm" in lines[-2]
    t, P = read_csv_pressures(tmp_path / "valves.csv")
    n = log.t.size
    np.testing.assert_array_equal(P[:n], log.pressures)  # bit for bit (17 digits)
    np.testing.assert_array_equal(t[:n], log.t)  # the simulated arm's clock
    np.testing.assert_array_equal(P[n:], 0.0)
    assert len(P) == n + 1  # one vent
    # the printed summary (statistics accumulated during the run) is the file's
    printed, loaded = lines[-2].splitlines(), log.summary().splitlines()
    assert printed[:4] + printed[5:] == loaded[:4] + loaded[5:]  # (jitter: sums' rounding)
    # the loop closes: over the first half second (theta rising from straight, gains (23)
    # with no theta feedback, a lightly damped plant) the tip stays within a few cm
    assert log.pressures.max() > 0.05 and log.tracking_rms()["tip"] < 0.03


def test_dry_run_of_the_modbus_example_sends_nothing(server: TerminalServer, tmp_path: Path
                                                     ) -> None:
    raw = tomllib.loads((EXAMPLES / "modbus.toml").read_text())
    raw["backend"]["port"] = server.port
    log = run_hardware(parse_config(raw), dry_run=True, duration=0.2, realtime=False,
                       csv_path=tmp_path / "d.csv")
    assert log.t.size == 20 and server.writes == []
    assert log.meta["backend"] == "csv"


def test_realtime_timing_is_recorded() -> None:
    """What holds however loaded the machine: every deadline is accounted for (run or
    skipped), no tick starts before its deadline (so no two ticks share a period slot), and
    the summary's percentiles (from a histogram) agree with numpy's on the recorded periods."""
    pipe, layout, backend, frames = _paper_setup()
    log = run_loop(pipe, layout, backend, frames, rate_hz=200, duration=0.3, world=backend,
                   limits=Limits(max_period=1.0, max_misses=60))
    s = log.timing()
    assert s["ticks"] + s["skipped"] == 60 and s["ticks"] >= 20  # busy machines skip
    per = log.period[1:]
    slots = np.floor(log.wall / 5e-3 + 1e-9)
    assert np.all(np.diff(slots) >= 1) and slots[-1] <= 59 and log.wall[0] >= 0
    assert np.isnan(log.period[0])
    np.testing.assert_allclose(np.diff(log.wall), per, atol=1e-12)
    assert s["period_median"] == pytest.approx(np.median(per), rel=2e-3)
    assert s["period_max"] == per.max() and s["misses"] == log.missed.sum()
    assert np.all(log.compute > 0) and log.realtime
    assert "period" in log.timing_table() and "deadline misses" in log.summary()


def test_main_valves_check(server: TerminalServer) -> None:
    lines: list[str] = []
    assert main_valves_check("127.0.0.1", server.port, n_chambers=2, ramp_time=0.05,
                             rate_hz=40, timeout=TIMEOUT, out=lines.append) == 0
    assert server.registers[:2] == [0, 0]
    assert any("valve 2/2" in line for line in lines)
