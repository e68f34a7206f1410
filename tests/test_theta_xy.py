"""The curvature-vector coordinates ``theta_xy`` and their spherical augmented robot.

Everything is checked against references written here or in conftest (arcs from the formula,
a point-mass Lagrangian by finite differences, Pinocchio's own ``difference``/``log3``, sympy
at high precision), never against the code under test's own formulas.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import arc_transform, chain, com_positions
from scipy.integrate import solve_ivp

from pcc_pin import SoftArm
from pcc_pin.errors import NonFiniteError, ParameterError, ShapeError
from pcc_pin.model.charts import PhiThetaChart
from pcc_pin.model.conversions import phi_theta_to_theta_xy, theta_xy_to_phi_theta
from pcc_pin.model.presets import hanging_base

RNG = np.random.default_rng(20240611)
LENGTHS = [0.1, 0.12, 0.09]
MASSES = [0.15, 0.1, 0.05]


# -- independent references ------------------------------------------------------------------
def to_pt(q_xy) -> np.ndarray:
    """(theta_x, theta_y) -> (atan2, hypot) per segment, written here."""
    q = np.asarray(q_xy, float)
    out = np.empty_like(q)
    out[0::2] = np.arctan2(q[1::2], q[0::2])
    out[1::2] = np.hypot(q[0::2], q[1::2])
    return out


def xy_chain(q_xy, lengths, base):
    return chain(to_pt(q_xy), lengths, base)


class XYLagrangian:
    """Point masses at the arcs' centres of mass, as functions of theta_xy:
    ``T = 1/2 sum mu |dp_c/dt|^2``, ``V = -sum mu g . p_c``, everything by central differences."""

    def __init__(self, lengths, masses, base=None, gravity=(0, 0, -9.81)):
        self.lengths, self.masses = list(lengths), np.asarray(masses, float)
        self.base = np.eye(4) if base is None else base
        self.g = np.asarray(gravity, float)

    def coms(self, q):
        return com_positions(to_pt(q), self.lengths, self.base)

    def B(self, q, h=1e-5):
        q = np.asarray(q, float)
        J = np.stack([(self.coms(q + h * e) - self.coms(q - h * e)) / (2 * h)
                      for e in np.eye(q.size)], axis=-1)  # (n, 3, 2n)
        return sum(m * Ji.T @ Ji for m, Ji in zip(self.masses, J))

    def V(self, q):
        return float(-(self.masses[:, None] * self.coms(q) @ self.g).sum())

    def G(self, q, h=1e-5):
        q = np.asarray(q, float)
        return np.array([(self.V(q + h * e) - self.V(q - h * e)) / (2 * h) for e in np.eye(q.size)])

    def C_dq(self, q, dq, h=1e-4):
        """``dB/dt dq - 1/2 d(dq^T B dq)/dq``."""
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        dB = (self.B(q + h * dq) - self.B(q - h * dq)) / (2 * h)
        grad = np.array([(dq @ self.B(q + h * e) @ dq - dq @ self.B(q - h * e) @ dq) / (2 * h)
                         for e in np.eye(q.size)])
        return dB @ dq - 0.5 * grad


def rel_rotation(q_seg_xy, L):
    phi, theta = to_pt(q_seg_xy)
    return arc_transform(phi, theta, L)[:3, :3]


def conversion_jacobian(q_pt) -> np.ndarray:
    """d(theta_x, theta_y)/d(phi, theta), block-diagonal, written here."""
    n = len(q_pt) // 2
    J = np.zeros((2 * n, 2 * n))
    for i in range(n):
        phi, th = q_pt[2 * i], q_pt[2 * i + 1]
        J[2 * i: 2 * i + 2, 2 * i: 2 * i + 2] = [[-th * np.sin(phi), np.cos(phi)],
                                                 [th * np.cos(phi), np.sin(phi)]]
    return J


def random_xy(n, theta_max=2.5, straight=()):
    th = RNG.uniform(0.0, theta_max, n)
    ph = RNG.uniform(-np.pi, np.pi, n)
    q = np.empty(2 * n)
    q[0::2], q[1::2] = th * np.cos(ph), th * np.sin(ph)
    for i in straight:
        q[2 * i: 2 * i + 2] = 0.0
    return q


def make_arm(coordinates="theta_xy", base=None, **kw):
    return SoftArm(3, LENGTHS, MASSES, base=base, coordinates=coordinates, **kw)


def random_base():
    R = pin.exp3(RNG.normal(size=3))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, RNG.normal(size=3) * 0.1
    return T


CASES = [(), (0,), (1,), (0, 1, 2), (), (2,)]  # segments set exactly straight
B_SCALE = sum(m * L * L for m, L in zip(MASSES, LENGTHS))  # [kg m^2]
G_SCALE = 9.81 * sum(m * L for m, L in zip(MASSES, LENGTHS))  # [N m]


# -- kinematics ------------------------------------------------------------------------------
@pytest.mark.parametrize("trial", range(12))
def test_frames_and_centres_of_mass_on_the_arc(trial):
    base = hanging_base() if trial % 2 else random_base()
    arm = make_arm(base=base)
    q = random_xy(3, 3.0, CASES[trial % len(CASES)])
    want = xy_chain(q, LENGTHS, base)
    for got, w in zip(arm.frames(q), want):
        assert np.abs(got - w).max() < 1e-14
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.augmented_configuration(q))
    for i in range(4):
        got = data.oMf[arm.model.getFrameId(f"S{i}")].homogeneous
        assert np.abs(got - want[i]).max() < 1e-14, i
    coms = com_positions(to_pt(q), LENGTHS, base)
    for i in range(3):
        got = data.oMi[arm.model.getJointId(f"seg{i + 1}_s2")].translation
        assert np.abs(got - coms[i]).max() < 1e-14, i
    assert np.abs(arm.tip(q) - want[-1][:3, 3]).max() < 1e-14


def test_model_layout():
    arm = make_arm()
    m = arm.model
    assert (m.nq, m.nv, m.njoints) == (42, 33, 16)
    names = [m.names[j] for j in range(1, m.njoints)]
    assert names == [f"seg{i}_{s}" for i in (1, 2, 3) for s in ("s1", "p1", "s2", "p2", "s3")]
    assert [m.joints[j].shortname() for j in range(1, 6)] == [
        "JointModelSpherical", "JointModelPZ", "JointModelSpherical", "JointModelPZ",
        "JointModelSpherical"]
    assert sum(m.inertias[j].mass for j in range(m.njoints)) == pytest.approx(sum(MASSES))
    for i in range(3):
        I = m.inertias[m.getJointId(f"seg{i + 1}_s2")]
        assert I.mass == MASSES[i] and np.all(I.lever == 0) and np.all(I.inertia == 0)
    xi = arm.augmented_configuration(random_xy(3))
    for k in range(3 * 3):  # every quaternion is a unit one
        j = 5 * (k // 3) + 2 * (k % 3)
        quat = xi[m.idx_qs[j + 1]: m.idx_qs[j + 1] + 4]
        assert np.linalg.norm(quat) == pytest.approx(1, abs=1e-15)


# -- dynamics against the first-principles Lagrangian -----------------------------------------
@pytest.mark.parametrize("trial", range(6))
def test_mass_matrix_gravity_and_coriolis_equal_point_mass_lagrangian(trial):
    base = hanging_base() if trial % 2 else np.eye(4)
    arm = make_arm(base=base)
    lag = XYLagrangian(LENGTHS, MASSES, base)
    q = random_xy(3, 2.5, CASES[trial])
    dq, ddq = RNG.normal(size=6), RNG.normal(size=6)
    B, G = arm.mass_matrix(q), arm.gravity(q)
    Bl = lag.B(q)
    assert np.abs(B - Bl).max() < 1e-8 * B_SCALE
    assert np.abs(G - lag.G(q)).max() < 1e-8 * G_SCALE
    assert np.all(np.linalg.eigvalsh(B) > 0) and np.isfinite(np.linalg.cond(B))
    C = arm.coriolis_matrix(q, dq)
    Cdq = lag.C_dq(q, dq)
    assert np.abs(C @ dq - Cdq).max() < 1e-6 * B_SCALE
    tau = arm.inverse_dynamics(q, dq, ddq)
    assert np.abs(tau - (B @ ddq + C @ dq + G)).max() < 1e-13 * G_SCALE
    assert np.abs(tau - (Bl @ ddq + Cdq + lag.G(q))).max() < 1e-6 * G_SCALE


def test_mass_matrix_full_rank_when_straight():
    for n in (1, 2, 3):
        arm = SoftArm(n, LENGTHS[:n], MASSES[:n], coordinates="theta_xy")
        q = np.zeros(2 * n)
        B = arm.mass_matrix(q)
        Bl = XYLagrangian(LENGTHS[:n], MASSES[:n]).B(q)
        assert np.abs(B - Bl).max() < 1e-8 * np.abs(Bl).max()
        ev = np.linalg.eigvalsh(B)
        assert ev.min() > 1e-9 * ev.max() > 0, ev
        assert np.all(np.isfinite(arm.forward_dynamics(q, np.ones(2 * n), np.ones(2 * n))))


@pytest.mark.parametrize("trial", range(4))
def test_dB_minus_2C_is_skew_symmetric(trial):
    arm = make_arm(base=hanging_base())
    q = random_xy(3, 2.5, CASES[trial])
    dq = RNG.normal(size=6)
    h = 1e-6
    dB = (arm.mass_matrix(q + h * dq) - arm.mass_matrix(q - h * dq)) / (2 * h)
    N = dB - 2 * arm.coriolis_matrix(q, dq)
    assert np.abs(N + N.T).max() < 1e-8 * B_SCALE


# -- Jm and its derivative against Pinocchio's own Lie-group difference ------------------------
def _fd_velocity(arm, path, t, h=1e-5):
    return pin.difference(arm.model, arm.augmented_configuration(path(t - h)),
                          arm.augmented_configuration(path(t + h))) / (2 * h)


@pytest.mark.parametrize("trial", range(6))
def test_jacobian_and_drift_against_pinocchio_difference(trial):
    arm = make_arm()
    q = random_xy(3, 2.8, CASES[trial])
    if trial == 4:
        q[1] = 1e-9  # nearly straight
    dq, ddq = RNG.normal(size=6), RNG.normal(size=6)
    s = arm.evaluate(q, dq)
    J = s.Jm
    Jfd = np.column_stack([_fd_velocity(arm, lambda t, e=e: q + t * e, 0.0) for e in np.eye(6)])
    assert J.shape == (33, 6)
    assert np.abs(J - Jfd).max() < 1e-8
    def path(t):
        return q + t * dq + 0.5 * t * t * ddq
    H = 1e-4
    a_fd = (_fd_velocity(arm, path, H) - _fd_velocity(arm, path, -H)) / (2 * H)
    acc = J @ ddq + s.xi_drift
    assert np.abs(acc - a_fd).max() < 1e-6 * max(1.0, np.abs(a_fd).max())
    Jdot = s.dJm
    h = 1e-5
    Jdot_fd = (arm.augmented_jacobian(q + h * dq) - arm.augmented_jacobian(q - h * dq)) / (2 * h)
    assert np.abs(Jdot - Jdot_fd).max() < 1e-8
    # the state's quantities agree with each other
    assert np.abs(s.xi_velocity - J @ dq).max() < 1e-15
    assert np.abs(s.xi_drift - Jdot @ dq).max() < 1e-14


# -- actuation, stiffness, damping -----------------------------------------------------------
@pytest.mark.parametrize("trial", range(6))
def test_actuation_by_virtual_work(trial):
    arm = make_arm()
    q = random_xy(3, 2.8, CASES[trial])
    A = arm.actuation_matrix(q)
    h = 1e-6
    for i, L in enumerate(LENGTHS):
        qi = q[2 * i: 2 * i + 2]
        for k in range(2):
            e = np.zeros(2)
            e[k] = h
            # relative angular velocity of S_i in S_{i-1} per unit rate of coordinate k
            w = pin.log3(rel_rotation(qi + e, L) @ rel_rotation(qi - e, L).T) / (2 * h)
            assert np.abs(A[2 * i + k, 2 * i: 2 * i + 2] - w[:2]).max() < 1e-8
    # the paper's chart: A_phitheta = (d xy / d phitheta)^T A_xy
    qpt = to_pt(q)
    Jc = conversion_jacobian(qpt)
    A_pt = PhiThetaChart().actuation_blocks(qpt.tolist())
    for i in range(3):
        blk = Jc[2 * i: 2 * i + 2, 2 * i: 2 * i + 2].T @ A[2 * i: 2 * i + 2, 2 * i: 2 * i + 2]
        assert np.abs(blk - A_pt[i]).max() < 1e-14


def test_actuation_full_rank_when_straight():
    arm = make_arm()
    A = arm.actuation_matrix(np.zeros(6))
    for i in range(3):
        assert np.array_equal(A[2 * i: 2 * i + 2, 2 * i: 2 * i + 2], [[0, 1], [-1, 0]])
    for th in (1e-8, 0.5, 2.0, 3.0):
        q = np.array([th * np.cos(0.3), th * np.sin(0.3)] * 3)
        assert np.linalg.det(arm.actuation_matrix(q)[:2, :2]) == pytest.approx(np.sin(th) / th)


def test_stiffness_and_damping_give_the_same_energy_and_dissipation():
    k, beta = [0.5, 0.6, 0.7], [0.02, 0.03, 0.04]
    xy, pt = make_arm(stiffness=k, damping=beta), make_arm("phi_theta", stiffness=k, damping=beta)
    assert np.array_equal(xy.stiffness_matrix(), np.diag(np.repeat(k, 2)))
    for _ in range(5):
        q = random_xy(3)
        dq = RNG.normal(size=6)
        qp = to_pt(q)
        dqp = np.linalg.solve(conversion_jacobian(qp), dq)
        assert np.array_equal(xy.damping_matrix(q), np.diag(np.repeat(beta, 2)))
        assert dq @ xy.damping_matrix(q) @ dq == pytest.approx(dqp @ pt.damping_matrix(qp) @ dqp,
                                                               rel=1e-12)
        assert xy.potential_energy(q) == pytest.approx(pt.potential_energy(qp), rel=1e-12)


# -- conversions -----------------------------------------------------------------------------
def test_conversion_round_trip_and_rates():
    q = np.empty(8)
    q[0::2] = RNG.uniform(-3, 3, 4)
    q[1::2] = RNG.uniform(0.01, 3, 4)
    dq = RNG.normal(size=8)
    qxy, dqxy = phi_theta_to_theta_xy(q, dq)
    back, dback = theta_xy_to_phi_theta(qxy, dqxy)
    assert np.abs(back - q).max() < 1e-14 and np.abs(dback - dq).max() < 1e-12
    h = 1e-6  # rates by finite differences of the positions
    fd = (phi_theta_to_theta_xy(q + h * dq) - phi_theta_to_theta_xy(q - h * dq)) / (2 * h)
    assert np.abs(dqxy - fd).max() < 1e-8
    assert np.abs(dqxy - conversion_jacobian(q) @ dq).max() < 1e-14
    # negative theta and wound phi come back as the nearest representative of `previous`
    q2 = q.copy()
    q2[1] = -q2[1]
    q2[2] += 4 * np.pi
    back2, dback2 = theta_xy_to_phi_theta(*phi_theta_to_theta_xy(q2, dq), previous=q2 + 0.1)
    assert np.abs(back2 - q2).max() < 1e-12 and np.abs(dback2 - dq).max() < 1e-12
    # batches: rows converted independently
    batch = np.stack([q, q2])
    assert np.allclose(phi_theta_to_theta_xy(batch)[1], phi_theta_to_theta_xy(q2), atol=0)


def test_conversion_continuous_through_straight():
    """A segment swept through straight along a line: phi holds, theta changes sign."""
    phi0 = 2.9
    prev = np.array([phi0, 0.2])
    for s in np.linspace(0.2, -0.2, 41):
        xy = np.array([s * np.cos(phi0), s * np.sin(phi0)])
        qpt, dqpt = theta_xy_to_phi_theta(xy, np.array([-np.cos(phi0), -np.sin(phi0)]),
                                           previous=prev)
        assert abs(qpt[0] - phi0) < 1e-12 and abs(qpt[1] - s) < 1e-12
        assert abs(dqpt[0]) < 1e-9 and abs(dqpt[1] + 1) < 1e-12
        prev = qpt
    # phi passing pi keeps winding instead of wrapping
    prev = np.array([3.1, 1.0])
    for ph in np.linspace(3.1, 3.3, 11):
        qpt = theta_xy_to_phi_theta([np.cos(ph), np.sin(ph)], previous=prev)
        assert abs(qpt[0] - ph) < 1e-12 and abs(qpt[1] - 1) < 1e-12
        prev = qpt


def test_conversion_at_exactly_straight():
    q, dq = theta_xy_to_phi_theta([0.0, 0.0, 0.3, 0.4], [1.0, 2.0, 0.0, 0.0])
    assert np.array_equal(q[:2], [0.0, 0.0]) and np.all(np.isfinite(dq))
    assert dq[0] == 0.0 and dq[1] == 1.0  # the bend along the kept phi = 0
    q, dq = theta_xy_to_phi_theta([0.0, 0.0], [1.0, 2.0], previous=[1.2, -0.3])
    assert q[0] == 1.2 and q[1] == 0.0
    assert dq[0] == 0.0 and dq[1] == pytest.approx(np.cos(1.2) + 2 * np.sin(1.2))
    q, dq = theta_xy_to_phi_theta([1e-300, 0.0], [0.0, 1.0])
    assert np.all(np.isfinite(dq))


def test_conversion_errors_name_the_argument():
    with pytest.raises(ShapeError, match="^c "):
        theta_xy_to_phi_theta([0.1, 0.2, 0.3])
    with pytest.raises(ShapeError, match="dq"):
        phi_theta_to_theta_xy([0.1, 0.2], [0.1, 0.2, 0.3, 0.4])
    with pytest.raises(ShapeError, match="previous"):
        theta_xy_to_phi_theta([0.1, 0.2], previous=[0.0])
    with pytest.raises(NonFiniteError, match="q"):
        phi_theta_to_theta_xy([np.nan, 0.2])
    with pytest.raises(NonFiniteError, match="^dc "):
        theta_xy_to_phi_theta([0.1, 0.2], [np.inf, 0.0])
    with pytest.raises(ShapeError, match="q"):
        phi_theta_to_theta_xy("ab")


# -- the two charts describe the same physics -------------------------------------------------
@pytest.mark.parametrize("trial", range(4))
def test_both_charts_give_the_same_kinematics_energy_and_dynamics(trial):
    base = hanging_base()
    xy, pt = make_arm(base=base), make_arm("phi_theta", base=base)
    qp = np.empty(6)
    qp[0::2] = RNG.uniform(-np.pi, np.pi, 3)
    qp[1::2] = RNG.uniform(0.1, 2.5, 3) * RNG.choice([-1, 1], 3)
    dqp, ddqp = RNG.normal(size=6), RNG.normal(size=6)
    q, dq = phi_theta_to_theta_xy(qp, dqp)
    Jc = conversion_jacobian(qp)
    h = 1e-6
    dJc = (conversion_jacobian(qp + h * dqp) - conversion_jacobian(qp - h * dqp)) / (2 * h)
    ddq = Jc @ ddqp + dJc @ dqp
    for a, b in zip(xy.frames(q), pt.frames(qp)):
        assert np.abs(a - b).max() < 1e-14
    assert xy.kinetic_energy(q, dq) == pytest.approx(pt.kinetic_energy(qp, dqp), rel=1e-12)
    assert xy.potential_energy(q) == pytest.approx(pt.potential_energy(qp), rel=1e-12)
    Bp = pt.mass_matrix(qp)
    assert np.abs(Jc.T @ xy.mass_matrix(q) @ Jc - Bp).max() < 1e-12 * np.abs(Bp).max()
    Gp = pt.gravity(qp)
    assert np.abs(Jc.T @ xy.gravity(q) - Gp).max() < 1e-12 * np.abs(Gp).max()
    tp = pt.inverse_dynamics(qp, dqp, ddqp)
    assert np.abs(Jc.T @ xy.inverse_dynamics(q, dq, ddq) - tp).max() < 1e-8 * np.abs(tp).max()
    assert np.abs(xy.tip_jacobian(q) @ dq - pt.tip_jacobian(qp) @ dqp).max() < 1e-14


def test_both_charts_simulate_the_same_motion():
    """Same physical initial state and input, away from straight: the same tip trajectory."""
    kw = dict(n_segments=2, length=[0.1, 0.08], mass=[0.05, 0.03], stiffness=[0.3, 0.2],
              damping=[0.004, 0.003], base=hanging_base())
    xy, pt = SoftArm(coordinates="theta_xy", **kw), SoftArm(coordinates="phi_theta", **kw)
    tau = np.array([0.12, -0.18, 0.06, 0.04])  # segment moments in S_{i-1}
    qp0, dqp0 = np.array([0.4, 0.7, -1.0, 0.6]), np.array([0.5, -1.0, 2.0, 1.5])
    q0, dq0 = phi_theta_to_theta_xy(qp0, dqp0)

    def rhs(arm):
        def f(t, y):
            return np.concatenate([y[4:], arm.forward_dynamics(y[:4], y[4:], tau)])
        return f

    ts = np.linspace(0.0, 0.3, 31)
    opts = dict(method="DOP853", rtol=1e-9, atol=1e-10, t_eval=ts)
    sp = solve_ivp(rhs(pt), (0, 0.3), np.concatenate([qp0, dqp0]), **opts)
    sx = solve_ivp(rhs(xy), (0, 0.3), np.concatenate([q0, dq0]), **opts)
    assert sp.success and sx.success
    assert np.abs(sp.y[[1, 3]]).min() > 0.05  # stayed away from straight
    tips_p = np.array([pt.tip(y) for y in sp.y[:4].T])
    tips_x = np.array([xy.tip(y) for y in sx.y[:4].T])
    assert np.ptp(tips_p, axis=0).max() > 5e-3  # it did move
    assert np.abs(tips_p - tips_x).max() < 1e-7
    # and the states map onto each other
    back = np.array([phi_theta_to_theta_xy(y) for y in sp.y[:4].T])
    assert np.abs(back - sx.y[:4].T).max() < 1e-6


# -- exactly straight and nearly straight ----------------------------------------------------
def _everything(arm, q, dq, ddq):
    s = arm.evaluate(q, dq.tolist())
    return {
        "xi": s.xi, "Jm": s.Jm, "Jm_dot": s.dJm,
        "acc": s.Jm @ ddq + s.xi_drift, "B": arm.mass_matrix(q),
        "C": arm.coriolis_matrix(q, dq), "G": arm.gravity(q), "A": arm.actuation_matrix(q),
        "tau": arm.inverse_dynamics(q, dq, ddq), "qdd": arm.forward_dynamics(q, dq, ddq),
        "J": arm.tip_jacobian(q),
    }


@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.0, -1.0), (0.6, 0.8)])
def test_straight_and_nearly_straight_are_finite_and_continuous(direction):
    arm = make_arm(stiffness=0.5, damping=0.01)
    q0 = random_xy(3)
    dq, ddq = RNG.normal(size=6), RNG.normal(size=6)
    d = np.array(direction)
    ref = None
    for eps in (0.0, 1e-8, -1e-8, 1e-4, -1e-4):
        q = q0.copy()
        q[2:4] = eps * d  # segment 2 straight or nearly so
        vals = _everything(arm, q, dq, ddq)
        for k, v in vals.items():
            assert np.all(np.isfinite(v)), (eps, k)
        if ref is None:
            ref = vals
            continue
        for k, v in vals.items():  # Lipschitz: relative changes of the order of eps
            assert np.abs(v - ref[k]).max() <= 10 * abs(eps) * np.abs(ref[k]).max(), (eps, k)


# -- the scalar functions against 60-digit arithmetic ----------------------------------------
def test_segment_functions_against_high_precision():
    mp = pytest.importorskip("mpmath")
    sp = pytest.importorskip("sympy")
    from pcc_pin.model.charts.theta_xy import FUNCTION_NAMES, segment_functions

    t = sp.symbols("t", positive=True)
    u = 2 / t - sp.cot(t / 2)
    eta = sp.atan(u)
    exprs = {}
    for tag, f in (("_a", sp.Rational(1, 2) - eta / t), ("_m", 2 * eta / t)):
        a = f * t
        s1, s3 = sp.sin(a) / t, (1 - sp.cos(a)) / t**2
        s2 = (sp.diff(f, t) * t + f - sp.sin(a) / t) / t**2
        exprs.update({f"qv{tag}": sp.sin(a / 2) / t, f"qs{tag}": sp.cos(a / 2),
                      f"s1{tag}": s1, f"s2{tag}": s2, f"s3{tag}": s3})
        for k, sk in (("1", s1), ("2", s2), ("3", s3)):
            dk = sp.diff(sk, t) / t
            exprs.update({f"d{k}{tag}": dk, f"dd{k}{tag}": sp.diff(dk, t) / t})
    beta = sp.sin(t / 2) / t * sp.sqrt(1 + u**2)
    c = sp.diff(beta, t) / t
    e = sp.diff(c, t) / t
    exprs.update({"beta": beta, "c": c, "e": e, "h": sp.diff(e, t) / t})
    fns = [sp.lambdify(t, exprs[k], "mpmath") for k in FUNCTION_NAMES]
    worst = 0.0
    grid = [0.0, 1e-8, 1e-3, 0.3, 0.999, 1.0, 1.5, 2.5, 2.9999999, 3.0, 3.0000001, 3.5]
    grid += RNG.uniform(0.0, 3.5, 12).tolist()
    for th in grid:
        x = th if th > 0 else 1e-30  # the limit at 0
        mp.mp.dps = 60 + int(9 * max(0.0, -math.log10(x)))  # beat the closed forms' cancel
        got = segment_functions(th)
        assert segment_functions(-th) == got  # even
        for k, g, fn in zip(FUNCTION_NAMES, got, fns):
            ref = fn(mp.mpf(x))
            err = float(abs((g - ref) / ref))
            worst = max(worst, err)
            # the third-derivative scalars (dd_k, h) lose a little more in the closed forms
            assert err < (3e-13 if k.startswith("dd") or k == "h" else 1e-13), (th, k, err)
    print(f"worst relative error {worst:.1e}")


def test_one_naming_rule_for_estimates_and_the_controller():
    """The estimator's conversion and the controller's alignment pick the same name, by the
    distance that weighs phi by theta^2 (not the plain one): near straight a 0.3 rad change
    of theta matters more than a pi change of phi."""
    from pcc_pin.model.charts import get_chart

    chart = get_chart("phi_theta")
    ref = np.array([0.0, 0.05])  # nearly straight
    # the names (1.94, 0.05) and (-1.2, -0.05): the plain distance flips to save 0.74 rad of
    # phi; the weighted one keeps theta (a 0.1 rad jump of theta outweighs it when straight)
    q = np.array([np.pi - 1.2, 0.05])
    plain = min(((q[0], q[1]), (q[0] - np.pi, -q[1])),
                key=lambda r: (r[0] - ref[0]) ** 2 + (r[1] - ref[1]) ** 2)
    named, _ = chart.align(q, np.zeros(2), ref)
    back = chart.from_curvature(chart.to_curvature(q), previous=ref)
    np.testing.assert_allclose(named, back, atol=1e-14)
    assert named[1] == pytest.approx(0.05)
    assert plain[1] == pytest.approx(-0.05)
    with pytest.raises(ParameterError, match="coordinates must be one of"):
        get_chart("polar")


def _nearest_by_search(phi, theta, rp, rt):
    """The naming rule by brute force: of ``(phi + 2 pi k, theta)`` and
    ``(phi + pi + 2 pi k, -theta)``, |k| <= 4, the one nearest ``(rp, rt)`` in
    ``(theta - rt)^2 + w (phi - rp)^2``, ``w = max(|theta|, |rt|)^2``; straight keeps ``rp``."""
    w = max(abs(theta), abs(rt)) ** 2
    best = min(((p + 2 * np.pi * k, t, f) for p, t, f in ((phi, theta, False),
                                                          (phi + np.pi, -theta, True))
                for k in range(-4, 5)),
               key=lambda x: ((x[1] - rt) ** 2 + w * (x[0] - rp) ** 2, x[2]))
    if abs(theta) < 1e-9:
        return rp, best[1], False
    return best


def test_rename_picks_the_nearest_name():
    """``rename`` (one arm, and a batch of rows) picks the name a brute-force search does."""
    from pcc_pin.model.conversions import rename

    rows = []
    for _ in range(200):
        q, dq, ref = (RNG.uniform(-7, 7, 6) for _ in range(3))
        q[RNG.integers(0, 3) * 2 + 1] = RNG.choice([0.0, 1e-12, 0.05])
        got_q, got_dq = rename(q, dq, ref)
        for i in range(3):
            phi, theta, flip = _nearest_by_search(q[2 * i], q[2 * i + 1], ref[2 * i],
                                                  ref[2 * i + 1])
            assert got_q[2 * i] == pytest.approx(phi, abs=1e-12)
            assert got_q[2 * i + 1] == theta
            assert got_dq[2 * i + 1] == (-dq[2 * i + 1] if flip else dq[2 * i + 1])
        assert np.array_equal(got_dq[0::2], dq[0::2])
        rows.append((q, dq, ref, got_q, got_dq))
    Q, DQ, REF, want_q, want_dq = (np.array(x) for x in zip(*rows))
    batch_q, batch_dq = rename(Q, DQ, REF)
    assert np.array_equal(batch_q, want_q) and np.array_equal(batch_dq, want_dq)
