"""Run configuration: examples load; every bad key is one ConfigError line naming it."""

from __future__ import annotations

import copy
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import tomllib

from pcc_pin.control.controller import PAPER_KD, PAPER_KP, PccController
from pcc_pin.errors import ConfigError
from pcc_pin.hardware.config import Config, load_config, parse_config
from pcc_pin.hardware.frames import record_frames
from pcc_pin.model.presets import hanging_base

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _raw(name: str = "modbus.toml") -> dict:
    return tomllib.loads((EXAMPLES / name).read_text())


def test_examples_load() -> None:
    dry = load_config(EXAMPLES / "dry_run.toml")
    assert isinstance(dry, Config)
    assert dry.arm.n_segments == 3 and dry.layout.n_chambers == 12
    np.testing.assert_allclose(dry.arm.base, hanging_base())
    np.testing.assert_allclose(dry.controller.kp, PAPER_KP)  # eq. (23), given in the file
    np.testing.assert_allclose(dry.controller.kd, PAPER_KD)
    assert dry.controller.feedback == "modal" and dry.controller.figures.margin < 1.0
    assert dry.make_controller().bandwidth == dry.controller.bandwidth
    assert dry.reference.kind == "posture" and dry.loop.rate_hz == 1000
    assert dry.backend.kind == "csv" and dry.frames.kind == "simulated"
    mb = load_config(EXAMPLES / "modbus.toml")
    assert mb.backend.kind == "modbus" and mb.backend["port"] == 5020
    assert mb.backend["register_map"] == list(range(12))
    assert mb.arm.coordinates == "theta_xy"  # the default (no gains or q given)
    # not given: the modal law's defaults are the simulation controller's (the rule for its
    # time constant, not (23))
    kp = PccController(mb.arm, rate_hz=mb.loop.rate_hz).kp
    np.testing.assert_allclose(mb.controller.kp, kp)
    dr = mb.for_dry_run()
    assert dr.backend.kind == "csv" and dr.backend["path"] == os.devnull  # no file left
    assert mb.for_dry_run("valves.csv").backend["path"] == "valves.csv"
    assert dr.frames.kind == "simulated" and dr.frames["plant"] == "pcc"


def _set(section: str, key: str, value: object) -> Callable[[dict], None]:
    def edit(raw: dict) -> None:
        raw.setdefault(section, {})[key] = value
    return edit


def _del(section: str, key: str | None = None) -> Callable[[dict], None]:
    def edit(raw: dict) -> None:
        if key is None:
            del raw[section]
        else:
            del raw[section][key]
    return edit


BAD = [
    # missing
    (_del("loop", "rate_hz"), r"^loop\.rate_hz: missing \(expected a number in \[100, 1000\]\)$"),
    (_del("chambers", "alpha"), r"^chambers\.alpha: missing"),
    (_del("backend", "host"), r"^backend\.host: missing"),
    (_del("backend", "kind"), r"^backend\.kind: missing \(expected one of 'modbus', 'csv'"),
    (_del("chambers"), r"^chambers: missing section \[chambers\]$"),
    (_del("arm", "preset"), r"^arm\.n_segments: missing .*or give arm\.preset"),
    # unknown
    (_set("backend", "hots", "x"), r"^unknown key backend\.hots \(did you mean host\?\)$"),
    (_set("loop", "rate", 100), r"^unknown key loop\.rate \(did you mean rate_hz\?\)$"),
    (_set("lop", "rate_hz", 100), r"^unknown section lop \(did you mean loop\?\)$"),
    (_set("loop", "zzz", 1), r"^unknown key loop\.zzz \(known keys: rate_hz, duration"),
    (_set("backend", "path", "x.csv"), r"^backend\.path: not a key of backend\.kind = 'modbus'"),
    # wrong type
    (_set("loop", "rate_hz", "fast"),
     r"^loop\.rate_hz: expected a number in \[100, 1000\], got 'fast'$"),
    (_set("loop", "duration", True), r"^loop\.duration: expected a number .*got true$"),
    (_set("loop", "duration", float("nan")), r"^loop\.duration: expected a number"),
    (_set("backend", "unit_id", 1.5), r"^backend\.unit_id: expected an integer in \[0, 255\]"),
    (_set("backend", "host", 5), r"^backend\.host: expected a non-empty string, got 5$"),
    (_set("loop", "realtime", "yes"), r"^loop\.realtime: expected true, false or 'required'"),
    (lambda raw: (_set("arm", "coordinates", "theta_xy")(raw),
                  _set("controller", "kp", [1.0, 2.0])(raw)),
     r"^controller\.kp: expected a list of 6 numbers >= 0"),
    # numbers in the arm's coordinates need them named (the default is theta_xy)
    (_set("controller", "kp", [1.0] * 6), r"^arm\.coordinates: required with controller\.kp "),
    (lambda raw: raw.update(reference={"kind": "hold", "q": [0.1] * 6}),
     r"^arm\.coordinates: required with reference\.q "),
    (_set("reference", "kind", "circle"), r"^reference\.kind: expected one of 'posture'"),
    (_set("arm", "preset", "octopus"), r"^arm\.preset: expected one of 'katzschmann2019'"),
    (_set("arm", "base", "sideways"), r"^arm\.base: expected 'upright', 'hanging' or a 4x4"),
    (_set("backend", "register_map", [0, 1, "2"]), r"^backend\.register_map: expected a list"),
    # out of range
    (_set("loop", "rate_hz", 5000),
     r"^loop\.rate_hz: expected a number in \[100, 1000\], got 5000$"),
    (_set("loop", "rate_hz", 50), r"^loop\.rate_hz: expected a number in \[100, 1000\], got 50$"),
    (_set("loop", "stale_timeout", 0), r"^loop\.stale_timeout: expected a number in \(0, 10\]"),
    (_set("loop", "stale_timeout", 0.001), r"^loop\.stale_timeout: expected >= one period"),
    (_set("backend", "port", 70000), r"^backend\.port: expected an integer in \[1, 65535\]"),
    (_set("backend", "timeout", -1), r"^backend\.timeout: expected a number in \(0, 10\]"),
    (_set("chambers", "alpha", -0.4), r"^chambers\.alpha: expected a number > 0"),
    (_set("chambers", "angles_deg", [0, 0, 90]), r"^chambers\.angles_deg of segment 0"),
    (_set("chambers", "p_max", 3.0), r"^chambers\.p_max: expected <= loop\.max_pressure"),
    (_set("chambers", "bias", 2.5), r"^chambers\.bias must be in"),
    (_set("backend", "register_map", [0, 1, 2]),
     r"^backend\.register_map: expected 12 register addresses"),
    (_set("backend", "scale", 1e5), r"^backend\.scale: .*unsigned 16-bit register \(<= 65535\)$"),
    (_set("chambers", "p_min", -0.5),
     r"^chambers\.p_min: expected >= 0 with backend\.kind = 'modbus' \(the registers are unsigned\)"
     r", got -0\.5$"),
    (_set("loop", "max_period", 0.005), r"^loop\.max_period: expected > one period \(0\.01 s\)"),
    (_set("loop", "max_call_time", 0.5), r"^loop\.max_call_time: expected <= loop\.max_period"),
    (_set("loop", "max_misses", 0), r"^loop\.max_misses: expected an integer in \[1, 1000000\]"),
    (_set("backend", "heartbeat_register", 3),
     r"^backend\.heartbeat_register: expected a register that is not a valve's, got 3$"),
    (_set("backend", "watchdog_writes", [[4096]]), r"^backend\.watchdog_writes: expected a list "
     r"of \[address, value\] pairs"),
    (_set("backend", "watchdog_writes", [[4096, 70000]]), r"^backend\.watchdog_writes: expected"),
    (_set("backend", "read_back_every", -1), r"^backend\.read_back_every: expected an integer"),
    (_set("frames", "chord_tolerance", 2),
     r"^frames\.chord_tolerance: expected a number in \[0, 1\]"),
    (_set("frames", "units", "mm"), r"^frames\.units: not a key of frames\.kind = 'simulated'"),
    (_set("arm", "length", [0.1, 0.1]), r"^arm\.length: expected a number or 3 numbers"),
    (_set("arm", "mass", 0), r"^arm\.mass: expected a number > 0"),
    (_set("arm", "n_segments", 3), r"^arm\.n_segments: not allowed with arm\.preset"),
    (_set("reference", "blend_time", 2.0), r"^reference\.blend_time: not used with"),
    (_set("frames", "kind", "replay"), r"^frames\.plant: not a key of frames\.kind = 'replay'"),
    (lambda raw: raw.update(frames={"kind": "replay"}), r"^frames\.path: missing"),
]


@pytest.mark.parametrize("edit, pattern", BAD)
def test_bad_key_is_one_line_naming_it(edit: Callable[[dict], None], pattern: str) -> None:
    raw = copy.deepcopy(_raw())
    edit(raw)
    with pytest.raises(ConfigError, match=pattern) as info:
        parse_config(raw)
    assert "\n" not in str(info.value)


def test_cross_section_checks(tmp_path: Path) -> None:
    raw = _raw("dry_run.toml")
    sim = copy.deepcopy(raw)
    sim["backend"] = {"kind": "simulated", "plant": "discretized"}
    sim["frames"] = {"kind": "replay", "path": "x.npz"}
    with pytest.raises(ConfigError, match=r"^frames\.kind: expected 'simulated' with "):
        parse_config(sim)
    sim["frames"] = {"kind": "simulated", "plant": "pcc"}
    with pytest.raises(ConfigError, match=r"^frames\.plant: not used with backend\.kind"):
        parse_config(sim)
    sim["frames"] = {"kind": "simulated"}
    cfg = parse_config(sim)
    assert cfg.backend["plant"] == "discretized" and cfg.for_dry_run().frames["plant"] == \
        "discretized"

    rep = copy.deepcopy(raw)
    rep["frames"] = {"kind": "replay", "path": "missing.npz"}
    with pytest.raises(ConfigError, match=r"^frames\.path: file .*missing\.npz.* does not exist"):
        parse_config(rep, base_dir=tmp_path)
    record_frames(tmp_path / "two.npz", [0.0, 0.01], np.tile(np.eye(4), (2, 3, 1, 1)))
    rep["frames"]["path"] = "two.npz"
    with pytest.raises(ConfigError, match=r"^frames\.path: expected 4 frames per sample"):
        parse_config(rep, base_dir=tmp_path)
    record_frames(tmp_path / "up.npz", [0.0, 0.01], np.tile(_straight_up(), (2, 1, 1, 1)))
    rep["frames"]["path"] = "up.npz"
    with pytest.raises(ConfigError, match=r"^frames\.path: the recording's first sample is "
                       r"implausible: S_0 is 0 m and 180 deg from arm\.base"):
        parse_config(rep, base_dir=tmp_path)
    rep["arm"]["base"] = "upright"
    cfg = parse_config(rep, base_dir=tmp_path)  # relative to the config's folder
    assert cfg.frames["path"] == str(tmp_path / "up.npz")

    explicit = copy.deepcopy(raw)
    explicit["arm"] = {"n_segments": 2, "length": [0.1, 0.12], "mass": 0.1, "stiffness": 0.5,
                       "coordinates": "theta_xy"}
    explicit["controller"] = {}
    explicit["reference"] = {"kind": "hold"}
    # no damping: no gains can stabilise the sampled loop, refused naming the cause
    with pytest.raises(ConfigError, match=r"^controller\.kp/kd: .*no damping"):
        parse_config(explicit)
    explicit["arm"]["damping"] = 0.02
    explicit["reference"] = {"kind": "hold", "q": [0.1, 0.0, 0.0, 0.2], "blend_time": 1.0}
    explicit["chambers"] = {"angles_deg": [0, 120, 240], "alpha": [0.3, 0.2]}
    cfg = parse_config(explicit)
    assert cfg.layout.n_chambers == 6 and cfg.arm.coordinates == "theta_xy"
    x, dx, _ = cfg.make_reference()(0.0)
    np.testing.assert_allclose(x, 0.0)  # blended from straight
    x, dx, _ = cfg.make_reference()(1.0)
    np.testing.assert_allclose(x, [0.1, 0.0, 0.0, 0.2])
    explicit["reference"] = {"kind": "posture"}  # (24) is in (phi, theta): converted
    x, dx, _ = parse_config(explicit).make_reference()(0.5)
    phi = np.pi + np.cos(1.0 + np.array([0.0, np.pi / 3]))  # eq. (24) at t = 0.5 s
    theta = 0.2 - 0.2 * np.cos(np.pi * 0.5)
    np.testing.assert_allclose(x[0::2], theta * np.cos(phi), atol=1e-15)
    np.testing.assert_allclose(x[1::2], theta * np.sin(phi), atol=1e-15)


def _straight_up(scale: float = 1.0) -> np.ndarray:
    """S_0..S_3 of the paper's arm standing straight up from the origin, lengths x scale."""
    F = np.tile(np.eye(4), (4, 1, 1))
    F[:, 2, 3] = scale * 0.11 * np.arange(4)
    return F


def test_recording_units_and_plausibility(tmp_path: Path) -> None:
    """A recording in millimetres is refused with the hint, read with frames.units = "mm";
    a base 0.5 m off and a non-rigid rotation are refused, before anything is opened."""
    raw = copy.deepcopy(_raw("dry_run.toml"))
    raw["arm"]["base"] = "upright"
    raw["frames"] = {"kind": "replay", "path": "mm.npz"}
    record_frames(tmp_path / "mm.npz", [0.0, 0.01], np.tile(_straight_up(1000.0), (2, 1, 1, 1)))
    with pytest.raises(ConfigError, match=r"^frames\.path: .*segment 1's chord 110 m is 1000 "
                       r"times its arc 0\.11 m: millimetres\? \(set frames\.units = 'mm'\)$"):
        parse_config(raw, base_dir=tmp_path)
    raw["frames"]["units"] = "mm"
    cfg = parse_config(raw, base_dir=tmp_path)
    from pcc_pin.hardware.rig import open_frames

    _, F = open_frames(cfg).read()
    np.testing.assert_allclose(np.array(F), _straight_up(), atol=1e-15)  # converted to metres
    for name in ("off", "skew"):
        F = np.tile(_straight_up(), (2, 1, 1, 1))
        if name == "off":
            F[:, :, 0, 3] += 0.5  # the whole arm, base included, 0.5 m along x
        else:
            F[:, 2, 0, 1] = 0.3  # S_2's rotation sheared
        record_frames(tmp_path / f"{name}.npz", [0.0, 0.01], F)
        raw["frames"] = {"kind": "replay", "path": f"{name}.npz"}
        match = (r"S_0 is 0\.5 m and 0 deg from arm\.base" if name == "off"
                 else r"S_2's rotation is not a rotation")
        with pytest.raises(ConfigError, match=r"^frames\.path: the recording's first sample is "
                           r"implausible: " + match):
            parse_config(raw, base_dir=tmp_path)


def test_the_commented_examples_are_valid_and_true() -> None:
    """examples/modbus.toml's commented keys (the deadline defaults, the terminal's watchdog,
    the read-back, the plausibility tolerances) parse when uncommented, and the defaults they
    quote are the defaults."""
    import re

    text = (EXAMPLES / "modbus.toml").read_text()
    keys = ("max_period", "max_misses", "max_call_time", "read_back_every", "watchdog_writes",
            "heartbeat_register", "base_tolerance", "base_tolerance_deg", "chord_tolerance")
    pattern = r"^# (" + "|".join(keys) + r") = "
    assert len(re.findall(pattern, text, flags=re.M)) == len(keys)
    cfg = parse_config(tomllib.loads(re.sub(pattern, r"\1 = ", text, flags=re.M)))
    default = load_config(EXAMPLES / "modbus.toml")
    assert (cfg.loop.max_period, cfg.loop.max_misses, cfg.loop.max_call_time) == \
        (default.loop.max_period, default.loop.max_misses, default.loop.max_call_time)
    assert cfg.backend["watchdog_writes"] == [(4096, 100), (4097, 1)]
    assert cfg.backend["heartbeat_register"] == 4098 and cfg.backend["read_back_every"] == 10
    assert {k: cfg.frames[k] for k in keys[-3:]} == {k: default.frames[k] for k in keys[-3:]}


def test_deep_toml_is_one_line(tmp_path: Path) -> None:
    deep = tmp_path / "deep.toml"
    deep.write_text("[loop]\nx = " + "[" * 20000 + "]" * 20000 + "\n")
    with pytest.raises(ConfigError, match=r"^deep\.toml: invalid TOML: nested too deeply$"):
        load_config(deep)
    raw = copy.deepcopy(_raw())
    nested: list = []
    for _ in range(5000):
        nested = [nested]
    raw["loop"]["rate_hz"] = nested
    with pytest.raises(ConfigError, match=r"^configuration nested too deeply"):
        parse_config(raw)


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^config file .*nope\.toml.* does not exist$"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[loop]\nrate_hz = = 3\n")
    with pytest.raises(ConfigError, match=r"^bad\.toml: invalid TOML: ") as info:
        load_config(bad)
    assert "\n" not in str(info.value)


@pytest.fixture
def server() -> Iterator[object]:
    from modbus_server import TerminalServer

    srv = TerminalServer()
    yield srv
    srv.stop()


def test_nothing_is_sent_when_the_config_is_bad(server, tmp_path: Path) -> None:
    from pcc_pin.hardware.commands import main_run
    from pcc_pin.hardware.rig import run_hardware

    text = (EXAMPLES / "modbus.toml").read_text().replace("port = 5020",
                                                          f"port = {server.port}")
    good = tmp_path / "good.toml"
    good.write_text(text)
    load_config(good)  # the edited example is valid
    for bad_text in (text.replace("rate_hz = 100", "rate_hz = 5000"),
                     text.replace('host = "127.0.0.1"', 'hots = "127.0.0.1"'),
                     text.replace("max_pressure = 2.0", "max_pressure = 1.5")):
        bad = tmp_path / "bad.toml"
        bad.write_text(bad_text)
        with pytest.raises(ConfigError):
            run_hardware(bad, duration=0.05)
        with pytest.raises(ConfigError):
            main_run(bad, duration=0.05, out=lambda s: None)
    assert server.writes == []


def test_controller_feedback_keys() -> None:
    """``feedback = "paper"``: (17) with (23) (the Sec. VII loop); ``bandwidth``: the modal
    law's, refused with "paper"; the run's first lines name the law and the figures."""
    from pcc_pin.hardware.commands import describe_controller
    raw = _raw("dry_run.toml")
    raw["controller"] = {"feedback": "paper"}
    cfg = parse_config(raw)
    np.testing.assert_allclose(cfg.controller.kp, PAPER_KP)
    np.testing.assert_allclose(cfg.controller.kd, PAPER_KD)
    assert cfg.make_controller().law is None
    assert describe_controller(cfg.controller).startswith("controller: (17) alone; spectral")
    raw["controller"].update(kind="policy", policy="reach_policy.npz")
    assert describe_controller(parse_config(raw).controller).startswith(
        "controller: (17) + the learned residual reach_policy.npz; spectral")
    del raw["controller"]["kind"], raw["controller"]["policy"]
    raw["controller"]["bandwidth"] = 5.0
    with pytest.raises(ConfigError, match=r"^controller\.bandwidth: only with"):
        parse_config(raw)
    raw["controller"] = {"bandwidth": 5.0}
    cfg = parse_config(raw)
    assert cfg.make_controller().bandwidth == 5.0
    line = describe_controller(cfg.controller)
    assert "bandwidth 5 rad/s" in line and "slowest time constant" in line
    assert "integral action" in line and cfg.make_controller().integral is not None
    raw["controller"]["integral"] = False
    cfg = parse_config(raw)
    assert cfg.controller.integral_time is None and cfg.make_controller().integral is None


def test_controller_time_constant_is_the_simulation_s() -> None:
    """``time_constant``: the compliant rule of ``PccController(time_constant=)`` (its gains,
    bandwidth and report), at the loop's rate, and without it the default controller's;
    refused with ``feedback = "paper"``."""
    raw = _raw("dry_run.toml")
    raw["controller"] = {}
    default = parse_config(raw).controller
    raw["controller"] = {"time_constant": 0.5}
    cfg = parse_config(raw)
    sim = PccController(cfg.arm, rate_hz=cfg.loop.rate_hz, time_constant=0.5)
    ours = PccController(cfg.arm, rate_hz=cfg.loop.rate_hz)
    stiff = PccController(cfg.arm, rate_hz=cfg.loop.rate_hz, time_constant=None)
    np.testing.assert_allclose(cfg.controller.kp, sim.kp)
    assert cfg.controller.bandwidth == pytest.approx(sim.law.bandwidth)
    np.testing.assert_allclose(default.kp, ours.kp)
    assert default.bandwidth == pytest.approx(ours.law.bandwidth)
    assert not np.allclose(ours.kp, stiff.kp)  # the floor is below the stiff rule's 2.5 k
    assert "for a time constant of 0.5 s" in cfg.make_controller().report()
    raw["controller"]["feedback"] = "paper"
    with pytest.raises(ConfigError, match=r"^controller\.time_constant: only with"):
        parse_config(raw)


def test_controller_stiff_rule_and_stiffness_floor_are_the_simulation_s() -> None:
    """``time_constant = "stiff"``: ``PccController(time_constant=None)``'s stiff rule;
    ``stiffness_floor``: ``PccController(stiffness_floor=)``'s (gains and bandwidth), alone
    and with a time constant; each refused where it would do nothing, the key named."""
    raw = _raw("dry_run.toml")
    rate = parse_config(raw).loop.rate_hz
    for table, kwargs in (({"time_constant": "stiff"}, {"time_constant": None}),
                          ({"stiffness_floor": 0.0}, {"stiffness_floor": 0.0}),
                          ({"stiffness_floor": 3.5, "time_constant": 0.5},
                           {"stiffness_floor": 3.5, "time_constant": 0.5})):
        raw["controller"] = table
        cfg = parse_config(raw)
        sim = PccController(cfg.arm, rate_hz=rate, **kwargs)
        np.testing.assert_allclose(cfg.controller.kp, sim.kp, rtol=1e-15, atol=0)
        np.testing.assert_allclose(cfg.controller.kd, sim.kd, rtol=1e-15, atol=0)
        assert cfg.controller.bandwidth == pytest.approx(sim.law.bandwidth, rel=1e-12)
        made = cfg.make_controller()
        assert made.time_constant == sim.time_constant
        np.testing.assert_array_equal(made.kp, cfg.controller.kp)
    default = PccController(cfg.arm, rate_hz=rate)
    stiff = PccController(cfg.arm, rate_hz=rate, time_constant=None)
    soft = PccController(cfg.arm, rate_hz=rate, stiffness_floor=0.0)
    assert not np.allclose(stiff.kp, default.kp) and not np.allclose(soft.kp, default.kp)
    for table, key in (({"time_constant": "stif"}, "time_constant"),
                       ({"time_constant": 0.0}, "time_constant"),
                       ({"stiffness_floor": -1.0}, "stiffness_floor"),
                       ({"stiffness_floor": "2"}, "stiffness_floor")):
        raw["controller"] = table
        with pytest.raises(ConfigError, match=rf"^controller\.{key}: expected"):
            parse_config(raw)
    for table in ({"stiffness_floor": 1.0, "time_constant": "stiff"},
                  {"stiffness_floor": 1.0, "feedback": "paper"},
                  {"stiffness_floor": 1.0, "kp": [1.0] * 6, "kd": [0.01] * 6}):
        raw["controller"] = table
        with pytest.raises(ConfigError, match=r"^controller\.stiffness_floor: "):
            parse_config(raw)
    raw["controller"] = {"time_constant": "stiff", "feedback": "paper"}
    with pytest.raises(ConfigError, match=r"^controller\.time_constant: only with"):
        parse_config(raw)
