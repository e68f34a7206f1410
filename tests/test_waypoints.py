"""References from files: waypoints read, interpolated smoothly, run by the hardware loop.
References: the minimum-jerk quintic in closed form, central differences, the waypoints."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pcc_pin.control.waypoints import Waypoints, load_waypoints, waypoint_reference
from pcc_pin.errors import ConfigError, InputError
from pcc_pin.hardware.config import parse_config
from pcc_pin.hardware.rig import run_hardware

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_two_waypoints_are_the_minimum_jerk_move() -> None:
    a, b = np.array([0.0, 0.0, -0.3]), np.array([0.04, -0.02, -0.28])
    ref = waypoint_reference(Waypoints(np.array([1.0, 3.0]), np.stack([a, b]), "tip"))
    for t in np.linspace(1.0, 3.0, 9):
        u = (t - 1.0) / 2.0
        s = 10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5
        ds = (30 * u ** 2 - 60 * u ** 3 + 30 * u ** 4) / 2.0
        dds = (60 * u - 180 * u ** 2 + 120 * u ** 3) / 4.0
        x, dx, ddx = ref(t)
        np.testing.assert_allclose(x, a + s * (b - a), atol=1e-12)
        np.testing.assert_allclose(dx, ds * (b - a), atol=1e-12)
        np.testing.assert_allclose(ddx, dds * (b - a), atol=1e-11)
    for t in (0.0, 0.5):  # held before the first waypoint ...
        x, dx, ddx = ref(t)
        np.testing.assert_array_equal(x, a)
        assert not dx.any() and not ddx.any()
    np.testing.assert_array_equal(ref(10.0)[0], b)  # ... and after the last


def test_through_every_waypoint_smoothly(tmp_path: Path) -> None:
    t = np.array([0.0, 0.4, 1.0, 1.3, 2.0])
    x = np.array([[0, 0, -0.33], [0.02, 0, -0.33], [0.02, 0.02, -0.32], [0, 0.03, -0.32],
                  [0, 0, -0.33]])
    path = tmp_path / "tip.csv"
    path.write_text("# a tip path [m]\nt,x,y,z\n" + "\n".join(
        ",".join(repr(float(v)) for v in (tk, *xk)) for tk, xk in zip(t, x)) + "\n")
    wp = load_waypoints(path)
    assert wp.kind == "tip" and wp.t.size == 5
    ref = waypoint_reference(wp)
    for tk, xk in zip(t, x):
        np.testing.assert_allclose(ref(tk)[0], xk, atol=1e-12)
    h = 1e-5
    for tk in np.linspace(0.05, 1.95, 12):  # rates and accelerations: central differences
        x0, dx, ddx = ref(tk)
        np.testing.assert_allclose((ref(tk + h)[0] - ref(tk - h)[0]) / (2 * h), dx, atol=1e-7)
        np.testing.assert_allclose((ref(tk + h)[1] - ref(tk - h)[1]) / (2 * h), ddx, atol=1e-5)
    for edge in (0.0, 2.0):  # continuous into the holds: zero rate and acceleration
        _, dx, ddx = ref(edge + 1e-9 if edge == 0 else edge - 1e-9)
        assert np.abs(dx).max() < 1e-6 and np.abs(ddx).max() < 1e-3


def test_configurations_convert_to_the_arms_coordinates(tmp_path: Path) -> None:
    q = np.array([[0.5, 0.3, 1.0, 0.2], [0.7, 0.4, 1.2, 0.1], [0.9, 0.2, 1.1, 0.3]])
    np.savez(tmp_path / "q.npz", t=np.array([0.0, 1.0, 2.0]), q=q, coordinates="phi_theta")
    ref = waypoint_reference(tmp_path / "q.npz", "theta_xy")
    for k, tk in enumerate((0.0, 1.0, 2.0)):
        phi, th = q[k, 0::2], q[k, 1::2]
        want = np.column_stack([th * np.cos(phi), th * np.sin(phi)]).ravel()
        np.testing.assert_allclose(ref(tk)[0], want, atol=1e-12)
    csv = tmp_path / "q.csv"
    csv.write_text("t,theta_x1,theta_y1,theta_x2,theta_y2\n0,0,0,0,0\n1,0.1,0,0.2,0\n")
    wp = load_waypoints(csv)
    assert wp.kind == "configuration" and wp.coordinates == "theta_xy" and wp.n_segments == 2


@pytest.mark.parametrize("text, message", [
    ("t,x,y\n0,0,0\n1,0,0\n", "header must be t,x,y,z"),
    ("t,x,y,z\n0,0,0,0\n", "at least 2 waypoints"),
    ("t,x,y,z\n0,0,0,0\n0,0,0,1\n", r"t must increase strictly, got t = 0 then 0"),
    ("t,x,y,z\n0,0,0,0\n1,0,0\n", "waypoint 1 has 3 values, the header 4"),
    ("t,x,y,z\n0,0,0,0\n1,0,nan,0\n", "must be finite"),
    ("t,x,y,z\n-1,0,0,0\n1,0,0,0\n", r"counts from the run's start: expected >= 0"),
])
def test_bad_files_are_one_line(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "w.csv").write_text(text)
    with pytest.raises(InputError, match=message):
        load_waypoints(tmp_path / "w.csv")


def _config(path: str, **reference) -> dict:
    raw = tomllib.loads((EXAMPLES / "dry_run.toml").read_text())
    raw["reference"] = {"kind": "file", "path": path, **reference}
    raw["loop"].update(realtime=False)
    return raw


def test_config_checks_the_file_first(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"reference.path: waypoint file .* does not exist"):
        parse_config(_config("none.csv"), base_dir=tmp_path)
    (tmp_path / "q.csv").write_text("t,phi_1,theta_1\n0,0,0\n1,0,0.2\n")
    with pytest.raises(ConfigError, match=r"reference.path: q.csv has configurations of 1 "
                                          "segments, the arm 3"):
        parse_config(_config("q.csv"), base_dir=tmp_path)


def test_the_loop_follows_a_tip_file(tmp_path: Path) -> None:
    """A square of 2 cm beside the hanging arm's tip, from a CSV next to the config: the dry
    run's tip follows it within a millimetre once blended in (theta_xy, default gains)."""
    corners = [(0.03, 0), (0.05, 0), (0.05, 0.02), (0.03, 0.02), (0.03, 0)]
    lines = ["t,x,y,z"] + [f"{0.5 + 0.5 * k},{x},{y},-0.32" for k, (x, y) in enumerate(corners)]
    (tmp_path / "square.csv").write_text("\n".join(lines) + "\n")
    raw = _config("square.csv", blend_time=0.5)
    raw["arm"]["coordinates"] = "theta_xy"
    del raw["controller"]  # the posture gains (23) are phi_theta's
    cfg = parse_config(raw, base_dir=tmp_path)
    log = run_hardware(cfg, dry_run=True, duration=3.0)
    assert not log.stop_reason
    ref = waypoint_reference(tmp_path / "square.csv")
    late = log.t >= 1.0
    np.testing.assert_allclose(log.tip_des[late], np.array([ref(t)[0] for t in log.t[late]]),
                               atol=1e-12)  # the loop's target is the file's spline
    assert log.tip_error[late].max() < 1e-3
    assert log.meta["rms_window"] == [1.5, "the second half: metrics.default_settle"]


def test_a_configuration_file_is_blended_in_from_straight(tmp_path: Path) -> None:
    (tmp_path / "q.csv").write_text("t,phi_1,theta_1,phi_2,theta_2,phi_3,theta_3\n"
                                    "0,0.5,0.3,0.5,0.3,0.5,0.3\n2,1.0,0.4,1.0,0.4,1.0,0.4\n")
    cfg = parse_config(_config("q.csv", blend_time=1.0), base_dir=tmp_path)
    ref = cfg.make_reference()
    np.testing.assert_allclose(ref(0.0)[0][1::2], 0.0)  # straight at the start (theta = 0)
    direct = waypoint_reference(tmp_path / "q.csv", "phi_theta")
    for t in (1.0, 1.5, 2.5):  # after the blend: the file's spline
        np.testing.assert_allclose(ref(t)[0], direct(t)[0], atol=1e-12)
