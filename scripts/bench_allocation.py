"""Benchmark ``ChamberLayout.allocate`` (called every control tick, up to 1 kHz).

Prints the median wall time per call [us] for the paper's arm (3 segments x 4 chambers at
0/90/180/270 deg) and a 3 x 3 layout (0/120/240 deg), on reachable moments (the normal case)
and on moments out of reach (saturated: the 3-chamber layout then takes the enumeration
solver), and, for reference, a general 6-chamber layout.

Usage: ``python scripts/bench_allocation.py [--repeat N]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

try:
    from pcc_pin.hardware.valves.chambers import ChamberLayout
except ModuleNotFoundError:  # run from a checkout without installing: use the repo root
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pcc_pin.hardware.valves.chambers import ChamberLayout


def median_us(layout: ChamberLayout, taus: np.ndarray, repeat: int) -> float:
    """Median per-call time [us] of ``layout.allocate`` over ``repeat`` rounds of ``taus``."""
    for tau in taus[:50]:  # warm-up
        layout.allocate(tau)
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for tau in taus:
            layout.allocate(tau)
        samples.append((time.perf_counter() - t0) / len(taus))
    return 1e6 * statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="timed rounds of 500 calls")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    cases = [("3x4 (0/90/180/270)", ChamberLayout(3, alpha=rng.uniform(0.5, 1.5, 12))),
             ("3x3 (0/120/240)", ChamberLayout(3, (0, 120, 240), alpha=rng.uniform(0.5, 1.5, 9))),
             ("2x6 (60 deg, general)", ChamberLayout(2, tuple(range(0, 360, 60))))]
    print(f"{'layout':24s} {'reachable [us]':>15s} {'saturated [us]':>15s}  solver")
    for name, lay in cases:
        reachable = np.array([lay.moments(p) for p in
                              rng.uniform(lay.p_lo, lay.p_max, (500, lay.n_chambers))])
        far = rng.standard_normal((500, 2 * lay.n_segments)) * 5 * lay.reach.max()
        print(f"{name:24s} {median_us(lay, reachable, args.repeat):15.1f} "
              f"{median_us(lay, far, args.repeat):15.1f}  {lay.kinds[0]}")


if __name__ == "__main__":
    main()
