"""Per-call cost of the reduced dynamics against the bare Pinocchio calls on the same model.

Prints, for n = 1 .. 32 segments and both coordinate sets, the median time per call of
``inverse_dynamics``, ``mass_matrix``, ``coriolis_matrix`` and ``forward_dynamics``, of the bare
``pinocchio.rnea`` / ``crba`` / ``computeCoriolisMatrix`` on the augmented model (same run),
and the ratios. Usage: ``python scripts/bench_dynamics.py [--quick]``.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np
import pinocchio as pin

from pcc_pin import SoftArm


def per_call(fn, number: int, repeat: int = 7) -> float:
    """Median over ``repeat`` runs of ``number`` calls [us per call]."""
    times = timeit.repeat(fn, number=number, repeat=repeat)
    return float(np.median(times)) / number * 1e6


def bench(n: int, coordinates: str, number: int) -> dict[str, float]:
    arm = SoftArm(n, 0.1, 0.1, 1.0, 0.1, coordinates=coordinates)
    rng = np.random.default_rng(n)
    q, dq, ddq = (rng.uniform(-1, 1, arm.nq) for _ in range(3))
    p = arm.point(q)
    xi, v, a = p.rnea_inputs(dq.tolist(), ddq.tolist())
    m, d = arm.model, arm.model.createData()
    return {
        "inverse_dynamics": per_call(lambda: arm.inverse_dynamics(q, dq, ddq), number),
        "rnea": per_call(lambda: pin.rnea(m, d, xi, v, a), number),
        "mass_matrix": per_call(lambda: arm.mass_matrix(q), number),
        "crba": per_call(lambda: pin.crba(m, d, xi), number),
        "coriolis_matrix": per_call(lambda: arm.coriolis_matrix(q, dq), number),
        "coriolis_bare": per_call(lambda: pin.computeCoriolisMatrix(m, d, xi, v), number),
        "forward_dynamics": per_call(lambda: arm.forward_dynamics(q, dq, ddq), number),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls per sample")
    parser.add_argument("--segments", default="1,2,3,4,8,16,32")
    args = parser.parse_args()
    sizes = [int(s) for s in args.segments.split(",")]
    head = (f"{'coords':>9} {'n':>3} {'ID us':>8} {'rnea us':>8} {'ID/rnea':>8} {'B us':>8} "
            f"{'crba us':>8} {'B/crba':>7} {'C us':>8} {'C/(crba+cor)':>12} {'FD us':>8} "
            f"{'FD/(rnea+crba)':>14}")
    print(head)
    for coordinates in ("phi_theta", "theta_xy"):
        for n in sizes:
            number = max(20, (200 if args.quick else 2000) // n)
            r = bench(n, coordinates, number)
            print(f"{coordinates:>9} {n:>3} {r['inverse_dynamics']:8.1f} {r['rnea']:8.1f} "
                  f"{r['inverse_dynamics'] / r['rnea']:8.2f} {r['mass_matrix']:8.1f} "
                  f"{r['crba']:8.1f} {r['mass_matrix'] / r['crba']:7.2f} "
                  f"{r['coriolis_matrix']:8.1f} "
                  f"{r['coriolis_matrix'] / (r['crba'] + r['coriolis_bare']):12.2f} "
                  f"{r['forward_dynamics']:8.1f} "
                  f"{r['forward_dynamics'] / (r['rnea'] + r['crba']):14.2f}")


if __name__ == "__main__":
    main()
