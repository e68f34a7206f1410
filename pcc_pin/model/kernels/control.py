"""Compiled per-tick maths of the control layer: the estimator's reading of the frames, the
conversions between ``(phi, theta)`` and the curvature vector, the second-order CLIK step
(eq. 21) and eq. (17)'s PD and ``A^-1``. The maths is the Python reference's, written out:
:mod:`pcc_pin.model.conversions` (names and rates), ``ConfigurationEstimator``, ``TipIK``,
``PccController`` (whose docstrings have the formulas); the tests compare the two.

Constants the Python modules define (``STRAIGHT_BELOW``, ``PHI_RATE_EPS``, the gains) come
in as arguments: the kernels' cache is stamped with this package's sources only.
"""

from __future__ import annotations

import math

import numpy as np

from .common import PHI_THETA, THETA_XY, _check, entry, jit
from .entries import e_tip
from .maps import xy_pullback, xy_rnea_inputs
from .scalars import xy_actuation_scalars

_V = "float64[::1]"
_I = "int64"
_F = "float64"
_T = "float64[:, :, ::1]"


def _sig(*args: str) -> str:
    return "(" + ", ".join(args) + ")"


# ----------------------------------------------------------------------------- conversions
@jit
def pt_to_xy(q, dq, ddq, order, c, dc, ddc):
    """``(phi, theta)`` -> curvature vectors: ``c`` (and ``dc`` if ``order >= 1``, ``ddc`` if
    ``order >= 2``) of ``conversions.phi_theta_to_theta_xy``."""
    for i in range(q.size // 2):
        phi, th = q[2 * i], q[2 * i + 1]
        cp, sp = math.cos(phi), math.sin(phi)
        c[2 * i], c[2 * i + 1] = th * cp, th * sp
        if order >= 1:
            dphi, dth = dq[2 * i], dq[2 * i + 1]
            r, t = dth, th * dphi
            dc[2 * i], dc[2 * i + 1] = r * cp - t * sp, r * sp + t * cp
            if order >= 2:
                r = ddq[2 * i + 1] - th * dphi * dphi
                t = th * ddq[2 * i] + 2.0 * dth * dphi
                ddc[2 * i], ddc[2 * i + 1] = r * cp - t * sp, r * sp + t * cp


@jit
def xy_to_pt(c, dc, ddc, order, prev, has_prev, eps, straight, q, dq, ddq):
    """Curvature vectors -> ``(phi, theta)`` (and rates to ``order``) of
    ``conversions.theta_xy_to_phi_theta``: with ``has_prev`` the names nearest ``prev``
    (``nearest_names``), else ``phi = atan2`` (0 below ``straight``); ``phi`` rates
    regularised by ``eps``."""
    two_pi = 2.0 * math.pi
    for i in range(c.size // 2):
        tx, ty = c[2 * i], c[2 * i + 1]
        th = math.hypot(tx, ty)
        phi = math.atan2(ty, tx)
        if has_prev:
            rp, rt = prev[2 * i], prev[2 * i + 1]
            p1 = phi + two_pi * math.floor((rp - phi) / two_pi + 0.5)
            p2 = phi + math.pi
            p2 = p2 + two_pi * math.floor((rp - p2) / two_pi + 0.5)
            w = max(abs(th), abs(rt)) ** 2
            flip = (th + rt) ** 2 + w * (p2 - rp) ** 2 < (th - rt) ** 2 + w * (p1 - rp) ** 2
            if abs(th) < straight:
                phi = rp
            else:
                phi = p2 if flip else p1
            if flip:
                th = -th
        elif th < straight:
            phi = 0.0
        q[2 * i], q[2 * i + 1] = phi, th
        if order >= 1:
            cp, sp = math.cos(phi), math.sin(phi)
            inv = th / (th * th + eps * eps) if abs(th) >= straight else 0.0
            dx, dy = dc[2 * i], dc[2 * i + 1]
            dth, dphi = cp * dx + sp * dy, inv * (cp * dy - sp * dx)
            dq[2 * i], dq[2 * i + 1] = dphi, dth
            if order >= 2:
                ax, ay = ddc[2 * i], ddc[2 * i + 1]
                ddq[2 * i + 1] = cp * ax + sp * ay + th * dphi * dphi
                ddq[2 * i] = inv * (cp * ay - sp * ax - 2.0 * dth * dphi)


@jit
def _named(chart, c, dc, ddc, order, prev, has_prev, eps, straight, q, dq, ddq):
    """``chart.from_curvature``: copies in theta_xy, :func:`xy_to_pt` in phi_theta."""
    if chart == PHI_THETA:
        xy_to_pt(c, dc, ddc, order, prev, has_prev, eps, straight, q, dq, ddq)
        return
    q[:] = c
    if order >= 1:
        dq[:] = dc
    if order >= 2:
        ddq[:] = ddc


# ----------------------------------------------------------------------------- estimator
@jit
def _quaternion_zw(R):
    """``(q_z, q_w)`` of the rotation ``R`` by Eigen's ``Quaternion(Matrix3)`` (Shepperd's
    method: the branch of the largest of ``trace``, ``R_ii``)."""
    t = R[0, 0] + R[1, 1] + R[2, 2]
    if t > 0.0:
        t = math.sqrt(t + 1.0)
        w = 0.5 * t
        return (R[1, 0] - R[0, 1]) * (0.5 / t), w
    i = 0
    if R[1, 1] > R[0, 0]:
        i = 1
    if R[2, 2] > R[i, i]:
        i = 2
    j = (i + 1) % 3
    k = (j + 1) % 3
    t = math.sqrt(R[i, i] - R[j, j] - R[k, k] + 1.0)
    qv = np.zeros(3)
    qv[i] = 0.5 * t
    t = 0.5 / t
    w = (R[k, j] - R[j, k]) * t
    qv[j] = (R[j, i] + R[i, j]) * t
    qv[k] = (R[k, i] + R[i, k]) * t
    return qv[2], w


@entry(_sig(_I, _T, _F, _F, _V, _I, _F, _F, _V, _V))
def e_estimate(chart, F, dt, a, prev, has_prev, eps, straight, X, out):
    """One estimator update from the world frames ``F`` (n+1, 4, 4) (``estimation``'s
    module docstring: the swing's curvature vector, the twist ``2 atan2(q_z, q_w)``).

    ``X = [x (2n+3) | dx (2n+3)]``, ``x = [c | tip]`` as last seen, is updated in place: with
    ``dt > 0`` ``dx`` becomes ``(x_new - x)/dt`` (``a < 0``) or its low-pass
    ``dx + a (raw - dx)``. ``out = [c | dc | q | dq | q | dq | psi (n) | tip (3) |
    tip velocity (3)]`` (``q, dq`` twice: the attributes and the returned copies).
    Returns 1 if ``F`` holds NaN or inf (nothing written), else 0.
    """
    n = F.shape[0] - 1
    m = 2 * n
    acc = 0.0
    for s in range(n + 1):
        for r in range(4):
            for k in range(4):
                acc += F[s, r, k]
    if not math.isfinite(acc):
        return 1
    R = np.empty((3, 3))
    o_psi, o_tip = 6 * m, 6 * m + n
    for i in range(n):
        for r in range(3):
            for k in range(3):
                R[r, k] = (F[i, 0, r] * F[i + 1, 0, k] + F[i, 1, r] * F[i + 1, 1, k]
                           + F[i, 2, r] * F[i + 1, 2, k])
        dx, dy, dz = R[0, 2], R[1, 2], R[2, 2]
        s = math.hypot(dx, dy)
        theta = math.atan2(s, dz)
        f = theta / s if s > 1e-12 else 1.0  # theta / sin(theta) -> 1 when straight
        out[2 * i], out[2 * i + 1] = f * dx, f * dy
        qz, qw = _quaternion_zw(R)
        psi = 2.0 * math.atan2(qz, qw)
        out[o_psi + i] = (psi + math.pi) % (2 * math.pi) - math.pi
    for k in range(3):
        out[o_tip + k] = F[n, k, 3]
    mx = m + 3
    for k in range(mx):
        x = out[k] if k < m else out[o_tip + k - m]
        if dt > 0.0:
            raw = (x - X[k]) / dt
            X[mx + k] = raw if a < 0.0 else X[mx + k] + a * (raw - X[mx + k])
        X[k] = x
    for k in range(m):
        out[m + k] = X[mx + k]
    for k in range(3):
        out[o_tip + 3 + k] = X[mx + m + k]
    _named(chart, out[:m], out[m: 2 * m], out[:m], 1, prev, has_prev, eps, straight,
           out[2 * m: 3 * m], out[3 * m: 4 * m], out[:m])
    out[4 * m: 6 * m] = out[2 * m: 4 * m]
    return 0


# ----------------------------------------------------------------------------- CLIK (21)
@jit
def clamp(c, theta_max, r1, r2, nr):
    """``ik.clamp_curvature`` of ``c`` in place with the rates ``r1`` (``nr >= 1``) and
    ``r2`` (``nr >= 2``)."""
    for i in range(c.size // 2):
        tx, ty = c[2 * i], c[2 * i + 1]
        th = math.hypot(tx, ty)
        if th < theta_max:
            continue
        ex, ey = tx / th, ty / th
        c[2 * i], c[2 * i + 1] = theta_max * ex, theta_max * ey
        for k in range(nr):
            r = r1 if k == 0 else r2
            o = r[2 * i] * ex + r[2 * i + 1] * ey
            if o > 0.0:
                r[2 * i] -= o * ex
                r[2 * i + 1] -= o * ey


@entry(_sig(_I, _V, _V, _V, _V, _V, _V, _V, _V, _V, _I, _V, _V, _V, _V, _V))
def e_clik(chart, c, dc, p_d, dp_d, ddp_d, tip, vel, bias, prev, has_vel, P, c_rest, J1, W,
           out):
    """One CLIK period (``TipIK.update``) from the desired ``c, dc`` (theta_xy), the tip
    targets ``p_d, dp_d, ddp_d``, the measured ``tip`` (and velocity ``vel`` if
    ``has_vel``), the tip bias ``dJ/dt dc`` and the joint Jacobians ``J1`` at ``c`` (``W``
    at ``c``); ``P = [kp, kd, lambda^2, k_null, k_rest, theta_max, dt, eps, straight]``.

    ``out = [c | dc | ddc | q | dq | ddq | q | dq]`` (new, the chart's names nearest ``prev``;
    ``q, dq`` twice: the attributes and the returned copies). Slots: 0 ``c``, 1 ``dc``,
    3 the 3-vectors (size 3, finite)."""
    m = c.size
    _check(c, m, 0)
    _check(dc, m, 1)
    _check(p_d, 3, 3)
    _check(dp_d, 3, 3)
    _check(ddp_d, 3, 3)
    _check(tip, 3, 3)
    _check(vel, 3, 3)
    kp, kd, lam2, knull, krest, theta_max, dt = P[0], P[1], P[2], P[3], P[4], P[5], P[6]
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
    M = np.empty((3, 3))
    for r in range(3):
        for s in range(3):
            v = 0.0
            for k in range(m):
                v += J[r, k] * J[s, k]
            M[r, s] = v
    # (M + lam2 I)^-1 by its adjugate (ik._inverse_spd3)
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
        z[k] = -knull * dc[k] - krest * (c[k] - c_rest[k])
    b = np.empty(3)  # a - J z: ddc = Jp a + z - Jp J z = Jp (a - J z) + z
    for r in range(3):
        v = 0.0
        for k in range(m):
            v += J[r, k] * z[k]
        b[r] = v
    y, y2 = np.empty(3), np.empty(3)
    for r in range(3):
        y[r] = Mi[r, 0] * a[0] + Mi[r, 1] * a[1] + Mi[r, 2] * a[2]
        y2[r] = Mi[r, 0] * b[0] + Mi[r, 1] * b[1] + Mi[r, 2] * b[2]
    nc, ndc, nddc = out[:m], out[m: 2 * m], out[2 * m: 3 * m]
    for k in range(m):
        jp = J[0, k] * y[0] + J[1, k] * y[1] + J[2, k] * y[2]
        jz = J[0, k] * y2[0] + J[1, k] * y2[1] + J[2, k] * y2[2]
        nddc[k] = jp + z[k] - jz
        ndc[k] = dc[k] + dt * nddc[k]
        nc[k] = c[k] + dt * ndc[k]
    clamp(nc, theta_max, ndc, nddc, 2)
    _named(chart, nc, ndc, nddc, 2, prev, 1, P[7], P[8], out[3 * m: 4 * m],
           out[4 * m: 5 * m], out[5 * m: 6 * m])
    out[6 * m: 8 * m] = out[3 * m: 5 * m]


# ----------------------------------------------------------------------------- (17)
@entry(_sig(_I, _V, _V, _V, _V, _V, _V, _V, _V))
def k_control_inputs(chart, q, dq, q_des, dq_des, ddq_des, W, W2, C):
    """``C = [c | dc | c_d | dc_d | ddc_d]`` (curvature vectors of the arguments, given in
    ``chart``), then the feed-forward's RNEA inputs on the theta_xy robot
    (``k_feedforward_inputs``): ``W`` at ``(c, (dc + dc_d)/2, ddc_d)``, ``W2`` at
    ``(c, (dc - dc_d)/2, 0)``. Slots: 0 ``q``/``q_des``, 1 the rates, 2 ``ddq_des``."""
    m = q.size
    _check(q, m, 0)
    _check(dq, m, 1)
    _check(q_des, m, 0)
    _check(dq_des, m, 1)
    _check(ddq_des, m, 2)
    c, dc, cd, dcd, ddcd = (C[:m], C[m: 2 * m], C[2 * m: 3 * m], C[3 * m: 4 * m],
                            C[4 * m: 5 * m])
    if chart == PHI_THETA:
        pt_to_xy(q, dq, dq, 1, c, dc, dc)
        pt_to_xy(q_des, dq_des, ddq_des, 2, cd, dcd, ddcd)
    else:
        c[:], dc[:], cd[:], dcd[:], ddcd[:] = q, dq, q_des, dq_des, ddq_des
    plus, minus = np.empty(m), np.empty(m)
    for k in range(m):
        plus[k] = 0.5 * (dc[k] + dcd[k])
        minus[k] = 0.5 * (dc[k] - dcd[k])
    xy_rnea_inputs(c, plus, ddcd, W)
    xy_rnea_inputs(c, minus, np.zeros(m), W2)


@entry(_sig(_I, _V, _V, _V, _V, _V, _V, _V, _V, _V, _F, _V))
def e_control(gains, C, f, f2, W, kp, kd, k, K1, D1, eps, out):
    """Eq. (17) in the curvature vector (``PccController``'s docstring) from
    ``C = [c | dc | c_d | dc_d | ddc_d]`` and the two feed-forward RNEAs ``f, f2`` (``W`` at
    ``c``): ``u = Jm^T (f - f2) + K c_d + D dc_d + Kp (c_d - c) + Kd (dc_d - dc)`` with the
    gains ``kp, kd`` (2n) of chart ``gains`` read as curvature gains
    (``chart.curvature_gains``; ``k`` the segments' stiffnesses), then ``out = A(c)^-1 u`` per
    segment with the regularised ``1/det`` (``eps``). ``K1, D1``: flat ``K`` and ``D``."""
    m = out.size
    n = m // 2
    c, dc, cd, dcd = C[:m], C[m: 2 * m], C[2 * m: 3 * m], C[3 * m: 4 * m]
    d = np.empty(f.size)
    for r in range(f.size):
        d[r] = f[r] - f2[r]
    u = np.empty(m)
    xy_pullback(c, d, W, u)
    for r in range(m):
        v = 0.0
        for s in range(m):
            v += K1[r * m + s] * cd[s] + D1[r * m + s] * dcd[s]
        u[r] += v
    e2 = eps * eps
    for i in range(n):
        x, y = c[2 * i], c[2 * i + 1]
        ex, ey = cd[2 * i] - x, cd[2 * i + 1] - y
        vx, vy = dcd[2 * i] - dc[2 * i], dcd[2 * i + 1] - dc[2 * i + 1]
        if gains == PHI_THETA:
            th = math.hypot(x, y)
            cp, sp = (x / th, y / th) if th > 0.0 else (1.0, 0.0)
            t, r = kp[2 * i] - k[i], kp[2 * i + 1]
            p00, p11, p01 = t * sp * sp + r * cp * cp, t * cp * cp + r * sp * sp, (r - t) * cp * sp
            t, r = kd[2 * i], kd[2 * i + 1]
            d00, d11, d01 = t * sp * sp + r * cp * cp, t * cp * cp + r * sp * sp, (r - t) * cp * sp
        else:
            p00, p11, p01 = kp[2 * i], kp[2 * i + 1], 0.0
            d00, d11, d01 = kd[2 * i], kd[2 * i + 1], 0.0
        ux = u[2 * i] + (p00 * ex + p01 * ey) + (d00 * vx + d01 * vy)
        uy = u[2 * i + 1] + (p01 * ex + p11 * ey) + (d01 * vx + d11 * vy)
        a, g, _, _ = xy_actuation_scalars(x * x + y * y)
        mm = g * x * y
        a11, a12, a21, a22 = -mm, a + g * x * x, -a - g * y * y, mm
        det = a11 * a22 - a12 * a21
        inv = det / (det * det + e2 * math.exp(-det * det / e2)) if e2 > 0.0 else 1.0 / det
        out[2 * i], out[2 * i + 1] = (a22 * ux - a12 * uy) * inv, (a11 * uy - a21 * ux) * inv
