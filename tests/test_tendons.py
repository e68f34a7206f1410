"""Tendon routing: closed-form lengths and ``A(q)`` against the path length along the arcs
(quadrature) and its central differences; tensions, slack and the motor allocation."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cdiff, chain, rz

from pcc_pin.errors import ParameterError, ShapeError
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.tendons import TendonLayout, Transmission

SEEDS = (3, 17, 29)


def _random_setup(seed: int, coordinates: str = "phi_theta"):
    """An arm of 1-4 segments and 2-8 tendons drawn across realistic ranges, and a bent q."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 5))
    L = rng.uniform(0.05, 0.3, n)
    arm = SoftArm(n, L, rng.uniform(0.05, 0.3, n), coordinates=coordinates)
    m = int(rng.integers(2, 9))
    anchors = rng.integers(0, n, m)
    radii = rng.uniform(0.005, 0.03, (m, n))
    angles = rng.uniform(-180, 180, (m, n))
    layout = TendonLayout(n, anchors, radii, angles)
    phi = rng.uniform(-np.pi, np.pi, n)
    theta = rng.uniform(-1.5, 1.5, n) * np.minimum(1.0, L / 0.06)  # tendon radius < arc's
    q = np.column_stack([phi, theta]).ravel()
    if coordinates == "theta_xy":
        q = np.column_stack([theta * np.cos(phi), theta * np.sin(phi)]).ravel()
    return arm, layout, q, L


def _phi_theta(q: np.ndarray, coordinates: str) -> np.ndarray:
    if coordinates == "phi_theta":
        return q
    p = q.reshape(-1, 2)
    return np.column_stack([np.arctan2(p[:, 1], p[:, 0]), np.hypot(p[:, 0], p[:, 1])]).ravel()


def _arc_points(phi: float, theta: float, L: float, hole: np.ndarray, s: np.ndarray
                ) -> np.ndarray:
    """``hole`` (3,) of the cross-sections at arc fractions ``s`` (k,), in the segment's base
    frame: ``Rz(phi) Ry(s theta) Rz(-phi) hole`` plus the arc's point (eqs. 1-4)."""
    t = s * theta
    c, sn = np.cos(t), np.sin(t)
    h = rz(-phi) @ hole
    rot = np.stack([c * h[0] + sn * h[2], np.full_like(t, h[1]), -sn * h[0] + c * h[2]])
    rot = rz(phi) @ rot
    r = L / theta if theta != 0.0 else 0.0
    arc = (np.stack([np.cos(phi) * 2 * np.sin(t / 2) ** 2, np.sin(phi) * 2 * np.sin(t / 2) ** 2,
                     np.sin(t)]) * r if theta != 0.0 else np.outer([0.0, 0.0, L], s))
    return (rot + arc).T


def _path_lengths(layout: TendonLayout, q_pt: np.ndarray, L: np.ndarray,
                  N: int = 4000) -> np.ndarray:
    """Each tendon's length as the length of its path through the world: the point at
    ``r (cos g, sin g, 0)`` of every cross-section of every arc it crosses, polylines of ``N``
    and ``2N`` chords per segment, Richardson-extrapolated (error O(N^-4))."""
    frames = chain(q_pt, L, np.eye(4))

    def polyline(k: int) -> np.ndarray:
        s = np.linspace(0.0, 1.0, k + 1)
        out = np.zeros(layout.n_tendons)
        for j in range(layout.n_tendons):
            for i in range(layout.anchors[j] + 1):
                r, g = layout.radii[j, i], np.deg2rad(layout.angles_deg[j, i])
                hole = np.array([r * np.cos(g), r * np.sin(g), 0.0])
                pts = _arc_points(q_pt[2 * i], q_pt[2 * i + 1], L[i], hole, s)
                pts = pts @ frames[i][:3, :3].T + frames[i][:3, 3]
                out[j] += np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
        return out

    return (4.0 * polyline(2 * N) - polyline(N)) / 3.0


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_lengths_and_actuation_against_quadrature(seed: int, coordinates: str) -> None:
    arm, layout, q, L = _random_setup(seed, coordinates)
    lengths = _path_lengths(layout, _phi_theta(q, coordinates), L)
    assert np.abs(layout.lengths(arm, q) - lengths).max() < 1e-9
    # A_T = -(dl/dq)^T by fourth-order central differences of the quadrature lengths
    fd = cdiff(lambda x: _path_lengths(layout, _phi_theta(x, coordinates), L, 1000), q, 1e-3)
    assert np.abs(layout.actuation_matrix(arm, q) + fd.T).max() < 1e-9


def test_moments_do_the_tendons_work() -> None:
    """The segment moments act on the arm like the tensions: ``A(q) tau_a = -(dl/dq)^T f``,
    and the power of ``tau`` on a random velocity is ``-f . dl/dt`` (central differences)."""
    for seed in SEEDS:
        arm, layout, q, _ = _random_setup(seed, "theta_xy")
        rng = np.random.default_rng(seed + 100)
        f = rng.uniform(0, 20, layout.n_tendons)
        tau_a = layout.moments(arm, q, f)
        tau = arm.actuation_matrix(q) @ tau_a
        v = rng.normal(size=arm.nq)
        h = 1e-5
        dl = (layout.lengths(arm, q + h * v) - layout.lengths(arm, q - h * v)) / (2 * h)
        assert abs(tau @ v + f @ dl) < 1e-8 * max(1.0, np.abs(f).max())


def _antagonistic(n: int, radius: float = 0.02):
    """Two quadrature pairs per segment, each segment's set turned 30 deg (the ASL trunk)."""
    return TendonLayout.antagonistic(n, radius, 30.0 * np.arange(n)[:, None] + [0.0, 90.0])


def test_tensions_slack_and_pair_gain() -> None:
    arm = SoftArm(3, [0.1, 0.1, 0.11], 0.05, 0.5, coordinates="theta_xy")
    layout, pairs = _antagonistic(3)
    tr = Transmission(layout, pairs, pulley_radius=0.01, stiffness=2000.0, pretension=5.0)
    q = np.zeros(6)
    u = np.zeros(6)
    u[0] = 0.1  # winds tendon 0 by 1 mm: +2 N, tendon 1 unwinds: -2 N
    f = tr.tensions(arm, q, u)
    assert f[0] == pytest.approx(7.0) and f[1] == pytest.approx(3.0)
    u[0] = 1.0  # 10 mm: tendon 1 would be at -15 N: slack
    f = tr.tensions(arm, q, u)
    assert f[1] == 0.0 and f[0] == pytest.approx(25.0)
    assert np.all(tr.tensions(arm, np.full(6, 0.4), np.full(6, -2.0)) >= 0)


@pytest.mark.parametrize("seed", SEEDS)
def test_allocation_exact_within_limits_and_closest_outside(seed: int) -> None:
    rng = np.random.default_rng(seed)
    arm = SoftArm(3, rng.uniform(0.08, 0.12, 3), 0.05, 0.5, coordinates="theta_xy")
    layout, pairs = _antagonistic(3)
    tr = Transmission(layout, pairs, 0.01, rng.uniform(500, 5000), pretension=50.0,
                      limits=np.deg2rad([51, 81, 31, 81, 31, 51]))
    q = rng.uniform(-0.3, 0.3, 6)
    u_true = rng.uniform(-0.5, 0.5, 6) * tr.limits
    tau = tr.generalized_force(arm, q, u_true)
    got = tr.allocate(arm, q, tau)
    assert not got.saturated and np.abs(got.commands - u_true).max() < 1e-8
    far = tr.allocate(arm, q, 50 * tau)
    assert far.saturated and np.all(np.abs(far.commands) <= tr.limits)
    # no command within the limits comes closer (random candidates, and the true one)
    best = np.linalg.norm(far.error)
    cand = rng.uniform(-1, 1, (500, 6)) * tr.limits
    for u in cand:
        assert np.linalg.norm(50 * tau - tr.generalized_force(arm, q, u)) >= best - 1e-9


def test_allocation_least_effort_when_redundant() -> None:
    """One segment, three motors: the null space is one-dimensional; the answer is the
    minimum-norm motor vector (pseudo-inverse, written here) when within limits."""
    arm = SoftArm(1, 0.1, 0.05, 0.5, coordinates="theta_xy")
    layout = TendonLayout(1, [0, 0, 0], 0.015, [0.0, 120.0, 240.0])
    tr = Transmission(layout, [(0, None), (1, None), (2, None)], 0.01, 1000.0,
                      pretension=30.0, limits=2.0)
    q = np.array([0.1, -0.05])
    tau = np.array([0.05, -0.02])
    A = layout.actuation_matrix(arm, q)
    M = A @ (1000.0 * tr.winding())
    t0 = tr.generalized_force(arm, q, np.zeros(3))
    expect = np.linalg.pinv(M) @ (tau - t0)
    got = tr.allocate(arm, q, tau)
    assert np.abs(got.commands - expect).max() < 1e-7 and not got.saturated


def test_bad_input() -> None:
    with pytest.raises(ParameterError, match="anchors"):
        TendonLayout(2, [0, 2], 0.01, 0.0)
    with pytest.raises(ParameterError, match="radii"):
        TendonLayout(2, [0, 1], [0.01, -0.01], 0.0)
    with pytest.raises(ShapeError, match="angles_deg"):
        TendonLayout(2, [0, 1], 0.01, np.zeros((3, 2)))
    with pytest.raises(ShapeError, match=r"first_angles_deg must have shape \(2, 2\)"):
        TendonLayout.antagonistic(2, 0.01, np.zeros(4))
    layout = TendonLayout(2, [0, 1], 0.01, 0.0)
    with pytest.raises(ParameterError, match="pairs"):
        Transmission(layout, [(0, 0)], 0.01, 100.0)
    with pytest.raises(ParameterError, match="stiffness"):
        Transmission(layout, [(0, 1)], 0.01, -1.0)


@pytest.mark.parametrize("seed", SEEDS)
def test_tension_allocation(seed: int) -> None:
    """Torque-controlled tendons: the request when reachable, tensions within bounds, and no
    tensions giving the same force with less effort (an independent trust-region solve)."""
    from scipy.optimize import LinearConstraint, minimize

    rng = np.random.default_rng(seed)
    arm = SoftArm(3, rng.uniform(0.08, 0.12, 3), 0.05, 0.5, coordinates="theta_xy")
    layout, _ = _antagonistic(3, radius=rng.uniform(0.01, 0.03))
    q = rng.uniform(-0.4, 0.4, 6)
    f_true = rng.uniform(0, 30, layout.n_tendons)
    tau = layout.actuation_matrix(arm, q) @ f_true
    got = layout.allocate(arm, q, tau, 0.0, 40.0)
    assert not got.saturated and np.abs(got.achieved - tau).max() < 1e-9
    assert np.all(got.commands >= 0) and np.all(got.commands <= 40.0)
    A = layout.actuation_matrix(arm, q)
    ref = minimize(lambda f: 0.5 * f @ f, f_true, jac=lambda f: f, method="trust-constr",
                   constraints=[LinearConstraint(A, tau, tau)],
                   bounds=[(0.0, 40.0)] * layout.n_tendons,
                   options={"gtol": 1e-12, "xtol": 1e-12, "maxiter": 5000})
    assert got.commands @ got.commands <= ref.x @ ref.x + 1e-6
    far = layout.allocate(arm, q, 1e3 * tau, 0.0, 40.0)
    assert far.saturated and np.all((far.commands >= 0) & (far.commands <= 40.0))
    for f in rng.uniform(0, 40, (300, layout.n_tendons)):
        assert np.linalg.norm(1e3 * tau - A @ f) >= np.linalg.norm(far.error) - 1e-9
    with pytest.raises(ParameterError, match="f_min"):
        layout.allocate(arm, q, tau, 5.0, 1.0)
