"""Hardware loop safety, in process: stop signals, the deadline watchdog, one owner per
terminal, foreign writers, the terminal's own watchdog, frame plausibility, up-front checks.

The witnesses are the terminal's write log (tests/modbus_server.py), the valves' own record
and the log file; timing bounds are generous (a loaded 2-core machine). The same faults, with
``pcc-pin run`` in its own process against a terminal in another, are in
tests/test_fault_campaign.py.
"""

from __future__ import annotations

import copy
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import tomllib
from modbus_server import TerminalServer

from pcc_pin.control.estimation import ConfigurationEstimator
from pcc_pin.control.pipeline import ControlPipeline, Tick
from pcc_pin.control.trajectories import posture_reference
from pcc_pin.errors import ConfigError, HardwareError, InputError, SafetyStop, SignalStop
from pcc_pin.hardware import loop as loop_module
from pcc_pin.hardware.commands import main_run
from pcc_pin.hardware.config import parse_config
from pcc_pin.hardware.frames import FrameSource, PlantFrames
from pcc_pin.hardware.log import HardwareLog
from pcc_pin.hardware.loop import run_loop
from pcc_pin.hardware.rig import run_hardware
from pcc_pin.hardware.signals import deferred_signals
from pcc_pin.hardware.valves import ChamberLayout, ModbusValves, SimulatedValves
from pcc_pin.hardware.watchdog import FrameCheck, Limits
from pcc_pin.model.arm import SoftArm
from pcc_pin.sim import PCCPlant

# wall-clock deadlines (servers, subprocesses, timers): make test runs these files alone
pytestmark = pytest.mark.wallclock

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TIMEOUT = 0.3  # [s] Modbus client timeout
MARGIN = 5.0  # [s] scheduling slack on a loaded machine (bounds tell a stop from a hang)


@pytest.fixture
def server() -> Iterator[TerminalServer]:
    srv = TerminalServer()
    yield srv
    srv.stop()


def _modbus_raw(port: int, **backend: object) -> dict:
    """examples/modbus.toml on the test terminal, with lenient deadlines (the machine is
    shared: a 100 ms hiccup must not decide a test about something else)."""
    raw = copy.deepcopy(tomllib.loads((EXAMPLES / "modbus.toml").read_text()))
    raw["backend"].update(port=port, timeout=TIMEOUT, **backend)
    raw["loop"].update(max_period=0.5, max_misses=1000)
    return raw


def _paper(coordinates: str = "phi_theta", **valves: float):
    """The paper's arm hanging, a PCC plant behind simulated valves, posture reference."""
    base = np.diag([1.0, -1, -1, 1])
    plant = PCCPlant(SoftArm(3, 0.11, 0.15, 0.626, 0.029, base=base, coordinates=coordinates),
                     max_step=1e-3)
    arm = SoftArm(3, 0.11, 0.15, 0.626, 0.029, base=base, coordinates=coordinates)
    layout = ChamberLayout(3, alpha=0.4)
    backend = SimulatedValves(plant, layout, **valves)
    frames = PlantFrames(plant)  # the valves step the plant (the loop's world)
    if coordinates == "phi_theta":
        ref = lambda t: posture_reference(t, 3)  # noqa: E731
    else:
        q = np.array([0.3, 0.0, 0.0, 0.3, -0.2, 0.1])
        ref = lambda t: (q, np.zeros(6), np.zeros(6))  # noqa: E731
    return plant, arm, ControlPipeline(arm, ref), layout, backend, frames


def _on_tick(monkeypatch: pytest.MonkeyPatch, at: int, action) -> None:
    """Call ``action()`` inside the pipeline's tick number ``at``."""
    real = ControlPipeline.tick
    calls = {"n": 0}

    def tick(self: ControlPipeline, t: float, frames, stamp: float | None = None) -> Tick:
        calls["n"] += 1
        if calls["n"] == at:
            action()
        return real(self, t, frames, stamp)

    monkeypatch.setattr(ControlPipeline, "tick", tick)


def _nonzero(writes: list) -> list:
    return [w for w in writes if any(w[2])]


# ---------------------------------------------------------------------------- signals
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_stop_signal_vents_keeps_the_log_and_says_so(sig: signal.Signals, server:
                                                        TerminalServer, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """The signal arrives in tick 20: that tick completes (nothing is cut mid-request), the
    next stops; the terminal ends vented, the log file has the 20 ticks, one line names the
    signal."""
    _on_tick(monkeypatch, 20, lambda: os.kill(os.getpid(), sig))
    path = tmp_path / "run.log"
    with pytest.raises(SignalStop, match=rf"^stopped: {sig.name} received at t = .*; valves "
                       r"vented$") as info:
        run_hardware(parse_config(_modbus_raw(server.port)), duration=5.0, log_path=path)
    assert info.value.signum == sig and "\n" not in str(info.value)
    log = HardwareLog.load(path)
    assert log.t.size == 20 and log.stop_reason.startswith(f"{sig.name} received")
    assert "incomplete" not in log.meta
    assert [w[2] for w in server.writes[:20]] == np.rint(log.pressures * 1000).astype(int).tolist()
    assert server.writes[20:] == [(16, 0, [0] * 12)]  # the one vent, nothing after
    assert signal.getsignal(sig) is not None  # the previous handler is back


def test_signals_during_the_cleanup_do_not_cut_it(server: TerminalServer, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """SIGINT, then a second SIGINT and a SIGTERM while venting: the vent and the log are
    completed all the same; the first signal is the one reported."""
    _on_tick(monkeypatch, 10, lambda: os.kill(os.getpid(), signal.SIGINT))
    real_vent = ModbusValves.vent

    def vent(self: ModbusValves) -> None:
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)  # let them arrive mid-cleanup
        real_vent(self)

    monkeypatch.setattr(ModbusValves, "vent", vent)
    path = tmp_path / "run.log"
    lines: list[str] = []
    with pytest.raises(SignalStop, match=r"^stopped: SIGINT received") as info:
        main_run(_write_config(tmp_path, _modbus_raw(server.port)), log_path=path,
                 out=lines.append)
    assert info.value.signum == signal.SIGINT
    assert server.writes[-1] == (16, 0, [0] * 12) and len(server.writes) == 10 + 1
    assert HardwareLog.load(path).t.size == 10
    assert any(line.startswith("partial log written to") for line in lines)


def test_a_dead_terminal_after_sighup_costs_no_log(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """After SIGHUP the terminal (stdout) may be gone: printing fails, the log is written and
    the stop reported all the same."""
    _on_tick(monkeypatch, 30, lambda: os.kill(os.getpid(), signal.SIGHUP))
    raw = _dry()
    state = {"hup": False}

    def out(text: str) -> None:
        if state["hup"]:
            raise OSError(5, "Input/output error")
        state["hup"] = True  # the first line (what runs) got through

    with pytest.raises(SignalStop, match=r"^stopped: SIGHUP received"):
        main_run(_write_config(tmp_path, raw), dry_run=True, log_path=tmp_path / "r.log",
                 realtime=False, csv_path=tmp_path / "d.csv", out=out)
    assert HardwareLog.load(tmp_path / "r.log").t.size == 30


def _dry() -> dict:
    return copy.deepcopy(tomllib.loads((EXAMPLES / "dry_run.toml").read_text()))


def test_one_signal_scope_handed_down(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The caller's scope is the run's: a SIGTERM in tick 15 of run_hardware(stop=...) is on
    the caller's request, the run stops on it, and the caller's handlers stay until its own
    exit; a second scope inside the first is refused (it would shadow the caller's)."""
    _on_tick(monkeypatch, 15, lambda: os.kill(os.getpid(), signal.SIGTERM))
    before = signal.getsignal(signal.SIGTERM)
    with deferred_signals() as stop:
        mine = signal.getsignal(signal.SIGTERM)
        with pytest.raises(SignalStop, match=r"^stopped: SIGTERM received") as info:
            run_hardware(parse_config(_dry()), dry_run=True, duration=1.0, realtime=False,
                         stop=stop)
        assert stop.signum == signal.SIGTERM and info.value.log.t.size == 15
        assert signal.getsignal(signal.SIGTERM) == mine  # still the caller's
        with pytest.raises(RuntimeError, match=r"inside another: pass the outer StopRequest"), \
                deferred_signals():
            pass
    assert signal.getsignal(signal.SIGTERM) == before


def _write_config(tmp_path: Path, raw: dict) -> Path:
    import json

    def toml_value(v: object) -> str:
        return json.dumps(v) if not isinstance(v, bool) else ("true" if v else "false")

    lines = []
    for section, table in raw.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in table.items()]
    path = tmp_path / "config.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


# ----------------------------------------------------------------------- deadline watchdog
class SlowValves(SimulatedValves):
    """Simulated valves whose writes take ``delay`` [s] (a slow terminal)."""

    delay = 0.0

    def _write(self, pressures_bar: np.ndarray) -> None:
        if self.delay and pressures_bar.any():
            time.sleep(self.delay)
        super()._write(pressures_bar)


def test_a_terminal_slower_than_the_period_stops_after_max_misses() -> None:
    """Every write takes 15 ms at 100 Hz: each tick misses its deadline, the tenth
    consecutive miss stops the loop (not a 66 Hz run reported as fine)."""
    plant, arm, pipe, layout, _, _ = _paper()
    valves = SlowValves(plant, layout)
    valves.delay = 0.015
    with pytest.raises(SafetyStop, match=r"^watchdog: deadline: 10 consecutive deadline misses "
                       r"\(max_misses 10\): the loop cannot hold 100 Hz") as info:
        run_loop(pipe, layout, valves, PlantFrames(plant), world=valves, rate_hz=100,
                 duration=5.0, limits=Limits(max_period=1.0))  # only max_misses decides
    log = info.value.log
    assert log.missed[-10:].all() and log.t.size < 40
    np.testing.assert_array_equal(valves.last_sent, 0.0)


class BlockingFrames(FrameSource):
    """A simulated rig whose ``read()`` blocks ``delay`` [s] at read number ``at``."""

    def __init__(self, inner: FrameSource, at: int, delay: float) -> None:
        self.inner, self.at, self.delay, self.k = inner, at, delay, 0

    def read(self) -> tuple[float, list[np.ndarray]]:
        self.k += 1
        if self.k == self.at:
            time.sleep(self.delay)
        return self.inner.read()


@pytest.mark.parametrize("delay, limits, match", [
    (0.07, Limits(max_period=1.0, max_call_time=0.05),
     r"^watchdog: deadline: frames\.read\(\) took \d+\.\d ms \(max_call_time 50 ms\)"),
    (30.0, Limits(max_period=0.3),
     r"^watchdog: deadline: frames\.read\(\) did not return within max_period 300 ms"),
])
def test_a_blocking_frame_read_stops_the_loop(delay: float, limits: Limits, match: str) -> None:
    """At 100 Hz: a read of 70 ms is over a 50 ms call budget; a read that would block 30 s
    is interrupted by the deadline timer at max_period (limits wide enough that a hiccup of
    this shared machine does not decide first)."""
    plant, arm, pipe, layout, valves, rig = _paper()
    t0 = time.perf_counter()
    with pytest.raises(SafetyStop, match=match) as info:
        run_loop(pipe, layout, valves, BlockingFrames(rig, 20, delay), world=valves,
                 rate_hz=100, duration=5.0, limits=limits)
    assert time.perf_counter() - t0 < 0.2 + 0.3 + MARGIN  # 19 ticks + the block, not 30 s
    # (the time it takes: scripts/fault_campaign.py; here only that it is not the block)
    assert info.value.log.t.size == 19
    np.testing.assert_array_equal(valves.last_sent, 0.0)


def test_a_frozen_process_stops_the_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    """Frozen 0.6 s between two ticks (SIGSTOP, a swap storm): the next tick sees the gap."""
    plant, arm, pipe, layout, valves, rig = _paper()
    real = loop_module.wait_until
    calls = {"n": 0}

    def wait_until(deadline: float, spin: float) -> None:
        calls["n"] += 1
        if calls["n"] == 20:
            time.sleep(0.6)
        real(deadline, spin)

    monkeypatch.setattr(loop_module, "wait_until", wait_until)
    with pytest.raises(SafetyStop, match=r"^watchdog: deadline: \d+\.\d ms since the last tick "
                       r"\(max_period 300 ms\): process frozen or overloaded") as info:
        run_loop(pipe, layout, valves, rig, world=valves, rate_hz=100, duration=5.0,
                 limits=Limits(max_period=0.3))
    assert info.value.log.t.size == 19


def test_deadline_defaults_follow_the_rate() -> None:
    assert Limits().resolved(100.0) == Limits(max_period=0.1, max_misses=10, max_call_time=0.1)
    assert Limits().resolved(1000.0) == Limits(max_period=0.05, max_misses=100,
                                               max_call_time=0.05)
    cfg = parse_config(tomllib.loads((EXAMPLES / "modbus.toml").read_text()))
    assert (cfg.loop.max_period, cfg.loop.max_misses, cfg.loop.max_call_time) == (0.1, 10, 0.1)


# ---------------------------------------------------------------- the terminal: owners
def test_a_second_loop_on_a_terminal_refuses_before_writing(server: TerminalServer) -> None:
    with ModbusValves("127.0.0.1", server.port, n_chambers=12, timeout=TIMEOUT) as owner:
        owner.send(np.full(12, 0.1))
        with pytest.raises(HardwareError, match=r"is in use by another pcc-pin process"):
            run_hardware(parse_config(_modbus_raw(server.port)), duration=1.0)
        assert server.writes == [(16, 0, [100] * 12)]  # only the owner's


def test_a_foreign_writer_mid_run_stops_and_vents(server: TerminalServer) -> None:
    """Another client (on another machine: the lock cannot see it) writes 1.5 bar into
    chamber 4 every 4 ms from 0.3 s on: a read-back (every 5th command) sees it within a few;
    the loop stops and vents, and the intruder is told to stop."""
    from pymodbus.client import ModbusTcpClient

    done = threading.Event()

    def intrude() -> None:
        other = ModbusTcpClient("127.0.0.1", port=server.port, timeout=TIMEOUT)
        other.connect()
        while not done.wait(0.004):
            other.write_register(4, 1500)
        other.close()

    timer = threading.Timer(0.3, intrude)
    timer.start()
    try:
        with pytest.raises(SafetyStop, match=r"^watchdog: hardware error: .*another client is "
                           r"writing to the terminal: register 4 holds 1\.5 bar") as info:
            run_hardware(parse_config(_modbus_raw(server.port, read_back_every=5)),
                         duration=5.0)
    finally:
        done.set()
        timer.cancel()
        timer.join()  # the intruder closes its connection while the terminal still serves
    assert info.value.log.t.size < 0.3 * 100 + 5 * 4  # within a few read-backs of 0.3 s
    # vented: the loop's last command (fc 16) is the vent, whatever the intruder (fc 6) wrote
    # after it before it was told to stop
    assert [w for w in server.writes if w[0] == 16][-1] == (16, 0, [0] * 12)


def test_the_terminal_watchdog_is_armed_before_the_first_command(server: TerminalServer
                                                                 ) -> None:
    raw = _modbus_raw(server.port, watchdog_writes=[[40, 100], [41, 1]], heartbeat_register=42)
    log = run_hardware(parse_config(raw), duration=0.1)
    assert server.writes[:2] == [(6, 40, [100]), (6, 41, [1])]
    valves = [w for w in server.writes[2:] if w[1] == 0]
    beats = [w[2][0] for w in server.writes[2:] if w[1] == 42]
    assert len(valves) == log.t.size + 1 and beats == list(range(1, log.t.size + 2))


# ------------------------------------------------------------------------ plausibility
class EditedFrames(FrameSource):
    """A simulated rig whose frames are edited by ``edit(F)`` from read number ``at`` on."""

    def __init__(self, inner: FrameSource, at: int, edit) -> None:
        self.inner, self.at, self.edit, self.k = inner, at, edit, 0

    def read(self) -> tuple[float, list[np.ndarray]]:
        self.k += 1
        stamp, fr = self.inner.read()
        F = np.array(fr)
        if self.k >= self.at:
            self.edit(F)
        return stamp, list(F)


def _sheared(F: np.ndarray) -> None:
    F[2, 0, 1] += 0.3


def _millimetres(F: np.ndarray) -> None:
    F[:, :3, 3] *= 1000.0


def _offset(F: np.ndarray) -> None:
    F[:, 0, 3] += 0.5


@pytest.mark.parametrize("at, edit, match", [
    (1, _millimetres, r"implausible frames at the start \(nothing commanded\): segment 1's "
     r"chord .* is 1000 times its arc 0\.11 m: millimetres\? \(set frames\.units = 'mm'\)"),
    (1, _offset, r"implausible frames at the start \(nothing commanded\): S_0 is 0\.5 m and "
     r"0 deg from arm\.base"),
    (40, _sheared, r"implausible frames mid-run: S_2's rotation is not a rotation"),
])
def test_implausible_frames_stop_before_they_drive_the_valves(at: int, edit, match: str) -> None:
    plant, arm, pipe, layout, valves, rig = _paper()
    sent: list[np.ndarray] = []
    real = valves.send
    valves.send = lambda p: (sent.append(np.array(p)), real(p))  # type: ignore[method-assign]
    with pytest.raises(SafetyStop, match=r"^watchdog: " + match):
        run_loop(pipe, layout, valves, EditedFrames(rig, at, edit), world=valves, rate_hz=1000,
                 duration=1.0, realtime=False, plausible=FrameCheck(arm.base, arm.lengths))
    assert len(sent) == at - 1  # nothing sent from the first bad sample on
    np.testing.assert_array_equal(valves.last_sent, 0.0)


def test_a_base_within_tolerance_is_re_anchored() -> None:
    """Motion capture sees the base 4 mm and 2 deg off: accepted, and the loop runs on the
    configured base (the configuration, relative transforms, unchanged)."""
    plant, arm, pipe, layout, valves, rig = _paper()
    c, s = np.cos(np.radians(2)), np.sin(np.radians(2))
    shift = np.array([[c, -s, 0, 0.004], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def moved(F: np.ndarray) -> None:
        F[:] = shift @ F

    log = run_loop(pipe, layout, valves, EditedFrames(rig, 1, moved), world=valves,
                   rate_hz=1000, duration=0.3, realtime=False,
                   plausible=FrameCheck(arm.base, arm.lengths))
    _, _, pipe2, layout2, valves2, rig2 = _paper()  # the same run, seen exactly
    ref = run_loop(pipe2, layout2, valves2, rig2, world=valves2, rate_hz=1000, duration=0.3,
                   realtime=False)
    np.testing.assert_allclose(log.q, ref.q, atol=1e-9)
    np.testing.assert_allclose(log.tip, ref.tip, atol=1e-9)


# ---------------------------------------------------------------------- the loop clock
def test_mocap_slower_than_the_loop_does_not_spike_the_velocity() -> None:
    """The hardware loop at 1 kHz on a motion capture at 100 Hz (each sample read ten times):
    the estimator differentiates on the frames' stamps, so the logged rates follow the
    plant's (filtered), instead of a tenfold spike every tenth tick."""
    plant, arm, _, layout, valves, rig = _paper("theta_xy")
    q_goal = np.array([0.3, 0.0, 0.0, 0.3, -0.2, 0.1])
    pipe = ControlPipeline(arm, lambda t: (q_goal, np.zeros(6), np.zeros(6)),
                           estimator=ConfigurationEstimator(3, "theta_xy", cutoff_hz=50.0))
    true_v: list[np.ndarray] = []

    class Mocap100Hz(FrameSource):
        k = 0
        sample: tuple[float, list[np.ndarray]] | None = None

        def read(self) -> tuple[float, list[np.ndarray]]:
            if self.k % 10 == 0:
                self.sample = rig.read()
            self.k += 1
            assert self.sample is not None
            return self.sample

    class Watched:  # the simulated world, its true rates noted at each step
        def step(self, dt: float) -> None:
            true_v.append(plant.v.copy())
            valves.step(dt)

    log = run_loop(pipe, layout, valves, Mocap100Hz(), world=Watched(), rate_hz=1000,
                   duration=1.5, realtime=False, limits=Limits(max_slew=1e4))
    v = np.array(true_v)
    peak_true = np.abs(v[200:]).max()
    assert peak_true > 0.05  # the arm moves
    assert np.abs(log.dq[200:]).max() < 1.5 * peak_true  # no tenfold spikes
    # and the logged rates track the true ones (a 50 Hz filter and a 10 ms sample: lags)
    assert np.sqrt(np.mean((log.dq[200:] - v[200:]) ** 2)) < 0.3 * peak_true


# --------------------------------------------------------------------- checked up front
def test_nothing_is_sent_when_a_check_up_front_fails(server: TerminalServer,
                                                     tmp_path: Path) -> None:
    cfg = parse_config(_modbus_raw(server.port))
    for kwargs, error, match in (
            ({"duration": 1e7}, ConfigError, r"^duration \(--duration\): expected a number"),
            ({"duration": float("nan")}, ConfigError, r"^duration \(--duration\)"),
            ({"log_path": tmp_path / "no" / "x.log"}, InputError, r"^log_path \(--log\)"),
            ({"duration": 86400.0}, ConfigError, r"^duration: 86400 s at 100 Hz keeps")):
        with pytest.raises(error, match=match):
            run_hardware(cfg, **kwargs)
    assert server.writes == []
