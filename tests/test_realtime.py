"""The hardware loop's real-time option: SCHED_FIFO, one core, locked memory, no collector.

Where permitted (root here and in CI) the loop's thread is seen, from inside a tick, to run
under SCHED_FIFO at the stated priority on one core with its memory locked
(``/proc/self/status``: ``VmLck``) and the collector off, and everything is as before after
the run. Where not (a refused ``sched_setscheduler`` simulated), ``realtime=True`` says so in
one line and runs as an ordinary process; ``"required"`` refuses before any command is sent.
"""

from __future__ import annotations

import ctypes
import errno
import gc
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from pcc_pin.cli import main
from pcc_pin.control.pipeline import ControlPipeline, Tick
from pcc_pin.control.trajectories import posture_reference
from pcc_pin.errors import ConfigError
from pcc_pin.hardware import realtime as rt
from pcc_pin.hardware.config import parse_config
from pcc_pin.hardware.frames import PlantFrames
from pcc_pin.hardware.loop import run_loop
from pcc_pin.hardware.realtime import RealtimeError, realtime_scheduling
from pcc_pin.hardware.valves import ChamberLayout, SimulatedValves
from pcc_pin.hardware.watchdog import Limits
from pcc_pin.model.arm import SoftArm
from pcc_pin.sim import PCCPlant

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _locked_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmLck:"):
            return int(line.split()[1])
    raise AssertionError("no VmLck in /proc/self/status")


def _state() -> tuple:
    return (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority,
            os.sched_getaffinity(0), gc.isenabled(), gc.get_freeze_count(), _locked_kb())


def _permitted() -> bool:
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except OSError:
        return False
    os.sched_setscheduler(0, policy, param)
    return True


class Watched:
    """A pipeline that notes, at each tick, the scheduling its thread runs under."""

    def __init__(self, inner: ControlPipeline) -> None:
        self.inner, self.arm, self.seen = inner, inner.arm, []

    def tick(self, t: float, frames: Sequence[np.ndarray], stamp: float | None = None) -> Tick:
        self.seen.append((os.sched_getscheduler(0), os.sched_getparam(0).sched_priority,
                          frozenset(os.sched_getaffinity(0)), gc.isenabled(), _locked_kb()))
        return self.inner.tick(t, frames, stamp)


def _rig():
    plant = PCCPlant(SoftArm(3, 0.11, 0.15, 0.626, 0.029), max_step=1e-3)
    arm = SoftArm(3, 0.11, 0.15, 0.626, 0.029, base=plant.base)
    layout = ChamberLayout(3, alpha=0.4)
    valves = SimulatedValves(plant, layout)
    sent: list[np.ndarray] = []
    real_send = valves.send
    valves.send = lambda p: (sent.append(np.array(p)), real_send(p))  # type: ignore[method-assign]
    pipe = Watched(ControlPipeline(arm, lambda t: posture_reference(t, 3), rate_hz=200))
    return pipe, layout, valves, PlantFrames(plant), sent


def _run(realtime: bool | str, say=None, **kw):
    pipe, layout, valves, frames, sent = _rig()
    log = run_loop(pipe, layout, valves, frames, world=valves, rate_hz=200, duration=0.1,
                   realtime=realtime,
                   limits=Limits(max_period=1.0, max_misses=1000), say=say, **kw)
    return pipe, log, sent


@pytest.mark.skipif(not _permitted(), reason="SCHED_FIFO not permitted here")
def test_where_permitted_the_loop_runs_fifo_pinned_locked_without_gc() -> None:
    before = _state()
    assert before[0] != os.SCHED_FIFO and before[3] and before[5] == 0
    lines: list[str] = []
    core = sorted(os.sched_getaffinity(0))[0]  # not the default (the last): the key is used
    pipe, log, sent = _run(True, lines.append, priority=7, cpu=core)
    assert lines == [f"real time: SCHED_FIFO priority 7, CPU {core}, memory locked, gc frozen "
                     "and off"]
    assert log.meta["scheduling"] == lines[0] and len(sent) == log.t.size > 0
    assert all(s == (os.SCHED_FIFO, 7, frozenset({core}), False, s[4]) and s[4] > 0
               for s in pipe.seen)
    assert _state() == before  # policy, priority, cores, gc, freeze count, no locked memory


def test_where_refused_one_line_and_an_ordinary_run(monkeypatch) -> None:
    def refuse(*args: object) -> None:
        raise PermissionError(errno.EPERM, os.strerror(errno.EPERM))

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    before = _state()
    lines: list[str] = []
    pipe, log, sent = _run(True, lines.append)
    assert len(lines) == 1 and "\n" not in lines[0]
    assert lines[0].startswith("real time not permitted (SCHED_FIFO priority 49: Operation "
                               "not permitted): running as an ordinary process")
    assert {s[0] for s in pipe.seen} == {before[0]} and len(sent) == log.t.size > 0
    assert log.t.size + log.skipped == 20  # a loaded machine skips deadlines
    assert _state() == before
    lines.clear()
    pipe, log, sent = _run(True, lines.append, priority=0)  # nothing asked: no refusal
    assert lines == ["real time not asked (realtime_priority = 0): running as an ordinary "
                     "process"] and log.t.size > 0
    with pytest.warns(RuntimeWarning, match=r"^real time not permitted"):  # no say: a warning
        _run(True)


def test_required_refuses_before_any_command(monkeypatch) -> None:
    monkeypatch.setattr(os, "sched_setscheduler",
                        lambda *a: (_ for _ in ()).throw(PermissionError(errno.EPERM, "no")))
    before = _state()
    pipe, layout, valves, frames, sent = _rig()
    with pytest.raises(RealtimeError, match=r"^realtime = 'required': SCHED_FIFO priority 49 "
                       r"refused \(Operation not permitted\): nothing sent"):
        run_loop(pipe, layout, valves, frames, world=valves, rate_hz=200, duration=0.1,
                 realtime="required")
    assert sent == [] and pipe.seen == [] and _state() == before


@pytest.mark.skipif(not _permitted(), reason="SCHED_FIFO not permitted here")
def test_required_undoes_what_was_granted_when_a_later_step_is_refused(monkeypatch) -> None:
    class NoLock:
        def mlockall(self, flags: int) -> int:
            ctypes.set_errno(errno.ENOMEM)
            return -1

    monkeypatch.setattr(rt, "_libc", NoLock)
    before = _state()
    with pytest.raises(RealtimeError, match=r"memory locked refused \(Cannot allocate memory"), \
            realtime_scheduling("required"):
        pass
    assert _state() == before  # the FIFO policy and the core granted first are undone
    with realtime_scheduling(True) as got:
        assert os.sched_getscheduler(0) == os.SCHED_FIFO
    assert got.refused == [("memory locked", "Cannot allocate memory")]
    assert _state() == before


def test_bad_priority_core_and_mode_are_refused_up_front() -> None:
    with pytest.raises(Exception, match=r"^realtime_priority: expected an integer in \[0, 99\]"):
        realtime_scheduling(True, priority=-1).__enter__()
    with pytest.raises(Exception, match=r"^realtime_cpu: expected one of the allowed cores"):
        realtime_scheduling(True, cpu=4095).__enter__()
    with pytest.raises(Exception, match=r"^realtime must be True, False or 'required'"):
        _run("yes")


def test_config_keys_and_cli(monkeypatch, tmp_path: Path, capsys) -> None:
    import tomllib

    raw = tomllib.loads((EXAMPLES / "dry_run.toml").read_text())
    raw["loop"].update(realtime="required", realtime_priority=80, realtime_cpu=0)
    lc = parse_config(raw).loop
    assert (lc.realtime, lc.realtime_priority, lc.realtime_cpu) == ("required", 80, 0)
    raw["loop"]["realtime"] = "yes"
    with pytest.raises(ConfigError, match=r"^loop\.realtime: expected true, false or "
                       r"'required', got 'yes'$"):
        parse_config(raw)
    # the CLI: --realtime overrides a config's realtime = false (then one line says what was
    # granted); without it that config runs as fast as possible, and says nothing of it
    text = (EXAMPLES / "dry_run.toml").read_text()
    assert "realtime = true " in text
    fast = tmp_path / "fast.toml"
    fast.write_text(text.replace("realtime = true ", "realtime = false "))
    for flag, said in (([], False), (["--realtime"], True)):
        assert main(["run", str(fast), "--dry-run", "--duration", "0.05", *flag]) == 0
        out = capsys.readouterr().out
        assert any(line.startswith("real time") for line in out.splitlines()) == said
        assert ("as fast as possible" in out) != said
    # a refusal with --realtime-required is one line and a non-zero exit, no log
    monkeypatch.setattr(os, "sched_setscheduler",
                        lambda *a: (_ for _ in ()).throw(PermissionError(errno.EPERM, "no")))
    log = tmp_path / "run.log"
    code = main(["run", str(EXAMPLES / "dry_run.toml"), "--dry-run", "--duration", "0.05",
                 "--realtime-required", "--log", str(log)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code != 0 and len(err) == 1 and "realtime = 'required'" in err[0]
    assert not log.exists()
