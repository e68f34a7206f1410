"""The ready studies (gain map, Monte Carlo, random arms) and ``pcc-pin study``: their rows
against the linearised loop's prediction and against the ranges they were asked for, their
files, and the command line's one-line checks before any work."""

from __future__ import annotations

import csv
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pcc_pin.cli import main
from pcc_pin.studies import ArmRanges, ArmSpec, gain_map, monte_carlo, robustness
from pcc_pin.studies.grids import HANGING

# wall-clock deadlines (servers, subprocesses, timers): make test runs these files alone
pytestmark = pytest.mark.wallclock

ARM = ArmSpec(n_segments=2, length=0.25, mass=0.25, stiffness=2.0, damping=0.5, base=HANGING)
PNG = b"\x89PNG\r\n\x1a\n"
CUSTOM = ["--segments", "2", "--length", "0.25", "--mass", "0.25", "--stiffness", "2",
          "--damping", "0.5", "--reference", "posture", "--duration", "0.3"]


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_gain_map_simulation_agrees_with_the_margin(tmp_path):
    """Every cell the linearised sampled loop calls stable (spectral radius < 1) stays stable
    in the nonlinear simulation, every other one diverges; the boundary along K_D sits at the
    defaults' gain margin (about 2, by design of default_gains)."""
    kp, kd = [0.5, 1.0, 2.0], [0.5, 1.0, 1.6, 2.6, 4.0]
    study = gain_map(ARM, kp, kd, 1000.0, reference="posture", duration=0.4, progress=False)
    rows = study.result.rows
    assert len(rows) == 15 and not study.result.failures
    for r in rows:
        a, b = kp[r.index // 5], kd[r.index % 5]
        assert r.stable == (r.stability_margin < 1), (a, b, r.status, r.stability_margin)
        assert r.stable == (b < 2), (a, b)
        assert r.status == ("ok" if r.stable else "diverged")
    default = rows[1 * 5 + 1]
    assert 1.9 < default.gain_margin < 2.2 and default.tip_rms_mm < 1
    # the finer grid the contour is drawn from crosses 1 between K_D x1.6 and x2.6
    m, mkd = study.data["margin"], study.data["margin_kd"]
    row = m[np.argmin(np.abs(study.data["margin_kp"] - 1.0))]
    assert row[mkd < 1.6].max() < 1 < row[mkd > 2.6].min()
    csv_path, png_path = study.write(tmp_path / "out")
    read = _rows(csv_path)
    assert len(read) == 15 and [r["kd_scale"] for r in read[:5]] == [repr(b) for b in kd]
    assert png_path.read_bytes()[:8] == PNG and png_path.stat().st_size > 20_000


def test_monte_carlo_model_error_costs_tracking(tmp_path):
    study = monte_carlo(ARM, 0.2, 5, seed=4, reference="posture", duration=0.4,
                        progress=False)
    nominal, *draws = study.result.rows
    assert study.result.specs[0].label == "nominal" and nominal.k_factor == (1.0, 1.0)
    assert len(draws) == 5 and all(r.stable for r in draws)
    for r in draws:
        f = np.array(r.k_factor + r.beta_factor + r.alpha_factor)
        assert np.all((0.8 <= f) & (f <= 1.2)) and np.any(np.abs(f - 1) > 0.02)
    assert min(r.tip_rms_mm for r in draws) > 5 * nominal.tip_rms_mm
    # the model's damping off: the gains' margin on the true arm differs from the model's
    assert any(abs(r.true_gain_margin - r.gain_margin) > 0.01 for r in draws)
    assert monte_carlo(ARM, 0.2, 2, seed=4, reference="posture", duration=0.4,
                       progress=False).result.figures() == study.result.figures()[:3]
    _, png = study.write(tmp_path)
    assert png.read_bytes()[:8] == PNG


def test_robustness_arms_in_their_ranges_all_track(tmp_path):
    ranges = ArmRanges(segments=(1, 3))
    study = robustness(ranges, 4, seed=1, duration=1.0, settle=0.5, progress=False)
    assert len(study.result) == 4
    for spec, r in zip(study.result.specs, study.result.rows):
        a = spec.arm
        assert 1 <= a.n_segments <= 3 and a.coordinates == "theta_xy"
        ratio = a.per_segment("damping") / a.per_segment("stiffness")
        assert np.all((0.05 <= a.per_segment("length")) & (a.per_segment("length") <= 0.4))
        assert np.all((0.02 <= ratio) & (ratio <= 0.3))
        assert r.stable and r.tip_rms_pct < 0.5, (a, r)
    assert len({s.arm for s in study.result.specs}) == 4
    _, png = study.write(tmp_path)
    assert png.read_bytes()[:8] == PNG


def test_cli_gain_map_with_workers(tmp_path, capsys):
    out = tmp_path / "gm"
    assert main(["study", "gain-map", *CUSTOM, "--kp", "1", "--kd", "1:4:2", "--workers",
                 "2", "-o", str(out)]) == 0
    text = capsys.readouterr()
    assert "2 runs (1 K_P x 2 K_D): 1 ok, 1 diverged; 1 stable" in text.out
    assert "(processes)" in text.out
    assert "study: 100%" in text.err and "2/2" in text.err  # the progress bar over runs
    rows = _rows(out / "gain_map.csv")
    assert [r["status"] for r in rows] == ["ok", "diverged"]
    assert (out / "gain_map.png").read_bytes()[:8] == PNG


def test_cli_monte_carlo_on_a_scheduler_address(tmp_path, capsys):
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.CRITICAL) as lc:
        assert main(["study", "monte-carlo", *CUSTOM, "--n", "2", "--scheduler",
                     lc.scheduler_address, "-o", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "3 runs (nominal + 2 draws): 3 ok; 3 stable" in text and "(dask)" in text
    rows = _rows(tmp_path / "monte_carlo.csv")  # --n 2: the nominal run and 2 draws
    assert [r["label"] for r in rows] == ["nominal", "draw 0", "draw 1"]


@pytest.mark.parametrize("study, extra, message", [
    ("gain-map", ["-o", "FILE"], "--output: "),
    ("gain-map", ["--workers", "0"], "--workers must be >= 1"),
    ("gain-map", ["--duration", "-1"], "--duration must be finite and > 0"),
    ("gain-map", ["--reference", "lemniscate"], "--reference lemniscate on this arm: "
     "lemniscate: its centre scaled to this 2-segment arm"),
    ("gain-map", ["--kp", "4:0.25:7"], "study gain-map: argument --kp: expected multipliers "
     "0 < LO <= HI"),
    ("gain-map", ["--kp", "0:4:3"], "study gain-map: argument --kp: "),
    ("gain-map", ["--kd", "1:4:0"], "study gain-map: argument --kd: "),
    ("gain-map", ["--kp", "0.5:2:1"], "study gain-map: argument --kp: "),
    ("gain-map", ["--kp", "nan"], "study gain-map: argument --kp: expected multipliers"),
    ("robustness", ["--segments", "6:1"], "study robustness: argument --segments: expected "
     "integers 1 <= LO <= HI, got '6:1'"),
    ("robustness", ["--seed", "-1"], "--seed must be >= 0"),
    ("robustness", ["--duration", "2"], "--duration must be > 3 s for robustness"),
    ("monte-carlo", ["--spread", "1.5"], "study monte-carlo: argument --spread: expected a "
     "relative error in [0, 1)"),
])
def test_cli_checks_before_any_work(tmp_path, capsys, study, extra, message):
    """Each bad value: one line naming its option, before anything is printed or made."""
    (tmp_path / "FILE").write_text("x")
    args = [str(tmp_path / a) if a == "FILE" else a for a in extra]
    arm = [] if study == "robustness" else CUSTOM
    out = [] if "-o" in extra else ["-o", str(tmp_path / "DIR" / "sub")]
    assert main(["study", study, *arm, *args, *out]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pcc-pin: error: {message}") and err.count("\n") == 1, err
    assert not (tmp_path / "DIR").exists()  # nothing made before the checks passed


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:9", "notanaddress"])
def test_cli_scheduler_unreachable(tmp_path, capsys, monkeypatch, address):
    pytest.importorskip("distributed")
    import pcc_pin.studies._dask as backend

    monkeypatch.setattr(backend, "CONNECT_TIMEOUT", 1.0)
    assert main(["study", "robustness", "--scheduler", address, "-o",
                 str(tmp_path / "new")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pcc-pin: error: --scheduler: cannot reach the Dask scheduler at "
                          f"{address!r} within 1 s") and err.count("\n") == 1, err
    assert not (tmp_path / "new").exists()
    assert main(["study", "robustness", "--segments", "6:1", "-o", str(tmp_path)]) == 2
    assert tmp_path.is_dir()  # a folder it did not make stays


def test_cli_dask_missing(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    assert main(["study", "robustness", "--scheduler", "tcp://127.0.0.1:9", "-o",
                 str(tmp_path / "new")]) == 2
    assert "pip install 'pcc-pin[cluster]'" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_cli_exit_status_when_no_run_completes(tmp_path, capsys):
    """Every run out of time: the files are written, and the exit status is 1; every run
    diverged: a result, exit 0 (the CSV's statuses say which)."""
    # 5 s simulated (~1 s of work): the 1 ms budget's timer fires well within a run even when
    # the machine is busy (it takes the GIL at the interpreter's next switch, ~5 ms)
    assert main(["study", "gain-map", *CUSTOM, "--duration", "5", "--kp", "1", "--kd", "1:2:2",
                 "--timeout", "0.001", "-o", str(tmp_path / "a")]) == 1
    text = capsys.readouterr()
    rows = _rows(tmp_path / "a" / "gain_map.csv")
    assert len(rows) == 2 and {r["status"] for r in rows} <= {"timeout", "error"}, rows
    assert text.err.splitlines()[-1].startswith("pcc-pin: error: no run of the study completed")
    assert "2 runs (1 K_P x 2 K_D): " in text.out and "; 0 stable" in text.out
    assert main(["study", "gain-map", *CUSTOM, "--kp", "1", "--kd", "4", "-o",
                 str(tmp_path / "b")]) == 0
    assert [r["status"] for r in _rows(tmp_path / "b" / "gain_map.csv")] == ["diverged"]
    text = capsys.readouterr()
    assert "1 run (1 K_P x 1 K_D): 1 diverged; 0 stable" in text.out
    assert "pcc-pin: error" not in text.err
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == ["gain_map.csv",
                                                                "gain_map.png"]


def test_cli_help_says_what_runs(capsys):
    """Each study's --n and the random arms' ranges as the code has them (ArmRanges)."""
    from pcc_pin.cli import build_parser

    def helptext(*args: str) -> str:
        with pytest.raises(SystemExit):
            build_parser().parse_args(["study", *args, "--help"])
        return " ".join(capsys.readouterr().out.split())

    mc, arms = helptext("monte-carlo"), helptext("robustness")
    assert "--n N random draws of the model's error, one run each, plus the nominal run" in mc
    assert "N + 1 runs (default 50)" in mc and "16" not in mc.split("--n N")[1][:120]
    assert "--n N random arms, one run each (default 16)" in arms
    r = ArmRanges()
    for part in (f"--segments (default {r.segments[0]}-{r.segments[1]})",
                 f"L {r.length[0]:g}-{r.length[1]:g} m", f"mass {r.mass[0]:g}-{r.mass[1]:g} kg",
                 f"k {r.stiffness[0]:g}-{r.stiffness[1]:g} N m/rad",
                 f"beta/k {r.damping_ratio[0]:g}-{r.damping_ratio[1]:g} s"):
        assert part in arms, part
    assert r.hanging == 0.5 and "half of them hanging" in arms and "issue 10" not in arms
    assert "needed by simulate and study for a custom arm" in helptext("gain-map")
    assert "exit status: 0 once the CSV and PNG are written" in mc


def _live() -> dict[int, tuple[int, int]]:
    """``{pid: (parent pid, session id)}`` of every process not yet dead (zombies are dead),
    from psutil if it is installed, else from /proc."""
    out = {}
    try:
        import psutil
    except ImportError:
        psutil = None
    if psutil is not None:
        for p in psutil.process_iter(["ppid", "status"]):
            if p.info["status"] != psutil.STATUS_ZOMBIE:
                try:
                    out[p.pid] = (p.info["ppid"], os.getsid(p.pid))
                except OSError:
                    pass
        return out
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] not in "ZX":
            out[int(stat.parent.name)] = (int(fields[1]), int(fields[3]))
    return out


def _descendants(pid: int) -> set[int]:
    live, found, todo = _live(), set(), [pid]
    while todo:
        parent = todo.pop()
        kids = {p for p, (pp, _) in live.items() if pp == parent}
        found |= kids
        todo += kids
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")
@pytest.mark.parametrize("how", ["SIGINT twice to the group", "SIGTERM to the process"])
def test_cli_signal_stops_a_parallel_study(tmp_path, how):
    """Ctrl-C twice to the whole process group (as a terminal or ``timeout`` sends it), one
    worker in a long run, the other idle (its run diverged); or SIGTERM to the process as
    the workers start: one line, 128 + signum, no traceback, every process of the study gone
    (pool workers, multiprocessing's resource tracker), no output folder left."""
    out, err = tmp_path / "out", tmp_path / "err"
    cmd = [sys.executable, "-m", "pcc_pin.cli", "study", "gain-map", *CUSTOM, "--duration",
           "600", "--kp", "1", "--kd", "1:4:2", "--workers", "2", "-o", str(out)]
    with err.open("w") as fh:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=fh,
                                start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        ready = "1/2" if how.startswith("SIGINT") else "running on 2 local"  # 1/2: K_D x4
        while not (ready in err.read_text() and  # diverged, its worker waits in the queue
                   len(_descendants(proc.pid)) >= 3):  # 2 workers, the resource tracker
            assert proc.poll() is None and time.monotonic() < deadline, err.read_text()
            time.sleep(0.1)
        children = _descendants(proc.pid)
        t0 = time.monotonic()
        if how.startswith("SIGINT"):
            signum = signal.SIGINT
            os.killpg(proc.pid, signal.SIGINT)
            time.sleep(0.05)
            os.killpg(proc.pid, signal.SIGINT)
        else:
            signum = signal.SIGTERM
            os.kill(proc.pid, signal.SIGTERM)
        status = proc.wait(timeout=60)
        stopped = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    deadline = time.monotonic() + 20  # orphans would outlive it; the tracker ends on EOF
    while (left := {p for p, (_, sid) in _live().items() if p in children or sid == proc.pid}
           ) and time.monotonic() < deadline:
        time.sleep(0.1)
    text = err.read_text()
    print(f"\n{how}: stopped in {stopped:.2f} s")
    assert status == 128 + signum and stopped < 30, (status, text)
    lines = [x for x in text.splitlines() if x.startswith("pcc-pin: error:")]
    assert len(lines) == 1 and lines[0].startswith("pcc-pin: error: interrupted"), text
    assert "Traceback" not in text and "leaked" not in text, text
    assert not left, f"processes left behind: {left} of {children}"
    assert not out.exists()  # created for the study, removed again: empty
