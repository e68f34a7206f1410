"""A tendon arm on the hardware path: the drive's allocation at ``q``, the CSV motors (checks
before the wire, relaxed on every way out), the ``[tendons]`` configuration, and the dry run
(``pcc-pin run`` through the one loop, a simulated tendon plant held at the angles sent)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import tomllib

from pcc_pin.errors import ConfigError, NonFiniteError, ParameterError, SafetyStop
from pcc_pin.hardware.config import parse_config
from pcc_pin.hardware.motors import CsvMotors, TendonDrive, read_csv_motors
from pcc_pin.hardware.rig import run_hardware
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.tendons import TendonLayout, Transmission

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "tendon_dry_run.toml"
SEEDS = (5, 23, 71)


def _raw() -> dict:
    return copy.deepcopy(tomllib.loads(EXAMPLE.read_text()))


def _random_drive(seed: int):
    """A 1-3 segment arm with an antagonistic pair per disk in quadrature (random radii,
    rotations, pulleys, stiffness, pretension, limits), and a bent ``q``."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 4))
    arm = SoftArm(n, rng.uniform(0.08, 0.2, n), rng.uniform(0.05, 0.2, n),
                  rng.uniform(0.1, 1.0), rng.uniform(0.01, 0.05), coordinates="theta_xy")
    rot = rng.uniform(0, 360, n)  # each segment's set turned at random
    layout, pairs = TendonLayout.antagonistic(n, rng.uniform(0.01, 0.03),
                                              rot[:, None] + [0.0, 90.0])
    tr = Transmission(layout, pairs, rng.uniform(0.01, 0.03), rng.uniform(500, 3000),
                      pretension=rng.uniform(20, 60), limits=rng.uniform(1.0, 2.5))
    q = rng.uniform(-0.3, 0.3, 2 * n)
    return arm, tr, q, rng


@pytest.mark.parametrize("seed", SEEDS)
def test_drive_reaches_the_moments_of_any_angles_within_limits(seed: int) -> None:
    """tau_a made in the test from random angles (tensions with slack, the full A(q) solved)
    is allocated back to within 1e-9 of it, within the limits; far beyond reach it
    saturates at the limits."""
    arm, tr, q, rng = _random_drive(seed)
    drive = TendonDrive(arm, tr)
    u = rng.uniform(-0.3, 0.3, tr.n_motors) * tr.limits
    while True:  # the allocation's affine map is that of taut tendons: shrink u until so
        stretch = tr.winding() @ u + tr.layout.lengths(arm, q) - tr.layout.rest_lengths(arm)
        f = tr.pretension + tr.stiffness * stretch
        if f.min() > 0:
            break
        u, q = 0.5 * u, 0.5 * q
    tau_a = np.linalg.solve(arm.actuation_matrix(q), tr.layout.actuation_matrix(arm, q) @ f)
    alloc = drive.allocate(tau_a, q)
    assert np.abs(alloc.achieved - tau_a).max() < 1e-9 * np.abs(tau_a).max()
    assert not alloc.saturated.any() and np.all(np.abs(alloc.pressures) <= tr.limits)
    far = drive.allocate(1e3 * tau_a / np.abs(tau_a).max(), q)
    assert far.saturated.all() and np.all(np.abs(far.pressures) <= tr.limits + 1e-15)
    # what it reports achieving at the limits: tensions with slack, the full A(q) solved
    stretch = (tr.winding() @ far.pressures + tr.layout.lengths(arm, q)
               - tr.layout.rest_lengths(arm))
    f = np.maximum(0.0, tr.pretension + tr.stiffness * stretch)
    expect = np.linalg.solve(arm.actuation_matrix(q), tr.layout.actuation_matrix(arm, q) @ f)
    assert np.abs(far.achieved - expect).max() < 1e-12 * np.abs(expect).max()


def test_csv_motors_check_before_the_wire_and_relax_on_every_way_out(tmp_path: Path) -> None:
    path = tmp_path / "m.csv"
    limits = np.array([0.5, 1.0])
    with pytest.raises(RuntimeError):
        with CsvMotors(path, limits) as motors:
            motors.send([0.25, -1.0])
            for bad, err in (([0.6, 0.0], ParameterError), ([np.nan, 0.0], NonFiniteError),
                             ([0.1], Exception)):
                with pytest.raises(err):
                    motors.send(bad)
            raise RuntimeError("a bug upstream")
    t, torque, u = read_csv_motors(path)
    assert torque.tolist() == [True, False]  # one command, then relaxed by the exit
    assert u[0].tolist() == [0.25, -1.0] and u[1].tolist() == [0.0, 0.0]
    assert motors.closed and motors.relaxed


def test_tendon_config_errors_name_the_key() -> None:
    raw = _raw()
    raw["chambers"] = {"alpha": 0.4}
    with pytest.raises(ConfigError, match="not both"):
        parse_config(raw)
    for backend, match in (({"kind": "modbus", "host": "x"}, "tendon arm"),
                           ({"kind": "dynamixel", "device": "/dev/null", "ids": [1, 2]},
                            "backend.ids: expected 6")):
        raw = _raw()
        raw["backend"] = backend
        with pytest.raises(ConfigError, match=match):
            parse_config(raw)
    raw = _raw()
    raw["tendons"]["anchors"][0] = 3
    with pytest.raises(ConfigError, match="tendons.anchors"):
        parse_config(raw)


def test_dry_run_holds_a_tendon_arm_on_its_reference_and_relaxes(tmp_path: Path) -> None:
    """The example's tendon arm, held at a bent posture through the hardware loop on CSV
    motors: the configuration seen in the simulated plant's frames settles there; every angle
    sent within the limits and logged as sent; the last row relaxes."""
    raw = _raw()
    q_star = [0.25, -0.1, 0.2, 0.15, -0.1, 0.3]
    raw["reference"] = {"kind": "hold", "q": q_star, "blend_time": 1.0}
    raw["arm"]["coordinates"] = "theta_xy"
    cfg = parse_config(raw)
    log = run_hardware(cfg, dry_run=True, duration=4.0, csv_path=tmp_path / "m.csv")
    assert log.stop_reason == ""
    assert np.abs(log.q[-1] - q_star).max() < 2e-3
    t, torque, u = read_csv_motors(tmp_path / "m.csv")
    assert torque[:-1].all() and not torque[-1] and len(t) == len(log.t) + 1
    assert np.all(np.abs(u) <= cfg.layout.limits)
    np.testing.assert_array_equal(u[:-1], log.pressures)
    peak = np.abs(u[:-1]).max()  # the summary names the command as the motors' angles
    assert f"peak motor angle {peak:.3f} rad" in log.summary() and "bar" not in log.summary()


def test_a_slew_beyond_the_limit_relaxes_and_stops(tmp_path: Path) -> None:
    raw = _raw()
    raw["loop"]["max_slew_bar_per_s"] = 0.05  # [rad/s]: the posture's start is faster
    with pytest.raises(SafetyStop, match="slew") as info:
        run_hardware(parse_config(raw), dry_run=True, duration=2.0, csv_path=tmp_path / "m.csv")
    _, torque, _ = read_csv_motors(tmp_path / "m.csv")
    assert not torque[-1] and len(info.value.log.t) < 400


def test_identify_on_the_rig_refuses_a_tendon_arm_with_the_way(tmp_path: Path, capsys
                                                                ) -> None:
    from pcc_pin.cli import main

    assert main(["identify", str(EXAMPLE), "--dry-run", "--output",
                 str(tmp_path / "a.toml")]) == 2
    assert "identify --recording" in capsys.readouterr().err
    assert not (tmp_path / "a.toml").exists()


def test_the_dynamixel_example_loads_and_dry_runs(tmp_path: Path) -> None:
    from pcc_pin.hardware.config import load_config

    cfg = load_config(EXAMPLE.parent / "dynamixel.toml")
    assert cfg.backend.kind == "dynamixel" and cfg.backend["ids"] == [1, 2, 3, 4, 5, 6]
    log = run_hardware(cfg, dry_run=True, duration=1.0, realtime=False,
                       csv_path=tmp_path / "m.csv")
    assert log.stop_reason == "" and not read_csv_motors(tmp_path / "m.csv")[1][-1]
