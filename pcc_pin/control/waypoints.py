"""References from files: timestamped tip or configuration waypoints, interpolated smoothly.

File formats (the kind of waypoint is read from the names):

* **CSV**: lines starting with ``#`` are comments; the first other line is the header, then
  one waypoint per line, comma-separated:

  - ``t,x,y,z``: tip positions [m] in the world frame (that of ``arm.base``);
  - ``t,phi_1,theta_1,...,phi_n,theta_n``: configurations in the paper's coordinates [rad];
  - ``t,theta_x1,theta_y1,...,theta_xn,theta_yn``: curvature vectors [rad] (``theta_xy``).

* **NPZ**: an array ``t`` ``(T,)`` and either ``tip`` ``(T, 3)`` [m] or ``q`` ``(T, 2n)``
  [rad] with ``coordinates`` (a string: ``"phi_theta"`` or ``"theta_xy"``).

``t`` [s] counts from the start of the run and must increase strictly; at least two
waypoints. Between them the reference is a quintic spline through every waypoint with zero
velocity and acceleration at the first and the last
(:func:`scipy.interpolate.make_interp_spline`, ``k = 5``, clamped ends): position, velocity
and acceleration are continuous, also where it holds the first waypoint before ``t_0`` and the
last after ``t_N`` (with two waypoints it is the minimum-jerk move between them). A spline
overshoots between waypoints that turn sharply: place them densely enough (or check the
curve, :func:`Waypoints.sample`).

:func:`waypoint_reference` makes a :data:`~pcc_pin.control.trajectories.Reference`
(``t -> (x, dx, ddx)``): tip targets (3,) go through the IK like the lemniscate (the pipeline
blends them in from the arm's initial tip over its ``blend_time``), configurations (2n,) are
converted to the arm's coordinates.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, NonFiniteError, ShapeError
from ..model.charts import COORDINATES, convert, get_chart
from .trajectories import Reference

__all__ = ["Waypoints", "load_waypoints", "waypoint_reference"]


@dataclass(frozen=True)
class Waypoints:
    """Timestamped waypoints: ``t`` (T,) [s], ``x`` (T, 3) tip [m] or (T, 2n) configuration
    [rad] in ``coordinates`` (None for tips)."""

    t: np.ndarray
    x: np.ndarray
    kind: str  # "tip" | "configuration"
    coordinates: str | None = None
    source: str = "<array>"

    def __post_init__(self) -> None:
        t, x = np.asarray(self.t, dtype=float), np.asarray(self.x, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ShapeError(f"{self.source}: t must have at least 2 waypoints, got shape "
                             f"{t.shape}")
        if x.ndim != 2 or x.shape[0] != t.size:
            raise ShapeError(f"{self.source}: waypoints must have shape ({t.size}, d), got "
                             f"{x.shape}")
        if self.kind == "tip" and x.shape[1] != 3:
            raise ShapeError(f"{self.source}: tip waypoints have 3 columns (x, y, z), got "
                             f"{x.shape[1]}")
        if self.kind == "configuration" and (x.shape[1] % 2 or self.coordinates not in
                                             COORDINATES):
            raise ShapeError(f"{self.source}: configuration waypoints need 2n columns and "
                             f"coordinates in {COORDINATES}, got {x.shape[1]} columns, "
                             f"{self.coordinates!r}")
        if self.kind not in ("tip", "configuration"):
            raise InputError(f"kind must be 'tip' or 'configuration', got {self.kind!r}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
            raise NonFiniteError(f"{self.source}: waypoints must be finite")
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise InputError(f"{self.source}: t must increase strictly, got t = {t[k]:g} then "
                             f"{t[k + 1]:g} (waypoints {k} and {k + 1})")
        if t[0] < 0:
            raise InputError(f"{self.source}: t counts from the run's start: expected >= 0, "
                             f"got {t[0]:g}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "x", x)

    @property
    def dim(self) -> int:
        return int(self.x.shape[1])

    @property
    def n_segments(self) -> int | None:
        """Segments of configuration waypoints (None for tips)."""
        return None if self.kind == "tip" else self.dim // 2

    def spline(self):  # -> scipy.interpolate.BSpline
        """The quintic through the waypoints with zero velocity and acceleration at both ends."""
        from scipy.interpolate import make_interp_spline

        zero = np.zeros(self.dim)
        return make_interp_spline(self.t, self.x, k=5,
                                  bc_type=([(1, zero), (2, zero)], [(1, zero), (2, zero)]))

    def sample(self, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
        """The interpolated curve every ``dt`` [s] over ``[t_0, t_N]``: ``(t, x)``."""
        t = np.arange(self.t[0], self.t[-1] + 0.5 * dt, dt)
        return t, self.spline()(np.clip(t, self.t[0], self.t[-1]))


def _names(n: int, coordinates: str) -> list[str]:
    return get_chart(coordinates).names(n)


def _kind_of(header: list[str], source: str) -> tuple[str, str | None]:
    cols = header[1:]
    if header[:1] != ["t"]:
        raise InputError(f"{source}: the header must start with t, got {','.join(header)}")
    if cols == ["x", "y", "z"]:
        return "tip", None
    n = len(cols) // 2
    for coords in COORDINATES:
        if n and cols == _names(n, coords):
            return "configuration", coords
    raise InputError(f"{source}: header must be t,x,y,z (tip [m]), t,phi_1,theta_1,...,"
                     f"phi_n,theta_n or t,theta_x1,theta_y1,... ([rad]), got {','.join(header)}")


def _load_csv(path: Path) -> Waypoints:
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(line for line in f if not line.lstrip().startswith("#"))
                if r and any(c.strip() for c in r)]
    if not rows:
        raise InputError(f"{path}: empty file (expected a header such as t,x,y,z)")
    header = [c.strip() for c in rows[0]]
    kind, coords = _kind_of(header, str(path))
    for k, r in enumerate(rows[1:]):
        if len(r) != len(header):
            raise ShapeError(f"{path}: waypoint {k} has {len(r)} values, the header "
                             f"{len(header)}")
    try:
        data = np.array([[float(c) for c in r] for r in rows[1:]], dtype=float)
    except ValueError as exc:
        raise InputError(f"{path}: non-numeric value: {exc}") from None
    data = data.reshape(-1, len(header))
    return Waypoints(data[:, 0], data[:, 1:], kind, coords, str(path))


def _load_npz(path: Path) -> Waypoints:
    try:
        z = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not an .npz archive: {exc}") from None
    with z:
        if "t" not in z.files or ("tip" in z.files) == ("q" in z.files):
            raise InputError(f"{path}: expected arrays t and either tip (T, 3) or q (T, 2n) "
                             f"with coordinates, got {sorted(z.files)}")
        if "tip" in z.files:
            return Waypoints(z["t"], z["tip"], "tip", None, str(path))
        if "coordinates" not in z.files:
            raise InputError(f"{path}: q needs coordinates ('phi_theta' or 'theta_xy')")
        return Waypoints(z["t"], z["q"], "configuration", str(z["coordinates"]), str(path))


def load_waypoints(path: str | Path) -> Waypoints:
    """Read a waypoint file (``.csv`` or ``.npz``, module docstring).

    Raises:
        InputError (ShapeError, NonFiniteError): a missing file, another suffix, a wrong
            header or shape, non-finite values, times not increasing.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"waypoint file {str(path)!r} does not exist")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return _load_csv(path)
    if suffix == ".npz":
        return _load_npz(path)
    raise InputError(f"waypoint file must end in .csv or .npz, got {path.name!r}")


class _SplineReference:
    """``t -> (x, dx, ddx)`` of a waypoint spline, held at its ends (see the module doc)."""

    def __init__(self, waypoints: Waypoints, coordinates: str | None) -> None:
        spl = waypoints.spline()
        self.waypoints = waypoints
        self._pp = [spl, spl.derivative(1), spl.derivative(2)]
        self._t0, self._t1 = float(waypoints.t[0]), float(waypoints.t[-1])
        self._ends = (waypoints.x[0].copy(), waypoints.x[-1].copy())
        self._source = waypoints.coordinates
        self._target = coordinates
        self._previous: np.ndarray | None = None

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        zero = np.zeros(self.waypoints.dim)
        if t <= self._t0:
            x, dx, ddx = self._ends[0].copy(), zero, zero.copy()
        elif t >= self._t1:
            x, dx, ddx = self._ends[1].copy(), zero, zero.copy()
        else:
            x, dx, ddx = (np.asarray(p(t), dtype=float) for p in self._pp)
        if self._target is None or self._source == self._target:
            return x, dx, ddx
        out = convert(x, dx, ddx, self._source, self._target, previous=self._previous)
        self._previous = np.asarray(out[0], dtype=float)
        return out


def waypoint_reference(waypoints: Waypoints | str | Path, coordinates: str | None = None
                       ) -> Reference:
    """A reference through ``waypoints`` (a :class:`Waypoints` or a file): tip targets as they
    are, configurations converted to ``coordinates`` (default: the file's own).

    Raises:
        InputError: a bad file (:func:`load_waypoints`) or unknown ``coordinates``.
    """
    wp = waypoints if isinstance(waypoints, Waypoints) else load_waypoints(waypoints)
    if coordinates is not None and coordinates not in COORDINATES:
        raise InputError(f"coordinates must be one of {COORDINATES}, got {coordinates!r}")
    return _SplineReference(wp, None if wp.kind == "tip" else coordinates)
