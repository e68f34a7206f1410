"""The conversions between ``(phi, theta)`` and the curvature vector ``(theta_x, theta_y)``
per segment, with rates (:mod:`pcc_pin.model.conversions` has the formulas and the naming
rule), for ``d`` coordinates per segment: the entries after the bending pair are
chart-independent and pass through unchanged."""

from __future__ import annotations

import math

from .common import _F, _I, _V, PHI_THETA, _check, _sig, entry, jit


@jit
def nearest_name(phi, th, rp, rt, straight):
    """Of the names ``(phi + 2 pi k, th)``, ``(phi + pi + 2 pi k, -th)`` of a shape, the one
    nearest ``(rp, rt)`` in ``(th - rt)^2 + w (phi - rp)^2``, ``w = max(|th|, |rt|)^2``
    (``conversions``' module docstring); a segment straighter than ``straight`` keeps ``rp``.
    Returns ``(phi, th, flipped)`` (flipped: the second form, where a theta rate changes
    sign; never when straight)."""
    two_pi = 2.0 * math.pi
    p1 = phi + two_pi * math.floor((rp - phi) / two_pi + 0.5)
    p2 = phi + math.pi
    p2 = p2 + two_pi * math.floor((rp - p2) / two_pi + 0.5)
    w = max(abs(th), abs(rt)) ** 2
    flip = (th + rt) ** 2 + w * (p2 - rp) ** 2 < (th - rt) ** 2 + w * (p1 - rp) ** 2
    if abs(th) < straight:
        return rp, -th if flip else th, False
    if flip:
        return p2, -th, True
    return p1, th, False


@jit
def _rest(d, x, y, o):
    """Copy the entries after the bending pair of segment offset ``o`` from ``x`` to ``y``."""
    for k in range(2, d):
        y[o + k] = x[o + k]


@jit
def pt_to_xy(q, dq, ddq, order, d, c, dc, ddc):
    """``(phi, theta)`` -> curvature vectors: ``c`` (and ``dc`` if ``order >= 1``, ``ddc`` if
    ``order >= 2``) of ``conversions.phi_theta_to_theta_xy``, ``d`` entries per segment."""
    for i in range(q.size // d):
        o = d * i
        phi, th = q[o], q[o + 1]
        cp, sp = math.cos(phi), math.sin(phi)
        c[o], c[o + 1] = th * cp, th * sp
        _rest(d, q, c, o)
        if order >= 1:
            dphi, dth = dq[o], dq[o + 1]
            r, t = dth, th * dphi
            dc[o], dc[o + 1] = r * cp - t * sp, r * sp + t * cp
            _rest(d, dq, dc, o)
            if order >= 2:
                r = ddq[o + 1] - th * dphi * dphi
                t = th * ddq[o] + 2.0 * dth * dphi
                ddc[o], ddc[o + 1] = r * cp - t * sp, r * sp + t * cp
                _rest(d, ddq, ddc, o)


@jit
def xy_to_pt(c, dc, ddc, order, d, prev, has_prev, eps, straight, q, dq, ddq):
    """Curvature vectors -> ``(phi, theta)`` (and rates to ``order``) of
    ``conversions.theta_xy_to_phi_theta``: with ``has_prev`` the names nearest ``prev``
    (``nearest_names``), else ``phi = atan2`` (0 below ``straight``); ``phi`` rates
    regularised by ``eps``; ``d`` entries per segment."""
    for i in range(c.size // d):
        o = d * i
        tx, ty = c[o], c[o + 1]
        th = math.hypot(tx, ty)
        phi = math.atan2(ty, tx)
        if has_prev:
            phi, th, _ = nearest_name(phi, th, prev[o], prev[o + 1], straight)
        elif th < straight:
            phi = 0.0
        q[o], q[o + 1] = phi, th
        _rest(d, c, q, o)
        if order >= 1:
            cp, sp = math.cos(phi), math.sin(phi)
            inv = th / (th * th + eps * eps) if abs(th) >= straight else 0.0
            dx, dy = dc[o], dc[o + 1]
            dth, dphi = cp * dx + sp * dy, inv * (cp * dy - sp * dx)
            dq[o], dq[o + 1] = dphi, dth
            _rest(d, dc, dq, o)
            if order >= 2:
                ax, ay = ddc[o], ddc[o + 1]
                ddq[o + 1] = cp * ax + sp * ay + th * dphi * dphi
                ddq[o] = inv * (cp * ay - sp * ax - 2.0 * dth * dphi)
                _rest(d, ddc, ddq, o)


@jit
def _named(chart, d, c, dc, ddc, order, prev, has_prev, eps, straight, q, dq, ddq):
    """``chart.from_curvature``: copies in theta_xy, :func:`xy_to_pt` in phi_theta."""
    if chart == PHI_THETA:
        xy_to_pt(c, dc, ddc, order, d, prev, has_prev, eps, straight, q, dq, ddq)
        return
    q[:] = c
    if order >= 1:
        dq[:] = dc
    if order >= 2:
        ddq[:] = ddc


@entry(_sig(_V, _V, _V, _I, _I, _V, _V, _V))
def k_pt_to_xy(q, dq, ddq, order, d, c, dc, ddc):
    """:func:`pt_to_xy` (``q`` and the rates to ``order`` finite; the status)."""
    m = q.size
    st = 0
    for x, slot in ((q, 0), (dq, 1), (ddq, 2)):
        if not st and slot <= order:
            st = _check(x, m, slot)
    if st:
        return st
    pt_to_xy(q, dq, ddq, order, d, c, dc, ddc)
    return 0


@entry(_sig(_V, _V, _V, _I, _I, _V, _I, _F, _F, _V, _V, _V))
def k_xy_to_pt(c, dc, ddc, order, d, prev, has_prev, eps, straight, q, dq, ddq):
    """:func:`xy_to_pt` (``c``, the rates to ``order`` and ``prev`` if ``has_prev`` finite;
    the status, slot 3 for ``prev``)."""
    m = c.size
    st = 0
    for x, slot in ((c, 0), (dc, 1), (ddc, 2), (prev, 3)):
        if not st and (slot <= order or (slot == 3 and has_prev)):
            st = _check(x, m, slot)
    if st:
        return st
    xy_to_pt(c, dc, ddc, order, d, prev, has_prev, eps, straight, q, dq, ddq)
    return 0


@entry(_sig(_V, _V, _V, _F, _V, _V))
def k_rename(q, dq, ref, straight, out_q, out_dq):
    """``(q, dq)`` in ``(phi, theta)`` pairs under the names nearest ``ref``
    (:func:`nearest_name`; a flipped name's theta rate changes sign); the status."""
    m = q.size
    st = 0
    for x, slot in ((q, 0), (dq, 1), (ref, 3)):
        if not st:
            st = _check(x, m, slot)
    if st:
        return st
    for i in range(m // 2):
        phi, th, flip = nearest_name(q[2 * i], q[2 * i + 1], ref[2 * i], ref[2 * i + 1],
                                     straight)
        out_q[2 * i], out_q[2 * i + 1] = phi, th
        out_dq[2 * i] = dq[2 * i]
        out_dq[2 * i + 1] = -dq[2 * i + 1] if flip else dq[2 * i + 1]
    return 0
