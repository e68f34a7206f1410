"""The compiled per-tick paths of the control layer (``kernels.control``), for bending-only
and extensible arms, against references written here, independent of the kernels: eq. (17)
from the ``B``, ``C``, ``G``, ``A`` matrices of :class:`ArmState` (CRBA and the Coriolis
matrix, not the feed-forward's polarised RNEAs) and ``np.linalg.solve``; the estimator from
``pin.Quaternion``, the chord and the numpy conversions; the CLIK step (21) in numpy from the
arm's ``tip_kinematics`` with a dense solve (:func:`_reference_clik`)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pcc_pin import SoftArm, load_arm
from pcc_pin.control.controller import PccController
from pcc_pin.control.estimation import ConfigurationEstimator
from pcc_pin.control.ik import TipIK
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.errors import NonFiniteError, ShapeError
from pcc_pin.model import workspace
from pcc_pin.model.charts import chart_for
from pcc_pin.model.kernels import control as kcontrol

CHARTS = ("phi_theta", "theta_xy")


def random_arm(rng: np.random.Generator, coordinates: str, extensible: bool) -> SoftArm:
    """An arm drawn across realistic ranges (2-4 segments of 0.1-0.4 m, 0.05-0.3 kg)."""
    n = int(rng.integers(2, 5))
    extra = {"axial_stiffness": rng.uniform(20.0, 200.0, n),
             "axial_damping": rng.uniform(0.2, 3.0, n)} if extensible else {}
    return SoftArm(n, rng.uniform(0.1, 0.4, n), rng.uniform(0.05, 0.3, n),
                   rng.uniform(0.2, 2.0, n), rng.uniform(0.01, 0.2, n),
                   coordinates=coordinates, extensible=extensible, **extra)


def random_state(rng: np.random.Generator, arm: SoftArm, bend: float = 1.0) -> np.ndarray:
    """``q`` with bends in ``[-bend, bend]`` and elongations within 10 % of each length."""
    q = arm.layout.join(rng.uniform(-bend, bend, 2 * arm.n_segments))
    if arm.extensible:
        q[arm.layout.axial_index] = rng.uniform(-0.1, 0.1, arm.n_segments) * arm.lengths
    return q


def _reference_torque(ctl: PccController, c: np.ndarray, dc: np.ndarray, cd: np.ndarray,
                      dcd: np.ndarray, ddcd: np.ndarray, eps: float = 0.0) -> np.ndarray:
    """(17) in the theta_xy coordinates from the matrices and a dense solve (``eps > 0``: the
    regularised ``1/det`` of the controller's docstring on each 2x2 bending block)."""
    s = ctl.arm.with_coordinates("theta_xy").evaluate(c, dc)
    lay = ctl.arm.layout
    Kp, Kd = ctl.arm.chart.curvature_gains(ctl.kp, ctl.kd, ctl.arm.stiffnesses, c)
    u = s.B @ ddcd + s.C @ dcd + s.G + s.K @ cd + s.D @ dcd
    for i in range(lay.n_segments):
        k = lay.segment(i)
        u[k] += Kp[i] @ (cd[k] - c[k]) + Kd[i] @ (dcd[k] - dc[k])
    if eps == 0.0:
        return np.linalg.solve(s.A, u)
    out = u.copy()
    for i in range(lay.n_segments):
        k = lay.segment(i)
        A2 = s.A[k, k][:2, :2]
        det = np.linalg.det(A2)
        inv = det / (det * det + eps * eps * math.exp(-det * det / eps ** 2))
        out[k.start: k.start + 2] = inv * np.array([[A2[1, 1], -A2[0, 1]],
                                                    [-A2[1, 0], A2[0, 0]]]) @ u[k][:2]
    return out


@pytest.mark.parametrize("extensible", [False, True])
@pytest.mark.parametrize("coordinates", CHARTS)
def test_controller_is_eq_17_from_the_matrices(coordinates: str, extensible: bool) -> None:
    """``torque`` (arm's coordinates) and ``torque_curvature`` equal (17) assembled from
    ``B, C, G, K, D, A`` to rounding on random arms and states (an extensible arm's axial
    rows included); ``feedback`` and ``solve_actuation`` are its parts."""
    rng = np.random.default_rng(7 + extensible)
    for _ in range(4):
        arm = random_arm(rng, coordinates, extensible)
        chart = arm.chart
        exact = PccController(arm, eps=0.0, check=False, feedback="paper")
        default = PccController(arm, feedback="paper")  # (17) alone: the kernel under test
        for _ in range(6):
            q, qd = random_state(rng, arm), random_state(rng, arm)
            dq, dqd, ddqd = (rng.uniform(-1.0, 1.0, arm.nq) for _ in range(3))
            c, dc = chart.to_curvature(q, dq)
            cd, dcd, ddcd = chart.to_curvature(qd, dqd, ddqd)
            want = _reference_torque(exact, c, dc, cd, dcd, ddcd)
            scale = np.abs(want).max()
            for ctl in (exact, default):  # theta < 1.5 here: eps changes nothing to 1e-7
                got = ctl.torque(q, dq, qd, dqd, ddqd)
                np.testing.assert_allclose(got, want, atol=1e-7 * scale)
            got = exact.torque_curvature(c, dc, cd, dcd, ddcd)
            np.testing.assert_allclose(got, want, atol=1e-11 * scale)
            s = arm.with_coordinates("theta_xy").evaluate(c, dc)
            u = s.B @ ddcd + s.C @ dcd + s.G + exact.feedback(c, dc, cd, dcd)
            np.testing.assert_allclose(exact.solve_actuation(c, u), want, atol=1e-11 * scale)


def test_controller_regularises_near_pi_and_checks_its_arguments() -> None:
    """Past ``theta = pi - 4 eps`` the compiled ``A^-1`` is the regularised one of the
    docstring (bounded where the exact inverse blows up); bad arguments raise a PccPinError."""
    arm = load_arm("katzschmann2019", coordinates="theta_xy")
    ctl = PccController(arm)
    c = np.tile([math.pi - 1e-6, 0.0], 3)
    z = np.zeros(6)
    got = ctl.torque_curvature(c, z, c, z, np.ones(6))
    want = _reference_torque(ctl, c, z, c, z, np.ones(6), eps=ctl.eps)
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert np.abs(got).max() < 1e3
    with pytest.raises(NonFiniteError, match="q must be finite"):
        ctl.torque(np.full(6, np.nan), z, z, z, z)
    with pytest.raises(NonFiniteError, match="ddq_des must be finite"):
        ctl.torque(z, z, z, z, np.array([0, 0, np.inf, 0, 0, 0.0]))
    with pytest.raises(ShapeError):
        ctl.torque(np.zeros(5), z, z, z, z)
    np.testing.assert_array_equal(ctl.torque(z.tolist(), z, z, z, z), ctl.torque(z, z, z, z, z))


def test_finiteness_is_tested_entry_by_entry() -> None:
    """Huge finite inputs are finite (a sum, ``1e308 + 1e308``, would overflow to inf):
    ``A^-1 u`` at straight in theta_xy is ``(-u_y, u_x)`` per segment, exactly."""
    arm = load_arm("katzschmann2019", coordinates="theta_xy")
    u = np.full(arm.nq, 1e308)
    got = arm.evaluate(np.zeros(arm.nq)).solve_actuation(u)
    np.testing.assert_array_equal(got, np.tile([-1e308, 1e308], arm.n_segments))
    with pytest.raises(NonFiniteError, match="u must be finite"):
        arm.evaluate(np.zeros(arm.nq)).solve_actuation(np.r_[u[:-1], np.nan])


def _reference_estimate(frames: list[np.ndarray], lengths: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates and twists from the relative rotations (``pin.Quaternion``) and, with
    ``lengths``, each ``delta_L`` from the chord ``|t| = (L + delta_L) sinc(theta/2)``."""
    c, psi = [], []
    for i, (A, B) in enumerate(zip(frames[:-1], frames[1:])):
        R = A[:3, :3].T @ B[:3, :3]
        d = R[:, 2]
        s = math.hypot(d[0], d[1])
        theta = math.atan2(s, d[2])
        f = theta / s if s > 1e-12 else 1.0
        c += [f * d[0], f * d[1]]
        if lengths is not None:
            chord = np.linalg.norm(B[:3, 3] - A[:3, 3])
            c.append(chord / np.sinc(0.5 * theta / math.pi) - lengths[i])
        x, y, z, w = pin.Quaternion(R).coeffs()
        psi.append((2 * math.atan2(z, w) + math.pi) % (2 * math.pi) - math.pi)
    return np.array(c), np.array(psi)


def _frames(k: int, w: np.ndarray, v: np.ndarray, lengths: np.ndarray) -> list[np.ndarray]:
    """World frames whose relative rotations are ``exp(w_i + 0.01 k v_i)`` (any angle below
    pi, twist included: both branches of the quaternion's extraction) and offsets (a chord
    growing with ``k``)."""
    T = [np.eye(4)]
    for i in range(len(w)):
        step = np.eye(4)
        step[:3, :3] = pin.exp3(w[i] + 0.01 * k * v[i])
        step[:3, 3] = [0.01 * i, -0.02, lengths[i] * (0.9 + 1e-3 * k)]
        T.append(T[-1] @ step)
    return T


@pytest.mark.parametrize("extensible", [False, True])
@pytest.mark.parametrize("coordinates", CHARTS)
@pytest.mark.parametrize("cutoff", [None, 40.0])
def test_estimator_reads_frames_as_the_reference(coordinates: str, cutoff: float | None,
                                                 extensible: bool) -> None:
    """Relative rotations up to 2.5 rad, twisted, one passing through straight: ``c`` (and
    the elongations), the twist, the tip, the (filtered) differences and the chart's names
    nearest the last estimate equal the reference's; a repeated time changes no rate."""
    n = 4
    lengths = np.array([0.25, 0.2, 0.3, 0.15])
    chart = chart_for(coordinates, n, extensible)
    # the end rotations' reading (eqs. 19-20): these frames are no arc chain
    # (tests/test_estimation_positions.py reads the segment ends)
    est = ConfigurationEstimator(n, coordinates, cutoff_hz=cutoff,
                                 lengths=lengths if extensible else None, positions=False)
    m = est.layout.nq
    rng = np.random.default_rng(3)
    w = rng.uniform(-1.0, 1.0, (4, 3)) * [[1.0], [1.6], [1.6], [0.0]]
    v = rng.uniform(-1.0, 1.0, (4, 3))
    w[1], v[1] = [2.3, 0.3, 0.5], [0.2, 0.1, 0.0]  # bent by 2.4 rad: trace R < 0
    v[3] = [0.5, -0.5, 0.3]  # segment 4 passes through straight at k = 0
    x_prev = t_prev = q_prev = None
    dx = np.zeros(m + 3)
    branches = set()
    for k in range(-60, 60):
        frames = _frames(k, w, v, lengths)
        t = 1e-3 * (k - (k % 9 == 0))  # every ninth frame repeats a time
        r = est.estimate(t, frames)
        c, psi = _reference_estimate(frames, lengths if extensible else None)
        x = np.concatenate([c, frames[-1][:3, 3]])
        if t_prev is not None and t > t_prev:
            raw = (x - x_prev) / (t - t_prev)
            a = 1.0 if cutoff is None else (t - t_prev) / (t - t_prev + 1 / (2 * math.pi
                                                                               * cutoff))
            dx = raw if cutoff is None else dx + a * (raw - dx)
        x_prev, t_prev = x, t
        q_ref, dq_ref = chart.from_curvature(c, dx[:m], previous=q_prev)
        q_prev = q_ref
        np.testing.assert_allclose(r.c, c, atol=1e-14)
        np.testing.assert_allclose(r.twist, psi, atol=1e-12)
        np.testing.assert_allclose(r.tip, x[m:], atol=0)
        np.testing.assert_allclose(r.dc, dx[:m], atol=1e-9)
        np.testing.assert_allclose(r.tip_velocity, dx[m:], atol=1e-9)
        np.testing.assert_allclose(r.q, q_ref, atol=1e-12)
        np.testing.assert_allclose(r.dq, dq_ref, atol=1e-9 * (1 + np.abs(dq_ref).max()))
        assert r.c is est.c and np.array_equal(r.q, est.q)  # q: a copy the estimator keeps
        assert not np.shares_memory(r.q, est.q)
        for A, B in zip(frames[:-1], frames[1:]):
            branches.add(bool(np.trace(A[:3, :3].T @ B[:3, :3]) > 0))
    q, dq = est.update(t + 1e-3, frames)  # update: copies of the estimate
    assert not np.shares_memory(q, est.q) and np.array_equal(q, est.q)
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
    big = np.array(frames)
    big[1, :3, 3] = 1e308  # finite (a sum of the entries would overflow)
    est.update(2e-3, big)


def _reference_clamp(c: np.ndarray, theta_max: float, rates: list[np.ndarray], d: int,
                     elongation: np.ndarray | None) -> None:
    """``clamp_curvature`` as its docstring says, segment by segment, in place."""
    for i in range(c.size // d):
        a = d * i
        if elongation is not None and abs(c[a + 2]) > elongation[i]:
            c[a + 2] = math.copysign(elongation[i], c[a + 2])
            for r in rates:
                if r[a + 2] * c[a + 2] > 0.0:
                    r[a + 2] = 0.0
        th = math.hypot(c[a], c[a + 1])
        if th >= theta_max:
            e = c[a: a + 2] / th
            c[a: a + 2] = theta_max * e
            for r in rates:
                out = r[a: a + 2] @ e
                if out > 0.0:
                    r[a: a + 2] -= out * e


def _reference_clik(ik: TipIK, c: np.ndarray, dc: np.ndarray, q_prev: np.ndarray, dt: float,
                    tip: np.ndarray, p_d: np.ndarray, dp_d: np.ndarray, ddp_d: np.ndarray,
                    vel: np.ndarray | None) -> tuple[np.ndarray, ...]:
    """Eq. (21) of ``ik``'s module docstring in numpy: ``J`` and ``dJ/dt dc`` from the theta_xy
    arm's ``tip_kinematics``, ``J^+`` by a dense solve in ``y = S^-1 c``, semi-implicit Euler,
    the clamp, the chart's names nearest ``q_prev``. Returns ``(q, dq, ddq, c, dc, ddc)``."""
    arm = ik.arm
    J, bias = arm.with_coordinates("theta_xy").tip_kinematics(c, dc)
    v = J @ dc if vel is None else vel
    a = ddp_d + ik.kd * (dp_d - v) + ik.kp * (p_d - tip) - bias
    S = arm.layout.join(np.ones(2 * arm.n_segments), arm.lengths)
    Js = J * S
    Jp = Js.T @ np.linalg.inv(Js @ Js.T + ik.pinv_damping ** 2 * np.eye(3))
    z = (-ik.null_damping * dc - ik.rest_stiffness * (c - ik.c_rest)) / S
    ddc = S * (Jp @ a + z - Jp @ (Js @ z))
    dc = dc + dt * ddc
    c = c + dt * dc
    _reference_clamp(c, ik.theta_max, [dc, ddc], arm.layout.per_segment,
                     ik.max_elongation * arm.lengths if arm.extensible else None)
    q, dq, ddq = arm.chart.from_curvature(c, dc, ddc, previous=q_prev)
    return q, dq, ddq, c, dc, ddc


@pytest.mark.parametrize("extensible", [False, True])
@pytest.mark.parametrize("coordinates", CHARTS)
@pytest.mark.parametrize("measured_velocity", [False, True])
def test_ik_step_is_the_numpy_formula(coordinates: str, measured_velocity: bool,
                                      extensible: bool) -> None:
    """The compiled CLIK step equals :func:`_reference_clik` on a noisy tip along a lemniscate
    scaled to a random arm (partly out of reach), the curvature limit (and the elongation
    limit) in play."""
    rng = np.random.default_rng(5 + 2 * extensible + measured_velocity)
    arm = random_arm(rng, coordinates, extensible)
    ik = TipIK(arm, theta_max=0.4, max_elongation=0.05)
    q0 = arm.chart.from_curvature(random_state(rng, arm, 0.5))
    ik.reset(q0)
    scale = 1.3 * float(arm.lengths.sum())  # partly beyond the rest length: stretches
    clamped = stretched = 0
    for k in range(300):
        p, dp, ddp = (scale * x for x in lemniscate(0.01 * k))
        tip = p + rng.normal(0.0, 0.02 * scale, 3)
        vel = rng.normal(0.0, 0.1 * scale, 3) if measured_velocity else None
        want = _reference_clik(ik, ik.c.copy(), ik.dc.copy(), ik.q.copy(), 1e-3, tip, p, dp,
                               ddp, vel)
        got = ik.step(1e-3, tip, p, dp, ddp, vel)
        for g, w in zip(got, want):
            np.testing.assert_allclose(g, w, atol=1e-10 * (1 + np.abs(w).max()))
        clamped += int(np.isclose(np.hypot(*arm.layout.pairs(ik.c).T), 0.4).any())
        if extensible:
            stretched += int(np.isclose(np.abs(arm.layout.elongation(ik.c)),
                                        0.05 * arm.lengths).any())
    assert clamped > 0 and (stretched > 0 or not extensible)
    with pytest.raises(ShapeError, match="tip must have shape"):
        ik.update(1e-3, np.zeros(2), p, dp, ddp)
    with pytest.raises(NonFiniteError, match="p_d must be finite"):
        ik.update(1e-3, tip, np.array([0.0, np.nan, 0.0]), dp, ddp)
    with pytest.raises(NonFiniteError, match="reset"):
        ik.c = np.full(arm.nq, np.nan)
        ik.update(1e-3, tip, p, dp, ddp)
    with pytest.raises(ShapeError, match="reset"):
        ik.c = np.zeros(arm.nq - 1)
    strided = np.eye(4)[:3, 3]  # a frame's column: converted, same result
    a, b = TipIK(arm), TipIK(arm)
    np.testing.assert_array_equal(a.update(1e-3, strided, p, dp, ddp)[2],
                                  b.update(1e-3, strided.copy(), p, dp, ddp)[2])


def test_the_control_stages_leave_the_arms_states_valid() -> None:
    """The workspace's Pinocchio passes on the arm's ``Data`` are noted: a state whose ``B``
    was computed before an IK step and a controller call (joint Jacobians at other
    configurations) still gives its own ``J`` and tip, not the last pass's."""
    arm = load_arm("katzschmann2019", coordinates="theta_xy")
    rng = np.random.default_rng(11)
    q = rng.uniform(-1.0, 1.0, arm.nq)
    s = arm.evaluate(q)
    assert s.B.shape == (arm.nq, arm.nq)  # computeJointJacobians at q: J, tip read off it next
    ik, ctl = TipIK(arm), PccController(arm)
    ik.reset(rng.uniform(-1.0, 1.0, arm.nq))
    ik.step(1e-3, np.zeros(3), *(np.full(3, 0.1) for _ in range(3)))
    ctl.torque_curvature(*(rng.uniform(-1.0, 1.0, arm.nq) for _ in range(5)))
    fresh = arm.evaluate(q)
    np.testing.assert_array_equal(s.J, fresh.J)
    np.testing.assert_array_equal(s.tip, fresh.tip)


def test_the_packed_constants_follow_the_attributes() -> None:
    """The IK's and the controller's constants live in one array each (the compiled steps'
    ``K`` and ``L``): setting a gain, the damping, the limit or the rest posture after
    construction steps exactly as building with it (and a bad value is refused by name)."""
    rng = np.random.default_rng(23)
    arm = random_arm(rng, "phi_theta", False)
    q = arm.chart.from_curvature(random_state(rng, arm, 0.5))
    tip, p = arm.tip(q), arm.tip(q) + 0.05
    rest = arm.chart.from_curvature(random_state(rng, arm, 0.3))
    kw = dict(kp=50.0, kd=9.0, pinv_damping=0.05, null_damping=2.0, rest_stiffness=3.0,
              theta_max=0.7)
    built, later = TipIK(arm, **kw, rest=rest), TipIK(arm)
    for k, v in kw.items():
        setattr(later, k, v)
        assert getattr(later, k) == v
    later.c_rest = built.c_rest.copy()
    for ik in (built, later):
        ik.reset(q)
    for _ in range(5):
        for g, w in zip(later.step(1e-3, tip, p, np.zeros(3), np.zeros(3)),
                        built.step(1e-3, tip, p, np.zeros(3), np.zeros(3))):
            np.testing.assert_array_equal(g, w)
    kp, kd = rng.uniform(0.5, 2.0, arm.nq), rng.uniform(0.01, 0.1, arm.nq)
    ctl, ctl2 = (PccController(arm, kp, kd, feedback="paper", check=False),
                 PccController(arm, feedback="paper", check=False))
    ctl2.kp, ctl2.kd = kp, kd.tolist()
    state = [rng.uniform(-1.0, 1.0, arm.nq) for _ in range(5)]
    np.testing.assert_array_equal(ctl2.torque(*state), ctl.torque(*state))
    np.testing.assert_allclose(ctl2.torque(*state), _reference_torque(
        ctl2, *arm.chart.to_curvature(state[0], state[1]),
        *arm.chart.to_curvature(state[2], state[3], state[4]), ctl2.eps), rtol=1e-9,
        atol=1e-12)
    with pytest.raises(ShapeError, match="kp"):
        ctl2.kp = np.zeros(arm.nq + 1)
    # the packers' offsets are the compiled readers' (kernels.control)
    assert (workspace.LAW_HEAD, workspace.CLIK_HEAD) == (kcontrol.LAW_HEAD, kcontrol.CLIK_HEAD)


def test_no_moment_on_the_twist_from_any_solve() -> None:
    """The chambers apply no moment about a segment's axis: ``A(q) tau = u`` solved for a
    twisting arm (``ArmState.solve_actuation`` and eq. 17's compiled step alike) has zero psi
    entries and solves the bending rows (``A``'s pair blocks, a dense solve here)."""
    rng = np.random.default_rng(31)
    for coordinates in CHARTS:
        arm = SoftArm(3, rng.uniform(0.1, 0.3, 3), 0.1, 1.0, 0.05, coordinates=coordinates,
                      twist=True)
        lay = arm.layout
        q = arm.chart.from_curvature(lay.join(rng.uniform(-1.0, 1.0, 6), rng.uniform(-1, 1, 3)))
        u = rng.normal(size=arm.nq)
        s = arm.evaluate(q)
        tau = s.solve_actuation(u)
        np.testing.assert_array_equal(tau[lay.twist_index], 0.0)
        pairs = np.delete(np.arange(arm.nq), lay.twist_index)
        A = s.A[np.ix_(pairs, pairs)]
        np.testing.assert_allclose(A @ tau[pairs], u[pairs], atol=1e-12)
        ctl = PccController(arm, feedback="paper", check=False)
        out = ctl.torque(*(arm.chart.from_curvature(lay.join(rng.uniform(-1, 1, 6),
                                                             rng.uniform(-1, 1, 3)))
                           for _ in range(2)), *(rng.normal(size=arm.nq) for _ in range(3)))
        np.testing.assert_array_equal(out[lay.twist_index], 0.0)
        assert np.all(out[pairs] != 0.0)
