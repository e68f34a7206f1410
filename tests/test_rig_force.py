"""The rig's force reference: ``[reference] kind = "force"`` parsed and checked, the
observer's tip force in the hardware log, the watchdog venting on it (dry run, a PCC plant
with the reference's surface)."""

from __future__ import annotations

import copy
import os

import numpy as np
import pytest

from pcc_pin.control.log import Log
from pcc_pin.errors import ConfigError, SafetyStop
from pcc_pin.hardware import pipelines, rig
from pcc_pin.hardware.config import load_config, parse_config
from pcc_pin.hardware.frames import PlantFrames
from pcc_pin.hardware.loop import run_loop
from pcc_pin.hardware.valves import CsvValves
from pcc_pin.validation import tomllib

EXAMPLES = os.path.join(os.path.dirname(__file__), "..", "examples")
WALL = [-1.0, 0.0, 0.0]  # a wall at x = 0.3 m beside Sec. VI's hanging arm (it starts straight)


def _raw(**reference: object) -> dict:
    with open(os.path.join(EXAMPLES, "dry_run.toml"), "rb") as f:
        raw = tomllib.load(f)
    raw["arm"] = {"preset": "katzschmann2019-sim", "base": "hanging",
                  "coordinates": "phi_theta"}
    raw["chambers"]["alpha"] = 3.0  # [N m/bar]: holds the 1 m arm bent
    raw["controller"] = {}
    raw["reference"] = {"kind": "force", "surface": [0.3, 0.0, -0.8], "normal": WALL,
                        "start": [0.26, 0.0, -0.9], "force": 0.5, "direction": [0, 1, 0],
                        "distance": 0.01, "approach_time": 0.3, "settle_time": 0.5,
                        "ramp_time": 0.3, "blend_time": 0.5, **reference}
    raw["loop"].update(realtime=False, duration=2.0)
    return raw


def test_force_reference_parsed_and_checked() -> None:
    cfg = parse_config(_raw())
    ref = cfg.reference
    assert ref.kind == "force" and ref.force.force == 0.5
    np.testing.assert_allclose(ref.force.normal, WALL)
    assert cfg.loop.max_tip_force == pytest.approx(1.5)  # TRIP_RATIO x force by default
    # the task starts after the blend, at the start point, and its approach aims past the
    # touching level (the tip ball's centre at its radius from the wall) by depth
    p0 = ref.force.task.path(0.0)[0]
    np.testing.assert_allclose(p0, [0.26, 0.0, -0.9])
    deepest = ref.force.task.path(0.5 + 0.3)[0]
    assert deepest[0] == pytest.approx(0.3 - cfg.arm.radii[-1] + 0.005)
    bad = {"start": ([0.29, 0.0, -0.9], "reference.start"),
           "direction": ([2.0, 0.0, 0.0], "reference.direction"),
           "normal": ([0.0, 0.0, 0.0], "reference.normal"),
           "force": (-1.0, "reference.force"), "surfaces": ([0, 0, 0], "reference.surfaces")}
    for key, (value, name) in bad.items():
        with pytest.raises(ConfigError, match=name):
            parse_config(_raw(**{key: value}))
    raw = _raw()
    del raw["reference"]["surface"]
    with pytest.raises(ConfigError, match="reference.surface"):
        parse_config(raw)
    raw = _raw()
    raw["loop"]["max_tip_force"] = 0.25
    assert parse_config(raw).loop.max_tip_force == 0.25
    example = load_config(os.path.join(EXAMPLES, "force_dry_run.toml"))
    assert example.reference.kind == "force" and example.loop.max_tip_force == 1.0
    assert example.loop.duration >= example.reference.force.task.duration


def _dry_run(raw: dict) -> tuple[object, object, object]:
    """The loop of ``raw`` (dry run) on its plant: (log or SafetyStop, plant, backend)."""
    cfg = parse_config(raw).for_dry_run()
    pipe = pipelines.make_pipeline(cfg)
    pipe.check_reference(cfg.loop.duration)
    plant = rig.make_plant(cfg)
    backend = CsvValves(os.devnull, cfg.layout.n_chambers, p_min=0.0, p_max=2.0,
                        clock=lambda: float(plant.time))
    try:
        out = run_loop(pipe, cfg.layout, backend, PlantFrames(plant),
                       rate_hz=cfg.loop.rate_hz, duration=cfg.loop.duration,
                       world=rig.SimulatedArm(plant, cfg.layout, backend),
                       limits=rig.make_limits(cfg), realtime=False)
    except SafetyStop as exc:
        out = exc
    return out, plant, backend


def test_dry_run_logs_the_estimate_and_the_watchdog_vents_on_it(tmp_path) -> None:
    """Pressing harder than loop.max_tip_force: the run stops and vents; until then the
    log's force column is the observer's estimate, checked against the plant's own contact
    forces (its contact record, not the model)."""
    raw = _raw()
    raw["loop"]["max_tip_force"] = 0.3  # below the 0.5 N asked: the press must trip it
    stop, plant, backend = _dry_run(raw)
    assert isinstance(stop, SafetyStop), "the press never tripped the watchdog"
    assert "max_tip_force" in str(stop) and "valves vented" in str(stop)
    assert np.all(backend.last_sent == 0.0)
    log = stop.log
    n = np.array(WALL)
    F_hat = log.force @ n
    assert np.all(np.isfinite(log.force))
    # the tripping tick was not sent (nor logged): every logged one passed the check
    tripped = float(str(stop).split("estimated tip force ")[1].split(" N")[0])
    assert tripped > 0.3 >= np.linalg.norm(log.force, axis=1).max()
    rec = plant.contact_record.arrays()
    F = np.zeros(rec["ticks"].size)
    np.add.at(F, np.searchsorted(rec["ticks"], rec["time"]), rec["normal_force"])
    assert F.max() > 0.0, "the plant never touched its surface"
    # the plant did press that hard by the trip (the estimate lags it, is not spurious)
    assert F[rec["ticks"] <= log.t[-1] + 1e-9].max() > 0.3
    # free motion before the touch: the estimate reads (almost) nothing
    touch = rec["ticks"][np.argmax(F > 0)]
    free = log.t < touch - 0.1
    assert np.abs(F_hat[free]).max() < 0.02
    # the log's round trip keeps the column; an older log without it reads back NaN
    path = log.save(tmp_path / "run.npz")
    np.testing.assert_array_equal(Log.load(path).force, log.force)
    z = dict(np.load(path))
    del z["force"]
    np.savez(tmp_path / "old.npz", **z)
    assert np.isnan(Log.load(tmp_path / "old.npz").force).all()


def test_no_observer_no_force_column_values() -> None:
    """A posture run without loop.max_tip_force runs no observer: its force column is NaN;
    with one, the observer runs beside the pipeline and the estimate is logged."""
    raw = _raw()
    raw["reference"] = {"kind": "hold", "q": [0.2, 0.0] * 4, "blend_time": 0.2}
    raw["loop"]["duration"] = 0.3
    log, _, _ = _dry_run(copy.deepcopy(raw))
    assert np.isnan(log.force).all()
    raw["loop"]["max_tip_force"] = 5.0
    log, _, _ = _dry_run(raw)
    assert np.isfinite(log.force[3:]).all() and np.abs(log.force[100:]).max() < 0.05
