"""An extensible arm through the hardware configuration and loop: the TOML keys, the axial row
of the chambers, the watchdog's force limit, and a dry run that holds elongations.

The references are the configured targets and the model's statics (the sag of a hanging
segment under the weight below it, ``m g / ka``), not the code under test."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import tomllib
from conftest import PointMassLagrangian

from pcc_pin.control.pipeline import Tick
from pcc_pin.errors import ConfigError, InputError
from pcc_pin.hardware.config import load_config, parse_config
from pcc_pin.hardware.frames import PlantFrames
from pcc_pin.hardware.loop import run_loop
from pcc_pin.hardware.pipelines import make_pipeline
from pcc_pin.hardware.rig import make_plant, run_hardware
from pcc_pin.hardware.valves import ChamberLayout, SimulatedValves
from pcc_pin.hardware.watchdog import Limits, Trip, Watchdog

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "extensible_dry_run.toml"


def _raw() -> dict:
    return tomllib.loads(EXAMPLE.read_text())


def test_the_example_describes_an_extensible_arm_and_its_axial_row() -> None:
    cfg = load_config(EXAMPLE)
    assert cfg.arm.extensible and cfg.arm.nq == 9
    np.testing.assert_allclose(cfg.arm.axial_stiffnesses, 400.0)
    assert cfg.layout.rows == 3
    # a common-mode pressure of 1 bar: no moment, each segment pushed by 4 chambers x 1 N/bar
    p = np.ones(cfg.layout.n_chambers)
    m = cfg.layout.moments(p)
    np.testing.assert_allclose(m[0::3], 0.0, atol=1e-12)
    np.testing.assert_allclose(m[1::3], 0.0, atol=1e-12)
    np.testing.assert_allclose(m[2::3], 4.0, rtol=1e-12)
    # the reference sag the comments state: sum(m_below) g / ka, 11, 7.4, 3.7 mm
    g = float(np.linalg.norm(cfg.arm.gravity_vector))
    below = np.cumsum(cfg.arm.masses[::-1])[::-1]
    assert np.allclose(below * g / 400.0, [0.011, 0.0074, 0.0037], atol=2e-4)


@pytest.mark.parametrize("edit, pattern", [
    (lambda r: r["chambers"].pop("axial_gain"), r"^chambers\.axial_gain: missing .*N/bar"),
    (lambda r: r["arm"].pop("extensible"),
     r"^arm: axial_stiffness and axial_damping need extensible=True"),
    (lambda r: [r["arm"].pop(k) for k in ("extensible", "axial_stiffness", "axial_damping")],
     r"^chambers\.axial_gain: only for an extensible arm"),
    (lambda r: r["arm"].update(axial_gain=1.0), r"^unknown key arm\.axial_gain"),
    (lambda r: r["arm"].update(axial_stiffness=[1.0, 2.0]),
     r"^arm\.axial_stiffness: expected a number or 3 numbers"),
    (lambda r: r["arm"].update(payload=-0.1), r"^arm\.payload: "),
    (lambda r: r["loop"].update(max_force=0.0), r"^loop\.max_force: "),
])
def test_bad_extensible_keys_are_one_line_naming_them(edit, pattern: str) -> None:
    raw = copy.deepcopy(_raw())
    edit(raw)
    with pytest.raises(ConfigError, match=pattern) as info:
        parse_config(raw)
    assert "\n" not in str(info.value)


def test_the_watchdog_holds_forces_and_moments_to_their_own_limits() -> None:
    limits = Limits(max_moment=10.0, max_force=50.0)
    dog = Watchdog(limits, 1000.0, 3, None, np.zeros(8), axial=np.array([2, 5]))

    def tick(tau: list[float]) -> Tick:
        z = np.zeros(6)
        return Tick(z, z, z, z, z, np.zeros(3), np.zeros(3), np.array(tau))

    dog.check_command(tick([1.0, 0.0, 40.0, 0.0, 2.0, -45.0]))  # 45 N: a force, within 50
    with pytest.raises(Trip, match=r"axial force\| = 60 N above max_force 50 N"):
        dog.check_command(tick([1.0, 0.0, 40.0, 0.0, 2.0, -60.0]))
    with pytest.raises(Trip, match=r"\|tau_a\| = 12 N m above max_moment 10 N m"):
        dog.check_command(tick([12.0, 0.0, 1.0, 0.0, 0.0, 1.0]))


def test_a_layout_without_the_axial_row_is_refused_before_anything_is_sent() -> None:
    cfg = load_config(EXAMPLE)
    flat = ChamberLayout(3, alpha=0.4)  # bending rows only
    plant = make_plant(cfg.for_dry_run())
    backend = SimulatedValves(plant, cfg.layout)
    with pytest.raises(InputError, match="axial_gain"):
        run_loop(make_pipeline(cfg), flat, backend, PlantFrames(plant), world=backend,
                 rate_hz=500, duration=0.1, realtime=False)
    assert not np.any(backend.last_sent)


def test_a_dry_run_holds_the_elongations_through_the_chambers(tmp_path: Path) -> None:
    """Bends and 15 mm per segment, beyond the weight's sag, reached by pushing chambers."""
    cfg = load_config(EXAMPLE)
    log = run_hardware(cfg, dry_run=True, realtime=False, duration=4.0,
                       log_path=tmp_path / "run.log")
    q_des = np.array(_raw()["reference"]["q"])
    err = log.q[-200:] - q_des
    assert np.abs(err[:, 2::3]).max() < 2e-4  # [m] the elongations
    assert np.abs(err[:, 1::3]).max() < 5e-3  # [rad] the bends
    p = log.pressures
    assert np.isfinite(p).all() and p.min() >= 0.0 and p.max() <= 2.0
    # at rest, the chambers' push on each segment balances ka delta_L + the weight's pull,
    # dV/d(delta_L) of a point-mass potential over the arcs' centres of mass
    arm, q = cfg.arm, log.q[-1]
    lag = PointMassLagrangian(arm.lengths, arm.masses, arm.base, arm.gravity_vector,
                              extensible=True, coordinates=arm.coordinates)
    statics = 400.0 * q[2::3] + lag.G(q)[2::3]
    np.testing.assert_allclose(cfg.layout.moments(p[-1])[2::3], statics, atol=0.02)


def test_identify_on_the_rig_refuses_an_extensible_arm_up_front(tmp_path: Path) -> None:
    from pcc_pin.hardware.identify import identify_rig

    with pytest.raises(InputError, match="identify_axial"):
        identify_rig(EXAMPLE, dry_run=True, csv_path=tmp_path / "valves.csv")
    assert not (tmp_path / "valves.csv").exists()
