"""The estimator's reading of bends from the measured segment ends (``positions=True``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pcc_pin import SoftArm
from pcc_pin.control.estimation import ConfigurationEstimator
from pcc_pin.errors import NonFiniteError, ParameterError
from pcc_pin.sim import DiscretizedArm


def _rz(a: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return T


@pytest.mark.parametrize("coordinates", ["theta_xy", "phi_theta"])
def test_both_readings_agree_on_pcc_frames(coordinates: str) -> None:
    """On an exact PCC body the chords give the rotations' bends (and the rates of both agree)."""
    rng = np.random.default_rng([20, 3])
    for _ in range(4):
        n = int(rng.integers(1, 7))
        arm = SoftArm(n, rng.uniform(0.05, 0.4, n), 0.1, 1.0, 0.1, coordinates=coordinates)
        xy = arm.with_coordinates("theta_xy")
        a = ConfigurationEstimator.for_arm(arm)
        b = ConfigurationEstimator.for_arm(arm, positions=False)
        assert a.positions and not b.positions
        for k in range(3):
            c = rng.uniform(-1.2, 1.2, 2 * n)
            ea, eb = a.estimate(0.01 * k, xy.frames(c)), b.estimate(0.01 * k, xy.frames(c))
            np.testing.assert_allclose(ea.c, c, atol=1e-12)
            np.testing.assert_allclose(ea.dc, eb.dc, atol=1e-9)
            np.testing.assert_allclose(ea.twist, 0.0, atol=1e-12)


def test_extensible_segments_read_from_positions() -> None:
    arm = SoftArm(3, 0.2, 0.1, 1.0, 0.1, extensible=True, coordinates="theta_xy")
    q = np.array([0.3, -0.2, 0.01, -0.5, 0.4, -0.02, 0.1, 0.9, 0.015])
    est = ConfigurationEstimator.for_arm(arm)
    np.testing.assert_allclose(est.estimate(0.0, arm.frames(q)).c, q, atol=1e-12)


def test_twisted_frames_keep_the_bends_and_report_the_twist() -> None:
    """Turning each ``S_i`` about its own z by ``psi_i`` moves no segment end: the positions
    reading keeps the bends, and the twist of segment i is ``psi_i - psi_{i-1}`` (a swing
    conjugated by turns about z: ``Rz(-a) R_swing(w) Rz(b) = R_swing(Rz(-a) w) Rz(b - a)``);
    the rotations' reading turns the bends by ``-psi_{i-1}``."""
    arm = SoftArm(4, 0.2, 0.1, 1.0, 0.1, coordinates="theta_xy")
    c = np.array([0.4, 0.1, -0.3, 0.5, 0.2, -0.6, 0.05, 0.3])
    psi = np.array([0.0, 0.3, -0.4, 0.7, 0.2])  # S_0 (the base) not turned
    F = [T @ _rz(p) for T, p in zip(arm.frames(c), psi)]
    e = ConfigurationEstimator.for_arm(arm).estimate(0.0, F)
    np.testing.assert_allclose(e.c, c, atol=1e-12)
    np.testing.assert_allclose(e.twist, np.diff(psi), atol=1e-12)
    r = ConfigurationEstimator.for_arm(arm, positions=False).estimate(0.0, F)
    assert np.abs(r.c - c).max() > 0.1
    assert np.array_equal(e.twist, r.twist)  # one twist reading, whatever reads the bends


def test_link_chain_arcs_have_the_bodys_chords() -> None:
    """On a link chain bent unevenly, the arcs read from the positions have chords parallel to
    the chain's (cross product ~0), and their tip is nearer the chain's than that of the arcs
    read from the end rotations."""
    rng = np.random.default_rng([20, 4])
    plant = DiscretizedArm(n_segments=3, length=0.25, links_per_segment=6)
    # curvature growing along each segment (as gravity bends a hanging one): 2 angles a link
    ramp = np.repeat(np.linspace(0.2, 1.8, 6), 2)
    plant.set_state(np.concatenate([ramp * rng.uniform(-0.08, 0.08, 12) for _ in range(3)]),
                    np.zeros(plant.nv))
    F = plant.frames()
    arm = SoftArm(3, 0.25, 0.25, 1.0, 0.1, base=plant.base, coordinates="theta_xy")
    c = ConfigurationEstimator.for_arm(arm).estimate(0.0, F).c
    c_rot = ConfigurationEstimator.for_arm(arm, positions=False).estimate(0.0, F).c
    G = arm.frames(c)
    for i in range(1, 4):
        u, v = F[i][:3, 3] - F[i - 1][:3, 3], G[i][:3, 3] - G[i - 1][:3, 3]
        assert np.linalg.norm(np.cross(u, v)) <= 1e-12 * np.dot(u, v)
    tip = F[-1][:3, 3]
    e_pos = np.linalg.norm(G[-1][:3, 3] - tip)
    e_rot = np.linalg.norm(arm.frames(c_rot)[-1][:3, 3] - tip)
    assert e_pos < 0.5 * e_rot, (e_pos, e_rot)


def test_positions_refused_for_twist_and_nan_frames() -> None:
    with pytest.raises(ParameterError, match="positions"):
        ConfigurationEstimator(2, "theta_xy", twist=True, positions=True)
    arm = SoftArm(2, 0.2, 0.1, 1.0, 0.1)
    F = np.array(arm.frames(np.zeros(4)))
    F[2, 0, 3] = np.nan
    with pytest.raises(NonFiniteError):
        ConfigurationEstimator.for_arm(arm).estimate(0.0, F)
    F = np.array(arm.frames(np.zeros(4)))
    F[1, 0, 1] = np.inf  # a rotation past R_0: read by the twists only, refused all the same
    est = ConfigurationEstimator.for_arm(arm)
    assert est.positions
    with pytest.raises(NonFiniteError, match="frames"):
        est.estimate(0.0, F)
    assert est.q is None  # nothing taken from the refused frames
