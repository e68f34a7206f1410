"""The streamed hardware log: written in chunks, read back by Log.load, cut anywhere and still
readable to its last complete chunk; statistics in constant memory against numpy's."""

from __future__ import annotations

import copy
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import tomllib

from pcc_pin.control.closed_loop import Log
from pcc_pin.control.pipeline import Tick
from pcc_pin.errors import ConfigError, InputError
from pcc_pin.hardware.config import parse_config
from pcc_pin.hardware.log import HardwareLog, RunStats, TickRecorder
from pcc_pin.hardware.rig import run_hardware
from pcc_pin.model.presets import load_arm

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _raw(rate: float = 1000.0) -> dict:
    raw = copy.deepcopy(tomllib.loads((EXAMPLES / "dry_run.toml").read_text()))
    raw["backend"] = {"kind": "simulated"}
    raw["frames"] = {"kind": "simulated"}
    raw["loop"].update(realtime=False, rate_hz=rate)
    return raw


def _run(tmp_path: Path, duration: float, rate: float = 1000.0, **kw: object) -> HardwareLog:
    return run_hardware(parse_config(_raw(rate)), duration=duration, **kw)


def test_stream_round_trips_to_the_in_memory_log(tmp_path: Path) -> None:
    """2.5 s at 1 kHz: two full chunks and a partial one; the file holds exactly the rows the
    run kept in memory, and the plain Log of the same file (what pcc-pin view reads) too."""
    path = tmp_path / "run.log"
    log = _run(tmp_path, 2.5, log_path=path, keep=True)
    back = HardwareLog.load(path)
    assert back.t.size == log.t.size == 2500
    for name in HardwareLog.ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name), err_msg=name)
    assert back.rate_hz == 1000.0 and back.realtime is False and back.stop_reason == ""
    assert back.meta["backend"] == "simulated" and "incomplete" not in back.meta
    np.testing.assert_array_equal(back.base, log.base)
    plain = Log.load(path)
    assert type(plain) is Log and plain.t.size == 2500
    np.testing.assert_array_equal(plain.q, log.q)
    assert back.summary().splitlines()[-1] == log.summary().splitlines()[-1]


def test_a_stream_cut_anywhere_reads_to_its_last_complete_chunk(tmp_path: Path) -> None:
    """A process killed mid-write leaves a file cut anywhere: what is complete reads back
    (chunks of 1000 rows at 1 kHz), flagged incomplete; a cut header is a clear error."""
    path = tmp_path / "run.log"
    full = _run(tmp_path, 2.5, log_path=path)
    data = path.read_bytes()
    per_row = 444  # bytes of one row of this arm (3 segments, 12 chambers; force (3,))
    trailer = data.rfind(b"\x93NUMPY")  # the last array: the trailer
    for lost_rows, complete in ((0.01, 2000), (400, 2000), (600, 1000), (1700, 0)):
        cut = tmp_path / "cut.log"
        cut.write_bytes(data[:trailer - int(lost_rows * per_row)])
        back = HardwareLog.load(cut)
        assert back.meta.get("incomplete") is True
        assert back.t.size == complete, lost_rows
        np.testing.assert_array_equal(back.pressures, full.pressures[:complete])
        assert "log incomplete" in back.summary()
    (tmp_path / "head.log").write_bytes(data[:50])
    with pytest.raises(InputError, match=r"is not a HardwareLog file"):
        HardwareLog.load(tmp_path / "head.log")


def test_stats_match_numpy_on_the_arrays() -> None:
    """RunStats (histogram percentiles, running sums, per chunk) against numpy on the whole
    arrays of a log."""
    rng = np.random.default_rng(1)
    log = _run(Path("."), 1.0)
    log.period = rng.lognormal(np.log(1e-3), 0.3, log.t.size)
    log.compute = rng.lognormal(np.log(3e-4), 0.5, log.t.size)
    whole = RunStats.of(log)
    chunked = RunStats()
    for a in range(0, log.t.size, 137):
        part = copy.copy(log)
        for name in HardwareLog.ARRAY_FIELDS:
            setattr(part, name, getattr(log, name)[a:a + 137])
        chunked.add(part)
    for s in (whole, chunked):
        t = s.timing()
        assert t["period_median"] == pytest.approx(np.median(log.period), rel=2e-3)
        assert t["period_p99"] == pytest.approx(np.percentile(log.period, 99), rel=1e-2)
        assert t["period_max"] == log.period.max()
        assert t["jitter"] == pytest.approx(log.period.std(), rel=1e-9)
        assert t["compute_median"] == pytest.approx(np.median(log.compute), rel=2e-3)
        r, want = s.tracking_rms(), log.tracking_rms()
        assert r["tip"] == pytest.approx(want["tip"], rel=1e-9)
        assert r["q"] == pytest.approx(want["q"], rel=1e-9)
        assert s.peak_pressure == log.pressures.max()


def _peak_bytes(tmp_path: Path, rows: int) -> int:
    """Peak traced memory of recording ``rows`` ticks at 1 kHz, streamed, not kept."""
    arm = load_arm("katzschmann2019")
    tick = Tick(*(np.full(arm.nq, 0.1) for _ in range(5)), np.ones(3), np.ones(3),
                np.zeros(arm.nq))
    p, sat = np.full(12, 0.5), np.zeros(3, bool)
    tracemalloc.start()
    try:
        rec = TickRecorder(arm, 12, 1000.0, path=tmp_path / f"{rows}.log", keep=False)
        for k in range(rows):
            rec.add(k * 1e-3, tick, wall=k * 1e-3, period=1e-3, compute=3e-4, pressures=p,
                    saturated=sat)
            rec.set_missed(False)
        log = rec.finish(wall_time=rows * 1e-3)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert log.t.size == 0 and log.run_stats().ticks == rows
    assert HardwareLog.load(tmp_path / f"{rows}.log").t.size == rows
    return peak


def test_streamed_memory_does_not_grow_with_the_duration(tmp_path: Path) -> None:
    """Streamed and not kept, 10x the ticks cost no more memory (kept, 45000 more rows would
    cost 45000 x 444 B = 20 MB): the peak stays within a few chunks of 444 kB."""
    short, long = _peak_bytes(tmp_path, 5000), _peak_bytes(tmp_path, 50000)
    print(f"peak traced memory: {short / 1e6:.2f} MB for 5000 ticks, {long / 1e6:.2f} MB for "
          "50000")
    assert long < short + 0.5e6 and long < 4e6


def test_log_size_is_checked_before_anything_opens(tmp_path: Path) -> None:
    cfg = parse_config(_raw())
    with pytest.raises(ConfigError, match=r"^duration: 86400 s at 1000 Hz keeps 35\.7 GiB of "
                       r"log in memory .*--log FILE"):
        run_hardware(cfg, duration=86400)
    with pytest.raises(ConfigError, match=r"^duration \(--duration\): expected a number in "
                       r"\(0, 86400\] \[s\], got 10000000\.0$"):
        run_hardware(cfg, duration=1e7)
    with pytest.raises(InputError, match=r"^log_path \(--log\): folder '.*nowhere' does not exist"):
        run_hardware(cfg, duration=0.1, log_path=tmp_path / "nowhere" / "x.log")
    with pytest.raises(InputError, match=r"not an \.npz archive"):
        run_hardware(cfg, duration=0.1, log_path=tmp_path / "x.npz")
