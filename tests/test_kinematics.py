"""Frames and centres of mass against closed-form arcs written in the test (conftest)."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import arc_com, arc_com_exact, chain

from pcc_pin import SoftArm, load_arm
from pcc_pin.model.presets import hanging_base

RNG = np.random.default_rng(0)


def random_q(n: int, theta_max: float = 3.0) -> np.ndarray:
    q = np.empty(2 * n)
    q[0::2] = RNG.uniform(-np.pi, np.pi, n)
    q[1::2] = RNG.uniform(-theta_max, theta_max, n)
    return q


@pytest.mark.parametrize("trial", range(20))
def test_frames_equal_closed_form_arc(trial):
    arm = SoftArm(3, [0.1, 0.11, 0.12], 0.15, base=hanging_base())
    q = random_q(3)
    if trial % 4 == 0:
        q[1] = 0.0  # exactly straight
    if trial % 4 == 1:
        q[3] = -abs(q[3])
    for got, want in zip(arm.frames(q), chain(q, arm.lengths, arm.base)):
        assert np.abs(got - want).max() < 1e-14


@pytest.mark.parametrize("theta", [-3.0, -1.0, -1e-3, 0.0, 1e-8, 0.4, 0.6, 2.0, 3.0])
def test_augmented_robot_puts_frames_and_masses_on_the_arc(theta):
    """Pinocchio's placements of the URDF joints: S_i at the arc's end, joint 5 at its CoM."""
    arm = SoftArm(2, [0.2, 0.3], [0.1, 0.2])
    q = np.array([0.7, theta, -2.0, 0.5 * theta + 0.3])
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.augmented_configuration(q))
    frames = chain(q, arm.lengths, np.eye(4))
    for i in range(3):
        assert np.abs(data.oMf[arm.model.getFrameId(f"S{i}")].homogeneous - frames[i]).max() < 1e-14
    for i in range(2):
        com_local = arc_com_exact(q[2 * i], q[2 * i + 1], arm.lengths[i])
        com = frames[i][:3, :3] @ com_local + frames[i][:3, 3]
        j5 = arm.model.getJointId(f"seg{i + 1}_j5")
        assert np.abs(data.oMi[j5].translation - com).max() < 1e-14


def test_com_closed_form_matches_quadrature():
    """Guards the test's own eq. (5) against an independent quadrature of the arc."""
    for phi, theta in [(0.3, 1.2), (-2.0, -2.5), (1.0, 1e-3)]:
        assert np.abs(arc_com(phi, theta, 0.3) - arc_com_exact(phi, theta, 0.3)).max() < 1e-7


def test_tip_jacobian_matches_finite_differences_of_the_arc():
    arm = load_arm("katzschmann2019")
    q = random_q(3, 2.0)
    J = np.zeros((3, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = 1e-6
        J[:, k] = (chain(q + e, arm.lengths, arm.base)[-1][:3, 3]
                   - chain(q - e, arm.lengths, arm.base)[-1][:3, 3]) / 2e-6
    assert np.abs(arm.tip_jacobian(q) - J).max() < 1e-9


def test_map_and_jacobian_against_finite_differences():
    arm = load_arm("katzschmann2019")
    for _ in range(5):
        q, dq = random_q(3, 3.0), RNG.normal(size=6)
        h = 1e-6
        Jfd = np.column_stack([
            (arm.augmented_configuration(q + h * e)
             - arm.augmented_configuration(q - h * e)) / (2 * h)
            for e in np.eye(6)])
        assert np.abs(arm.augmented_jacobian(q) - Jfd).max() < 1e-8
        dJ = (arm.augmented_jacobian(q + h * dq) - arm.augmented_jacobian(q - h * dq)) / (2 * h)
        assert np.abs(arm.augmented_jacobian_dot(q, dq) - dJ).max() < 1e-7


def test_tip_kinematics_bias_is_the_time_derivative_of_the_jacobian():
    arm = load_arm("katzschmann2019-sim")
    q, dq = random_q(4, 2.0), RNG.normal(size=8)
    h = 1e-6
    Jdot = np.zeros((3, 8))
    for k in range(8):  # d/dt of the test's own arc Jacobian, by nested differences
        e = np.zeros(8)
        e[k] = 1e-5

        def col(qq, e=e):
            return (chain(qq + e, arm.lengths, arm.base)[-1][:3, 3]
                    - chain(qq - e, arm.lengths, arm.base)[-1][:3, 3]) / 2e-5
        Jdot[:, k] = (col(q + h * dq) - col(q - h * dq)) / (2 * h)
    assert np.abs(arm.tip_kinematics(q, dq)[1] - Jdot @ dq).max() < 1e-4


