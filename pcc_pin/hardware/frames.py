"""Frame sources: where the closed loop gets the world transforms of ``S_0 .. S_n``.

One interface, :class:`FrameSource`: ``read() -> (timestamp [s], [T_0, .., T_n])`` with each
``T_i`` a 4x4 homogeneous transform in the world (the base frame first), plus ``close()`` and
the context manager. ``read()`` returns whatever it has, at once: a source never blocks waiting
for a fresh sample, never invents one, and passes NaN transforms (a lost marker body) through.
The loop decides what is stale (the timestamp did not advance) or invalid (NaN).

Sources here:

* :class:`PlantFrames`: a simulated plant (``timestamp = plant.time``).
* :class:`ReplayFrames`: a recording, ``.npz`` or ``.csv`` (written by :func:`record_frames`),
  in metres or millimetres (``units``; the loop works in metres).

* :class:`~pcc_pin.hardware.mocap.MotionCaptureFrames`: live motion capture (OptiTrack,
  Vicon, Qualisys, VRPN through libmotioncapture), in its own module.

Another system: subclass :class:`FrameSource`, keep the newest sample (out of the loop's way:
a process or a thread of the vendor SDK), and make ``read()`` return it without blocking: a
timestamp in seconds that advances only with a new sample, one world transform per rigid body
mapped in order to ``S_0 .. S_n``, NaN-filled 4x4 arrays for bodies the system lost, metres.
Import the SDK lazily and fail with an install hint when it is missing.

Recording formats:

* ``.npz``: arrays ``t`` ``(T,)`` [s] and ``frames`` ``(T, n+1, 4, 4)``.
* ``.csv``: a header ``t,f0_00,f0_01,..,f0_33,f1_00,..,f{n}_33`` then one row per sample:
  ``t`` [s] and the 16 entries of each frame, row-major (``fK_RC`` is row R, column C of
  ``T_K``); values with 17 significant digits, ``nan`` for a lost frame.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from types import TracebackType
from typing import TypeVar

import numpy as np

from ..errors import HardwareError, InputError, NonFiniteError, ShapeError
from ..sim.plant import Plant

_S = TypeVar("_S", bound="FrameSource")

#: Length units of a recording or a capture system, as factors to metres.
UNITS = {"m": 1.0, "mm": 1e-3}


class FrameSource(ABC):
    """A source of timestamped world frames ``S_0 .. S_n``."""

    @abstractmethod
    def read(self) -> tuple[float, list[np.ndarray]]:
        """The newest sample: ``(timestamp [s], n+1 arrays of shape (4, 4))``, never blocking."""

    def close(self) -> None:  # noqa: B027 - optional hook, not abstract
        """Release the source (idempotent). The default has nothing to release."""

    def __enter__(self: _S) -> _S:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class PlantFrames(FrameSource):
    """Frames of a simulated plant: ``(plant.time, plant.frames())``."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant

    def read(self) -> tuple[float, list[np.ndarray]]:
        return float(self.plant.time), [np.array(T, dtype=float) for T in self.plant.frames()]


def _csv_header(n_frames: int) -> list[str]:
    return ["t"] + [f"f{k}_{r}{c}" for k in range(n_frames) for r in range(4) for c in range(4)]


def _check_recording(t: object, frames: object) -> tuple[np.ndarray, np.ndarray]:
    """``t`` as ``(T,)`` finite and non-decreasing, ``frames`` as ``(T, n+1, 4, 4)``."""
    t_arr = np.asarray(t, dtype=float)
    f_arr = np.asarray(frames, dtype=float)
    if t_arr.ndim != 1:
        raise ShapeError(f"t must have shape (T,), got shape {t_arr.shape}")
    if f_arr.ndim != 4 or f_arr.shape[0] != t_arr.size or f_arr.shape[2:] != (4, 4) \
            or f_arr.shape[1] < 1:
        raise ShapeError(f"frames must have shape ({t_arr.size}, n+1, 4, 4), got shape "
                         f"{f_arr.shape}")
    if not np.all(np.isfinite(t_arr)):
        raise NonFiniteError("t must be finite")
    if np.any(np.diff(t_arr) < 0):
        raise InputError("t must be non-decreasing")
    return t_arr, f_arr


def record_frames(path: str | Path, t: object, frames: object) -> None:
    """Write a recording: ``t`` ``(T,)`` [s], ``frames`` ``(T, n+1, 4, 4)``; format by suffix.

    NaN frames (lost bodies) are stored as they are.

    Raises:
        InputError: unknown suffix (``.npz`` and ``.csv`` are known), or malformed arrays.
    """
    path = Path(path)
    t_arr, f_arr = _check_recording(t, frames)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        np.savez(path, t=t_arr, frames=f_arr)
    elif suffix == ".csv":
        n_frames = f_arr.shape[1]
        with open(path, "w") as f:
            f.write(",".join(_csv_header(n_frames)) + "\n")
            flat = np.column_stack([t_arr, f_arr.reshape(t_arr.size, 16 * n_frames)])
            np.savetxt(f, flat, delimiter=",", fmt="%.17g")
    else:
        raise InputError(f"path must end in .npz or .csv, got {path.name!r}")


def load_frames(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a recording (``.npz`` or ``.csv``): ``t`` ``(T,)`` and ``frames`` ``(T, n+1, 4, 4)``.

    Raises:
        InputError: unknown suffix, missing arrays, wrong header or shapes.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        with np.load(path) as data:
            missing = {"t", "frames"} - set(data.files)
            if missing:
                raise InputError(f"{path}: missing arrays {sorted(missing)} (needs t, frames)")
            return _check_recording(data["t"], data["frames"])
    if suffix == ".csv":
        with open(path) as f:
            header = f.readline().strip().split(",")
            n_frames = (len(header) - 1) // 16
            if n_frames < 1 or header != _csv_header(n_frames):
                raise InputError(f"{path}: header must be t,f0_00,..,f0_33,..,f{{n}}_33 "
                                 f"(16 values per frame), got {len(header)} columns")
            try:
                flat = np.loadtxt(f, delimiter=",", ndmin=2)
            except ValueError as exc:
                raise InputError(f"{path}: malformed row: {exc}") from exc
        if flat.size == 0:
            flat = np.zeros((0, len(header)))
        if flat.shape[1] != len(header):
            raise ShapeError(f"{path}: rows must have {len(header)} values, got {flat.shape[1]}")
        return _check_recording(flat[:, 0], flat[:, 1:].reshape(-1, n_frames, 4, 4))
    raise InputError(f"path must end in .npz or .csv, got {path.name!r}")


class ReplayFrames(FrameSource):
    """Replay a recording, one sample per :meth:`read`; ``units``: its length unit, a key of
    :data:`UNITS` (translations are converted to metres).

    After the last sample, ``read()`` keeps returning it (same timestamp: the loop sees a
    stale source) and :attr:`exhausted` is True. :meth:`rewind` starts over.
    """

    def __init__(self, path: str | Path, units: str = "m") -> None:
        if units not in UNITS:
            raise InputError(f"units must be one of {sorted(UNITS)}, got {units!r}")
        self.path = Path(path)
        self.t, self.frames = load_frames(self.path)
        self.frames[:, :, :3, 3] *= UNITS[units]
        if self.t.size == 0:
            raise InputError(f"{self.path}: the recording has no samples")
        self.n_segments = self.frames.shape[1] - 1
        self._k = 0
        self._closed = False

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def exhausted(self) -> bool:
        """True once the last sample has been returned."""
        return self._k >= self.t.size

    def rewind(self) -> None:
        """Start again from the first sample."""
        self._k = 0

    def read(self) -> tuple[float, list[np.ndarray]]:
        if self._closed:
            raise HardwareError(f"ReplayFrames({self.path.name}) is closed")
        k = min(self._k, self.t.size - 1)
        self._k = min(self._k + 1, self.t.size)
        return float(self.t[k]), [T.copy() for T in self.frames[k]]

    def close(self) -> None:
        self._closed = True
