"""Coverage of the bending identification's 95 % intervals on random arms.

    .venv/bin/python scripts/fit_coverage.py                 # 20 draws from seed 2026
    .venv/bin/python scripts/fit_coverage.py --draws 40 --seed 7 --segments 1 6

Each draw is an arm of the studies' :class:`~pcc_pin.studies.grids.ArmRanges` (segment count
capped by ``--segments``; both coordinate charts in turn), hanging or upright, identified
by :func:`~pcc_pin.identification.identify_from_steps` with its default experiment on the
package's own :class:`~pcc_pin.sim.PCCPlant` of that arm. The truth is the arm's own
``k``, ``beta`` and gain 1. Printed per parameter: how often the truth lies inside the
interval, the largest and median ``|error| / half-width``, the largest relative error and
the largest relative half-width. Draws the default steps bend beyond ``MAX_BEND`` (a weak
arm standing upright) are counted apart, as refused.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from pcc_pin.errors import DivergenceError
from pcc_pin.identification import identify_from_steps
from pcc_pin.sim import PCCPlant
from pcc_pin.studies.grids import ArmRanges, random_arm

CHARTS = ("phi_theta", "theta_xy")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--segments", type=int, nargs=2, default=(1, 4),
                        help="segment-count range (the studies draw 1-6; 4 keeps it short)")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    ranges = dataclasses.replace(ArmRanges(), segments=tuple(args.segments))
    stats: dict[str, list[tuple[float, float, float]]] = {"k": [], "beta": [], "alpha": []}
    refused, wall = 0, []
    for d in range(args.draws):
        spec = dataclasses.replace(random_arm(rng, ranges), coordinates=CHARTS[d % 2])
        truth = spec.build()
        guess = truth.replace(stiffness=1.0, damping=0.1)
        try:
            r = identify_from_steps(PCCPlant(truth), guess).report
        except DivergenceError:
            refused += 1
            print(f"draw {d}: refused (bent beyond MAX_BEND)")
            continue
        wall.append(r.wall_time)
        worst = []
        for name, ref in (("k", truth.stiffnesses), ("beta", truth.dampings),
                          ("alpha", np.ones(truth.n_segments))):
            est, ci = getattr(r, name), getattr(r, f"{name}_ci")
            half = 0.5 * (ci[:, 1] - ci[:, 0])
            for e, h, t in zip(est, half, ref):
                stats[name].append((abs(e - t) / h, abs(e - t) / t, h / t))
            worst.append(float(np.max(np.abs(est - ref) / half)))
        print(f"draw {d}: n={truth.n_segments} {spec.coordinates:9} "
              f"{'hanging' if spec.base[5] < 0 else 'upright'}  worst |err|/half "
              f"k {worst[0]:.2f} beta {worst[1]:.2f} alpha {worst[2]:.2f}  "
              f"({r.wall_time:.1f} s)", flush=True)
    print()
    print(f"{'param':>5} | {'inside':>9} | {'max err/half':>12} {'median':>7} | "
          f"{'max rel err':>11} | {'max rel half':>12}")
    for name, rows in stats.items():
        a = np.array(rows)
        if not a.size:
            continue
        inside = int(np.sum(a[:, 0] <= 1.0))
        print(f"{name:>5} | {inside:>4}/{len(a):<4} | {a[:, 0].max():>12.3g} "
              f"{np.median(a[:, 0]):>7.2g} | {a[:, 1].max():>11.2e} | {a[:, 2].max():>12.2e}")
    print(f"{args.draws} draws (seed {args.seed}), {refused} refused; identification "
          f"{np.median(wall) if wall else float('nan'):.1f} s median, "
          f"{max(wall, default=float('nan')):.1f} s max wall time ({time.strftime('%H:%M')})")


if __name__ == "__main__":
    main()
