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


def test_twisted_points_move_with_their_jacobians() -> None:
    """The compiled backbone points of a twisting arm (``psi`` last in each segment): at
    ``psi = 0`` those of the arm without twist coordinates, bit for bit; a twist moves the
    segments beyond; every Jacobian column (bending and twist) is the central difference of
    the positions and of the frames (``dR R^T``)."""
    import pinocchio as pin

    from pcc_pin.model.backbone import _points, _positions

    rng = np.random.default_rng(2505)
    n, d = 3, 3
    L = rng.uniform(0.1, 0.3, n)
    R0, o0 = pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-0.5, 0.5, 3)
    seg, u = np.array([1, 2, 3, 3], np.int64), np.array([0.4, 1.0, 0.3, 0.9])

    def points(x: np.ndarray) -> tuple[np.ndarray, ...]:
        k = seg.size
        pos, rot = np.empty((k, 3)), np.empty((k, 3, 3))
        Jp, Jw = np.zeros((k, 3, d * n)), np.zeros((k, 3, d * n))
        curv = np.ascontiguousarray(x.reshape(n, d)[:, :2])
        _points(curv, L, R0, o0, d, -1, 2, np.ascontiguousarray(x[2::3]), seg, u, pos, rot,
                Jp, Jw)
        return pos, rot, Jp, Jw

    x = rng.normal(0.0, 0.7, d * n)
    pos, rot, Jp, Jw = points(x)
    only = np.empty_like(pos)  # the positions-only path: the same floats
    _positions(np.ascontiguousarray(x.reshape(n, d)[:, :2]), L, np.ascontiguousarray(x[2::3]),
               R0, o0, seg, u, only)
    assert np.array_equal(only, pos)
    flat = x.copy()
    flat[2::3] = 0.0
    p0, r0, _, _ = points(flat)
    k = seg.size  # the same arm without twist coordinates
    pb, rb = np.empty((k, 3)), np.empty((k, 3, 3))
    _points(np.ascontiguousarray(flat.reshape(n, d)[:, :2]), L, R0, o0, 2, -1, -1, np.zeros(n),
            seg, u, pb, rb, np.zeros((k, 3, 2 * n)), np.zeros((k, 3, 2 * n)))
    assert np.array_equal(pb, p0) and np.array_equal(rb, r0)
    assert np.abs(pos[1:] - p0[1:]).max() > 1e-3  # twist turns the segments beyond
    eps = 1e-6
    for a in range(d * n):
        dx = np.zeros(d * n)
        dx[a] = eps
        (pp, rp, _, _), (pm, rm, _, _) = points(x + dx), points(x - dx)
        assert np.abs((pp - pm) / (2 * eps) - Jp[:, :, a]).max() < 1e-8
        S = np.einsum("kab,kcb->kac", (rp - rm) / (2 * eps), rot)
        assert np.abs(np.stack([S[:, 2, 1], S[:, 0, 2], S[:, 1, 0]], 1) - Jw[:, :, a]).max() \
            < 1e-8


def test_broad_phase_keeps_every_pair_within_the_margin() -> None:
    """``ContactPairs.start``'s candidates hold every pair of a tube ball and an obstacle
    whose signed distance (coal's, ``Scene.distance``; a plane's written here) is within the
    margin, on random arms (extensible and twisting ones too) and states among random
    obstacles of every kind near the arm, and leave out most of the others."""
    from pcc_pin.model.backbone import backbone_points
    from pcc_pin.sim.contact import Surface

    rng = np.random.default_rng(2506)
    kept = far = 0
    for trial in range(12):
        n = int(rng.integers(2, 5))
        extensible, twist = bool(trial % 3 == 1), bool(trial % 3 == 2)
        kw = dict(extensible=True, axial_stiffness=100.0) if extensible else {}
        arm = SoftArm(n, rng.uniform(0.05, 0.25, n), 0.1, 1.0, 0.05, coordinates="theta_xy",
                      radius=rng.uniform(0.01, 0.03), twist=twist, **kw)
        q = rng.normal(0.0, 0.8, arm.nq)
        if extensible:
            q[2::3] = rng.uniform(-0.2, 0.2, n) * arm.lengths
        sf = Surface.of(arm)
        centres = backbone_points(arm, q, sf.segment, sf.fraction).position

        def near_arm(centres: np.ndarray = centres) -> np.ndarray:
            return centres[rng.integers(len(centres))] + rng.normal(0.0, 0.05, 3)

        rpy, size = rng.uniform(-np.pi, np.pi, 3), rng.uniform(0.02, 0.1, 3)
        obstacles = [sc.plane(near_arm(), rng.normal(size=3)),
                     sc.box(size, near_arm(), rpy=rpy), sc.sphere(size[0], near_arm()),
                     sc.cylinder(size[1], size[2], near_arm(), rpy=rpy[::-1]),
                     sc.capsule(size[2], size[0], near_arm(), rpy=-rpy)]
        scene = sc.Scene(obstacles)
        pairs = cp.ContactPairs(ContactForces(arm, scene))
        margin = float(arm.radii.max())
        pairs.start(q, np.zeros(arm.nq), margin)
        found = {(int(b), int(j)) for b, j in pairs.pairs}
        for j, o in enumerate(scene.obstacles):
            for b, (c, r) in enumerate(zip(centres, sf.radius)):
                if o.kind == "plane":
                    d = (c - o.placement[:3, 3]) @ o.placement[:3, 2] - r
                else:
                    d = scene.distance(j, c, float(r))[0]
                if d <= margin:
                    assert (b, j) in found, (trial, b, j, d)
                    kept += 1
                else:
                    far += (b, j) not in found
    assert kept > 100 and far > 1000
