"""``pcc-pin identify --recording`` and ``pcc-pin predict``: an arm from a recording, and a
recording's inputs through an identified arm.

``identify --recording MAP.toml --output arm.toml``: the column map
(:mod:`~pcc_pin.identification.recording_io`) plus an ``[arm]`` table with the nominal
segment ``lengths`` [m] (they place the base at rest); calibrates the base and the bodies'
offsets from the map's rest recording, the lengths from the chords, and fits the
quasi-static tendon arm (:mod:`~pcc_pin.identification.quasi_static`) on the rows
``[0, train)`` (``--train``, default: all). The output holds the calibration and the map.

``predict --arm arm.toml --recording MAP.toml [--output DIR]``: predicts the bodies from the
recording's inputs alone, prints the RMS per body [mm], and with ``--output`` writes
``paths.png`` (measured and predicted paths of every body, seen from above and the side).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ConfigError
from .hardware.tomltext import dumps
from .validation import output_file, tomllib

if TYPE_CHECKING:
    from .identification.quasi_static import CurvatureMap

# The identification layer (scipy.signal, ~0.5 s) is imported by the commands that fit or
# predict, not by the CLI's parser, which every `pcc-pin` process builds.

__all__ = ["add_predict_parser", "main_identify_recording", "main_predict", "nominal_lengths"]


def nominal_lengths(config: str | Path, n: int) -> np.ndarray:
    """The ``[arm] lengths`` [m] (n,) of a column map: the nominal segment lengths that
    place the base at rest."""
    with open(config, "rb") as fh:
        lengths = tomllib.load(fh).get("arm", {}).get("lengths")
    if (not isinstance(lengths, list) or len(lengths) != n
            or not all(isinstance(x, (int, float)) and x > 0 for x in lengths)):
        raise ConfigError(f"{config}: [arm] lengths must be {n} segment lengths > 0 [m], "
                          f"got {lengths!r}")
    return np.array(lengths, dtype=float)


def add_predict_parser(sub: Any) -> argparse.ArgumentParser:
    """The ``predict`` subcommand on the CLI's subparsers ``sub`` (their parser class)."""
    p = sub.add_parser("predict", help="a recording's inputs through an identified arm: RMS "
                       "per body, paths.png")
    p.add_argument("--arm", required=True, help="identify --recording's output (.toml)")
    p.add_argument("--recording", required=True, help="the recording's column map (.toml)")
    p.add_argument("--output", "-o", help="folder for paths.png (created)")
    p.set_defaults(func=lambda a: main_predict(a.arm, a.recording, a.output))
    return p


def main_identify_recording(config: str | None, output: str | None, train: int | None = None,
                            max_delay: int = 10) -> int:
    """Fit and print the quasi-static arm; write it to ``output`` (TOML) if given."""
    if not config:
        raise ConfigError("identify needs a rig configuration (.toml) or --recording MAP.toml")
    from .identification.quasi_static import fit_curvature_map
    from .identification.recording_io import calibrate_rest, load_recording
    from .identification.tendon_fit import rms_per_body

    rec = load_recording(config)
    if rec.rest is None:
        raise ConfigError(f"{config}: [recording] rest must name a rest recording (the base "
                          "and the bodies' offsets are calibrated from it)")
    out = output_file(output, "--output") if output else None
    n = rec.positions.shape[1]
    nominal = nominal_lengths(config, n)
    cal = calibrate_rest(rec.rest, nominal)
    part = rec.part(0, train if train else rec.positions.shape[0])
    fit = fit_curvature_map(part, cal, max_delay=max_delay)
    lengths = fit.lengths
    rms = rms_per_body(fit.predict(part), part.positions)
    print(f"lengths {np.round(lengths, 4).tolist()} m, delay {fit.delay} samples, "
          f"training RMS per body {np.round(rms, 2).tolist()} mm")
    if out is not None:
        out.write_text(dumps({"identified_arm": {
            "model": "quasi_static_curvature_map", "lengths": lengths.tolist(),
            "base": cal.base.tolist(), "offsets": cal.offsets.tolist(), "delay": fit.delay,
            "M": fit.M.tolist(), "b": fit.b.tolist()}}))
        print(f"wrote {out}")
    return 0


def _load_arm(path: str) -> CurvatureMap:
    from .identification.quasi_static import CurvatureMap
    from .identification.recording_io import RestCalibration

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"--arm {path!r} does not exist")
    with open(p, "rb") as fh:
        t = tomllib.load(fh).get("identified_arm")
    keys = ("lengths", "base", "offsets", "delay", "M", "b")
    if not isinstance(t, dict) or any(k not in t for k in keys):
        raise ConfigError(f"{path}: needs an [identified_arm] table with {list(keys)} (as "
                          "pcc-pin identify --recording writes)")
    cal = RestCalibration(np.array(t["base"], float), np.array(t["offsets"], float), 0.0)
    return CurvatureMap(np.array(t["M"], float), np.array(t["b"], float), int(t["delay"]),
                        np.array(t["lengths"], float), cal, float("nan"))


def main_predict(arm: str, config: str, output: str | None = None) -> int:
    """Predict ``config``'s bodies from its inputs through ``arm``; print, plot."""
    from .identification.recording_io import load_recording
    from .identification.tendon_fit import rms_per_body

    fit = _load_arm(arm)
    rec = load_recording(config)
    if rec.inputs.shape[1] != fit.M.shape[1] or rec.positions.shape[1] != len(fit.lengths):
        raise ConfigError(f"{config}: {rec.inputs.shape[1]} inputs and "
                          f"{rec.positions.shape[1]} bodies, the arm has {fit.M.shape[1]} "
                          f"and {len(fit.lengths)}")
    pred = fit.predict(rec)
    rms = rms_per_body(pred, rec.positions)
    for i, r in enumerate(rms):
        print(f"body {i + 1}: {r:.2f} mm RMS")
    if output:
        folder = Path(output)
        folder.mkdir(parents=True, exist_ok=True)
        plot_paths(rec.positions, pred, folder / "paths.png")
        print(f"wrote {folder / 'paths.png'}")
    return 0


def plot_paths(measured: np.ndarray, predicted: np.ndarray, path: Path) -> None:
    """Measured and predicted paths of every body (N, n, 3) [m], from above (x, y) and from
    the side (x, z), in mm."""
    from matplotlib.figure import Figure

    n = measured.shape[1]
    fig = Figure(figsize=(4 * n, 7))
    for i in range(n):
        for row, (a, b, name) in enumerate(((0, 1, "y"), (0, 2, "z"))):
            ax = fig.add_subplot(2, n, row * n + i + 1)
            ax.plot(measured[:, i, a] * 1e3, measured[:, i, b] * 1e3, lw=0.6, label="measured")
            ax.plot(predicted[:, i, a] * 1e3, predicted[:, i, b] * 1e3, lw=0.6,
                    label="predicted")
            ax.set_xlabel("x [mm]")
            ax.set_ylabel(f"{name} [mm]")
            ax.set_title(f"body {i + 1}")
            ax.set_aspect("equal", adjustable="datalim")
    fig.axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
