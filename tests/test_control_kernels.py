"""The compiled per-tick paths of the control layer (``kernels.control``) against the maths
they replace, computed independently here: eq. (17) from the ``B``, ``C``, ``G``, ``A``
matrices of :class:`ArmState` (CRBA and the Coriolis matrix, not the feed-forward's
polarised RNEAs) and ``np.linalg.solve``; the estimator from ``pin.Quaternion`` and the
numpy conversions; the CLIK step from the numpy formula (``TipIK.update_reference``)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pcc_pin import load_arm
from pcc_pin.control.controller import PccController
from pcc_pin.control.estimation import ConfigurationEstimator
from pcc_pin.control.ik import TipIK
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.errors import NonFiniteError, ShapeError
from pcc_pin.model.charts import get_chart

CHARTS = ("phi_theta", "theta_xy")


def _reference_torque(ctl: PccController, c: np.ndarray, dc: np.ndarray, cd: np.ndarray,
                      dcd: np.ndarray, ddcd: np.ndarray) -> np.ndarray:
    """(17) in the curvature vector, matrices and a dense solve (``eps = 0``)."""
    s = ctl.arm.with_coordinates("theta_xy").evaluate(c, dc)
    n = ctl.arm.n_segments
    Kp, Kd = ctl.arm.chart.curvature_gains(ctl.kp, ctl.kd, ctl.arm.stiffnesses, c)
    u = s.B @ ddcd + s.C @ dcd + s.G + s.K @ cd + s.D @ dcd
    for i in range(n):
        k = slice(2 * i, 2 * i + 2)
        u[k] += Kp[i] @ (cd[k] - c[k]) + Kd[i] @ (dcd[k] - dc[k])
    return np.linalg.solve(s.A, u)


@pytest.mark.parametrize("coordinates", CHARTS)
def test_controller_is_eq_17_from_the_matrices(coordinates: str) -> None:
    """``torque`` (arm's coordinates) and ``torque_curvature`` equal (17) assembled from
    ``B, C, G, K, D, A`` to rounding, and the numpy path (``generalized_force``,
    ``solve_actuation``) too; ``eps`` only changes what it should (near theta = pi)."""
    arm = load_arm("katzschmann2019-sim", coordinates=coordinates)
    chart = arm.chart
    exact = PccController(arm, eps=0.0, feedback="paper")
    default = PccController(arm, feedback="paper")
    rng = np.random.default_rng(7)
    for _ in range(25):
        q, dq, qd, dqd, ddqd = (rng.uniform(-1.0, 1.0, arm.nq) for _ in range(5))
        c, dc = chart.to_curvature(q, dq)
        cd, dcd, ddcd = chart.to_curvature(qd, dqd, ddqd)
        want = _reference_torque(exact, c, dc, cd, dcd, ddcd)
        scale = np.abs(want).max()
        for ctl in (exact, default):  # theta < 1.5 here: eps changes nothing to 1e-7
            got = ctl.torque(q, dq, qd, dqd, ddqd)
            np.testing.assert_allclose(got, want, atol=1e-7 * scale)
        got = exact.torque_curvature(c, dc, cd, dcd, ddcd)
        np.testing.assert_allclose(got, want, atol=1e-12 * scale)
        numpy_path = exact.solve_actuation(c, exact.generalized_force(c, dc, cd, dcd, ddcd))
        np.testing.assert_allclose(got, numpy_path, atol=1e-13 * scale)


def test_controller_regularises_near_pi_and_checks_its_arguments() -> None:
    """Past ``theta = pi - 4 eps`` the compiled ``A^-1`` is the numpy path's regularised one
    (bounded where the exact inverse blows up); bad arguments raise a PccPinError."""
    arm = load_arm("katzschmann2019", coordinates="theta_xy")
    ctl = PccController(arm)
    c = np.tile([math.pi - 1e-6, 0.0], 3)
    z = np.zeros(6)
    got = ctl.torque_curvature(c, z, c, z, np.ones(6))
    want = ctl.solve_actuation(c, ctl.generalized_force(c, z, c, z, np.ones(6)))
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert np.abs(got).max() < 1e3
    with pytest.raises(NonFiniteError):
        ctl.torque(np.full(6, np.nan), z, z, z, z)
    with pytest.raises(ShapeError):
        ctl.torque(np.zeros(5), z, z, z, z)
    np.testing.assert_array_equal(ctl.torque(z.tolist(), z, z, z, z), ctl.torque(z, z, z, z, z))


def _reference_estimate(frames: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Curvature vectors and twists from the relative rotations (``pin.Quaternion``)."""
    c, psi = [], []
    for A, B in zip(frames[:-1], frames[1:]):
        R = A[:3, :3].T @ B[:3, :3]
        d = R[:, 2]
        s = math.hypot(d[0], d[1])
        f = math.atan2(s, d[2]) / s if s > 1e-12 else 1.0
        c += [f * d[0], f * d[1]]
        x, y, z, w = pin.Quaternion(R).coeffs()
        psi.append((2 * math.atan2(z, w) + math.pi) % (2 * math.pi) - math.pi)
    return np.array(c), np.array(psi)


def _frames(k: int, w: np.ndarray, v: np.ndarray) -> list[np.ndarray]:
    """World frames whose relative rotations are ``exp(w_i + 0.01 k v_i)`` (any angle below
    pi, twist included: both branches of the quaternion's extraction) and offsets."""
    T = [np.eye(4)]
    for i in range(len(w)):
        step = np.eye(4)
        step[:3, :3] = pin.exp3(w[i] + 0.01 * k * v[i])
        step[:3, 3] = [0.01 * i, -0.02, 0.25]
        T.append(T[-1] @ step)
    return T


@pytest.mark.parametrize("coordinates", CHARTS)
@pytest.mark.parametrize("cutoff", [None, 40.0])
def test_estimator_reads_frames_as_the_reference(coordinates: str, cutoff: float | None
                                                 ) -> None:
    """Relative rotations up to 2.5 rad, twisted, one passing through straight: ``c``, the
    twist, the tip, the (filtered) differences and the chart's names nearest the last
    estimate equal the reference's; a repeated time changes no rate."""
    chart = get_chart(coordinates)
    est = ConfigurationEstimator(4, coordinates, cutoff_hz=cutoff)
    rng = np.random.default_rng(3)
    w = rng.uniform(-1.0, 1.0, (4, 3)) * [[1.0], [1.6], [1.6], [0.0]]
    v = rng.uniform(-1.0, 1.0, (4, 3))
    w[1], v[1] = [2.3, 0.3, 0.5], [0.2, 0.1, 0.0]  # bent by 2.4 rad: trace R < 0
    v[3] = [0.5, -0.5, 0.3]  # segment 4 passes through straight at k = 0
    x_prev = t_prev = q_prev = None
    dx = np.zeros(11)
    branches = set()
    for k in range(-60, 60):
        frames = _frames(k, w, v)
        t = 1e-3 * (k - (k % 9 == 0))  # every ninth frame repeats a time
        q, dq = est.update(t, frames)
        c, psi = _reference_estimate(frames)
        x = np.concatenate([c, frames[-1][:3, 3]])
        if t_prev is not None and t > t_prev:
            raw = (x - x_prev) / (t - t_prev)
            a = 1.0 if cutoff is None else (t - t_prev) / (t - t_prev + 1 / (2 * math.pi
                                                                               * cutoff))
            dx = raw if cutoff is None else dx + a * (raw - dx)
        x_prev, t_prev = x, t
        q_ref, dq_ref = chart.from_curvature(c, dx[:8], previous=q_prev)
        q_prev = q_ref
        np.testing.assert_allclose(est.c, c, atol=1e-14)
        np.testing.assert_allclose(est.twist, psi, atol=1e-12)
        np.testing.assert_allclose(est.tip, x[8:], atol=0)
        np.testing.assert_allclose(est.dc, dx[:8], atol=1e-9)
        np.testing.assert_allclose(est.tip_velocity, dx[8:], atol=1e-9)
        np.testing.assert_allclose(q, q_ref, atol=1e-12)
        np.testing.assert_allclose(dq, dq_ref, atol=1e-9 * (1 + np.abs(dq_ref).max()))
        assert q is not est.q and not np.shares_memory(q, est.q)
        for A, B in zip(frames[:-1], frames[1:]):
            branches.add(bool(np.trace(A[:3, :3].T @ B[:3, :3]) > 0))
    assert branches == {True, False}
    assert np.abs(est.twist).max() > 0.1


def test_estimator_refuses_bad_frames() -> None:
    est = ConfigurationEstimator(2)
    frames = [np.eye(4)] * 3
    est.update(0.0, frames)
    with pytest.raises(NonFiniteError, match="lost markers"):
        est.update(1e-3, [np.eye(4), np.full((4, 4), np.nan), np.eye(4)])
    with pytest.raises(ShapeError):
        est.update(1e-3, frames[:2])
    with pytest.raises(ShapeError):
        est.update(1e-3, "frames")


@pytest.mark.parametrize("coordinates", CHARTS)
@pytest.mark.parametrize("measured_velocity", [False, True])
def test_ik_step_is_the_numpy_formula(coordinates: str, measured_velocity: bool) -> None:
    """The compiled CLIK step equals ``update_reference`` (eq. 21 in numpy, from the arm's
    ``tip_kinematics``) on a noisy tip along the lemniscate, the curvature limit in play."""
    arm = load_arm("katzschmann2019-sim", coordinates=coordinates)
    fast, ref = TipIK(arm, theta_max=0.4), TipIK(arm, theta_max=0.4)
    rng = np.random.default_rng(5)
    q0 = arm.chart.from_curvature(rng.uniform(-0.5, 0.5, arm.nq))
    fast.reset(q0)
    ref.reset(q0)
    clamped = 0
    for k in range(400):
        p, dp, ddp = lemniscate(0.01 * k)
        tip = p + rng.normal(0.0, 0.02, 3)
        vel = rng.normal(0.0, 0.1, 3) if measured_velocity else None
        got = fast.update(1e-3, tip, p, dp, ddp, vel)
        want = ref.update_reference(1e-3, tip, p, dp, ddp, vel)
        for g, w in zip(got + (fast.c, fast.dc, fast.ddc), want + (ref.c, ref.dc, ref.ddc)):
            np.testing.assert_allclose(g, w, atol=1e-12 * (1 + np.abs(w).max()))
        clamped += int(np.isclose(np.hypot(fast.c[0::2], fast.c[1::2]), 0.4).any())
        ref.c, ref.dc, ref.q, ref.dq = (x.copy() for x in (fast.c, fast.dc, fast.q, fast.dq))
    assert clamped > 0
    with pytest.raises(ShapeError):
        fast.update(1e-3, np.zeros(2), p, dp, ddp)
    fast.c = np.full(arm.nq, np.nan)
    with pytest.raises(NonFiniteError, match="reset"):
        fast.update(1e-3, tip, p, dp, ddp)
    fast.c = [0.0] * arm.nq
    with pytest.raises(ShapeError, match="reset"):
        fast.update(1e-3, tip, p, dp, ddp)
    strided = np.eye(4)[:3, 3]  # a frame's column: converted, same result
    a = TipIK(arm)
    b = TipIK(arm)
    np.testing.assert_array_equal(a.update(1e-3, strided, p, dp, ddp)[2],
                                  b.update(1e-3, strided.copy(), p, dp, ddp)[2])
