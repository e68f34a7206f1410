"""The compiled broad phase of PCCPlant's contact (``sim.contact_pairs``) against coal.

Its distances are exact (and used as such) for planes, balls, boxes, cylinders and capsules
with the ball's centre outside the solid, and otherwise lower bounds on the centre's distance
to the solid less the radius (negative where they touch, so coal decides): both checked
against coal's signed distance (``Scene.distance``) on random obstacles and balls.
"""

from __future__ import annotations

import numpy as np
import pytest

from pcc_pin.model.arm import SoftArm
from pcc_pin.sim import contact_pairs as cp
from pcc_pin.sim import scene as sc
from pcc_pin.sim.contact import ContactForces


def _obstacle(rng: np.random.Generator, kind: str) -> sc.Obstacle:
    at, rpy = rng.uniform(-0.2, 0.2, 3), rng.uniform(-np.pi, np.pi, 3)
    size = rng.uniform(0.02, 0.2, 3)
    return {"box": lambda: sc.box(size, at, rpy=rpy),
            "sphere": lambda: sc.sphere(size[0], at),
            "cylinder": lambda: sc.cylinder(size[0], size[1], at, rpy=rpy),
            "capsule": lambda: sc.capsule(size[0], size[1], at, rpy=rpy),
            "plane": lambda: sc.plane(at, rng.normal(size=3))}[kind]()


@pytest.mark.parametrize("kind", ["plane", "box", "sphere", "cylinder", "capsule"])
def test_bounds_are_coals_distances_where_exact_and_below_them_elsewhere(kind: str) -> None:
    rng = np.random.default_rng(["plane", "box", "sphere", "cylinder", "capsule"].index(kind))
    arm = SoftArm(1, 0.2, 0.1, 1.0, 0.05, coordinates="theta_xy", radius=0.02)
    exact = 0
    for _ in range(10):
        scene = sc.Scene([_obstacle(rng, kind)])
        pairs = cp.ContactPairs(ContactForces(arm, scene))
        g, code = pairs._C[-5 - cp.OBSTACLE: -5], int(pairs._I[-1])
        for _ in range(30):
            p, r = rng.uniform(-0.4, 0.4, 3), rng.uniform(0.005, 0.05)
            normal = np.zeros(3)
            bound, is_exact = cp._bound(p, r, g, code, normal)
            if kind == "plane":
                o = scene.obstacles[0]
                n = o.placement[:3, 2]
                d, nc = (p - o.placement[:3, 3]) @ n - r, n
            else:
                d, nc, _ = scene.distance(0, p, r)
            if is_exact:
                exact += 1
                assert abs(bound - d) < 1e-12 and np.abs(normal - nc).max() < 1e-9
            else:  # a bound on the centre's distance to the solid (0 inside), less r
                assert bound <= max(d, -r) + 1e-12 and (d >= 0 or bound < 0)
    assert exact > 150  # most balls are outside the solid
