"""External wrenches: their generalised force ``Q = sum_i J_i^T w_i`` and its ``q``-derivative.

A wrench ``w_i = (f_i, m_i)`` (force [N], moment [N m]) fixed in the world, applied at the
origin ``p_i`` of ``S_i``, does the virtual work ``w_i . (v_i, omega_i)``; with Pinocchio's
world joint Jacobians (``data.J``: column ``j`` = ``S_j = (v_j, omega_j)``, the velocity of
the point at the world origin and the angular velocity of velocity row ``j``) it acts on row
``j`` of the augmented robot (rows that move ``S_i``: those of segments ``1 .. i``) as

    Q_xi,j = v_j . f_i + omega_j . (m_i + p_i x f_i)        (moment about the world origin)

and ``Q = Jm^T Q_xi``. Its derivative along the rows' motions (Pinocchio's tangent
increments, what ``Jm`` maps ``qd`` to): a column moves with every row of its joint or of an
earlier joint, ``dS_j/dxi_k = ad(S_k) S_j = (omega_k x v_j + v_k x omega_j,
omega_k x omega_j)``, and the point with every row that moves it, ``dp_i/dxi_k = v_k +
omega_k x p_i``, so

    dQ_xi,j/dxi_k = [joint(k) <= joint(j)] ad(S_k) S_j . W_i + omega_j . ((v_k + omega_k x p_i)
                    x f_i),        W_i = (f_i, m_i + p_i x f_i),

and ``dQ/dq = Jm^T (dQ_xi/dxi) Jm + d(Jm^T Q_xi)/dq`` (the latter at fixed ``Q_xi``: the
``Ff`` of :func:`~.blocks.blocks`). Exact; the same for both charts (theta_xy's spherical
joints: the local increments compose as ``R exp(delta)``, under which ``ad`` holds between
the three rows of one joint too).
"""

from __future__ import annotations

import numpy as np

from .blocks import blocks
from .common import ROWS, THETA_XY, entry, inline, segments
from .linalg import _left, _right, tip_point
from .maps import pt_pullback, xy_pullback

#: First velocity row of the joint of each row of a segment (theta_xy: s1 s1 s1 p1 s2 s2 s2
#: p2 s3 s3 s3; phi_theta: one row per joint).
_START_XY = np.array([0, 0, 0, 3, 4, 4, 4, 7, 8, 8, 8])


@inline
def _cross(a0, a1, a2, b0, b1, b2):  # noqa: ANN001, ANN202
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@entry("(int64, float64[::1], float64[::1], float64[::1], float64[::1], int64, float64[::1])")
def e_wrenches(chart, q, J1, W, w, order, out):
    """``out = [Q (m) | dQ/dq (m, m), row-major, if order]`` of the world wrenches
    ``w = [(f, m) at S_0 | ... | at S_n]`` (6 (n + 1); ``S_0``'s is on the fixed base and does
    no work) from the flat view of the joint Jacobians (module docstring)."""
    n = segments(W)
    R = ROWS[chart]
    nv = R * n
    m = q.size
    J = J1.reshape((nv, 6)).T
    Qx = np.zeros(nv)
    X = np.zeros((nv, nv))
    for i in range(1, n + 1):
        f0, f1, f2 = w[6 * i], w[6 * i + 1], w[6 * i + 2]
        if f0 == 0.0 and f1 == 0.0 and f2 == 0.0 and w[6 * i + 3] == 0.0 \
                and w[6 * i + 4] == 0.0 and w[6 * i + 5] == 0.0:
            continue
        p0, p1, p2 = tip_point(chart, J, i)
        c0, c1, c2 = _cross(p0, p1, p2, f0, f1, f2)
        n0, n1, n2 = w[6 * i + 3] + c0, w[6 * i + 4] + c1, w[6 * i + 5] + c2
        rows = R * i
        for j in range(rows):
            Qx[j] += (J[0, j] * f0 + J[1, j] * f1 + J[2, j] * f2
                      + J[3, j] * n0 + J[4, j] * n1 + J[5, j] * n2)
        if order == 0:
            continue
        for k in range(rows):
            vk0, vk1, vk2, wk0, wk1, wk2 = J[0, k], J[1, k], J[2, k], J[3, k], J[4, k], J[5, k]
            u0, u1, u2 = _cross(wk0, wk1, wk2, p0, p1, p2)
            g0, g1, g2 = _cross(vk0 + u0, vk1 + u1, vk2 + u2, f0, f1, f2)  # dp/dxi_k x f
            ks = k if chart != THETA_XY else (k // R) * R + _START_XY[k % R]
            for j in range(rows):
                vj0, vj1, vj2, wj0, wj1, wj2 = J[0, j], J[1, j], J[2, j], J[3, j], J[4, j], \
                    J[5, j]
                acc = wj0 * g0 + wj1 * g1 + wj2 * g2
                js = j if chart != THETA_XY else (j // R) * R + _START_XY[j % R]
                if ks <= js:  # S_j moves with row k: ad(S_k) S_j . W
                    a0, a1, a2 = _cross(wk0, wk1, wk2, vj0, vj1, vj2)
                    b0, b1, b2 = _cross(vk0, vk1, vk2, wj0, wj1, wj2)
                    e0, e1, e2 = _cross(wk0, wk1, wk2, wj0, wj1, wj2)
                    acc += ((a0 + b0) * f0 + (a1 + b1) * f1 + (a2 + b2) * f2
                            + e0 * n0 + e1 * n1 + e2 * n2)
                X[j, k] += acc
    Q = out[:m]
    if chart == THETA_XY:
        xy_pullback(q, Qx, W, Q)
    else:
        pt_pullback(Qx, W, Q)
    if order == 0:
        return
    zero = np.zeros(m)
    Jb, _, _, _, Ff = blocks(chart, q, zero, zero, W, Qx, 1)
    d = Jb.shape[2]
    Z = np.empty((m, nv))
    dQ = out[m: m + m * m].reshape((m, m))
    _left(Jb, X, Z)
    _right(Z, Jb, dQ, False)
    for i in range(n):
        for a in range(d):
            for b in range(d):
                dQ[d * i + a, d * i + b] += Ff[i, a, b]
