"""Random arms pressing 0.5 N on a plane and sliding 2 cm at 1 cm/s under HybridForceControl.

    python scripts/press_random_arms.py [--arms 3] [--seed 0] [--first 0] [--force-proportional K]
                                        [--force-bandwidth W]

Arms of the settling issue's ranges (:class:`~pcc_pin.studies.grids.ArmRanges`, two segments or
more: the force law needs a tip Jacobian of rank 3), each bent at rest by a random posture
(0.3-0.7 rad per segment, random directions) held by the controller; the tip approaches the
plane (1 cm beyond its ball) at 45 degrees between its own axis and the direction in which the
arm is most compliant at the tip (the largest eigenvector of ``J K^-1 J^T``, made normal to
the axis): a posture that can press, touching with the tip ball first. The slide is along the
plane. Plant steps of 0.5 ms: at 1 ms the plant's own integration error on heavy random arms
reads in the observer as up to ~0.07 N, above the contact detector's 0.05 N.
The force loop's gains are HybridForceControl's own (derived at touch-down from the observer's
bandwidth and the contact's stiffness and damping) unless given. Prints per arm: stable or the
divergence (or that the draw is invalid: its plane cuts the bent arm at rest), the peak normal force
(measured on the plant), the worst deviation from 0.5 N while sliding, the wall time.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.force_task import press_and_slide
from pcc_pin.control.interaction import HybridForceControl
from pcc_pin.errors import PccPinError
from pcc_pin.sim import scene as sc
from pcc_pin.sim.pcc_plant import PCCPlant
from pcc_pin.studies.grids import ArmRanges, random_arm


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--first", type=int, default=0, help="the first arm drawn (default 0)")
    ap.add_argument("--force-proportional", type=float, default=None,
                    help="HybridForceControl's k_F (default its own, w_F / K_O)")
    ap.add_argument("--force-bandwidth", type=float, default=None,
                    help="HybridForceControl's w_F [1/s] (default its own)")
    args = ap.parse_args()
    print("| arm | segments | length [m] | mass [kg] | result | peak [N] | slide worst [%] | "
          "wall [s] |\n|---|---|---|---|---|---|---|---|")
    for i in range(args.first, args.arms):
        rng = np.random.default_rng([args.seed, i])
        arm = random_arm(rng, ArmRanges(segments=(2, 6))).build(coordinates="theta_xy")
        n = arm.n_segments
        th, ph = rng.uniform(0.3, 0.7, n), rng.uniform(-math.pi, math.pi, n)
        c0 = np.column_stack([th * np.cos(ph), th * np.sin(ph)]).ravel()
        T = arm.frames(c0)[-1]
        axis = T[:3, 2]
        J = arm.tip_jacobian(c0)
        u = np.linalg.eigh(J @ np.linalg.solve(arm.stiffness_matrix(), J.T))[1][:, -1]
        u = u - (u @ axis) * axis
        a = axis + u / np.linalg.norm(u)
        a /= np.linalg.norm(a)
        r, h = float(arm.radii[-1]), 0.01
        p0 = T[:3, 3]
        scene = sc.Scene([sc.plane(p0 + (h + r) * a, -a)])
        plant = PCCPlant(arm, 5e-4, scene=scene, record_contacts=True)
        plant.set_state(c0, np.zeros(arm.nq))
        touching = plant.contacts()
        if len(touching):  # the draw's plane cuts the bent arm at rest: no press to test
            print(f"| {i} | {n} | {arm.lengths.sum():.2f} | {arm.masses.sum():.2f} | "
                  f"invalid draw: the plane cuts segments "
                  f"{sorted(set(touching.segment.tolist()))} at rest | - | - | 0 |", flush=True)
            continue
        task = press_and_slide(p0, -a, np.cross(a, u), 0.5, distance=0.02)
        start = time.perf_counter()
        try:
            run_closed_loop(plant, arm, task.path, task.duration,
                            pipeline=HybridForceControl(
                                arm, task, force_proportional=args.force_proportional,
                                force_bandwidth=args.force_bandwidth),
                            progress=False)
            result = "stable"
        except PccPinError as exc:
            result = f"failed: {str(exc).splitlines()[0][:80]}"
        rec = plant.contact_record.arrays()
        ticks = rec["ticks"]
        F = np.zeros(ticks.size)
        np.add.at(F, np.searchsorted(ticks, rec["time"]), rec["normal_force"])
        slide = (ticks >= 2.5) & (ticks <= 2.5 + 2.0 + 0.5)
        worst = 100 * np.abs(F[slide] - 0.5).max() / 0.5 if slide.any() else math.nan
        print(f"| {i} | {n} | {arm.lengths.sum():.2f} | {arm.masses.sum():.2f} | {result} | "
              f"{F.max() if F.size else math.nan:.3f} | {worst:.2f} | "
              f"{time.perf_counter() - start:.0f} |", flush=True)


if __name__ == "__main__":
    main()
