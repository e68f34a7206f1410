"""The command line a newcomer meets: ``pcc-pin plot`` on every kind of log, ``--version``,
one-line errors said once, the run's RMS window, no files left behind by a dry run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pcc_pin import PCCPlant, __version__, load_arm, run_closed_loop
from pcc_pin.cli import main
from pcc_pin.control.closed_loop import Log
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.errors import InputError
from pcc_pin.hardware.log import HardwareLog, load_log
from pcc_pin.hardware.rig import run_hardware
from pcc_pin.hardware.tomltext import dumps, value

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PNG = b"\x89PNG\r\n\x1a\n"
HARDWARE_FIGURES = ["phi.png", "theta.png", "tip.png", "error.png", "moments.png",
                    "pressures.png", "timing.png"]


@pytest.fixture(scope="module")
def dry_log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("dry") / "run.log"
    run_hardware(EXAMPLES / "dry_run.toml", dry_run=True, duration=0.4, realtime=False,
                 log_path=path, keep=False)
    return path


def test_plot_writes_the_hardware_figures_of_a_dry_run_log(dry_log: Path, tmp_path: Path,
                                                            capsys) -> None:
    assert main(["plot", str(dry_log), "--output", str(tmp_path / "figs")]) == 0
    out = capsys.readouterr().out
    assert "hardware log, 3 segments, 400 ticks" in out
    for name in HARDWARE_FIGURES:
        data = (tmp_path / "figs" / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000, name
    import matplotlib.image

    img = matplotlib.image.imread(tmp_path / "figs" / "pressures.png")
    assert img.shape[0] > 500  # one panel per segment
    assert np.std(img[..., :3]) > 0.05  # curves, not a blank canvas


def test_load_log_returns_the_right_class(dry_log: Path, tmp_path: Path) -> None:
    hw = load_log(dry_log)
    assert type(hw) is HardwareLog and hw.pressures.shape == (400, 12)
    assert hw.rms_window() == (0.2, "the second half: metrics.default_settle")
    hw.save(tmp_path / "hw.npz")  # a hardware log saved as .npz is one still
    back = load_log(tmp_path / "hw.npz")
    assert type(back) is HardwareLog
    np.testing.assert_array_equal(back.pressures, hw.pressures)
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    sim = run_closed_loop(PCCPlant(arm), arm, lemniscate, duration=0.2, progress=False)
    sim.save(tmp_path / "sim.npz")
    assert type(load_log(tmp_path / "sim.npz")) is Log
    (tmp_path / "junk.npz").write_bytes(b"not a log")
    with pytest.raises(InputError, match="is not a Log file"):
        load_log(tmp_path / "junk.npz")


def test_plot_of_a_closed_loop_log(tmp_path: Path, capsys) -> None:
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    log = run_closed_loop(PCCPlant(arm), arm, lemniscate, duration=0.3, progress=False)
    log.save(tmp_path / "run.npz")
    assert main(["plot", str(tmp_path / "run.npz"), "-o", str(tmp_path / "f"), "--prefix",
                 "sim-"]) == 0
    assert "closed-loop log" in capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == sorted(
        f"sim-{n}" for n in HARDWARE_FIGURES[:5])
    existing = tmp_path / "arm.urdf"
    existing.write_text("<robot/>")
    assert main(["plot", str(tmp_path / "run.npz"), "--output", str(existing)]) == 2
    err = capsys.readouterr().err  # the option and what it expects, in one line
    assert err == (f"pcc-pin: error: --output: {str(existing)!r} is a file, expected a folder "
                   "(created if missing)\n")
    assert existing.read_text() == "<robot/>"


def test_errors_are_one_line_with_one_prefix(tmp_path: Path, capsys) -> None:
    assert main([]) == 2
    assert capsys.readouterr().err == ("pcc-pin: error: the following arguments are required: "
                                       "command\n")
    assert main(["run"]) == 2
    assert capsys.readouterr().err == ("pcc-pin: error: run: the following arguments are "
                                       "required: config\n")
    assert main(["plot", "x.log"]) == 2
    assert capsys.readouterr().err == ("pcc-pin: error: plot: the following arguments are "
                                       "required: --output/-o\n")
    assert main(["simulate", "--duration", "1", "--bogus", "2"]) == 2  # before any work
    assert capsys.readouterr() == ("", "pcc-pin: error: simulate: unrecognized arguments: "
                                   "--bogus 2\n")
    assert main(["valves", "check", "--bogus"]) == 2  # the nested subcommand's whole name
    assert capsys.readouterr().err == ("pcc-pin: error: valves check: unrecognized arguments: "
                                       "--bogus\n")
    assert main(["--bogus", "urdf"]) == 2  # pcc-pin's own option: no subcommand blamed
    assert capsys.readouterr() == ("", "pcc-pin: error: unrecognized arguments: --bogus\n")
    assert main(["plot", str(tmp_path / "none.npz"), "-o", str(tmp_path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert main(["run", str(EXAMPLES / "dry_run.toml"), "--csv", "v.csv"]) == 2
    assert capsys.readouterr().err == ("pcc-pin: error: csv (--csv): only with --dry-run "
                                       "(otherwise the configured valves are used)\n")


def test_version(capsys) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"pcc-pin {__version__}\n"


def test_a_watchdog_stop_is_reported_once(tmp_path: Path, capsys, monkeypatch) -> None:
    raw = tomllib.loads((EXAMPLES / "dry_run.toml").read_text())
    raw["loop"].update(max_moment=0.05, realtime=False)
    (tmp_path / "trip.toml").write_text(dumps(raw))
    monkeypatch.chdir(tmp_path)
    assert main(["run", "trip.toml", "--dry-run", "--duration", "1"]) == 2
    out, err = capsys.readouterr()
    assert "max_moment" not in out and "stopped" not in out  # the summary without it ...
    assert "loop timing" in out and "tracking RMS" in out
    assert err.count("\n") == 1 and "|tau_a| = " in err  # ... the error line has it, once
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trip.toml"]  # no dry_run.csv


def test_toml_writer_round_trips() -> None:
    tables = {"a": {"x": 0.1, "y": [1e-300, -2.5e16, 3.0], "s": 'q"u\\o\te\n\x7fé', "b": True,
                    "n": [[1, 2], [3, 4]], "t": {"port": 5, "ip": "1.2.3.4"}},
              "with space": {"k-1": float("inf")}}
    back = tomllib.loads(dumps(tables, ["header"], {"a.x": "a comment"}))
    assert back == tables
    assert value(np.array([0.1, 0.2])) == "[0.1, 0.2]"


def test_a_log_without_ticks_is_one_line(tmp_path: Path, capsys) -> None:
    log = run_hardware(EXAMPLES / "dry_run.toml", dry_run=True, duration=0.001, realtime=False)
    log.save(tmp_path / "one.npz")
    assert main(["plot", str(tmp_path / "one.npz"), "-o", str(tmp_path / "f")]) == 2
    assert capsys.readouterr().err.endswith("one.npz: 1 ticks logged: nothing to plot\n")


@pytest.mark.parametrize("argv, message", [
    (["urdf", "--preset", "katzschmann2019", "--output", "{tmp}/nodir/arm.urdf"],
     "--output: folder '{tmp}/nodir' does not exist"),
    (["simulate", "--preset", "katzschmann2019", "--duration", "1", "--output",
      "{tmp}/nodir/run.npz"], "--output: folder '{tmp}/nodir' does not exist"),
    (["view", "--preset", "katzschmann2019", "--q", "1,2,3", "--html", "{tmp}/v.html"],
     "--q: expected 6 comma-separated values (2 per segment, 3 segments), got 3"),
    (["demo", "--duration", "-1", "--out", "{tmp}/d1"],
     "--duration: expected a finite number > 0 [s], got -1.0"),
    (["plot", __file__, "--output", "{tmp}/pp"], "is not a Log file (a closed-loop .npz or a "
     "hardware log): not a NumPy .npz or log stream"),
    (["simulate", "--preset", "katzschmann2019", "--plots", __file__],
     f"--plots: {__file__!r} is a file, expected a folder (created if missing)"),
    # the model's own names of what an option set are the option's (a newcomer's typos)
    (["simulate", "--preset", "katzschman2019"], "--preset: unknown arm 'katzschman2019'; "
     "known arms: katzschmann2019, katzschmann2019-sim"),
    (["urdf", "--segments", "3", "--length", "0.1,0.11"],
     "--length must be a number or a sequence of 3 numbers, got 2"),
    (["summary", "--segments", "2", "--mass", "-1"], "--mass must be > 0, got [-1.0, -1.0]"),
    (["urdf", "--segments", "0"], "--segments must be >= 1, got 0"),
    (["urdf", "--segments", "2", "--base", "1 0 0 0"], "urdf: argument --base: expected "
     "upright, hanging or 16 comma-separated numbers (a 4x4 row by row), got '1 0 0 0'"),
    (["view", "--preset", "katzschmann2019", "--html", "{tmp}/nodir/v.html"],
     "--html: folder '{tmp}/nodir' does not exist"),
    # the files a hardware command writes: before its first line about what runs
    (["run", str(EXAMPLES / "dry_run.toml"), "--dry-run", "--log", "{tmp}/nodir/run.log"],
     "log_path (--log): folder '{tmp}/nodir' does not exist"),
    (["run", str(EXAMPLES / "dry_run.toml"), "--dry-run", "--csv", "{tmp}/nodir/v.csv"],
     "csv (--csv): folder '{tmp}/nodir' does not exist"),
    (["identify", str(EXAMPLES / "dry_run.toml"), "--dry-run", "--output", "{tmp}"],
     "output (--output): '{tmp}' is a folder, expected a file path"),
])
def test_bad_arguments_are_named_before_any_work(argv, message, tmp_path: Path, capsys) -> None:
    """Each refusal names its option, comes before any work (nothing printed on stdout, no
    file or folder written) and is one line."""
    before = set(tmp_path.iterdir())
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    out = capsys.readouterr()
    assert out.out == "" and out.err.count("\n") == 1
    assert message.replace("{tmp}", str(tmp_path)) in out.err
    assert set(tmp_path.iterdir()) == before
