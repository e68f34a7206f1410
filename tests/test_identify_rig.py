"""Identification on the rig: the paper's pressure steps through the configured valves and
frames, fitted. Reference: the dry-run rig's configured arm (k 0.626 N m/rad, beta 0.029
N m s/rad) and chambers (alpha 0.4 N m/bar), which the simulated arm obeys."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

from pcc_pin.cli import main
from pcc_pin.errors import ConfigError, InputError, ShapeError, SignalStop
from pcc_pin.hardware.config import load_config, parse_config
from pcc_pin.hardware.identify import LEVELS, SLEW_SHARE, StepPlan, identify_rig
from pcc_pin.hardware.tomltext import dumps
from pcc_pin.hardware.valves import read_csv_pressures
from pcc_pin.identification.recordings import fit_recordings

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DRY = EXAMPLES / "dry_run.toml"
K, BETA, ALPHA = 0.626, 0.029, 0.4


@pytest.fixture(scope="module")
def found(tmp_path_factory):
    csv = tmp_path_factory.mktemp("identify") / "valves.csv"
    return identify_rig(DRY, dry_run=True, realtime=False, csv_path=csv,
                        plan=StepPlan(level_time=0.4)), csv


def test_dry_run_recovers_the_configured_values(found) -> None:
    r, _ = found
    print(r.report())
    np.testing.assert_allclose(r.k, K, rtol=0.05)
    np.testing.assert_allclose(r.beta, BETA, rtol=0.05)
    np.testing.assert_allclose(r.alpha, ALPHA, rtol=0.05)
    rep = r.result.report
    for lo_hi, x in ((rep.k_ci, r.k), (rep.alpha_ci, r.alpha)):  # intervals around them
        assert np.all(lo_hi[:, 0] <= x) and np.all(x <= lo_hi[:, 1])
    assert rep.n_experiments == 4 and "4 experiments (all segments at once" in r.report()
    assert r.labels == tuple(f"all segments, chamber {j}" for j in range(4))


def test_the_steps_went_through_the_valves_and_the_watchdog(found) -> None:
    r, csv = found
    log = r.log
    cfg = load_config(DRY)
    assert log.t.size == 4 * 4 * 400 + 1 and not log.stop_reason
    P = log.pressures
    np.testing.assert_allclose(P.max(axis=0), LEVELS[-1])  # each chamber reached 0.6 bar
    assert set(np.round(np.unique(P[np.abs(np.diff(P, axis=0, prepend=0)).max(axis=1) == 0]),
                        9)) <= {0.0, *LEVELS}  # held levels are the steps
    jump = np.abs(np.diff(P, axis=0)).max()
    assert jump <= SLEW_SHARE * cfg.loop.max_slew_bar_per_s / cfg.loop.rate_hz + 1e-12
    # one chamber per segment pressed at a time, the same one in every segment
    pressed = P > 1e-9
    assert pressed.reshape(-1, 3, 4).sum(axis=2).max() == 1
    t, sent = read_csv_pressures(csv)
    np.testing.assert_array_equal(sent[: log.t.size], P)
    np.testing.assert_array_equal(sent[-1], 0.0)  # vented at the end


def test_the_toml_is_what_a_run_config_takes(found) -> None:
    r, _ = found
    text = r.toml("examples/dry_run.toml")
    written = tomllib.loads(text)
    assert set(written) == {"arm", "chambers"}
    np.testing.assert_array_equal(written["arm"]["stiffness"], r.k)  # repr: exact
    raw = tomllib.loads(DRY.read_text())
    raw["arm"].update(written["arm"])
    raw["chambers"].update(written["chambers"])
    cfg = parse_config(raw)
    np.testing.assert_array_equal(cfg.arm.stiffnesses, r.k)
    np.testing.assert_array_equal(cfg.arm.dampings, r.beta)
    np.testing.assert_array_equal(cfg.layout.alpha, np.repeat(r.alpha, 4))


def _fast_config(tmp_path: Path, **loop) -> Path:
    raw = tomllib.loads(DRY.read_text())
    raw["loop"].update({"realtime": False, **loop})
    path = tmp_path / "dry.toml"
    path.write_text(dumps(raw))
    return path


def test_cli_writes_the_identified_keys(tmp_path: Path, capsys) -> None:
    out = tmp_path / "identified.toml"
    assert main(["identify", str(_fast_config(tmp_path)), "--dry-run", "--output", str(out),
                 "--level-time", "0.3", "--segments", "all"]) == 0
    text = capsys.readouterr().out
    assert "identify " in text and "1000 Hz for 4.8 s" in text
    assert "PCC identification on the rig" in text and "largest errors" in text
    written = tomllib.loads(out.read_text())
    np.testing.assert_allclose(written["arm"]["stiffness"], K, rtol=0.05)
    np.testing.assert_allclose(written["chambers"]["alpha"], ALPHA, rtol=0.05)


def test_a_stop_vents_and_fits_nothing(tmp_path: Path, capsys) -> None:
    cfg = _fast_config(tmp_path, max_moment=0.05)  # 0.4 N m/bar x 0.125 bar: above it
    csv = tmp_path / "v.csv"
    assert main(["identify", str(cfg), "--dry-run", "--csv", str(csv), "--output",
                 str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pcc-pin: error: watchdog: |tau_a| = ")
    assert err[0].endswith("valves vented")
    assert not (tmp_path / "x.toml").exists()
    np.testing.assert_array_equal(read_csv_pressures(csv)[1][-1], 0.0)


@pytest.mark.wallclock  # a 0.5 s timer's SIGTERM must land in the run: make test runs it alone
def test_a_signal_vents_and_stops(tmp_path: Path) -> None:
    """SIGTERM mid-run (as for pcc-pin run): the tick completes, the valves vent."""
    csv = tmp_path / "v.csv"
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    try:
        with pytest.raises(SignalStop, match="stopped: SIGTERM received at t = ") as exc:
            identify_rig(DRY, dry_run=True, realtime=False, csv_path=csv)
    finally:
        timer.cancel()
    assert exc.value.log.t.size > 0  # type: ignore[attr-defined]
    np.testing.assert_array_equal(read_csv_pressures(csv)[1][-1], 0.0)


def test_the_plan_is_checked_before_anything_opens() -> None:
    cfg = load_config(DRY)
    with pytest.raises(ConfigError, match=r"levels \(--levels\): 2.5 bar above the floor"):
        identify_rig(cfg, dry_run=True, plan=StepPlan(levels=(0.2, 2.5)))
    with pytest.raises(ConfigError, match=r"level_time \(--level-time\): expected at least 4"):
        identify_rig(cfg, dry_run=True, plan=StepPlan(level_time=0.001))
    with pytest.raises(InputError, match="window must be"):
        identify_rig(cfg, dry_run=True, window=5.0)
    each = StepPlan(segments="each").experiments(cfg.layout)
    assert len(each) == 12 and each[5][0] == "segment 2, chamber 1"
    rows = each[5][1]
    assert rows.shape == (4, 12)
    np.testing.assert_array_equal(rows[:, 5], [0.2, 0.4, 0.6, 0.0])  # segment 2's chamber 1
    assert np.count_nonzero(rows) == 3


def test_fit_recordings_checks_shapes() -> None:
    arm = load_config(DRY).arm
    with pytest.raises(ShapeError, match=r"recordings\[0\]: Q must have shape"):
        fit_recordings(arm, [(np.zeros((10, 6)), np.zeros((9, 6)))], 1e-3, 4)
    with pytest.raises(ShapeError, match=r"recordings\[0\]: T must have shape \(8, 6\)"):
        fit_recordings(arm, [(np.zeros((9, 6)), np.zeros((9, 6)))], 1e-3, 4)


def test_a_slower_capture_is_used_as_sampled_not_repeated() -> None:
    """A capture at a fifth of the loop's rate, on its own clock: the grid's q is the linear
    interpolation of its samples at their arrival, not a staircase; the pressures hold."""
    from types import SimpleNamespace

    from pcc_pin.hardware.identify import resample

    period, offset = 1e-3, 1234.5  # the capture's clock runs 1234.5 s ahead of the loop's
    k = np.arange(101)
    t = k * period  # tick times (the loop's clock)
    arrival = (k // 5) * 5 * period  # a new sample every 5 ticks, seen at once
    q = np.column_stack([3.0 * arrival, -arrival ** 2])  # what each tick's frames give
    P = np.repeat(np.arange(101.0)[:, None], 2, axis=1)
    log = SimpleNamespace(t=t, q=q, pressures=P)
    Q, Pg = resample(log, arrival + offset, period, 100)  # type: ignore[arg-type]
    np.testing.assert_allclose(Q[:96, 0], 3.0 * t[:96], atol=1e-12)  # straight through
    np.testing.assert_array_equal(Pg, P[:100])
