"""The ready studies (gain map, Monte Carlo, random arms) and ``pcc-pin study``: their rows
against the linearised loop's prediction and against the ranges they were asked for, their
files, and the command line's one-line checks before any work."""

from __future__ import annotations

import csv
import logging
import sys
from pathlib import Path

import numpy as np
import pytest

from pcc_pin.cli import main
from pcc_pin.studies import ArmRanges, ArmSpec, gain_map, monte_carlo, robustness
from pcc_pin.studies.grids import HANGING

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
    assert "2 runs: 1 ok, 1 diverged; 1 stable" in text.out and "(processes)" in text.out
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
    assert "3 runs: 3 ok; 3 stable" in text and "(dask)" in text
    assert len(_rows(tmp_path / "monte_carlo.csv")) == 3


@pytest.mark.parametrize("extra, message", [
    (["-o", "FILE"], "--output: "),
    (["--workers", "0", "-o", "DIR"], "--workers must be >= 1"),
    (["--duration", "-1", "-o", "DIR"], "--duration must be finite and > 0"),
    (["--reference", "lemniscate", "-o", "DIR"], "--reference lemniscate on this arm: tip "
     "reference out of reach"),
])
def test_cli_checks_before_any_work(tmp_path, capsys, extra, message):
    (tmp_path / "FILE").write_text("x")
    args = [str(tmp_path / a) if a in ("FILE", "DIR") else a for a in extra]
    assert main(["study", "gain-map", *CUSTOM, *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pcc-pin: error: {message}") and err.count("\n") == 1
    assert not (tmp_path / "DIR").exists()  # nothing made before the checks passed


def test_cli_scheduler_unreachable_or_dask_missing(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    import pcc_pin.studies._dask as backend

    monkeypatch.setattr(backend, "CONNECT_TIMEOUT", 1.0)
    assert main(["study", "robustness", "--scheduler", "tcp://127.0.0.1:9", "-o",
                 str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pcc-pin: error: cannot reach the Dask scheduler at "
                          "'tcp://127.0.0.1:9' within 1 s") and err.count("\n") == 1
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    assert main(["study", "robustness", "--scheduler", "tcp://127.0.0.1:9", "-o",
                 str(tmp_path)]) == 2
    assert "pip install 'pcc-pin[cluster]'" in capsys.readouterr().err
