"""Clearance-constrained IK: distances and Jacobians against central differences, the margin
kept where the unconstrained IK collides."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cdiff, chain, segment_names

from pcc_pin import load_arm
from pcc_pin.control.clearance import clear_path, clear_reach, clearances, tracked_path
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.ik import nearest_reachable
from pcc_pin.sim import scene as sc
from pcc_pin.sim.pcc_plant import PCCPlant
from pcc_pin.studies.grids import ArmRanges, random_arm


def test_clearance_jacobian_against_differences() -> None:
    """Random arms among a random box and ball: ``dd/dc`` is the central difference of the
    distances (coal's, in the test evaluated at shifted postures)."""
    rng = np.random.default_rng(77)
    for _ in range(3):
        arm = random_arm(rng, ArmRanges(segments=(2, 4))).build(coordinates="theta_xy")
        c = rng.uniform(-0.8, 0.8, arm.nq)
        mid = arm.tip(c) * 0.6 + rng.normal(scale=0.02, size=3)
        scene = sc.Scene([sc.sphere(0.03, mid), sc.box((0.05, 0.08, 0.04), mid + 0.1,
                                                        rpy=rng.uniform(-1, 1, 3))])
        d, J = clearances(arm, scene, c, 1.0)
        assert d.size > 0
        Jd = cdiff(lambda x, a=arm, s=scene: clearances(a, s, x, 1.0)[0], c, 1e-6)
        assert np.abs(J - Jd).max() < 1e-5 * max(1.0, np.abs(J).max())


def test_clear_reach_keeps_the_margin_behind_a_cylinder() -> None:
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    scene = sc.Scene([sc.cylinder(0.05, 1.0, (0.3, 0.0, -0.6))])
    target = np.array([0.45, 0.0, -0.6])
    c_free = nearest_reachable(arm, target)[0]
    assert clearances(arm, scene, c_free, 1.0)[0].min() < 0.0  # the plain IK collides
    r = clear_reach(arm, scene, target, 0.02, start=c_free)
    assert r.reached and r.error < 1e-3
    assert clearances(arm, scene, r.c, 1.0)[0].min() >= 0.02 - 1e-6
    # a target inside the cylinder is out of reach without contact
    inside = clear_path(arm, scene, [target, [0.3, 0.0, -0.6]], 0.02, start=r.c)
    assert not inside.reached and inside.clearance.min() >= 0.02 - 1e-6


def test_clear_reach_does_not_depend_on_the_last_bit() -> None:
    """The answer of ``clear_reach`` behind the cylinder is the same for targets moved by
    1e-15 to 1e-9 m along each axis (the tip's rounding and far beyond) and with the tip
    computed by another implementation (the test's closed-form chain, which rounds
    differently): the same verdict, the error within 1e-6 m (SLSQP's ``ftol``, 1e-12 m^2 on
    the cost, leaves the tip ~1e-7 m loose along the redundant postures), the margin kept to
    1e-9 m. Before, a pass stopped at SLSQP's iteration limit was taken as the answer: one
    ulp of the tip moved it from 0.39 to 1.42 mm off, the clearance to 0.019965 m."""
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    scene = sc.Scene([sc.cylinder(0.05, 1.0, (0.3, 0.0, -0.6))])
    target = np.array([0.45, 0.0, -0.6])
    start = nearest_reachable(arm, target)[0]
    moved = [target + s * np.eye(3)[a] for s in (1e-15, -1e-12, 1e-9) for a in range(3)]
    runs = [clear_reach(arm, scene, p, 0.02, start=start) for p in [target, *moved]]

    def closed_form_tip(c: np.ndarray) -> np.ndarray:
        pairs = [x for phi, theta, _ in segment_names(c, "theta_xy") for x in (phi, theta)]
        return chain(np.array(pairs), arm.lengths, arm.base)[-1][:3, 3]

    other = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    other.tip = closed_form_tip  # type: ignore[method-assign]
    assert np.abs(other.tip(start) - arm.tip(start)).max() < 1e-15
    runs.append(clear_reach(other, scene, target, 0.02, start=start))
    errors = np.array([r.error for r in runs])
    assert all(r.reached for r in runs)
    assert errors.max() - errors.min() < 1e-6
    assert min(r.clearance for r in runs) >= 0.02 - 1e-9


def test_mpc_clearance_penalty_gradient() -> None:
    """The MPC node's cost with the clearance penalty: its gradient in ``q`` is the central
    difference of its value, at a posture whose tube enters the cylinder's margin."""
    pytest.importorskip("crocoddyl")
    from pcc_pin.control.mpc import action_model

    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    scene = sc.Scene([sc.cylinder(0.05, 1.0, (0.3, 0.0, -0.6))])
    node = action_model(arm, 0.02, terminal=True)
    node.scene, node.margin = scene, 0.02
    node.p_ref = np.array([0.45, 0.0, -0.6])
    c = clear_reach(arm, scene, node.p_ref, 0.0, start=nearest_reachable(arm, node.p_ref)[0]).c
    # inside the margin (on the constraint d >= 0 to the solver's tolerance)
    assert -1e-9 <= clearances(arm, scene, c, 1.0)[0].min() < 0.02

    def cost(q: np.ndarray) -> float:
        data = node.createData()
        node.calc(data, np.concatenate([q, np.zeros(arm.nq)]))
        return np.array([data.cost])

    data = node.createData()
    x = np.concatenate([c, np.zeros(arm.nq)])
    node.calc(data, x)
    node.calcDiff(data, x)
    g = cdiff(cost, c, 1e-6)[0]
    assert np.abs(np.asarray(data.Lx)[: arm.nq] - g).max() < 1e-5 * np.abs(g).max()


def test_executed_motion_keeps_the_margin_on_the_plant() -> None:
    """Around the cylinder: the plan at ``margin +`` the tracking allowance, run by the default
    loop on a plant with the cylinder: the *plant's* tube (its logged postures) keeps the
    margin all along, with no contact (planned at the bare margin, a 3.5 s motion took it
    1.5 mm inside). The plant is the model here: model error is not covered."""
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    scene = sc.Scene([sc.cylinder(0.05, 1.0, (0.3, 0.0, -0.6))])
    start, via, target = arm.tip(np.zeros(arm.nq)), np.array([0.3, 0.15, -0.75]), \
        np.array([0.45, 0.0, -0.6])
    s = np.linspace(0.0, 1.0, 21)[:, None]
    P = np.vstack([start + s * (via - start), via + s[1:] * (target - via)])
    times = np.linspace(0.5, 3.5, len(P))
    margin = 0.02
    plan, ref, allowance = tracked_path(arm, scene, P, times, margin, 1000.0)
    assert plan.reached and 0.0 < allowance < 0.01
    plant = PCCPlant(arm, scene=scene, record_contacts=True)
    log = run_closed_loop(plant, arm, ref, 4.0, progress=False)
    d = np.array([clearances(arm, scene, q, 1.0)[0].min() for q in log.q[::5]])
    assert d.min() >= margin, f"the plant's tube came {1e3 * (margin - d.min()):.2f} mm inside"
    assert len(plant.contact_record.arrays()["time"]) == 0
    assert np.linalg.norm(log.tip[-1] - target) < 2e-3
