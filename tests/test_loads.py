"""External loads: world wrenches at the frames S_i (tip_force at S_n) and the tip payload.

References: the virtual work of the wrench on the arcs of conftest (positions and rotations
of ``S_i`` differenced centrally), the tip Jacobian, central differences of the dynamics.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import arc_transform, cdiff, rel, segment_names

from pcc_pin import SoftArm
from pcc_pin.errors import ParameterError, ShapeError
from pcc_pin.model.presets import hanging_base

RNG = np.random.default_rng(1313)
LENGTHS = [0.1, 0.12, 0.09]
MASSES = [0.15, 0.1, 0.05]
ARMS = [("phi_theta", False), ("theta_xy", False), ("phi_theta", True), ("theta_xy", True)]


def make_arm(coordinates, extensible, payload=0.0):
    kw = dict(axial_stiffness=30.0, axial_damping=0.3) if extensible else {}
    return SoftArm(3, LENGTHS, MASSES, 0.6, 0.03, base=hanging_base(), coordinates=coordinates,
                   extensible=extensible, payload=payload, **kw)


def random_q(arm):
    d = arm.layout.per_segment
    q = np.empty(arm.nq)
    for i in range(3):
        th, ph = RNG.uniform(0.2, 2.0), RNG.uniform(-np.pi, np.pi)
        q[d * i: d * i + 2] = (ph, th) if arm.coordinates == "phi_theta" else \
            (th * np.cos(ph), th * np.sin(ph))
        if d == 3:
            q[d * i + 2] = RNG.uniform(-0.2, 0.3) * LENGTHS[i]
    return q


def frames(q, arm):
    out = [hanging_base()]
    for (phi, th, dl), L in zip(segment_names(q, arm.coordinates, arm.extensible), LENGTHS):
        out.append(out[-1] @ arc_transform(phi, th, L + dl))
    return out


def virtual_work(arm, q, i, w, h=1e-6):
    """``Q_k = f . dp_i/dq_k + m . omega_k``, ``[omega_k] = dR_i/dq_k R_i^T``, differenced."""
    R = frames(q, arm)[i][:3, :3]
    Q = np.empty(q.size)
    for k in range(q.size):
        e = np.zeros(q.size)
        e[k] = h
        Tp, Tm = frames(q + e, arm)[i], frames(q - e, arm)[i]
        dp = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        Om = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ R.T
        Q[k] = w[:3] @ dp + w[3:] @ np.array([Om[2, 1], Om[0, 2], Om[1, 0]])
    return Q


@pytest.mark.parametrize("coordinates, extensible", ARMS)
def test_tip_force_gives_id_minus_jt_f_and_wrenches_their_virtual_work(coordinates, extensible):
    arm = make_arm(coordinates, extensible)
    q = random_q(arm)
    dq, ddq = RNG.normal(size=arm.nq), RNG.normal(size=arm.nq)
    f = np.array([0.3, -0.2, 0.5])
    J = arm.tip_jacobian(q)
    assert np.abs(J.T @ f - virtual_work(arm, q, 3, np.r_[f, 0, 0, 0])).max() < 1e-8
    tau = arm.inverse_dynamics(q, dq, ddq)
    np.testing.assert_allclose(arm.inverse_dynamics(q, dq, ddq, tip_force=f), tau - J.T @ f,
                               rtol=0, atol=1e-13)
    w1, w2 = RNG.normal(size=6), RNG.normal(size=6)
    Q = arm.external_force(q, wrenches={1: w1, 2: w2})
    ref = virtual_work(arm, q, 1, w1) + virtual_work(arm, q, 2, w2)
    assert np.abs(Q - ref).max() < 1e-8 * np.abs(ref).max()
    np.testing.assert_allclose(
        arm.inverse_dynamics(q, dq, ddq, tip_force=f, wrenches={1: w1, 2: w2}),
        tau - J.T @ f - Q, rtol=0, atol=1e-13)
    # the forward dynamics inverts it
    tau_a = RNG.normal(size=arm.nq)
    s = arm.evaluate(q, dq)
    qdd = arm.forward_dynamics(q, dq, tau_a, tip_force=f, wrenches={2: w2})
    lhs = arm.inverse_dynamics(q, dq, qdd, tip_force=f, wrenches={2: w2}) + s.K @ q + s.D @ dq
    assert np.abs(lhs - s.A @ tau_a).max() < 1e-9 * np.abs(s.A @ tau_a).max()


def test_a_payload_at_rest_weighs_like_its_tip_force():
    for coordinates, extensible in ARMS:
        bare, loaded = make_arm(coordinates, extensible), make_arm(coordinates, extensible, 0.08)
        q, zero = random_q(bare), np.zeros(bare.nq)
        weight = 0.08 * bare.gravity_vector
        np.testing.assert_allclose(loaded.inverse_dynamics(q, zero, zero),
                                   bare.inverse_dynamics(q, zero, zero, tip_force=weight),
                                   rtol=1e-12, atol=1e-14)
        dq = RNG.normal(size=bare.nq)  # moving, it has inertia as well
        assert np.abs(loaded.inverse_dynamics(q, dq, zero)
                      - bare.inverse_dynamics(q, dq, zero, tip_force=weight)).max() > 1e-4



@pytest.mark.parametrize("coordinates, extensible", ARMS)
def test_derivatives_with_loads(coordinates, extensible):
    arm = make_arm(coordinates, extensible, payload=0.03)
    q = random_q(arm)
    dq, ddq, tau = (0.5 * RNG.normal(size=arm.nq) for _ in range(3))
    loads = dict(tip_force=np.array([0.2, 0.4, -0.3]), wrenches={1: RNG.normal(size=6)})
    Dq, Dv, B = arm.inverse_dynamics_derivatives(q, dq, ddq, **loads)
    assert rel(Dq, cdiff(lambda x: arm.inverse_dynamics(x, dq, ddq, **loads), q, 1e-4)) < 1e-7
    assert rel(Dv, arm.inverse_dynamics_derivatives(q, dq, ddq)[1]) < 1e-15  # no qd in Q
    Fq, Fv, Ft = arm.forward_dynamics_derivatives(q, dq, tau, **loads)
    ref = cdiff(lambda x: arm.forward_dynamics(x, dq, tau, **loads), q, 1e-4)
    assert rel(Fq, ref) < 1e-6
    assert rel(Fv, cdiff(lambda x: arm.forward_dynamics(q, x, tau, **loads), dq, 0.1)) < 1e-8
    assert rel(Ft, arm.forward_dynamics_derivatives(q, dq, tau)[2]) < 1e-13


def test_bad_loads_name_the_argument_and_the_unit():
    arm = make_arm("theta_xy", False)
    q = np.zeros(6)
    with pytest.raises(ShapeError, match=r"tip_force \(world force at S_n \[N\]\) must have "
                                         r"shape \(3,\)"):
        arm.inverse_dynamics(q, q, q, tip_force=[1.0, 2.0])
    with pytest.raises(ParameterError, match="S_0 is the fixed base"):
        arm.forward_dynamics(q, q, q, wrenches={0: np.zeros(6)})
    with pytest.raises(ParameterError, match=r"frame index 4 is not one of S_1 .. S_3"):
        arm.external_force(q, wrenches={4: np.zeros(6)})
    with pytest.raises(ShapeError, match=r"wrenches\[2\] \(force \[N\], moment \[N m\]"):
        arm.external_force(q, wrenches={2: np.zeros(3)})
    with pytest.raises(ShapeError, match="must be a mapping"):
        arm.external_force(q, wrenches=[np.zeros(6)])
