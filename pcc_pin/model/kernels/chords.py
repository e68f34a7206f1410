"""Compiled reading of a body's segment ends as arcs (``ConfigurationEstimator(...,
positions=True)``, :mod:`pcc_pin.control.estimation`).

An arc of curvature vector ``c = theta (cos a, sin a)`` from a frame ``R`` has its end at
``R L/theta ((1 - cos theta) (cos a, sin a), sin theta)``: the chord leaves the frame's z
axis by ``theta / 2`` in the bending plane. So the bend is read from the measured end
``p_i`` seen from the arc chain's own frame at the measured ``p_{i-1}``,
``r = R_{i-1}^T (p_i - p_{i-1})``::

    theta_i = 2 atan2(|r_xy|, r_z),     c_i = theta_i r_xy / |r_xy|,
    R_i = R_{i-1} exp([w_i]),           w_i = (-c_iy, c_ix, 0)

(``R_0`` the base's rotation). Each arc's chord is then parallel to the body's, whatever the
body's end rotations (a link chain's shape off the arcs, its twist): the arcs' segment ends
sit on the body's up to the chords' lengths. On an exact PCC body this is its own reading.
"""

from __future__ import annotations

import math

from .common import _T, _V, NONFINITE, _sig, entry, status
from .estimate import _frames_finite


@entry(_sig(_T, _T, _V))
def e_chord_frames(F, out, psi):
    """``out``: the frames ``F`` (n+1, 4, 4) with each ``S_i``'s rotation replaced by the arc
    chain's ``R_i`` (module docstring; the origins kept); ``psi`` (n,): each measured segment's
    twist about its axis, ``2 atan2(q_z, q_w)`` of ``R^i_{i-1}``'s quaternion [rad] (what the
    arcs leave out). 0, or the status of ``F`` (slot 0) not finite (nothing written)."""
    if not _frames_finite(F):
        return status(0, NONFINITE)
    n = F.shape[0] - 1
    out[:] = F
    R = F[0, :3, :3].copy()
    for i in range(1, n + 1):
        d0 = F[i, 0, 3] - F[i - 1, 0, 3]
        d1 = F[i, 1, 3] - F[i - 1, 1, 3]
        d2 = F[i, 2, 3] - F[i - 1, 2, 3]
        r0 = R[0, 0] * d0 + R[1, 0] * d1 + R[2, 0] * d2
        r1 = R[0, 1] * d0 + R[1, 1] * d1 + R[2, 1] * d2
        r2 = R[0, 2] * d0 + R[1, 2] * d1 + R[2, 2] * d2
        rho = math.sqrt(r0 * r0 + r1 * r1)
        if rho > 0.0:
            th = 2.0 * math.atan2(rho, r2)
            ax, ay = -r1 / rho, r0 / rho
            s, v = math.sin(th), 1.0 - math.cos(th)
            # exp([w]) about (ax, ay, 0) by th (Rodrigues)
            E00, E01, E02 = 1.0 - v * ay * ay, v * ax * ay, s * ay
            E10, E11, E12 = v * ax * ay, 1.0 - v * ax * ax, -s * ax
            E20, E21, E22 = -s * ay, s * ax, 1.0 - v
            for a in range(3):
                x, y, z = R[a, 0], R[a, 1], R[a, 2]
                R[a, 0] = x * E00 + y * E10 + z * E20
                R[a, 1] = x * E01 + y * E11 + z * E21
                R[a, 2] = x * E02 + y * E12 + z * E22
        out[i, :3, :3] = R
        # the measured relative rotation M = R^i_{i-1}: q_w and q_z of its quaternion are
        # (1 + tr M) and (M_10 - M_01) up to a common positive factor
        tr, qz = 0.0, 0.0
        for k in range(3):
            tr += F[i - 1, k, 0] * F[i, k, 0] + F[i - 1, k, 1] * F[i, k, 1] \
                + F[i - 1, k, 2] * F[i, k, 2]
            qz += F[i - 1, k, 1] * F[i, k, 0] - F[i - 1, k, 0] * F[i, k, 1]
        psi[i - 1] = 2.0 * math.atan2(qz, 1.0 + tr)
    return 0
