"""Tests of the discretized "real" arm (Sec. VI) against statics, Pinocchio's Jacobians and energy.

References are computed here independently of the code under test where possible: the bent
polygon with numpy rotations, the moment mapping with Pinocchio frame Jacobians, one
integration step with a dense Cholesky solve.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from pcc_pin.errors import (
    DivergenceError,
    NonFiniteError,
    ParameterError,
    PccPinError,
    ShapeError,
)
from pcc_pin.sim.discretized import DiscretizedArm
from pcc_pin.sim.plant import Plant

HANGING = np.diag([1.0, -1.0, -1.0, 1.0])  # rotation of pi about x


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def trans_z(d: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = d
    return T


def polygon_frames(
    base: np.ndarray, lengths: np.ndarray, links: int, angles: np.ndarray
) -> list[np.ndarray]:
    """``S_0 .. S_n`` of a chain of equal links; ``angles[i, k] = (x, y)`` of link k, seg i."""
    T = base.copy()
    out = [T.copy()]
    for i, L in enumerate(lengths):
        for k in range(links):
            T = T @ rot_x(angles[i, k, 0]) @ rot_y(angles[i, k, 1]) @ trans_z(L / links)
        out.append(T.copy())
    return out


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.standard_normal((3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    return Q if np.linalg.det(Q) > 0 else -Q


# ----------------------------------------------------------------------------- structure
def test_model_structure_and_inertias() -> None:
    arm = DiscretizedArm()
    assert isinstance(arm, Plant)
    assert arm.model.nq == arm.model.nv == 48
    assert arm.n_segments == 4 and arm.links_per_segment == 6 and arm.time == 0.0
    names = arm.joint_names
    assert names[0] == "seg1_link1_rx" and names[1] == "seg1_link1_ry"
    assert names[2 * 6 + 2 * 2] == "seg2_link3_rx" and names[-1] == "seg4_link6_ry"
    assert [n for n in names if n.endswith("_rx")] == [names[j] for j in arm.x_joints.ravel()]
    assert [n for n in names if n.endswith("_ry")] == [names[j] for j in arm.y_joints.ravel()]
    sl = arm.segment_joint_slices[1]
    assert all(n.startswith("seg2_") for n in names[sl]) and len(names[sl]) == 12
    assert pin.computeTotalMass(arm.model) == pytest.approx(1.0, rel=1e-12)
    # Each link: solid cylinder m = 0.25/6, l = 0.25/6, r = 0.02, CoM at l/2.
    m, l, r = 0.25 / 6, 0.25 / 6, 0.02
    for j in arm.y_joints.ravel() + 1:  # Pinocchio joint id = velocity index + 1
        Y = arm.model.inertias[int(j)]
        assert Y.mass == pytest.approx(m, rel=1e-12)
        np.testing.assert_allclose(Y.lever, [0, 0, l / 2], atol=1e-15)
        Ic = [m * (3 * r * r + l * l) / 12] * 2 + [m * r * r / 2]
        np.testing.assert_allclose(Y.inertia, np.diag(Ic), atol=1e-15)
    for j in arm.x_joints.ravel() + 1:
        assert arm.model.inertias[int(j)].mass == 0.0
    np.testing.assert_allclose(arm.base, HANGING)
    np.testing.assert_allclose(arm.model.gravity.linear, [0, 0, -9.81])


def test_frames_straight_default_and_custom_base() -> None:
    arm = DiscretizedArm()
    F = arm.frames()
    assert len(F) == 5 and all(T.shape == (4, 4) for T in F)
    np.testing.assert_allclose(F[0], arm.base)
    for i, T in enumerate(F):  # hanging down: S_i at z = -0.25 i
        np.testing.assert_allclose(T, HANGING @ trans_z(0.25 * i), atol=1e-14)
    F[0][0, 0] = 99.0  # returned arrays are copies
    assert arm.frames()[0][0, 0] == 1.0

    rng = np.random.default_rng(7)
    base = np.eye(4)
    base[:3, :3] = random_rotation(rng)
    base[:3, 3] = rng.standard_normal(3)
    lengths = [0.1, 0.2, 0.3]
    arm = DiscretizedArm(
        n_segments=3, length=lengths, mass=[0.1, 0.2, 0.3], links_per_segment=4, base=base
    )
    F = arm.frames()
    assert len(F) == 4
    np.testing.assert_allclose(F[0], base, atol=1e-15)
    np.testing.assert_allclose(F[-1][:3, 3], (base @ [0, 0, sum(lengths), 1])[:3], atol=1e-14)
    np.testing.assert_allclose(F[2][:3, 3], (base @ [0, 0, 0.3, 1])[:3], atol=1e-14)
    assert arm.link_points().shape == (13, 3)


# ----------------------------------------------------------------------------- statics
@pytest.mark.parametrize("axis", [0, 1])
def test_static_bend_matches_joint_stiffness(axis: int) -> None:
    k = np.array([12.0, 10.0, 14.0, 12.0])  # segment 2 softer: the per-segment k is used
    arm = DiscretizedArm(gravity=(0.0, 0.0, 0.0), stiffness=k)
    moment = 0.3  # [N m] about x (axis 0) or y (axis 1) of S_1, on segment 2
    tau_a = np.zeros(8)
    tau_a[2 + axis] = moment
    arm.apply(tau_a)
    for _ in range(20000):  # 20 s at 1 kHz: the slowest mode decays ~e^-1 per 2 s
        arm.step(1e-3)
    q, v = arm.state()
    bent = (arm.x_joints if axis == 0 else arm.y_joints)[1]
    np.testing.assert_allclose(q[bent], moment / k[1], rtol=1e-4)
    others = np.setdiff1d(np.arange(arm.nv), bent)
    assert np.abs(q[others]).max() < 1e-7
    assert np.abs(v).max() < 1e-6

    angles = np.zeros((4, 6, 2))
    angles[1, :, axis] = moment / k[1]
    expected = polygon_frames(HANGING, np.full(4, 0.25), 6, angles)
    for T, E in zip(arm.frames(), expected):
        np.testing.assert_allclose(T, E, atol=1e-7)
    # The polygon really is bent: the tip moved by centimetres.
    assert np.linalg.norm(expected[-1][:3, 3] - [0, 0, -1]) > 0.05


def test_single_link_static_bend_about_both_axes() -> None:
    """One link: k q_x = tx and k q_y = (Rx(q_x) e_y) . m = ty cos(q_x) at equilibrium."""
    arm = DiscretizedArm(n_segments=1, links_per_segment=1, gravity=(0.0, 0.0, 0.0))
    assert arm.model.nv == 2 and len(arm.frames()) == 2
    tx, ty = 0.2, -0.1
    arm.apply([tx, ty])
    for _ in range(20000):
        arm.step(1e-3)
    qx, qy = arm.joint_positions
    assert qx == pytest.approx(tx / 12.0, rel=1e-6)
    assert qy == pytest.approx(ty * np.cos(tx / 12.0) / 12.0, rel=1e-6)


# ----------------------------------------------------------------------------- mapping
def jacobian_form(arm: DiscretizedArm, q: np.ndarray, tau_a: np.ndarray) -> np.ndarray:
    """``sum_i Jw_last_i^T m_i - Jw_prev_i^T m_i`` with frame Jacobians (LOCAL_WORLD_ALIGNED)."""
    model = arm.model
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    S = [model.getFrameId(f"S_{i}") for i in range(arm.n_segments + 1)]
    tau = np.zeros(model.nv)
    for i in range(arm.n_segments):
        R_prev = data.oMf[S[i]].rotation
        m_w = R_prev @ np.array([tau_a[2 * i], tau_a[2 * i + 1], 0.0])
        J_last = pin.getFrameJacobian(model, data, S[i + 1], pin.LOCAL_WORLD_ALIGNED)[3:6]
        tau += J_last.T @ m_w
        if i > 0:  # segment 1 reacts on the fixed base: no generalised torque
            J_prev = pin.getFrameJacobian(model, data, S[i], pin.LOCAL_WORLD_ALIGNED)[3:6]
            tau -= J_prev.T @ m_w
    return tau


@pytest.mark.parametrize("twist", [None, 8.0])
def test_moment_mapping_equals_jacobian_form(twist: float | None) -> None:
    rng = np.random.default_rng(11)
    arm = DiscretizedArm(length=[0.2, 0.25, 0.3, 0.25], links_per_segment=5,
                         twist_stiffness=twist)
    assert arm.nv == (60 if twist else 40)
    for _ in range(5):
        q = rng.uniform(-0.6, 0.6, arm.nv)
        tau_a = rng.standard_normal(8)
        arm.set_state(q, np.zeros(arm.nv))
        expected = jacobian_form(arm, q, tau_a)
        np.testing.assert_allclose(arm.moment_torques(tau_a), expected, atol=1e-13)
        arm.apply(tau_a)
        np.testing.assert_allclose(arm.moment_torques(), expected, atol=1e-13)
        # Only segment i's joints feel segment i's moment.
        only2 = np.zeros(8)
        only2[2:4] = tau_a[2:4]
        t2 = arm.moment_torques(only2)
        assert np.all(np.delete(t2, np.r_[arm.segment_joint_slices[1]]) == 0.0)


def test_twist_joints_structure_and_statics() -> None:
    """With twist_stiffness each link has an x, y, z joint; a torsion at the tip (through
    two bent segments' moments) twists the z joints by torsion / k_twist, and S_n turns."""
    arm = DiscretizedArm(n_segments=2, links_per_segment=3, gravity=(0.0, 0.0, 0.0),
                         twist_stiffness=[4.0, 5.0])
    names = arm.joint_names
    assert arm.nv == 18 and names[:3] == ["seg1_link1_rx", "seg1_link1_ry", "seg1_link1_rz"]
    assert [n for n in names if n.endswith("_rz")] == [names[j] for j in arm.z_joints.ravel()]
    np.testing.assert_allclose(arm.joint_stiffness[arm.z_joints[1]], 5.0)
    np.testing.assert_allclose(arm.twist_damping, 3.0 * np.array([4.0, 5.0]) / 12.0)
    # straight, a moment about S_0's z cannot be applied (tau_a is x/y only): twist stays 0
    arm.apply([0.2, 0.0, 0.0, 0.0])
    for _ in range(5000):
        arm.step(1e-3)
    q, _ = arm.state()
    assert np.abs(q[arm.z_joints.ravel()]).max() < 1e-9  # a planar bend does not twist
    # a twisted straight arm springs back: torsion moves only the z joints
    q0 = np.zeros(arm.nv)
    q0[arm.z_joints.ravel()] = 0.1
    arm.reset()
    arm.set_state(q0, np.zeros(arm.nv))
    F = arm.frames()
    R = F[0][:3, :3].T @ F[1][:3, :3]  # S_1 in S_0: turned by 3 x 0.1 rad about z
    np.testing.assert_allclose(R, [[np.cos(0.3), -np.sin(0.3), 0], [np.sin(0.3), np.cos(0.3), 0],
                                   [0, 0, 1]], atol=1e-12)
    for _ in range(3000):
        arm.step(1e-3)
    assert np.abs(arm.state()[0]).max() < 1e-6
    with pytest.raises(ParameterError, match="twist_stiffness"):
        DiscretizedArm(twist_stiffness=-1.0)
    with pytest.raises(ParameterError, match="twist_damping"):
        DiscretizedArm(twist_damping=1.0)


def test_step_equals_dense_cholesky_step() -> None:
    """One step of the linearly-implicit scheme, computed here with crba and a Cholesky solve."""
    rng = np.random.default_rng(5)
    h = 1e-3
    arm = DiscretizedArm(stiffness=[12, 11, 10, 9], damping=[3, 2, 1, 0.5])
    q = rng.uniform(-0.5, 0.5, arm.nv)
    v = rng.uniform(-2, 2, arm.nv)
    tau_a = rng.standard_normal(8)
    arm.set_state(q, v)
    arm.apply(tau_a)
    arm.step(h)
    q1, v1 = arm.state()

    model = arm.model
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(model, data, q, v)
    K = np.repeat([12.0, 11, 10, 9], 12)
    D = np.repeat([3.0, 2, 1, 0.5], 12)
    rhs = jacobian_form(arm, q, tau_a) - nle - K * q - (D + h * K) * v
    a = scipy.linalg.cho_solve(scipy.linalg.cho_factor(M + np.diag(h * D + h * h * K)), rhs)
    v_ref = v + h * a
    np.testing.assert_allclose(v1, v_ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(q1, q + h * v_ref, rtol=1e-12, atol=1e-13)
    assert arm.time == pytest.approx(h)


def test_substeps() -> None:
    a, b = DiscretizedArm(), DiscretizedArm()
    q0 = np.full(48, 0.05)
    for arm in (a, b):
        arm.set_state(q0, np.zeros(48))
        arm.apply(np.full(8, 0.1))
    a.step(3e-3)  # ceil(3 ms / max_step 1 ms) = 3 substeps
    for _ in range(3):
        b.step(1e-3)
    c = DiscretizedArm(max_step=0.1)
    c.set_state(q0, np.zeros(48))
    c.apply(np.full(8, 0.1))
    c.step(3e-3, substeps=3)
    np.testing.assert_allclose(c.state()[1], b.state()[1], atol=1e-13)
    np.testing.assert_allclose(a.state()[0], b.state()[0], atol=1e-15)
    np.testing.assert_allclose(a.state()[1], b.state()[1], atol=1e-13)
    assert a.time == pytest.approx(3e-3) and b.time == pytest.approx(3e-3)


# ----------------------------------------------------------------------------- energy
def bent_start(arm: DiscretizedArm) -> np.ndarray:
    q = np.zeros(arm.nv)
    q[arm.x_joints.ravel()] = 0.1
    q[arm.y_joints.ravel()] = -0.05
    return q


def energy_drift(h: float, duration: float) -> float:
    """Largest |E(t) - E(0)| over ``duration``, relative to the energy above rest."""
    arm = DiscretizedArm(damping=0.0, scheme="symplectic", max_step=h)
    e_rest = arm.energy()
    arm.set_state(bent_start(arm), np.zeros(arm.nv))
    e0 = arm.energy()
    worst = 0.0
    for k in range(round(duration / h)):
        arm.step(h)
        if k % 10 == 0:
            worst = max(worst, abs(arm.energy() - e0))
    return worst / (e0 - e_rest)


def test_energy_conserved_without_damping() -> None:
    """Undamped, the spring-explicit variant conserves energy to first order in h.

    The default scheme takes the spring at the new state (backward Euler on the stiff modes) and
    is dissipative by design, so energy conservation is checked on the symplectic-Euler variant
    (which shares the model, the mass matrix, gravity and the energy function).
    """
    coarse = energy_drift(1e-4, 1.0)
    fine = energy_drift(5e-5, 1.0)
    assert coarse < 0.015
    assert fine < 0.65 * coarse  # first order: halving h halves the drift


@pytest.mark.parametrize("damping, left_after_2s", [(3.0, 0.05), (0.3, 0.5)])
def test_energy_non_increasing_with_damping(damping: float, left_after_2s: float) -> None:
    rng = np.random.default_rng(3)
    arm = DiscretizedArm(damping=damping)
    e_rest = arm.energy()
    arm.set_state(rng.uniform(-0.3, 0.3, arm.nv), rng.uniform(-1.0, 1.0, arm.nv))
    e = [arm.energy()]
    for _ in range(2000):
        arm.step(1e-3)
        e.append(arm.energy())
    e = np.array(e)
    scale = e[0] - e_rest
    assert np.diff(e).max() <= 1e-9 * scale
    assert e[-1] - e_rest < left_after_2s * scale


# ----------------------------------------------------------------------------- stability
def test_stable_under_gravity_and_comes_to_rest_hanging() -> None:
    arm = DiscretizedArm()
    e_rest = arm.energy()
    q0 = np.zeros(arm.nv)
    q0[arm.x_joints.ravel()] = 0.3
    q0[arm.y_joints.ravel()] = -0.2  # curled: the tip starts near the base's height
    arm.set_state(q0, np.zeros(arm.nv))
    e0 = arm.energy()
    for _ in range(5000):  # 5 s at 1 kHz, one substep each
        arm.step(1e-3)
    q, v = arm.state()
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    assert arm.time == pytest.approx(5.0)
    assert (arm.energy() - e_rest) < 1e-3 * (e0 - e_rest)
    assert np.linalg.norm(arm.frames()[-1][:3, 3] - [0, 0, -1]) < 0.05
    for _ in range(5000):
        arm.step(1e-3)
    assert np.linalg.norm(arm.frames()[-1][:3, 3] - [0, 0, -1]) < 3e-3
    assert np.abs(arm.state()[1]).max() < 2e-3


def test_straight_hanging_is_an_equilibrium_and_reset() -> None:
    arm = DiscretizedArm()
    for _ in range(100):
        arm.step(1e-3)
    assert np.abs(arm.joint_positions).max() < 1e-12
    arm.apply(np.full(8, 0.2))
    for _ in range(100):
        arm.step(1e-3)
    assert np.abs(arm.joint_positions).max() > 1e-3
    arm.reset()
    q, v = arm.state()
    assert arm.time == 0.0 and not q.any() and not v.any()
    arm.step(1e-3)  # the held moment was cleared too
    assert np.abs(arm.joint_positions).max() < 1e-12


def test_divergence_is_reported_and_state_kept_finite() -> None:
    # Explicit spring at h = 5 ms >> 2 / w_max (~0.9 ms), undamped: exponential blow-up.
    arm = DiscretizedArm(damping=0.0, scheme="symplectic", max_step=5e-3)
    arm.set_state(np.full(48, 1e-3), np.zeros(48))
    with pytest.raises(DivergenceError, match="diverged"):
        for _ in range(10000):
            arm.step(5e-3)
    q, v = arm.state()
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))


# ----------------------------------------------------------------------------- bad input
def test_apply_rejects_bad_moments() -> None:
    arm = DiscretizedArm()
    for bad in (np.zeros(7), np.zeros((2, 4)), np.zeros(9), "abc"):
        with pytest.raises(ShapeError, match="tau_a"):
            arm.apply(bad)  # type: ignore[arg-type]
    for bad_value in (np.nan, np.inf):
        tau = np.zeros(8)
        tau[3] = bad_value
        with pytest.raises(NonFiniteError, match="tau_a"):
            arm.apply(tau)
    with pytest.raises(ShapeError, match="q"):
        arm.set_state(np.zeros(47), np.zeros(48))
    with pytest.raises(NonFiniteError, match="v"):
        arm.set_state(np.zeros(48), np.full(48, np.nan))
    for dt in (0.0, -1e-3, np.nan):
        with pytest.raises(ParameterError, match="dt"):
            arm.step(dt)
    with pytest.raises(ParameterError, match="substeps"):
        arm.step(1e-3, substeps=0)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"length": 0.0}, "length"),
        ({"length": -0.25}, "length"),
        ({"length": [0.25, 0.25, 0.0, 0.25]}, "length"),
        ({"mass": 0.0}, "mass"),
        ({"mass": [0.25, -1, 0.25, 0.25]}, "mass"),
        ({"links_per_segment": 0}, "links_per_segment"),
        ({"links_per_segment": 2.5}, "links_per_segment"),
        ({"n_segments": 0}, "n_segments"),
        ({"stiffness": -1.0}, "stiffness"),
        ({"damping": -3.0}, "damping"),
        ({"radius": -0.01}, "radius"),
        ({"max_step": 0.0}, "max_step"),
        ({"scheme": "rk4"}, "scheme"),
        ({"base": np.diag([1.0, 1.0, -1.0, 1.0])}, "base"),
    ],
)
def test_bad_parameters(kwargs: dict, name: str) -> None:
    with pytest.raises(ParameterError, match=name):
        DiscretizedArm(**kwargs)


def test_wrong_shaped_parameters() -> None:
    with pytest.raises(ShapeError, match="length"):
        DiscretizedArm(length=[0.25, 0.25])
    with pytest.raises(ShapeError, match="base"):
        DiscretizedArm(base=np.eye(3))
    with pytest.raises(ShapeError, match="gravity"):
        DiscretizedArm(gravity=(0.0, -9.81))
    with pytest.raises(PccPinError):
        DiscretizedArm(mass=[0.25] * 5)
