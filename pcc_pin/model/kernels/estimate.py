"""The estimator's reading of motion-capture frames (:mod:`pcc_pin.control.estimation`'s
module docstring: the swing's curvature vector, the twist ``2 atan2(q_z, q_w)``, ``delta_L``
from the chord), its differences, filter and the chart's names, in one compiled call."""

from __future__ import annotations

import math

import numpy as np

from .common import _F, _I, _T, _V, NONFINITE, _sig, axial_slot, entry, jit, status
from .curvature import _named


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


@jit
def _sinc(t):
    """``sin(t) / t``, exact at 0 (``kinematics.sinc``)."""
    return math.sin(t) / t if abs(t) > 1e-8 else 1.0 - t * t / 6.0


@jit
def _frames_finite(F):
    """Whether every entry of the frames is finite."""
    for s in range(F.shape[0]):
        for r in range(4):
            for k in range(4):
                if not math.isfinite(F[s, r, k]):
                    return False
    return True


@jit
def read_frames(F, L0, d, kt, prev, has_prev, c, psi):
    """Each segment's coordinates ``c`` (``d`` per segment: the swing's curvature vector, and
    with ``L0`` (its rest lengths) ``delta_L`` from the chord) and twist ``psi`` from the
    world frames ``F`` (n+1, 4, 4) (``estimation``'s module docstring). With ``kt >= 0`` the
    twist is also coordinate ``kt`` of each segment, unwrapped against ``prev`` (the last
    estimate, if ``has_prev``): ``psi_prev + wrap(psi - psi_prev)``, continuous through any
    amount of twist."""
    n = F.shape[0] - 1
    k_ax = axial_slot(d - 1 if kt >= 0 else d)
    R = np.empty((3, 3))
    for i in range(n):
        o = d * i
        for r in range(3):
            for k in range(3):
                R[r, k] = (F[i, 0, r] * F[i + 1, 0, k] + F[i, 1, r] * F[i + 1, 1, k]
                           + F[i, 2, r] * F[i + 1, 2, k])
        dx, dy, dz = R[0, 2], R[1, 2], R[2, 2]
        s = math.hypot(dx, dy)
        theta = math.atan2(s, dz)
        f = theta / s if s > 1e-12 else 1.0  # theta / sin(theta) -> 1 when straight
        c[o], c[o + 1] = f * dx, f * dy
        for k in range(2, d):
            c[o + k] = 0.0
        if k_ax >= 0:  # the chord of the arc: L sinc(theta / 2)
            chord = math.sqrt((F[i + 1, 0, 3] - F[i, 0, 3]) ** 2
                              + (F[i + 1, 1, 3] - F[i, 1, 3]) ** 2
                              + (F[i + 1, 2, 3] - F[i, 2, 3]) ** 2)
            c[o + k_ax] = chord / _sinc(0.5 * theta) - L0[i]
        qz, qw = _quaternion_zw(R)
        psi[i] = _wrap(2.0 * math.atan2(qz, qw))
        if kt >= 0:
            if has_prev:
                psi[i] = prev[o + kt] + _wrap(psi[i] - prev[o + kt])
            c[o + kt] = psi[i]


@jit
def _wrap(a):
    """``a`` in ``[-pi, pi)``."""
    return (a + math.pi) % (2 * math.pi) - math.pi


@entry(_sig(_T, _V, _I, _I, _V, _V))
def e_read_frames(F, L0, d, kt, c, psi):
    """:func:`read_frames` of checked frames (no previous estimate); the status
    (``NONFINITE`` of slot 0)."""
    if not _frames_finite(F):
        return status(0, NONFINITE)
    read_frames(F, L0, d, kt, c, 0, c, psi)
    return 0


#: The estimator's constants ahead of ``L0`` in ``E`` (:func:`e_estimate`).
ESTIMATE_HEAD = 4


@entry(_sig(_T, _F, _F, _V, _V, _V, _V))
def e_estimate(F, dt, a, prev, E, X, out):
    """One estimator update from the world frames ``F`` (n+1, 4, 4): :func:`read_frames`,
    the differences, the filter and the chart's names (nearest ``prev``, the last estimate;
    empty: none). The estimator's constants, packed once: ``E = [chart, kt, eps, straight |
    L0]`` (:data:`ESTIMATE_HEAD` scalars; ``kt`` the twist's slot, -1 without; ``L0`` the
    rest lengths of extensible segments, else empty).

    ``X = [x (m+3) | dx (m+3)]``, ``x = [c | tip]`` as last seen (``m = d n``), is updated in
    place: with ``dt > 0`` ``dx`` becomes ``(x_new - x)/dt`` (``a < 0``) or its low-pass
    ``dx + a (raw - dx)``. ``out = [c | dc | q | dq | q | dq | psi (n) | tip (3) | tip
    velocity (3)]`` (``q, dq`` twice: the estimate kept and the copies handed out).
    Returns ``NONFINITE`` of slot 0 if ``F`` holds NaN or inf (nothing written), else 0.
    """
    n = F.shape[0] - 1
    m = X.size // 2 - 3
    d = m // n
    if not _frames_finite(F):
        return status(0, NONFINITE)
    chart, kt, eps, straight = int(E[0]), int(E[1]), E[2], E[3]
    L0, has_prev = E[ESTIMATE_HEAD:], 1 if prev.size else 0
    o_psi, o_tip = 6 * m, 6 * m + n
    read_frames(F, L0, d, kt, prev, has_prev, out[:m], out[o_psi: o_psi + n])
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
    _named(chart, d, out[:m], out[m: 2 * m], out[:m], 1, prev, has_prev, eps, straight,
           out[2 * m: 3 * m], out[3 * m: 4 * m], out[:m])
    out[4 * m: 6 * m] = out[2 * m: 4 * m]
    return 0
