"""Sec. VII: the posture trajectory (24) with gains (23) on the paper's 3-segment arm.

Runs the controller (17) against the PCC model itself and against a discretized arm with
matching parameters (6 links per segment: joint stiffness 6 k, joint damping 6 beta, so the
series chain has the PCC k and beta), and prints per-segment RMS errors of phi and theta
and the tip's RMS and max error after 2 s. Usage:
``python scripts/reproduce_sec7.py [--duration 10] [--feedback paper|modal]``: the paper's
(17) alone by default (``feedback="paper"``), or the package's default controller.
"""

from __future__ import annotations

import argparse

import numpy as np

from pcc_pin import load_arm
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.controller import PccController
from pcc_pin.control.metrics import segment_rms, tracking_table
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import posture_reference
from pcc_pin.sim import DiscretizedArm, PCCPlant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="[s]")
    parser.add_argument("--coordinates", default="phi_theta", choices=("phi_theta", "theta_xy"))
    parser.add_argument("--feedback", default="paper", choices=("paper", "modal"))
    args = parser.parse_args()
    arm = load_arm("katzschmann2019", coordinates=args.coordinates)

    def reference(t: float):
        return posture_reference(t, 3, args.coordinates)  # (24), in the arm's coordinates

    links = 6
    plants = {
        "PCC plant": PCCPlant(arm),
        "discretized": DiscretizedArm(n_segments=3, length=0.11, mass=0.15,
                                      links_per_segment=links, stiffness=links * 0.626,
                                      damping=links * 0.029, base=arm.base),
    }
    print(f"posture trajectory (24), feedback {args.feedback!r}, {args.coordinates}, "
          f"{args.duration:g} s at 1 kHz; RMS after 2 s")
    names = ("phi", "theta") if args.coordinates == "phi_theta" else ("theta_x", "theta_y")
    print(f"{'plant':>12}  " + "  ".join(f"{f'{c}_{i}':>9}" for i in (1, 2, 3)
                                          for c in names) + "  tip RMS / max [mm]  real-time")
    for name, plant in plants.items():
        pipe = ControlPipeline(arm, reference,
                               controller=PccController(arm, feedback=args.feedback))
        log = run_closed_loop(plant, arm, reference, duration=args.duration, pipeline=pipe,
                              progress=False)
        rms = segment_rms(log, after=2.0)
        tip = tracking_table(log, settle=2.0)
        print(f"{name:>12}  " + "  ".join(f"{v:9.4f}" for v in rms)
              + f"  {tip['tip RMS error [mm]']:8.3g} / {tip['max error [mm]']:<8.3g}"
              + f"  {log.real_time_factor:8.1f}x")


if __name__ == "__main__":
    np.set_printoptions(precision=4)
    main()
