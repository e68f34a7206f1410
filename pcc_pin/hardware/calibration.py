"""Motion-capture calibration: each rigid body's fixed offset to its frame ``S_i``.

Markers never sit exactly at ``S_i``: a rigid body ``i`` reports its own pose ``B_i``, and
``S_i = B_i O_i`` with a fixed offset ``O_i``. With the arm held straight and still, every
``S_i`` is known from the model, ``S_i = arm.frames(0)[i]`` (``S_0 = arm.base``, then the
straight segments along ``S_0``'s z axis), so

    O_i = mean(B_i)^-1 arm.frames(0)[i]

(the mean pose over ``duration`` seconds: positions averaged, rotations averaged by
:meth:`scipy.spatial.transform.Rotation.mean`). ``arm.base`` must be ``S_0``'s pose in the
capture's world, as the loop's base check assumes; the base body's offset then absorbs where
its markers sit. The arm must be still: a spread above ``max_spread`` [m] or
``max_spread_deg`` during the recording is refused.

Offsets file (TOML, written by :func:`write_offsets`, read by :func:`load_offsets`; the
config key ``frames.offsets`` names it)::

    [offsets]
    bodies = ["base", "seg1", "seg2", "tip"]     # the rigid bodies, S_0 .. S_n
    S_0 = [[r00, r01, r02, x], [r10, r11, r12, y], [r20, r21, r22, z], [0.0, 0.0, 0.0, 1.0]]
    S_1 = ...                                    # O_i: T_i = B_i O_i  [m]
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import HardwareError, InputError
from ..model.arm import SoftArm
from ..validation import tomllib
from .frames import FrameSource
from .signals import StopRequest
from .tomltext import dumps

__all__ = ["Calibration", "calibrate_offsets", "load_offsets", "main_mocap_calibrate",
           "write_offsets"]


@dataclass(frozen=True)
class Calibration:
    """Offsets ``O_i`` (n+1, 4, 4) and how steady the recording was."""

    offsets: np.ndarray
    n_samples: int
    spread: np.ndarray  # (n+1,) largest distance of a position from its mean [m]
    spread_deg: np.ndarray  # (n+1,) largest angle of a rotation from its mean [deg]

    def table(self, bodies: Sequence[str]) -> str:
        lines = [f"{'frame':>5}  {'body':<16} {'offset [mm]':>11} {'[deg]':>7}  "
                 f"{'spread [mm]':>11} {'[deg]':>6}"]
        for i, name in enumerate(bodies):
            O = self.offsets[i]
            ang = math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(O[:3, :3]) - 1) / 2))))
            lines.append(f"{'S_' + str(i):>5}  {name:<16} {1e3 * np.linalg.norm(O[:3, 3]):>11.2f}"
                         f" {ang:>7.2f}  {1e3 * self.spread[i]:>11.3f} "
                         f"{self.spread_deg[i]:>6.3f}")
        return "\n".join(lines)


def _record(source: FrameSource, duration: float, n_frames: int,
            stop: StopRequest | None = None) -> tuple[np.ndarray, int]:
    """Distinct samples of ``source`` over ``duration`` [s] (polled every millisecond)."""
    samples: list[np.ndarray] = []
    last = -math.inf
    end = time.monotonic() + duration
    while time.monotonic() < end:
        if stop is not None:
            stop.raise_if_requested("during the calibration: nothing written")
        stamp, F = source.read()
        if stamp > last:
            last = stamp
            A = np.asarray(F, dtype=float)
            if A.shape != (n_frames, 4, 4):
                raise HardwareError(f"the source gave {A.shape[0]} frames, the arm needs "
                                    f"{n_frames} (S_0..S_n)")
            samples.append(A)
        time.sleep(1e-3)
    return np.array(samples).reshape(-1, n_frames, 4, 4), len(samples)


def calibrate_offsets(source: FrameSource, arm: SoftArm, *, duration: float = 1.0,
                      min_samples: int = 10, max_spread: float = 0.002,
                      max_spread_deg: float = 1.0, stop: StopRequest | None = None
                      ) -> Calibration:
    """The offsets ``O_i = mean(B_i)^-1 arm.frames(0)[i]`` from ``duration`` [s] of ``source``
    (giving the bodies' raw poses: open it without offsets), the arm straight and still.

    Raises:
        HardwareError: fewer than ``min_samples`` distinct samples, a body lost (NaN), or
            the arm moving (spread above ``max_spread`` [m] / ``max_spread_deg``).
        SignalStop: a stop signal noted by ``stop`` (checked every millisecond).
    """
    from scipy.spatial.transform import Rotation

    n1 = arm.n_segments + 1
    B, count = _record(source, duration, n1, stop)
    if count < min_samples:
        raise HardwareError(f"calibration: {count} samples in {duration:g} s (at least "
                            f"{min_samples} needed): is the capture streaming?")
    lost = np.flatnonzero(~np.isfinite(B).all(axis=(0, 2, 3)))
    if lost.size:
        raise HardwareError(f"calibration: S_{int(lost[0])}'s body was lost during the "
                            "recording (all bodies must be tracked)")
    p = B[:, :, :3, 3]
    p_mean = p.mean(axis=0)
    spread = np.linalg.norm(p - p_mean, axis=2).max(axis=0)
    offsets = np.empty((n1, 4, 4))
    spread_deg = np.empty(n1)
    target = np.array(arm.frames(np.zeros(arm.nq)))
    for i in range(n1):
        rot = Rotation.from_matrix(B[:, i, :3, :3])
        mean = rot.mean()
        spread_deg[i] = float(np.degrees((mean.inv() * rot).magnitude()).max())
        M = np.eye(4)
        M[:3, :3], M[:3, 3] = mean.as_matrix(), p_mean[i]
        offsets[i] = np.linalg.solve(M, target[i])
        offsets[i, 3] = (0.0, 0.0, 0.0, 1.0)
    moving = np.flatnonzero((spread > max_spread) | (spread_deg > max_spread_deg))
    if moving.size:
        i = int(moving[0])
        raise HardwareError(f"calibration: S_{i}'s body moved by {1e3 * spread[i]:.2f} mm / "
                            f"{spread_deg[i]:.2f} deg (at most {1e3 * max_spread:g} mm / "
                            f"{max_spread_deg:g} deg): hold the arm straight and still")
    return Calibration(offsets, count, spread, spread_deg)


def write_offsets(path: str | Path, bodies: Sequence[str], offsets: np.ndarray,
                  header: Sequence[str] = ()) -> Path:
    """Write the offsets file (module docstring)."""
    path = Path(path)
    table: dict[str, Any] = {"bodies": list(bodies)}
    for i in range(len(bodies)):
        table[f"S_{i}"] = np.asarray(offsets[i], dtype=float).tolist()
    comments = {f"offsets.S_{i}": f"body {b!r}: S_{i} = B O" for i, b in enumerate(bodies)}
    path.write_text(dumps({"offsets": table}, header, comments))
    return path


def load_offsets(path: str | Path, bodies: Sequence[str]) -> np.ndarray:
    """The offsets ``(n+1, 4, 4)`` of an offsets file, checked against ``bodies``.

    Raises:
        InputError: unreadable file, invalid TOML, other bodies, a matrix that is not a rigid
            transform (the message names the entry).
    """
    from .mocap import _check_offsets

    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"offsets file {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{path.name}: {str(exc).splitlines()[0]}") from None
    table = raw.get("offsets")
    if not isinstance(table, dict) or table.get("bodies") != list(bodies):
        got = table.get("bodies") if isinstance(table, dict) else None
        raise InputError(f"{path.name}: offsets.bodies must be {list(bodies)} (the config's "
                         f"frames.bodies), got {got!r}: calibrate again")
    out = []
    for i in range(len(bodies)):
        try:
            out.append(_check_offsets([table[f"S_{i}"]], 1)[0])  # type: ignore[index]
        except (KeyError, InputError, ValueError, TypeError):
            raise InputError(f"{path.name}: offsets.S_{i}: expected a 4x4 rigid transform "
                             "(4 rows of 4 numbers)") from None
    return np.array(out)


def main_mocap_calibrate(config_path: str | Path, output: str | Path, *,
                         duration: float = 1.0, out: Callable[[str], Any] = print,
                         stop: StopRequest | None = None) -> int:
    """``pcc-pin mocap calibrate CONFIG --output offsets.toml [--duration S]``: record the
    bodies of the config's motion capture (``frames.kind = "motioncapture"``) with the arm
    straight, write their offsets. Nothing is sent to any valve. ``stop``: the caller's stop
    signals (default: a scope of its own).

    Raises:
        ConfigError: bad config, or frames not from a motion capture. InputError: the output
            cannot be written. HardwareError: the capture failed (see :func:`calibrate_offsets`).
    """
    from ..errors import ConfigError
    from .config import load_config
    from .signals import stop_scope

    with stop_scope(stop) as stop:
        cfg = load_config(config_path)
        if cfg.frames.kind != "motioncapture":
            raise ConfigError(f"frames.kind: expected 'motioncapture' to calibrate, got "
                              f"{cfg.frames.kind!r}")
        if not (isinstance(duration, (int, float)) and 0.1 <= duration <= 60):
            raise InputError(f"duration (--duration): expected a number in [0.1, 60] [s], "
                             f"got {duration!r}")
        output = Path(output)
        if output.is_dir() or not (output.parent if str(output.parent) else Path(".")).is_dir():
            raise InputError(f"output (--output): cannot write {str(output)!r} (a folder, or "
                             "its folder does not exist)")
        f = cfg.frames
        bodies = f["bodies"]
        out(f"calibrating {len(bodies)} bodies of {f['system']} at {f['host']} for "
            f"{duration:g} s: hold the arm straight and still")
        from .mocap import MotionCaptureFrames

        with MotionCaptureFrames(f["system"], bodies, f["host"], options=f["options"],
                                 scale=f["scale"], connect_timeout=f["connect_timeout"]) as src:
            stop.raise_if_requested("before the calibration: nothing recorded")
            cal = calibrate_offsets(src, cfg.arm, duration=duration, stop=stop)
        stop.raise_if_requested("during the calibration: nothing written")
        write_offsets(output, bodies, cal.offsets,
                      [f"pcc-pin mocap calibrate {cfg.source}: rigid-body offsets O_i, "
                       "S_i = B_i O_i", f"{cal.n_samples} samples over {duration:g} s, "
                       f"{time.strftime('%Y-%m-%d %H:%M:%S')}",
                       f"use it: [frames] offsets = \"{output.name}\""])
        out(cal.table(bodies))
        out(f"wrote {output} ({cal.n_samples} samples)")
    return 0
