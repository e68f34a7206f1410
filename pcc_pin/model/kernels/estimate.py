"""The estimator's reading of motion-capture frames (:mod:`pcc_pin.control.estimation`'s
module docstring: the swing's curvature vector, or the bends from the segment ends, the twist
``2 atan2(q_z, q_w)``, ``delta_L`` from the chord), its differences, filter and the chart's
names, in one compiled call."""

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
    # q_z is the i-th (0.5 t), j-th or k-th component of the vector part
    if i == 2:
        qz = 0.5 * t
    elif j == 2:
        qz = (R[j, i] + R[i, j]) * (0.5 / t)
    else:
        qz = (R[k, i] + R[i, k]) * (0.5 / t)
    return qz, (R[k, j] - R[j, k]) * (0.5 / t)


@jit
def _sinc(t):
    """``sin(t) / t``, exact at 0."""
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
def read_frames(F, L0, d, kt, pos, prev, has_prev, c, psi, W):
    """Each segment's coordinates ``c`` (``d`` per segment: the swing's curvature vector, and
    with ``L0`` (its rest lengths) ``delta_L`` from the chord) and twist ``psi`` from the
    world frames ``F`` (n+1, 4, 4) (``estimation``'s module docstring), in one pass. The bend
    is read from the relative rotation ``R^i_{i-1}`` or, with ``pos``, from the segment ends
    seen from the arc chain's own frame (:func:`_chord_bend`); the twist is always the
    measured ``R^i_{i-1}``'s. With ``kt >= 0`` the twist is also coordinate ``kt`` of each
    segment, unwrapped against ``prev`` (the last estimate, if ``has_prev``):
    ``psi_prev + wrap(psi - psi_prev)``, continuous through any amount of twist. ``W``
    (2, 3, 3): scratch (``R^i_{i-1}`` measured; the arc chain's rotation)."""
    n = F.shape[0] - 1
    k_ax = axial_slot(d - 1 if kt >= 0 else d)
    M, C = W[0], W[1]
    if pos:
        C[:] = F[0, :3, :3]
    for i in range(n):
        o = d * i
        for r in range(3):
            for k in range(3):
                M[r, k] = (F[i, 0, r] * F[i + 1, 0, k] + F[i, 1, r] * F[i + 1, 1, k]
                           + F[i, 2, r] * F[i + 1, 2, k])
        if pos:
            theta, c[o], c[o + 1] = _chord_bend(F, i, C)
        else:
            dx, dy, dz = M[0, 2], M[1, 2], M[2, 2]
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
        qz, qw = _quaternion_zw(M)
        psi[i] = _wrap(2.0 * math.atan2(qz, qw))
        if kt >= 0:
            if has_prev:
                psi[i] = prev[o + kt] + _wrap(psi[i] - prev[o + kt])
            c[o + kt] = psi[i]


@jit
def _chord_bend(F, i, C):
    """``(theta, theta_x, theta_y)`` of segment ``i + 1`` read from its measured ends, and the
    arc chain's rotation ``C`` (3, 3) moved on to its end (in place). An arc of curvature
    vector ``theta (cos a, sin a)`` from a frame ``C`` has its end at ``C L/theta ((1 - cos
    theta) (cos a, sin a), sin theta)``: its chord leaves ``C``'s z axis by ``theta / 2`` in
    the bending plane. So, with ``r = C^T (p_{i+1} - p_i)``::

        theta = 2 atan2(|r_xy|, r_z),   (theta_x, theta_y) = theta r_xy / |r_xy|,
        C <- C exp([w]),                 w = (-theta_y, theta_x, 0)

    (``C`` starts at the base's rotation). Each arc's chord is then parallel to the body's,
    whatever the body's end rotations (a link chain's shape off the arcs, its twist): the
    arcs' segment ends sit on the body's up to the chords' lengths. On an exact PCC body this
    is its own reading."""
    d0 = F[i + 1, 0, 3] - F[i, 0, 3]
    d1 = F[i + 1, 1, 3] - F[i, 1, 3]
    d2 = F[i + 1, 2, 3] - F[i, 2, 3]
    r0 = C[0, 0] * d0 + C[1, 0] * d1 + C[2, 0] * d2
    r1 = C[0, 1] * d0 + C[1, 1] * d1 + C[2, 1] * d2
    r2 = C[0, 2] * d0 + C[1, 2] * d1 + C[2, 2] * d2
    rho = math.sqrt(r0 * r0 + r1 * r1)
    if not rho > 0.0:
        return 0.0, 0.0, 0.0
    th = 2.0 * math.atan2(rho, r2)
    ax, ay = -r1 / rho, r0 / rho
    s, v = math.sin(th), 1.0 - math.cos(th)
    # exp([w]) about (ax, ay, 0) by th (Rodrigues)
    E00, E01, E02 = 1.0 - v * ay * ay, v * ax * ay, s * ay
    E10, E11, E12 = v * ax * ay, 1.0 - v * ax * ax, -s * ax
    E20, E21, E22 = -s * ay, s * ax, 1.0 - v
    for a in range(3):
        x, y, z = C[a, 0], C[a, 1], C[a, 2]
        C[a, 0] = x * E00 + y * E10 + z * E20
        C[a, 1] = x * E01 + y * E11 + z * E21
        C[a, 2] = x * E02 + y * E12 + z * E22
    f = th / rho
    return th, f * r0, f * r1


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
    read_frames(F, L0, d, kt, 0, c, 0, c, psi, np.empty((2, 3, 3)))
    return 0


#: The estimator's constants ahead of ``L0`` in ``E`` (:func:`e_estimate`).
ESTIMATE_HEAD = 5
#: The scratch after the state in ``X`` (:func:`e_estimate`): two 3x3 rotations.
SCRATCH = 18


@entry(_sig(_T, _F, _F, _V, _V, _V, _V))
def e_estimate(F, dt, a, prev, E, X, out):
    """One estimator update from the world frames ``F`` (n+1, 4, 4): :func:`read_frames`,
    the differences, the filter and the chart's names (nearest ``prev``, the last estimate;
    empty: none). The estimator's constants, packed once: ``E = [chart, kt, eps, straight,
    pos | L0]`` (:data:`ESTIMATE_HEAD` scalars; ``kt`` the twist's slot, -1 without; ``pos``
    1 to read the bends from the segment ends; ``L0`` the rest lengths of extensible
    segments, else empty).

    ``X = [x (m+3) | dx (m+3) | scratch (SCRATCH)]``, ``x = [c | tip]`` as last seen
    (``m = d n``), is updated in place: with ``dt > 0`` ``dx`` becomes ``(x_new - x)/dt``
    (``a < 0``) or its low-pass ``dx + a (raw - dx)``. ``out = [c | dc | q | dq | q | dq |
    psi (n) | tip (3) | tip velocity (3)]`` (``q, dq`` twice: the estimate kept and the
    copies handed out).
    Returns ``NONFINITE`` of slot 0 if ``F`` holds NaN or inf (nothing written), else 0.
    """
    n = F.shape[0] - 1
    mx = (X.size - SCRATCH) // 2
    m = mx - 3
    d = m // n
    if not _frames_finite(F):
        return status(0, NONFINITE)
    chart, kt, eps, straight, pos = int(E[0]), int(E[1]), E[2], E[3], int(E[4])
    L0, has_prev = E[ESTIMATE_HEAD:], 1 if prev.size else 0
    o_psi, o_tip = 6 * m, 6 * m + n
    read_frames(F, L0, d, kt, pos, prev, has_prev, out[:m], out[o_psi: o_psi + n],
                X[2 * mx:].reshape((2, 3, 3)))
    for k in range(3):
        out[o_tip + k] = F[n, k, 3]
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
