"""Contact in DiscretizedArm and HybridPlant, and the statics of a contact held by friction.

Independent references: the links' forward kinematics and the rigid robot's placements from
Pinocchio on a Data of the test's own, the arcs of ``test_contact`` (MODEL.md's formula in
(phi, theta)), central differences of both written here, the models' G and K, energy.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import one_joint_robot
from test_contact import _jacobians, _point, _to_xy

from pcc_pin.model.arm import SoftArm
from pcc_pin.model.hybrid import HybridArm
from pcc_pin.sim import scene as sc
from pcc_pin.sim.contact import ContactModel
from pcc_pin.sim.discretized import DiscretizedArm
from pcc_pin.sim.hybrid_plant import HybridPlant
from pcc_pin.sim.pcc_plant import PCCPlant


def _horizontal() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(0, math.pi / 2, 0)  # S_0's z along world +x
    return T


def _cdiff(fn, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:  # noqa: ANN001
    """Central differences ``d fn / dx`` (3, len(x))."""
    cols = []
    for a in range(len(x)):
        dx = np.zeros(len(x))
        dx[a] = eps
        cols.append((fn(x + dx) - fn(x - dx)) / (2 * eps))
    return np.array(cols).T


# -- friction statics in PCCPlant -------------------------------------------------------------
def test_arm_leaning_on_a_slope_is_held_by_friction() -> None:
    """A cantilever sags onto a table sloping sideways (random arm, slope 0.2-0.35 rad,
    mu = 0.6): friction holds it from sliding down; at rest the friction force lies
    strictly inside the cone and carries a real part of the load, and the generalised
    forces balance, ``G(q) + K q + D qd =
    sum_k J_k^T f_k`` (``qd`` the creep of a sticking contact), with ``J_k`` by central
    differences of the test's own arcs, in both coordinate sets."""
    rng = np.random.default_rng(2213)
    n = 2
    L, k = rng.uniform(0.1, 0.2, n), rng.uniform(0.3, 1.0, n)
    arm = SoftArm(n, L, rng.uniform(0.05, 0.2, n), k, 0.05 * k, coordinates="theta_xy",
                  base=_horizontal(), radius=0.02)
    drop = -(arm.tip_jacobian(np.zeros(2 * n)) @ np.linalg.solve(
        arm.stiffness_matrix(), -arm.gravity(np.zeros(2 * n))))[2]
    a = rng.uniform(0.2, 0.35)  # the table slopes down towards -y
    model = ContactModel.for_arm(arm, friction=0.6)
    table = sc.plane(point=(0, 0, -0.02 - 0.5 * min(drop, L.sum())),
                     normal=(0.0, math.sin(a), math.cos(a)))
    plant = PCCPlant(arm, scene=sc.Scene([table]), contact=model)
    for _ in range(1500):
        plant.step(1e-3)
    c = plant.contacts()
    assert len(c) >= 1
    ft, Fn = np.linalg.norm(c.friction_force, axis=1), c.normal_force
    assert np.all(ft < model.friction * Fn) and ft.sum() > 0.1 * Fn.sum()
    xy, v = plant.q, plant.v
    for coords in ("theta_xy", "phi_theta"):
        own = arm.replace(coordinates=coords)
        if coords == "theta_xy":
            q, qd = xy, v
        else:
            q = np.array([x for i in range(n) for x in (math.atan2(xy[2 * i + 1], xy[2 * i]),
                                                        math.hypot(xy[2 * i], xy[2 * i + 1]))])
            qd = np.linalg.solve(_cdiff(lambda y, a=own: _to_xy(a, y), q), v)
        Q, Qt = np.zeros(own.nq), np.zeros(own.nq)
        for j in range(len(c)):
            Jp = _jacobians(own, q, int(c.segment[j]), float(c.fraction[j]))[0]
            Q += Jp.T @ c.force[j]
            Qt += Jp.T @ c.friction_force[j]
        residual = own.gravity(q) + own.stiffness_matrix() @ q + \
            own.damping_matrix(q) @ qd - Q
        assert np.abs(residual).max() < 1e-6, residual
        assert np.abs(Qt).max() > 1e-3  # without friction it would not balance


# -- DiscretizedArm ----------------------------------------------------------------------------
def _link_point(d: DiscretizedArm, q: np.ndarray, seg: int, frac: float) -> np.ndarray:
    """World position of the axis point at arc length ``frac L_seg`` of segment ``seg``,
    from Pinocchio's forward kinematics on a Data of the test's own: the link holding it
    (``ceil(s / l) - 1``) and the distance along its axis."""
    data = d.model.createData()
    pin.forwardKinematics(d.model, data, q)
    l = d.link_lengths[seg - 1]
    s = frac * d.lengths[seg - 1]
    k = max(0, math.ceil(s / l - 1e-9) - 1)
    per_link = len(q) // (d.n_segments * d.links_per_segment)
    joint = (seg - 1) * d.links_per_segment * per_link + (k + 1) * per_link  # its last joint
    M = data.oMi[joint]
    return M.translation + (s - k * l) * M.rotation[:, 2]


@pytest.mark.parametrize("twist", [False, True])
def test_discretized_arm_resting_on_a_table_balances(twist: bool) -> None:
    """The links' capsules settle on a frictionless table: at rest ``G(q) + K q =
    sum_k J_k^T f_k`` with the logged forces at the logged points, ``J_k`` by central
    differences of the test's own forward kinematics; also with twist joints."""
    rng = np.random.default_rng(2211 + twist)
    n, N = 2, 3
    k = rng.uniform(0.5, 2.0, n)
    kw = dict(links_per_segment=N, stiffness=k, damping=0.1 * k, radius=0.02,
              twist_stiffness=0.7 * k if twist else None)
    L, mass = rng.uniform(0.12, 0.25, n), rng.uniform(0.05, 0.3, n)
    free = DiscretizedArm(n, L, mass, base=_horizontal(), **kw)
    q0 = np.zeros(free.nv)
    data = free.model.createData()
    sag = np.linalg.solve(np.diag(free.joint_stiffness),
                          -pin.computeGeneralizedGravity(free.model, data, q0))
    drop = -(_cdiff(lambda q: _link_point(free, q, n, 1.0), q0) @ sag)[2]
    base = _horizontal()
    base[2, 3] = 0.02 + 0.5 * min(drop, L.sum())
    d = DiscretizedArm(n, L, mass, base=base, scene=sc.Scene([sc.plane()]), **kw,
                       contact=ContactModel.for_weight(9.81 * mass.sum(), 0.02, friction=0.0))
    for _ in range(1500):
        d.step(1e-3)
    q, v = d.state()
    c = d.contacts()
    assert len(c) >= 1 and np.all(c.normal_force > 0) and np.abs(v).max() < 1e-6
    Q = contact_moments(c, lambda x, s, u: _link_point(d, x, s, u), q, 0.02)
    G = pin.computeGeneralizedGravity(d.model, data, q)
    residual = G + d.joint_stiffness * q - Q
    assert np.abs(residual).max() < 1e-6, np.abs(residual).max()
    assert np.abs(Q).max() > 1e-2


# -- HybridPlant -------------------------------------------------------------------------------

def _hybrid_point(hy: HybridArm, q: np.ndarray, seg: int, frac: float) -> np.ndarray:
    """World position of a backbone point: the flange by Pinocchio on the rigid model (a
    Data of the test's own), times the test's own arcs of the arm mounted there."""
    data = hy.rigid_model.createData()
    pin.framesForwardKinematics(hy.rigid_model, data, q[hy.rigid])
    F = data.oMf[hy.rigid_model.getFrameId(hy.flange)].homogeneous
    p = _point(hy.soft, _to_xy(hy.soft, q[hy.soft_rows]), seg, frac)[0]
    return F[:3, :3] @ p + F[:3, 3]


def contact_moments(c, point, q: np.ndarray, radius: float) -> np.ndarray:  # noqa: ANN001
    """``sum_k J_k^T f_k`` over the contacts ``c`` at ``q``, ``J_k`` by central differences
    of ``point(x, segment, fraction)`` (the test's own kinematics of a ball's centre), after
    checking that each logged point lies ``radius`` below that centre along its normal."""
    Q = np.zeros(q.size)
    for j in range(len(c)):
        seg, frac = int(c.segment[j]), float(c.fraction[j])
        centre = c.point[j] + radius * c.normal[j]
        assert np.abs(point(q, seg, frac) - centre).max() < 1e-12
        Q += _cdiff(lambda x, s=seg, u=frac: point(x, s, u), q).T @ c.force[j]
    return Q


def hybrid_at_rest_on_a_table(seed: int, friction: float, **kw
                              ) -> tuple[SoftArm, HybridArm, object, HybridPlant]:
    """``(arm, hybrid, table, plant)``: a 2-segment arm drawn on ``seed`` on a pitching rigid
    joint held by the PD ``-5 q - 0.3 qd``, sagged for 2 s onto a table below it (``kw`` to
    ``HybridPlant``)."""
    rng = np.random.default_rng(seed)
    n = 2
    k = rng.uniform(0.3, 1.0, n)
    arm = SoftArm(n, rng.uniform(0.1, 0.2, n), rng.uniform(0.05, 0.2, n), k, 0.05 * k,
                  coordinates="theta_xy", radius=0.02)
    hy = HybridArm(one_joint_robot(pin.JointModelRY()), arm, "flange", mount=_horizontal())
    table = sc.plane(point=(0, 0, 0.1 - 0.02 - 0.3 * arm.lengths.sum() * rng.uniform(0.1, 0.3)))
    plant = HybridPlant(hy, scene=sc.Scene([table]),
                        contact=ContactModel.for_arm(arm, friction=friction), **kw)
    for _ in range(2000):
        plant.apply(np.r_[-5.0 * plant.q[:1] - 0.3 * plant.v[:1], np.zeros(arm.nq)])
        plant.step(1e-3)
    return arm, hy, table, plant


def test_hybrid_plant_resting_on_a_table_balances() -> None:
    """The arm on a pitching rigid joint (held by a PD) sags onto a frictionless table: at
    rest ``G(q) + [0; K q_s] - sum_k J_k^T f_k = [tau_r; 0]`` with ``J_k`` (rigid columns
    included) by central differences of the test's own flange placement and arcs."""
    arm, hy, _, plant = hybrid_at_rest_on_a_table(2212, friction=0.0)
    c = plant.contacts()
    q = plant.q
    assert len(c) >= 1 and np.abs(plant.v).max() < 1e-6
    Q = contact_moments(c, lambda x, s, u: _hybrid_point(hy, x, s, u), q, 0.02)
    balance = hy.gravity(q) - Q
    balance[hy.soft_rows] += arm.stiffness_matrix() @ q[hy.soft_rows]
    assert np.abs(balance - np.r_[-5.0 * q[:1], np.zeros(arm.nq)]).max() < 1e-6
    assert np.abs(Q).max() > 1e-2 and abs(q[0]) > 1e-3  # the table carries the rigid joint too


# -- passivity in the other plants -------------------------------------------------------------
def _episodes(plant, steps: int) -> tuple[list[float], list[float]]:  # noqa: ANN001
    """``(energy after each step, energy change across each contact episode)``: from the
    last state without contact before a touch to the first one after the separation."""
    E, across, start = [plant.energy()], [], None
    for _ in range(steps):
        plant.step(1e-3)
        E.append(plant.energy())
        touching = len(plant.contacts()) > 0
        if touching and start is None:
            start = E[-2]
        elif not touching and start is not None:
            across.append(E[-1] - start)
            start = None
    return E, across


@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_energy_never_rises_across_impacts_in_discretized_and_hybrid(friction: float) -> None:
    """No actuation, no damping in the arm nor in the contact, no gravity: a kicked
    DiscretizedArm and a HybridPlant (its rigid joint swinging the arm) hit a wall and
    bounce off; across every impact (last state before the touch to the first after the
    separation) the energy, with the contacts' elastic part, does not rise (in the hybrid:
    by more than ROS2's error, ``IMPACT_ERROR``). Over single steps
    it does, by the steps' own error (measured here: up to 3e-4 of the energy at the touch
    in DiscretizedArm's Euler step, whose linearised Hertz force lags the convex law there;
    4e-7 in the hybrid's ROS2), and DiscretizedArm's Euler step takes most of an impact's
    energy (about 60 % here, with no contact damping): passive, not accurate."""
    wall = sc.Scene([sc.plane(point=(0.03, 0, 0), normal=(-1, 0, 0))])
    d = DiscretizedArm(2, 0.15, 0.1, links_per_segment=3, stiffness=1.0, damping=0.0,
                       radius=0.02, gravity=(0, 0, 0), scene=wall,
                       contact=ContactModel.for_weight(1.0, 0.02, dissipation=0.0,
                                                       friction=friction))
    v0 = np.zeros(d.nv)
    v0[d.y_joints[0]] = 2.0  # bends towards +x (the base hangs down)
    d.set_state(np.zeros(d.nv), v0)
    E, across = _episodes(d, 60)  # one impact, over by 40 ms
    assert len(across) >= 1 and max(across) <= 0.0
    arm = SoftArm(2, 0.15, 0.1, 1.0, 0.0, coordinates="theta_xy", radius=0.02,
                  gravity=(0, 0, 0))
    hy = HybridArm(one_joint_robot(pin.JointModelRY()), arm, "flange")
    plant = HybridPlant(hy, scene=wall,
                        contact=ContactModel.for_arm(arm, dissipation=0.0, friction=friction))
    plant.set_state(np.zeros(hy.nq), np.r_[1.0, 0.0, 2.0, 0.0, 2.0])
    E, across = _episodes(plant, 150)  # three impacts
    assert len(across) >= 3 and max(across) <= IMPACT_ERROR * E[0], (across, E[0])


#: The largest energy rise across one impact of the undamped hybrid, relative to its energy:
#: ROS2's error on the stiff contact (measured 1e-7 on the third impact above, frictionless;
#: the first two lose energy), not the contact's (which has no source of energy).
IMPACT_ERROR = 1e-6


# -- the command line --------------------------------------------------------------------------
def test_simulate_with_a_scene_keeps_and_plots_the_contacts(tmp_path, capsys) -> None:  # noqa: ANN001
    """``pcc-pin simulate --scene`` runs the loop against a wall, keeps the contacts beside
    the log, and ``pcc-pin plot`` draws them (from the record, and beside the log); a bad
    scene is one line and a non-zero exit before the run."""
    from pcc_pin.cli import main
    from pcc_pin.sim.contact_log import ContactRecord

    (tmp_path / "wall.toml").write_text('[[obstacles]]\nkind = "plane"\n'
                                        'point = [-0.013, 0, 0]\nnormal = [1, 0, 0]\n')
    run = tmp_path / "run.npz"
    assert main(["simulate", "--preset", "katzschmann2019", "--duration", "0.3", "--scene",
                 str(tmp_path / "wall.toml"), "-o", str(run)]) == 0
    out = capsys.readouterr().out
    rec = ContactRecord.load(tmp_path / "run.contacts.npz")
    assert len(rec["ticks"]) == 300 and rec["normal_force"].max() > 0.1
    assert f"largest normal force {rec['normal_force'].max():.4g} N" in out
    assert main(["plot", str(tmp_path / "run.contacts.npz"), "-o", str(tmp_path / "a")]) == 0
    assert (tmp_path / "a" / "contacts.png").stat().st_size > 1000
    assert main(["plot", str(run), "-o", str(tmp_path / "b")]) == 0
    assert (tmp_path / "b" / "contacts.png").is_file() and (tmp_path / "b" / "tip.png").is_file()
    (tmp_path / "bad.toml").write_text('[[obstacles]]\nkind = "cone"\n')
    capsys.readouterr()
    assert main(["simulate", "--preset", "katzschmann2019", "--duration", "0.3", "--scene",
                 str(tmp_path / "bad.toml")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "kind must be one of" in err[0]


def test_dry_run_config_takes_obstacles_and_logs_the_contacts(tmp_path, capsys) -> None:  # noqa: ANN001
    """``[[obstacles]]`` in the rig's TOML: the dry run's simulated arm touches them, its
    contacts are saved beside the streamed log, and ``pcc-pin plot`` of the log draws them;
    a bad obstacle is a ConfigError naming it, before anything opens."""
    from pathlib import Path

    from pcc_pin.cli import main
    from pcc_pin.errors import ConfigError
    from pcc_pin.hardware.config import load_config
    from pcc_pin.sim.contact_log import ContactRecord

    text = (Path(__file__).parents[1] / "examples" / "dry_run.toml").read_text()
    text = "\n".join("realtime = false" if line.startswith("realtime =") else line
                     for line in text.splitlines())
    cfg = tmp_path / "dry.toml"
    cfg.write_text(text + '\n[[obstacles]]\nkind = "plane"\npoint = [-0.013, 0, 0]\n'
                   'normal = [1, 0, 0]\n')
    assert len(load_config(cfg).scene) == 1
    log = tmp_path / "dry.log"
    assert main(["run", str(cfg), "--dry-run", "--duration", "0.1", "--log", str(log)]) == 0
    rec = ContactRecord.load(tmp_path / "dry.contacts.npz")
    assert len(rec["ticks"]) >= 100 and rec["normal_force"].max() > 0.1
    assert str(rec["obstacle_kind"][0]) == "plane" and "friction" in rec  # for the replay
    assert main(["plot", str(log), "-o", str(tmp_path / "p")]) == 0
    assert (tmp_path / "p" / "contacts.png").stat().st_size > 1000
    (tmp_path / "bad.toml").write_text(text + '\n[[obstacles]]\nkind = "sphere"\n')
    with pytest.raises(ConfigError, match=r"obstacles\[0\] \(sphere\): missing keys"):
        load_config(tmp_path / "bad.toml")


# -- self-contact ------------------------------------------------------------------------------
def test_a_curled_arm_touches_itself_and_balances() -> None:
    """Three segments curled by constant moments past a full turn: without self-contact
    the third segment's tube passes through the first's; with it, the tubes stop at a
    small overlap, and at rest (held by friction: a creep ``qd`` is left) ``K q + D qd -
    A(q) tau = sum_k (J_a - J_b)^T f_k`` with ``J_a``, ``J_b`` by central differences of the
    test's own arcs at the two balls, the friction force inside the cone."""
    from pcc_pin.model.backbone import backbone_points
    from pcc_pin.sim.contact import Surface

    rng = np.random.default_rng(2214)
    r = 0.015
    arm = SoftArm(3, rng.uniform(0.13, 0.17, 3), 0.05, 0.5, 0.05, coordinates="theta_xy",
                  radius=r, gravity=(0, 0, 0))
    tau = np.zeros(6)
    tau[1::2] = 0.5 * rng.uniform(2.3, 2.5, 3)  # each segment to ~2.4 rad: 7.2 rad in all
    sf = Surface.of(arm)

    def gap(q: np.ndarray) -> float:  # closest centres of segments 1 and 3, minus 2 r
        p = backbone_points(arm, q, sf.segment, sf.fraction).position
        a, b = p[sf.segment == 1], p[sf.segment == 3]
        return float(np.min(np.linalg.norm(a[:, None] - b[None], axis=2))) - 2 * r

    free = PCCPlant(arm)
    free.apply(tau)
    for _ in range(600):
        free.step(1e-3)
    assert gap(free.q) < -0.5 * r  # passes through itself
    plant = PCCPlant(arm, self_contact=True)
    plant.apply(tau)
    for _ in range(1500):
        plant.step(1e-3)
    c = plant.contacts()
    q = plant.q
    assert len(c) >= 1 and set(c.obstacle.tolist()) <= {-3, -1}
    assert -0.2 * r < gap(q) < 0 and np.abs(plant.v).max() < 1e-3
    mu = plant.contact.model.friction
    assert np.all(np.linalg.norm(c.friction_force, axis=1) <= mu * c.normal_force)
    Q = np.zeros(arm.nq)
    for j in range(len(c)):
        other = -int(c.obstacle[j])
        centre_a = c.point[j] + r * c.normal[j]
        # the other ball: the one of segment `other` whose centre is nearest along -n
        pos = backbone_points(arm, q, sf.segment, sf.fraction).position
        rows = np.flatnonzero(sf.segment == other)
        depth = 2 * r - np.linalg.norm(centre_a - pos[rows], axis=1)
        b = rows[np.argmin(np.abs(depth - c.penetration[j]))]
        Ja = _jacobians(arm, q, int(c.segment[j]), float(c.fraction[j]))[0]
        Jb = _jacobians(arm, q, other, float(sf.fraction[b]))[0]
        Q += (Ja - Jb).T @ c.force[j]
    residual = arm.stiffness_matrix() @ q + arm.damping_matrix(q) @ plant.v - \
        arm.actuation_matrix(q) @ tau - Q
    assert np.abs(residual).max() < 1e-6, residual
    assert np.abs(Q).max() > 1e-2


# -- hard contact ------------------------------------------------------------------------------
def test_hard_contact_statics_and_a_plastic_impact() -> None:
    """Rigid obstacles through Pinocchio's PGS on the Delassus matrix: a cantilever settled on
    a table with friction balances ``G + K q = sum J_k^T f_k`` (``J_k`` by central
    differences of the test's own arcs) with the friction force in the cone and no
    penetration; a tip thrown at a wall at 1 m/s stops at it (no penetration, the normal
    velocity gone: plastic) and does not pass."""
    from pcc_pin.sim.hard_contact import HardContactPlant

    rng = np.random.default_rng(2215)
    n = 2
    k = rng.uniform(0.3, 1.0, n)
    base = _horizontal()
    base[2, 3] = 0.03 + 0.02 * rng.uniform()
    arm = SoftArm(n, rng.uniform(0.1, 0.2, n), rng.uniform(0.05, 0.2, n), k, 0.05 * k,
                  coordinates="theta_xy", base=base, radius=0.02)
    plant = HardContactPlant(arm, scene=sc.Scene([sc.plane()]), friction=0.5)
    for _ in range(1500):
        plant.step(1e-3)
    c = plant.contacts()
    q = plant.q
    assert len(c) >= 1 and np.abs(plant.v).max() < 1e-6 and c.penetration.max() < 1e-9
    assert np.all(np.linalg.norm(c.friction_force, axis=1) <= 0.5 * c.normal_force * (1 + 1e-9))
    Q = sum(_jacobians(arm, q, int(c.segment[j]), float(c.fraction[j]))[0].T @ c.force[j]
            for j in range(len(c)))
    residual = arm.gravity(q) + arm.stiffness_matrix() @ q - Q
    assert np.abs(residual).max() < 1e-6, residual
    assert np.abs(Q).max() > 1e-2

    arm = SoftArm(2, 0.15, 0.1, 1.0, 0.05, coordinates="theta_xy", radius=0.02)
    wall = sc.plane(point=(0.022, 0, 0), normal=(-1, 0, 0))
    plant = HardContactPlant(arm, scene=sc.Scene([wall]), friction=0.0)
    q0 = np.zeros(arm.nq)
    plant.set_state(q0, np.linalg.pinv(arm.tip_jacobian(q0)) @ np.array([1.0, 0.0, 0.0]))
    touching, vx = [], []
    for _ in range(20):
        plant.step(1e-3)
        c = plant.contacts()
        assert 0.022 - arm.tip(plant.q)[0] - 0.02 > -1e-9  # the tip ball stays out
        touching.append(bool(np.any((c.segment == 2) & (c.fraction == 1.0))))
        vx.append(float((arm.tip_jacobian(plant.q) @ plant.v)[0]))
    first = touching.index(True)
    held = [v for i, v in enumerate(vx) if touching[i] and touching[i - 1]]
    # pressed on: no normal velocity but the one closing the last gap, phi / h (phi ~ 1e-9)
    assert len(held) >= 3 and max(map(abs, held)) < 1e-5
    assert max(map(abs, vx[first + 1:])) < 0.05  # no bounce: plastic (1 m/s in)
    from pcc_pin.errors import ParameterError
    for kw, match in (({"scene": sc.Scene()}, "needs a Scene with obstacles"),
                      ({"scene": sc.Scene([wall]), "margin": -1.0}, "margin"),
                      ({"scene": sc.Scene([wall]), "friction": -1.0}, "friction")):
        with pytest.raises(ParameterError, match=match):
            HardContactPlant(arm, **kw)
