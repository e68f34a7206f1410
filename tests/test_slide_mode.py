"""The slide's tangential damping (control.slide_mode): its generalised force against the tip's
acceleration, the force law's normal row and its power, with the inertia, the Jacobian (by
central differences of the tip) and the generalised inverses (the stiffness-weighted one and a
random SPD weight's) written out here."""

from __future__ import annotations

import numpy as np

from pcc_pin.control.slide_mode import slide_damping
from pcc_pin.studies.grids import ArmRanges, random_arm


def _case(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(B, J, Kinv, n)`` at a random bent posture of a random arm: ``J`` by central
    differences of the model's tip, ``B`` the model's, a random unit normal."""
    rng = np.random.default_rng(seed)
    arm = random_arm(rng, ArmRanges(segments=(3, 5))).build(coordinates="theta_xy")
    c = rng.uniform(-0.6, 0.6, arm.nq)
    h = 1e-6
    J = np.column_stack([(arm.tip(c + h * e) - arm.tip(c - h * e)) / (2 * h)
                         for e in np.eye(arm.nq)])
    n = rng.normal(size=3)
    return (arm.evaluate(c).B, J, np.linalg.inv(arm.stiffness_matrix()),
            n / np.linalg.norm(n))


def test_slide_damping_spares_the_tip_and_the_normal_row_and_dissipates() -> None:
    """On three random arms, for a random slip and a unit rate: ``u_s`` gives the tip no
    acceleration from rest (``J B^-1 u_s`` against the tip acceleration the same size of
    generalised force gives along ``J^T``), leaves the force law's normal row
    ``r = K^-1 J^T (J K^-1 J^T)^-1 n`` untouched, and on the posture rate ``R a`` (``R`` the
    stiffness-weighted inverse, ``a`` the slip's tangential part) its power is the closed form
    ``-(a^T Gamma a - (n^T Gamma a)^2 / (n^T Gamma n)) < 0``, ``Gamma = R^T (B - J^T (J B^-1
    J^T)^-1 J) R``; a normal slip gives nothing, and the force is linear in the rate."""
    for seed in (1798180339, 1798165029, 1798155996):
        B, J, Kinv, n = _case(seed)
        Binv = np.linalg.inv(B)
        R = Kinv @ J.T @ np.linalg.inv(J @ Kinv @ J.T)
        slip = np.random.default_rng(seed + 1).normal(size=3) * 1e-2
        u = slide_damping(B, J, Kinv, n, slip, 1.0)
        assert np.linalg.norm(u) > 0.0
        tip_acc = J @ Binv @ u
        # the tip's acceleration under a tip force of the same generalised size along n
        reference = np.linalg.norm(J @ Binv @ J.T @ n) * np.linalg.norm(u) / np.linalg.norm(J.T @ n)
        assert np.linalg.norm(tip_acc) < 1e-8 * reference
        assert abs((R @ n) @ u) < 1e-9 * np.linalg.norm(R @ n) * np.linalg.norm(u)
        a = slip - (n @ slip) * n
        Gam = R.T @ (B - J.T @ np.linalg.inv(J @ Binv @ J.T) @ J) @ R
        power = float(u @ (R @ a))
        closed = -(a @ Gam @ a - (n @ Gam @ a) ** 2 / (n @ Gam @ n))
        assert closed < 0.0
        assert abs(power - closed) < 1e-6 * abs(closed)
        assert np.allclose(slide_damping(B, J, Kinv, n, 0.3 * n, 1.0), 0.0)
        assert np.allclose(slide_damping(B, J, Kinv, n, slip, 157.0), 157.0 * u)
        # another weight (a random SPD one): the row it makes is untouched as well
        G = np.random.default_rng(seed + 2).normal(size=B.shape)
        Winv = np.linalg.inv(G @ G.T + np.eye(len(B)))
        u_w = slide_damping(B, J, Winv, n, slip, 1.0)
        r_w = Winv @ J.T @ np.linalg.solve(J @ Winv @ J.T, n)
        assert abs(r_w @ u_w) < 1e-9 * np.linalg.norm(r_w) * np.linalg.norm(u_w)
        scale = reference * np.linalg.norm(u_w) / np.linalg.norm(u)
        assert np.linalg.norm(J @ Binv @ u_w) < 1e-8 * scale
