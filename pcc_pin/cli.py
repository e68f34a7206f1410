"""The ``pcc-pin`` command line: URDF, simulate, view, plot, run on hardware, identify, studies.

Every failure is one line on stderr (``pcc-pin: error: ...``) and a non-zero exit status.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .arm_options import add_arm_options, arm_from_args, arm_given, floats
from .errors import PccPinError, SignalStop
from .model.charts import COORDINATES, COORDINATES_HELP, DEFAULT_COORDINATES


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not usage + message
        sub = " ".join(self.prog.split()[1:])  # "run", "valves check"; "" for pcc-pin itself
        raise SystemExit(_fail(f"{sub}: {message}" if sub else message))

    def parse_known_args(self, args: Sequence[str] | None = None,  # type: ignore[override]
                         namespace: argparse.Namespace | None = None
                         ) -> tuple[argparse.Namespace, list[str]]:
        ns, extra = super().parse_known_args(args, namespace)
        if extra and " " in self.prog:  # a subcommand's leftovers, named by it as above
            self.error(f"unrecognized arguments: {' '.join(extra)}")
        return ns, extra


def _fail(message: str, status: int = 2) -> int:
    try:
        print(f"pcc-pin: error: {message}", file=sys.stderr)
    except OSError:  # no terminal left (SIGHUP, a closed pipe): the status says it
        pass
    return status


def _cmd_urdf(args: argparse.Namespace) -> int:
    from .validation import output_file

    out = None if args.output in (None, "-") else output_file(args.output, "--output")
    arm = arm_from_args(args, coordinates="phi_theta")  # the URDF is Table I's chain: its nq
    text = arm.urdf()
    if out is None:
        sys.stdout.write(text)
    else:
        out.write_text(text)
        print(f"wrote {args.output}: {arm.n_segments} segments, {arm.model.nq} joints, "
              f"{arm.masses.sum():.4g} kg", file=sys.stderr)
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    import numpy as np

    from .validation import output_file
    from .viewer import view_configuration, view_log

    if args.html:  # before the log or the arm is read
        output_file(args.html, "--html")
    opts = dict(show_augmented=args.augmented)
    if args.log:
        from .control.log import Log
        from .model.arm import SoftArm

        log = Log.load(args.log)
        arm = (arm_from_args(args, coordinates=log.coordinates) if arm_given(args)
               else SoftArm(log.n_segments, log.lengths, 1.0, base=log.base,
                            coordinates=log.coordinates))
        view_log(log, arm, out_html=args.html, block=not args.html, contacts=args.log, **opts)
    else:
        arm = arm_from_args(args, coordinates=args.coordinates)
        q = np.zeros(arm.nq) if args.q is None else np.asarray(args.q, dtype=float)
        if q.shape != (arm.nq,):
            raise PccPinError(f"--q: expected {arm.nq} comma-separated values "
                              f"({arm.nq // arm.n_segments} per segment, {arm.n_segments} "
                              f"segments), got {q.size}")
        view_configuration(arm, q, out_html=args.html, block=not args.html, **opts)
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from .hardware.commands import main_run
    from .hardware.signals import deferred_signals

    # the one scope of the command (the console's: until the process ends)
    with deferred_signals(restore=not args.console) as stop:
        return main_run(args.config, dry_run=args.dry_run, duration=args.duration,
                        log_path=args.log, csv_path=args.csv, realtime=args.realtime,
                        verbose=args.verbose, stop=stop)


def _cmd_identify(args: argparse.Namespace) -> int:
    if args.recording or not args.config:  # a recording's fit (or its one-line error)
        from .recordings import main_identify_recording

        return main_identify_recording(args.recording, args.output, train=args.train)
    from .hardware.commands import main_identify
    from .hardware.signals import deferred_signals

    with deferred_signals(restore=not args.console) as stop:
        return main_identify(args.config, args.output, dry_run=args.dry_run, csv_path=args.csv,
                             log_path=args.log, levels=args.levels, level_time=args.level_time,
                             segments=args.segments, verbose=args.verbose, stop=stop)


def _cmd_mocap_calibrate(args: argparse.Namespace) -> int:
    from .hardware.calibration import main_mocap_calibrate
    from .hardware.signals import deferred_signals

    with deferred_signals(restore=not args.console) as stop:
        return main_mocap_calibrate(args.config, args.output, duration=args.duration, stop=stop)


def _cmd_plot(args: argparse.Namespace) -> int:
    from .control.log import HardwareLog, load_log
    from .plots import contact_figures, plot_log
    from .validation import writable_folder

    writable_folder(args.output, "--output")
    if str(args.log).endswith(".contacts.npz"):  # a contact record: its figure alone
        print("wrote", *contact_figures(args.log, args.output, args.prefix))
        return 0
    log = load_log(args.log)
    if log.t.size < 2:
        raise PccPinError(f"{args.log}: {log.t.size} ticks logged: nothing to plot")
    settle = args.settle
    if settle is None and isinstance(log, HardwareLog) and log.rms_window()[0] > 0:
        settle = log.rms_window()[0]  # the window the run's summary reported
    kind = "hardware" if isinstance(log, HardwareLog) else "closed-loop"
    print(f"{args.log}: {kind} log, {log.n_segments} segments, {log.t.size} ticks "
          f"({log.t[0]:g}-{log.t[-1]:g} s)")  # at least 2 (checked above)
    paths = plot_log(log, args.output, prefix=args.prefix, settle=settle) + contact_figures(
        args.log, args.output, args.prefix)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _cmd_valves_check(args: argparse.Namespace) -> int:
    from .hardware.commands import main_valves_check
    from .hardware.signals import deferred_signals

    with deferred_signals(restore=not args.console) as stop:
        return main_valves_check(args.host, args.port, config_path=args.config,
                                 n_chambers=args.chambers, ramp_to_bar=args.ramp_to,
                                 verbose=args.verbose, stop=stop)


def _cmd_summary(args: argparse.Namespace) -> int:
    from .control.controller import PccController
    from .model.presets import load_arm
    from .model.summary import summary

    if not 0.0 < args.rate < float("inf"):
        raise PccPinError(f"--rate must be finite and > 0 [Hz], got {args.rate}")
    arm = arm_from_args(args) if arm_given(args) else load_arm("katzschmann2019")
    print(summary(arm))
    print(f"default controller at {args.rate:g} Hz: "
          + PccController(arm, rate_hz=args.rate).report())
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    if not 0.0 < args.duration < float("inf"):
        raise PccPinError(f"--duration: expected a finite number > 0 [s], got {args.duration}")
    run_demo(args.out, duration=args.duration, coordinates=args.coordinates, html=not args.no_html)
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .simulate import main_simulate

    return main_simulate(args, lambda: arm_from_args(args, impedance=True,
                                                      coordinates=args.coordinates))


def _cmd_study(args: argparse.Namespace) -> int:
    from .studies.commands import main_study, stop_on_signals

    # a stop signal: workers ended, client closed, one line, 128 + signum (not a traceback)
    with stop_on_signals(restore=not args.console):  # the console: until the process ends
        arm = (None if args.study == "robustness" else
               arm_from_args(args, impedance=True, coordinates=args.coordinates))
        return main_study(args, arm)


def _version() -> str:
    """The installed distribution's version (pyproject.toml's)."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("pcc-pin")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "(not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pcc-pin", description=" ".join(
        __doc__.split("\n\n")[0].replace("``", "").split()))
    parser.add_argument("--version", action="version", version=f"pcc-pin {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("urdf", help="write the augmented robot's URDF")
    add_arm_options(p)
    p.add_argument("--output", "-o", help="output file (default: stdout)")
    p.set_defaults(func=_cmd_urdf)

    p = sub.add_parser("demo", help="Sec. VI: identify the discretized arm, track the lemniscate")
    p.add_argument("--out", default="demo-out", help="output folder (default: demo-out)")
    p.add_argument("--duration", type=float, default=60.0, help="tracking time [s] (default 60)")
    p.add_argument("--coordinates", default=DEFAULT_COORDINATES, choices=COORDINATES,
                   help=f"the loop's coordinates: {COORDINATES_HELP}")
    p.add_argument("--no-html", action="store_true", help="skip the browser replay")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("simulate", help="run the closed loop on a simulated plant",
                       description="Run controller (17) with gains designed for the rate "
                       "(default_gains) on a simulated plant; the reference is checked before "
                       "the run (a lemniscate within reach, in the arm's coordinates).")
    add_arm_options(p)
    p.add_argument("--plant", default="pcc", choices=("pcc", "discretized", "hybrid"),
                   help="pcc: the PCC model itself; discretized: 6 rigid links per segment; "
                   "hybrid: on the Panda's hand (example-robot-data) (default pcc)")
    p.add_argument("--reference", default="posture", choices=("posture", "lemniscate"),
                   help="posture (24), or the lemniscate (22) scaled to the arm (3+ segments: "
                   "one reaches only a surface, two not the figure's centre) (default posture)")
    p.add_argument("--duration", type=float, default=10.0, help="[s] (default 10)")
    p.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz] (default 1000)")
    p.add_argument("--coordinates", default=DEFAULT_COORDINATES, choices=COORDINATES,
                   help=f"the arm's and the loop's coordinates: {COORDINATES_HELP}")
    p.add_argument("--output", "-o", help="save the log (.npz)")
    p.add_argument("--plots", help="write PNG plots into this folder")
    p.add_argument("--scene", help="[[obstacles]] TOML: contact (kept as run.contacts.npz)")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("view", help="show a configuration or replay a log in the browser")
    p.add_argument("log", nargs="?", help="a log to replay: closed-loop (.npz) or hardware "
                   "(pcc-pin run --log); its run.contacts.npz too, with the obstacles")
    add_arm_options(p)
    p.add_argument("--q", type=floats, help="configuration in --coordinates, comma-separated "
                   "(2n values, 3n for an extensible arm)")
    p.add_argument("--coordinates", default=DEFAULT_COORDINATES, choices=COORDINATES,
                   help=f"the coordinates of --q: {COORDINATES_HELP}")
    p.add_argument("--augmented", action="store_true", help="draw the augmented rigid robot")
    p.add_argument("--html", help="write a self-contained page instead of serving")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("run", help="run the control loop on hardware (or --dry-run) from TOML")
    p.add_argument("config", help="configuration file (.toml), e.g. examples/dry_run.toml")
    p.add_argument("--dry-run", action="store_true",
                   help="CSV valves and simulated motion capture: nothing touches hardware")
    p.add_argument("--duration", type=float, help="override loop.duration [s]")
    p.add_argument("--log", help="stream the log to this file as the loop runs, e.g. run.log "
                   "(crash-safe; pcc-pin view and plot read it)")
    p.add_argument("--csv", help="with --dry-run: write the valves' pressures to this CSV "
                   "(default: none; the log has them)")
    rt = p.add_mutually_exclusive_group()
    rt.add_argument("--realtime", action="store_const", const=True, default=None,
                    help="override loop.realtime: on the wall clock, with SCHED_FIFO, a pinned "
                    "core, locked memory and no gc where permitted (one line says what was "
                    "granted)")
    rt.add_argument("--realtime-required", dest="realtime", action="store_const",
                    const="required", help="as --realtime, but refuse to run (nothing sent) "
                    "where real-time scheduling is not permitted")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="let third-party libraries (pymodbus) log to stderr")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("identify", help="identify k, beta and alpha on the rig from pressure "
                       "steps (Sec. VII.B.1)")
    p.add_argument("config", nargs="?", help="configuration file (.toml), e.g. "
                   "examples/dry_run.toml")
    p.add_argument("--recording", help="instead: fit a tendon arm to the recording this "
                   "column map names (tests/data/trunk/controlled_1.toml)")
    p.add_argument("--train", type=int, help="with --recording: fit rows [0, TRAIN)")
    p.add_argument("--dry-run", action="store_true",
                   help="CSV valves and a simulated arm: nothing touches hardware")
    p.add_argument("--output", "-o", help="write the identified [arm] stiffness, damping and "
                   "[chambers] alpha to this TOML (with --recording: the fitted arm)")
    p.add_argument("--segments", default="all", choices=("all", "each"),
                   help="step every segment's side at once (the paper's, default) or one "
                   "segment at a time")
    p.add_argument("--levels", type=floats, help="pressure steps [bar] above the floor "
                   "(default 0.2,0.4,0.6)")
    p.add_argument("--level-time", type=float, default=1.0,
                   help="how long each step is held [s] (default 1)")
    p.add_argument("--log", help="stream the experiments' log to this file")
    p.add_argument("--csv", help="with --dry-run: write the valves' pressures to this CSV")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="let third-party libraries (pymodbus) log to stderr")
    p.set_defaults(func=_cmd_identify)

    from .recordings import add_predict_parser

    add_predict_parser(sub)

    p = sub.add_parser("plot", help="PNG figures of a log (closed-loop .npz, hardware, contacts)")
    p.add_argument("log", help="a log: run.npz (simulate, demo) or run.log (run --log)")
    p.add_argument("--output", "-o", required=True, help="folder for the figures (created)")
    p.add_argument("--prefix", default="", help="prefix of the file names")
    p.add_argument("--settle", type=float,
                   help="start of the RMS window [s] (default: the run's, else "
                   "metrics.default_settle)")
    p.set_defaults(func=_cmd_plot)

    p = sub.add_parser("mocap", help="motion-capture tools")
    msub = p.add_subparsers(dest="mocap_command", required=True, parser_class=_Parser)
    m = msub.add_parser("calibrate", help="record each rigid body's offset to its S_i, the "
                        "arm held straight")
    m.add_argument("config", help="configuration file with [frames] kind = 'motioncapture'")
    m.add_argument("--output", "-o", required=True, help="offsets file to write (.toml)")
    m.add_argument("--duration", type=float, default=1.0, help="recording time [s]")
    m.set_defaults(func=_cmd_mocap_calibrate)

    p = sub.add_parser("valves", help="valve terminal tools")
    vsub = p.add_subparsers(dest="valves_command", required=True, parser_class=_Parser)
    v = vsub.add_parser("check", help="connect, read back, ramp one valve at a time, vent")
    v.add_argument("--host", help="terminal address (default: from --config)")
    v.add_argument("--port", type=int, help="Modbus/TCP port (default: from --config, or 502)")
    v.add_argument("--config", help="take the terminal's settings from this TOML")
    v.add_argument("--chambers", type=int, help="number of valves (default 12)")
    v.add_argument("--ramp-to", type=float, default=0.3, help="ramp peak [bar] (default 0.3)")
    v.add_argument("--verbose", "-v", action="store_true",
                   help="let third-party libraries (pymodbus) log to stderr")
    v.set_defaults(func=_cmd_valves_check)

    from .studies.commands import add_study_parser

    add_study_parser(sub, _Parser, add_arm_options).set_defaults(func=_cmd_study)

    p = sub.add_parser("summary", help="print an arm's model, B, G at a sample q and the "
                       "default controller's figures at --rate")
    add_arm_options(p)
    p.add_argument("--coordinates", default=DEFAULT_COORDINATES, choices=COORDINATES,
                   help=f"the sample q's coordinates: {COORDINATES_HELP}")
    p.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz] (default 1000)")
    p.set_defaults(func=_cmd_summary)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        args.console = argv is None  # the console script: the process ends with the command
        return int(args.func(args) or 0)
    except SystemExit as exc:
        return int(exc.code or 0) if isinstance(exc.code, int) else 2
    except SignalStop as exc:  # exit like a shell reports a signal: 128 + its number
        return _fail(_line(exc), 128 + exc.signum)
    except (PccPinError, ValueError, OSError) as exc:
        return _fail(_line(exc))
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    except RecursionError:
        return _fail("input nested too deeply")
    except Exception as exc:  # noqa: BLE001 - a bug: still one line, never a traceback
        return _fail(f"internal error: {type(exc).__name__}: {_line(exc)} (please report it)", 70)


def _line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
