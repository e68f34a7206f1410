"""The soft arm of a HybridArm touching the rigid robot's own collision geometry.

Independent references: the box's face placed here from the test's own arcs (MODEL.md's
formula, ``test_contact._point``) and the flange from Pinocchio on a Data of the test's own;
the ball's and the link point's velocities and Jacobians by central differences written here;
the models' G and K for the statics.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from test_contact import _point, _to_xy
from test_contact_plants import _cdiff, _horizontal

from pcc_pin.errors import ParameterError
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.hybrid import HybridArm
from pcc_pin.sim import scene as sc
from pcc_pin.sim.contact import ContactModel
from pcc_pin.sim.hybrid_plant import HybridPlant

#: Where the first joint sits [m]: off the world origin, so its links' points have a ``v_0``.
BASE = np.array([0.03, 0.01, 0.02])


def _two_joints() -> pin.Model:
    """Two revolute joints about y, 0.1 m apart along z, the first at ``BASE``; the flange
    0.1 m above the second."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRY(), pin.SE3(np.eye(3), BASE), "j1")
    model.appendBodyToJoint(j1, pin.Inertia.FromCylinder(1.0, 0.03, 0.1), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0, 0, 0.1])), "j2")
    model.appendBodyToJoint(j2, pin.Inertia.FromCylinder(0.5, 0.03, 0.1), pin.SE3.Identity())
    model.addFrame(pin.Frame("flange", j2, 0, pin.SE3(np.eye(3), np.array([0, 0, 0.1])),
                             pin.FrameType.OP_FRAME))
    return model


def _frame(hy: HybridArm, q: np.ndarray, seg: int, frac: float) -> tuple[np.ndarray, np.ndarray]:
    """World ``(p, R)`` of a backbone point (the test's own flange and arcs)."""
    data = hy.rigid_model.createData()
    pin.framesForwardKinematics(hy.rigid_model, data, q[hy.rigid])
    F = data.oMf[hy.rigid_model.getFrameId(hy.flange)].homogeneous
    p, R = _point(hy.soft, _to_xy(hy.soft, q[hy.soft_rows]), seg, frac)
    return F[:3, :3] @ p + F[:3, 3], F[:3, :3] @ R


def _on_link(hy: HybridArm, q: np.ndarray, joint: int, x: np.ndarray):  # noqa: ANN202
    """The world point ``x`` carried by ``joint``'s body at ``q``, as a function of ``q``."""
    data = hy.rigid_model.createData()
    pin.forwardKinematics(hy.rigid_model, data, q[hy.rigid])
    local = data.oMi[joint].inverse().act(x)

    def at(y: np.ndarray) -> np.ndarray:
        d = hy.rigid_model.createData()
        pin.forwardKinematics(hy.rigid_model, d, y[hy.rigid])
        return d.oMi[joint].act(local)
    return at


def _geometry(joint: int, world: np.ndarray, hy: HybridArm, q: np.ndarray, size: np.ndarray,
              flange_box: bool = True) -> pin.GeometryModel:
    """A box at the world placement ``world`` carried by ``joint`` at ``q`` (and one on the
    flange's joint, which must be left out)."""
    data = hy.rigid_model.createData()
    pin.forwardKinematics(hy.rigid_model, data, q[hy.rigid])
    g = pin.GeometryModel()
    g.addGeometryObject(pin.GeometryObject("box", joint, data.oMi[joint].inverse() * pin.SE3(world),
                                           coal.Box(*size)))
    if flange_box:  # around the flange: the arm's base inside it
        g.addGeometryObject(pin.GeometryObject("hand", 2, pin.SE3(np.eye(3), np.array([0, 0, 0.1])),
                                               coal.Box(0.08, 0.08, 0.08)))
    return g


def test_a_ball_on_a_moving_link_takes_the_gap_jacobian() -> None:
    """A box carried by the first rigid joint, its face across the tip's tangent ``t`` and
    overlapping the tip ball by ``delta``: one contact, depth ``delta``, normal ``-t``, the
    normal force ``k delta^e (1 + c ddelta/dt)`` with the approach speed of the ball relative
    to the moving face, the friction against the relative slip (``mu F_n``: sliding), and
    ``Q = (J_p - J_x)^T f`` (the reaction on the link): all against central differences of the
    test's own ball centre and link point."""
    rng = np.random.default_rng(31337)
    arm = SoftArm(2, rng.uniform(0.1, 0.2, 2), rng.uniform(0.05, 0.2, 2), 1.0, 0.05,
                  coordinates="theta_xy", radius=0.02)
    hy = HybridArm(_two_joints(), arm, "flange", mount=_horizontal())
    q = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.6, 0.6, arm.nq)]
    v = rng.uniform(-1.0, 1.0, hy.nq)
    r, delta = 0.02, rng.uniform(0.05, 0.2) * 0.02
    c, R = _frame(hy, q, 2, 1.0)
    t = R[:, 2]
    W = np.eye(4)  # the box's +z face towards the ball, across the tangent
    W[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0, 0, 1.0]), -t).matrix()
    W[:3, 3] = c + (r - delta + 0.025) * t
    model = ContactModel.for_arm(arm)
    plant = HybridPlant(hy, scene=sc.Scene(), contact=model,
                        robot_geometry=_geometry(1, W, hy, q, np.array([0.05, 0.05, 0.05])))
    assert len(plant.contact.robot) == 1  # the box on the flange's joint is left out
    plant.set_state(q, v)
    got = plant.contacts()
    assert len(got) == 1 and int(got.obstacle[0]) == 0
    np.testing.assert_allclose(got.penetration, [delta], atol=1e-12)
    np.testing.assert_allclose(got.normal[0], -t, atol=1e-12)
    x = c + (r - delta) * t  # the nearest point on the face
    link = _on_link(hy, q, 1, x)
    J = _cdiff(lambda y: _frame(hy, y, 2, 1.0)[0], q) - _cdiff(link, q)
    rel = J @ v
    n = -t
    rate = -n @ rel
    Fn = model.stiffness * delta ** model.exponent * (1 + model.dissipation * rate)
    np.testing.assert_allclose(got.normal_force, [Fn], rtol=1e-7)
    slip = rel - (n @ rel) * n
    np.testing.assert_allclose(got.friction_force[0], -model.friction * Fn * slip
                               / np.linalg.norm(slip), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(got.generalised, J.T @ got.force[0], rtol=1e-6, atol=1e-8)
    assert abs(got.generalised[0] - (_cdiff(lambda y: _frame(hy, y, 2, 1.0)[0], q).T
                                     @ got.force[0])[0]) > 1e-3  # the reaction counts


def test_the_arm_rests_on_the_robots_own_link_and_balances() -> None:
    """The arm held out by the PD-held rigid joints sags onto a box carried by the first
    joint: it comes to rest on it (no tunnelling) and ``G(q) + [0; K q_s] - sum_k (J_p -
    J_x)^T f_k = [tau_r; 0]``, the reaction on the link included."""
    rng = np.random.default_rng(4242)
    k = rng.uniform(0.3, 1.0, 2)
    arm = SoftArm(2, rng.uniform(0.1, 0.15, 2), rng.uniform(0.05, 0.15, 2), k, 0.05 * k,
                  coordinates="theta_xy", radius=0.02)
    hy = HybridArm(_two_joints(), arm, "flange", mount=_horizontal())
    q0 = np.zeros(hy.nq)
    W = np.eye(4)  # a slab under the arm's outer half, 12 mm below the straight tube
    W[:3, 3] = BASE + [0.75 * arm.lengths.sum(), 0.0, 0.2 - 0.02 - 0.012 - 0.01]
    kp, kd = np.array([40.0, 8.0]), np.array([2.0, 0.4])
    plant = HybridPlant(hy, scene=sc.Scene(), contact=ContactModel.for_arm(arm, friction=0.0),
                        robot_geometry=_geometry(1, W, hy, q0, np.array([0.5 * arm.lengths.sum(),
                                                                         0.2, 0.02])))
    for _ in range(2500):
        tau_r = -kp * plant.q[:2] - kd * plant.v[:2]
        plant.apply(np.r_[tau_r, np.zeros(arm.nq)])
        plant.step(1e-3)
    got, q = plant.contacts(), plant.q
    assert len(got) >= 1 and np.abs(plant.v).max() < 1e-6
    assert got.penetration.max() < 0.1 * 0.02
    Q = np.zeros(hy.nq)
    for j in range(len(got)):
        seg, frac = int(got.segment[j]), float(got.fraction[j])
        x = got.point[j] + 0.02 * got.normal[j] - (0.02 - got.penetration[j]) * got.normal[j]
        Jp = _cdiff(lambda y, s=seg, u=frac: _frame(hy, y, s, u)[0], q)
        Q += (Jp - _cdiff(_on_link(hy, q, 1, x), q)).T @ got.force[j]
    balance = hy.gravity(q) - Q
    balance[hy.soft_rows] += arm.stiffness_matrix() @ q[hy.soft_rows]
    assert np.abs(balance - np.r_[-kp * q[:2], np.zeros(arm.nq)]).max() < 1e-6
    assert np.abs(Q).max() > 1e-2


def test_the_panda_keeps_its_links_but_the_hands_as_obstacles() -> None:
    """``HybridArm.from_robot``: a HybridPlant with a scene takes the Panda's collision
    objects off its links 0-6 (the hand and fingers carry the arm), none touched by the arm
    hanging straight at the default pose; ``robot_geometry=False`` takes none."""
    try:
        from pcc_pin.model.robots import load_rigid_robot
        load_rigid_robot("panda", lock=True)
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"example-robot-data: {exc}")
    from pcc_pin import load_arm

    hy = HybridArm.from_robot("panda", load_arm("katzschmann2019", coordinates="theta_xy"))
    floor = sc.Scene([sc.plane((0, 0, -1.0))])
    plant = HybridPlant(hy, scene=floor)
    plant.reset(hy.q_rigid_default)
    names = plant.contact.robot.names
    assert sorted(names) == [f"panda_link{i}_0" for i in range(7)]
    assert len(plant.contacts()) == 0
    assert HybridPlant(hy, scene=floor, robot_geometry=False).contact.robot is None
    with pytest.raises(ParameterError, match="robot_geometry"):  # True is no geometry
        HybridPlant(hy, scene=floor, robot_geometry=True)


def test_a_replaced_obstacle_is_one_built_there() -> None:
    """``Obstacle.place`` (RobotGeometry's moving parts): the bounds and coal transform of an
    obstacle moved to a random placement are those of one built there, and its distances."""
    rng = np.random.default_rng(11)
    for _ in range(5):
        T = pin.SE3.Random().homogeneous
        moved = sc.box(rng.uniform(0.05, 0.3, 3), rng.normal(size=3))
        moved.place(T.copy())
        built = sc.Obstacle("box", moved.size, T.copy(), coal.Box(*moved.size))
        for a, b in zip(moved.bounds, built.bounds):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)
        c = T[:3, 3] + rng.normal(size=3)
        d1 = sc.Scene([moved]).distance(0, c, 0.01)
        d2 = sc.Scene([built]).distance(0, c, 0.01)
        assert d1 is not None and d2 is not None and abs(d1[0] - d2[0]) < 1e-12


def test_simulate_hybrid_on_a_floor_keeps_the_contacts(tmp_path, capsys) -> None:  # noqa: ANN001
    """``pcc-pin simulate --plant hybrid --scene``: the arm on the Panda's hand, its tip ball
    starting 4 mm into a floor; the contacts are kept beside the log with the scene, their
    points ``delta`` below the floor (the tube's surface), and ``pcc-pin plot`` draws them."""
    try:
        from pcc_pin.model.robots import load_rigid_robot
        load_rigid_robot("panda", lock=True)
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"example-robot-data: {exc}")
    from pcc_pin.cli import main
    from pcc_pin.sim.contact_log import ContactRecord

    (tmp_path / "floor.toml").write_text('[[obstacles]]\nkind = "plane"\n'
                                         'point = [0, 0, 0.15]\nnormal = [0, 0, 1]\n')
    run = tmp_path / "run.npz"
    assert main(["simulate", "--preset", "katzschmann2019", "--plant", "hybrid", "--duration",
                 "0.2", "--scene", str(tmp_path / "floor.toml"), "-o", str(run)]) == 0
    out = capsys.readouterr().out
    assert "the Panda's 7 links" in out
    rec = ContactRecord.load(tmp_path / "run.contacts.npz")
    assert len(rec["ticks"]) == 200 and rec["normal_force"].max() > 0.1
    assert str(rec["obstacle_kind"][0]) == "plane" and set(rec["obstacle"].tolist()) == {0}
    np.testing.assert_allclose(rec["point"][:, 2], 0.15 - rec["penetration"], atol=1e-12)
    with np.load(run) as z:
        assert z["q"].shape == (200, 7 + 6) and z["tip"].shape == (200, 3)
    assert main(["plot", str(tmp_path / "run.contacts.npz"), "-o", str(tmp_path / "p")]) == 0
    assert (tmp_path / "p" / "contacts.png").stat().st_size > 1000
