"""Reading and checking closed-loop logs for the viewer (duck-typed, or an ``.npz`` file)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from ..errors import InputError, NonFiniteError, ShapeError
from ..model.charts import Chart


class ArmLike(Protocol):
    """What the viewer needs of a :class:`pcc_pin.SoftArm`."""

    n_segments: int
    nq: int
    lengths: np.ndarray
    base: np.ndarray
    coordinates: str
    chart: Chart

    def frames(self, q: np.ndarray) -> list[np.ndarray]: ...


@dataclass(frozen=True)
class ReplayLog:
    """The parts of a closed-loop log the viewer draws (arrays checked against one arm).

    ``t`` (T,) [s], ``q`` and ``q_des`` (T, 2n) in the arm's coordinates, ``tip`` and
    ``tip_des`` (T, 3) [m] in the arm's world frame.
    """

    t: np.ndarray
    q: np.ndarray
    q_des: np.ndarray
    tip: np.ndarray
    tip_des: np.ndarray


_KEYS = ("t", "q", "q_des", "tip", "tip_des")


def _read(log_or_path: object) -> tuple[dict[str, object], str]:
    """Attributes (or npz entries) of ``log_or_path`` and a name for messages."""
    if isinstance(log_or_path, (str, os.PathLike)):
        path = Path(log_or_path)
        if not path.is_file():
            raise InputError(f"log file {str(path)!r} does not exist")
        try:
            with np.load(path, allow_pickle=False) as data:
                return {k: data[k] for k in data.files}, f"log file {str(path)!r}"
        except (OSError, ValueError) as exc:
            raise InputError(f"log file {str(path)!r} is not a readable .npz log: {exc}") from exc
    fields = {}
    for key in (*_KEYS, "n_segments", "coordinates"):
        if hasattr(log_or_path, key):
            fields[key] = getattr(log_or_path, key)
    return fields, "log"


def as_replay_log(log_or_path: object, arm: ArmLike) -> ReplayLog:
    """Check a log (object with ``t, q, q_des, tip, tip_des`` or an ``.npz`` path) against ``arm``.

    Raises:
        InputError: missing file or field, or metadata (``n_segments``, ``coordinates``) that
            does not match the arm.
        ShapeError: arrays of the wrong shape (e.g. a log of an arm with other segment count).
        NonFiniteError: NaN/inf in the arrays.
    """
    fields, name = _read(log_or_path)
    missing = [k for k in _KEYS if k not in fields]
    if missing:
        raise InputError(f"{name} lacks {', '.join(missing)} (needs {', '.join(_KEYS)})")
    n, nq = arm.n_segments, arm.nq
    if "n_segments" in fields:
        n_log = int(np.asarray(fields["n_segments"]))
        if n_log != n:
            raise InputError(f"{name} has n_segments = {n_log} but the arm has {n} segments")
    if "coordinates" in fields:
        coords = str(np.asarray(fields["coordinates"]))
        if coords != arm.coordinates:
            raise InputError(
                f"{name} uses coordinates {coords!r} but the arm uses {arm.coordinates!r}"
            )
    arrays = {}
    for key in _KEYS:
        try:
            arrays[key] = np.asarray(fields[key], dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"{name}: {key} is not a numeric array") from exc
    t = arrays["t"]
    if t.ndim != 1 or len(t) < 1:
        raise ShapeError(f"{name}: t must have shape (T,) with T >= 1, got {t.shape}")
    expected = {
        "q": (len(t), nq),
        "q_des": (len(t), nq),
        "tip": (len(t), 3),
        "tip_des": (len(t), 3),
    }
    for key, shape in expected.items():
        if arrays[key].shape != shape:
            raise ShapeError(
                f"{name}: {key} must have shape {shape} for this {n}-segment arm, "
                f"got {arrays[key].shape}"
            )
    for key, arr in arrays.items():
        if not np.all(np.isfinite(arr)):
            raise NonFiniteError(f"{name}: {key} holds NaN or inf")
    if np.any(np.diff(t) < 0):
        raise InputError(f"{name}: t must be non-decreasing")
    return ReplayLog(**arrays)
