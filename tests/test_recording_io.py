"""Recordings in: the column map, the rest calibration and the chord estimator of ``q``
against PCC chains written in the tests (conftest's arcs)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import chain, rz

from pcc_pin.errors import ConfigError, ShapeError
from pcc_pin.identification.recording_io import (
    AXES,
    RestCalibration,
    calibrate_rest,
    chord_configurations,
    chord_lengths,
    chord_shapes,
    load_recording,
)

L = np.array([0.105, 0.095, 0.11])


def _base(rng: np.random.Generator) -> np.ndarray:
    """A hanging base (z down), tilted a little, x axis kept in the world's x-z plane."""
    T = np.eye(4)
    tilt = rng.uniform(-0.05, 0.05, 2)
    R = rz(0.0) @ np.diag([1.0, -1.0, -1.0])
    c, s = np.cos(tilt[0]), np.sin(tilt[0])
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ R
    T[:3, :3], T[:3, 3] = R, rng.uniform(-0.2, 0.2, 3)
    return T


def _bodies(q_pt: np.ndarray, base: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    F = chain(q_pt, L, base)
    return np.array([F[i + 1][:3, 3] + F[i + 1][:3, :3] @ offsets[i] for i in range(3)])


@pytest.mark.parametrize("seed", [2, 11, 40])
def test_rest_calibration_and_chords_recover_the_chain(seed: int) -> None:
    rng = np.random.default_rng(seed)
    base = _base(rng)
    offsets = rng.uniform(-0.004, 0.004, (3, 3))
    offsets[:, 2] -= offsets[:, 2].mean()  # the along-axis mean is not observable at rest
    rest = np.repeat(_bodies(np.zeros(6), base, offsets)[None], 5, axis=0)
    cal = calibrate_rest(rest, L)
    # the calibrated straight chain puts the bodies where they were at rest
    assert np.abs(_bodies(np.zeros(6), cal.base, cal.offsets) - rest[0]).max() < 1e-12
    # offsets along the axis only: S_0's z axis and origin are found exactly (lateral
    # offsets and a tilt of the base are one and the same at rest, from positions alone)
    axial = np.zeros((3, 3))
    axial[:, 2] = offsets[:, 2]
    cal = calibrate_rest(_bodies(np.zeros(6), base, axial)[None], L)
    assert np.abs(cal.base[:3, 2] - base[:3, 2]).max() < 1e-9
    assert np.abs(cal.base[:3, 3] - base[:3, 3]).max() < 1e-9
    assert np.abs(cal.offsets - axial).max() < 1e-9
    # bent shapes: the chord estimator returns q (theta_xy) to the fixed point's precision
    phi, theta = rng.uniform(-np.pi, np.pi, (20, 3)), rng.uniform(0.0, 1.0, (20, 3))
    P = np.array([_bodies(np.column_stack([p, t]).ravel(), base, offsets)
                  for p, t in zip(phi, theta)])
    true_cal = RestCalibration(base, offsets, 0.0)
    Q = chord_configurations(P, true_cal)
    expect = np.stack([theta * np.cos(phi), theta * np.sin(phi)], -1).reshape(20, 6)
    assert np.abs(Q - expect).max() < 1e-9
    assert np.abs(chord_lengths(P, true_cal) - L).max() < 1e-9
    Qs, Ls = chord_shapes(P, true_cal)  # both from one fixed point: the same floats
    assert np.array_equal(Qs, Q) and np.array_equal(Ls, chord_lengths(P, true_cal))
    # one sweep leaves the offsets' rotation wrong: the fixed point is what makes it exact
    assert np.abs(chord_configurations(P, true_cal, sweeps=1) - expect).max() > 1e-5
    with pytest.raises(ShapeError, match="positions"):
        chord_configurations(P[:, :2], true_cal)


def test_column_map(tmp_path) -> None:
    rng = np.random.default_rng(0)
    N = 12
    P = rng.normal(size=(N, 2, 3))
    U = rng.normal(size=(N, 2))
    head = "ID,x1,y1,z1,x2,y2,z2"
    np.savetxt(tmp_path / "obs.csv", np.column_stack([np.arange(N), P.reshape(N, 6) * 1e3]),
               delimiter=",", header=head, comments="")
    np.savetxt(tmp_path / "u.csv", np.column_stack([np.arange(N), np.rad2deg(U)]),
               delimiter=",", header="ID,u1,u2", comments="")
    (tmp_path / "map.toml").write_text(
        '[recording]\nobservations = "obs.csv"\ninputs_file = "u.csv"\nrate = 100.0\n'
        'axes = "y_up"\nposition_unit = "mm"\ninput_unit = "deg"\ninput_lead = 1\n'
        '[bodies]\npositions = [["x1", "y1", "z1"], ["x2", "y2", "z2"]]\n'
        '[inputs]\ncolumns = ["u1", "u2"]\n')
    rec = load_recording(tmp_path / "map.toml")
    assert rec.positions.shape == (N - 1, 2, 3) and rec.rate == 100.0
    # observation row k + 1 follows input row k; y up -> (x, -z, y)
    assert np.allclose(rec.positions, P[1:] @ AXES["y_up"].T)
    assert np.allclose(rec.inputs, U[:-1])
    # the same map kept elsewhere, read against this folder's files
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "map.toml").write_text((tmp_path / "map.toml").read_text())
    moved = load_recording(tmp_path / "maps" / "map.toml", tmp_path)
    assert np.array_equal(moved.positions, rec.positions)
    assert np.array_equal(moved.inputs, rec.inputs)
    with pytest.raises(ConfigError, match="does not exist"):
        load_recording(tmp_path / "maps" / "map.toml")
    (tmp_path / "bad.toml").write_text(
        (tmp_path / "map.toml").read_text().replace('"u2"]', '"u9"]'))
    with pytest.raises(ConfigError, match="u9"):
        load_recording(tmp_path / "bad.toml")
    (tmp_path / "bad2.toml").write_text(
        (tmp_path / "map.toml").read_text().replace('"y_up"', '"x_up"'))
    with pytest.raises(ConfigError, match="axes"):
        load_recording(tmp_path / "bad2.toml")
