"""Per-segment blocks of ``Jm``, ``dJm/dt`` and of the third derivatives of ``m`` (what the
analytic derivatives of the dynamics need)."""

from __future__ import annotations

import math

import numpy as np

from .common import PHI_THETA, ROWS, dofs, has_axial, inline, jit, segments, twist_slot
from .maps import turned


# ----------------------------------------------------------------------------- blocks of Jm
@jit
def pt_blocks(q, dq, ddq, W, f, order, Jb, Jd, Vq, Aq, Ff):
    """Per-segment blocks (n, 10, d) of ``Jm``; for ``order >= 1`` also ``dJm/dt``,
    ``Vq = d(Jm qd)/dq``, ``Aq = d(Jm qdd + dJm/dt qd)/dq`` and ``Ff = d(Jm^T f)/dq`` (n, d, d).

    Only the theta column varies: ``c1 = dm_i/dtheta = [0, 1/2-eta', L beta', eta', 0, 0,
    eta', L beta', 1/2-eta', 0]``, ``c2 = dc1/dtheta``, ``c3 = dc2/dtheta``; then
    ``dJm/dt = Vq = c2 th'`` (``m`` is a map between vector spaces: its Hessian is symmetric),
    ``Aq = c2 th'' + c3 th'^2`` and ``Ff = c2 . f`` in the (theta, theta) slot.

    With ``delta_L`` (``d = 3``, ``L = L0 + delta_L``, ``b = L beta``) the third column is
    ``beta`` in the two ``b`` rows; there ``dJm/dt = Vq`` gain ``beta' dl'`` (theta column)
    and ``beta' th'`` (delta_L column), ``Aq`` gains ``beta' dl'' + 2 beta'' th' dl'`` and
    ``beta' th'' + beta'' th'^2``, and ``Ff`` gains ``beta' (f_b1 + f_b2)`` in the
    (theta, delta_L) and (delta_L, theta) slots. With twist, ``psi``'s column is a 1 in the
    last row (``xi_10 = -phi + psi``, linear: nothing else).
    """
    n, d = segments(W), dofs(W)
    ax, tw = has_axial(W), twist_slot(W)
    o_s = 2 * n + 3
    for i in range(n):
        S = W[o_s + 8 * i: o_s + 8 * i + 8]
        L = W[i]
        dde, ddde = S[2], S[3]
        ddb, dddb = L * S[6], L * S[7]
        _pt_jm(S, L, ax, tw, Jb[i])
        if order < 1:
            continue
        dth, ddth = dq[d * i + 1], ddq[d * i + 1]
        w2 = dth * dth
        Jd[i, :, :] = 0.0
        Vq[i, :, :] = 0.0
        Aq[i, :, :] = 0.0
        c2 = (-dde, ddb, dde, dde, ddb, -dde)
        c3 = (-ddde, dddb, ddde, ddde, dddb, -ddde)
        rows = (1, 2, 3, 6, 7, 8)
        acc = 0.0
        for j in range(6):
            r = rows[j]
            Jd[i, r, 1] = c2[j] * dth
            Vq[i, r, 1] = c2[j] * dth
            Aq[i, r, 1] = c2[j] * ddth + c3[j] * w2
            acc += c2[j] * f[10 * i + r]
        Ff[i, :, :] = 0.0
        Ff[i, 1, 1] = acc
        if ax:
            vl, al, b1 = dq[d * i + 2], ddq[d * i + 2], S[5]
            for r in (2, 7):
                Jd[i, r, 1] += b1 * vl
                Vq[i, r, 1] += b1 * vl
                Jd[i, r, 2] = b1 * dth
                Vq[i, r, 2] = b1 * dth
                Aq[i, r, 1] += b1 * al + 2.0 * S[6] * dth * vl
                Aq[i, r, 2] = b1 * ddth + S[6] * w2
            fb = f[10 * i + 2] + f[10 * i + 7]
            Ff[i, 1, 2] = b1 * fb
            Ff[i, 2, 1] = b1 * fb


@inline
def _pt_jm(S, L, ax, tw, J):
    """The 10xd block of ``Jm`` of one phi_theta segment (scalars ``S``, current length
    ``L``): ``(1, 0)`` and ``(-1, 0)`` in the phi rows, ``c1`` (:func:`pt_blocks`) in the
    theta column, ``beta`` in the delta_L column's ``b`` rows (``ax``), a 1 in psi's column
    ``tw`` of the last row (``tw >= 0``)."""
    de, db = S[1], L * S[5]
    J[:, :] = 0.0
    J[0, 0], J[4, 0], J[5, 0], J[9, 0] = 1.0, -1.0, 1.0, -1.0
    J[1, 1], J[2, 1], J[3, 1] = 0.5 - de, db, de
    J[6, 1], J[7, 1], J[8, 1] = de, db, 0.5 - de
    if ax:
        J[2, 2], J[7, 2] = S[4], S[4]
    if tw >= 0:
        J[9, tw] = 1.0


@inline
def _xy_jm(S, tx, ty, L, ax, J):
    """The 11x2 (11xd with ``delta_L``, ``psi``) block of ``Jm`` of one theta_xy segment,
    untwisted: for a spherical joint ``[[-s2 tx ty, -s1 - s2 ty^2], [s1 + s2 tx^2, s2 tx ty],
    [s3 ty, -s3 tx]]``, for a prismatic one ``L c [tx, ty]`` (and ``beta`` in the delta_L
    column; the other columns zero)."""
    xy2 = tx * ty
    for jj in range(3):  # s1 (rows 0-2), s2 (4-6), s3 (8-10)
        o = 2 if jj != 1 else 13
        s1, s2, s3 = S[o], S[o + 1], S[o + 2]
        r0 = 4 * jj
        J[r0, 0], J[r0, 1] = -s2 * xy2, -s1 - s2 * ty * ty
        J[r0 + 1, 0], J[r0 + 1, 1] = s1 + s2 * tx * tx, s2 * xy2
        J[r0 + 2, 0], J[r0 + 2, 1] = s3 * ty, -s3 * tx
    lc = L * S[23]
    J[3, 0], J[3, 1], J[7, 0], J[7, 1] = lc * tx, lc * ty, lc * tx, lc * ty
    J[:, 2:] = 0.0
    if ax:
        J[3, 2], J[7, 2] = S[22], S[22]


@jit
def _xy_spherical_derivs(Sj, tx, ty, vx, vy, ux, uy, Jd, Vq, Aq, r0):
    """Rows ``r0:r0+3`` of ``dJm/dt``, ``Vq``, ``Aq`` for one spherical joint with scalars
    ``Sj = (s1, s2, s3, d1, d2, d3, dd1, dd2, dd3)`` (``xy_blocks``)."""
    s1, s2, s3, d1, d2, d3, e1, e2, e3 = Sj
    dd, cr = tx * vx + ty * vy, tx * vy - ty * vx
    g = vx * vx + vy * vy + tx * ux + ty * uy
    cu = tx * uy - ty * ux
    dd2 = dd * dd
    ax_ = d2 * tx * dd + s2 * vx
    ay_ = d2 * ty * dd + s2 * vy
    Vq[r0, 0] = -d1 * tx * vy - ax_ * ty
    Vq[r0 + 1, 0] = d1 * tx * vx + ax_ * tx + s2 * dd
    Vq[r0 + 2, 0] = -(d3 * tx * cr + s3 * vy)
    Vq[r0, 1] = -d1 * ty * vy - ay_ * ty - s2 * dd
    Vq[r0 + 1, 1] = d1 * ty * vx + ay_ * tx
    Vq[r0 + 2, 1] = -(d3 * ty * cr - s3 * vx)
    m_ = vx * ty + tx * vy
    u_ = d2 * dd * tx * ty + s2 * m_
    Jd[r0, 0] = -u_
    Jd[r0, 1] = -d1 * dd - d2 * dd * ty * ty - 2.0 * s2 * ty * vy
    Jd[r0 + 1, 0] = d1 * dd + d2 * dd * tx * tx + 2.0 * s2 * tx * vx
    Jd[r0 + 1, 1] = u_
    Jd[r0 + 2, 0] = d3 * dd * ty + s3 * vy
    Jd[r0 + 2, 1] = -d3 * dd * tx - s3 * vx
    # Aq: d/dq of s1 (-uy, ux, 0) + Q (-vy, vx, 0) + P (-ty, tx, 0) - (s3 cu + d3 dd cr) e_z,
    # Q = (d1 + s2) dd, P = d2 dd^2 + s2 g
    P = d2 * dd2 + s2 * g
    for col in range(2):
        t_ = tx if col == 0 else ty
        v_ = vx if col == 0 else vy
        u_c = ux if col == 0 else uy
        cr_ = vy if col == 0 else -vx   # d cr / d t_
        cu_ = uy if col == 0 else -ux   # d cu / d t_
        Qd = (e1 + d2) * t_ * dd + (d1 + s2) * v_
        Pd = e2 * t_ * dd2 + 2.0 * d2 * dd * v_ + d2 * t_ * g + s2 * u_c
        ex = 0.0 if col == 0 else -P    # P d(-ty, tx, 0)/d t_
        ey = P if col == 0 else 0.0
        Aq[r0, col] = -d1 * t_ * uy - Qd * vy - Pd * ty + ex
        Aq[r0 + 1, col] = d1 * t_ * ux + Qd * vx + Pd * tx + ey
        Aq[r0 + 2, col] = -(d3 * t_ * cu + s3 * cu_) - (e3 * t_ * dd * cr
                                                         + d3 * (v_ * cr + dd * cr_))


@jit
def xy_blocks(q, dq, ddq, W, f, order, Jb, Jd, Vq, Aq, Ff):
    """Per-segment blocks (n, 11, 2) of ``Jm``; for ``order >= 1`` also ``dJm/dt``, ``Vq``,
    ``Aq`` and ``Ff`` (theta_xy). With ``d F(s)/d theta_x = theta_x D F``, a spherical joint's

        d omega/d tx = d1 tx (-vy, vx, 0) + (d2 tx dd + s2 vx) (-ty, tx, 0) + s2 dd e_y
                       - (d3 tx cr + s3 vy) e_z
        d omega/d ty = d1 ty (-vy, vx, 0) + (d2 ty dd + s2 vy) (-ty, tx, 0) - s2 dd e_x
                       - (d3 ty cr - s3 vx) e_z

    and the same pattern one level up (``dd_k``, ``g3``, ``h``) for ``Aq``. ``dJm/dt`` differs
    from ``Vq`` here: ``omega`` is not a gradient. ``Ff`` is the derivative of the pullback's
    rows ``(s1 m_y + s2 pm tx + s3 ty m_z, -s1 m_x + s2 pm ty - s3 tx m_z)``,
    ``pm = tx m_y - ty m_x``, plus ``L c (tx, ty) (f_b1 + f_b2)``.

    With ``delta_L`` (``L = L0 + delta_L``): the third column is ``beta`` in the ``b`` rows;
    there ``dJm/dt = Vq`` gain ``c dl' (tx, ty)`` and ``c dd`` (delta_L column), ``Aq`` gains
    ``c t dl'' + 2 dl' (e t dd + c v)`` (``t, v`` of the column) and ``c g + e dd^2``, ``Ff``
    gains ``c (tx, ty) (f_b1 + f_b2)`` in the mixed slots.

    With twist (the last joint ``exp(f1 w) Rz(psi)``, :func:`~.maps.twist_last`) the blocks
    are the untwisted ones with the last joint's moment turned by ``Rz(psi)`` (``Ff``), then
    :func:`_twist_rows` turns its rows and adds ``psi``'s column.
    """
    n, d = segments(W), dofs(W)
    ax, tw = has_axial(W), twist_slot(W)
    o_s = 2 * n + 3
    for i in range(n):
        S = W[o_s + 26 * i: o_s + 26 * i + 26]
        tx, ty, L = q[d * i], q[d * i + 1], W[i]
        _xy_jm(S, tx, ty, L, ax, Jb[i])
        if order < 1:
            if tw >= 0:
                _twist_rows(q[d * i + tw], 0.0, 0.0, tw, order, q[:2], q[:2], Jb[i], Jd[i],
                            Vq[i], Aq[i])
            continue
        c, e, h = S[23], S[24], S[25]
        vx, vy, ux, uy = dq[d * i], dq[d * i + 1], ddq[d * i], ddq[d * i + 1]
        dd = tx * vx + ty * vy
        g = vx * vx + vy * vy + tx * ux + ty * uy
        dd2 = dd * dd
        k0 = 11 * i
        gx, gy = f[k0 + 8], f[k0 + 9]
        if tw >= 0:
            gx, gy = turned(q[d * i + tw], gx, gy)
        F00 = 0.0
        F01 = 0.0
        F10 = 0.0
        F11 = 0.0
        for jj in range(3):
            o = 2 if jj != 1 else 13
            Sj = (S[o], S[o + 1], S[o + 2], S[o + 3], S[o + 4], S[o + 5], S[o + 6], S[o + 7],
                  S[o + 8])
            _xy_spherical_derivs(Sj, tx, ty, vx, vy, ux, uy, Jd[i], Vq[i], Aq[i], 4 * jj)
            if jj == 2:
                continue  # s1 and s3 share f1: their moments are summed at jj == 0
            s2, s3, d1, d2, d3 = Sj[1], Sj[2], Sj[3], Sj[4], Sj[5]
            if jj == 1:
                mx, my, mz = f[k0 + 4], f[k0 + 5], f[k0 + 6]
            else:
                mx, my, mz = f[k0] + gx, f[k0 + 1] + gy, f[k0 + 2] + f[k0 + 10]
            pm = tx * my - ty * mx
            F00 += d1 * tx * my + d2 * tx * tx * pm + s2 * (my * tx + pm) + d3 * tx * ty * mz
            F01 += d1 * ty * my + d2 * ty * tx * pm - s2 * tx * mx + d3 * ty * ty * mz + s3 * mz
            F10 += -d1 * tx * mx + d2 * tx * ty * pm + s2 * ty * my - d3 * tx * tx * mz - s3 * mz
            F11 += -d1 * ty * mx + d2 * ty * ty * pm + s2 * (pm - ty * mx) - d3 * ty * tx * mz
        for r in (3, 7):  # prismatic rows: b' = L c dd
            Vq[i, r, 0] = L * (e * tx * dd + c * vx)
            Vq[i, r, 1] = L * (e * ty * dd + c * vy)
            Jd[i, r, 0] = Vq[i, r, 0]
            Jd[i, r, 1] = Vq[i, r, 1]
            Aq[i, r, 0] = L * (e * tx * g + c * ux + h * tx * dd2 + 2.0 * e * dd * vx)
            Aq[i, r, 1] = L * (e * ty * g + c * uy + h * ty * dd2 + 2.0 * e * dd * vy)
        fb = L * (f[k0 + 3] + f[k0 + 7])
        F00 += fb * (e * tx * tx + c)
        F01 += fb * e * tx * ty
        F10 += fb * e * tx * ty
        F11 += fb * (e * ty * ty + c)
        Ff[i, 0, 0], Ff[i, 0, 1], Ff[i, 1, 0], Ff[i, 1, 1] = F00, F01, F10, F11
        if tw >= 0:  # d/dpsi of the pairs' rows: the last joint's moment turned by Rz'(psi)
            hx, hy = turned(q[d * i + tw], -f[k0 + 9], f[k0 + 8])
            s1, s2, s3 = S[2], S[3], S[4]
            p = s2 * (tx * hy - ty * hx)
            Ff[i, 0, tw] = s1 * hy + p * tx
            Ff[i, 1, tw] = -s1 * hx + p * ty
            _twist_rows(q[d * i + tw], dq[d * i + tw], ddq[d * i + tw], tw, order,
                        dq[d * i: d * i + 2], ddq[d * i: d * i + 2], Jb[i], Jd[i], Vq[i], Aq[i])
        if ax:
            vl, al = dq[d * i + 2], ddq[d * i + 2]
            for r in (3, 7):
                for col in range(2):
                    t_ = tx if col == 0 else ty
                    v_ = vx if col == 0 else vy
                    Jd[i, r, col] += c * t_ * vl
                    Vq[i, r, col] += c * t_ * vl
                    Aq[i, r, col] += c * t_ * al + 2.0 * vl * (e * t_ * dd + c * v_)
                Jd[i, r, 2] = c * dd
                Vq[i, r, 2] = c * dd
                Aq[i, r, 2] = c * g + e * dd2
            F = f[k0 + 3] + f[k0 + 7]
            Ff[i, 0, 2] = Ff[i, 2, 0] = c * tx * F
            Ff[i, 1, 2] = Ff[i, 2, 1] = c * ty * F


@jit
def _twist_rows(psi, dpsi, ddpsi, tw, order, dq2, ddq2, J, Jd, Vq, Aq):
    """Rows 8-10 (the last joint) of one segment's blocks, twisted: with ``R = Rz(psi)``,
    ``P u = (u_y, -u_x, 0)`` (``d(R^T u)/dpsi = P R^T u``) and the untwisted rows ``J1``,
    ``Jd1``, ``Vq1``, ``Aq1`` (``omega_1 = J1 qd``, ``a_1 = J1 qdd + Jd1 qd``):

        Jm  = R^T J1 (+ e_z in psi's column)
        dJm/dt = R^T Jd1 + psi' P R^T J1
        Vq  = R^T Vq1,     psi's column P R^T omega_1
        Aq  = R^T Aq1 + psi' P R^T Vq1,     psi's column P R^T a_1 - psi' R^T omega_1

    (``P^2 = -I`` on x, y). ``omega_1``, ``a_1`` come from the untwisted blocks and the pair's
    rates ``dq2``, ``ddq2`` (the other columns are zero in these rows).
    """
    c, s = math.cos(psi), math.sin(psi)
    m = J.shape[1]
    if order >= 1:
        o1x = J[8, 0] * dq2[0] + J[8, 1] * dq2[1]
        o1y = J[9, 0] * dq2[0] + J[9, 1] * dq2[1]
        a1x = J[8, 0] * ddq2[0] + J[8, 1] * ddq2[1] + Jd[8, 0] * dq2[0] + Jd[8, 1] * dq2[1]
        a1y = J[9, 0] * ddq2[0] + J[9, 1] * ddq2[1] + Jd[9, 0] * dq2[0] + Jd[9, 1] * dq2[1]
    for col in range(m):
        x, y = J[8, col], J[9, col]
        jx, jy = c * x + s * y, -s * x + c * y
        J[8, col], J[9, col] = jx, jy
        if order >= 1:
            x, y = Jd[8, col], Jd[9, col]
            Jd[8, col] = c * x + s * y + dpsi * jy
            Jd[9, col] = -s * x + c * y - dpsi * jx
            x, y = Vq[8, col], Vq[9, col]
            vx, vy = c * x + s * y, -s * x + c * y
            Vq[8, col], Vq[9, col] = vx, vy
            x, y = Aq[8, col], Aq[9, col]
            Aq[8, col] = c * x + s * y + dpsi * vy
            Aq[9, col] = -s * x + c * y - dpsi * vx
    J[10, tw] = 1.0
    if order >= 1:
        wx, wy = c * o1x + s * o1y, -s * o1x + c * o1y
        bx, by = c * a1x + s * a1y, -s * a1x + c * a1y
        Vq[8, tw], Vq[9, tw] = wy, -wx
        Aq[8, tw], Aq[9, tw] = by - dpsi * wx, -bx - dpsi * wy


@jit
def jm_blocks(chart, q, W):
    """``Jb``, the per-segment blocks (n, R, d) of ``Jm`` from the scalars in ``W`` at
    ``q`` (:func:`jm_blocks_into` a fresh array)."""
    Jb = np.empty((segments(W), ROWS[chart], dofs(W)))
    jm_blocks_into(chart, q, W, Jb)
    return Jb


@inline
def jm_blocks_into(chart, q, W, Jb):
    """:func:`blocks` at order 0 into ``Jb`` (n, R, d) without its four other outputs
    (passing and allocating them cost ~0.3 us of a ``mass_matrix``'s ~5 us at n = 3)."""
    n, d = segments(W), dofs(W)
    ax, tw = has_axial(W), twist_slot(W)
    o_s = 2 * n + 3
    for i in range(n):
        if chart == PHI_THETA:
            _pt_jm(W[o_s + 8 * i: o_s + 8 * i + 8], W[i], ax, tw, Jb[i])
        else:
            _xy_jm(W[o_s + 26 * i: o_s + 26 * i + 26], q[d * i], q[d * i + 1], W[i], ax, Jb[i])
            if tw >= 0:  # order 0: only the block itself is read and written
                J = Jb[i]
                _twist_rows(q[d * i + tw], 0.0, 0.0, tw, 0, q[:2], q[:2], J, J, J, J)


@jit
def blocks(chart, q, dq, ddq, W, f, order):
    """``(Jb, Jd, Vq, Aq, Ff)`` from the scalars in ``W`` (``order`` 0: ``Jb`` only), each
    ``(n, R, d)`` (``Ff``: ``(n, d, d)``)."""
    n, d = segments(W), dofs(W)
    R = ROWS[chart]
    Jb, Jd = np.empty((n, R, d)), np.zeros((n, R, d))
    Vq, Aq, Ff = np.zeros((n, R, d)), np.zeros((n, R, d)), np.zeros((n, d, d))
    if chart == PHI_THETA:
        pt_blocks(q, dq, ddq, W, f, order, Jb, Jd, Vq, Aq, Ff)
    else:
        xy_blocks(q, dq, ddq, W, f, order, Jb, Jd, Vq, Aq, Ff)
    return Jb, Jd, Vq, Aq, Ff
