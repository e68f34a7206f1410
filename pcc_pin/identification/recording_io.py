"""Recordings of a real arm in: a column map (TOML), the rest calibration, ``q`` from positions.

Column map (TOML; paths relative to the file)::

    [recording]
    observations = "observations_controlled_1.csv"  # CSV with a header row, or .npz
    inputs_file = "control_inputs_controlled_1.csv"   # optional: inputs in another file
    rest = "observations_zeros_0g.csv"               # optional: a rest recording
    rate = 100.0            # samples per second [Hz]
    axes = "y_up"           # "y_up" (x, y, z) -> world (x, -z, y) or "z_up"
    position_unit = "m"     # "m" or "mm"
    input_unit = "deg"      # "deg" or "rad"
    input_lead = 0          # input row k acts from observation row k + lead (1: "observation
                            # row k+1 follows input row k" of a separate inputs file)
    rows = [0, 15000]       # optional: the rows used [start, stop)
    [bodies]
    positions = [["x1", "y1", "z1"], ["x2", "y2", "z2"], ["x3", "y3", "z3"]]  # S_1 .. S_n
    [inputs]
    columns = ["phi1", "phi2", "phi3", "phi4", "phi5", "phi6"]

A ``.npz`` holds one array per column name. Quaternions are not needed (and not read): the
positions of the segment ends determine the PCC chain.

Rest calibration (:func:`calibrate_rest`). At rest (inputs 0) the arm is taken as straight:
``S_0``'s z axis is the principal direction of the bodies' mean positions (pointing from the
first body to the last), ``S_0``'s origin sits on that line such that the bodies' distances
along it match the cumulative segment lengths on average, its x axis is the world's x made
perpendicular to z (the tendons' angles are fitted relative to it). Each body's offset from
its segment end, ``o_i = R_0^T (p_i - (p_0 + z_0 sum_{k <= i} L_k))`` [m], is then a
constant in ``S_i`` (a rigid body on a disk). From positions alone, a body's lateral offset
and a tilt of the base are the same thing at rest: the calibration puts the base on the line
of best fit, and the offsets take the rest (the calibrated straight chain reproduces the rest
positions exactly; the base is exact when the offsets are along the axis).

Configurations from positions (:func:`chord_configurations`). A PCC segment's end seen from
its base frame lies in the bending plane, at ``(L/theta) (1 - cos theta, sin theta)``: the
chord makes the angle ``theta/2`` with the base z axis, whatever ``L``. So, segment by
segment from the base, with ``d`` the chord (the segment ends' difference) in ``S_{i-1}``:

    phi_i = atan2(d_y, d_x),   theta_i = 2 atan2(hypot(d_x, d_y), d_z)

and ``S_i``'s rotation is ``R_{i-1} Rz(phi) Ry(theta) Rz(-phi)``. Without orientations the
segment ends are the bodies' positions less ``R_i o_i``, which needs ``R_i``: a fixed point,
started at the rest rotations, eight sweeps (offsets of a few mm against segments of ~0.1 m:
exact to 1e-9 rad in the tests, one sweep is off by ~1e-4). The chord's length is not used
(inextensible arms): without orientations the estimator reads each segment's bend from its
chord's direction; a segment that is not constant-curvature (or that twists) is projected
onto the nearest PCC shape in that sense, and an error in one segment's rotation tilts the
chords after it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import ConfigError, InputError, ShapeError
from ..validation import tomllib

__all__ = ["Recording", "RestCalibration", "calibrate_rest", "chord_configurations",
           "interpolate_readbacks",
           "chord_lengths", "chord_shapes", "load_recording"]

#: World = M @ recorded for each axis convention (``y_up``: a right-handed turn, z up).
AXES = {"z_up": np.eye(3), "y_up": np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])}
_UNITS = {"m": 1.0, "mm": 1e-3}
_ANGLES = {"rad": 1.0, "deg": np.pi / 180}


@dataclass(frozen=True)
class Recording:
    """A recording in SI units and a z-up world.

    Attributes:
        positions: (N, n, 3) [m], body ``i`` on the end of segment ``i + 1``.
        inputs: (N, m) inputs [rad for motor angles], ``inputs[k]`` held from sample k.
        rate: samples per second [Hz].
        rest: the rest recording's positions (M, n, 3) [m], if the map names one.
    """

    positions: np.ndarray
    inputs: np.ndarray
    rate: float
    rest: np.ndarray | None = None

    @property
    def dt(self) -> float:
        """Sampling period [s]."""
        return 1.0 / self.rate

    def part(self, start: int, stop: int) -> Recording:
        """Samples ``[start, stop)`` (a training or a held-out part)."""
        return Recording(self.positions[start:stop], self.inputs[start:stop], self.rate,
                         self.rest)


def _columns(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise ConfigError(f"recording file {str(path)!r} does not exist")
    if path.suffix == ".npz":
        with np.load(path) as z:
            return {k: np.asarray(z[k], dtype=float) for k in z.files}
    a = np.genfromtxt(path, delimiter=",", names=True)
    return {k: np.asarray(a[k], dtype=float) for k in a.dtype.names}


def _pick(cols: dict[str, np.ndarray], names: list[str], path: Path) -> np.ndarray:
    missing = [c for c in names if c not in cols]
    if missing:
        raise ConfigError(f"{path.name} has no column(s) {missing} (it has {sorted(cols)})")
    return np.column_stack([cols[c] for c in names])


def _get(table: dict, key: str, kinds: tuple[type, ...], where: str, default: object = None
         ) -> object:
    if key not in table:
        if default is None:
            raise ConfigError(f"[{where}] needs the key {key!r}")
        return default
    if not isinstance(table[key], kinds):
        raise ConfigError(f"[{where}] {key} must be {' or '.join(k.__name__ for k in kinds)},"
                          f" got {table[key]!r}")
    return table[key]


def load_recording(config: str | Path, data_dir: str | Path | None = None) -> Recording:
    """The recording a column map (TOML, module docstring) describes; its file names are
    relative to ``data_dir`` (default: the map's folder: one map for every copy of a data
    set).

    Raises:
        ConfigError: a missing file, key or column, or an unknown unit/axis name.
    """
    path = Path(config)
    if not path.is_file():
        raise ConfigError(f"column map {str(path)!r} does not exist")
    with open(path, "rb") as fh:
        try:
            doc = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: {exc}") from None
    rec, bodies, inputs = (doc.get(k, {}) for k in ("recording", "bodies", "inputs"))
    here = path.parent if data_dir is None else Path(data_dir)
    obs_path = here / str(_get(rec, "observations", (str,), "recording"))
    rate = float(_get(rec, "rate", (int, float), "recording"))  # type: ignore[arg-type]
    if not rate > 0:
        raise ConfigError(f"[recording] rate must be > 0 [Hz], got {rate}")
    axes = str(_get(rec, "axes", (str,), "recording", "z_up"))
    unit = str(_get(rec, "position_unit", (str,), "recording", "m"))
    iunit = str(_get(rec, "input_unit", (str,), "recording", "rad"))
    for name, value, known in (("axes", axes, AXES), ("position_unit", unit, _UNITS),
                               ("input_unit", iunit, _ANGLES)):
        if value not in known:
            raise ConfigError(f"[recording] {name} must be one of {sorted(known)}, got "
                              f"{value!r}")
    lead = int(_get(rec, "input_lead", (int,), "recording", 0))  # type: ignore[arg-type]
    pos_cols = _get(bodies, "positions", (list,), "bodies")
    in_cols = _get(inputs, "columns", (list,), "inputs")
    obs = _columns(obs_path)
    in_src = (_columns(here / str(rec["inputs_file"])) if "inputs_file" in rec else obs)
    M = AXES[axes] * _UNITS[unit]

    def positions(cols: dict[str, np.ndarray], p: Path) -> np.ndarray:
        P = np.stack([_pick(cols, list(b), p) for b in pos_cols], axis=1)  # type: ignore[union-attr]
        return P @ M.T

    P = positions(obs, obs_path)
    U = _pick(in_src, list(in_cols), obs_path) * _ANGLES[iunit]  # type: ignore[arg-type]
    # align: inputs[k] acts from observation row k (input row k - lead)
    n = min(P.shape[0], U.shape[0] + lead) - lead
    P, U = P[lead: lead + n], U[:n]
    if "rows" in rec:
        a, b = (int(x) for x in rec["rows"])
        P, U = P[a:b], U[a:b]
    rest = None
    if "rest" in rec:
        rp = here / str(rec["rest"])
        rest = positions(_columns(rp), rp)
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(U))):
        raise InputError(f"{obs_path.name}: the recording holds NaN or inf values")
    return Recording(P, U, rate, rest)


@dataclass(frozen=True)
class RestCalibration:
    """``base`` (4x4 world pose of ``S_0``) and the bodies' ``offsets`` (n, 3) [m] in
    ``S_i``; ``spread``: the rest positions' largest distance from their mean [m]."""

    base: np.ndarray
    offsets: np.ndarray
    spread: float


def interpolate_readbacks(inputs: np.ndarray) -> np.ndarray:
    """Measured angles (N, m) interpolated linearly between the samples where they change:
    servos that report their position every few samples and hold it in between (the ASL
    trunk's: every ~5) while they move smoothly. Non-causal by one report (the next one is
    used): fine for fitting and for open-loop prediction of a recorded run."""
    U = np.asarray(inputs, dtype=float)
    out, t = np.empty_like(U), np.arange(len(U))
    for j in range(U.shape[1]):
        changed = np.concatenate([[0], np.flatnonzero(np.diff(U[:, j]) != 0) + 1])
        out[:, j] = np.interp(t, changed, U[changed, j])
    return out


def calibrate_rest(rest_positions: np.ndarray, lengths: np.ndarray) -> RestCalibration:
    """The base frame and the body offsets from a rest recording (module docstring).

    Args:
        rest_positions: (M, n, 3) [m] in the world (z up), the arm still and straight.
        lengths: the segment lengths ``L_i`` [m] (n,).
    """
    P = np.asarray(rest_positions, dtype=float)
    L = np.asarray(lengths, dtype=float)
    if P.ndim != 3 or P.shape[1:] != (L.size, 3) or P.shape[0] < 1:
        raise ShapeError(f"rest_positions must have shape (M, {L.size}, 3), got {P.shape}")
    mean = P.mean(axis=0)
    spread = float(np.linalg.norm(P - mean, axis=-1).max())
    centre = mean.mean(axis=0)
    cum = np.cumsum(L)
    if L.size == 1:
        z = np.array([0.0, 0.0, -1.0])  # one body: hanging straight down
    else:
        z = np.linalg.svd(mean - centre)[2][0]
        z = z * np.sign(z @ (mean[-1] - mean[0]))
    along = (mean - centre) @ z
    origin = centre + z * float(np.mean(along - cum))
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - z[1] * z
    x /= np.linalg.norm(x)
    R0 = np.column_stack([x, np.cross(z, x), z])
    base = np.eye(4)
    base[:3, :3], base[:3, 3] = R0, origin
    offsets = (mean - origin - np.outer(cum, z)) @ R0
    return RestCalibration(base, offsets, spread)


def _bend(c: np.ndarray) -> np.ndarray:
    """``Rz(phi) Ry(theta) Rz(-phi)`` of curvature vectors (N, 2) = ``exp([(-cy, cx, 0)])``."""
    return Rotation.from_rotvec(np.column_stack([-c[:, 1], c[:, 0], np.zeros(len(c))])
                                ).as_matrix()


def chord_lengths(positions: np.ndarray, calibration: RestCalibration) -> np.ndarray:
    """Segment lengths [m] (n,) from a recording of bent shapes: a PCC arc of length ``L``
    bent by ``theta`` has the chord ``L sinc(theta/2)``, so each sample gives
    ``L_i = |chord_i| / sinc(theta_i/2)``; the median over the samples (robust to the
    samples where a real segment is not constant-curvature). The base stays the
    calibration's (its height and the first length trade off in positions alone)."""
    return chord_shapes(positions, calibration)[1]


def chord_shapes(positions: np.ndarray, calibration: RestCalibration
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``(q (N, 2n), lengths (n,))``: :func:`chord_configurations` and
    :func:`chord_lengths` of the same positions, from one fixed point."""
    P = np.asarray(positions, dtype=float)
    Q, ends = _chords(P, calibration, 8)
    starts = np.concatenate([np.broadcast_to(calibration.base[:3, 3], (len(P), 1, 3)),
                             ends[:, :-1]], axis=1)
    theta = np.hypot(Q[:, 0::2], Q[:, 1::2])
    return Q, np.median(np.linalg.norm(ends - starts, axis=-1)
                        / np.sinc(theta / (2 * np.pi)), axis=0)


def chord_configurations(positions: np.ndarray, calibration: RestCalibration,
                         sweeps: int = 8) -> np.ndarray:
    """``q`` (N, 2n) in ``theta_xy`` of the bodies' positions (N, n, 3) [m] (module
    docstring: each segment's chord, the offsets by a fixed point of ``sweeps`` sweeps)."""
    return _chords(np.asarray(positions, dtype=float), calibration, sweeps)[0]


def _chords(P: np.ndarray, calibration: RestCalibration, sweeps: int
            ) -> tuple[np.ndarray, np.ndarray]:
    """``(q (N, 2n), segment ends (N, n, 3))`` of :func:`chord_configurations`."""
    n = calibration.offsets.shape[0]
    if P.ndim != 3 or P.shape[1:] != (n, 3):
        raise ShapeError(f"positions must have shape (N, {n}, 3), got {P.shape}")
    N = P.shape[0]
    R0 = np.broadcast_to(calibration.base[:3, :3], (N, 3, 3))
    rot = [R0] * n
    Q = np.zeros((N, 2 * n))
    ends = np.zeros((N, n, 3))
    for _ in range(sweeps):
        R, start = R0, np.broadcast_to(calibration.base[:3, 3], (N, 3))
        for i in range(n):
            end = P[:, i] - np.einsum("nij,j->ni", rot[i], calibration.offsets[i])
            d = np.einsum("nji,nj->ni", R, end - start)
            phi = np.arctan2(d[:, 1], d[:, 0])
            theta = 2.0 * np.arctan2(np.hypot(d[:, 0], d[:, 1]), d[:, 2])
            Q[:, 2 * i], Q[:, 2 * i + 1] = theta * np.cos(phi), theta * np.sin(phi)
            R = R @ _bend(Q[:, 2 * i: 2 * i + 2])
            rot[i], start, ends[:, i] = R, end, end
    return Q, ends
