"""The Panda moves its flange while the soft arm it carries keeps its tip on a target.

A :class:`pcc_pin.HybridArm` (the Panda of example-robot-data, fingers locked, with the
paper's 3-segment arm, ``katzschmann2019``, hanging from the hand) is simulated as one coupled
model (:class:`pcc_pin.sim.hybrid_plant.HybridPlant`). The Panda's joints 1, 2 and 4 swing
about its default pose (computed torque, the arm's inertia and weight fed forward); the arm's
tip follows a horizontal circle of 3 cm radius in the world, centred 6 cm above (toward the
flange) where it starts, so that the arm stays bent (a nearly straight arm cannot move its tip
along its axis), reached over the first second (the IK runs in the moving flange frame, (17)
on the segments with the flange's motion fed forward). Prints the flange's excursion, the
joints' and the tip's tracking errors; writes an offline page of the last instant and, with
Chromium, its picture.
The plant is the controller's own model and the arm's frames are seen exactly: the figures
measure the law, the coupling and the moving-frame IK, not robustness to model errors.

    pip install -e '.[robots]'
    python examples/panda_soft_arm.py [--duration 6] [--html out/panda_soft_arm.html]
                                      [--png docs/panda_soft_arm.png]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from pcc_pin import HybridArm, load_arm
from pcc_pin.control.hybrid import HybridPipeline, run_hybrid
from pcc_pin.sim.hybrid_plant import HybridPlant

#: Amplitudes of the Panda's joint swing [rad] (joints 1-7) and its period [s].
SWING = np.array([0.25, 0.15, 0.0, 0.15, 0.0, 0.0, 0.0])
PERIOD = 4.0
#: The tip's circle: radius [m], period [s], and its centre's height above the initial tip [m].
RADIUS, CIRCLE_PERIOD, RISE = 0.03, 3.0, 0.06


def references(q0: np.ndarray, tip0: np.ndarray) -> tuple:
    """The Panda's joint reference and the tip's world circle."""
    w, wc = 2 * math.pi / PERIOD, 2 * math.pi / CIRCLE_PERIOD
    centre = tip0 + np.array([0.0, 0.0, RISE])  # the arm hangs: +z is toward the flange

    def rigid(t: float) -> tuple:
        s, c = math.sin(w * t), math.cos(w * t)
        return q0 + SWING * s, SWING * w * c, -SWING * w * w * s

    def tip(t: float) -> tuple:
        s, c = math.sin(wc * t), math.cos(wc * t)
        return (centre + RADIUS * np.array([c, s, 0.0]),
                RADIUS * wc * np.array([-s, c, 0.0]),
                -RADIUS * wc * wc * np.array([c, s, 0.0]))

    return rigid, tip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=6.0, help="[s]")
    ap.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz]")
    ap.add_argument("--html", type=Path, default=Path("out/panda_soft_arm.html"))
    ap.add_argument("--png", type=Path, default=None, help="picture (needs Chromium)")
    args = ap.parse_args(argv)

    hybrid = HybridArm.from_robot("panda", load_arm("katzschmann2019", coordinates="theta_xy"))
    plant = HybridPlant(hybrid)
    plant.reset(hybrid.q_rigid_default)
    rigid, tip = references(hybrid.q_rigid_default, hybrid.tip(plant.q))
    pipe = HybridPipeline(hybrid, rigid, tip, rate_hz=args.rate, blend_time=1.0)
    start = time.perf_counter()
    log = run_hybrid(plant, pipe, args.duration, args.rate)
    wall = time.perf_counter() - start

    after = log.t >= min(1.5, 0.5 * args.duration)
    e = log.tip_error[after] * 1e3
    print(f"{args.duration:g} s at {args.rate:g} Hz in {wall:.1f} s of wall time")
    print(f"flange excursion (x, y, z): {np.round(np.ptp(log.flange, axis=0) * 100, 1)} cm")
    er = np.abs(log.q[after][:, hybrid.rigid] - log.q_des[after][:, hybrid.rigid]).max()
    print(f"joint error after {log.t[after][0]:.1f} s: max {er:.1e} rad")
    print(f"tip error after {log.t[after][0]:.1f} s: RMS {np.sqrt(np.mean(e ** 2)):.3f} mm, "
          f"max {e.max():.3f} mm")
    print(f"largest joint torque {np.abs(log.tau[:, hybrid.rigid]).max():.1f} N m, segment "
          f"moment {np.abs(log.tau[:, hybrid.soft_rows]).max():.3f} N m")

    from pcc_pin.viewer import HybridViewer

    viewer = HybridViewer.of(plant.hybrid, radius=0.0225, show_frames=False)
    try:
        viewer.show(plant.q)
        viewer.show_path(log.flange, "flange_path", (0.10, 0.42, 0.90))
        viewer.show_path(log.tip[after], "tip_path", (0.12, 0.12, 0.12))
        viewer.show_target(log.tip_des[-1], 0.008)
        viewer.frame_camera(azimuth=-60.0, elevation=15.0)
        args.html.parent.mkdir(parents=True, exist_ok=True)
        page = viewer.save_html(args.html)
    finally:
        viewer.close()
    print(f"wrote {page}")
    if args.png is not None:
        from pcc_pin.viewer.screenshot import screenshot

        print(f"wrote {screenshot(page, args.png, size=(800, 600))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
