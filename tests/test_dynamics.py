"""Reduced dynamics against a point-mass Lagrangian built in the test by finite differences."""

import numpy as np
import pytest
from conftest import PointMassLagrangian, ry, rz
from scipy.integrate import solve_ivp

from pcc_pin import SoftArm, load_arm
from pcc_pin.model.presets import hanging_base

RNG = np.random.default_rng(1)


def random_q(n, theta_max=2.5, theta_min=0.2):
    q = np.empty(2 * n)
    q[0::2] = RNG.uniform(-np.pi, np.pi, n)
    q[1::2] = RNG.uniform(theta_min, theta_max, n) * RNG.choice([-1, 1], n)
    return q


ARMS = {
    "paper": lambda: load_arm("katzschmann2019"),
    "uneven-hanging": lambda: SoftArm(3, [0.2, 0.15, 0.1], [0.3, 0.2, 0.1], 1.0, 0.1,
                                      base=hanging_base()),
}


@pytest.mark.parametrize("name", ARMS)
def test_mass_matrix_and_gravity_equal_point_mass_lagrangian(name):
    arm = ARMS[name]()
    lag = PointMassLagrangian(arm.lengths, arm.masses, arm.base)
    for _ in range(4):
        q = random_q(3)
        B, Bref = arm.mass_matrix(q), lag.B(q)
        assert np.abs(B - Bref).max() < 1e-8 * np.abs(Bref).max()
        assert np.abs(B - B.T).max() < 1e-15
        G, Gref = arm.gravity(q), lag.G(q)
        assert np.abs(G - Gref).max() < 1e-8 * np.abs(Gref).max()


def test_inverse_dynamics_equals_b_c_g_and_lagrangian_coriolis():
    arm = ARMS["uneven-hanging"]()
    lag = PointMassLagrangian(arm.lengths, arm.masses, arm.base)
    for _ in range(3):
        q, dq, ddq = random_q(3), RNG.normal(size=6), RNG.normal(size=6)
        B, C, G = arm.mass_matrix(q), arm.coriolis_matrix(q, dq), arm.gravity(q)
        tau = arm.inverse_dynamics(q, dq, ddq)
        assert np.abs(tau - (B @ ddq + C @ dq + G)).max() < 1e-12 * (1 + np.abs(tau).max())
        Cdq_ref = lag.C_dq(q, dq)
        assert np.abs(C @ dq - Cdq_ref).max() < 1e-7 * (np.abs(Cdq_ref).max() + 1e-9)
        # one RNEA with zero acceleration is C dq + G
        assert np.allclose(arm.inverse_dynamics(q, dq, np.zeros(6)), C @ dq + G, atol=1e-13)


def test_dB_dt_minus_2C_is_skew_symmetric():
    arm = load_arm("katzschmann2019")
    for _ in range(5):
        q, dq = random_q(3, theta_min=0.0), RNG.normal(size=6)
        h = 1e-6
        dB = (arm.mass_matrix(q + h * dq) - arm.mass_matrix(q - h * dq)) / (2 * h)
        N = dB - 2 * arm.coriolis_matrix(q, dq)
        assert np.abs(N + N.T).max() < 1e-8 * np.abs(N).max()


def test_actuation_by_virtual_work_against_relative_rotation():
    """tau = A tau_a: A's row k is the relative angular velocity (in S_{i-1}) per dq_k."""
    arm = load_arm("katzschmann2019")
    q = random_q(3, theta_min=0.0)
    A = arm.actuation_matrix(q)
    h = 1e-6
    for i in range(3):
        def R(p, t):
            return rz(p) @ ry(t) @ rz(-p)
        for k, e in enumerate(((h, 0.0), (0.0, h))):
            p, t = q[2 * i], q[2 * i + 1]
            W = (R(p + e[0], t + e[1]) - R(p - e[0], t - e[1])) / (2 * h) @ R(p, t).T
            omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
            assert np.allclose(A[2 * i + k, 2 * i: 2 * i + 2], omega[:2], atol=1e-9)
    # and nothing couples segments
    mask = np.kron(np.eye(3), np.ones((2, 2)))
    assert np.all(A[mask == 0] == 0)


def test_impedance_matrices():
    arm = SoftArm(2, 0.1, 0.1, [0.5, 0.7], [0.02, 0.03])
    q = np.array([0.3, 0.4, 1.0, -2.0])
    assert np.allclose(arm.stiffness_matrix(), np.diag([0, 0.5, 0, 0.7]))
    assert np.allclose(arm.damping_matrix(q), np.diag([0.02 * 0.16, 0.02, 0.03 * 4.0, 0.03]))


def test_forward_dynamics_inverts_inverse_dynamics():
    arm = ARMS["uneven-hanging"]()
    q, dq, ta = random_q(3), RNG.normal(size=6), RNG.normal(size=6) * 0.1
    ddq = arm.forward_dynamics(q, dq, ta)
    lhs = arm.inverse_dynamics(q, dq, ddq) + arm.stiffness_matrix() @ q + arm.damping_matrix(q) @ dq
    rhs = arm.actuation_matrix(q) @ ta
    assert np.abs(lhs - rhs).max() < 1e-8 * np.abs(rhs).max()


def test_undamped_unactuated_motion_conserves_energy():
    arm = SoftArm(2, [0.2, 0.15], [0.3, 0.2], stiffness=[2.0, 1.5], damping=0.0,
                  base=hanging_base())

    def f(_, x):
        return np.concatenate([x[4:], arm.forward_dynamics(x[:4], x[4:], np.zeros(4))])

    def energy(x):
        return arm.kinetic_energy(x[:4], x[4:]) + arm.potential_energy(x[:4])

    x0 = np.array([0.3, 0.8, -1.0, 0.6, 0.5, 0.0, 0.2, -1.0])
    sol = solve_ivp(f, (0, 0.5), x0, method="DOP853", rtol=1e-11, atol=1e-12)
    assert sol.success
    E = np.array([energy(x) for x in sol.y.T])
    swing = np.ptp([arm.kinetic_energy(x[:4], x[4:]) for x in sol.y.T])
    assert swing > 1e-3  # it really moved: energy went back and forth between forms
    assert np.ptp(E) < 1e-7 * swing


@pytest.mark.parametrize("coordinates", ["phi_theta"])
def test_straight_and_near_straight_stay_finite_and_continuous(coordinates):
    arm = SoftArm(2, 0.1, 0.1, 1.0, 0.1, coordinates=coordinates)
    dq = np.array([0.3, -0.2, 0.1, 0.4])
    ta = np.array([0.01, -0.02, 0.03, 0.0])

    def everything(t):
        q = np.array([0.4, t, -1.2, t])
        return [arm.augmented_configuration(q), arm.augmented_jacobian(q),
                arm.augmented_jacobian_dot(q, dq), arm.mass_matrix(q), arm.gravity(q),
                arm.coriolis_matrix(q, dq), arm.inverse_dynamics(q, dq, dq),
                arm.damping_matrix(q), arm.actuation_matrix(q), arm.tip_jacobian(q),
                np.array(arm.frames(q))]

    for t in (0.0, 1e-8, -1e-8):
        vals = everything(t)
        assert all(np.all(np.isfinite(v)) for v in vals)
        # phi_dd ~ -2 theta_d phi_d / theta near straight (polar coordinates): finite, not
        # continuous, in phi_theta; theta_xy has no such term.
        assert np.all(np.isfinite(arm.forward_dynamics(np.array([0.4, t, -1.2, t]), dq, ta)))
        for v, w in zip(vals, everything(np.copysign(1e-4, t) if t else 1e-4)):
            assert np.abs(v - w).max() < 1e-3 * (1 + np.abs(w).max())


@pytest.mark.parametrize("n, coordinates", [(7, "phi_theta"), (26, "phi_theta"),
                                            (7, "theta_xy")])
def test_long_arms_match_the_lagrangian_too(n, coordinates):
    """Block-sparse Jm^T X Jm from 6 segments on; the vectorised map from 24 (phi_theta)."""
    arm = SoftArm(n, 0.05, 0.02, 1.0, 0.1, base=hanging_base(), coordinates=coordinates)
    lag = PointMassLagrangian(arm.lengths, arm.masses, arm.base)
    q, dq, ddq = random_q(n, 1.0, 0.05), RNG.normal(size=2 * n), RNG.normal(size=2 * n)
    if coordinates == "theta_xy":  # the Lagrangian's q is (phi, theta): map B, G over
        from pcc_pin.model.conversions import phi_theta_to_theta_xy

        xy = phi_theta_to_theta_xy
        W = np.column_stack([(xy(q + 1e-7 * e) - xy(q - 1e-7 * e)) / 2e-7
                             for e in np.eye(2 * n)])  # d xy / d (phi, theta)
        Winv = np.linalg.inv(W)
        B_pt, G_pt = lag.B(q), lag.G(q)
        lag = type("XY", (), {"B": lambda self, _: Winv.T @ B_pt @ Winv,
                              "G": lambda self, _: Winv.T @ G_pt})()
        q = phi_theta_to_theta_xy(q)
    B, Bref = arm.mass_matrix(q), lag.B(q)
    assert np.abs(B - Bref).max() < 1e-8 * np.abs(Bref).max()
    G = arm.gravity(q)
    assert np.abs(G - lag.G(q)).max() < 1e-7 * np.abs(G).max()
    C = arm.coriolis_matrix(q, dq)
    tau = arm.inverse_dynamics(q, dq, ddq)
    assert np.abs(tau - (B @ ddq + C @ dq + G)).max() < 1e-10 * np.abs(tau).max()
    h = 1e-6
    N = (arm.mass_matrix(q + h * dq) - arm.mass_matrix(q - h * dq)) / (2 * h) - 2 * C
    assert np.abs(N + N.T).max() < 1e-7 * np.abs(N).max()


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_feedforward_is_b_qdd_plus_c_qd_des_plus_g(coordinates):
    arm = ARMS["uneven-hanging"]().replace(coordinates=coordinates)
    q, dq, dqd, ddqd = random_q(3), *RNG.normal(size=(3, 6))
    C = arm.coriolis_matrix(q, dq)
    want = arm.mass_matrix(q) @ ddqd + C @ dqd + arm.gravity(q)
    assert np.abs(arm.feedforward(q, dq, dqd, ddqd) - want).max() < 1e-11 * np.abs(want).max()
    # the Christoffel form: C(q, u) w = C(q, w) u, which the feed-forward relies on
    assert np.abs(C @ dqd - arm.coriolis_matrix(q, dqd) @ dq).max() < 1e-12 * np.abs(C).max()
