"""Analytic derivatives of the dynamics against central differences computed here.

The references difference :meth:`SoftArm.inverse_dynamics` / :meth:`SoftArm.forward_dynamics`
(themselves checked against a point-mass Lagrangian in ``test_dynamics.py`` and
``test_theta_xy.py``) with the fourth-order formula
``f' ~ (8 (f(x+h) - f(x-h)) - (f(x+2h) - f(x-2h))) / (12 h)``: ``h = 1e-4`` in ``q``
(truncation ~h^4, rounding ~eps/h); in ``qd`` and ``tau``, in which ID and FD are quadratic /
linear, the formula is exact for any ``h``, so a large one leaves rounding only.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cdiff, rel

from pcc_pin import SoftArm
from pcc_pin.model import kernels
from pcc_pin.model.presets import hanging_base

RNG = np.random.default_rng(12)



def make_arm(coordinates: str, n: int = 3) -> SoftArm:
    return SoftArm(n, [0.1 + 0.01 * i for i in range(n)], [0.1 + 0.02 * i for i in range(n)],
                   [0.6 + 0.1 * i for i in range(n)], [0.03 + 0.01 * i for i in range(n)],
                   base=hanging_base(), coordinates=coordinates)


def configurations(coordinates: str, n: int = 3) -> dict[str, np.ndarray]:
    """Random, on both sides of the series thresholds, strongly bent, and (theta_xy)
    straight and nearly straight segments."""
    m = 2 * n
    out = {"random": RNG.uniform(-1.2, 1.2, m)}
    d = np.array([np.cos(0.3), np.sin(0.3)])
    if coordinates == "theta_xy":
        T = kernels.XY_BELOW
        q = RNG.uniform(-1.2, 1.2, m)
        q[0:2] = 0.0
        q[2:4] = 1e-7 * RNG.standard_normal(2)
        out["straight"] = q
        out["all straight"] = np.zeros(m)
        out["thresholds"] = np.concatenate([(T - 1e-3) * d, (T + 1e-3) * d, 1.0 * d])
        out["bent 2.8"] = np.tile(2.8 * d, n)
    else:
        T = kernels.PT_BELOW
        q = RNG.uniform(-1.2, 1.2, m)
        q[1], q[3], q[5] = T - 1e-3, -(T + 1e-3), 0.3
        out["thresholds"] = q
        out["bent 2.8"] = np.tile([0.3, 2.8], n)
    return out


CASES = [(c, name) for c in ("phi_theta", "theta_xy") for name in configurations(c)]


@pytest.mark.parametrize("coordinates, name", CASES)
def test_inverse_dynamics_derivatives(coordinates, name):
    arm = make_arm(coordinates)
    q = configurations(coordinates)[name]
    dq, ddq = RNG.uniform(-1, 1, arm.nq), RNG.uniform(-1, 1, arm.nq)
    Dq, Dv, B = arm.inverse_dynamics_derivatives(q, dq, ddq)
    assert all(np.all(np.isfinite(x)) for x in (Dq, Dv, B))
    assert rel(Dq, cdiff(lambda x: arm.inverse_dynamics(x, dq, ddq), q)) < 1e-9
    assert rel(Dv, cdiff(lambda x: arm.inverse_dynamics(q, x, ddq), dq, 0.1)) < 1e-10
    assert rel(B, arm.mass_matrix(q)) < 1e-13
    assert rel(B, cdiff(lambda x: arm.inverse_dynamics(q, dq, x), ddq, 0.1)) < 1e-10


@pytest.mark.parametrize("coordinates, name", CASES)
def test_forward_dynamics_derivatives(coordinates, name):
    """``B``'s conditioning (~1e5-1e7 here) amplifies the rounding of the differenced FD: the
    q-derivative is checked to 1e-6, where the analytic one sits at the bottom of the
    reference's truncation/rounding V (h-sweep in the research notes)."""
    arm = make_arm(coordinates)
    q = configurations(coordinates)[name]
    dq, tau = RNG.uniform(-1, 1, arm.nq), RNG.uniform(-0.2, 0.2, arm.nq)
    fq, fv, ft = arm.forward_dynamics_derivatives(q, dq, tau)
    assert all(np.all(np.isfinite(x)) for x in (fq, fv, ft))
    assert rel(fq, cdiff(lambda x: arm.forward_dynamics(x, dq, tau), q)) < 1e-6
    assert rel(fv, cdiff(lambda x: arm.forward_dynamics(q, x, tau), dq, 0.1)) < 1e-9
    assert rel(ft, cdiff(lambda x: arm.forward_dynamics(q, dq, x), tau, 0.1)) < 1e-9


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_actuation_and_damping_derivatives(coordinates):
    arm = make_arm(coordinates)
    for q in configurations(coordinates).values():
        tau, dq = RNG.uniform(-1, 1, arm.nq), RNG.uniform(-1, 1, arm.nq)
        dA = arm.actuation_derivative(q, tau)
        ref = cdiff(lambda x, t=tau: arm.actuation_matrix(x) @ t, q)
        assert np.abs(dA - ref).max() < 1e-10 * max(1.0, np.abs(ref).max())
        dD = arm.damping_derivative(q, dq)
        ref = cdiff(lambda x, w=dq: arm.damping_matrix(x) @ w, q)
        assert np.abs(dD - ref).max() < 1e-10 * max(1.0, np.abs(ref).max())
    if coordinates == "theta_xy":
        assert not arm.damping_derivative(q, dq).any()  # D is constant


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_implicit_step_dynamics_and_derivatives(coordinates):
    """``ArmState.forward_dynamics(tau, h)`` solves the backward-Euler residual
    ``ID(q, v, a) + F a + K (q + h v+) + D v+ = A tau`` (``v+ = v + h a``; written here with
    the arm's own matrices) and its derivatives match differences of it."""
    arm = make_arm(coordinates)
    h = 0.02
    q, v, tau = (RNG.uniform(-1, 1, arm.nq) for _ in range(3))

    def step_a(x, y, t):
        return arm.evaluate(x, y).forward_dynamics(t, h)

    a = step_a(q, v, tau)
    s = arm.evaluate(q, v)
    floor = arm.chart.inertia_floor(arm.masses, arm.lengths)
    vp = v + h * a
    res = (arm.inverse_dynamics(q, v, a) + floor * a + arm.stiffness_matrix() @ (q + h * vp)
           + arm.damping_matrix(q) @ vp - arm.actuation_matrix(q) @ tau)
    assert np.abs(res).max() < 1e-10 * np.abs(arm.actuation_matrix(q) @ tau).max()
    fq, fv, ft = s.forward_dynamics_derivatives(tau, h)
    assert rel(fq, cdiff(lambda x: step_a(x, v, tau), q)) < 1e-7
    assert rel(fv, cdiff(lambda x: step_a(q, x, tau), v, 0.1)) < 1e-9
    assert rel(ft, cdiff(lambda x: step_a(q, v, x), tau, 0.1)) < 1e-9
    # h = 0 is the plain forward dynamics, on the state and on the arm alike
    for got, want in zip(s.forward_dynamics_derivatives(tau),
                         arm.forward_dynamics_derivatives(q, v, tau)):
        assert np.array_equal(got, want)


def test_finite_when_every_segment_is_straight():
    arm = make_arm("theta_xy", 4)
    z = np.zeros(arm.nq)
    for out in (arm.inverse_dynamics_derivatives(z, z, z),
                arm.forward_dynamics_derivatives(z, RNG.normal(size=arm.nq), z)):
        assert all(np.all(np.isfinite(x)) for x in out)


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_long_arm_derivatives(coordinates):
    """n = 8 (the block-sparse assembly over more than a few segments)."""
    arm = make_arm(coordinates, 8)
    q, dq, ddq = (RNG.uniform(-0.8, 0.8, arm.nq) for _ in range(3))
    Dq, Dv, _ = arm.inverse_dynamics_derivatives(q, dq, ddq)
    assert rel(Dq, cdiff(lambda x: arm.inverse_dynamics(x, dq, ddq), q)) < 1e-9
    assert rel(Dv, cdiff(lambda x: arm.inverse_dynamics(q, x, ddq), dq, 0.1)) < 1e-10
