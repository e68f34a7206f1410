"""Per-call cost of the reduced dynamics against the bare Pinocchio calls on the same model.

For each coordinate set and n in ``--segments``: ``SoftArm.inverse_dynamics``,
``mass_matrix``, ``forward_dynamics``, ``inverse_dynamics_derivatives`` and
``forward_dynamics_derivatives`` against ``pinocchio.rnea``, ``crba`` and
``computeRNEADerivatives`` on the augmented model at the same state, in the same run. Each
time is the minimum over rounds of the mean of a batch of calls, the calls of one table timed
in turn within each round (the machine is shared: a burst of load hits all of them alike, and
the minimum is the least disturbed estimate; medians drift with the load; batches are kept
short, ~0.1 ms at n = 3, so that some fall between other processes' time slices on a loaded
machine). Prints the issue's table with its targets.
Usage: ``python scripts/bench_dynamics.py [--segments 3,32] [--quick]``.
"""

from __future__ import annotations

import argparse
import timeit
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from pcc_pin import SoftArm

#: (row, numerator, denominator (summed), target ratio, sizes it applies to)
ROWS = [
    ("inverse_dynamics / rnea", "ID", ("rnea",), {3: 2.0, 32: 1.5}),
    ("mass_matrix / crba", "B", ("crba",), {3: 1.5, 32: 1.3}),
    ("forward_dynamics / (crba + rnea)", "FD", ("crba", "rnea"), {3: 1.5}),
    ("inverse_dynamics_derivatives / computeRNEADerivatives", "dID", ("dRNEA",), {3: 3.0, 32: 3.0}),
    ("forward_dynamics_derivatives / computeRNEADerivatives", "dFD", ("dRNEA",), {3: 3.0, 32: 3.0}),
]


def interleaved(fns: dict[str, Callable[[], object]], number: int, rounds: int
                ) -> dict[str, float]:
    """Minimum over ``rounds`` of the mean of ``number`` calls [us], each function in turn."""
    best = {k: float("inf") for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            best[k] = min(best[k], timeit.timeit(fn, number=number) / number * 1e6)
    return best


def bench(n: int, coordinates: str, quick: bool) -> dict[str, float]:
    arm = SoftArm(n, 0.1, 0.1, 1.0, 0.1, coordinates=coordinates)
    rng = np.random.default_rng(n)
    q, dq, ddq = (rng.uniform(-1, 1, arm.nq) for _ in range(3))
    s = arm.evaluate(q, dq)  # the RNEA's inputs at (q, dq, ddq)
    xi, v, a = np.array(s.xi), np.array(s.xi_velocity), s.Jm @ ddq + s.xi_drift
    m, d = arm.model, pin.Data(arm.model)
    fast = {"rnea": lambda: pin.rnea(m, d, xi, v, a),
            "ID": lambda: arm.inverse_dynamics(q, dq, ddq),
            "B": lambda: arm.mass_matrix(q),
            "FD": lambda: arm.forward_dynamics(q, dq, ddq)}
    slow = {"crba": lambda: pin.crba(m, d, xi),
            "dRNEA": lambda: pin.computeRNEADerivatives(m, d, xi, v, a),
            "dID": lambda: arm.inverse_dynamics_derivatives(q, dq, ddq),
            "dFD": lambda: arm.forward_dynamics_derivatives(q, dq, ddq)}
    for fn in (*fast.values(), *slow.values()):
        fn()  # load the kernels from the cache (or compile them) before timing
    # short batches (~0.1 ms at n = 3), many rounds: on a loaded machine a batch that fits
    # between the other processes' time slices is the least disturbed one
    number = max(2, 60 // n)
    rounds = 40 if quick else 250
    out = interleaved(fast, number, rounds)
    out.update(interleaved(slow, max(1, number // 8), rounds if n < 8 else max(10, rounds // 4)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", default="3,32")
    parser.add_argument("--quick", action="store_true", help="fewer calls per sample")
    args = parser.parse_args()
    sizes = [int(s) for s in args.segments.split(",")]
    res = {(c, n): bench(n, c, args.quick) for c in ("phi_theta", "theta_xy") for n in sizes}
    print("min over rounds of batch means; ratios within this run\n")
    print("| | phi_theta | theta_xy | target |\n|---|---|---|---|")
    failed = 0
    for n in sizes:
        for label, num, den, targets in ROWS:
            target = targets.get(n)
            cells = []
            for c in ("phi_theta", "theta_xy"):
                r = res[(c, n)]
                ratio = r[num] / sum(r[k] for k in den)
                ok = target is None or ratio <= target
                failed += not ok
                cells.append(f"{ratio:.2f}x ({r[num]:.1f} us){'' if ok else ' MISSED'}")
            tgt = f"<= {target}x" if target else "-"
            print(f"| n = {n}: `{label}` | {cells[0]} | {cells[1]} | {tgt} |")
    print("\nbare Pinocchio [us]: " + "; ".join(
        f"{c} n={n}: rnea {r['rnea']:.1f}, crba {r['crba']:.1f}, "
        f"computeRNEADerivatives {r['dRNEA']:.1f}" for (c, n), r in res.items()))
    print("all targets met" if not failed else f"{failed} target(s) missed")


if __name__ == "__main__":
    main()
