"""The figures of a log: every file written, phi broken (not joined) where a shape is renamed,
the RMS window the one the metrics use."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pcc_pin import PCCPlant, load_arm, run_closed_loop
from pcc_pin.control.closed_loop import Log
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


def _synthetic_log(coordinates: str) -> Log:
    """Three segments held at bent shapes (desired) while the estimate comes from the other
    side: bent the opposite way, through (1e-4 rad off) straight, onto the desired shape.
    Each curve made continuous on its own would name the two sides of straight differently."""
    from pcc_pin.model.charts import get_chart

    t = np.linspace(0.0, 2.0, 201)
    phi_d, theta_d = np.array([2.0, -0.7, 2.8]), np.array([0.4, 0.3, 0.25])
    s = np.clip(t - 0.5, -0.25, 1.0)[:, None]  # -0.25 .. 1: crosses straight at t = 0.5 s
    c_d = np.empty((t.size, 6))
    c_d[:, 0::2], c_d[:, 1::2] = theta_d * np.cos(phi_d), theta_d * np.sin(phi_d)
    c = np.empty_like(c_d)
    off = 1e-4  # tangential offset: the path misses straight
    c[:, 0::2] = s * c_d[:, 0::2] - off * np.sin(phi_d)
    c[:, 1::2] = s * c_d[:, 1::2] + off * np.cos(phi_d)
    chart = get_chart(coordinates)
    q_d = chart.from_curvature(c_d)
    q = chart.from_curvature(c)
    z = np.zeros((t.size, 3))
    return Log(t=t, q=q, dq=np.zeros_like(q), q_des=np.broadcast_to(q_d, q.shape).copy(),
               dq_des=np.zeros_like(q), tip=z, tip_des=z, tau_a=np.zeros_like(q),
               n_segments=3, coordinates=coordinates, lengths=np.full(3, 0.11),
               base=np.eye(4))


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_one_shape_is_drawn_with_one_name(coordinates: str, monkeypatch, tmp_path) -> None:
    """The curves phi.png and theta.png draw: once the estimate has reached the desired
    shape, it is drawn with the desired's name (|theta - theta_d| and theta |phi - phi_d|
    bounded by the shape error |c - c_d|), and each drawn pair is a name of its shape
    (theta (cos phi, sin phi) = c, written here)."""
    import pcc_pin.plots as plots

    log = _synthetic_log(coordinates)
    drawn = {}

    def capture(log, curves, ylabel, what, path):
        drawn[what] = curves
        return path

    monkeypatch.setattr(plots, "_per_segment", capture)
    plots._configuration(log, tmp_path, "")
    from pcc_pin.model.charts import get_chart

    c, c_d = (get_chart(coordinates).to_curvature(a) for a in (log.q, log.q_des))
    late = log.t > 0.6  # past straight
    for i in range(3):
        phi, phi_d = (np.asarray(a) for a in drawn["phi"][i])
        theta, theta_d = (np.asarray(a) for a in drawn["theta"][i])
        for p, th, cc in ((phi, theta, c), (phi_d, theta_d, c_d)):
            ok = np.isfinite(p)
            assert np.allclose(th[ok] * np.cos(p[ok]), cc[ok, 2 * i], atol=1e-12)
            assert np.allclose(th[ok] * np.sin(p[ok]), cc[ok, 2 * i + 1], atol=1e-12)
        err = np.hypot(*(c - c_d)[:, 2 * i:2 * i + 2].T)
        assert np.all(np.abs(theta - theta_d)[late] <= err[late] + 1e-12)
        dphi = np.abs(phi - phi_d)[late]
        assert np.all(np.abs(theta_d[late]) * dphi <= 2 * err[late] + 1e-12)


def test_shape_error_is_name_free() -> None:
    """``shape_error`` is the law of cosines' distance of the two bends, whichever names."""
    from pcc_pin.plots import shape_error

    rng = np.random.default_rng(7)
    q, q_d = rng.uniform(-3, 3, (50, 4)), rng.uniform(-3, 3, (50, 4))
    expected = np.sqrt(q[:, 1::2] ** 2 + q_d[:, 1::2] ** 2 - 2 * q[:, 1::2] * q_d[:, 1::2]
                       * np.cos(q[:, 0::2] - q_d[:, 0::2]))
    renamed = q.copy()
    renamed[:, 0::2] += np.pi
    renamed[:, 1::2] *= -1
    for a in (q, renamed):
        assert np.allclose(shape_error(a, q_d, "phi_theta"), expected, atol=1e-12)


def test_segment_rms_compares_one_name_per_shape() -> None:
    """``segment_rms`` of a phi_theta log whose estimate sits on the desired shapes (1e-4 rad
    off) under the other name ``(phi + pi, -theta)``: about 1e-4 rad (the shape error), not
    the difference of two names (2 theta)."""
    from pcc_pin.control.metrics import segment_rms

    log = _synthetic_log("phi_theta")
    rng = np.random.default_rng(3)
    q = log.q_des + rng.uniform(-1e-4, 1e-4, log.q_des.shape)
    q[:, 0::2] += np.pi
    q[:, 1::2] *= -1
    log.q = q
    rms = segment_rms(log, after=0.0)
    assert np.all(rms < 1e-3), rms  # theta: <= 1e-4; phi: <= 1e-4 / 0.25
