"""The map of both charts: ``xi = m(q)``, ``Jm qd``, ``Jm qdd + dJm/dt qd`` into the work
array, and the pullback ``Jm^T f``."""

from __future__ import annotations

import math

import numpy as np

from .common import PHI_THETA, THETA_XY, dofs, has_axial, jit, offsets, segments, twist_slot
from .scalars import pt_shapes, xy_segment


# ----------------------------------------------------------------------------- the map
@jit
def pt_rnea_inputs(q, dq, ddq, W):
    """``S``, ``xi = m(q)``, ``v = Jm qd``, ``a = Jm qdd + dJm/dt qd`` into ``W`` (phi_theta).

    Per segment, with ``a_ = theta/2 - eta``:
    ``xi = [phi, a_, b, eta, -phi, phi, eta, b, a_, -phi]`` (Table I); ``v`` has
    ``(1/2 - eta') th'``, ``L beta' th'``, ``eta' th'`` in those slots; ``a`` adds
    ``(-eta'', L beta'', eta'') th'^2``. ``L = W[i]`` is the current length
    ``L0 + delta_L`` (:func:`~.entries.k_inputs`); with ``delta_L`` (``b = L beta``),
    ``b' = L beta' th' + beta dl'`` and ``b''`` gains ``beta dl'' + 2 beta' th' dl'``. With
    twist the last joint turns by ``-phi + psi`` (the end cross-section's ``Rz(psi)``).
    """
    n, d = segments(W), dofs(W)
    ax, tw = has_axial(W), twist_slot(W)
    o_s, o_x, o_v, o_a, _, _ = offsets(PHI_THETA, n)
    for i in range(n):
        S = W[o_s + 8 * i: o_s + 8 * i + 8]
        th = q[d * i + 1]
        pt_shapes(th, S)
        L = W[i]
        eta, de, dde, beta, dbeta, ddbeta = S[0], S[1], S[2], S[4], S[5], S[6]
        phi, dphi, ddphi = q[d * i], dq[d * i], ddq[d * i]
        dth, ddth = dq[d * i + 1], ddq[d * i + 1]
        b, a_ = L * beta, 0.5 * th - eta
        va, vb, ve = (0.5 - de) * dth, L * dbeta * dth, de * dth
        w2 = dth * dth
        aa = (0.5 - de) * ddth - dde * w2
        ab = L * (dbeta * ddth + ddbeta * w2)
        ae = de * ddth + dde * w2
        if ax:
            vl = dq[d * i + 2]
            vb += beta * vl
            ab += beta * ddq[d * i + 2] + 2.0 * dbeta * dth * vl
        # the last joint's twist added to scalars: a view read or written under a branch
        # costs ~0.04 us a segment even where the branch is never taken
        x9, v9, a9 = -phi, -dphi, -ddphi
        if tw >= 0:
            x9 += q[d * i + tw]
            v9 += dq[d * i + tw]
            a9 += ddq[d * i + tw]
        k = 10 * i
        X, V, A = W[o_x + k: o_x + k + 10], W[o_v + k: o_v + k + 10], W[o_a + k: o_a + k + 10]
        X[0], X[1], X[2], X[3], X[4] = phi, a_, b, eta, -phi
        X[5], X[6], X[7], X[8], X[9] = phi, eta, b, a_, x9
        V[0], V[1], V[2], V[3], V[4] = dphi, va, vb, ve, -dphi
        V[5], V[6], V[7], V[8], V[9] = dphi, ve, vb, va, v9
        A[0], A[1], A[2], A[3], A[4] = ddphi, aa, ab, ae, -ddphi
        A[5], A[6], A[7], A[8], A[9] = ddphi, ae, ab, aa, a9


@jit
def xy_rnea_inputs(q, dq, ddq, W):
    """``S``, ``xi``, ``v = Jm qd``, ``a = Jm qdd + dJm/dt qd`` into ``W`` (theta_xy).

    Per segment ``xi`` holds three quaternions ``(qv w, qs)`` (Pinocchio's ``x, y, z, w``
    order) and ``b`` twice. With ``w = (-ty, tx, 0)``, ``dd = w . w'``, ``cr = (w x w')_z``,
    a spherical joint's local angular velocity is ``omega = s1 w' + s2 dd w - s3 cr e_z`` and
    ``omega' = s1 w'' + (d1 + s2) dd w' + (d2 dd^2 + s2 (|w'|^2 + w . w'')) w
    - (s3 (w x w'')_z + d3 dd cr) e_z``; a prismatic joint's ``b' = L c dd``,
    ``b'' = L (c (|w'|^2 + w . w'') + e dd^2)``, plus with ``delta_L`` (``L = L0 + delta_L``)
    ``beta dl'`` and ``beta dl'' + 2 c dd dl'``. With twist the last joint is
    ``exp(f1 w) Rz(psi)`` (:func:`twist_last`).
    """
    n, d = segments(W), dofs(W)
    axial, tw = has_axial(W), twist_slot(W)
    o_s, o_x, o_v, o_a, _, _ = offsets(THETA_XY, n)
    for i in range(n):
        o = o_s + 26 * i
        tx, ty = q[d * i], q[d * i + 1]
        xy_segment(tx * tx + ty * ty, W, o)
        S = W[o: o + 26]
        L = W[i]
        va, qa, s1, s2, s3, d1, d2, d3 = S[0], S[1], S[2], S[3], S[4], S[5], S[6], S[7]
        vm, qm, r1, r2, r3, e1, e2, e3 = S[11], S[12], S[13], S[14], S[15], S[16], S[17], S[18]
        beta, c, e = S[22], S[23], S[24]
        vx, vy, ux, uy = dq[d * i], dq[d * i + 1], ddq[d * i], ddq[d * i + 1]
        X = W[o_x + 14 * i: o_x + 14 * i + 14]
        b, ax, ay = L * beta, -va * ty, va * tx
        X[0], X[1], X[2], X[3], X[4] = ax, ay, 0.0, qa, b
        X[5], X[6], X[7], X[8], X[9] = -vm * ty, vm * tx, 0.0, qm, b
        X[10], X[11], X[12], X[13] = ax, ay, 0.0, qa
        dd, cr, v2 = tx * vx + ty * vy, tx * vy - ty * vx, vx * vx + vy * vy
        p, r, lc = s2 * dd, r2 * dd, L * c
        vb = lc * dd
        vl = dq[d * i + 2] if axial else 0.0
        vb += beta * vl
        V = W[o_v + 11 * i: o_v + 11 * i + 11]
        V[0], V[1], V[2] = -s1 * vy - p * ty, s1 * vx + p * tx, -s3 * cr
        V[3] = vb
        V[4], V[5], V[6] = -r1 * vy - r * ty, r1 * vx + r * tx, -r3 * cr
        V[7] = vb
        V[8], V[9], V[10] = V[0], V[1], V[2]
        du, cu = tx * ux + ty * uy, tx * uy - ty * ux
        dd2, g = dd * dd, v2 + du
        A = W[o_a + 11 * i: o_a + 11 * i + 11]
        Q, P = (d1 + s2) * dd, d2 * dd2 + s2 * g
        A[0], A[1] = -s1 * uy - Q * vy - P * ty, s1 * ux + Q * vx + P * tx
        A[2] = -s3 * cu - d3 * dd * cr
        ab = lc * g + L * e * dd2
        if axial:
            ab += beta * ddq[d * i + 2] + 2.0 * c * dd * vl
        A[3] = ab
        Q, P = (e1 + r2) * dd, e2 * dd2 + r2 * g
        A[4], A[5] = -r1 * uy - Q * vy - P * ty, r1 * ux + Q * vx + P * tx
        A[6] = -r3 * cu - e3 * dd * cr
        A[7] = ab
        A[8], A[9], A[10] = A[0], A[1], A[2]
        if tw >= 0:
            twist_last(q[d * i + tw], dq[d * i + tw], ddq[d * i + tw], W,
                       o_x + 14 * i + 10, o_v + 11 * i + 8, o_a + 11 * i + 8)


@jit
def twist_last(psi, dpsi, ddpsi, W, ox, ov, oa):
    """The last spherical joint of a twisting theta_xy segment, ``exp(f1 w) Rz(psi)``, from
    the untwisted one's quaternion ``W[ox: ox + 4]``, velocity ``W[ov: ov + 3]`` and
    acceleration ``W[oa: oa + 3]``, in place: with ``R = Rz(psi)``, the local angular velocity
    becomes ``R^T omega + psi' e_z`` and its rate ``R^T omega' + psi' P R^T omega + psi'' e_z``
    (``P u = (u_y, -u_x, 0)``, the derivative of ``R^T`` in psi); the quaternion
    ``(qv, qs) (0, 0, sin(psi/2), cos(psi/2))``. (Offsets, not views: a view made under the
    caller's branch costs ~0.05 us a segment even when the branch is not taken.)
    """
    c, s = math.cos(psi), math.sin(psi)
    wx, wy = c * W[ov] + s * W[ov + 1], -s * W[ov] + c * W[ov + 1]
    ax_, ay_ = c * W[oa] + s * W[oa + 1], -s * W[oa] + c * W[oa + 1]
    W[oa], W[oa + 1], W[oa + 2] = ax_ + dpsi * wy, ay_ - dpsi * wx, W[oa + 2] + ddpsi
    W[ov], W[ov + 1], W[ov + 2] = wx, wy, W[ov + 2] + dpsi
    ch, sh = math.cos(0.5 * psi), math.sin(0.5 * psi)
    x, y, z, w = W[ox], W[ox + 1], W[ox + 2], W[ox + 3]
    W[ox], W[ox + 1] = ch * x + sh * y, ch * y - sh * x
    W[ox + 2], W[ox + 3] = w * sh + ch * z, w * ch - z * sh


@jit
def pt_pullback(f, W, out):
    """``out = Jm^T f`` (phi_theta), from the scalars in ``W`` (``delta_L``'s row:
    ``beta (f_b1 + f_b2)``; ``psi``'s: the last joint's ``f``)."""
    n, d = segments(W), dofs(W)
    ax, tw = has_axial(W), twist_slot(W)
    o_s = 2 * n + 3
    for i in range(n):
        S = W[o_s + 8 * i: o_s + 8 * i + 8]
        de, beta, db = S[1], S[4], W[i] * S[5]  # S read here, not under the branches below
        k = 10 * i
        fb = f[k + 2] + f[k + 7]
        out[d * i] = f[k] - f[k + 4] + f[k + 5] - f[k + 9]
        out[d * i + 1] = ((0.5 - de) * (f[k + 1] + f[k + 8]) + db * fb
                          + de * (f[k + 3] + f[k + 6]))
        if ax:
            out[d * i + 2] = beta * fb
        if tw >= 0:
            out[d * i + tw] = f[k + 9]


@jit
def xy_pullback(q, f, W, out):
    """``out = Jm^T f`` (theta_xy): ``omega . m`` read off the velocity formulas
    (``delta_L``'s row: ``beta (f_b1 + f_b2)``; with twist, the last joint's moment turned
    back by ``Rz(psi)`` first, and ``psi``'s row its z component)."""
    n, d = segments(W), dofs(W)
    ax, tw = has_axial(W), twist_slot(W)
    o_s = 2 * n + 3
    for i in range(n):
        S = W[o_s + 26 * i: o_s + 26 * i + 26]
        tx, ty, L = q[d * i], q[d * i + 1], W[i]
        s1, s2, s3, r1, r2, r3, c = S[2], S[3], S[4], S[13], S[14], S[15], S[23]
        beta = S[22]  # read here, not under the branch below
        k = 11 * i
        gx, gy = f[k + 8], f[k + 9]
        if tw >= 0:
            gx, gy = turned(q[d * i + tw], gx, gy)
            out[d * i + tw] = f[k + 10]
        fx, fy, fz = f[k] + gx, f[k + 1] + gy, f[k + 2] + f[k + 10]
        fb = L * c * (f[k + 3] + f[k + 7])
        mx, my, mz = f[k + 4], f[k + 5], f[k + 6]
        p, r = s2 * (tx * fy - ty * fx), r2 * (tx * my - ty * mx)
        out[d * i] = s1 * fy + p * tx + s3 * ty * fz + r1 * my + r * tx + r3 * ty * mz + fb * tx
        out[d * i + 1] = (-s1 * fx + p * ty - s3 * tx * fz - r1 * mx + r * ty - r3 * tx * mz
                          + fb * ty)
        if ax:
            out[d * i + 2] = beta * (f[k + 3] + f[k + 7])


@jit
def turned(psi, x, y):
    """``Rz(psi) (x, y)``: a twisted last joint's moment in the untwisted joint's axes."""
    c, s = math.cos(psi), math.sin(psi)
    return c * x - s * y, s * x + c * y


@jit
def polarised_inputs(chart, q, dq, dq_des, ddq_des, W, W2):
    """The inputs of the feed-forward's two RNEAs (``SoftArm.feedforward``'s polarisation)
    in ``chart``: ``W`` at ``(q, (qd + qd_d)/2, qdd_d)``, ``W2`` at ``(q, (qd - qd_d)/2, 0)``."""
    m = q.size
    plus, minus = np.empty(m), np.empty(m)
    for k in range(m):
        plus[k] = 0.5 * (dq[k] + dq_des[k])
        minus[k] = 0.5 * (dq[k] - dq_des[k])
    if chart == PHI_THETA:
        pt_rnea_inputs(q, plus, ddq_des, W)
        pt_rnea_inputs(q, minus, np.zeros(m), W2)
    else:
        xy_rnea_inputs(q, plus, ddq_des, W)
        xy_rnea_inputs(q, minus, np.zeros(m), W2)
