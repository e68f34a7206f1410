"""The twist a held bend loads (``control.twist.twist_statics``): the torsional rows'
residual ``F`` under the moments that hold the bends, and its closed-form Jacobian ``S``.

Checked against what does not use ``S``: ``F`` against the rows written here, ``S`` against
their central differences; at the twist that zeroes ``F`` (Newton on those rows with a
central-difference Jacobian) the arm is at rest under those moments (the forward
dynamics of (16) is zero in every row, bends included), and ``dpsi_eq/dc_b = -S_ss^-1 S_sb``
matches the central differences of that equilibrium over the bends. Arms drawn at random,
hanging or upright.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_twist import random_arm

from pcc_pin.control.twist import twist_statics

RNG = np.random.default_rng(7411)


def hold(arm, c):
    """The moments that hold ``c``'s bends (the pairs' static rows), written here."""
    lay = arm.layout
    b = lay.bend_index
    A, K, G = arm.actuation_matrix(c), arm.stiffness_matrix(), arm.gravity(c)
    tau = np.zeros(arm.nq)
    tau[b] = np.linalg.solve(A[np.ix_(b, b)], G[b] + K[np.ix_(b, b)] @ c[b])
    return tau


def residual(arm, c):
    """psi's rows of ``K q + G - A tau`` at the hold (independent of ``twist_statics``)."""
    s = arm.layout.twist_index
    return (arm.stiffness_matrix() @ c + arm.gravity(c) - arm.actuation_matrix(c)
            @ hold(arm, c))[s]


def equilibrium(arm, c, h=1e-6):
    """``c`` with the twists that zero :func:`residual` (Newton, differences written here)."""
    s = arm.layout.twist_index
    c = c.copy()
    for _ in range(50):
        r = residual(arm, c)
        if np.abs(r).max() < 1e-13:
            break
        Jn = np.empty((s.size, s.size))
        for j, k in enumerate(s):
            e = np.zeros(arm.nq)
            e[k] = h
            Jn[:, j] = (residual(arm, c + e) - residual(arm, c - e)) / (2 * h)
        c[s] -= np.linalg.solve(Jn, r)
    return c


@pytest.mark.parametrize("draw", range(3))
def test_twist_statics_against_the_arm_at_rest_and_central_differences(draw):
    arm = random_arm("theta_xy")
    lay = arm.layout
    b, s = lay.bend_index, lay.twist_index
    c = np.zeros(arm.nq)
    th, ph = RNG.uniform(0.2, 1.0, arm.n_segments), RNG.uniform(-np.pi, np.pi, arm.n_segments)
    c[b] = np.column_stack([th * np.cos(ph), th * np.sin(ph)]).ravel()
    c[s] = RNG.uniform(-0.3, 0.3, arm.n_segments)
    F, S = twist_statics(arm, c)
    assert np.allclose(F, residual(arm, c), rtol=0, atol=1e-12 * (1 + np.abs(F).max()))
    h = 1e-6
    Sn = np.empty_like(S)
    for k in range(arm.nq):
        e = np.zeros(arm.nq)
        e[k] = h
        Sn[:, k] = (residual(arm, c + e) - residual(arm, c - e)) / (2 * h)
    assert np.abs(S - Sn).max() < 1e-7 * np.abs(S).max()

    eq = equilibrium(arm, c)
    assert np.abs(residual(arm, eq)).max() < 1e-12
    # at rest under the holding moments: no acceleration in any row
    qdd = arm.forward_dynamics(eq, np.zeros(arm.nq), hold(arm, eq))
    assert np.abs(qdd).max() < 1e-8
    F, S = twist_statics(arm, eq)
    Psi = -np.linalg.solve(S[:, s], S[:, b])  # the closed form of dpsi_eq/dc_b
    Pn = np.empty_like(Psi)
    for j, k in enumerate(b):
        e = np.zeros(arm.nq)
        e[k] = h
        Pn[:, j] = (equilibrium(arm, eq + e)[s] - equilibrium(arm, eq - e)[s]) / (2 * h)
    assert np.abs(Psi - Pn).max() < 1e-6 * (1 + np.abs(Psi).max())
