"""A soft arm leaning on a table: contact with the environment in PCCPlant, drawn by the viewer.

    python examples/contact_table.py [--html out/contact_table.html] [--png docs/contact_table.png]

A 3-segment arm (3 x 0.2 m, 0.1 kg, k = 0.4 N m/rad, radius 2 cm) grows horizontally from a
post 0.25 m above a table (a box on a floor plane) and sags onto it under gravity; a ball
sits in its way. After 1.5 s at 1 ms steps it prints the contacts (point, normal force,
friction force, penetration) and the balance of the generalised forces, and writes a viewer
page with the obstacles, the contact points and the force arrows (``--png``: a picture
through headless Chromium).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from pcc_pin.model.arm import SoftArm
from pcc_pin.sim import scene as sc
from pcc_pin.sim.pcc_plant import PCCPlant


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--html", type=Path, default=Path("out/contact_table.html"))
    ap.add_argument("--png", type=Path, default=None, help="picture (needs Chromium)")
    args = ap.parse_args()
    base = np.eye(4)
    base[:3, :3] = pin.rpy.rpyToMatrix(0.0, math.pi / 2, 0.0)
    base[2, 3] = 0.25
    arm = SoftArm(3, 0.2, 0.1, 0.4, 0.02, base=base, radius=0.02, coordinates="theta_xy")
    scene = sc.Scene([sc.plane(name="floor"), sc.box((0.5, 0.6, 0.1), (0.45, 0.0, 0.05),
                                                   name="table"),
                      sc.sphere(0.05, (0.45, 0.14, 0.15), name="ball")])
    plant = PCCPlant(arm, scene=scene)
    for _ in range(1500):
        plant.step(1e-3)
    c = plant.contacts()
    print(f"{len(c)} contacts after {plant.time:.1f} s ({plant.steps} steps):")
    for k in range(len(c)):
        print(f"  segment {c.segment[k]} at {c.fraction[k]:.2f}: point {np.round(c.point[k], 4)} "
              f"m, N = {c.normal_force[k]:.4f} N, |f_t| = "
              f"{np.linalg.norm(c.friction_force[k]):.4f} N, depth {c.penetration[k] * 1e3:.3f} mm"
              f" on {scene.obstacles[c.obstacle[k]].name}")
    s = arm.evaluate(plant.q)
    print(f"  |G + K q - Q_contact| = {np.abs(s.G + s.K @ plant.q - c.generalised).max():.2e} "
          f"N m (|v| = {np.abs(plant.v).max():.1e} rad/s)")

    from pcc_pin.viewer import ArmViewer
    from pcc_pin.viewer.obstacles import draw_contacts, draw_scene

    viewer = ArmViewer(arm, radius=arm.radii, show_frames=False)
    draw_scene(viewer.root, scene)
    viewer.display(plant.q)
    draw_contacts(viewer.root, c, mu=plant.contact.model.friction, dot=0.006)  # dark: sticks
    viewer.frame_camera(azimuth=-75.0, elevation=12.0,
                        extra_points=np.array([[0.0, 0.0, 0.0], [0.7, 0.0, 0.1]]))
    args.html.parent.mkdir(parents=True, exist_ok=True)
    page = viewer.save_html(args.html)
    print(f"wrote {page}")
    if args.png is not None:
        from pcc_pin.viewer.screenshot import screenshot

        print(f"wrote {screenshot(page, args.png, size=(800, 600))}")
    viewer.close()


if __name__ == "__main__":
    main()
