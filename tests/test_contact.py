"""Contact with a scene and external loads in PCCPlant: the backbone's closed-form points,
statics on a plane, stick and slip, passivity over impacts, a tip hitting a wall.

Independent references: the constant-curvature arcs written here in (phi, theta) (MODEL.md's
formula, not the package's), central differences of them, the model's G and K, the model's
own wrench kernel (``arm.external_force``), energy.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import arc_transform, one_joint_robot

from pcc_pin.errors import ParameterError, ShapeError
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.backbone import backbone_points, backbone_positions
from pcc_pin.sim import scene as sc
from pcc_pin.sim.contact import ContactModel
from pcc_pin.sim.forces import PointLoad
from pcc_pin.sim.pcc_plant import PCCPlant


# -- an independent backbone: MODEL.md's arcs (conftest.arc_transform) chained here -------------
def _point(arm: SoftArm, c: np.ndarray, seg: int, u: float) -> tuple[np.ndarray, np.ndarray]:
    """World ``(p, R)`` of the point at ``u`` of segment ``seg`` (1-based), curvature-vector
    coordinates ``c`` (with ``delta_L`` after each pair when extensible)."""
    d = 3 if arm.extensible else 2
    R, o = arm.base[:3, :3].copy(), arm.base[:3, 3].copy()
    for i in range(seg):
        tx, ty = c[d * i], c[d * i + 1]
        L = arm.lengths[i] + (c[d * i + 2] if arm.extensible else 0.0)
        f = u if i == seg - 1 else 1.0
        T = arc_transform(math.atan2(ty, tx), f * math.hypot(tx, ty), f * L)
        o = o + R @ T[:3, 3]
        R = R @ T[:3, :3]
    return o, R


def _to_xy(arm: SoftArm, q: np.ndarray) -> np.ndarray:
    """Curvature-vector coordinates of ``q`` (phi_theta: written here, not the chart's)."""
    if arm.coordinates == "theta_xy":
        return np.asarray(q, float)
    d = 3 if arm.extensible else 2
    c = np.array(q, float)
    for i in range(arm.n_segments):
        phi, th = q[d * i], q[d * i + 1]
        c[d * i], c[d * i + 1] = th * math.cos(phi), th * math.sin(phi)
    return c


def _jacobians(arm: SoftArm, q: np.ndarray, seg: int, u: float, eps: float = 1e-6
               ) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of :func:`_point` in ``q`` (arm's coordinates): ``(J_p, J_w)``."""
    Jp, Jw = np.zeros((3, arm.nq)), np.zeros((3, arm.nq))
    for a in range(arm.nq):
        dq = np.zeros(arm.nq)
        dq[a] = eps
        pp, Rp = _point(arm, _to_xy(arm, q + dq), seg, u)
        pm, Rm = _point(arm, _to_xy(arm, q - dq), seg, u)
        Jp[:, a] = (pp - pm) / (2 * eps)
        S = (Rp - Rm) / (2 * eps) @ _point(arm, _to_xy(arm, q), seg, u)[1].T
        Jw[:, a] = [S[2, 1], S[0, 2], S[1, 0]]
    return Jp, Jw


def _random_base(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(*rng.uniform(-math.pi, math.pi, 3))
    T[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return T


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
@pytest.mark.parametrize("extensible", [False, True])
def test_backbone_points_are_the_arcs_and_their_derivatives(coordinates: str,
                                                            extensible: bool) -> None:
    rng = np.random.default_rng(22)
    arm = SoftArm(3, rng.uniform(0.05, 0.4, 3), 0.1, coordinates=coordinates,
                  extensible=extensible, base=_random_base(rng))
    q = rng.uniform(-2.0, 2.0, arm.nq)
    if extensible:
        q[2::3] = rng.uniform(-0.3, 0.3, 3) * arm.lengths
    seg = np.array([1, 1, 2, 2, 3, 3, 3])
    u = np.concatenate([rng.uniform(0, 1, 6), [1.0]])
    b = backbone_points(arm, q, seg, u)
    # the positions-only path (broad phases) gives the same floats
    assert np.array_equal(backbone_positions(arm, q, seg, u), b.position)
    for k in range(len(seg)):
        p, R = _point(arm, _to_xy(arm, q), int(seg[k]), float(u[k]))
        assert np.abs(b.position[k] - p).max() < 1e-14
        assert np.abs(b.rotation[k] - R).max() < 1e-14
        Jp, Jw = _jacobians(arm, q, int(seg[k]), float(u[k]))
        assert np.abs(b.linear[k] - Jp).max() < 1e-8
        assert np.abs(b.angular[k] - Jw).max() < 1e-8
    # the tip is S_n, and its Jacobian the model's (Pinocchio on the augmented robot)
    assert np.abs(b.linear[-1] - arm.tip_jacobian(q)).max() < 1e-13
    assert np.abs(b.position[-1] - arm.tip(q)).max() < 1e-14


def test_backbone_points_straight_and_bad_input() -> None:
    arm = SoftArm(2, 0.2, 0.1, coordinates="theta_xy")
    b = backbone_points(arm, np.zeros(4), [1, 2], [0.5, 0.25])
    assert np.allclose(b.position, [[0, 0, 0.1], [0, 0, 0.25]], atol=1e-16)
    # straight: bending a segment by theta moves its own point at u sideways by
    # u^2 L theta / 2 (the sub-arc's end), and a point at height h above the segment's end
    # by (L / 2 + h) theta (the end's chord, then the rotation)
    expect = np.zeros((3, 4))
    expect[0, 0] = expect[1, 1] = 0.1 + 0.25 * 0.2
    expect[0, 2] = expect[1, 3] = 0.25 ** 2 * 0.2 / 2
    assert np.abs(b.linear[1] - expect).max() < 1e-16
    assert np.abs(b.angular[1][:2] - [[0, -1, 0, -0.25], [1, 0, 0.25, 0]]).max() < 1e-16
    with pytest.raises(ParameterError, match="segment"):
        backbone_points(arm, np.zeros(4), [3], [0.5])
    with pytest.raises(ParameterError, match="fraction"):
        backbone_points(arm, np.zeros(4), [1], [1.5])
    with pytest.raises(ShapeError):
        backbone_points(arm, np.zeros(4), [1, 2], [0.5])
    with pytest.raises(ParameterError, match="fraction"):
        backbone_positions(arm, np.zeros(4), [1], [-0.1])


def test_loads_are_the_models_wrenches() -> None:
    """One mechanism: the plant's loads at backbone points give the generalised force of
    the model's own wrench kernel (``arm.external_force``), and a point load mid-segment the
    virtual work of ``J_p^T f`` by central differences of the independent arcs."""
    rng = np.random.default_rng(20)
    arm = SoftArm(3, 0.2, 0.1, 1.0, 0.1, coordinates="theta_xy", base=_random_base(rng))
    f, w2 = rng.normal(size=3), rng.normal(size=6)
    plant = PCCPlant(arm, tip_force=f, wrenches={2: w2})
    q = rng.uniform(-1, 1, arm.nq)
    Q = plant.loads.generalised(0.0, q, np.zeros(arm.nq))
    assert np.abs(Q - arm.external_force(q, tip_force=f, wrenches={2: w2})).max() < 1e-13
    plant.set_loads(loads=[PointLoad(force=lambda t: t * f, segment=2, fraction=0.3)])
    Jp, _ = _jacobians(arm, q, 2, 0.3)
    assert np.abs(plant.loads.generalised(2.0, q, np.zeros(arm.nq)) - Jp.T @ (2 * f)).max() < 1e-8


# -- statics -----------------------------------------------------------------------------------
def _settle(plant: PCCPlant, seconds: float, dt: float = 1e-3) -> None:
    for _ in range(round(seconds / dt)):
        plant.step(dt)


def test_arm_resting_on_a_plane_balances_gravity_elasticity_and_contact() -> None:
    """A cantilever sags onto a (frictionless) table: at rest, ``G(q) + K q = sum_k J_k^T
    f_k`` with the logged contact forces ``f_k`` at the logged points, ``J_k`` by central
    differences of the arcs written here, in both coordinate sets (the plant's state is
    theta_xy; the phi_theta balance uses the test's own conversion and that arm's G, K)."""
    rng = np.random.default_rng(2201)
    n = 2
    L = rng.uniform(0.1, 0.25, n)
    k = rng.uniform(0.2, 1.0, n)
    base = np.eye(4)
    base[:3, :3] = pin.rpy.rpyToMatrix(0, math.pi / 2, 0)  # horizontal, along +x
    arm = SoftArm(n, L, rng.uniform(0.05, 0.3, n), k, 0.05 * k, coordinates="theta_xy",
                  base=base, radius=0.02)
    # free sag (linearised) of the cantilever, to put the table within its reach
    drop = -(arm.tip_jacobian(np.zeros(2 * n)) @ np.linalg.solve(
        arm.stiffness_matrix(), -arm.gravity(np.zeros(2 * n))))[2]
    base[2, 3] = 0.03 + 0.5 * min(drop, L.sum())
    arm = arm.replace(base=base)
    plant = PCCPlant(arm, scene=sc.Scene([sc.plane()]),
                     contact=ContactModel.for_arm(arm, friction=0.0))
    _settle(plant, 1.2)
    c = plant.contacts()
    assert len(c) >= 1 and np.all(c.normal_force > 0)
    xy = plant.q
    for coordinates in ("theta_xy", "phi_theta"):
        own = arm.replace(coordinates=coordinates)
        q = xy if coordinates == "theta_xy" else np.array(
            [x for i in range(n) for x in (math.atan2(xy[2 * i + 1], xy[2 * i]),
                                           math.hypot(xy[2 * i], xy[2 * i + 1]))])
        Q = np.zeros(own.nq)
        for j in range(len(c)):
            centre = c.point[j] + own.radii[c.segment[j] - 1] * c.normal[j]
            p, _ = _point(own, _to_xy(own, q), int(c.segment[j]), float(c.fraction[j]))
            assert np.abs(p - centre).max() < 1e-12
            Jp, _ = _jacobians(own, q, int(c.segment[j]), float(c.fraction[j]))
            Q += Jp.T @ c.force[j]
        residual = own.gravity(q) + own.stiffness_matrix() @ q - Q
        assert np.abs(residual).max() < 1e-6, residual
        assert np.abs(Q).max() > 1e-2  # the contact carries a real part of the load


# -- friction ----------------------------------------------------------------------------------
def _pressed_tip(ratio: float, fixed_step: bool = False) -> tuple[PCCPlant, float]:
    """A hanging segment whose tip ball presses on a table with ``N0 = 1 N`` (the table
    placed at the penetration of that force), and a sideways tip load ``ratio mu N0``; the
    plant's ``fixed_step`` as given."""
    base = np.eye(4)
    base[:3, :3] = pin.rpy.rpyToMatrix(math.pi, 0, 0)
    base[2, 3] = 0.3
    arm = SoftArm(1, 0.2, 0.1, 0.5, 0.05, base=base, radius=0.02)
    model = ContactModel.for_arm(arm, friction=0.4)
    depth = (1.0 / model.stiffness) ** (1 / model.exponent)
    table = sc.plane(point=(0, 0, 0.3 - 0.2 - 0.02 + depth))
    return PCCPlant(arm, scene=sc.Scene([table]), contact=model, fixed_step=fixed_step,
                    tip_force=(ratio * model.friction * 1.0, 0.0, 0.0)), model.friction


@pytest.mark.parametrize("fixed_step", [False, True])
def test_friction_sticks_below_the_cone_and_slides_above(fixed_step: bool) -> None:
    """Stick below ``mu N`` (drift below 0.1 mm over 5 s, the friction inside the cone), slip
    above it (on the cone), with the plant's error control and in steps of exactly 1 ms."""
    plant, mu = _pressed_tip(0.8, fixed_step)
    _settle(plant, 0.3)
    tip0 = plant.arm.tip(plant.q)
    ratio, inside = [], []
    for _ in range(50):
        _settle(plant, 0.1)
        c = plant.contacts()
        assert len(c) == 1
        ratio.append(np.linalg.norm(c.friction_force[0]) / (mu * c.normal_force[0]))
    drift = np.linalg.norm(plant.arm.tip(plant.q) - tip0)
    assert drift < 1e-4  # 0.1 mm over 5 s
    assert max(ratio) <= 1.0 and min(ratio) > 0.5  # it holds the load from inside the cone
    plant, mu = _pressed_tip(1.5, fixed_step)
    tip0 = plant.arm.tip(plant.q)
    for _ in range(5):
        _settle(plant, 0.005)
        c = plant.contacts()
        assert len(c) == 1
        inside.append(np.linalg.norm(c.friction_force[0]) / (mu * c.normal_force[0]))
    # slid > 0.3 mm in 25 ms: 600 times the largest stick drift rate above
    assert np.linalg.norm(plant.arm.tip(plant.q) - tip0) > 3e-4
    assert np.allclose(inside, 1.0, rtol=1e-12, atol=0)  # sliding: on the cone


# -- passivity and impact ----------------------------------------------------------------------
def _obstacles(rng: np.random.Generator, reach: float) -> sc.Scene:
    """Three balls and a box around the upright arm, each within its reach ``reach`` [m]
    (centres 0.04-0.1 m off the arm's axis), so that a kicked arm keeps hitting them."""
    def where() -> np.ndarray:
        a, rho = rng.uniform(0, 2 * math.pi), rng.uniform(0.04, 0.1)
        return np.array([rho * math.cos(a), rho * math.sin(a), rng.uniform(0.3, 0.9) * reach])
    obs = [sc.sphere(rng.uniform(0.02, 0.05), where()) for _ in range(3)]
    return sc.Scene(obs + [sc.box(rng.uniform(0.03, 0.06, 3), where(),
                                  rpy=rng.uniform(-1, 1, 3))])


def _kicked(rng: np.random.Generator, friction: float, fixed_step: bool = False) -> PCCPlant:
    """A 2-segment arm released from a random bend (0.8 rad per segment) among obstacles
    (drawn again while one touches the released arm); the plant's ``fixed_step`` as given."""
    n = 2
    L = rng.uniform(0.1, 0.25, n)
    k = rng.uniform(0.2, 2.0, n)
    arm = SoftArm(n, L, rng.uniform(0.05, 0.3, n), k, rng.uniform(0.01, 0.05) * k,
                  coordinates="theta_xy", radius=0.02)
    q0 = rng.normal(0.0, 0.8 / math.sqrt(2), 2 * n)
    while True:
        plant = PCCPlant(arm, scene=_obstacles(rng, float(L.sum())),
                         contact=ContactModel.for_arm(arm, dissipation=0.0, friction=friction),
                         fixed_step=fixed_step)
        plant.set_state(q0, np.zeros(2 * n))
        if not plant.contact.within(q0, 0.005).any():
            return plant


@pytest.mark.parametrize(("friction", "fixed_step"),
                         [(0.0, False), (0.5, False), (0.0, True), (0.5, True)])
def test_energy_never_rises_across_impacts(friction: float, fixed_step: bool) -> None:
    """No actuation, no contact damping: the energy (with the contacts' elastic energy)
    never rises over a step by more than the step's own error bound
    (:data:`ENERGY_STEP_ERROR`), with error control and in steps of exactly 1 ms."""
    rng = np.random.default_rng(int(2200 + 10 * friction))
    impacts = arms = 0
    while impacts < 3 and arms < 5:  # arms drawn until three impacts were seen
        arms += 1
        plant = _kicked(rng, friction, fixed_step)
        E = [plant.energy()]
        touching: set[tuple[int, int]] = set()
        for _ in range(500):
            plant.step(1e-3)
            E.append(plant.energy())
            c = plant.contacts()
            now = {(int(o), int(s)) for o, s in zip(c.obstacle, c.segment)}
            impacts += len(now - touching)
            touching = now
        rise = np.diff(E)
        assert rise.max() <= ENERGY_STEP_ERROR * E[0], (rise.max(), E[0])
    assert impacts >= 3


#: The largest energy rise of one step of the plant, relative to the energy (measured:
#: ``scripts/bench_contact.py --passivity [--fixed-step]``), with error control and in fixed
#: 1 ms steps alike (damped arms: -1.2e-8 at most in both).
ENERGY_STEP_ERROR = 1e-9


@pytest.mark.parametrize(("extensible", "fixed_step"),
                         [(False, False), (True, False), (False, True), (True, True)])
def test_tip_hitting_a_wall_at_1_m_per_s_does_not_pass_through(extensible: bool,
                                                               fixed_step: bool) -> None:
    """1 ms steps (error-controlled, or exactly 1 ms each: ``fixed_step``): the tip ball's
    penetration stays below the energy bound ``((e + 1) T_0 / k)^(1/(e + 1))`` (all the
    kinetic energy ``T_0`` into one contact), it bounces back, and the contact does not
    chatter (one touch); extensible segments too."""
    arm = SoftArm(2, 0.15, 0.1, 1.0, 0.05, coordinates="theta_xy", radius=0.02,
                  extensible=extensible, axial_stiffness=50.0 if extensible else 0.0,
                  axial_damping=0.5 if extensible else 0.0)
    q0 = np.zeros(arm.nq)
    J = arm.tip_jacobian(q0)
    v0 = np.linalg.pinv(J) @ np.array([1.0, 0.0, 0.0])
    wall = sc.plane(point=(0.02 + 0.002, 0, 0), normal=(-1, 0, 0))
    plant = PCCPlant(arm, scene=sc.Scene([wall]), fixed_step=fixed_step)
    plant.set_state(q0, v0)
    T0 = arm.kinetic_energy(q0, v0)
    m = plant.contact.model
    bound = ((m.exponent + 1) * T0 / m.stiffness) ** (1 / (m.exponent + 1))
    deepest, touches, was = 0.0, 0, False
    for _ in range(150):
        plant.step(1e-3)
        c = plant.contacts()
        now = len(c) > 0
        touches += now and not was
        was = now
        if now:
            deepest = max(deepest, c.penetration.max())
        assert plant.arm.tip(plant.q)[0] < 0.022
    assert 0 < deepest < bound < 0.02
    assert touches == 1
    assert (plant.arm.tip(plant.q) - arm.tip(q0))[0] < 0  # bounced back


# -- the scene ---------------------------------------------------------------------------------
def test_scene_from_toml_and_its_errors(tmp_path) -> None:  # noqa: ANN001
    (tmp_path / "t.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                                    "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    (tmp_path / "s.toml").write_text(
        '[[obstacles]]\nkind = "plane"\npoint = [0, 0, -0.3]\n'
        '[[obstacles]]\nkind = "box"\nsize = [0.2, 0.2, 0.1]\nposition = [0.3, 0, 0]\n'
        'rpy = [0, 0, 0.3]\n'
        '[[obstacles]]\nkind = "sphere"\nradius = 0.05\nposition = [0, 0.3, 0]\n'
        '[[obstacles]]\nkind = "cylinder"\nradius = 0.05\nlength = 0.4\nposition = [0, 0, 1]\n'
        '[[obstacles]]\nkind = "capsule"\nradius = 0.05\nlength = 0.4\nposition = [0, 1, 0]\n'
        '[[obstacles]]\nkind = "mesh"\nfile = "t.obj"\nscale = 0.1\nposition = [1, 0, 0]\n')
    scene = sc.scene_from_toml(tmp_path / "s.toml")
    assert [o.kind for o in scene.obstacles] == list(sc.KINDS)
    # signed distances of a ball of 1 cm against the closed forms
    centres = np.array([[0, 0, -0.28], [0.3, 0, 0.06], [0, 0.3, 0.055], [0.06, 0, 1.0],
                        [0, 1, 0.25], [1.02, 0.02, -0.005]])
    prox = scene.query(centres, 0.01, margin=0.05)
    got = {(int(s), int(o)): d for s, o, d in zip(prox.sphere, prox.obstacle, prox.distance)}
    expect = {(0, 0): 0.01, (1, 1): 0.0, (2, 2): -0.005, (3, 3): 0.0, (4, 4): -0.01,
              (5, 5): -0.005}
    for key, d in expect.items():
        assert abs(got[key] - d) < 1e-9, (key, got.get(key))
    for text, match in [('[[obstacles]]\nkind = "cone"\n', "kind must be one of"),
                        ('[[obstacles]]\nkind = "sphere"\nradius = -1\n', r"obstacles\[0\]"),
                        ('[[obstacles]]\nkind = "box"\nsize = [1, 1]\n', "size"),
                        ('[[obstacles]]\nkind = "sphere"\nradius = 1\ncolour = 2\n',
                         "unknown keys"),
                        ('[[obstacles]]\nkind = "cylinder"\nradius = 0.1\n',
                         r"obstacles\[0\] \(cylinder\): missing keys \['length'\]"),
                        ('[[obstacles]]\nkind = "mesh"\n', r"missing keys \['file'\]"),
                        ('[[obstacles]]\nkind = "mesh"\nfile = "nope.stl"\n', "does not exist")]:
        (tmp_path / "bad.toml").write_text(text)
        with pytest.raises((ParameterError, ShapeError), match=match):
            sc.scene_from_toml(tmp_path / "bad.toml")
    with pytest.raises(ParameterError, match="stiffness"):
        ContactModel(stiffness=-1.0)


# -- loads on the other plants -----------------------------------------------------------------
def test_every_plant_takes_a_tip_force() -> None:
    """A constant tip force bends DiscretizedArm and HybridPlant to their statics: at rest,
    the generalised force of the load (the model's ``J^T f``, the plant's own frame Jacobian)
    balances gravity and the springs; a function of time is taken at its time."""
    from pcc_pin.model.hybrid import HybridArm
    from pcc_pin.sim.discretized import DiscretizedArm
    from pcc_pin.sim.hybrid_plant import HybridPlant

    f = np.array([0.3, -0.2, 0.1])
    d = DiscretizedArm(2, 0.2, 0.1, links_per_segment=3, stiffness=2.0, damping=0.2)
    d.set_loads(tip_force=f)
    for _ in range(3000):
        d.step(1e-3)
    q, v = d.state()
    data = d.model.createData()
    pin.computeJointJacobians(d.model, data, q)
    pin.updateFramePlacements(d.model, data)
    J = pin.getFrameJacobian(d.model, data, d.frame_ids[-1], pin.LOCAL_WORLD_ALIGNED)[:3]
    balance = pin.computeGeneralizedGravity(d.model, data, q) + d.joint_stiffness * q - J.T @ f
    assert np.abs(v).max() < 1e-6 and np.abs(balance).max() < 1e-6
    assert np.abs(q).max() > 0.02  # it bent

    arm = SoftArm(1, 0.2, 0.1, 1.0, 0.05, coordinates="theta_xy")
    plant = HybridPlant(HybridArm(one_joint_robot(pin.JointModelRX()), arm, "flange"),
                        tip_force=lambda t: f * (t > 0.0005))
    for _ in range(1500):  # a PD holds the rigid joint
        plant.apply(np.r_[-5.0 * plant.q[:1] - 0.3 * plant.v[:1], 0.0, 0.0])
        plant.step(1e-3)
    hy = plant.hybrid
    balance = hy.inverse_dynamics(plant.q, np.zeros(hy.nq), np.zeros(hy.nq), tip_force=f)
    balance[hy.soft_rows] += arm.stiffness_matrix() @ plant.q[hy.soft_rows]
    assert np.abs(plant.v).max() < 1e-6
    assert np.abs(balance[hy.soft_rows]).max() < 1e-6
    d.loads = [PointLoad(force=f, segment=1, fraction=0.5)]  # mid-segment: PCCPlant only
    with pytest.raises(ParameterError, match="frames S_i only"):
        d.step(1e-3)



def test_contact_record_saves_and_plots(tmp_path) -> None:  # noqa: ANN001
    """The record keeps what ``contacts()`` said at each step; saved, loaded and drawn."""
    from pcc_pin.plots import contact_forces
    from pcc_pin.sim.contact_log import ContactRecord

    plant, _ = _pressed_tip(0.5)
    plant = PCCPlant(plant.arm, scene=plant.scene, contact=plant.contact.model,
                     record_contacts=True)
    for _ in range(20):
        plant.step(1e-3)
    c = plant.contacts()
    rec = ContactRecord.load(plant.contact_record.save(tmp_path / "c.npz"))
    assert len(rec["ticks"]) == 20 and np.allclose(rec["ticks"][-1], 0.02)
    last = rec["time"] == rec["ticks"][-1]
    assert np.array_equal(rec["normal_force"][last], c.normal_force)
    assert np.array_equal(rec["friction_force"][last], c.friction_force)
    assert np.array_equal(rec["penetration"][last], c.penetration)
    assert contact_forces(rec, tmp_path / "c.png").stat().st_size > 1000
