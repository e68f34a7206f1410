"""PCCPlant's cost per 1 ms step against real time, on the moments of a closed loop.

For each scenario a closed loop at 1 kHz records its moments (the plant then sees what it
sees in use: the posture trajectory (24) with gains (23) on the paper's 3-segment arm, the
lemniscate (22) on the Sec. VI 4-segment arm); the benchmark replays them on a fresh plant
and times ``plant.step(1 ms)`` alone: the minimum over ``--repeat`` replays (the machine is
shared). Prints the real-time factor and the steps taken per period (more than one where
the error control took smaller steps), and beside them the same replays taking the exact
Jacobian at every step (within a period the plant reuses the inertial derivatives of its
last accepted step: ``PCCPlant``'s docstring) and the largest difference of ``q``.
Usage: ``python scripts/bench_plant.py [--duration 5]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pcc_pin import load_arm, run_closed_loop
from pcc_pin.control.trajectories import lemniscate, posture_reference
from pcc_pin.sim import PCCPlant

TARGET = 20.0  # real-time factor, 3 segments at 1 ms (issue 12)


def exact_jacobian(plant: PCCPlant) -> PCCPlant:
    """``plant`` taking the exact Jacobian at every step (no reuse of the inertial
    derivatives within a period: ``PlantStepper.attempts`` with tolerance 0)."""
    attempts = plant._stepper.attempts
    plant._stepper.attempts = lambda tau, tolerance: attempts(tau, 0.0)
    return plant


def replay(arm, moments: np.ndarray, repeat: int, reuse: bool = True  # noqa: ANN001
           ) -> tuple[float, float, np.ndarray]:
    """(best wall time per step [s], steps per period, q after each period) replaying
    ``moments`` at 1 kHz; ``reuse=False``: :func:`exact_jacobian`."""
    best, steps = np.inf, 0.0
    qs = np.empty((len(moments), arm.nq))
    for _ in range(repeat):
        plant = PCCPlant(arm) if reuse else exact_jacobian(PCCPlant(arm))
        wall = 0.0
        for k, tau in enumerate(moments):
            plant.apply(tau)
            t0 = time.perf_counter()
            plant.step(1e-3)
            wall += time.perf_counter() - t0
            qs[k] = plant.q
        best = min(best, wall / len(moments))
        steps = plant.steps / len(moments)
    return best, steps, qs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="[s] per scenario")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scenarios = {
        "paper arm, 3 segments, posture (24)": (load_arm("katzschmann2019"), posture_reference),
        "Sec. VI arm, 4 segments, lemniscate (22)": (
            load_arm("katzschmann2019-sim", coordinates="theta_xy"), lemniscate),
    }
    print("| PCCPlant, 1 ms steps | us per step | real-time factor | steps per period | "
          "exact Jacobian every step: us per step | ratio | largest q difference [rad] |")
    print("|---|---|---|---|---|---|---|")
    worst3 = np.inf
    for name, (arm, reference) in scenarios.items():
        log = run_closed_loop(PCCPlant(arm), arm, reference, args.duration, progress=False)
        per_step, steps, q = replay(arm, log.tau_a, args.repeat)
        exact, _, qe = replay(arm, log.tau_a, args.repeat, reuse=False)
        rtf = 1e-3 / per_step
        if arm.n_segments == 3:
            worst3 = min(worst3, rtf)
        print(f"| {name} | {per_step * 1e6:.1f} | {rtf:.1f}x | {steps:.3f} | "
              f"{exact * 1e6:.1f} | {exact / per_step:.2f}x | {np.abs(q - qe).max():.1e} |",
              flush=True)
    print(f"\n3 segments at 1 ms: {worst3:.1f}x real time (target >= {TARGET:g}x): "
          f"{'met' if worst3 >= TARGET else 'MISSED'}")


if __name__ == "__main__":
    main()
