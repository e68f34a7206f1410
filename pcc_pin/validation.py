"""Checks at the package's boundary: arrays of the right shape, finite, parameters in range."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .errors import InputError, NonFiniteError, ParameterError, ShapeError

# the package's one TOML reader (configs, scenes, recordings' column maps, calibrations),
# imported from here by the modules that read TOML
try:  # Python >= 3.11
    import tomllib  # noqa: F401
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 (the tomli dependency)
    import tomli as tomllib  # type: ignore[no-redef]  # noqa: F401


def as_vector(value: object, size: int, name: str, layout: str = "") -> np.ndarray:
    """Return ``value`` as a finite float vector of shape ``(size,)`` (``layout``: what the
    entries are, said after the shape in the error, e.g. "3 coordinates per segment").

    Raises:
        ShapeError: the value is not a vector of ``size`` numbers.
        NonFiniteError: it holds NaN or inf.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a vector of {size} numbers, got {value!r}") from exc
    if arr.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},)" + (f" ({layout})" if layout else "")
                         + f", got shape {arr.shape}")
    if not all_finite(arr):
        raise NonFiniteError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def all_finite(arr: np.ndarray) -> bool:
    """Whether every entry of the float array ``arr`` is finite. For up to 64 entries their
    sum in Python floats is finite when they all are (~0.2-0.9 us against
    ``np.isfinite(arr).all()``'s ~1.3 us: this runs several times a control tick; no numpy
    overflow warning); only when it is not (a NaN, an inf, or a sum beyond ~1e308) are the
    entries tested one by one."""
    flat = arr.ravel()
    if flat.size <= 64 and math.isfinite(sum(flat.tolist())):
        return True
    return bool(np.isfinite(flat).all())


def kernel_vector(value: object) -> np.ndarray:
    """``value`` as a fresh contiguous, writable float64 vector (what the compiled kernels
    take), or an empty one if it is not a vector of numbers: the kernel it goes to then
    reports its size by status, and the front end names it (the conversion at the kernels'
    boundary, :mod:`pcc_pin.model.boundary`; a state's own copy, ``ArmState``)."""
    try:
        arr = np.array(value, dtype=np.float64)  # a copy, always
    except (TypeError, ValueError):
        return np.empty(0)
    return arr if arr.ndim == 1 else np.empty(0)


_F64 = np.dtype(np.float64)
_ND = np.ndarray
_CW = 0x401  # numpy's C_CONTIGUOUS | WRITEABLE flag bits


def kernel_ready(shape: tuple[int, ...], *values: object) -> bool:
    """Whether every one of ``values`` is what the compiled kernels take as it is: a
    contiguous, writable float64 array of ``shape`` (numba types read-only and strided
    arrays apart). The per-tick check, kept to a few attribute reads per value."""
    for x in values:
        if type(x) is not _ND or x.dtype is not _F64 or x.shape != shape \
                or x.flags.num & _CW != _CW:  # type: ignore[union-attr]
            return False
    return True


def float_vector(value: object, size: int, name: str, layout: str = "") -> np.ndarray:
    """``value`` as the compiled kernels take it: a contiguous, writable float64 ``(size,)``
    array. One that is so already (:func:`kernel_ready`) passes as it is (its finiteness is
    then the kernel's check, by status); anything else is converted by :func:`as_vector`
    (checked, copied).

    Raises:
        ShapeError, NonFiniteError: as :func:`as_vector`, for a value that needs converting.
    """
    if kernel_ready((size,), value):
        return value  # type: ignore[return-value]
    return np.array(as_vector(value, size, name, layout), order="C")


def as_matrix(value: object, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return ``value`` as a finite float array of the given ``shape``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be an array of shape {shape}, got {value!r}") from exc
    if arr.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} must be finite")
    return arr


def as_transform(value: object, name: str) -> np.ndarray:
    """Return ``value`` as a 4x4 homogeneous transform with an orthonormal rotation."""
    T = as_matrix(value, (4, 4), name)
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ParameterError(f"{name} must have a proper rotation in its upper-left 3x3 block")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise ParameterError(f"{name} must have last row [0, 0, 0, 1], got {T[3].tolist()}")
    return T


def per_segment(
    value: float | Sequence[float], n_segments: int, name: str, *, positive: bool
) -> np.ndarray:
    """Broadcast a scalar or check a sequence of ``n_segments`` values.

    ``positive`` requires every value > 0; otherwise >= 0 is required.
    """
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if arr is None or arr.ndim > 1:
        raise ShapeError(f"{name} must be a number or a sequence of {n_segments} numbers")
    if arr.ndim == 0:
        arr = np.full(n_segments, float(arr))
    if arr.shape != (n_segments,):
        raise ShapeError(
            f"{name} must be a number or a sequence of {n_segments} numbers, got {arr.size}"
        )
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} must be finite, got {arr.tolist()}")
    if positive and np.any(arr <= 0):
        raise ParameterError(f"{name} must be > 0, got {arr.tolist()}")
    if not positive and np.any(arr < 0):
        raise ParameterError(f"{name} must be >= 0, got {arr.tolist()}")
    return arr


def output_file(path: str | os.PathLike[str], name: str) -> Path:
    """``path`` as a file that can be written: not a folder, and writable if it exists (a
    device such as ``/dev/null`` too), else its folder exists and is writable (checked before
    any work, so no run is lost to a bad path).

    Raises:
        InputError: naming ``name`` and the path.
    """
    p = Path(path).expanduser()
    folder = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise InputError(f"{name}: {str(p)!r} is a folder, expected a file path")
    if not folder.is_dir():
        raise InputError(f"{name}: folder {str(folder)!r} does not exist")
    if not os.access(p if p.exists() else folder, os.W_OK):
        raise InputError(f"{name}: {str(p)!r} is not writable")
    return p


def writable_folder(path: str | os.PathLike[str], name: str) -> Path:
    """``path`` as a folder to write into (made later, by whoever writes), checked without
    making anything: not a file, and its nearest existing ancestor a folder this process can
    write into.

    Raises:
        InputError: naming ``name``, the path and what is expected.
    """
    folder = Path(path).expanduser()
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{name}: {str(folder)!r} is a file, expected a folder (created if "
                         "missing)")
    base = folder
    while not base.exists() and base.parent != base:
        base = base.parent
    if not base.is_dir():
        raise InputError(f"{name}: cannot create the folder {str(folder)!r}: {str(base)!r} "
                         "is a file")
    if not os.access(base, os.W_OK | os.X_OK):
        raise InputError(f"{name}: cannot create the folder {str(folder)!r}: {str(base)!r} "
                         "is not writable")
    return folder


def positive_int(value: object, name: str) -> int:
    """``value`` as an int >= 1, or a :class:`ParameterError` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name} must be an integer >= 1, got {value!r}")
    if value < 1:
        raise ParameterError(f"{name} must be an integer >= 1, got {value}")
    return int(value)


def positive_number(value: object, name: str, *, allow_zero: bool = False) -> float:
    """``value`` as a finite float > 0 (>= 0 with ``allow_zero``), or a
    :class:`ParameterError` naming ``name`` and the range."""
    bound = ">= 0" if allow_zero else "> 0"
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be a number {bound}, got {value!r}") from exc
    if not math.isfinite(x) or x < 0.0 or (x == 0.0 and not allow_zero):
        raise ParameterError(f"{name} must be a finite number {bound}, got {value!r}")
    return x
