"""Fault campaign: ``pcc-pin`` in its own process against a pymodbus terminal in another.

Every fault runs a fresh terminal (``tests/modbus_server.py``, which appends every write it
receives to a JSON-lines file: the independent witness) and one ``pcc-pin`` command, does
something bad to either (a signal, a stall, a slow or dead terminal, a second owner, a foreign
writer, implausible frames, a bad command line or configuration) and checks what every fault
must end in:

* vented: the terminal's last value for every valve register is 0 (or nothing was written);
* nothing above ``p_max`` ever reached the terminal (and nothing at all, for the faults that
  must be refused before the first command);
* the log kept (for runs with ``--log``): ``HardwareLog.load`` reads it, with ticks;
* one line on stderr (``pcc-pin: error: ...``, matching the fault's pattern); no traceback,
  no third-party log line;
* a non-zero exit status (128 + n for a signal n).

Usage: ``python scripts/fault_campaign.py [--quick] [--repeat N] [--only NAME,...]``
prints one row per fault and the table of faults tried / survived; ``--measure`` adds the
figures of the closing note (stop latency on a stalled terminal, ticks lost to SIGKILL,
the Dynamixel guardian's relax after a SIGKILL, resident memory of a long streamed run).
``tests/test_fault_campaign.py`` runs the ``quick`` faults once each.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SERVER = ROOT / "tests" / "modbus_server.py"
P_MAX_COUNTS = 2000  # p_max = 2 bar at 1000 counts/bar (examples/modbus.toml)
TIMEOUT = 0.2  # [s] the Modbus timeout of the runs here


# ------------------------------------------------------------------------------ pieces
class Terminal:
    """The terminal process; :meth:`writes` reads its write log."""

    def __init__(self, folder: Path, *args: str) -> None:
        self.log = folder / "terminal.jsonl"
        self.proc = subprocess.Popen([sys.executable, str(SERVER), "--writes", str(self.log),
                                      *args], stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline() if self.proc.stdout else ""
        if not line.startswith("port "):
            self.proc.kill()
            raise RuntimeError(f"the terminal did not start: {line!r}")
        self.port = int(line.split()[1])

    def entries(self) -> list[dict]:
        if not self.log.exists():
            return []
        out = []
        for line in self.log.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:  # a line being written
                pass
        return out

    def writes(self) -> list[dict]:
        return [e for e in self.entries() if "fc" in e]

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGCONT)
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def valve_state(writes: list[dict], n: int = 12) -> list[int]:
    """The valve registers 0..n-1 after ``writes`` (from 0)."""
    state = [0] * n
    for w in writes:
        for k, v in enumerate(w["values"]):
            if 0 <= w["addr"] + k < n:
                state[w["addr"] + k] = v
    return state


def valve_values(writes: list[dict], n: int = 12) -> list[int]:
    """Every value written to a valve register."""
    return [v for w in writes for k, v in enumerate(w["values"]) if 0 <= w["addr"] + k < n]


def write_config(folder: Path, port: int, *, loop: dict | None = None,
                 backend: dict | None = None, frames: dict | None = None,
                 extra: str = "", strict: bool = False) -> Path:
    """examples/modbus.toml with the terminal's port, a short timeout and edits. Unless
    ``strict`` (the deadline faults: the example's defaults), ``loop.max_period = 0.5`` and
    ``loop.max_misses = 1000``: the machine running the campaign may be shared, and a 100 ms
    hiccup must not decide a fault about something else."""
    text = (ROOT / "examples" / "modbus.toml").read_text()
    text = text.replace("port = 5020", f"port = {port}").replace("timeout = 0.2",
                                                                  f"timeout = {TIMEOUT}")
    sections = _split(text)
    if not strict:
        sections["loop"].update(max_period=0.5, max_misses=1000)
    for name, edits in (("loop", loop), ("backend", backend), ("frames", frames)):
        if edits is not None:
            if name == "frames":
                sections[name] = {}
            sections[name].update(edits)
    path = folder / "config.toml"
    path.write_text(_join(sections) + extra)
    return path


def _split(text: str) -> dict[str, dict[str, Any]]:
    import tomllib

    return tomllib.loads(text)


def _join(sections: dict[str, dict[str, Any]]) -> str:
    out = []
    for name, table in sections.items():
        out.append(f"[{name}]")
        for k, v in table.items():
            out.append(f"{k} = {_toml(v)}")
    return "\n".join(out) + "\n"


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return repr(v)


def record_hanging(path: Path, n: int = 2000, *, scale: float = 1.0,
                   edit: Callable[[Any, int], None] | None = None) -> None:
    """A recording of the paper's arm hanging straight at rest, 100 Hz, ``n`` samples;
    translations x ``scale``; ``edit(F, k)`` may spoil sample k."""
    import numpy as np

    from pcc_pin.hardware.frames import record_frames
    from pcc_pin.model.presets import hanging_base, load_arm

    arm = load_arm("katzschmann2019", base=hanging_base())
    F0 = np.array(arm.frames(np.zeros(arm.nq)))
    F0[:, :3, 3] *= scale
    frames = np.tile(F0, (n, 1, 1, 1))
    if edit is not None:
        for k in range(n):
            edit(frames[k], k)
    record_frames(path, 0.01 * np.arange(n), frames)


# ------------------------------------------------------------------------------- a fault
@dataclass
class Outcome:
    """What a fault ended in, and what went wrong (``problems``; empty: survived)."""

    name: str
    status: int | None
    stderr: str
    ticks: int | None
    writes: int
    peak: int
    vented: bool
    seconds: float
    problems: list[str] = field(default_factory=list)
    extra: dict[str, float] = field(default_factory=dict)


@dataclass
class Fault:
    """One fault: how to provoke it and what its one stderr line must say.

    ``setup(folder, terminal) -> argv`` (after ``pcc-pin``); ``act(proc, terminal, t0)`` runs
    in a thread while the command runs (``t0``: its start); ``expect``: the stderr pattern;
    ``nothing_sent``: refused before the first command; ``log``: a --log FILE must be kept;
    ``vented``: the terminal must end vented (not for a terminal that stopped answering:
    nothing but its own watchdog can vent it; the line must then say VENTING FAILED);
    ``one_line``: the stderr contract (not for SIGKILL: the process has no last word).
    """

    name: str
    setup: Callable[[Path, Terminal], list[str]]
    expect: str
    act: Callable[[subprocess.Popen, Terminal, float], None] | None = None
    terminal_args: tuple[str, ...] = ()
    nothing_sent: bool = False
    log: bool = True
    quick: bool = True
    status: int | None = None  # a specific exit status (e.g. 143 for SIGTERM)
    check: Callable[[Outcome, Path, Terminal], None] | None = None
    timeout: float = 30.0
    vented: bool = True
    one_line: bool = True


def _after(seconds: float, fn: Callable[[subprocess.Popen, Terminal], None]
           ) -> Callable[[subprocess.Popen, Terminal, float], None]:
    def act(proc: subprocess.Popen, term: Terminal, t0: float) -> None:
        time.sleep(max(0.0, t0 + seconds - time.monotonic()))
        if proc.poll() is None:
            fn(proc, term)
    return act


def _when_running(fn: Callable[[subprocess.Popen, Terminal], None], after: float = 0.3
                  ) -> Callable[[subprocess.Popen, Terminal, float], None]:
    """Run ``fn`` ``after`` seconds after the terminal saw its first write (the loop runs)."""
    def act(proc: subprocess.Popen, term: Terminal, t0: float) -> None:
        while proc.poll() is None and not term.writes():
            time.sleep(0.01)
        time.sleep(after)
        if proc.poll() is None:
            fn(proc, term)
    return act


def run_fault(fault: Fault, folder: Path) -> Outcome:
    """Run one fault in ``folder``; return its outcome with the problems found."""
    term = Terminal(folder, *fault.terminal_args)
    try:
        argv = fault.setup(folder, term)
        log_path = folder / "run.log"
        if fault.log and "--log" not in argv and argv[0] == "run":
            argv = [*argv, "--log", str(log_path)]
        env = {**os.environ, "PCC_PIN_LOCK_DIR": str(folder.parent)}
        t0 = time.monotonic()
        proc = subprocess.Popen([sys.executable, "-m", "pcc_pin.cli", *argv], cwd=folder,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=env)
        extra: dict[str, float] = {}
        actor = None
        if fault.act is not None:
            actor = threading.Thread(target=fault.act, args=(proc, term, t0), daemon=True)
            actor.start()
        try:
            _, stderr = proc.communicate(timeout=fault.timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, stderr = proc.communicate()
            stderr += f"\n(killed after {fault.timeout} s)"
        seconds = time.monotonic() - t0
        if actor is not None:
            actor.join(5)
        for other in getattr(term, "others", []):  # other clients of this terminal
            other.wait(30)
        time.sleep(0.2)  # the terminal's last lines (its watchdog: 100 ms)
        entries = term.entries()
    finally:
        term.stop()
    writes = [e for e in entries if "fc" in e]
    ticks = None
    if fault.log and log_path.exists():
        from pcc_pin.hardware.log import HardwareLog

        try:
            ticks = int(HardwareLog.load(log_path).t.size)
        except Exception as exc:  # noqa: BLE001 - reported as a problem
            ticks = -1
            extra["log_error"] = 1.0
            stderr += f"\n(log unreadable: {exc})"
    values = valve_values(writes)
    # the terminal's own watchdog zeroes every valve: part of its final state
    state = valve_state([e if "fc" in e else {"addr": 0, "values": [0] * 12} for e in entries
                         if "fc" in e or e.get("event") == "watchdog"])
    extra["t0"] = t0
    out = Outcome(fault.name, proc.returncode, stderr, ticks, len(writes),
                  max(values, default=0), state == [0] * 12, seconds, extra=extra)
    _judge(fault, out)
    if fault.check is not None:
        try:
            fault.check(out, folder, term)
        except AssertionError as exc:
            out.problems.append(str(exc) or "check failed")
    return out


def _judge(fault: Fault, out: Outcome) -> None:
    p = out.problems
    if out.status in (None, 0):
        p.append(f"exit status {out.status}")
    if fault.status is not None and out.status != fault.status:
        p.append(f"exit status {out.status}, expected {fault.status}")
    lines = out.stderr.strip().splitlines()
    if fault.one_line and len(lines) != 1:
        p.append(f"{len(lines)} lines on stderr: {lines[:3]}")
    elif fault.one_line and not re.match(r"pcc-pin: error: " + fault.expect, lines[0]):
        p.append(f"stderr {lines[0]!r} does not match {fault.expect!r}")
    if fault.vented and not out.vented:
        p.append("the terminal did not end vented")
    if out.peak > P_MAX_COUNTS:
        p.append(f"{out.peak} counts (> p_max) reached the terminal")
    if fault.nothing_sent and out.writes:
        p.append(f"{out.writes} writes reached the terminal, expected none")
    if fault.log and not fault.nothing_sent and (out.ticks is None or out.ticks <= 0):
        p.append(f"log not kept (ticks {out.ticks})")


# ------------------------------------------------------------------------------- faults
def _run(folder: Path, term: Terminal, *extra: str, duration: float = 5.0, **cfg: Any
         ) -> list[str]:
    """``pcc-pin run`` of :func:`write_config` (``cfg``: its keywords)."""
    return ["run", str(write_config(folder, term.port, **cfg)), "--duration", str(duration),
            *extra]


def _signal(sig: int) -> Callable[[subprocess.Popen, Terminal], None]:
    return lambda proc, term: proc.send_signal(sig)


def _burst(proc: subprocess.Popen, term: Terminal) -> None:
    """SIGINT, then SIGINT / SIGTERM / SIGHUP every 3 ms until the process is gone: they land
    in the tick, the vent, the log's closing, the summary and the interpreter's teardown."""
    proc.send_signal(signal.SIGINT)
    follow = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    k = 0
    while proc.poll() is None and k < 300:
        time.sleep(0.003)
        try:
            proc.send_signal(follow[k % 3])
        except ProcessLookupError:
            break
        k += 1


def _stall(proc: subprocess.Popen, term: Terminal) -> None:
    term.stalled_at = time.monotonic()  # type: ignore[attr-defined]
    term.proc.send_signal(signal.SIGSTOP)


def _kill_terminal(proc: subprocess.Popen, term: Terminal) -> None:
    term.proc.kill()


def _freeze(proc: subprocess.Popen, term: Terminal) -> None:
    proc.send_signal(signal.SIGSTOP)
    time.sleep(1.0)
    proc.send_signal(signal.SIGCONT)


def _second_loop(folder: Path, term: Terminal) -> list[str]:
    """Loop A runs (up to 60 s); 0.3 s after its first write, loop B (this fault's command)
    starts on the same terminal, and A is stopped by SIGINT once B has ended
    (:func:`_stop_first`), so the two overlap however slow B's start-up (imports, kernels from
    the cache) is on a loaded machine: with a fixed 8 s for A, B once started after A had ended
    and rightly owned the terminal."""
    first = folder / "a"
    first.mkdir()
    cfg = write_config(first, term.port)
    env = {**os.environ, "PCC_PIN_LOCK_DIR": str(folder.parent)}
    term.first = a = subprocess.Popen(  # type: ignore[attr-defined]
        [sys.executable, "-m", "pcc_pin.cli", "run", str(cfg), "--duration", "60", "--log",
         str(first / "a.log")], cwd=first, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        env=env)
    term.others = [a]  # type: ignore[attr-defined]
    while not term.writes() and a.poll() is None:
        time.sleep(0.01)
    time.sleep(0.3)
    return _run(folder, term, duration=2.0)


def _stop_first(proc: subprocess.Popen, term: Terminal, t0: float) -> None:
    """Once loop B has ended, whether loop A was still running then, and A stopped (SIGINT)."""
    proc.wait()
    a = term.first  # type: ignore[attr-defined]
    term.overlap = a.poll() is None  # type: ignore[attr-defined]
    if term.overlap:  # type: ignore[attr-defined]
        a.send_signal(signal.SIGINT)


def _check_second_loop(out: Outcome, folder: Path, term: Terminal) -> None:
    from pcc_pin.hardware.log import HardwareLog

    a = term.first  # type: ignore[attr-defined]
    a.wait(60)
    assert getattr(term, "overlap", False), "the first loop had ended before the second did"
    assert a.returncode == 128 + signal.SIGINT, \
        f"the first loop ended with {a.returncode}: {a.stderr.read()}"
    log = HardwareLog.load(folder / "a" / "a.log")
    # every write the terminal received is the first loop's: its ticks and its one vent
    assert out.writes == log.t.size + 1, f"{out.writes} writes, the first loop sent " \
                                         f"{log.t.size} + 1"


def _intruder(proc: subprocess.Popen, term: Terminal) -> None:
    from pymodbus.client import ModbusTcpClient

    other = ModbusTcpClient("127.0.0.1", port=term.port, timeout=TIMEOUT)
    other.connect()
    t_end = time.monotonic() + 2.0
    while proc.poll() is None and time.monotonic() < t_end:
        other.write_register(4, 1500)
        time.sleep(0.004)
    other.close()


def _loop_vented_last(out: Outcome, folder: Path, term: Terminal) -> None:
    """With a foreign writer still writing, the terminal's state is its business: the loop's
    own last command (the 12-register writes) must be the vent."""
    ours = [w for w in term.entries() if w.get("fc") == 16]
    assert ours and ours[-1]["values"] == [0] * 12, "the loop's last command was not a vent"


def _stop_latency(out: Outcome, folder: Path, term: Terminal) -> None:
    """The stalled terminal: the process exits within 2 x timeout + 50 ms of the stall, plus
    its own exit (log closed, summary printed, interpreter torn down: ~0.1 s here) and a
    margin for a loaded machine (5 s: 1.7 s seen with other sessions running; a loop that
    did not stop runs to the fault's 30 s), on this process's clock; the latency is printed."""
    stalled = getattr(term, "stalled_at", None)
    assert stalled is not None, "never stalled"
    latency = out.extra["t0"] + out.seconds - stalled
    out.extra["stop_latency"] = latency
    assert latency < 2 * TIMEOUT + 0.05 + 5.0, f"stopped {latency:.3f} s after the stall"


def _sigkill_log(out: Outcome, folder: Path, term: Terminal) -> None:
    """SIGKILL 1.5 s into the run: the log reads back to its last complete chunk (at most a
    chunk lost: 1 s, 100 rows at 100 Hz, + the one being written), and the terminal's own
    watchdog (armed by the run) vented."""
    commands = len([e for e in term.entries() if e.get("fc") == 16])
    assert out.ticks is not None and 0 < out.ticks, f"{out.ticks} ticks kept"
    assert commands - out.ticks <= 100 + 2, f"{commands} commands sent, {out.ticks} logged"
    events = [e for e in term.entries() if e.get("event") == "watchdog"]
    assert events, "the terminal's watchdog never fired"


def faults() -> list[Fault]:
    """Every fault of the campaign (``quick``: the subset the test module runs)."""
    deep = "x = " + "[" * 20000 + "]" * 20000 + "\n"
    return [
        # signals during run and valves check
        Fault("SIGTERM during run", lambda f, t: _run(f, t),
              r"stopped: SIGTERM received at t = .*; valves vented$",
              _when_running(_signal(signal.SIGTERM)), status=128 + signal.SIGTERM),
        Fault("SIGHUP during run", lambda f, t: _run(f, t),
              r"stopped: SIGHUP received .*valves vented$",
              _when_running(_signal(signal.SIGHUP)), status=128 + signal.SIGHUP),
        Fault("SIGINT during run", lambda f, t: _run(f, t),
              r"stopped: SIGINT received .*valves vented$",
              _when_running(_signal(signal.SIGINT)), status=128 + signal.SIGINT),
        Fault("SIGINT, then signals every 3 ms (cleanup)", lambda f, t: _run(f, t),
              r"stopped: SIGINT received .*valves vented$", _when_running(_burst),
              status=128 + signal.SIGINT),
        Fault("SIGTERM during valves check",
              lambda f, t: ["valves", "check", "--config", str(write_config(f, t.port))],
              r"SIGTERM received: valves check stopped at valve \d+; valves vented$",
              _when_running(_signal(signal.SIGTERM), 0.5), log=False,
              status=128 + signal.SIGTERM),
        Fault("SIGINT during valves check",
              lambda f, t: ["valves", "check", "--config", str(write_config(f, t.port))],
              r"SIGINT received: valves check stopped at valve \d+; valves vented$",
              _when_running(_signal(signal.SIGINT), 1.2), log=False, quick=False),
        # the terminal
        Fault("terminal answers in 150 ms", lambda f, t: _run(f, t, strict=True),
              r"watchdog: deadline: (valves\.send\(\) did not return within max_period 100 ms"
              r"|.*since the last tick)",
              terminal_args=("--delay", "0.15")),
        Fault("terminal answers in 20 ms (100 Hz loop)", lambda f, t: _run(f, t, strict=True),
              r"watchdog: deadline: (10 consecutive deadline misses|.*since the last tick)",
              quick=False,
              terminal_args=("--delay", "0.02")),
        Fault("terminal stalls (SIGSTOP)", lambda f, t: _run(f, t, strict=True),
              r"watchdog: .*(valves\.send\(\)|Modbus).*VENTING FAILED", _when_running(_stall),
              check=_stop_latency, vented=False),
        Fault("terminal dies (SIGKILL)", lambda f, t: _run(f, t),
              r"watchdog: hardware error: Modbus/TCP .*VENTING FAILED",
              _when_running(_kill_terminal), vented=False),
        Fault("second loop on the terminal", _second_loop,
              r"Modbus/TCP .* is in use by another pcc-pin process .*one owner per terminal$",
              _stop_first, log=False, check=_check_second_loop),
        Fault("foreign writer (read_back_every = 5)",
              lambda f, t: _run(f, t, backend={**_backend(t), "read_back_every": 5}),
              r"watchdog: hardware error: .*another client is writing to the terminal",
              _when_running(_intruder), vented=False, check=_loop_vented_last),
        # the process itself
        Fault("pcc-pin frozen 1 s (SIGSTOP)", lambda f, t: _run(f, t, strict=True),
              r"watchdog: deadline: .*(since the last tick|did not return)",
              _when_running(_freeze)),
        Fault("pcc-pin killed (SIGKILL), terminal watchdog armed",
              lambda f, t: _run(f, t, backend={**_backend(t), "watchdog_writes": [[40, 100]]}),
              r".*", _when_running(lambda p, t: p.kill(), 1.5),
              terminal_args=("--watchdog-register", "40"), check=_sigkill_log,
              status=-signal.SIGKILL, one_line=False),
        # frames
        Fault("replay in millimetres, no units", lambda f, t: _replay(f, t, scale=1000.0),
              r"frames\.path: .*1000 times its arc .*set frames\.units = 'mm'",
              nothing_sent=True, log=False),
        Fault("replay base 0.5 m off", lambda f, t: _replay(f, t, edit=_offset),
              r"frames\.path: .*S_0 is 0\.5 m .*from arm\.base", nothing_sent=True, log=False),
        Fault("replay: non-rigid rotation mid-run", lambda f, t: _replay(f, t, edit=_shear),
              r"watchdog: implausible frames mid-run: S_2's rotation is not a rotation"),
        Fault("replay: lost marker (NaN) mid-run", lambda f, t: _replay(f, t, edit=_lost),
              r"watchdog: non-finite frames \(lost markers\?\)", quick=False),
        Fault("replay ends: stale frames", lambda f, t: _replay(f, t, n=60),
              r"watchdog: stale frames", quick=False),
        # bad command lines and configurations: refused, nothing sent
        Fault("--duration 1e7", lambda f, t: _run(f, t, duration=1e7),
              r"duration \(--duration\): expected a number in \(0, 86400\]", nothing_sent=True,
              log=False),
        Fault("--log in a missing folder", lambda f, t: _run(f, t, "--log", "/nonexistent/x.log"),
              r"log_path \(--log\): folder '/nonexistent' does not exist", nothing_sent=True,
              log=False),
        Fault("TOML nested 20000 deep", lambda f, t: _run(f, t, extra="[deep]\n" + deep),
              r"config\.toml: invalid TOML: nested too deeply$", nothing_sent=True, log=False),
        Fault("negative chambers.p_min",
              lambda f, t: _edited(f, t, "[chambers]\n", "[chambers]\np_min = -0.5\n"),
              r"chambers\.p_min: expected >= 0 with backend\.kind = 'modbus'", nothing_sent=True,
              log=False),
        Fault("unknown key", lambda f, t: _edited(f, t, "host =", "hots = 1\nhost ="),
              r"unknown key backend\.hots \(did you mean host\?\)$", nothing_sent=True,
              log=False, quick=False),
        Fault("--log FILE.npz", lambda f, t: _run(f, t, "--log", str(f / "x.npz")),
              r"log_path \(--log\): .*not an \.npz archive", nothing_sent=True, log=False,
              quick=False),
        Fault("config file missing", lambda f, t: ["run", str(f / "nope.toml")],
              r"config file .*nope\.toml.* does not exist$", nothing_sent=True, log=False,
              quick=False),
        Fault("no such command option", lambda f, t: ["run", "--bogus"], r"run: ",
              nothing_sent=True, log=False, quick=False),
    ]


def _backend(term: Terminal) -> dict:
    return {"kind": "modbus", "host": "127.0.0.1", "port": term.port, "timeout": TIMEOUT}


def _edited(folder: Path, term: Terminal, old: str, new: str) -> list[str]:
    argv = _run(folder, term)
    cfg = Path(argv[1])
    cfg.write_text(cfg.read_text().replace(old, new, 1))
    return argv


def _replay(folder: Path, term: Terminal, *, scale: float = 1.0, n: int = 2000,
            edit: Callable[[Any, int], None] | None = None) -> list[str]:
    record_hanging(folder / "rec.npz", n, scale=scale, edit=edit)
    return _run(folder, term, frames={"kind": "replay", "path": "rec.npz"})


def _offset(F: Any, k: int) -> None:
    F[:, 0, 3] += 0.5


def _shear(F: Any, k: int) -> None:
    if k >= 50:
        F[2, 0, 1] += 0.3


def _lost(F: Any, k: int) -> None:
    if k >= 50:
        F[2] = float("nan")


# ---------------------------------------------------------------------------- measures
def measure_stall(timeout: float, max_period: float | None, n: int = 5) -> list[float]:
    """Seconds from SIGSTOP of the terminal to run_hardware's SafetyStop (in this process: the
    failed request and the one vent attempt, no process exit), ``n`` times."""
    import tomllib

    from pcc_pin.errors import SafetyStop
    from pcc_pin.hardware.config import parse_config
    from pcc_pin.hardware.rig import run_hardware

    out = []
    for _ in range(n):
        with tempfile.TemporaryDirectory() as tmp:
            term = Terminal(Path(tmp))
            raw = tomllib.loads((ROOT / "examples" / "modbus.toml").read_text())
            raw["backend"].update(port=term.port, timeout=timeout)
            if max_period is not None:
                raw["loop"].update(max_period=max_period)
            stalled: dict[str, float] = {}

            def stall(term: Terminal = term, stalled: dict[str, float] = stalled) -> None:
                stalled["t"] = time.monotonic()
                term.proc.send_signal(signal.SIGSTOP)

            threading.Timer(0.5, stall).start()
            try:
                run_hardware(parse_config(raw), duration=10.0)
            except SafetyStop:
                out.append(time.monotonic() - stalled["t"])
            finally:
                term.stop()
    return out


def measure_sigkill(n: int = 5) -> list[tuple[int, int]]:
    """(commands the terminal received, ticks in the log) after SIGKILL at a random moment
    1.2 .. 3.2 s into a 100 Hz run: the log's loss is what was not yet in a complete chunk."""
    import random

    rows = []
    for _ in range(n):
        with tempfile.TemporaryDirectory() as tmp:
            delay = random.uniform(1.2, 3.2)
            fault = Fault("SIGKILL", lambda f, t: _run(f, t), r".*",
                          _when_running(lambda p, t: p.kill(), delay), one_line=False,
                          vented=False)
            out = run_fault(fault, Path(tmp))
            rows.append((out.writes, out.ticks or 0))  # no vent: the process died
    return rows


def measure_dynamixel_sigkill(n: int = 5) -> list[tuple[float, int, int]]:
    """``pcc-pin run`` on Dynamixel servos (``tests/dynamixel_emulator.py``, six servos, its
    write log the witness) SIGKILLed at a random moment 1.2 .. 3.2 s after its first goal:
    per kill (ms from the kill to the last servo's torque-off by the guardian, servos
    relaxed, goals written after the guardian's first torque-off)."""
    import random

    sys.path.insert(0, str(ROOT / "tests"))
    from test_dynamixel import IDS, Emulator, _goals
    from test_dynamixel import _run as run_servos

    rows = []
    for _ in range(n):
        with tempfile.TemporaryDirectory() as tmp:
            emu = Emulator(Path(tmp), IDS)
            try:
                proc = run_servos(Path(tmp), emu)
                while not _goals(emu.writes(), IDS[0]) and proc.poll() is None:
                    time.sleep(0.01)
                time.sleep(random.uniform(1.2, 3.2))
                t_kill = time.time()
                proc.kill()
                proc.communicate()
                time.sleep(5.0)  # the guardian's bound (tests/test_dynamixel_guardian.py)
                later = [w for w in emu.writes() if w["t"] > t_kill]
            finally:
                emu.stop()
        off = [j for j, w in enumerate(later) if w["addr"] == 64 and w["value"] == 0]
        last = {w["id"]: w["t"] - t_kill for w in later[off[0]:]} if off else {}
        rows.append((1e3 * max(last.values(), default=float("nan")), len(last),
                     sum(w["addr"] == 116 for w in later[off[0]:]) if off else 0))
    return rows


def measure_memory(seconds: float) -> tuple[float, float, int]:
    """Peak resident memory [MB] of ``pcc-pin run`` streaming ``seconds`` of a 1 kHz loop
    (simulated valves and arm, as fast as possible), its wall time [s] and the log's size."""
    with tempfile.TemporaryDirectory() as tmp:
        sections = _split((ROOT / "examples" / "dry_run.toml").read_text())
        sections["backend"] = {"kind": "simulated"}
        sections["frames"] = {"kind": "simulated"}
        sections["loop"]["realtime"] = False
        cfg = Path(tmp) / "long.toml"
        cfg.write_text(_join(sections))
        t0 = time.monotonic()
        proc = subprocess.Popen([sys.executable, "-m", "pcc_pin.cli", "run", str(cfg),
                                 "--duration", str(seconds), "--log", f"{tmp}/long.log"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        peak = 0.0
        while proc.poll() is None:
            try:
                status = Path(f"/proc/{proc.pid}/status").read_text()
                kb = int(re.search(r"VmRSS:\s+(\d+)", status).group(1))  # type: ignore[union-attr]
                peak = max(peak, kb / 1024)
            except (OSError, AttributeError):
                pass
            time.sleep(0.2)
        if proc.returncode:
            raise RuntimeError(proc.stderr.read() if proc.stderr else "failed")
        return peak, time.monotonic() - t0, Path(f"{tmp}/long.log").stat().st_size


def measures(say: Callable[[str], Any] = print) -> None:
    import statistics

    from pcc_pin.hardware.commands import configure_logging

    configure_logging(verbose=False)  # the in-process runs: pymodbus as quiet as in the CLI

    for timeout, max_period in ((0.2, None), (0.2, 1.0), (0.5, 2.0), (1.0, 3.0)):
        lat = measure_stall(timeout, max_period)
        mp = "default 0.1 s" if max_period is None else f"{max_period:g} s"
        say(f"stalled terminal, timeout {timeout:g} s, max_period {mp}: stop after "
            f"{', '.join(f'{1e3 * x:.0f}' for x in lat)} ms (median "
            f"{1e3 * statistics.median(lat):.0f} ms; bound 2 x timeout + 50 ms = "
            f"{1e3 * (2 * timeout + 0.05):.0f} ms)")
    rows = measure_sigkill()
    say("SIGKILL mid-run at 100 Hz: commands received / ticks in the log: "
        + ", ".join(f"{a} / {b}" for a, b in rows)
        + f" (lost at most {max(a - b for a, b in rows)} ticks; one chunk = 100)")
    servo = measure_dynamixel_sigkill()
    say("Dynamixel pcc-pin run SIGKILLed mid-run, six servos on the emulator: the guardian "
        "relaxed " + ", ".join(f"{k}" for _, k, _ in servo) + " servos after "
        + ", ".join(f"{ms:.0f}" for ms, _, _ in servo) + " ms (worst "
        f"{max(ms for ms, _, _ in servo):.0f} ms); goals after its first torque-off: "
        f"{sum(g for _, _, g in servo)}")
    for seconds in (30.0, 300.0):
        peak, wall, size = measure_memory(seconds)
        say(f"streamed run, {seconds:g} s at 1 kHz ({int(seconds * 1000)} ticks): peak RSS "
            f"{peak:.0f} MB, log {size / 1e6:.0f} MB, {wall:.0f} s wall")


# ------------------------------------------------------------------------------- main
def campaign(selected: list[Fault], repeat: int = 1, say: Callable[[str], Any] = print
             ) -> list[Outcome]:
    outcomes = []
    with tempfile.TemporaryDirectory(prefix="pcc-pin-faults-") as tmp:
        for r in range(repeat):
            for k, fault in enumerate(selected):
                folder = Path(tmp) / f"{r}-{k}"
                folder.mkdir()
                out = run_fault(fault, folder)
                outcomes.append(out)
                mark = "survived" if not out.problems else "FAILED: " + "; ".join(out.problems)
                lat = (f", stop {1e3 * out.extra['stop_latency']:.0f} ms after the stall"
                       if "stop_latency" in out.extra else "")
                say(f"{fault.name:45s} exit {out.status!s:>4} {out.seconds:5.2f} s, "
                    f"{out.writes:4d} writes, peak {out.peak:4d} counts, log "
                    f"{out.ticks if out.ticks is not None else '-'} ticks{lat}: {mark}")
    return outcomes


def table(outcomes: list[Outcome]) -> str:
    """Markdown: per fault, tried / survived."""
    rows: dict[str, list[int]] = {}
    for o in outcomes:
        r = rows.setdefault(o.name, [0, 0])
        r[0] += 1
        r[1] += not o.problems
    lines = ["| fault | tried | survived |", "|---|---:|---:|"]
    lines += [f"| {name} | {t} | {s} |" for name, (t, s) in rows.items()]
    tried, ok = sum(r[0] for r in rows.values()), sum(r[1] for r in rows.values())
    lines.append(f"| **all** | **{tried}** | **{ok}** |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the test module's subset")
    ap.add_argument("--repeat", type=int, default=1, help="run every fault N times")
    ap.add_argument("--only", help="comma-separated substrings of fault names")
    ap.add_argument("--measure", action="store_true", help="also the closing note's figures")
    args = ap.parse_args(argv)
    selected = [f for f in faults() if f.quick or not args.quick]
    if args.only:
        keys = [k.strip().lower() for k in args.only.split(",")]
        selected = [f for f in selected if any(k in f.name.lower() for k in keys)]
    outcomes = campaign(selected, args.repeat)
    print()
    print(table(outcomes))
    if args.measure:
        print()
        measures()
    return 0 if all(not o.problems for o in outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
