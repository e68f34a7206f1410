"""The tip to a target behind a cylinder without touching it: clearance-constrained IK, then the
closed loop on PCCPlant with the cylinder in its scene.

    python examples/reach_around_obstacle.py [--margin 0.02] [--png FILE] [--mpc]

Sec. VI's arm (4 x 0.25 m, hanging, tube radius 2.5 cm) starts straight; a vertical cylinder
(radius 5 cm) stands between its tip and the target. :func:`~pcc_pin.control.clearance.clear_path`
solves postures along a tip path that passes beside the cylinder (start -> a via point at its
side -> the target; each posture keeps every ball of the tube ``margin`` from it, with coal's
distances and the backbone Jacobians), the unconstrained IK's posture for the target is shown to
collide, and the postures become a configuration reference (quintic spline, 8 s) that the
default controller tracks on a plant that would feel any contact. It prints the plan's and the
plant's smallest clearance and the contacts (none). ``--mpc``: then the MPC (crocoddyl, extra
``[ocp]``) on the same tip path with the clearance penalty and the plan's postures as its
prior, with its solve time per node.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from pcc_pin import load_arm
from pcc_pin.control.clearance import clearances, tracked_path
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.gains import DEFAULT_RATE_HZ
from pcc_pin.control.ik import nearest_reachable
from pcc_pin.control.waypoints import Waypoints, waypoint_reference
from pcc_pin.model.arm import SoftArm
from pcc_pin.sim import scene as sc
from pcc_pin.sim.pcc_plant import PCCPlant

TARGET = np.array([0.45, 0.0, -0.6])
VIA = np.array([0.3, 0.15, -0.75])
DURATION = 8.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--margin", type=float, default=0.02, help="clearance [m]")
    ap.add_argument("--png", type=Path, default=None)
    ap.add_argument("--mpc", action="store_true", help="also the MPC (needs crocoddyl)")
    args = ap.parse_args()
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    scene = sc.Scene([sc.cylinder(0.05, 1.0, (0.3, 0.0, -0.6), name="post")])
    c_free = nearest_reachable(arm, TARGET)[0]
    print(f"unconstrained IK: clearance {clearances(arm, scene, c_free, 1.0)[0].min():.4f} m "
          "(< 0: the tube inside the cylinder)")
    start = arm.tip(np.zeros(arm.nq))
    s = np.linspace(0.0, 1.0, 41)[:, None]
    P = np.vstack([start + s * (VIA - start), VIA + s[1:] * (TARGET - VIA)])
    t0 = time.perf_counter()
    times = np.linspace(0.5, DURATION - 1.0, len(P))
    plan, ref, allowance = tracked_path(arm, scene, P, times, args.margin, DEFAULT_RATE_HZ)
    print(f"plan: {len(P)} postures in {time.perf_counter() - t0:.1f} s (the margin "
          f"plus the tracking allowance {1e3 * allowance:.2f} mm); last tip "
          f"{1e3 * plan.error[-1]:.2f} mm from the target, smallest clearance "
          f"{plan.clearance.min():.4f} m, reached: {plan.reached}")
    if not plan.reached:
        print("the target is out of reach without contact at this margin")
        return
    plant = PCCPlant(arm, scene=scene, record_contacts=True)
    log = run_closed_loop(plant, arm, ref, DURATION, progress=False)
    d = np.array([clearances(arm, scene, q, 1.0)[0].min() for q in log.q[::10]])
    rec = plant.contact_record.arrays()
    tip = log.tip[-1]
    print(f"closed loop: smallest clearance on the plant {d.min():.4f} m (margin "
          f"{args.margin} m), {len(rec['time'])} contact rows, final tip "
          f"{1e3 * np.linalg.norm(tip - TARGET):.2f} mm from the target")
    if args.mpc:
        mpc_run(arm, scene, P, times, plan.c, args.margin)
    if args.png is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (ax, bx) = plt.subplots(1, 2, figsize=(9, 4))
        ax.add_patch(plt.Circle((0.3, 0.0), 0.05, color="0.6", label="cylinder"))
        ax.add_patch(plt.Circle((0.3, 0.0), 0.05 + args.margin + arm.radii[-1], fill=False,
                                ls=":", color="0.4"))
        ax.plot(log.tip[:, 0], log.tip[:, 1], label="tip (plant)")
        ax.plot(P[:, 0], P[:, 1], "--", lw=0.8, label="tip path asked")
        ax.plot(*TARGET[:2], "k*", label="target")
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(fontsize=7)
        bx.plot(log.t[::10], d, label="smallest clearance (plant)")
        bx.axhline(args.margin, color="k", ls=":", label="margin")
        bx.set_xlabel("t [s]")
        bx.set_ylabel("[m]")
        bx.legend(fontsize=7)
        fig.tight_layout()
        args.png.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.png, dpi=100)
        print(f"wrote {args.png}")


def mpc_run(arm: SoftArm, scene: sc.Scene, P: np.ndarray, times: np.ndarray,
            postures: np.ndarray, margin: float) -> None:
    """TipMPC along the tip path with the clearance penalty and the plan as its prior."""
    from pcc_pin.control.mpc import MpcWeights, TipMPC

    tip_ref = waypoint_reference(Waypoints(times, P, "tip"))
    prior = waypoint_reference(Waypoints(times, postures, "configuration", "theta_xy"))
    mpc = TipMPC(arm, tip_ref, scene=scene, margin=margin, blend_time=0.0, posture=prior,
                 weights=MpcWeights.for_arm(arm, configuration=100.0))
    plant = PCCPlant(arm, scene=scene, record_contacts=True)
    log = run_closed_loop(plant, arm, tip_ref, DURATION, pipeline=mpc, progress=False)
    d = np.array([clearances(arm, scene, q, 1.0)[0].min() for q in log.q[::10]])
    per = 1e3 * float(np.median(mpc.solve_times))
    print(f"MPC: smallest clearance on the plant {d.min():.4f} m, "
          f"{len(plant.contact_record.arrays()['time'])} contact rows, final tip "
          f"{1e3 * np.linalg.norm(log.tip[-1] - TARGET):.2f} mm from the target; median "
          f"re-solve {per:.1f} ms ({per / mpc.nodes:.2f} ms per node, {mpc.iters} iteration)")


if __name__ == "__main__":
    main()
