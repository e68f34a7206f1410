"""The figures of a log: every file written, phi broken (not joined) where a shape is renamed,
the RMS window the one the metrics use."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pcc_pin import PCCPlant, load_arm, run_closed_loop
from pcc_pin.control.metrics import default_settle, tracking_table
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.plots import PHI_BREAK, _broken, phi_theta_history, plot_log

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def log():
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    return run_closed_loop(PCCPlant(arm), arm, lemniscate, duration=1.0, progress=False)


def test_closed_loop_figures(log, tmp_path: Path) -> None:
    paths = plot_log(log, tmp_path)
    assert [p.name for p in paths] == ["phi.png", "theta.png", "tip.png", "error.png",
                                       "moments.png"]
    for p in paths:
        data = p.read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000, p


def test_hardware_figures(tmp_path: Path) -> None:
    from pcc_pin.hardware.rig import run_hardware

    examples = Path(__file__).resolve().parents[1] / "examples"
    log = run_hardware(examples / "dry_run.toml", dry_run=True, duration=0.3, realtime=False,
                       csv_path=tmp_path / "valves.csv")
    names = [p.name for p in plot_log(log, tmp_path / "figs")]
    assert "pressures.png" in names and "timing.png" in names


def test_phi_is_broken_where_it_sweeps_past_straight() -> None:
    """A bend swept just past straight (1e-4 rad off the line): phi turns by pi within a
    sample or two; the plot breaks the line there instead of drawing it vertical."""
    s = np.linspace(0.3, -0.3, 61)
    phi0 = 0.4
    c = np.column_stack([s * np.cos(phi0) - 1e-4 * np.sin(phi0),
                         s * np.sin(phi0) + 1e-4 * np.cos(phi0)])
    q = phi_theta_history(c, "theta_xy")
    jumps = np.abs(np.diff(q[:, 0])) > PHI_BREAK
    assert jumps.any()  # the case the gaps are for
    y = _broken(q[:, 0], PHI_BREAK)
    assert np.array_equal(np.isnan(y[1:]), jumps) and not np.isnan(y[0])


def test_default_window_matches_the_metrics(log) -> None:
    assert default_settle(log) == pytest.approx(0.5 * float(log.t[-1]))
    rms = tracking_table(log)["tip RMS error [mm]"]
    m = log.t >= 0.5 * float(log.t[-1])
    assert rms == pytest.approx(1e3 * np.sqrt(np.mean(log.tip_error[m] ** 2)))
