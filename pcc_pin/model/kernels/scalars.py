"""The per-segment shape scalars of both charts, up to third derivatives (package docstring:
the formulas; :mod:`.tables`: the series)."""

from __future__ import annotations

import math

import numpy as np

from .common import inline, jit
from .tables import (
    PT_BELOW,
    PT_BET0,
    PT_BET1,
    PT_BET2,
    PT_BET3,
    PT_ETA0,
    PT_ETA1,
    PT_ETA2,
    PT_ETA3,
    XY_BELOW,
    XY_BETA,
    XY_BETA_SHORT,
    XY_CB,
    XY_CB_SHORT,
    XY_EB,
    XY_EB_SHORT,
    XY_F,
    XY_F_SHORT,
    XY_G1,
    XY_G1_SHORT,
    XY_G2,
    XY_G2_SHORT,
    XY_G3,
    XY_G3_SHORT,
    XY_HB,
    XY_HB_SHORT,
)

SERIES_PT = PT_BELOW              # |theta| below which phi_theta uses its series
SERIES_XY2 = XY_BELOW * XY_BELOW  # theta^2 below which theta_xy uses its series

_A = np.array
_PT_E0, _PT_E1, _PT_E2, _PT_E3 = _A(PT_ETA0), _A(PT_ETA1), _A(PT_ETA2), _A(PT_ETA3)
_PT_B0, _PT_B1, _PT_B2, _PT_B3 = _A(PT_BET0), _A(PT_BET1), _A(PT_BET2), _A(PT_BET3)
_XY_ALL = (XY_F, XY_G1, XY_G2, XY_G3, XY_BETA, XY_CB, XY_EB, XY_HB)
#: The eight theta_xy series as rows, zero-padded to one length (a zero leading coefficient
#: is harmless in Horner's scheme), evaluated in one interleaved loop.
_XY_TAB = np.zeros((8, max(len(c) for c in _XY_ALL)))
for _k, _c in enumerate(_XY_ALL):
    _XY_TAB[_k, : len(_c)] = _c
_XY_SHORT = max(XY_F_SHORT, XY_G1_SHORT, XY_G2_SHORT, XY_G3_SHORT, XY_BETA_SHORT, XY_CB_SHORT,
                XY_EB_SHORT, XY_HB_SHORT)
#: 1/(2k + j)! for j = 0..8 (rows), k = 0..17: the series of S_j.
_INV_FACT = _A([[1.0 / math.factorial(2 * k + j) for k in range(18)] for j in range(9)])


# ----------------------------------------------------------------------------- shape scalars
@inline
def _horner(c, s):
    acc = c[c.size - 1]
    for k in range(c.size - 2, -1, -1):
        acc = acc * s + c[k]
    return acc


@jit
def _closed3(t):
    """``eta, eta', eta'', eta''', beta, beta', beta'', beta'''`` at ``t`` (closed forms)."""
    sx, cx = math.sin(0.5 * t), math.cos(0.5 * t)
    it = 1.0 / t
    it2 = it * it
    u = 2.0 * it - cx / sx
    u1 = -2.0 * it2 + 0.5 / (sx * sx)
    u2 = 4.0 * it2 * it - 0.5 * cx / (sx * sx * sx)
    u3 = -12.0 * it2 * it2 + (1.0 + 2.0 * cx * cx) / (4.0 * sx * sx * sx * sx)
    w2 = 1.0 + u * u
    iw2 = 1.0 / w2
    e1 = u1 * iw2
    e2 = u2 * iw2 - 2.0 * u * u1 * u1 * iw2 * iw2
    e3 = (u3 * iw2 - (6.0 * u * u1 * u2 + 2.0 * u1 * u1 * u1) * iw2 * iw2
          + 8.0 * u * u * u1 * u1 * u1 * iw2 * iw2 * iw2)
    w = math.sqrt(w2)
    P, P1, P2 = u * u1, u1 * u1 + u * u2, 3.0 * u1 * u2 + u * u3
    w_1 = P / w
    w_2 = P1 / w - P * P / (w * w2)
    w_3 = P2 / w - 3.0 * P * P1 / (w * w2) + 3.0 * P * P * P / (w * w2 * w2)
    g0 = sx * it
    g1 = 0.5 * cx * it - sx * it2
    g2 = -0.25 * sx * it - cx * it2 + 2.0 * sx * it2 * it
    g3 = -0.125 * cx * it + 0.75 * sx * it2 + 3.0 * cx * it2 * it - 6.0 * sx * it2 * it2
    return (math.atan(u), e1, e2, e3, g0 * w, g1 * w + g0 * w_1,
            g2 * w + 2.0 * g1 * w_1 + g0 * w_2,
            g3 * w + 3.0 * g2 * w_1 + 3.0 * g1 * w_2 + g0 * w_3)


@jit
def pt_shapes(t, out):
    """phi_theta's eight shape scalars at bending ``t`` into ``out[0:8]``."""
    if abs(t) < SERIES_PT:
        s = t * t
        out[0] = t * _horner(_PT_E0, s)
        out[1] = _horner(_PT_E1, s)
        out[2] = t * _horner(_PT_E2, s)
        out[3] = _horner(_PT_E3, s)
        out[4] = _horner(_PT_B0, s)
        out[5] = t * _horner(_PT_B1, s)
        out[6] = _horner(_PT_B2, s)
        out[7] = t * _horner(_PT_B3, s)
    else:
        c = _closed3(t)
        for k in range(8):
            out[k] = c[k]


@jit
def xy_theta_functions(s):
    """``(F = f1, G1, G2, G3, beta, Cb, Eb, Hb)`` at ``s = theta^2`` (module doc)."""
    if s < SERIES_XY2:
        T = _XY_TAB
        m = _XY_SHORT if s < 1.0 else T.shape[1]
        a0, a1, a2, a3 = T[0, m - 1], T[1, m - 1], T[2, m - 1], T[3, m - 1]
        a4, a5, a6, a7 = T[4, m - 1], T[5, m - 1], T[6, m - 1], T[7, m - 1]
        for k in range(m - 2, -1, -1):  # eight independent Horner chains
            a0 = a0 * s + T[0, k]
            a1 = a1 * s + T[1, k]
            a2 = a2 * s + T[2, k]
            a3 = a3 * s + T[3, k]
            a4 = a4 * s + T[4, k]
            a5 = a5 * s + T[5, k]
            a6 = a6 * s + T[6, k]
            a7 = a7 * s + T[7, k]
        return a0, a1, a2, a3, a4, a5, a6, a7
    t = math.sqrt(s)
    e = _closed3(t)
    it = 1.0 / t
    it3 = it * it * it
    r1 = e[1] * it - e[0] * it * it  # derivatives of r = eta/t
    r2 = e[2] * it - 2.0 * e[1] * it * it + 2.0 * e[0] * it3
    r3 = e[3] * it - 3.0 * e[2] * it * it + 6.0 * e[1] * it3 - 6.0 * e[0] * it3 * it
    return (0.5 - e[0] * it, -r1 * it, -r2 * it * it + r1 * it3,
            -r3 * it3 + 3.0 * r2 * it3 * it - 3.0 * r1 * it3 * it * it,
            e[4], e[5] * it, e[6] * it * it - e[5] * it3,
            e[7] * it3 - 3.0 * e[6] * it3 * it + 3.0 * e[5] * it3 * it * it)


@inline
def _sj(j, x, m):
    """``S_j(x) = sum_{k<m} (-1)^k x^k / (2k + j)!`` (Horner)."""
    acc = _INV_FACT[j, m - 1]
    for k in range(m - 2, -1, -1):
        acc = _INV_FACT[j, k] - x * acc
    return acc


@inline
def _sj7(x, m):
    """``S_1 .. S_7`` at ``x`` in one loop (seven independent Horner chains)."""
    c = _INV_FACT
    a1, a2, a3, a4 = c[1, m - 1], c[2, m - 1], c[3, m - 1], c[4, m - 1]
    a5, a6, a7 = c[5, m - 1], c[6, m - 1], c[7, m - 1]
    for k in range(m - 2, -1, -1):
        a1 = c[1, k] - x * a1
        a2 = c[2, k] - x * a2
        a3 = c[3, k] - x * a3
        a4 = c[4, k] - x * a4
        a5 = c[5, k] - x * a5
        a6 = c[6, k] - x * a6
        a7 = c[7, k] - x * a7
    return a1, a2, a3, a4, a5, a6, a7


@jit
def xy_joint(f, g1, g2, g3, s, out, o):
    """``qv, qs, s1, s2, s3, d1, d2, d3, dd1, dd2, dd3`` of ``exp(f(theta) w)`` into
    ``out[o:o+11]``, from 2-jets in ``D`` (module doc). The S_j series hold to 1e-17 for
    ``x < 4`` with 18 terms (``alpha < 2``; larger alpha only for theta beyond 2 pi)."""
    x = f * f * s
    X1 = 2.0 * f * (f + g1 * s)
    X2 = 8.0 * f * g1 + 2.0 * s * (g1 * g1 + f * g2)
    m = 9 if x < 0.5 else (13 if x < 3.0 else 18)
    S1, S2, S3, S4, S5, S6, S7 = _sj7(x, m)
    Ax, Axx = 0.5 * (S3 - S2), 0.25 * (3.0 * S5 - 3.0 * S4 + S3)
    Bx, Bxx = 0.5 * (2.0 * S4 - S3), 0.25 * (8.0 * S6 - 5.0 * S5 + S4)
    Cx, Cxx = 0.5 * (3.0 * S5 - S4), 0.25 * (15.0 * S7 - 7.0 * S6 + S5)
    X11 = X1 * X1
    A0, A1, A2 = S1, Ax * X1, Axx * X11 + Ax * X2
    B0, B1, B2 = S2, Bx * X1, Bxx * X11 + Bx * X2
    C0, C1, C2 = S3, Cx * X1, Cxx * X11 + Cx * X2
    f2 = f * f
    q0, q1, q2 = f2, 2.0 * f * g1, 2.0 * (g1 * g1 + f * g2)           # jet of f^2
    c0, c1, c2 = f2 * f, 3.0 * f2 * g1, 6.0 * f * g1 * g1 + 3.0 * f2 * g2  # jet of f^3
    y = 0.25 * x
    my = 9 if y < 0.5 else 13
    out[o] = 0.5 * f * _sj(1, y, my)
    out[o + 1] = 1.0 - y * _sj(2, y, my)
    out[o + 2] = f * A0
    out[o + 3] = g1 + c0 * C0
    out[o + 4] = q0 * B0
    out[o + 5] = f * A1 + g1 * A0
    out[o + 6] = g2 + c0 * C1 + c1 * C0
    out[o + 7] = q0 * B1 + q1 * B0
    out[o + 8] = f * A2 + 2.0 * g1 * A1 + g2 * A0
    out[o + 9] = g3 + c0 * C2 + 2.0 * c1 * C1 + c2 * C0
    out[o + 10] = q0 * B2 + 2.0 * q1 * B1 + q2 * B0


@jit
def xy_segment(s, out, o):
    """The ``NS[THETA_XY]`` scalars of one theta_xy segment at ``s = theta^2``."""
    f, g1, g2, g3, be, cb, eb, hb = xy_theta_functions(s)
    xy_joint(f, g1, g2, g3, s, out, o)
    xy_joint(1.0 - 2.0 * f, -2.0 * g1, -2.0 * g2, -2.0 * g3, s, out, o + 11)
    out[o + 22] = be
    out[o + 23] = cb
    out[o + 24] = eb
    out[o + 25] = hb


@jit
def xy_actuation_scalars(s):
    """``a = sin(t)/t = S_1(s)``, ``g = (t - sin t)/t^3 = S_3(s)`` and ``Da = S_3 - S_2``,
    ``Dg = 3 S_5 - S_4`` at ``s = t^2`` (series below s < 2.25, closed forms above)."""
    if s < 2.25:
        m = 9 if s < 0.5 else 13
        S2, S3, S4, S5 = _sj(2, s, m), _sj(3, s, m), _sj(4, s, m), _sj(5, s, m)
        return _sj(1, s, m), S3, S3 - S2, 3.0 * S5 - S4
    t = math.sqrt(s)
    st, ct = math.sin(t), math.cos(t)
    a = st / t
    g = (t - st) / (s * t)
    return a, g, (ct - a) / s, (1.0 - ct) / (s * s) - 3.0 * g / s


@jit
def xy_solve_pair(x, y, ux, uy, e2):
    """``A_i^-1 (ux, uy)`` of a theta_xy segment at the curvature vector ``(x, y)``: ``A_i =
    [[-g x y, a + g x^2], [-a - g y^2, g x y]]`` (:func:`xy_actuation_scalars`) inverted by its
    adjugate, ``1/det`` regularised as ``det / (det^2 + e2 exp(-det^2/e2))`` (``e2 = eps^2``;
    0: exact; ``det A_i = sin(theta)/theta``)."""
    a, g, _, _ = xy_actuation_scalars(x * x + y * y)
    mm = g * x * y
    a11, a12, a21, a22 = -mm, a + g * x * x, -a - g * y * y, mm
    det = a11 * a22 - a12 * a21
    inv = det / (det * det + e2 * math.exp(-det * det / e2)) if e2 > 0.0 else 1.0 / det
    return (a22 * ux - a12 * uy) * inv, (a11 * uy - a21 * ux) * inv
