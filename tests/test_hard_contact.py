"""Hard contact (Pinocchio's PGS on the Delassus matrix) in DiscretizedArm and HybridPlant.

Independent references: the links' forward kinematics of Pinocchio on a Data of the test's
own, the rigid robot's flange by Pinocchio times the test's own arcs (``test_contact``),
central differences of both written here, the models' G and K.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import one_joint_robot
from test_contact_plants import (
    _cdiff,
    _horizontal,
    _hybrid_point,
    _link_point,
    contact_moments,
    hybrid_at_rest_on_a_table,
)

from pcc_pin.errors import ParameterError
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.hybrid import HybridArm
from pcc_pin.sim import scene as sc
from pcc_pin.sim.contact import ContactModel
from pcc_pin.sim.discretized import DiscretizedArm
from pcc_pin.sim.hybrid_plant import HybridPlant

#: The largest penetration a rigid step leaves [m]: its constraint is on the velocity,
#: ``phi + h J v+ >= 0`` to the solver's tolerance, and the position's second-order drift
#: ``h^2 |d(J v)/dt|`` is left (measured below 1e-9 m at rest, ~1e-7 m right at an impact
#: at 1 m/s).
PENETRATION = 1e-6


def _cone(c, mu: float) -> None:  # noqa: ANN001
    ft = np.linalg.norm(c.friction_force, axis=1)
    assert np.all(c.normal_force > 0) and np.all(ft <= mu * c.normal_force * (1 + 1e-9))


def test_discretized_arm_rests_on_a_rigid_table_and_balances() -> None:
    """The links' capsules on a rigid table with friction 0.5: at rest ``G(q) + K q =
    sum_k J_k^T f_k`` (the mean forces of the last substep at the logged points, ``J_k``
    by central differences of the test's own forward kinematics) to 1e-6, no
    penetration, the friction in the cone."""
    rng = np.random.default_rng(2241)
    n, N = 2, 3
    k = rng.uniform(0.5, 2.0, n)
    L, mass = rng.uniform(0.12, 0.25, n), rng.uniform(0.05, 0.3, n)
    base = _horizontal()
    base[2, 3] = 0.03 + 0.02 * rng.uniform()
    d = DiscretizedArm(n, L, mass, links_per_segment=N, stiffness=k, damping=0.1 * k,
                       radius=0.02, base=base, scene=sc.Scene([sc.plane()]), hard_contact=True,
                       contact=ContactModel.for_weight(1.0, 0.02, friction=0.5))
    for _ in range(1500):
        d.step(1e-3)
    q, v = d.state()
    c = d.contacts()
    assert len(c) >= 1 and np.abs(v).max() < 1e-6
    assert c.penetration.max() < PENETRATION
    _cone(c, 0.5)
    Q = contact_moments(c, lambda x, s, u: _link_point(d, x, s, u), q, 0.02)
    assert all(_link_point(d, q, int(s), float(u))[2] - 0.02 > -PENETRATION
               for s, u in zip(c.segment, c.fraction))
    G = pin.computeGeneralizedGravity(d.model, d.model.createData(), q)
    residual = G + d.joint_stiffness * q + d.joint_damping * v - Q
    assert np.abs(residual).max() < 1e-6, np.abs(residual).max()
    assert np.abs(Q).max() > 1e-2


def test_discretized_arm_thrown_at_a_rigid_wall_stops_at_it() -> None:
    """A DiscretizedArm's tip thrown at a rigid wall at 1 m/s, 1 ms steps: no ball of the
    links' capsules (the test's own kinematics) gets into the wall by more than
    :data:`PENETRATION`, and the impact is plastic: the tip's normal velocity after it is
    below 5 % of the approach speed (no bounce)."""
    d = DiscretizedArm(2, 0.15, 0.1, links_per_segment=3, stiffness=1.0, damping=0.05,
                       radius=0.02, gravity=(0, 0, 0), hard_contact=True,
                       scene=sc.Scene([sc.plane(point=(0.022, 0, 0), normal=(-1, 0, 0))]),
                       contact=ContactModel.for_weight(1.0, 0.02, friction=0.0))
    q0 = np.zeros(d.nv)
    J = _cdiff(lambda x: _link_point(d, x, 2, 1.0), q0)
    d.set_state(q0, np.linalg.pinv(J) @ np.array([1.0, 0.0, 0.0]))
    balls = [(s, u) for s in (1, 2) for u in np.arange(1, 9) / 8]
    touched, vx = [], []
    for _ in range(25):
        d.step(1e-3)
        q, v = d.state()
        worst = max(_link_point(d, q, s, u)[0] + 0.02 - 0.022 for s, u in balls)
        assert worst < PENETRATION, worst
        touched.append(len(d.contacts()) > 0)
        vx.append(float((_cdiff(lambda x: _link_point(d, x, 2, 1.0), q) @ v)[0]))
    first = touched.index(True)
    assert max(map(abs, vx[first + 1:])) < 0.05, vx


def test_hybrid_plant_rests_on_a_rigid_table_and_balances() -> None:
    """The arm on a pitching rigid joint (held by a PD) sags onto a rigid table with
    friction 0.5: at rest ``G(q) + [0; K q_s] - sum_k J_k^T f_k = [tau_r; 0]`` with ``J_k``
    (rigid columns included) by central differences of the test's own flange placement
    and arcs, no penetration, the friction in the cone; bad options raise."""
    arm, hy, table, plant = hybrid_at_rest_on_a_table(2242, friction=0.5, hard_contact=True)
    c = plant.contacts()
    q = plant.q
    assert len(c) >= 1 and np.abs(plant.v).max() < 1e-6
    assert c.penetration.max() < PENETRATION
    _cone(c, 0.5)
    Q = contact_moments(c, lambda x, s, u: _hybrid_point(hy, x, s, u), q, 0.02)
    balance = hy.gravity(q) - Q
    balance[hy.soft_rows] += arm.stiffness_matrix() @ q[hy.soft_rows]
    tau_r = -5.0 * q[:1] - 0.3 * plant.v[:1]
    assert np.abs(balance - np.r_[tau_r, np.zeros(arm.nq)]).max() < 1e-6
    assert np.abs(Q).max() > 1e-2 and abs(q[0]) > 1e-3
    assert plant.energy() == pytest.approx(hy.kinetic_energy(q, plant.v)
                                           + hy.potential_energy(q))
    with pytest.raises(ParameterError, match="needs a Scene with obstacles"):
        HybridPlant(hy, hard_contact=True)
    with pytest.raises(ParameterError, match="self_contact"):
        HybridPlant(hy, scene=sc.Scene([table]), hard_contact=True, self_contact=True)
    with pytest.raises(ParameterError, match="needs a Scene with obstacles"):
        DiscretizedArm(2, hard_contact=True)


def test_hybrid_plant_swung_into_a_rigid_wall_stops_at_it() -> None:
    """The arm on a rigid joint about y (no gravity, the joint free) swung at a rigid wall,
    its tip at ~1 m/s: no ball of the tube (the test's own flange placement and arcs) gets
    into the wall by more than :data:`PENETRATION` at any step end, and the impact is
    plastic: the tip's normal velocity over the 6 ms from the impact on stays below 5 % of
    the approach speed (measured 2.8 % in the impact's step, then ~1e-4 m/s; later the soft
    arm's own swing takes the tip off the wall)."""
    arm = SoftArm(2, 0.15, 0.1, 1.0, 0.05, coordinates="theta_xy", radius=0.02,
                  gravity=(0, 0, 0))
    robot = one_joint_robot(pin.JointModelRY())
    robot.gravity = pin.Motion.Zero()
    hy = HybridArm(robot, arm, "flange")
    wall = sc.plane(point=(0.05, 0, 0), normal=(-1, 0, 0))
    plant = HybridPlant(hy, scene=sc.Scene([wall]), hard_contact=True,
                        contact=ContactModel.for_arm(arm, friction=0.0))
    q0 = np.zeros(hy.nq)
    w = 1.0 / np.linalg.norm(_cdiff(lambda x: _hybrid_point(hy, x, 2, 1.0), q0)[:, 0])
    plant.set_state(q0, np.r_[w, np.zeros(arm.nq)])  # the tip at 1 m/s towards +x
    balls = [(s, u) for s in (1, 2) for u in np.arange(1, 9) / 8]
    touched, vx = [], []
    for _ in range(60):
        plant.step(1e-3)
        q = plant.q
        worst = max(_hybrid_point(hy, q, s, u)[0] + 0.02 - 0.05 for s, u in balls)
        assert worst < PENETRATION, worst
        touched.append(len(plant.contacts()) > 0)
        vx.append(float((_cdiff(lambda x: _hybrid_point(hy, x, 2, 1.0), q) @ plant.v)[0]))
    first = touched.index(True)
    assert max(map(abs, vx[first:first + 6])) < 0.05, vx
