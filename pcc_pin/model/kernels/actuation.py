"""The actuation's 2x2 blocks ``A_i(q)`` and the solve ``A(q) tau_a = u`` (both charts; the
maths in :func:`~.dynamics.impedance`)."""

from __future__ import annotations

import math

from .common import _F, _I, _T, _V, PHI_THETA, _check, _check2, _sig, entry, jit
from .scalars import xy_actuation_scalars, xy_solve_pair


@entry(_sig(_I, _V, _T))
def e_actuation_blocks(chart, q, out):
    """``out`` = the 2x2 blocks ``A_i`` (n, 2, 2) of ``A(q)`` at the bending pairs ``q``
    (2n,) (see :func:`impedance`); the status."""
    n = out.shape[0]
    st = _check(q, 2 * n, 0)
    if st:
        return st
    for i in range(n):
        x, y = q[2 * i], q[2 * i + 1]
        if chart == PHI_THETA:
            c, s, st = math.cos(x), math.sin(x), math.sin(y)
            out[i, 0, 0], out[i, 0, 1], out[i, 1, 0], out[i, 1, 1] = -c * st, -s * st, -s, c
        else:
            a, g, _, _ = xy_actuation_scalars(x * x + y * y)
            mm = g * x * y
            out[i, 0, 0], out[i, 0, 1] = -mm, a + g * x * x
            out[i, 1, 0], out[i, 1, 1] = -a - g * y * y, mm
    return 0


@jit
def solve_rows(chart, d, kt, q, u, e2, out):
    """``out = A(q)^-1 u`` per segment of ``d`` coordinates (:func:`e_solve_actuation`'s
    maths, ``e2 = eps^2``): the bending pair's 2x2 solve, the identity on the rows after it
    (an axial row), except the twist's slot ``kt`` (-1: none), which no actuator drives: 0."""
    for i in range(out.size // d):  # (q may be longer: e_control's C = [c | ...])
        o = d * i
        x, y = u[o], u[o + 1]
        for k in range(2, d):
            out[o + k] = 0.0 if k == kt else u[o + k]
        if chart == PHI_THETA:
            phi, st = q[o], math.sin(q[o + 1])
            den = st * st + e2 * math.exp(-st * st / e2) if e2 > 0.0 else st * st
            z = -x * st / den if den > 0.0 else 0.0
            c, s = math.cos(phi), math.sin(phi)
            out[o], out[o + 1] = c * z - s * y, s * z + c * y
        else:
            out[o], out[o + 1] = xy_solve_pair(q[o], q[o + 1], x, y, e2)


@entry(_sig(_I, _I, _I, _V, _V, _F, _V))
def e_solve_actuation(chart, d, kt, q, u, eps, out):
    """``tau_a`` with ``A(q) tau_a = u`` (:func:`solve_rows`: ``d`` coordinates per segment,
    an axial row the identity, the twist's row ``kt`` zero), ``A_i``'s singular factor ``s``
    inverted as ``s / (s^2 + eps^2 exp(-s^2/eps^2))`` (exact to 1e-7 once ``|s| > 4 eps``,
    never above ``0.74/eps``; ``eps = 0``: exact). theta_xy: 2x2 inverses, ``s = det A_i =
    sin(theta)/theta`` (0 at theta = pi). phi_theta: ``A_i^-1 = Rot(phi) diag(-1/sin theta,
    1)``, ``s = sin(theta)`` (0 when straight). ``out`` (m,) = ``tau_a``; returns the status."""
    st = _check2(q, 0, u, 3, q.size)
    if st:
        return st
    solve_rows(chart, d, kt, q, u, eps * eps, out)
    return 0
