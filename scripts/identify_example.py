"""Identify the PCC stiffness and damping of Sec. VI's discretized arm from step responses.

    .venv/bin/python scripts/identify_example.py              # alpha fitted as well
    .venv/bin/python scripts/identify_example.py --gain 1     # the arm's moments are exact

The "real" arm is 4 segments of six rigid links (12 N m/rad, 3 N m s/rad per joint): six
springs in series give k = 2 N m/rad, six dampers beta = 0.5 N m s/rad. The model starts from
the Sec. VI preset with its stiffness and damping set wrong (only lengths and masses are
trusted) and gets them from the plant through the Plant protocol alone.
"""

from __future__ import annotations

import argparse

import numpy as np

from pcc_pin import load_arm
from pcc_pin.identification import identify_from_steps
from pcc_pin.sim import DiscretizedArm


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gain", type=float, default=None,
                        help="fix the actuator gain alpha (default: fit it)")
    parser.add_argument("--segments", choices=("each", "all"), default="each",
                        help="step each segment alone, or all at once (4x faster)")
    parser.add_argument("--duration", type=float, default=1.0, help="level duration [s]")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)

    plant = DiscretizedArm()
    guess = load_arm("katzschmann2019-sim").replace(stiffness=5.0, damping=0.05)
    result = identify_from_steps(plant, guess, gain=args.gain, segments=args.segments,
                                 duration=args.duration, progress=not args.no_progress)
    arm, report = result.arm, result.report
    print(report)
    print()
    print("expected (joints in series): k = 2 N m/rad, beta = 0.5 N m s/rad")
    print("k / alpha    [N m/rad]:  ", np.round(report.k / report.alpha, 4).tolist())
    print("beta / alpha [N m s/rad]:", np.round(report.beta / report.alpha, 4).tolist())
    print(arm)
    print(f"identification wall time: {report.wall_time:.2f} s (experiments and fit)")


if __name__ == "__main__":
    main()
