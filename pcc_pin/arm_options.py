"""The command line's arm: its options (``--preset``, ``--segments``, ``--length``, ``--mass``,
``--stiffness``, ``--damping``, ``--base``) and the :class:`~pcc_pin.model.arm.SoftArm` they
describe, with the model's errors naming the option that set the value (``--length must be a
number or a sequence of 3 numbers, got 2``), as the TOML configurations name their keys.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from .errors import PccPinError
from .model.charts import DEFAULT_COORDINATES

if TYPE_CHECKING:
    from .model.arm import SoftArm

#: Length [m] and mass [kg] of a segment without ``--length``, ``--mass`` (Sec. VII's arm).
DEFAULT_LENGTH, DEFAULT_MASS = 0.11, 0.15
#: The arm's parameters the options set (``--length`` sets ``length``, ...).
PER_SEGMENT = ("length", "mass", "stiffness", "damping")


def floats(text: str) -> list[float]:
    """An option's value: one number or comma-separated numbers."""
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number or comma-separated numbers, got {text!r}") from None


def base(text: str) -> str | list[float]:
    """``--base``: a named base or 16 numbers (checked by ``presets.base_frame``)."""
    if text.isidentifier():
        return text
    try:
        return floats(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"expected upright, hanging or 16 comma-separated numbers (a 4x4 row by row), got "
            f"{text!r}") from None


def arm_from_args(args: argparse.Namespace, *, impedance: bool = False, **extra: object
                  ) -> SoftArm:
    """A preset (``--preset``, its values overridden by any of ``--length --mass --stiffness
    --damping --base``) or an arm from ``--segments N --length --mass --stiffness --damping
    [--base]``.

    ``impedance``: the arm is to be controlled, so a custom arm needs ``--stiffness`` and
    ``--damping`` (no silent 0: the gains and the loop's stability come from them).

    Raises:
        PccPinError: the model's error, its parameter named by its option (``--length``,
            ``--segments``, ``--preset: unknown arm ...``), or a combination of options that
            describes no arm.
    """
    try:
        return _arm(args, impedance, extra)
    except PccPinError as exc:  # the model names its parameters; here the options set them
        text = str(exc)
        word = text.split(" ", 1)[0]
        if word in PER_SEGMENT:
            exc.args = (f"--{text}",)
        elif word == "n_segments":
            exc.args = (f"--segments{text[len(word):]}",)
        elif text.startswith("unknown arm"):
            exc.args = (f"--preset: {text}",)
        raise


def _arm(args: argparse.Namespace, impedance: bool, extra: dict) -> SoftArm:
    from .model.arm import SoftArm
    from .model.presets import base_frame, load_arm

    given = {k: v if len(v) > 1 else v[0]  # one value or one per segment
             for k in PER_SEGMENT if (v := getattr(args, k, None)) is not None}
    extra = {"coordinates": getattr(args, "coordinates", DEFAULT_COORDINATES), **extra}
    if getattr(args, "base", None) is not None:
        extra = {**extra, "base": base_frame(args.base, "--base")}
    if getattr(args, "preset", None):
        if args.segments is not None:
            raise PccPinError(f"--segments: not allowed with --preset {args.preset} (the "
                              "preset fixes it)")
        return load_arm(args.preset, **given, **extra)
    segments = args.segments
    if segments is None:  # a list of per-segment values says how many segments there are
        counts = {len(v) for k, v in given.items() if isinstance(v, list)}
        if len(counts) > 1:
            raise PccPinError(f"--length, --mass, --stiffness, --damping: lists of different "
                              f"lengths {sorted(counts)} (one value per segment)")
        if not counts:
            raise PccPinError("give --preset NAME, --segments N, or per-segment lists "
                              "(e.g. --length 0.1,0.11,0.12)")
        segments = counts.pop()
    if impedance:
        missing = [f"--{k}" for k in ("stiffness", "damping") if k not in given]
        if missing:
            raise PccPinError(f"a custom arm needs {' and '.join(missing)} (k [N m/rad] and "
                              "beta [N m s/rad] per segment, e.g. --stiffness 0.626 --damping "
                              "0.029 as the katzschmann2019 preset): the gains and the loop's "
                              "stability are designed from them")
    return SoftArm(segments, given.get("length", DEFAULT_LENGTH),
                   given.get("mass", DEFAULT_MASS), given.get("stiffness", 0.0),
                   given.get("damping", 0.0), **extra)  # type: ignore[arg-type]


def arm_given(args: argparse.Namespace) -> bool:
    """Whether the command line describes an arm (a preset, or a custom arm's options)."""
    return any(getattr(args, k, None) is not None
               for k in ("preset", "segments", *PER_SEGMENT, "base"))


def add_arm_options(p: argparse.ArgumentParser) -> None:
    """The arm's options on the subcommand ``p``."""
    p.add_argument("--preset", help="a named arm (katzschmann2019, katzschmann2019-sim); "
                   "--length --mass --stiffness --damping override its values")
    p.add_argument("--segments", type=int, help="number of segments of a custom arm (default: "
                   "the length of the per-segment lists)")
    p.add_argument("--length", type=floats, help=f"segment length(s) [m], e.g. 0.11 or "
                   f"0.1,0.11,0.12 (custom arm default {DEFAULT_LENGTH})")
    p.add_argument("--mass", type=floats,
                   help=f"segment mass(es) [kg] (custom arm default {DEFAULT_MASS})")
    p.add_argument("--stiffness", type=floats, help="stiffness k [N m/rad] per segment "
                   "(needed by simulate and study for a custom arm; elsewhere default 0)")
    p.add_argument("--damping", type=floats, help="damping beta [N m s/rad] per segment "
                   "(needed by simulate and study for a custom arm; elsewhere default 0)")
    p.add_argument("--base", type=base, help="S_0 in the world: upright (along +z, a custom "
                   "arm's default), hanging (along -z), or a 4x4 transform as 16 numbers row "
                   "by row; the same spelling as the TOML's arm.base")
