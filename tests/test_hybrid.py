"""HybridArm: a soft arm on the Panda (example-robot-data), one Pinocchio model.

References: SoftArm on the flange's placement (checked against the point-mass Lagrangian
elsewhere), the rigid robot alone carrying the arm's masses frozen where they are, the energy,
central differences of the hybrid's own dynamics and of its tip.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import cdiff, rel

from pcc_pin import HybridArm, SoftArm
from pcc_pin.errors import ParameterError, ShapeError
from pcc_pin.model.robots import load_rigid_robot
from pcc_pin.sim.hybrid_plant import HybridPlant

RNG = np.random.default_rng(77)
ARMS = [("phi_theta", False), ("theta_xy", True)]


def soft_arm(coordinates, extensible, damping=0.03):
    kw = dict(axial_stiffness=30.0, axial_damping=0.3 if damping else 0.0) if extensible else {}
    return SoftArm(3, [0.11, 0.1, 0.09], [0.15, 0.12, 0.1], 0.6, damping, payload=0.02,
                   coordinates=coordinates, extensible=extensible, **kw)


@pytest.fixture(scope="module")
def panda():
    return load_rigid_robot("panda", lock=True)


def mount():
    M = np.eye(4)
    M[:3, :3] = pin.exp3(np.array([0.2, -0.1, 0.3]))
    M[:3, 3] = (0.01, -0.02, 0.03)
    return M


def random_soft(arm):
    d = arm.layout.per_segment
    q = RNG.uniform(-1.0, 1.0, arm.nq)
    if arm.extensible:
        q[arm.layout.axial_index] = RNG.uniform(-0.01, 0.02, arm.n_segments)
    if arm.coordinates == "phi_theta":
        q[1::d] = RNG.uniform(0.2, 1.5, arm.n_segments)
    return q


@pytest.mark.parametrize("coordinates, extensible", ARMS)
def test_soft_rows_equal_the_arm_on_the_flange_with_the_rigid_joints_at_rest(
        panda, coordinates, extensible):
    arm = soft_arm(coordinates, extensible)
    hy = HybridArm(panda.model, arm, "panda_hand_tcp", mount=mount())
    qr = panda.q0 + RNG.uniform(-0.5, 0.5, 7)
    qs, dqs, ddqs = random_soft(arm), RNG.normal(size=arm.nq), RNG.normal(size=arm.nq)
    q, z = np.r_[qr, qs], np.zeros(7)
    ref = arm.replace(base=hy.flange_placement(qr) @ mount())
    s = hy.soft_rows
    tau = hy.inverse_dynamics(q, np.r_[z, dqs], np.r_[z, ddqs])
    np.testing.assert_allclose(tau[s], ref.inverse_dynamics(qs, dqs, ddqs), rtol=0, atol=1e-8)
    B = hy.mass_matrix(q)
    np.testing.assert_allclose(B[s, s], ref.mass_matrix(qs), rtol=0, atol=1e-8)
    np.testing.assert_allclose(hy.gravity(q)[s], ref.gravity(qs), rtol=0, atol=1e-8)
    for T, R in zip(hy.frames(q), ref.frames(qs)):
        np.testing.assert_allclose(T, R, rtol=0, atol=1e-12)
    assert np.abs(B - B.T).max() == 0.0 and np.linalg.eigvalsh(B).min() > 0  # SPD


def test_rigid_rows_carry_the_arm_as_frozen_point_masses(panda):
    """At rest and without soft accelerations the rigid rows see the arm as point masses fixed
    to the flange where they are: the rigid robot alone, with those masses appended."""
    arm = soft_arm("theta_xy", True)
    hy = HybridArm(panda.model, arm, "panda_hand_tcp", mount=mount())
    qr, qs = panda.q0 + RNG.uniform(-0.5, 0.5, 7), random_soft(arm)
    dqr, ddqr = RNG.normal(size=7), RNG.normal(size=7)
    m = panda.model.copy()
    fid = m.getFrameId("panda_hand_tcp")
    joint, place = m.frames[fid].parentJoint, m.frames[fid].placement
    soft = arm.replace(base=mount())  # S_0 in the flange frame: the masses there
    d = soft.model.createData()
    pin.forwardKinematics(soft.model, d, soft.augmented_configuration(qs))
    for j in range(1, soft.model.njoints):
        mass = soft.model.inertias[j].mass
        if mass:  # the segments' centres of mass and the payload
            p = place.act(d.oMi[j].translation)
            m.appendBodyToJoint(joint, pin.Inertia(mass, p, np.zeros((3, 3))), pin.SE3.Identity())
    ref = pin.rnea(m, m.createData(), qr, dqr, ddqr)
    tau = hy.inverse_dynamics(np.r_[qr, qs], np.r_[dqr, np.zeros(arm.nq)],
                              np.r_[ddqr, np.zeros(arm.nq)])
    np.testing.assert_allclose(tau[hy.rigid], ref, rtol=1e-10, atol=1e-10)



@pytest.mark.parametrize("coordinates, extensible", ARMS)
def test_forward_dynamics_inverts_and_the_derivatives_are_exact(panda, coordinates, extensible):
    arm = soft_arm(coordinates, extensible)
    hy = HybridArm(panda.model, arm, "panda_hand_tcp")
    q = np.r_[panda.q0 + RNG.uniform(-0.3, 0.3, 7), random_soft(arm)]
    dq, ddq, tau = (0.5 * RNG.normal(size=hy.nq) for _ in range(3))
    loads = dict(tip_force=np.array([0.3, -0.1, 0.2]), wrenches={1: 0.1 * RNG.normal(size=6)})
    qdd = hy.forward_dynamics(q, dq, tau, **loads)
    s = hy.soft_rows
    lhs = hy.inverse_dynamics(q, dq, qdd, **loads)
    lhs[s] += arm.stiffness_matrix() @ q[s] + arm.damping_matrix(q[s]) @ dq[s]
    rhs = hy.actuation_matrix(q) @ tau
    assert np.abs(lhs - rhs).max() < 1e-9 * np.abs(rhs).max()
    Dq, Dv, B = hy.inverse_dynamics_derivatives(q, dq, ddq, **loads)
    assert rel(Dq, cdiff(lambda x: hy.inverse_dynamics(x, dq, ddq, **loads), q, 1e-4)) < 1e-7
    assert rel(Dv, cdiff(lambda x: hy.inverse_dynamics(q, x, ddq, **loads), dq, 0.1)) < 1e-9
    assert rel(B, hy.mass_matrix(q)) < 1e-13
    Fq, Fv, Ft = hy.forward_dynamics_derivatives(q, dq, tau, **loads)
    assert rel(Fq, cdiff(lambda x: hy.forward_dynamics(x, dq, tau, **loads), q, 1e-4)) < 1e-6
    assert rel(Fv, cdiff(lambda x: hy.forward_dynamics(q, x, tau, **loads), dq, 0.1)) < 1e-8
    assert rel(Ft, cdiff(lambda x: hy.forward_dynamics(q, dq, x, **loads), tau, 0.1)) < 1e-8
    J = hy.tip_jacobian(q)
    assert rel(J, cdiff(hy.tip, q, 1e-5)) < 1e-8
    np.testing.assert_allclose(
        hy.inverse_dynamics(q, dq, ddq, tip_force=[1.0, 2.0, 3.0]),
        hy.inverse_dynamics(q, dq, ddq) - J.T @ [1.0, 2.0, 3.0], rtol=0, atol=1e-10)
    # B qdd_d + C(q, qd) qd_d + G, with C(q, qd) qd_d the polar form of C(q, u) u = ID(u, 0) - G
    ff = hy.feedforward(q, dq, tau, ddq)
    z = np.zeros(hy.nq)
    c = (hy.inverse_dynamics(q, dq + tau, z) - hy.inverse_dynamics(q, dq - tau, z)) / 4
    assert rel(ff - hy.inverse_dynamics(q, z, ddq), c) < 1e-9


def test_a_passive_hybrid_conserves_energy(panda):
    """No torque, no damping: the Panda falls and swings the bent, stretched arm; the energy
    stays within 1e-5 of the kinetic energy reached (the plant's error control)."""
    arm = SoftArm(2, 0.2, 0.3, 0.3, 0.0, coordinates="theta_xy", extensible=True,
                  axial_stiffness=20.0, payload=0.05)
    plant = HybridPlant(HybridArm(panda.model, arm, "panda_hand_tcp", mount=mount()))
    plant.set_state(np.r_[panda.q0, 0.3, -0.15, 0.01, 0.15, 0.3, -0.005],
                    np.r_[0.3 * RNG.normal(size=7), np.zeros(arm.nq)])
    e0 = plant.energy()
    worst, kinetic = 0.0, 0.0
    for _ in range(100):
        plant.step(1e-3)
        worst = max(worst, abs(plant.energy() - e0))
        kinetic = max(kinetic, plant.hybrid.kinetic_energy(plant.q, plant.v))
    assert kinetic > 1.0 and plant.time == pytest.approx(0.1)
    from pcc_pin.model.kernels import ROS2_GAMMA
    from pcc_pin.sim.pcc_plant import ROS2_GAMMA as plant_gamma

    assert plant_gamma == ROS2_GAMMA
    assert worst < 1e-5 * kinetic, (worst, kinetic)


def test_bad_input_lists_the_frames_and_names_the_shapes(panda):
    arm = soft_arm("theta_xy", False)
    with pytest.raises(ParameterError, match=r"flange 'tool0' is not a frame .*panda_hand_tcp"):
        HybridArm(panda.model, arm, "tool0")
    with pytest.raises(ParameterError, match="pinocchio.Model"):
        HybridArm(panda, arm, "panda_hand_tcp")
    free = pin.Model()
    free.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    free.addFrame(pin.Frame("f", 1, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(ParameterError, match="nq = 7 != nv = 6"):
        HybridArm(free, arm, "f")
    hy = HybridArm(panda.model, arm, "panda_hand_tcp")
    with pytest.raises(ShapeError, match=r"q \(\[rigid joints \(7\), soft arm \(6\)\]\) must "
                                         r"have shape \(13,\)"):
        hy.inverse_dynamics(np.zeros(6), np.zeros(13), np.zeros(13))
    with pytest.raises(ShapeError, match=r"tau \(\[rigid joints"):
        hy.forward_dynamics(np.zeros(13), np.zeros(13), np.zeros(12))
