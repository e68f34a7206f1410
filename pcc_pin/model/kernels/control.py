"""Compiled per-tick maths of the control layer, for every coordinate layout: the
second-order CLIK step (eq. 21) with its clamp, and eq. (17)'s inputs, PD and ``A^-1`` (the
estimator's reading of the frames is in :mod:`.estimate`, the chart conversions in
:mod:`.curvature`). The formulas are in the docstrings of :mod:`pcc_pin.control.ik` and
:mod:`pcc_pin.control.controller`; the tests compare these kernels with numpy references
written there (dense solves, the matrices of ``ArmState``, ``tip_kinematics``).

Layout: ``d`` coordinates per segment (:class:`pcc_pin.model.layout.Layout`), the bending pair
first; the entries after it are chart-independent and :func:`~.common.axial_slot` says where
``delta_L`` is. Constants the Python modules define (``STRAIGHT_BELOW``, ``PHI_RATE_EPS``, the
gains) come in as arguments: the kernels' cache is stamped with this package's sources only.
Entry points return a status (:func:`~.common.status`; 0: done).
"""

from __future__ import annotations

import math

import numpy as np

from .actuation import solve_rows
from .common import (
    _F,
    _I,
    _V,
    PHI_THETA,
    THETA_XY,
    _check,
    _check2,
    _sig,
    axial_slot,
    entry,
    jit,
    set_lengths,
    twist_slot,
)
from .curvature import _named, pt_to_xy
from .entries import e_tip
from .maps import polarised_inputs, xy_pullback


# ----------------------------------------------------------------------------- CLIK (21)
@jit
def clamp(c, d, theta_max, elong, r1, r2, nr, on):
    """``ik.clamp_curvature`` of ``c`` in place with the rates ``r1`` (``nr >= 1``) and
    ``r2`` (``nr >= 2``): per segment, ``|delta_L_i| <= elong_i`` first (``elong`` empty:
    none), then ``|theta_i| <= theta_max`` radially; on a limit the outward part of each rate
    is removed. ``on[i] = 1`` for a segment on the curvature limit."""
    k_ax = axial_slot(d)
    for i in range(c.size // d):
        o = d * i
        on[i] = 0.0
        if k_ax >= 0 and elong.size:
            j = o + k_ax
            if abs(c[j]) > elong[i]:
                c[j] = math.copysign(elong[i], c[j])
                for k in range(nr):
                    r = r1 if k == 0 else r2
                    if r[j] * c[j] > 0.0:
                        r[j] = 0.0
        tx, ty = c[o], c[o + 1]
        th = math.hypot(tx, ty)
        if th < theta_max:
            continue
        on[i] = 1.0
        ex, ey = tx / th, ty / th
        c[o], c[o + 1] = theta_max * ex, theta_max * ey
        for k in range(nr):
            r = r1 if k == 0 else r2
            v = r[o] * ex + r[o + 1] * ey
            if v > 0.0:
                r[o] -= v * ex
                r[o + 1] -= v * ey


@entry(_sig(_V, _I, _F, _V, _V, _V, _I, _V))
def k_clamp(c, d, theta_max, elong, r1, r2, nr, on):
    """:func:`clamp` (finite ``c`` of ``d`` entries per segment; the status)."""
    st = _check(c, c.size - c.size % d, 0)
    if st:
        return st
    clamp(c, d, theta_max, elong, r1, r2, nr, on)
    return 0


#: The CLIK step's constants ahead of ``c_rest`` in ``K`` (:func:`e_clik`).
CLIK_HEAD = 10


@entry(_sig(_V, _F, _V, _V, _V, _V, _V, _V, _V, _V, _V, _V, _V, _V))
def e_clik(K, dt, c, dc, p_d, dp_d, ddp_d, tip, vel, J1, W, bias, prev, out):
    """One CLIK period of ``dt`` [s] (``TipIK.update``) from the desired ``c, dc`` (theta_xy
    coordinates, ``d`` per segment), the tip targets ``p_d, dp_d, ddp_d``, the measured
    ``tip`` (and velocity ``vel``; empty: none), the joint Jacobians ``J1`` (the flat
    ``data.J``, ``W`` at ``c``: the tip Jacobian by ``e_tip``) and the tip's bias acceleration
    ``dJ/dt dc`` at ``(c, dc)``. The IK's constants, packed once (one argument, not ten):
    ``K = [kp, kd, lambda^2, k_null, k_rest, theta_max, eps, straight, chart, d | c_rest (m) |
    S (m) | elong]`` (:data:`CLIK_HEAD` scalars; ``S`` the scale of ``y = S^-1 c``, ``ik``'s
    module docstring; ``elong`` the elongation limits, n or empty: none).

    ``out = [c | dc | ddc | q | dq | ddq | q | dq]`` (new; the chart's names nearest ``prev``;
    ``q, dq`` twice: the state kept and the copies handed out).
    Status slots: 0 ``c``, 1 ``dc``, 3-7 ``p_d, dp_d, ddp_d, tip, vel`` (size 3, finite)."""
    m = c.size
    st = _check2(c, 0, dc, 1, m)
    slot = 3
    has_vel = vel.size > 0
    for x in (p_d, dp_d, ddp_d, tip, vel):
        if not st and (slot < 7 or has_vel):
            st = _check(x, 3, slot)
        slot += 1
    if st:
        return st
    kp, kd, lam2, knull, krest, theta_max = K[0], K[1], K[2], K[3], K[4], K[5]
    chart, d = int(K[8]), int(K[9])
    c_rest, S = K[CLIK_HEAD: CLIK_HEAD + m], K[CLIK_HEAD + m: CLIK_HEAD + 2 * m]
    elong = K[CLIK_HEAD + 2 * m:]
    pj = np.empty(3 + 3 * m)
    e_tip(THETA_XY, c, J1, W, pj)
    J = pj[3:].reshape((3, m))
    a = np.empty(3)
    for r in range(3):
        v = 0.0
        for k in range(m):
            v += J[r, k] * dc[k]
        if has_vel:
            v = vel[r]
        a[r] = ddp_d[r] + kd * (dp_d[r] - v) + kp * (p_d[r] - tip[r]) - bias[r]
    Js = np.empty((3, m))
    for r in range(3):
        for k in range(m):
            Js[r, k] = J[r, k] * S[k]
    M = np.empty((3, 3))
    for r in range(3):
        for s in range(3):
            v = 0.0
            for k in range(m):
                v += Js[r, k] * Js[s, k]
            M[r, s] = v
    # (M + lam2 I)^-1 by its adjugate (positive definite for lam2 > 0)
    A0, B0, C0 = M[0, 0] + lam2, M[0, 1], M[0, 2]
    D0, E0, F0 = M[1, 1] + lam2, M[1, 2], M[2, 2] + lam2
    c00, c01, c02 = D0 * F0 - E0 * E0, C0 * E0 - B0 * F0, B0 * E0 - C0 * D0
    c11, c12, c22 = A0 * F0 - C0 * C0, B0 * C0 - A0 * E0, A0 * D0 - B0 * B0
    det = A0 * c00 + B0 * c01 + C0 * c02
    Mi = np.empty((3, 3))
    Mi[0, 0], Mi[0, 1], Mi[0, 2] = c00 / det, c01 / det, c02 / det
    Mi[1, 0], Mi[1, 1], Mi[1, 2] = c01 / det, c11 / det, c12 / det
    Mi[2, 0], Mi[2, 1], Mi[2, 2] = c02 / det, c12 / det, c22 / det
    z = np.empty(m)
    for k in range(m):
        # S = 0: a coordinate the IK does not move (a twist: passive, set from the estimate)
        z[k] = (-knull * dc[k] - krest * (c[k] - c_rest[k])) / S[k] if S[k] != 0.0 else 0.0
    b = np.empty(3)  # a - Js z: ddy = Jp a + z - Jp Js z = Jp (a - Js z) + z
    for r in range(3):
        v = 0.0
        for k in range(m):
            v += Js[r, k] * z[k]
        b[r] = v
    y, y2 = np.empty(3), np.empty(3)
    for r in range(3):
        y[r] = Mi[r, 0] * a[0] + Mi[r, 1] * a[1] + Mi[r, 2] * a[2]
        y2[r] = Mi[r, 0] * b[0] + Mi[r, 1] * b[1] + Mi[r, 2] * b[2]
    nc, ndc, nddc = out[:m], out[m: 2 * m], out[2 * m: 3 * m]
    for k in range(m):
        jp = Js[0, k] * y[0] + Js[1, k] * y[1] + Js[2, k] * y[2]
        jz = Js[0, k] * y2[0] + Js[1, k] * y2[1] + Js[2, k] * y2[2]
        nddc[k] = S[k] * (jp + z[k] - jz)
        ndc[k] = dc[k] + dt * nddc[k]
        nc[k] = c[k] + dt * ndc[k]
    clamp(nc, d, theta_max, elong, ndc, nddc, 2, np.empty(m // d))
    _named(chart, d, nc, ndc, nddc, 2, prev, 1, K[6], K[7], out[3 * m: 4 * m],
           out[4 * m: 5 * m], out[5 * m: 6 * m])
    out[6 * m: 8 * m] = out[3 * m: 5 * m]
    return 0


# ----------------------------------------------------------------------------- (17)
@entry(_sig(_I, _V, _V, _V, _V, _V, _V, _V, _V))
def k_control_inputs(chart, q, dq, q_des, dq_des, ddq_des, W, W2, C):
    """``C = [c | dc | c_d | dc_d | ddc_d]`` (theta_xy coordinates of the arguments, given in
    ``chart``), then the feed-forward's RNEA inputs on the theta_xy robot
    (``k_feedforward_inputs``): ``W`` at ``(c, (dc + dc_d)/2, ddc_d)``, ``W2`` at
    ``(c, (dc - dc_d)/2, 0)``. Status slots: 0 ``q``/``q_des``, 1 the rates, 2 ``ddq_des``
    (``LENGTH`` of 0: an elongation with ``L_i + delta_L_i <= 0``)."""
    m = q.size
    st = 0
    for x, slot in ((q, 0), (dq, 1), (q_des, 0), (dq_des, 1), (ddq_des, 2)):
        if not st:
            st = _check(x, m, slot)
    if st:
        return st
    d = int(W[W.size - 2])
    c, dc, cd, dcd, ddcd = (C[:m], C[m: 2 * m], C[2 * m: 3 * m], C[3 * m: 4 * m],
                            C[4 * m: 5 * m])
    if chart == PHI_THETA:
        pt_to_xy(q, dq, dq, 1, d, c, dc, dc)
        pt_to_xy(q_des, dq_des, ddq_des, 2, d, cd, dcd, ddcd)
    else:
        c[:], dc[:], cd[:], dcd[:], ddcd[:] = q, dq, q_des, dq_des, ddq_des
    st = set_lengths(c, W, THETA_XY)
    if not st:
        st = set_lengths(c, W2, THETA_XY)
    if st:
        return st
    polarised_inputs(THETA_XY, c, dc, dcd, ddcd, W, W2)
    return 0


@jit
def gain_pair(gains, x, y, kp, kd, k, i, o):
    """``(p00, p11, p01, d00, d11, d01)``: segment ``i``'s curvature-vector gain blocks
    ``Kp_i(c), Kd_i(c)`` (symmetric 2x2) at its curvature vector ``(x, y)`` from the gains
    ``kp, kd`` of chart ``gains`` at offset ``o`` (``chart.curvature_gains``: in
    ``phi_theta`` a tangential ``kp_phi - k_i`` and a radial ``kp_theta``)."""
    if gains == PHI_THETA:
        th = math.hypot(x, y)
        cp, sp = (x / th, y / th) if th > 0.0 else (1.0, 0.0)
        t, r = kp[o] - k[i], kp[o + 1]
        p00, p11, p01 = t * sp * sp + r * cp * cp, t * cp * cp + r * sp * sp, (r - t) * cp * sp
        t, r = kd[o], kd[o + 1]
        d00, d11, d01 = t * sp * sp + r * cp * cp, t * cp * cp + r * sp * sp, (r - t) * cp * sp
        return p00, p11, p01, d00, d11, d01
    return kp[o], kp[o + 1], 0.0, kd[o], kd[o + 1], 0.0


@jit
def feedback(gains, d, c, dc, cd, dcd, kp, kd, k, K1, D1, u):
    """``u += K c_d + D dc_d + Kp(c) (c_d - c) + Kd(c) (dc_d - dc)`` (``PccController``'s
    docstring): the gains ``kp, kd`` (m) of chart ``gains`` read as curvature gains
    (``chart.curvature_gains``; ``k`` the segments' stiffnesses; entries after the bending
    pair on the diagonal), ``K1, D1`` the flat ``K`` and ``D`` (m, m) of theta_xy."""
    m = c.size
    for r in range(m):
        v = 0.0
        for s in range(m):
            v += K1[r * m + s] * cd[s] + D1[r * m + s] * dcd[s]
        u[r] += v
    for i in range(m // d):
        o = d * i
        ex, ey = cd[o] - c[o], cd[o + 1] - c[o + 1]
        vx, vy = dcd[o] - dc[o], dcd[o + 1] - dc[o + 1]
        p00, p11, p01, d00, d11, d01 = gain_pair(gains, c[o], c[o + 1], kp, kd, k, i, o)
        u[o] += (p00 * ex + p01 * ey) + (d00 * vx + d01 * vy)
        u[o + 1] += (p01 * ex + p11 * ey) + (d01 * vx + d11 * vy)
        for j in range(o + 2, o + d):
            u[j] += kp[j] * (cd[j] - c[j]) + kd[j] * (dcd[j] - dc[j])


@entry(_sig(_I, _I, _V, _V, _V, _V, _V, _V, _V, _V, _V, _V))
def e_feedback(gains, d, c, dc, cd, dcd, kp, kd, k, K1, D1, out):
    """``out`` = :func:`feedback` alone (``HybridController``'s impedance part); the status
    (slots 0 ``c``/``cd``, 1 ``dc``/``dcd``)."""
    m = c.size
    st = 0
    for x, slot in ((c, 0), (dc, 1), (cd, 0), (dcd, 1)):
        if not st:
            st = _check(x, m, slot)
    if st:
        return st
    out[:] = 0.0
    feedback(gains, d, c, dc, cd, dcd, kp, kd, k, K1, D1, out)
    return 0


@jit
def bracket(gains, d, C, f, f2, W, kp, kd, k, K1, D1, m):
    """(17)'s bracket ``u = Jm^T (f - f2) +`` :func:`feedback` (:func:`e_control`'s)."""
    c, dc, cd, dcd = C[:m], C[m: 2 * m], C[2 * m: 3 * m], C[3 * m: 4 * m]
    df = np.empty(f.size)
    for r in range(f.size):
        df[r] = f[r] - f2[r]
    u = np.empty(m)
    xy_pullback(c, df, W, u)
    feedback(gains, d, c, dc, cd, dcd, kp, kd, k, K1, D1, u)
    return u


#: The control law's scalars ahead of ``kp`` in ``L`` (:func:`e_control`).
LAW_HEAD = 3


@jit
def law_parts(L, m):
    """``(gains, d, eps, kp, kd, k, K1, D1)``: views of the packed law ``L = [gains, d, eps |
    kp (m) | kd (m) | k (n) | K1 (m^2) | D1 (m^2)]`` (``PccController``'s, built once)."""
    n = m // int(L[1])
    o = LAW_HEAD
    kp, kd, k = L[o: o + m], L[o + m: o + 2 * m], L[o + 2 * m: o + 2 * m + n]
    o += 2 * m + n
    return (int(L[0]), int(L[1]), L[2], kp, kd, k, L[o: o + m * m],
            L[o + m * m: o + 2 * m * m])


@entry(_sig(_V, _V, _V, _V, _V, _V))
def e_control(L, C, f, f2, W, out):
    """Eq. (17) in the theta_xy coordinates (``PccController``'s docstring) from
    ``C = [c | dc | c_d | dc_d | ddc_d]`` and the feed-forward's two polarised RNEAs ``f, f2``
    (``W`` at ``c``, :func:`k_control_inputs`), the law packed in ``L`` (:func:`law_parts`:
    the gains' chart, ``d``, ``eps``, the gains ``kp, kd``, the stiffnesses ``k``, the flat
    ``K`` and ``D``): ``u = Jm^T (f - f2) +`` :func:`feedback` (``Jm^T (f - f2) = B cdd_d +
    C cd_d + G``), then ``out = A(c)^-1 u`` per segment with the regularised ``1/det``
    (``eps``; entries after the pair: the identity, psi's zero)."""
    m = out.size
    gains, d, eps, kp, kd, k, K1, D1 = law_parts(L, m)
    u = bracket(gains, d, C, f, f2, W, kp, kd, k, K1, D1, m)
    solve_rows(THETA_XY, d, twist_slot(W), C, u, eps * eps, out)
    return 0


# ----------------------------------------------------------------------------- envelope
@entry(_sig(_V, _V, _V))
def e_envelope(tau, tip, E):
    """0 if the command ``tau`` (m) and the ``tip`` (3) are inside the envelope ``E =
    [max_moment, max_force, reach, base (3) | axial (m)]`` (``axial``: 1 where ``tau`` holds
    an axial force): every entry finite, ``|moments| <= max_moment``, ``|forces| <=
    max_force``, ``|tip - base| <= reach``; else 1 (the loop's ``envelope_problem`` then says
    why; also for sizes other than these)."""
    m = tau.size
    if tip.size != 3 or E.size != 6 + m:
        return 1
    for j in range(m):
        a = abs(tau[j])
        if not a <= (E[1] if E[6 + j] != 0.0 else E[0]):  # NaN compares false
            return 1
    d2 = 0.0
    for k in range(3):
        d2 += (tip[k] - E[3 + k]) ** 2
    return 0 if math.sqrt(d2) <= E[2] else 1
