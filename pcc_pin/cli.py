"""The ``pcc-pin`` command line: build URDF, simulate, identify, view, run.

Every failure is one line on stderr (``pcc-pin: error: ...``) and a non-zero exit status.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from .errors import PccPinError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not usage + message
        raise SystemExit(_fail(f"{self.prog.split()[-1]}: {message}"))


def _fail(message: str) -> int:
    print(f"pcc-pin: error: {message}", file=sys.stderr)
    return 2


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or comma-separated numbers, got {text!r}") from None
    return values


def _scalar_or_list(values: list[float] | None) -> float | list[float] | None:
    if values is None:
        return None
    return values[0] if len(values) == 1 else values


def _arm_from_args(args: argparse.Namespace, **extra: object):
    """A preset (``--preset``) or an arm from ``--segments --length --mass ...``."""
    from .arm import SoftArm
    from .presets import load_arm

    if getattr(args, "preset", None):
        return load_arm(args.preset, **extra)
    if args.segments is None:
        raise PccPinError("give --preset NAME or --segments N (with --length, --mass)")
    return SoftArm(
        args.segments,
        _scalar_or_list(args.length) if args.length else 0.11,
        _scalar_or_list(args.mass) if args.mass else 0.15,
        _scalar_or_list(args.stiffness) if args.stiffness else 0.0,
        _scalar_or_list(args.damping) if args.damping else 0.0,
        **extra,  # type: ignore[arg-type]
    )


def _add_arm_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", help="a named arm (katzschmann2019, katzschmann2019-sim)")
    p.add_argument("--segments", type=int, help="number of segments")
    p.add_argument("--length", type=_floats, help="segment length(s) [m], e.g. 0.11 or 0.1,0.11,0.12")
    p.add_argument("--mass", type=_floats, help="segment mass(es) [kg]")
    p.add_argument("--stiffness", type=_floats, help="stiffness k [N m/rad]")
    p.add_argument("--damping", type=_floats, help="damping beta [N m s/rad]")


def _cmd_urdf(args: argparse.Namespace) -> int:
    arm = _arm_from_args(args)
    text = arm.urdf()
    if args.output in (None, "-"):
        sys.stdout.write(text)
    else:
        Path(args.output).write_text(text)
        print(f"wrote {args.output}: {arm.n_segments} segments, {arm.model.nq} joints, "
              f"{arm.masses.sum():.4g} kg", file=sys.stderr)
    return 0


def _cmd_summary(args: argparse.Namespace) -> int:
    from .summary import summary

    print(summary(_arm_from_args(args) if (args.preset or args.segments) else None))
    return 0


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {}


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pcc-pin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("urdf", help="write the augmented robot's URDF")
    _add_arm_options(p)
    p.add_argument("--output", "-o", help="output file (default: stdout)")
    p.set_defaults(func=_cmd_urdf)

    p = sub.add_parser("summary", help="print an arm's model and B, G at a sample q")
    _add_arm_options(p)
    p.set_defaults(func=_cmd_summary)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return int(args.func(args) or 0)
    except SystemExit as exc:
        return int(exc.code or 0) if isinstance(exc.code, int) else 2
    except (PccPinError, ValueError, OSError) as exc:
        return _fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    except KeyboardInterrupt:
        return _fail("interrupted")


if __name__ == "__main__":
    sys.exit(main())
