"""Frame sources: plant frames, recordings written and replayed (.npz and .csv)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pcc_pin.errors import HardwareError, InputError, NonFiniteError, ShapeError
from pcc_pin.hardware.frames import (
    FrameSource,
    PlantFrames,
    ReplayFrames,
    load_frames,
    record_frames,
)


def _recording(T: int = 25, n: int = 3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.001, 0.02, T))
    frames = np.tile(np.eye(4), (T, n + 1, 1, 1))
    frames[:, :, :3, :3] = Rotation.random(T * (n + 1), random_state=seed).as_matrix() \
        .reshape(T, n + 1, 3, 3)
    frames[:, :, :3, 3] = rng.normal(size=(T, n + 1, 3))
    frames[T // 3, n] = np.nan  # a body lost by the cameras
    return t, frames


class _Plant:
    n_segments = 2
    time = 1.25

    def frames(self) -> list[np.ndarray]:
        return [np.eye(4) * (k + 1) for k in range(3)]


def test_plant_frames() -> None:
    with PlantFrames(_Plant()) as src:  # type: ignore[arg-type]
        assert isinstance(src, FrameSource)
        t, frames = src.read()
    assert t == 1.25 and len(frames) == 3
    np.testing.assert_array_equal(frames[2], 3 * np.eye(4))


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_replay_round_trips_record(tmp_path, suffix: str) -> None:
    t, frames = _recording()
    path = tmp_path / f"run{suffix}"
    record_frames(path, t, frames)
    t2, f2 = load_frames(path)
    np.testing.assert_array_equal(t2, t)  # exact, NaN included
    np.testing.assert_array_equal(f2, frames)
    with ReplayFrames(path) as src:
        assert len(src) == 25 and src.n_segments == 3
        for k in range(25):
            assert not src.exhausted
            tk, fk = src.read()
            assert tk == t[k] and len(fk) == 4 and fk[0].shape == (4, 4)
            np.testing.assert_array_equal(np.array(fk), frames[k])
        assert src.exhausted
        t_stale, f_stale = src.read()  # past the end: the last sample again (stale)
        assert t_stale == t[-1]
        np.testing.assert_array_equal(np.array(f_stale), frames[-1])
        src.rewind()
        assert src.read()[0] == t[0]
    with pytest.raises(HardwareError, match="closed"):
        src.read()


def test_csv_format_is_the_documented_one(tmp_path) -> None:
    t, frames = _recording(T=2, n=1)
    path = tmp_path / "run.csv"
    record_frames(path, t, frames)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    assert header[:4] == ["t", "f0_00", "f0_01", "f0_02"] and header[-1] == "f1_33"
    assert len(header) == 1 + 2 * 16
    row = np.array(lines[1].split(","), dtype=float)
    assert row[0] == t[0]
    np.testing.assert_array_equal(row[1:17], frames[0, 0].reshape(-1))  # row-major


def test_bad_recordings(tmp_path) -> None:
    t, frames = _recording(T=4, n=1)
    with pytest.raises(InputError, match=".npz or .csv"):
        record_frames(tmp_path / "run.txt", t, frames)
    with pytest.raises(ShapeError, match="frames"):
        record_frames(tmp_path / "run.npz", t, frames[:, :, :3])
    with pytest.raises(ShapeError, match="frames"):
        record_frames(tmp_path / "run.npz", t[:3], frames)
    with pytest.raises(NonFiniteError, match="t must be finite"):
        record_frames(tmp_path / "run.npz", [0, np.nan, 1, 2], frames)
    with pytest.raises(InputError, match="non-decreasing"):
        record_frames(tmp_path / "run.npz", [0, 2, 1, 3], frames)
    bad = tmp_path / "bad.csv"
    bad.write_text("time,x\n0,1\n")
    with pytest.raises(InputError, match="header"):
        ReplayFrames(bad)
    np.savez(tmp_path / "other.npz", time=t)
    with pytest.raises(InputError, match="missing arrays"):
        ReplayFrames(tmp_path / "other.npz")
    record_frames(tmp_path / "empty.npz", np.zeros(0), np.zeros((0, 2, 4, 4)))
    with pytest.raises(InputError, match="no samples"):
        ReplayFrames(tmp_path / "empty.npz")
    with pytest.raises(InputError, match=".npz or .csv"):
        ReplayFrames(tmp_path / "run.json")
