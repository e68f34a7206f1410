"""Self-contact between non-adjacent segments, in every plant.

Independent references: MODEL.md's arcs written in ``test_contact`` (``_point``), the links'
forward kinematics of Pinocchio on a Data of the test's own, the test's own ball sampling
(``ceil(L / r)`` balls at ``u = j / N``), central differences of a potential written here,
the models' K and moment map, momentum and energy.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import one_joint_robot
from test_contact import _point, _to_xy
from test_contact_plants import _cdiff, _link_point

from pcc_pin.model.arm import SoftArm
from pcc_pin.model.hybrid import HybridArm
from pcc_pin.sim.contact import ContactForces, ContactModel
from pcc_pin.sim.discretized import DiscretizedArm
from pcc_pin.sim.hybrid_plant import HybridPlant
from pcc_pin.sim.pcc_plant import PCCPlant
from pcc_pin.sim.scene import Scene


def _balls(lengths: np.ndarray, r: float) -> list[tuple[int, float]]:
    """The test's own sampling of the tube: ``(segment, u)`` of ``ceil(L / r)`` balls a
    segment at ``u = 1/N .. 1``."""
    return [(i + 1, j / N) for i, L in enumerate(lengths)
            for N in [math.ceil(L / r - 1e-9)] for j in range(1, N + 1)]


def _curled(rng: np.random.Generator, n: int, coordinates: str, extensible: bool
            ) -> tuple[SoftArm, np.ndarray]:
    """A random arm and a state where its first and third segments' tubes overlap: every
    segment bent ~2.3-2.5 rad in nearly one plane (7 rad in all: past a full turn)."""
    r = 0.015
    arm = SoftArm(n, rng.uniform(0.13, 0.17, n), 0.05, 0.5, 0.05, coordinates="theta_xy",
                  radius=r, gravity=(0, 0, 0), extensible=extensible)
    d = 3 if extensible else 2
    q = np.zeros(d * n)
    q[1::d][:n] = rng.uniform(2.3, 2.5, n)
    q[0::d][:n] = rng.normal(0, 0.05, n)
    if extensible:
        q[2::d] = rng.uniform(-0.01, 0.01, n)
    own = arm.replace(coordinates=coordinates)
    if coordinates != "theta_xy":  # to (phi, theta)
        for i in range(n):
            tx, ty = q[d * i], q[d * i + 1]
            q[d * i], q[d * i + 1] = math.atan2(ty, tx), math.hypot(tx, ty)
    return own, q


def _potential(arm: SoftArm, q: np.ndarray, model: ContactModel) -> float:
    """``sum k delta^(e + 1) / (e + 1)`` over the test's ball pairs of segments at least two
    apart, centres from the test's own arcs."""
    r = float(arm.radii[0])
    c = _to_xy(arm, q)
    balls = _balls(arm.lengths, r)
    p = {b: _point(arm, c, *b)[0] for b in balls}
    V = 0.0
    for a in balls:
        for b in balls:
            if b[0] >= a[0] + 2:
                delta = 2 * r - np.linalg.norm(p[a] - p[b])
                if delta > 0:
                    V += model.stiffness * delta ** (model.exponent + 1) / (model.exponent + 1)
    return V


@pytest.mark.parametrize("coordinates", ["theta_xy", "phi_theta"])
@pytest.mark.parametrize("extensible", [False, True])
def test_self_contact_force_is_the_gradient_of_the_tests_potential(coordinates: str,
                                                                   extensible: bool) -> None:
    """Conservative law (no dissipation, no friction): the self-contacts' generalised force
    is ``-dV/dq`` of the test's own potential over the pairs of balls two or more segments
    apart (central differences in the arm's own coordinates): the forces are equal and
    opposite (``(J_a - J_b)^T f``) and adjacent segments, whose tubes overlap at every joint,
    are left out (including them changes ``Q`` by far more than the tolerance)."""
    rng = np.random.default_rng(2221 + 2 * extensible + (coordinates == "phi_theta"))
    arm, q = _curled(rng, 3, coordinates, extensible)
    model = ContactModel.for_arm(arm, dissipation=0.0, friction=0.0)
    c = ContactForces(arm, Scene(), model, self_contact=True).evaluate(q, np.zeros(arm.nq))
    assert len(c) >= 1 and set(c.obstacle.tolist()) <= {-3, -1}
    grad = np.zeros(arm.nq)
    eps = 1e-7
    for a in range(arm.nq):
        dq = np.zeros(arm.nq)
        dq[a] = eps
        grad[a] = (_potential(arm, q + dq, model) - _potential(arm, q - dq, model)) / (2 * eps)
    scale = np.abs(grad).max()
    assert scale > 1e-3
    assert np.abs(c.generalised + grad).max() < 1e-6 * max(1.0, scale), (c.generalised, -grad)


def test_self_contact_moves_no_floating_base() -> None:
    """An arm on a rigid body free to translate (``JointModelTranslation``), no gravity,
    curled by its moments from rest until it presses on itself (friction 0.5): the
    self-contacts' generalised force has zero rigid rows (no net force on the system, to
    round-off of its size), and the base's generalised momentum ``(B v)_rigid`` (the
    system's linear momentum, zero at the start) stays below 1e-4 of the contact impulse
    (measured 1.2e-5 N s against 1.5 N s: the step's error; forces on one side only would
    leave the whole impulse)."""
    rng = np.random.default_rng(2225)
    arm, q = _curled(rng, 3, "theta_xy", False)
    robot = one_joint_robot(pin.JointModelTranslation())
    robot.gravity = pin.Motion.Zero()
    hy = HybridArm(robot, arm, "flange")
    plant = HybridPlant(hy, contact=ContactModel.for_arm(arm, friction=0.5), self_contact=True)
    plant.apply(np.r_[np.zeros(3), 0.5 * q])
    impulse, touched, drift = 0.0, 0, 0.0
    for _ in range(450):
        plant.step(1e-3)
        c = plant.contacts()
        if len(c):
            touched += 1
            Q = c.generalised
            assert np.abs(Q[hy.rigid]).max() <= 1e-12 * np.abs(Q).max()
            impulse += 1e-3 * float(np.linalg.norm(c.force, axis=1).sum())
        drift = max(drift, np.abs(hy.mass_matrix(plant.q)[hy.rigid] @ plant.v).max())
    assert touched >= 100 and impulse > 0.5
    assert drift < 1e-4 * impulse, (drift, impulse)


def test_a_curled_discretized_arm_touches_itself_and_balances() -> None:
    """The links' capsules: a DiscretizedArm hanging under gravity, curled by moments past a
    full turn, stops at its own capsules (without self-contact they pass through) and at
    rest ``G(q) + K q + D qd - tau_m(q) = sum_k (J_a - J_b)^T f_k`` (``G`` of a Data of the
    test's own), ``J`` by central differences of the test's own forward
    kinematics at the two balls (the other found as the test's ball of segment ``-obstacle``
    at ``p_a - (2 r - delta) n``); the record keeps them (``obstacle`` the other segment,
    negated). Frictionless: it settles exponentially (``|qd|`` 3e-8 rad/s at 2 s), where
    with friction a sticking contact's creep (~6e-5 rad/s) leaves the step's ``h dQ/dq
    qd`` (~5e-7 N m) in a balance checked to 1e-6 (``PCCPlant``'s test has friction)."""
    rng = np.random.default_rng(2226)
    n, N, r = 3, 4, 0.015
    L = rng.uniform(0.13, 0.17, n)
    # N joints in series per segment: k_j = N k bends the segment by N m / k_j = m / k
    kw = dict(links_per_segment=N, stiffness=0.5 * N, damping=0.05 * N, radius=r)
    tau = np.zeros(2 * n)
    tau[1::2] = 0.5 * rng.uniform(2.3, 2.5, n)  # ~2.4 rad a segment
    free = DiscretizedArm(n, L, 0.05, **kw)
    free.apply(tau)
    for _ in range(800):
        free.step(1e-3)
    q_free = free.state()[0]
    own = [(s, u, _link_point(free, q_free, s, u)) for s, u in _balls(L, r)]

    def gap(q: np.ndarray) -> float:  # closest ball centres of segments 1 and 3, minus 2 r
        p = [(s, _link_point(free, q, s, u)) for s, u, _ in own]
        return min(np.linalg.norm(a - b) for sa, a in p for sb, b in p
                   if sa == 1 and sb == 3) - 2 * r

    assert gap(q_free) < -0.5 * r  # passes through itself
    d = DiscretizedArm(n, L, 0.05, **kw, self_contact=True, record_contacts=True,
                       contact=ContactModel.for_weight(9.81 * 3 * 0.05, r, friction=0.0))
    d.apply(tau)
    for _ in range(2000):
        d.step(1e-3)
    q, v = d.state()
    c = d.contacts()
    assert len(c) >= 1 and set(c.obstacle.tolist()) <= {-3, -1}
    assert -0.2 * r < gap(q) < 0 and np.abs(v).max() < 1e-3
    l = L / N  # the links' own balls: ceil(l / r) a link, at z = l j / N_l on its axis
    balls = [(s + 1, (k * l[s] + l[s] * j / M) / L[s]) for s in range(n) for k in range(N)
             for M in [math.ceil(l[s] / r - 1e-9)] for j in range(1, M + 1)]
    pos = np.array([_link_point(d, q, s, u) for s, u in balls])
    Q = np.zeros(d.nv)
    for j in range(len(c)):
        sa, ua, sb = int(c.segment[j]), float(c.fraction[j]), -int(c.obstacle[j])
        pa = _link_point(d, q, sa, ua)
        assert np.abs(c.point[j] + r * c.normal[j] - pa).max() < 1e-12
        pb = pa - (2 * r - c.penetration[j]) * c.normal[j]
        k = np.argmin(np.linalg.norm(pos - pb, axis=1))
        assert balls[k][0] == sb and np.linalg.norm(pos[k] - pb) < 1e-12
        Ja = _cdiff(lambda x, s=sa, u=ua: _link_point(d, x, s, u), q)
        Jb = _cdiff(lambda x, s=sb, u=balls[k][1]: _link_point(d, x, s, u), q)
        Q += (Ja - Jb).T @ c.force[j]
    G = pin.computeGeneralizedGravity(d.model, d.model.createData(), q)
    residual = G + d.joint_stiffness * q + d.joint_damping * v - d.moment_torques(tau) - Q
    assert np.abs(residual).max() < 1e-6, np.abs(residual).max()
    assert np.abs(Q).max() > 1e-2
    rec = d.contact_record.arrays()
    last = rec["time"] == rec["ticks"][-1]
    assert np.array_equal(rec["obstacle"][last], c.obstacle)
    assert np.array_equal(rec["normal_force"][last], c.normal_force)


def _bounces(rng: np.random.Generator, friction: float) -> PCCPlant:
    """A random 3-segment arm (no gravity, beta/k 0.01-0.05) curled to a fraction ``s`` of
    a state ``q`` where its first and third segments overlap (``s`` 0.85, less while the
    tubes touch there: at most 0.05 from the touch), thrown further into the curl at
    ``1.5 w`` (``w`` the speed that just reaches ``q`` against the springs, from the mass
    matrix there) plus a random kick: it hits itself, bounces and swings on, unactuated."""
    arm, q = _curled(rng, 3, "theta_xy", False)
    k = rng.uniform(0.3, 1.0, 3)
    arm = SoftArm(3, arm.lengths, rng.uniform(0.03, 0.08, 3), k, rng.uniform(0.01, 0.05) * k,
                  coordinates="theta_xy", radius=0.015, gravity=(0, 0, 0))
    plant = PCCPlant(arm, self_contact=True,
                     contact=ContactModel.for_arm(arm, dissipation=0.0, friction=friction))
    s = 0.85
    while len(plant.contact.evaluate(s * q, np.zeros(6))):
        s -= 0.05
    barrier = 0.5 * (1 - s ** 2) * q @ arm.stiffness_matrix() @ q
    w = 1.5 * math.sqrt(2 * barrier / (q @ arm.mass_matrix(s * q) @ q))
    plant.set_state(s * q, w * q + rng.normal(0, 0.1, 6))
    return plant


@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_self_contact_energy_never_rises_across_impacts(friction: float) -> None:
    """No actuation, no contact dissipation: the energy (kinetic + elastic + the
    self-contacts' elastic energy) never rises over one step by more than the step's own
    error bound (``test_contact.ENERGY_STEP_ERROR``), nor across any contact episode (last
    state before the touch to the first after the separation), over arms drawn until two
    impacts were seen (about half the draws hit themselves: the others pass beside;
    ``scripts/bench_contact.py --passivity --self`` counts many more)."""
    from test_contact import ENERGY_STEP_ERROR

    rng = np.random.default_rng(int(2230 + 10 * friction))
    impacts = arms = closed = 0
    while impacts < 2 and arms < 6:
        arms += 1
        plant = _bounces(rng, friction)
        E = [plant.energy()]
        start, touching = None, False
        for _ in range(25):  # the impact is over within ~10 ms
            plant.step(1e-3)
            E.append(plant.energy())
            now = len(plant.contacts()) > 0
            if now and not touching:
                impacts += 1
                start = E[-2]
            elif touching and not now:
                assert E[-1] - start <= 0.0, (E[-1] - start, E[0])
                closed += 1
            touching = now
        assert np.diff(E).max() <= ENERGY_STEP_ERROR * E[0], (np.diff(E).max(), E[0])
    assert impacts >= 2 and closed >= 2
