"""Twisting segments (``SoftArm(..., twist=True)``): a passive ``psi`` per segment.

The reference is written here, without the augmented robot: each segment's arc from the
closed forms (eqs. 1-5) in the curvature vector, then ``Rz(psi)`` at its end; the point
masses at the arcs' centres of mass, the polar inertia ``J_i`` of the end cross-section about
its own axis (kinetic energy ``J_i omega_z^2 / 2``, ``omega_z`` the body z component of
``S_i``'s angular velocity, read off ``R^T dR``); everything by complex steps (exact to
rounding), the Coriolis forces by central differences of that ``B``. Arms, states and twists
are drawn at random; twists reach +-3 rad.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import cdiff, rel

from pcc_pin import SoftArm
from pcc_pin.errors import ParameterError
from pcc_pin.model.backbone import backbone_points
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import PCCPlant

RNG = np.random.default_rng(2026_12_24)
CHARTS = ("phi_theta", "theta_xy")
STEP = 1e-30  # complex step


def _s(t2):
    """``(sin t / t, (1 - cos t)/t^2, (t - sin t)/t^3)`` of ``t^2`` (complex-step safe)."""
    t = np.sqrt(t2)
    return np.sin(t) / t, (1 - np.cos(t)) / t2, (t - np.sin(t)) / (t * t2)


def segment(tx, ty, L, psi):
    """``(T_arc Rz(psi), centre of mass)`` of one segment in its base frame (eqs. 1-5)."""
    a, c, g = _s(tx * tx + ty * ty)
    W = np.array([[0, 0, tx], [0, 0, ty], [-tx, -ty, 0]], dtype=complex)  # [w], w = (-ty, tx, 0)
    T = np.eye(4, dtype=complex)
    T[:3, :3] = np.eye(3) + a * W + c * W @ W
    T[:3, 3] = L * np.array([tx * c, ty * c, a])
    Z = np.eye(4, dtype=complex)
    Z[:2, :2] = [[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]]
    return T @ Z, L * np.array([tx * g, ty * g, c])


class TwistLagrangian:
    """Point masses on the arcs' centres of mass, a tip payload, and the end cross-sections'
    polar inertias (module docstring); ``q`` per segment ``(pair, [delta_L,] psi)``."""

    def __init__(self, arm: SoftArm):
        self.L, self.mu, self.J = arm.lengths, arm.masses, arm.polar_inertias
        self.base, self.g, self.mp = arm.base, arm.gravity_vector, arm.payload
        self.xy, self.d, self.ext = arm.coordinates == "theta_xy", arm.layout.per_segment, \
            arm.extensible

    def frames_and_points(self, q):
        frames, pts = [self.base.astype(complex)], []
        for i, L in enumerate(self.L):
            a, b = q[self.d * i], q[self.d * i + 1]
            tx, ty = (a, b) if self.xy else (b * np.cos(a), b * np.sin(a))
            T, com = segment(tx, ty, L + (q[self.d * i + 2] if self.ext else 0), q[self.d * i
                                                                                  + self.d - 1])
            pts.append(frames[-1][:3, :3] @ com + frames[-1][:3, 3])
            frames.append(frames[-1] @ T)
        if self.mp:
            pts.append(frames[-1][:3, 3])
        return frames, np.array(pts)

    def _steps(self, q):
        q = np.asarray(q, float)
        for k in range(q.size):
            e = np.zeros(q.size, complex)
            e[k] = STEP * 1j
            yield self.frames_and_points(q + e)

    def B(self, q):
        masses = np.append(self.mu, self.mp) if self.mp else self.mu
        frames = [np.real(F) for F in self.frames_and_points(q)[0]]
        cols = list(self._steps(q))
        Jp = np.stack([c[1].imag / STEP for c in cols], axis=-1)  # (points, 3, nq)
        out = sum(m * Jk.T @ Jk for m, Jk in zip(masses, Jp))
        for i, Ji in enumerate(self.J):
            R = frames[i + 1][:3, :3]
            a = np.array([(R.T @ (c[0][i + 1][:3, :3].imag / STEP))[1, 0] for c in cols])
            out = out + Ji * np.outer(a, a)
        return out

    def G(self, q):
        masses = np.append(self.mu, self.mp) if self.mp else self.mu
        return np.array([-(masses[:, None] * c[1].imag / STEP @ self.g).sum()
                         for c in self._steps(q)])

    def C_dq(self, q, dq, h=1e-5):
        dB = (self.B(q + h * dq) - self.B(q - h * dq)) / (2 * h)
        grad = np.array([dq @ (self.B(q + h * e) - self.B(q - h * e)) @ dq / (2 * h)
                         for e in np.eye(q.size)])
        return dB @ dq - 0.5 * grad


def random_arm(coordinates, extensible=False, n=None):
    n = int(RNG.integers(2, 5)) if n is None else n
    L = RNG.uniform(0.08, 0.3, n)
    mu = RNG.uniform(0.05, 0.3, n)
    r = RNG.uniform(0.05, 0.15) * L
    return SoftArm(n, L, mu, RNG.uniform(0.3, 3, n), RNG.uniform(0.01, 0.3, n),
                   coordinates=coordinates, base=hanging_base() if RNG.random() < 0.5 else None,
                   twist=True, torsional_stiffness=RNG.uniform(0.2, 2, n),
                   torsional_damping=RNG.uniform(0.01, 0.2, n),
                   polar_inertia=0.5 * mu * r ** 2 * RNG.uniform(0.5, 2, n),
                   payload=float(RNG.choice([0.0, 0.05])), extensible=extensible,
                   axial_stiffness=30.0 if extensible else 0.0)


def random_q(arm):
    q = np.empty(arm.nq)
    d = arm.layout.per_segment
    for i in range(arm.n_segments):
        th, ph = RNG.uniform(0.2, 2.5), RNG.uniform(-np.pi, np.pi)
        q[d * i: d * i + 2] = ((ph, th) if arm.coordinates == "phi_theta"
                               else (th * np.cos(ph), th * np.sin(ph)))
        if arm.extensible:
            q[d * i + 2] = RNG.uniform(-0.2, 0.3) * arm.lengths[i]
        q[d * i + d - 1] = RNG.uniform(-3, 3)
    return q


# -- the oracle ------------------------------------------------------------------------------
@pytest.mark.parametrize("coordinates", CHARTS)
@pytest.mark.parametrize("extensible", [False, True])
def test_frames_and_dynamics_match_the_twisting_lagrangian(coordinates, extensible):
    """Frames (``arm.frames``, the augmented robot's ``S_i``, the tip) to 1e-12; ``B``,
    ``G``, ID to 1e-8 of their scales; ID = ``B qdd + C qd + G`` to 1e-12."""
    arm = random_arm(coordinates, extensible)
    lag = TwistLagrangian(arm)
    q, dq, ddq = random_q(arm), RNG.normal(size=arm.nq), RNG.normal(size=arm.nq)
    ref = [np.real(F) for F in lag.frames_and_points(q)[0]]
    pin.framesForwardKinematics(arm.model, arm.data, arm.augmented_configuration(q))
    for i, (T, R) in enumerate(zip(arm.frames(q), ref)):
        assert np.abs(T - R).max() < 1e-12
        assert np.abs(arm.data.oMf[arm.model.getFrameId(f"S{i}")].homogeneous - R).max() < 1e-12
    s = arm.evaluate(q, dq)
    assert np.abs(s.tip - ref[-1][:3, 3]).max() < 1e-12
    Bl, Gl = lag.B(q), lag.G(q)
    assert rel(s.B, Bl) < 1e-8 and rel(s.G, Gl) < 1e-8
    assert np.all(np.linalg.eigvalsh(s.B) > 0)
    tau = arm.inverse_dynamics(q, dq, ddq)
    assert rel(tau, s.B @ ddq + s.C @ dq + s.G) < 1e-12
    assert rel(tau, Bl @ ddq + lag.C_dq(q, dq) + Gl) < 1e-8


def test_polar_inertia_is_what_keeps_the_twist_regular():
    """``B``'s psi diagonal of the last segment is its polar inertia alone (nothing else
    turns about that axis), and a straight arm's twist rows are the sums of the downstream
    ``J`` (all axes aligned)."""
    arm = random_arm("theta_xy", n=3)
    q = random_q(arm)
    B = arm.mass_matrix(q)
    idx = arm.layout.twist_index
    assert B[idx[-1], idx[-1]] == pytest.approx(arm.polar_inertias[-1], rel=1e-12)
    B0 = arm.mass_matrix(np.zeros(arm.nq))
    J = arm.polar_inertias
    expect = np.array([[J[max(a, b):].sum() for b in range(3)] for a in range(3)])
    np.testing.assert_allclose(B0[np.ix_(idx, idx)], expect, rtol=1e-12, atol=0)


# -- impedance and actuation -----------------------------------------------------------------
@pytest.mark.parametrize("coordinates", CHARTS)
def test_torsional_rows_and_the_moments_work_on_psi(coordinates):
    """``K``, ``D`` carry ``kt``, ``bt`` on psi; ``A``'s psi column is zero and its rows are
    the virtual work of the moment ``(x, y)`` in ``S_{i-1}`` on the tip's rotation relative to
    the base (``omega_rel`` by complex steps of the reference frames)."""
    arm = random_arm(coordinates)
    lag = TwistLagrangian(arm)
    q = random_q(arm)
    d, idx = arm.layout.per_segment, arm.layout.twist_index
    np.testing.assert_array_equal(np.diag(arm.stiffness_matrix())[idx], arm.torsional_stiffnesses)
    np.testing.assert_array_equal(np.diag(arm.damping_matrix(q))[idx], arm.torsional_dampings)
    A = arm.actuation_matrix(q)
    assert not A[:, idx].any()
    u = RNG.normal(size=arm.nq)
    tau = arm.evaluate(q).solve_actuation(u)  # the pairs' rows solved, psi not actuated
    pairs = arm.layout.bend_index
    assert not tau[idx].any() and rel((A @ tau)[pairs], u[pairs]) < 1e-12
    for i in range(arm.n_segments):
        sl = slice(d * i, d * i + d)
        for k in range(d * i, d * i + d):
            e = np.zeros(arm.nq, complex)
            e[k] = STEP * 1j
            F = lag.frames_and_points(q + e)[0]
            rel_R = F[i][:3, :3].T @ F[i + 1][:3, :3]  # R_{i-1}^T R_i
            dR = rel_R.imag / STEP
            Rr = np.real(rel_R)
            W = dR @ Rr.T  # [omega_rel] in S_{i-1}
            assert np.allclose(A[k, sl][:2], [W[2, 1], W[0, 2]], atol=1e-12, rtol=0)


# -- derivatives -----------------------------------------------------------------------------
@pytest.mark.parametrize("coordinates", CHARTS)
def test_derivatives_against_central_differences(coordinates):
    arm = random_arm(coordinates, n=2)
    q, dq, ddq = random_q(arm), RNG.normal(size=arm.nq), RNG.normal(size=arm.nq)
    tau = RNG.normal(size=arm.nq)
    Dq, Dv, B = arm.inverse_dynamics_derivatives(q, dq, ddq)
    assert rel(Dq, cdiff(lambda x: arm.inverse_dynamics(x, dq, ddq), q)) < 1e-7
    assert rel(Dv, cdiff(lambda x: arm.inverse_dynamics(q, x, ddq), dq)) < 1e-7
    assert rel(B, arm.mass_matrix(q)) < 1e-14
    Fq, Fv, Ft = arm.forward_dynamics_derivatives(q, dq, tau)
    assert rel(Fq, cdiff(lambda x: arm.forward_dynamics(x, dq, tau), q, 1e-5)) < 1e-6
    assert rel(Fv, cdiff(lambda x: arm.forward_dynamics(q, x, tau), dq, 1e-5)) < 1e-6
    assert rel(Ft, cdiff(lambda x: arm.forward_dynamics(q, dq, x), tau, 1e-3)) < 1e-7
    assert rel(arm.actuation_derivative(q, tau),
               cdiff(lambda x: arm.actuation_matrix(x) @ tau, q)) < 1e-9
    Jm = arm.augmented_jacobian(q)
    ref = cdiff(lambda x: pin.difference(arm.model, arm.augmented_configuration(q),
                                         arm.augmented_configuration(x)), q)
    assert np.abs(Jm - ref).max() < 1e-9
    ref = cdiff(lambda x: arm.augmented_jacobian(x).ravel(), q) @ dq
    assert np.abs(arm.augmented_jacobian_dot(q, dq).ravel() - ref).max() < 1e-9


# -- the backbone ----------------------------------------------------------------------------
@pytest.mark.parametrize("coordinates", CHARTS)
def test_backbone_frames_twist_along_the_arc(coordinates):
    """Segment ends are the frames; a mid-segment section has turned by ``psi/2`` (its
    position unchanged by its own twist); the Jacobians are those of central differences."""
    arm = random_arm(coordinates, n=3)
    q = random_q(arm)
    seg, u = np.array([1, 2, 3, 2]), np.array([1.0, 1.0, 1.0, 0.5])
    pts = backbone_points(arm, q, seg, u)
    fr = arm.frames(q)
    for k in range(3):
        assert np.abs(pts.rotation[k] - fr[k + 1][:3, :3]).max() < 1e-12
        assert np.abs(pts.position[k] - fr[k + 1][:3, 3]).max() < 1e-12
    d = arm.layout.per_segment
    q0 = q.copy()
    q0[d + d - 1] = 0.0  # segment 2 untwisted: the same point, its section turned back
    p0 = backbone_points(arm, q0, seg[3:], u[3:])
    assert np.abs(p0.position - pts.position[3:]).max() < 1e-14
    c, s = np.cos(q[2 * d - 1] / 2), np.sin(q[2 * d - 1] / 2)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert np.abs(p0.rotation[0] @ Rz - pts.rotation[3]).max() < 1e-12
    ref = cdiff(lambda x: backbone_points(arm, x, seg, u).position.ravel(), q)
    assert np.abs(pts.linear.reshape(-1, arm.nq) - ref).max() < 1e-9


# -- the plant -------------------------------------------------------------------------------
@pytest.mark.parametrize("coordinates", CHARTS)
def test_passive_twisting_plant_conserves_energy_and_untwists(coordinates):
    """Undamped, gravity and springs (``kt psi^2 / 2`` among them) exchange energy with the
    kinetic energy (the polar inertias' too) to 1e-3 over 0.2 s of twisting swings, with
    ``reuse_derivatives`` too: a guard on ``REUSE_BELOW``, whose rule reuses nothing on these
    swings (every step's estimate is near the tolerance), where reusing the stale Coriolis
    derivatives up to the whole tolerance drifted by ~4e-2; damped, the hanging arm comes
    back straight and untwisted."""
    arm = SoftArm(2, 0.15, 0.1, 0.5, 0.0, coordinates=coordinates, base=hanging_base(),
                  twist=True, torsional_stiffness=0.3)
    q0 = (np.array([0.3, 0.6, 1.5, -0.4, 0.9, -2.0]) if coordinates == "phi_theta"
          else np.array([0.4, -0.2, 1.5, 0.3, 0.1, -2.0]))
    for reuse in (False, True):
        plant = PCCPlant(arm, reuse_derivatives=reuse)
        plant.set_state(q0, np.zeros(6))
        e0 = plant.energy()
        swing = 0.0
        for _ in range(200):
            plant.step(1e-3)
            swing = max(swing, abs(plant.q[5] - q0[5]))
        assert swing > 0.1 and abs(plant.energy() - e0) < 1e-3 * abs(e0)
    damped = PCCPlant(arm.replace(damping=0.05, torsional_damping=0.02))
    damped.set_state(plant.q, plant.v)
    for _ in range(4000):
        damped.step(1e-3)
    assert np.abs(arm.layout.twists(damped.q)).max() < 1e-4
    assert np.abs(np.linalg.norm(arm.layout.pairs(arm.chart.to_curvature(damped.q)),
                                 axis=-1)).max() < 1e-4


# -- identification --------------------------------------------------------------------------
def test_torsion_identified_from_the_twist_under_bending_steps():
    """On twisting PCC plants (random arms, hanging or upright, both coordinate sets) the
    twist rows of the integrated least squares recover ``kt``, ``bt`` and their 95 %
    intervals cover the truth. The intervals include the plant's own integration error (the
    experiment again at a 16th of its step): without it they missed by up to 2.9x, a bias
    that shrinks with the plant's step (not with the sampling: the regression rows are
    exact)."""
    from pcc_pin.identification import identify_torsion

    for draw in range(3):
        n = int(RNG.integers(2, 5))
        L, mu = RNG.uniform(0.08, 0.3, n), RNG.uniform(0.05, 0.3, n)
        beyond = 9.81 * np.cumsum(mu[::-1])[::-1] * np.cumsum(L[::-1])[::-1]  # [N m]
        kt, bt = RNG.uniform(0.2, 2.0, n), RNG.uniform(0.01, 0.2, n)
        truth = SoftArm(n, L, mu, RNG.uniform(1.0, 3.0, n) * beyond, RNG.uniform(0.01, 0.3, n),
                        coordinates=CHARTS[draw % 2], twist=True, torsional_stiffness=kt,
                        torsional_damping=bt, polar_inertia=0.5 * mu * (0.1 * L) ** 2,
                        base=hanging_base() if RNG.random() < 0.5 else None)
        plant = PCCPlant(truth)
        fit = identify_torsion(plant, truth.replace(torsional_stiffness=0.0,
                                                    torsional_damping=0.0))
        assert plant.max_step == 1e-3  # restored after the refined run
        for est, ref, ci in ((fit.kt, kt, fit.kt_ci), (fit.bt, bt, fit.bt_ci)):
            assert np.all((ci > 0) & (ci < 5e-2 * ref)), (draw, ci / ref)  # <= 2.1 % in 27 draws
            assert np.all(np.abs(est - ref) < ci), (draw, np.abs(est - ref) / ci)
        np.testing.assert_allclose(fit.arm.torsional_stiffnesses, fit.kt)
    with pytest.raises(Exception, match="twist=True"):
        identify_torsion(PCCPlant(truth), truth.replace(twist=False))


# -- bad input -------------------------------------------------------------------------------
def test_torsion_needs_twist_and_names_its_unit():
    with pytest.raises(ParameterError, match="need twist=True"):
        SoftArm(2, 0.1, 0.1, torsional_stiffness=1.0)
    with pytest.raises(ParameterError, match=r"polar_inertia \[kg m\^2\]"):
        SoftArm(2, 0.1, 0.1, twist=True, polar_inertia=-1.0)
    with pytest.raises(ParameterError, match="twist must be True or False"):
        SoftArm(2, 0.1, 0.1, twist="yes")


# -- the estimator ---------------------------------------------------------------------------
@pytest.mark.parametrize("coordinates", CHARTS)
@pytest.mark.parametrize("extensible", [False, True])
def test_the_estimator_keeps_the_twist(coordinates, extensible):
    """From PCC-with-twist frames (the reference's), ``q`` to 1e-9 with twists in
    [-3, 3] rad; then a run whose twist winds through +-10 rad (no wrap at pi) and whose rate
    is the twist's."""
    from pcc_pin.control.estimation import ConfigurationEstimator, estimate_configuration

    arm = random_arm(coordinates, extensible)
    lag = TwistLagrangian(arm)
    for _ in range(5):
        q = random_q(arm)
        frames = [np.real(F) for F in lag.frames_and_points(q)[0]]
        est = ConfigurationEstimator.for_arm(arm)
        assert np.abs(est.update(0.0, frames)[0] - q).max() < 1e-9
        assert np.abs(estimate_configuration(
            frames, coordinates, lengths=arm.lengths if extensible else None, twist=True)
            - q).max() < 1e-9
    q0, idx = random_q(arm), arm.layout.twist_index
    turns = RNG.choice([-1.0, 1.0], arm.n_segments) * RNG.uniform(6, 10, arm.n_segments)
    est, dt = ConfigurationEstimator.for_arm(arm), 1e-3
    for k in range(101):
        q = q0.copy()
        q[idx] = q0[idx] + turns * k / 100
        frames = [np.real(F) for F in lag.frames_and_points(q)[0]]
        qe, dqe = est.update(k * dt, frames)
        assert np.abs(qe - q).max() < 1e-9
        if k:
            assert np.abs(dqe[idx] - turns / 100 / dt).max() < 1e-5
    assert np.all(np.abs(est.twist - q0[idx]) > 6 - 1e-9)  # wound by more than 2 pi, kept


# -- the controller --------------------------------------------------------------------------
def test_the_twist_controller_uses_the_twisted_arm_s_dynamics():
    """``A_pp tau = FF_twist + K c_d + D cd_d + Kp e + Kd e' (+ Kw e + Dw e')`` with the
    feed-forward assembled here from ``ArmState``'s ``B``, ``C``, ``G`` (psi_d = psi,
    psi_d' = psi', psi_d'' = 0): with (17) alone this is the bending arm's command with its
    feed-forward swapped for the twisted one; with the modal law, ``(Kw, Dw)`` are
    :func:`modal_gains` of the twisting arm's pair block of ``B`` (not the bending arm's, which
    differs by 0.4 % here). psi's entries of ``tau_a`` are zero."""
    from pcc_pin.control.feedback import modal_gains
    from pcc_pin.control.twist import TwistController

    arm = random_arm("theta_xy", n=3)
    lay = arm.layout
    p = lay.bend_index
    c, dc = random_q(arm), 0.3 * RNG.normal(size=arm.nq)
    c[lay.twist_index] *= 0.3
    cd, dcd, ddcd = (lay.bending(random_q(arm)), 0.3 * RNG.normal(size=6),
                     RNG.normal(size=6))

    def coriolis(model, q, u, w):  # C(q, u) w in the Christoffel (polarised) form
        return sum(sg * model.evaluate(q, v).C @ v for sg, v in ((1, (u + w) / 2),
                                                                   (-1, (u - w) / 2)))

    s = arm.evaluate(c, dc)
    ff_t = (s.B @ lay.join(ddcd) + coriolis(arm, c, dc, lay.join(dcd, twist=lay.twists(dc)))
            + s.G)[p]
    bend = arm.replace(twist=False)
    sb = bend.evaluate(lay.bending(c), lay.bending(dc))
    ff_b = sb.B @ ddcd + coriolis(bend, lay.bending(c), lay.bending(dc), dcd) + sb.G
    App = s.A[np.ix_(p, p)]
    np.testing.assert_allclose(App, sb.A, rtol=0, atol=1e-15)
    e, de = cd - c[p], dcd - dc[p]
    for feedback in ("paper", "modal"):
        # the bend rate as measured (the model's own kinematics), stateless: called twice
        # bandwidth given: the default (the softest meeting the time constant) is 0 here
        ctl = TwistController(arm, material_twist=False, check=False, integral=False,
                              feedback=feedback, bandwidth=30.0)
        tau = ctl.torque_curvature(c, dc, lay.join(cd), lay.join(dcd), lay.join(ddcd))
        assert not tau[lay.twist_index].any()
        lhs = App @ tau[p]
        if feedback == "paper":
            tau_b = ctl.inner.torque_curvature(lay.bending(c), lay.bending(dc), cd, dcd, ddcd)
            assert rel(lhs, ff_t + App @ tau_b - ff_b) < 1e-10
            continue
        Kb, Db = bend.stiffness_matrix(), bend.damping_matrix(lay.bending(c))
        Kp, Kd = np.diag(ctl.kp), np.diag(ctl.kd)
        Kw, Dw = modal_gains(s.B[np.ix_(p, p)], Kb + Kp, Db + Kd, ctl.bandwidth, ctl.law.zeta)
        u = ff_t + Kb @ cd + Db @ dcd + (Kp + Kw) @ e + (Kd + Dw) @ de
        assert rel(lhs, u) < 1e-10
        Kw_b, Dw_b = modal_gains(np.array(sb.B), Kb + Kp, Db + Kd, ctl.bandwidth, ctl.law.zeta)
        law, law_b = Kw @ e + Dw @ de, Kw_b @ e + Dw_b @ de
        assert np.abs(law).max() > 1e-3 and rel(law_b, law) > 1e-4  # the pair block, not B_bend
    with pytest.raises(Exception, match="twist=True"):
        TwistController(bend)


def test_the_twist_controller_integrates_the_pairs_errors_as_the_bending_one():
    """With (17) alone and the integral action on, the twisting arm's controller keeps its own
    integral (sized for psi too): over ticks of a small steady error its pair entries follow
    the bending arm's ``PccController`` given the same bending state (``S = K + Kp`` in both),
    its psi entries stay 0 (``psi_d = psi``), and ``reset`` clears it."""
    from pcc_pin.control.controller import PccController
    from pcc_pin.control.twist import TwistController

    arm = random_arm("theta_xy", n=3)
    lay = arm.layout
    kw = dict(check=False, feedback="paper", integral=True, integral_time=0.2)
    ctl = TwistController(arm, material_twist=False, **kw)
    ref = PccController(arm.replace(twist=False), **kw)
    c = 0.3 * random_q(arm)
    cd = lay.bending(c) + 1e-3 * RNG.normal(size=6)
    zero = np.zeros(arm.nq)
    for _ in range(5):
        ctl.torque_curvature(c, zero, lay.join(cd), zero, zero)
        ref.torque_curvature(lay.bending(c), np.zeros(6), cd, np.zeros(6), np.zeros(6))
    d, d_ref = ctl.integral.d, ref.integral.d
    assert d.size == arm.nq and np.abs(d_ref).max() > 0
    assert rel(d[lay.bend_index], d_ref) < 1e-12 and not d[lay.twist_index].any()
    ctl.reset()
    assert ctl.integral.d is None
    assert TwistController(arm, check=False).integral is None  # off unless asked for
    assert ctl.inner.integral is None  # the bending controller builds none of its own


def test_the_twist_controller_s_gains_are_those_it_steps_with():
    """Gains written after construction (``kp``, ``kd``) read back as written and step as a
    controller built with them, bit for bit (the twisting law's own pairs, not only the
    bending controller's); a bad value is refused by name."""
    from pcc_pin.control.twist import TwistController
    from pcc_pin.errors import ShapeError

    arm = random_arm("theta_xy", n=2)
    kp, kd = RNG.uniform(0.5, 2.0, 4), RNG.uniform(0.01, 0.1, 4)
    kw = dict(check=False, feedback="modal", integral=True, integral_time=0.2, bandwidth=20.0)
    built, later = TwistController(arm, kp=kp, kd=kd, **kw), TwistController(arm, **kw)
    assert np.abs(later.kp - kp).max() > 0.1
    later.kp, later.kd = kp, kd
    np.testing.assert_array_equal(later.kp, kp)
    np.testing.assert_array_equal(later.kd, kd)
    state = [0.3 * random_q(arm), 0.3 * RNG.normal(size=arm.nq)] + [
        0.3 * RNG.normal(size=arm.nq) for _ in range(3)]
    for _ in range(3):
        np.testing.assert_array_equal(later.torque_curvature(*state),
                                      built.torque_curvature(*state))
    with pytest.raises(ShapeError, match="kd"):
        later.kd = np.zeros(arm.nq)


def test_the_material_bend_rate_removes_the_twist_s_share_on_discretized_arm():
    """``DiscretizedArm`` twisted at fixed bending joints (its twist joints sit between the
    bending ones, so the curvature turns with the material): the measured bend direction
    turns by about half the twist, and ``material_bend_rate`` of the measured rates (central
    differences of the estimates, written here) keeps at most a quarter of that turn's rate,
    on random bends of 0.3-1.5 rad in random directions. Without the correction it is the
    whole (ratio 1 by definition), and a correction of the wrong sign would leave ~2."""
    from pcc_pin.control.estimation import ConfigurationEstimator
    from pcc_pin.control.twist import material_bend_rate
    from pcc_pin.model.presets import load_arm
    from pcc_pin.sim import DiscretizedArm

    plant = DiscretizedArm(twist_stiffness=10.0)
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy").replace(
        twist=True, torsional_stiffness=1.0, torsional_damping=0.1)
    lay, n_links = arm.layout, plant.links_per_segment
    rng = np.random.default_rng(7)

    def estimate(joints):
        plant.reset()
        plant._q = joints  # a configuration, not a motion: frames only
        pin.forwardKinematics(plant.model, plant._data, joints)
        plant._kin_fresh = True
        return ConfigurationEstimator.for_arm(arm).estimate(0.0, plant.frames()).c

    for _ in range(3):
        joints = np.zeros(plant.nv)
        for i in range(arm.n_segments):
            theta, direction = rng.uniform(0.3, 1.5), rng.uniform(-np.pi, np.pi)
            joints[plant.x_joints[i]] = theta * np.cos(direction) / n_links
            joints[plant.y_joints[i]] = theta * np.sin(direction) / n_links
            joints[plant.z_joints[i]] = rng.uniform(-0.3, 0.3) / n_links
        rate = rng.normal(size=arm.n_segments)  # psi' per segment [rad/s]
        h = 1e-5
        step = np.zeros(plant.nv)
        for i in range(arm.n_segments):
            step[plant.z_joints[i]] = rate[i] / n_links
        c = estimate(joints)
        dc = (estimate(joints + h * step) - estimate(joints - h * step)) / (2 * h)
        assert rel(lay.twists(dc), rate) < 0.3  # the estimate sees the twist's rate
        kept = lay.bending(material_bend_rate(lay, c, dc))
        raw = lay.bending(dc)
        assert np.linalg.norm(kept) < 0.25 * np.linalg.norm(raw)


def test_the_loop_with_the_twist_model_on_a_twisting_plant(tmp_path):
    """The lemniscate on a PCC plant that twists (Sec. VI's arm, ``kt`` = 10/6 N m/rad per
    segment: ~35 deg of twist): the pipeline with the twisting model (the default
    ``TwistController``, the IK following the measured twist) stays bounded and tracks
    better than the same pipeline on the model without twist (1.9 mm against 2.7 mm RMS over
    [6, 7] s when measured). A short run: the 60 s sweep is ``scripts/twist_loop.py``."""
    from pcc_pin.control.closed_loop import run_closed_loop
    from pcc_pin.control.log import Log
    from pcc_pin.control.trajectories import lemniscate
    from pcc_pin.model.presets import load_arm

    nominal = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    arm = nominal.replace(twist=True, torsional_stiffness=10 / 6, torsional_damping=2.5 / 6,
                          polar_inertia=0.5 * nominal.masses * 0.02 ** 2)
    from pcc_pin.control.estimation import ConfigurationEstimator
    from pcc_pin.control.pipeline import ControlPipeline

    rms = {}
    for model in (arm, nominal):
        # the model without twist reads the end rotations: its default reading of the segment
        # ends tracks this plant within 0.89 mm (against 0.82 mm with the twist model)
        pipe = ControlPipeline(model, lemniscate, estimator=ConfigurationEstimator.for_arm(
            model, positions=False if not model.twist else None))
        log = run_closed_loop(PCCPlant(arm), model, lemniscate, 7.0, pipeline=pipe,
                              progress=False)
        e = log.tip_error[log.window(6.0)]
        rms[model.twist] = float(np.sqrt(np.mean(e ** 2)))
        if model.twist:
            assert np.degrees(np.abs(log.q[:, arm.layout.twist_index])).max() > 15
            back = Log.load(log.save(tmp_path / "run.npz"))  # psi is read back as psi
            assert back.layout == arm.layout and log.layout == arm.layout
    assert rms[True] < 3e-3 and rms[True] < 0.85 * rms[False]


def test_with_its_twist_model_the_loop_stays_bounded_where_without_it_diverges():
    """``DiscretizedArm(twist_stiffness=20)`` (the plant's own link chain, 3.3 N m/rad of
    torsion per segment in series: softer than the bending), its bending model identified from
    its steps, the lemniscate (22) at 1 kHz with (17) alone (``feedback="paper"``): the
    pipeline on that model with the plant's torsion added (``TwistController``) stays bounded
    for 30 s, the one on the model without twist diverges (at 11.7 s when measured; 4.2 mm
    RMS over [10, 60] s with the twist model). The divergence is the plant's, seen by its
    moments leaving ``max_moment``."""
    from pcc_pin.control.closed_loop import run_closed_loop
    from pcc_pin.control.controller import PccController
    from pcc_pin.control.pipeline import ControlPipeline
    from pcc_pin.control.trajectories import lemniscate
    from pcc_pin.control.twist import TwistController
    from pcc_pin.errors import DivergenceError
    from pcc_pin.identification import identify_from_steps
    from pcc_pin.model.presets import load_arm
    from pcc_pin.sim import DiscretizedArm

    plant = DiscretizedArm(twist_stiffness=20.0)
    arm = identify_from_steps(plant, load_arm("katzschmann2019-sim", coordinates="theta_xy"),
                              gain=1.0).arm
    links = plant.links_per_segment
    twisting = arm.replace(twist=True, torsional_stiffness=plant.twist_stiffness / links,
                           torsional_damping=plant.twist_damping / links,
                           polar_inertia=0.5 * plant.masses * plant.radius ** 2)

    from pcc_pin.control.estimation import ConfigurationEstimator

    def run(model, controller):
        plant.reset()
        # the model without twist reads the end rotations (with the default reading of the
        # segment ends it did not diverge within 30 s)
        pipe = ControlPipeline(model, lemniscate, controller=controller,
                               estimator=ConfigurationEstimator.for_arm(
                                   model, positions=False if not model.twist else None))
        return run_closed_loop(plant, model, lemniscate, 30.0, pipeline=pipe, progress=False)

    log = run(twisting, TwistController(twisting, feedback="paper"))
    e = log.tip_error[log.window(10.0)]
    assert np.isfinite(e).all() and float(np.sqrt(np.mean(e ** 2))) < 0.02  # 2 % of L
    assert np.abs(log.tau_a).max() < 20.0
    with pytest.raises(DivergenceError, match="max_moment"):
        run(arm, PccController(arm, feedback="paper"))
