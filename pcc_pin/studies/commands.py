"""``pcc-pin study gain-map|monte-carlo|robustness``: the ready studies from the command line.

Everything is checked before any run: the output folder (created, writable), the backend
(``--workers N`` or ``--scheduler ADDRESS``: dask importable, the scheduler reachable), the
spec's values and the reference on the arm (within reach). Then the runs go with a progress
bar over completed runs on stderr, and ``<name>.csv`` and ``<name>.png`` are written.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import InputError, PccPinError
from ..validation import output_file

NAMES = {"gain-map": "gain_map", "monte-carlo": "monte_carlo", "robustness": "robustness"}


def _range(text: str) -> tuple[float, float, int]:
    """``LO:HI:N`` (N multipliers from LO to HI, log-spaced) or one number."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            return float(parts[0]), float(parts[0]), 1
        if len(parts) == 3:
            return float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"expected LO:HI:N (e.g. 0.25:4:5) or a number, got "
                                     f"{text!r}")


def _int_range(text: str) -> tuple[int, int]:
    try:
        lo, hi = (int(v) for v in text.split(":"))
        return lo, hi
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO:HI (e.g. 1:6), got {text!r}") from None


def add_study_parser(sub: Any, parser_class: type, add_arm_options: Callable[[Any], None]
                     ) -> argparse.ArgumentParser:
    """The ``study`` subcommand and its three studies (each with the backend options)."""
    p = sub.add_parser("study", help="many closed loops: gain map, Monte Carlo, random arms "
                       "(serially, in local processes or on a Dask cluster)",
                       description="Many closed loops: a gain map, a Monte Carlo over the "
                       "model's error, random arms; a CSV and a PNG each.")
    ssub = p.add_subparsers(dest="study", required=True, parser_class=parser_class)
    for name, text in (("gain-map", "stability and tracking over a grid of gain multipliers "
                        "of default_gains(arm, rate), against stability_margin"),
                       ("monte-carlo", "the controller's model with k, beta, alpha off by up "
                        "to --spread: the distribution of the tip error"),
                       ("robustness", "random arms of issue 10's ranges, each with its "
                        "default gains")):
        s = ssub.add_parser(name, help=text, description=text)
        if name != "robustness":
            add_arm_options(s)
            s.add_argument("--coordinates", default="theta_xy",
                           choices=("phi_theta", "theta_xy"),
                           help="the controller's coordinates (default theta_xy)")
        if name == "gain-map":
            s.add_argument("--kp", type=_range, default=(0.25, 4.0, 5), help="K_P "
                           "multipliers LO:HI:N, log-spaced (default 0.25:4:5)")
            s.add_argument("--kd", type=_range, default=(0.25, 4.0, 5), help="K_D "
                           "multipliers LO:HI:N (default 0.25:4:5)")
        if name == "monte-carlo":
            s.add_argument("--spread", type=float, default=0.2, help="largest relative "
                           "error of the model's k, beta, alpha (default 0.2)")
        if name != "gain-map":
            s.add_argument("--n", type=int, default=50 if name == "monte-carlo" else 16,
                           help="runs (default 50 draws / 16 arms)")
            s.add_argument("--seed", type=int, default=0, help="the study's seed (default 0)")
        if name == "robustness":
            s.add_argument("--segments", type=_int_range, default=(1, 6),
                           help="number of segments LO:HI (default 1:6)")
        s.add_argument("--plant", default="pcc", choices=("pcc", "discretized"),
                       help="the simulated arm (default pcc)")
        s.add_argument("--reference", choices=("lemniscate", "posture", "bend"),
                       default="bend" if name == "robustness" else "lemniscate",
                       help="lemniscate (22) scaled to the arm, posture (24), or random "
                       "bends (default " + ("bend)" if name == "robustness" else "lemniscate)"))
        s.add_argument("--duration", type=float, default=4.0 if name == "robustness" else 10.0,
                       help="simulated time per run [s] (default %(default)s)")
        s.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz] "
                       "(default 1000)")
        s.add_argument("--timeout", type=float, help="wall-clock budget per run [s] "
                       "(default 60 + 20 x duration)")
        backend = s.add_mutually_exclusive_group()
        backend.add_argument("--workers", type=int, help="local worker processes (default: "
                             "serial in this process)")
        backend.add_argument("--scheduler", help="a Dask scheduler's address, e.g. "
                             "tcp://10.0.0.5:8786 (needs pip install 'pcc-pin[cluster]')")
        s.add_argument("--output", "-o", required=True, help="folder for <study>.csv and "
                       "<study>.png (created)")
    return p


def output_folder(path: str, name: str) -> tuple[Path, Path]:
    """``(csv, png)`` paths in the folder ``path`` (created), checked writable."""
    folder = Path(path).expanduser()
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--output: {str(folder)!r} is a file, expected a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--output: cannot create the folder {str(folder)!r}: "
                         f"{exc.strerror or exc}") from exc
    return (output_file(folder / f"{name}.csv", "--output"),
            output_file(folder / f"{name}.png", "--output"))


def backend(args: argparse.Namespace) -> tuple[Any, int | None]:
    """``(client, workers)`` from ``--scheduler`` / ``--workers`` (the client connected)."""
    if args.scheduler is None:
        return None, args.workers
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise PccPinError("--scheduler needs dask.distributed: pip install "
                          "'pcc-pin[cluster]'") from None
    from ._dask import connect

    return connect(args.scheduler), None


def _check(args: argparse.Namespace, arm: Any) -> None:
    """The values every run shares, before any work: numbers, and the reference on the arm."""
    for name in ("duration", "rate"):
        v = getattr(args, name)
        if not 0.0 < v < math.inf:
            raise InputError(f"--{name} must be finite and > 0, got {v}")
    if args.timeout is not None and not 0.0 < args.timeout < math.inf:
        raise InputError(f"--timeout must be finite and > 0 [s], got {args.timeout}")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")
    if getattr(args, "n", 1) < 1:
        raise InputError(f"--n must be >= 1, got {args.n}")
    if arm is not None:
        import numpy as np

        from ..control.pipeline import ControlPipeline
        from .references import build_reference

        ref = build_reference(args.reference, arm, np.random.default_rng(0))
        try:
            ControlPipeline(arm, ref, rate_hz=args.rate).check_reference(args.duration)
        except InputError as exc:
            raise InputError(f"--reference {args.reference} on this arm: {exc}") from exc


def main_study(args: argparse.Namespace, arm: Any) -> int:
    """Run ``args.study`` on ``arm`` (None for robustness); print where the files went."""
    from . import ready
    from .grids import ArmRanges

    name = NAMES[args.study]
    _check(args, arm)
    csv_path, png_path = output_folder(args.output, name)
    common = dict(rate_hz=args.rate, plant=args.plant, reference=args.reference,
                  duration=args.duration, timeout=args.timeout)
    if name == "gain_map":
        kp, kd = (ready.scales(*r) for r in (args.kp, args.kd))
    elif name == "robustness":
        ranges = ArmRanges(segments=tuple(args.segments))  # type: ignore[arg-type]
    client, workers = backend(args)
    where = (f"Dask scheduler {args.scheduler}" if client is not None else
             f"{workers} local processes" if workers and workers > 1 else "this process")
    print(f"study {args.study}: running on {where}", file=sys.stderr)
    try:
        run = dict(client=client, workers=workers, progress=True, **common)
        if name == "gain_map":
            study = ready.gain_map(arm, kp, kd, **run)  # type: ignore[arg-type]
        elif name == "monte_carlo":
            study = ready.monte_carlo(arm, args.spread, args.n, seed=args.seed,
                                      **run)  # type: ignore[arg-type]
        else:
            study = ready.robustness(ranges, args.n, seed=args.seed,
                                     **run)  # type: ignore[arg-type]
    finally:
        if client is not None:
            client.close()
    study.result.to_csv(csv_path)
    study.plot(png_path)
    print(study.result.summary())
    for row in study.result.failures[:5]:
        print(f"  run {row.index}: {row.status}: {row.error}")
    if len(study.result.failures) > 5:
        print(f"  ... {len(study.result.failures) - 5} more (the CSV has every row)")
    print(f"wrote {csv_path}, {png_path}")
    return 0
