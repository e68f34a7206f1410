"""Random arms pressing 0.5 N on a plane and sliding 2 cm at 1 cm/s under HybridForceControl.

    python scripts/press_random_arms.py [--arms 3] [--seed 0]

Arms of the settling issue's ranges (:class:`~pcc_pin.studies.grids.ArmRanges`, two segments or
more: the force law needs a tip Jacobian of rank 3), each bent at rest by a random posture
(0.3-0.7 rad per segment, random directions) held by the controller; the plane is
perpendicular to the tip's axis, 1 cm beyond the tip ball (the tip pushes along its own axis),
the slide along the plane. Prints per arm: stable or the divergence, the peak normal force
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
    args = ap.parse_args()
    print("| arm | segments | length [m] | mass [kg] | result | peak [N] | slide worst [%] | "
          "wall [s] |\n|---|---|---|---|---|---|---|---|")
    for i in range(args.arms):
        rng = np.random.default_rng([args.seed, i])
        arm = random_arm(rng, ArmRanges(segments=(2, 6))).build(coordinates="theta_xy")
        n = arm.n_segments
        th, ph = rng.uniform(0.3, 0.7, n), rng.uniform(-math.pi, math.pi, n)
        c0 = np.column_stack([th * np.cos(ph), th * np.sin(ph)]).ravel()
        T = arm.frames(c0)[-1]
        axis = T[:3, 2]
        r, h = float(arm.radii[-1]), 0.01
        p0 = T[:3, 3]
        scene = sc.Scene([sc.plane(p0 + (h + r) * axis, -axis)])
        plant = PCCPlant(arm, scene=scene, record_contacts=True)
        plant.set_state(c0, np.zeros(arm.nq))
        lateral = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
        task = press_and_slide(p0, -axis, lateral, 0.5, distance=0.02)
        start = time.perf_counter()
        try:
            run_closed_loop(plant, arm, task.path, task.duration,
                            pipeline=HybridForceControl(arm, task), progress=False)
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
              f"{F.max():.3f} | {worst:.2f} | {time.perf_counter() - start:.0f} |", flush=True)


if __name__ == "__main__":
    main()
