"""``pcc-pin study gain-map|monte-carlo|robustness``: the ready studies from the command line.

Everything is checked before any run and before the output folder is made: the options'
values (each error names its option), the reference on the arm (within reach), the output
path, the backend (``--workers N`` or ``--scheduler ADDRESS``: dask importable, the scheduler
connected). Then the folder is created, the runs go with a progress bar over completed runs on
stderr, and ``<name>.csv`` and ``<name>.png`` are written (under a temporary name first: a
file of the final name is always whole). A folder the command created is removed again if it
stays empty (a study interrupted or failing before its files).

Exit status: 0 once the files are written, even if runs diverged (a result); 1 if no run
completed (every one an error, a timeout or lost; the CSV says why); 2 for bad input; 128 +
the signal's number when SIGINT, SIGTERM or SIGHUP stopped it (:func:`stop_on_signals`).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import Any

from ..errors import InputError, PccPinError, SignalStop
from ..model.charts import COORDINATES, COORDINATES_HELP, DEFAULT_COORDINATES
from ..validation import output_file, writable_folder

NAMES = {"gain-map": "gain_map", "monte-carlo": "monte_carlo", "robustness": "robustness"}
#: The signals that stop a study (Ctrl-C, ``kill``/systemd, a closed terminal).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: ``study robustness``'s arms (the defaults of :class:`~pcc_pin.studies.grids.ArmRanges`;
#: a test holds the two together).
ROBUSTNESS_HELP = ("random arms, each with its default gains: n segments uniform in --segments "
                   "(default 1-6), per segment L 0.05-0.4 m and mass 0.02-0.5 kg uniform, "
                   "k 0.2-10 N m/rad and beta/k 0.02-0.3 s log-uniform; half of them hanging, "
                   "half upright")

#: The exit statuses, in each study's help.
EXIT_HELP = ("exit status: 0 once the CSV and PNG are written (diverged runs are results), 1 "
             "if no run completed (each an error, a timeout or lost: the CSV has why), 2 for "
             "bad input, 128 + the signal's number when stopped by SIGINT (130), SIGTERM (143) "
             "or SIGHUP")


class StudyInterrupted(KeyboardInterrupt):
    """A stop signal arrived during ``pcc-pin study`` (``signum``). A ``KeyboardInterrupt``,
    so that no ``except Exception`` (a run's, a backend's) catches it on its way out."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        self.name = signal.Signals(signum).name
        super().__init__(self.name)


@contextmanager
def stop_on_signals(*, restore: bool = True) -> Iterator[None]:
    """The first of :data:`STOP_SIGNALS` raises :class:`StudyInterrupted` in the main thread,
    wherever it is; later ones are ignored, so the cleanup on the way out (pool workers
    terminated, pool shut down, Dask client closed, an empty output folder removed) is never
    cut short. Leaving, the interrupt becomes a :class:`~pcc_pin.errors.SignalStop` (the CLI
    prints one ``interrupted`` line and exits ``128 + signum``); the previous handlers are put
    back, or with ``restore`` False (the console script) the signals stay ignored until the
    process ends. Outside the main thread: no handlers (Python's defaults stay)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired: list[int] = []

    def handle(signum: int, frame: FrameType | None) -> None:
        if not fired:
            fired.append(signum)
            raise StudyInterrupted(signum)

    previous = {s: signal.signal(s, handle) for s in STOP_SIGNALS}
    try:
        yield
    except StudyInterrupted as exc:
        raise SignalStop(f"interrupted ({exc.name}): the study was stopped", exc.signum) \
            from None
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_IGN if not restore else
                          signal.SIG_DFL if handler is None else handler)


def _range(text: str) -> tuple[float, float, int]:
    """``LO:HI:N`` (N multipliers from LO to HI, log-spaced; 0 < LO <= HI finite, N >= 1,
    N = 1 only when LO = HI) or one number > 0 (argparse names the option in the error)."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            lo, hi, num = float(parts[0]), float(parts[0]), 1
        elif len(parts) == 3:
            lo, hi, num = float(parts[0]), float(parts[1]), int(parts[2])
        else:
            raise ValueError(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO:HI:N (e.g. 0.25:4:5) or a number, got "
                                         f"{text!r}") from None
    if not (0.0 < lo <= hi < math.inf and num >= 1 and (num == 1) == (lo == hi)):
        raise argparse.ArgumentTypeError(f"expected multipliers 0 < LO <= HI (finite) and N >= 1 "
                                         f"(N = 1 only when LO = HI), got {text!r}")
    return lo, hi, num


def _int_range(text: str) -> tuple[int, int]:
    """``LO:HI`` or one integer N (N:N), with 1 <= LO <= HI."""
    parts = text.split(":")
    try:
        if len(parts) > 2:
            raise ValueError(text)
        lo, hi = int(parts[0]), int(parts[-1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO:HI (e.g. 1:6) or N, got {text!r}") \
            from None
    if not 1 <= lo <= hi:
        raise argparse.ArgumentTypeError(f"expected integers 1 <= LO <= HI, got {text!r}")
    return lo, hi


def _spread(text: str) -> float:
    """A relative error in [0, 1)."""
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not 0.0 <= x < 1.0:
        raise argparse.ArgumentTypeError(f"expected a relative error in [0, 1) (0.2: off by up "
                                         f"to 20 %), got {text!r}")
    return x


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
                       ("robustness", ROBUSTNESS_HELP)):
        s = ssub.add_parser(name, help=text, description=text, epilog=EXIT_HELP)
        if name != "robustness":
            add_arm_options(s)
            s.add_argument("--coordinates", default=DEFAULT_COORDINATES, choices=COORDINATES,
                           help=f"the controller's coordinates: {COORDINATES_HELP}")
        if name == "gain-map":
            s.add_argument("--kp", type=_range, default=(0.25, 4.0, 5), help="K_P "
                           "multipliers LO:HI:N, log-spaced (default 0.25:4:5)")
            s.add_argument("--kd", type=_range, default=(0.25, 4.0, 5), help="K_D "
                           "multipliers LO:HI:N (default 0.25:4:5)")
        if name == "monte-carlo":
            s.add_argument("--spread", type=_spread, default=0.2, help="largest relative "
                           "error of the model's k, beta, alpha, in [0, 1) (default 0.2)")
            s.add_argument("--n", type=int, default=50, help="random draws of the model's "
                           "error, one run each, plus the nominal run (the exact model): N + 1 "
                           "runs (default 50)")
        if name == "robustness":
            s.add_argument("--n", type=int, default=16, help="random arms, one run each "
                           "(default 16)")
        if name != "gain-map":
            s.add_argument("--seed", type=int, default=0, help="the study's seed (default 0)")
        if name == "robustness":
            s.add_argument("--segments", type=_int_range, default=(1, 6),
                           help="number of segments LO:HI, or N (default 1:6)")
        s.add_argument("--plant", default="pcc", choices=("pcc", "discretized", "tendon"),
                       help="the simulated arm (default pcc)")
        s.add_argument("--reference", choices=("lemniscate", "posture", "bend"),
                       default="bend" if name == "robustness" else "lemniscate",
                       help="lemniscate (22) scaled to the arm, posture (24), or random "
                       "bends (default " + ("bend)" if name == "robustness" else "lemniscate)"))
        s.add_argument("--duration", type=float, default=4.0 if name == "robustness" else 10.0,
                       help="simulated time per run [s] (default %(default)s" +
                       ("; > 3: the tip RMS is taken from 3 s on)" if name == "robustness"
                        else ")"))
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
                       "<study>.png (created once every check passed)")
    return p




@contextmanager
def output_folder(folder: Path, name: str) -> Iterator[tuple[Path, Path]]:
    """Make ``folder`` (and missing parents); yield its ``(csv, png)`` paths, checked
    writable. On the way out, whatever happened, the folders made here that are still empty
    are removed (an interrupted or failed study leaves nothing), and so are ``.part`` files
    of :func:`write_files`."""
    made = []
    p = folder
    while not p.exists() and p.parent != p:
        made.append(p)  # deepest first
        p = p.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--output: cannot create the folder {str(folder)!r}: "
                         f"{exc.strerror or exc}") from exc
    paths = (folder / f"{name}.csv", folder / f"{name}.png")
    try:
        yield (output_file(paths[0], "--output"), output_file(paths[1], "--output"))
    finally:
        for part in map(_part, paths):
            part.unlink(missing_ok=True)
        for d in made:
            try:
                d.rmdir()  # only an empty one
            except OSError:
                break


def _part(path: Path) -> Path:
    """Where ``path`` is written before it is renamed: ``gain_map.part.png``."""
    return path.with_name(f"{path.stem}.part{path.suffix}")


def write_files(study: Any, csv_path: Path, png_path: Path) -> None:
    """The study's CSV and PNG, each written under :func:`_part`'s name and then renamed, so
    that a file of the final name is whole."""
    study.result.to_csv(_part(csv_path))
    os.replace(_part(csv_path), csv_path)
    study.plot(_part(png_path))
    os.replace(_part(png_path), png_path)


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

    try:
        return connect(args.scheduler), None
    except InputError as exc:
        raise InputError(f"--scheduler: {exc}") from exc


def _check(args: argparse.Namespace, arm: Any) -> None:
    """The values every run shares, before any work: numbers, and the reference on the arm.
    (``--kp``, ``--kd``, ``--segments``, ``--spread`` were checked when parsed.)"""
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
    if getattr(args, "seed", 0) < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    if args.study == "robustness":
        from .ready import ROBUSTNESS_SETTLE

        if args.duration <= ROBUSTNESS_SETTLE:
            raise InputError(f"--duration must be > {ROBUSTNESS_SETTLE:g} s for robustness "
                             f"(its tip RMS is taken over t >= {ROBUSTNESS_SETTLE:g} s), got "
                             f"{args.duration:g}")
    if arm is not None:
        import numpy as np

        from ..control.pipeline import ControlPipeline
        from .references import build_reference

        try:  # lemniscate_for refuses an arm it cannot be carried to (1-2 segments)
            ref = build_reference(args.reference, arm, np.random.default_rng(0))
            ControlPipeline(arm, ref, rate_hz=args.rate).check_reference(args.duration)
        except InputError as exc:
            raise InputError(f"--reference {args.reference} on this arm: {exc}") from exc


def main_study(args: argparse.Namespace, arm: Any) -> int:
    """Run ``args.study`` on ``arm`` (None for robustness); print what happened and where the
    files went. Returns the exit status (module docstring: 0, or 1 if no run completed)."""
    from . import ready
    from .grids import ArmRanges

    name = NAMES[args.study]
    _check(args, arm)
    common = dict(rate_hz=args.rate, plant=args.plant, reference=args.reference,
                  duration=args.duration, timeout=args.timeout)
    what = ""
    if name == "gain_map":
        kp, kd = (ready.scales(*r) for r in (args.kp, args.kd))
        what = f"{len(kp)} K_P x {len(kd)} K_D"
    elif name == "monte_carlo":
        what = f"nominal + {args.n} draw{'' if args.n == 1 else 's'}"
    else:
        ranges = ArmRanges(segments=tuple(args.segments))  # type: ignore[arg-type]
    folder = writable_folder(args.output, "--output")
    client, workers = backend(args)
    try:
        with output_folder(folder, name) as (csv_path, png_path):
            where = (f"Dask scheduler {args.scheduler}" if client is not None else
                     f"{workers} local processes" if workers and workers > 1 else
                     "this process")
            print(f"study {args.study}: running on {where}", file=sys.stderr)
            run = dict(client=client, workers=workers, progress=True, **common)
            if name == "gain_map":
                study = ready.gain_map(arm, kp, kd, **run)  # type: ignore[arg-type]
            elif name == "monte_carlo":
                study = ready.monte_carlo(arm, args.spread, args.n, seed=args.seed,
                                          **run)  # type: ignore[arg-type]
            else:
                study = ready.robustness(ranges, args.n, seed=args.seed,
                                         **run)  # type: ignore[arg-type]
            write_files(study, csv_path, png_path)
    finally:
        if client is not None:
            client.close()
    result = study.result
    print(result.summary(what))
    for row in result.failures[:5]:
        print(f"  run {row.index}: {row.status}: {row.error}")
    if len(result.failures) > 5:
        print(f"  ... {len(result.failures) - 5} more (the CSV has every row)")
    print(f"wrote {csv_path}, {png_path}")
    if len(result.failures) == len(result):
        print(f"pcc-pin: error: no run of the study completed ({len(result)} of {len(result)} "
              "failed: errors, timeouts or lost; the CSV has each one's error)", file=sys.stderr)
        return 1
    return 0
