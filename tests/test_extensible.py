"""Extensible segments (three coordinates per segment) and the tip payload.

References are written in conftest from the formula (arcs of length ``L + delta_L``, their
centres of mass, a point-mass Lagrangian by complex steps or central differences); the
derivatives are checked against central differences of the dynamics.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import PointMassLagrangian, arc_com_exact, arc_transform, cdiff, rel, segment_names

from pcc_pin import SoftArm
from pcc_pin.errors import ParameterError, ShapeError
from pcc_pin.model.layout import Layout
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import PCCPlant

RNG = np.random.default_rng(2024_13)
LENGTHS = [0.1, 0.12, 0.09]
MASSES = [0.15, 0.1, 0.05]
CHARTS = ("phi_theta", "theta_xy")
B_SCALE = sum(m * L * L for m, L in zip(MASSES, LENGTHS))  # [kg m^2]
G_SCALE = 9.81 * sum(m * L for m, L in zip(MASSES, LENGTHS))  # [N m]


def make_arm(coordinates: str, payload: float = 0.0, base=None) -> SoftArm:
    return SoftArm(3, LENGTHS, MASSES, [0.6, 0.5, 0.4], [0.03, 0.02, 0.01], base=base,
                   coordinates=coordinates, extensible=True, axial_stiffness=[40.0, 30.0, 20.0],
                   axial_damping=[0.5, 0.4, 0.3], payload=payload)


def random_q(coordinates: str, straight: tuple[int, ...] = ()) -> np.ndarray:
    q = np.empty(9)
    for i in range(3):
        th, ph = RNG.uniform(0.2, 2.5), RNG.uniform(-np.pi, np.pi)
        q[3 * i: 3 * i + 2] = ((ph, th) if coordinates == "phi_theta"
                               else (th * np.cos(ph), th * np.sin(ph)))
        q[3 * i + 2] = RNG.uniform(-0.3, 0.5) * LENGTHS[i]
        if i in straight:
            q[3 * i + (1 if coordinates == "phi_theta" else 0): 3 * i + 2] = 0.0
    return q


def reference_frames(q, coordinates, base):
    frames = [base]
    for (phi, theta, dl), L in zip(segment_names(q, coordinates, True), LENGTHS):
        frames.append(frames[-1] @ arc_transform(phi, theta, L + dl))
    return frames


# -- layout ----------------------------------------------------------------------------------
def test_layout_places_the_elongation_third():
    lay = Layout(3, True)
    assert lay.nq == 9 and lay.per_segment == 3
    assert lay.bend_index.tolist() == [0, 1, 3, 4, 6, 7]
    assert lay.axial_index.tolist() == [2, 5, 8] and lay.segment(1) == slice(3, 6)
    q = np.arange(9.0)
    np.testing.assert_array_equal(lay.join(lay.bending(q), lay.elongation(q)), q)
    assert Layout(2).bend_index.tolist() == [0, 1, 2, 3] and Layout(2).elongation(q[:4]).any() \
        == 0
    with pytest.raises(ShapeError, match=r"\(\.\.\., 9\) \(3 coordinates per segment\)"):
        lay.bending(np.zeros(6))


# -- kinematics ------------------------------------------------------------------------------
@pytest.mark.parametrize("coordinates", CHARTS)
@pytest.mark.parametrize("trial", range(3))
def test_frames_are_arcs_of_the_elongated_length(coordinates, trial):
    """``arm.frames``, the augmented robot's ``S_i`` (its prismatic joints carry the
    elongation) and its mass points lie on arcs of length ``L_i + delta_L_i`` (1e-9)."""
    base = hanging_base() if trial % 2 else np.eye(4)
    arm = make_arm(coordinates, base=base)
    q = random_q(coordinates, straight=((1,) if trial == 2 else ()))
    ref = reference_frames(q, coordinates, base)
    for T, R in zip(arm.frames(q), ref):
        assert np.abs(T - R).max() < 1e-9
    np.testing.assert_allclose(arm.segment_lengths(q), np.array(LENGTHS) + q[2::3], rtol=0,
                               atol=1e-15)
    m, d = arm.model, arm.model.createData()
    xi = arm.augmented_configuration(q)
    pin.framesForwardKinematics(m, d, xi)
    for i, R in enumerate(ref):
        assert np.abs(d.oMf[m.getFrameId(f"S{i}")].homogeneous - R).max() < 1e-9
    mass_joint = "j5" if coordinates == "phi_theta" else "s2"
    for i, (phi, theta, dl) in enumerate(segment_names(q, coordinates, True)):
        com = ref[i][:3, :3] @ arc_com_exact(phi, theta, LENGTHS[i] + dl) + ref[i][:3, 3]
        assert np.abs(d.oMi[m.getJointId(f"seg{i + 1}_{mass_joint}")].translation - com).max() \
            < 1e-9
    s = arm.evaluate(q)
    assert np.abs(s.tip - ref[-1][:3, 3]).max() < 1e-12


# -- dynamics --------------------------------------------------------------------------------
@pytest.mark.parametrize("coordinates", CHARTS)
@pytest.mark.parametrize("payload", [0.0, 0.07])
def test_dynamics_match_the_point_mass_lagrangian(coordinates, payload):
    base = hanging_base()
    arm = make_arm(coordinates, payload, base)
    lag = PointMassLagrangian(LENGTHS, MASSES, base, extensible=True, payload=payload,
                              coordinates=coordinates)
    q = random_q(coordinates, straight=((0,) if coordinates == "theta_xy" else ()))
    dq, ddq = RNG.normal(size=9), RNG.normal(size=9)
    s = arm.evaluate(q, dq)
    Bl = lag.B(q)
    assert np.abs(s.B - Bl).max() < 1e-8 * B_SCALE
    assert np.abs(s.G - lag.G(q)).max() < 1e-8 * G_SCALE
    assert np.all(np.linalg.eigvalsh(s.B) > 0)
    assert np.abs(s.B - arm.mass_matrix(q)).max() < 1e-15
    Cdq = lag.C_dq(q, dq, 1e-5 if coordinates == "phi_theta" else 1e-4)  # steps: noise
    assert np.abs(s.C @ dq - Cdq).max() < 1e-6 * B_SCALE
    tau = arm.inverse_dynamics(q, dq, ddq)
    assert np.abs(tau - (s.B @ ddq + s.C @ dq + s.G)).max() < 1e-12 * G_SCALE
    assert np.abs(tau - (Bl @ ddq + Cdq + lag.G(q))).max() < 1e-6 * G_SCALE
    # the tip moves with the elongation: its Jacobian's delta_L columns are the arc's
    J = s.J
    step = 1e-6
    for k in (2, 5, 8):
        e = np.zeros(9)
        e[k] = step
        ref = (arm.tip(q + e) - arm.tip(q - e)) / (2 * step)
        assert np.abs(J[:, k] - ref).max() < 1e-8


@pytest.mark.parametrize("coordinates", CHARTS)
def test_impedance_and_actuation_of_the_axial_coordinate(coordinates):
    arm = make_arm(coordinates)
    q, dq = random_q(coordinates), RNG.normal(size=9)
    K, D, A = arm.stiffness_matrix(), arm.damping_matrix(q), arm.actuation_matrix(q)
    ax = [2, 5, 8]
    np.testing.assert_array_equal(np.diag(K)[ax], [40.0, 30.0, 20.0])
    np.testing.assert_array_equal(np.diag(D)[ax], [0.5, 0.4, 0.3])
    np.testing.assert_array_equal(A[ax][:, ax], np.eye(3))  # the axial force is delta_L's
    bend = arm.layout.bend_index
    assert not A[ax][:, bend].any() and not A[bend][:, ax].any()  # moments do no axial work
    assert not K[ax][:, bend].any() and not D[ax][:, bend].any()
    inext = SoftArm(3, LENGTHS, MASSES, [0.6, 0.5, 0.4], [0.03, 0.02, 0.01],
                    coordinates=coordinates)
    qb = arm.layout.bending(q)
    np.testing.assert_allclose(A[np.ix_(bend, bend)], inext.actuation_matrix(qb), atol=1e-15)
    tau = RNG.normal(size=9)
    s = arm.evaluate(q, dq)
    u = A @ tau
    np.testing.assert_allclose(s.solve_actuation(u), tau, rtol=1e-10, atol=1e-12)
    qdd = arm.forward_dynamics(q, dq, tau)
    lhs = arm.inverse_dynamics(q, dq, qdd) + K @ q + D @ dq
    assert np.abs(lhs - A @ tau).max() < 1e-9 * np.abs(A @ tau).max()


def test_inextensible_rows_equal_the_inextensible_arm_at_zero_elongation():
    """At ``delta_L = 0`` and no axial motion the bending rows are the paper's arm."""
    for coordinates in CHARTS:
        arm = make_arm(coordinates)
        inext = SoftArm(3, LENGTHS, MASSES, [0.6, 0.5, 0.4], [0.03, 0.02, 0.01],
                        coordinates=coordinates)
        q = random_q(coordinates)
        q[2::3] = 0.0
        dq, ddq = RNG.normal(size=9), RNG.normal(size=9)
        dq[2::3] = ddq[2::3] = 0.0
        b = arm.layout.bend_index
        a, r = arm.inverse_dynamics(q, dq, ddq)[b], inext.inverse_dynamics(q[b], dq[b], ddq[b])
        assert np.abs(a - r).max() < 1e-13 * np.abs(r).max()
        assert np.abs(arm.mass_matrix(q)[np.ix_(b, b)] - inext.mass_matrix(q[b])).max() < 1e-16


# -- derivatives -----------------------------------------------------------------------------

@pytest.mark.parametrize("coordinates", CHARTS)
def test_derivatives_against_central_differences(coordinates):
    arm = make_arm(coordinates, payload=0.05, base=hanging_base())
    q = random_q(coordinates, straight=((2,) if coordinates == "theta_xy" else ()))
    dq, ddq, tau = (0.5 * RNG.normal(size=9) for _ in range(3))
    Dq, Dv, B = arm.inverse_dynamics_derivatives(q, dq, ddq)
    assert rel(Dq, cdiff(lambda x: arm.inverse_dynamics(x, dq, ddq), q, 1e-4)) < 1e-7
    assert rel(Dv, cdiff(lambda x: arm.inverse_dynamics(q, x, ddq), dq, 0.1)) < 1e-9
    assert rel(B, arm.mass_matrix(q)) < 1e-13
    Fq, Fv, Ft = arm.forward_dynamics_derivatives(q, dq, tau)
    assert rel(Fq, cdiff(lambda x: arm.forward_dynamics(x, dq, tau), q, 1e-4)) < 1e-6
    assert rel(Fv, cdiff(lambda x: arm.forward_dynamics(q, x, tau), dq, 0.1)) < 1e-8
    assert rel(Ft, cdiff(lambda x: arm.forward_dynamics(q, dq, x), tau, 0.1)) < 1e-8
    Jm = arm.augmented_jacobian(q)
    ref = cdiff(lambda x: arm.evaluate(x, dq).xi_velocity.copy(), q, 1e-4)
    if coordinates == "phi_theta":  # a vector space: d(Jm qd)/dq = dJm/dt
        assert rel(arm.augmented_jacobian_dot(q, dq), ref) < 1e-8
    xi0 = arm.augmented_configuration(q)
    dxi = cdiff(lambda x: pin.difference(arm.model, xi0, arm.augmented_configuration(x)), q,
                1e-5)
    assert rel(Jm, dxi) < 1e-7


# -- simulation ------------------------------------------------------------------------------
def test_passive_extensible_plant_conserves_energy_and_settles_under_gravity():
    arm = SoftArm(2, 0.1, 0.1, 0.5, 0.0, coordinates="theta_xy", extensible=True,
                  axial_stiffness=30.0, base=hanging_base())
    plant = PCCPlant(arm)
    plant.set_state(np.array([0.4, -0.2, 0.01, 0.3, 0.1, -0.005]), np.zeros(6))
    e0 = plant.energy()
    for _ in range(200):
        plant.step(1e-3)
    assert abs(plant.energy() - e0) < 1e-3 * abs(e0)  # as the inextensible plant (its tests)
    damped = PCCPlant(arm.replace(damping=0.05, axial_damping=2.0))
    damped.set_state(plant.q, plant.v)
    for _ in range(3000):
        damped.step(1e-3)
    # hanging straight, each segment stretched by the weight it carries: its own centre of
    # mass moves by half its elongation, everything below by all of it, so
    # ka dL_1 = g (mu_1 / 2 + mu_2), ka dL_2 = g mu_2 / 2
    np.testing.assert_allclose(damped.q[[2, 5]], 9.81 * np.array([0.15, 0.05]) / 30.0,
                               rtol=1e-6)
    assert np.abs(damped.q[[0, 1, 3, 4]]).max() < 1e-6


# -- bad input -------------------------------------------------------------------------------
def test_bad_input_names_the_argument_and_the_unit():
    arm = make_arm("theta_xy")
    with pytest.raises(ShapeError, match=r"q must have shape \(9,\) \(3 coordinates per "
                                         r"segment\)"):
        arm.inverse_dynamics(np.zeros(6), np.zeros(9), np.zeros(9))
    q = np.zeros(9)
    q[5] = -0.2
    with pytest.raises(ParameterError, match=r"L_i \+ delta_L_i > 0"):
        arm.inverse_dynamics(q, np.zeros(9), np.zeros(9))
    with pytest.raises(ParameterError, match=r"L_i \+ delta_L_i > 0"):
        arm.frames(q)
    with pytest.raises(ParameterError, match="need extensible=True"):
        SoftArm(2, 0.1, 0.1, axial_stiffness=3.0)
    with pytest.raises(ParameterError, match=r"axial_stiffness \[N/m\] must be >= 0"):
        SoftArm(2, 0.1, 0.1, extensible=True, axial_stiffness=-1.0)
    with pytest.raises(ParameterError, match=r"payload \[kg\] must be >= 0"):
        SoftArm(2, 0.1, 0.1, payload=-1.0)
    assert "extensible=True" in repr(arm) and arm.replace(extensible=False).nq == 6
