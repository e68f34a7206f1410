"""Points of the backbone at any arc length: closed-form position and Jacobians.

A point at the fraction ``u`` in [0, 1] of segment ``i``'s arc (arc length ``s = u L_i``, a
material point: it stays at ``u`` when the segment elongates) lies on the sub-arc of length
``u L`` and curvature vector ``u c`` (``c = (theta_x, theta_y)``, :mod:`.kinematics`)::

    p = o_{i-1} + R_{i-1} p_seg(u c, u L),
    p_seg(c, L) = L [theta_x S_2(t^2), theta_y S_2(t^2), S_1(t^2)],     t = |c|,

with ``S_j(x) = sum_k (-1)^k x^k / (2k + j)!`` (``S_1 = sin t / t``, ``S_2 = (1 - cos t)/t^2``,
``S_3 = (t - sin t)/t^3``, ``S_4 = (t^2/2 - 1 + cos t)/t^4``) and ``S_{i-1} = (R, o)`` the chain
of whole segments before it. Its frame turns by ``R(s) = R_{i-1} exp(u [w])``,
``w = (-theta_y, theta_x, 0)``.

Jacobians, world axes, per coordinate of segment ``j`` (``e_x = (0, 1, 0)``,
``e_y = (-1, 0, 0)``: ``dw/dtheta_x``, ``dw/dtheta_y``):

* ``j < i``: segment ``j`` moves everything beyond it rigidly with the twist
  ``omega = R_{j-1} J_l(w_j) e``, ``v_o = R_{j-1} dp_seg/dq_j`` at ``o_j``: the point moves by
  ``v_o + omega x (p - o_j)``; on ``delta_L_j``: ``omega = 0``, ``v_o = R_{j-1} p_seg / L_j``.
* ``j = i``: ``dp/dtheta = u R_{i-1} dp_seg/dc`` at ``(u c, u L)``, ``omega = u R_{i-1}
  J_l(u w) e``; on ``delta_L_i``: ``dp = R_{i-1} p_seg(u c, u L) / L``, ``omega = 0``.

with ``J_l(w) = I + S_2 [w] + S_3 [w]^2`` the left Jacobian of SO(3) (``dR R^T = [J_l dw]``)
and, writing ``D = (1/t) d/dt = 2 d/dx`` (``dS_j/dx = (j S_{j+2} - S_{j+1})/2``),

    dp_seg/dtheta_x = L [S_2 + theta_x^2 D S_2, theta_x theta_y D S_2, theta_x D S_1],
    D S_1 = S_3 - S_2,  D S_2 = 2 S_4 - S_3     (and symmetrically in theta_y).

The ``S_j`` are evaluated by their series below ``t < 2`` (no cancellation) and in closed
form above: relative accuracy ~1e-15. Everything is exact at ``theta = 0``. A force ``f``
[N] at the point and a moment ``m`` [N m] on its cross-section do the virtual work
``(J_p^T f + J_w^T m) . qd``: the generalised force of a load on the backbone.

Twisting arms: ``S_j = S_{j-1} T_arc Rz(psi_j)``, and the cross-section at ``u`` turns by
``u psi_i`` (``rot = R_{i-1} exp(u [w]) Rz(u psi_i)``; the backbone itself does not move).
On ``psi_j``, ``j < i``: ``omega = z_j`` (``S_j``'s z axis), ``v = z_j x (p - o_j)``; on
``psi_i``: ``omega = u z(s)`` (the tangent there), ``v = 0``. Arms in
``phi_theta`` get their Jacobians through the chart's chain rule (``dc/dq`` from
``chart.to_curvature(q, dq)``, linear in ``dq``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from ..errors import ParameterError, ShapeError
from ..validation import as_vector

if TYPE_CHECKING:
    from .arm import SoftArm

#: Below this bending angle [rad] the ``S_j`` are summed as series (terms to ``x^SERIES``).
SERIES_BELOW = 2.0
SERIES = 24


@nb.njit(cache=True)
def arc_functions(t: float) -> tuple[float, float, float, float]:  # pragma: no cover - jit
    """``(S_1, S_2, S_3, S_4)`` (module docstring) at the angle ``t`` [rad]."""
    t = abs(t)
    if t < SERIES_BELOW:
        x = -t * t
        s1, s2, s3, s4 = _C[SERIES, 0], _C[SERIES, 1], _C[SERIES, 2], _C[SERIES, 3]
        for k in range(SERIES - 1, -1, -1):  # Horner in x
            s1, s2, s3, s4 = s1 * x + _C[k, 0], s2 * x + _C[k, 1], s3 * x + _C[k, 2], \
                s4 * x + _C[k, 3]
        return s1, s2, s3, s4
    s, c = math.sin(t), math.cos(t)
    return s / t, (1.0 - c) / t ** 2, (t - s) / t ** 3, (0.5 * t * t - 1.0 + c) / t ** 4


#: ``1 / (2k + j)!`` for ``k = 0 .. SERIES`` (rows), ``j = 1 .. 4`` (columns).
_C = np.array([[1.0 / math.factorial(2 * k + j) for j in range(1, 5)]
               for k in range(SERIES + 1)])


@nb.njit(cache=True)
def _arc_point(tx, ty, L, p):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """``p_seg`` (3,) of the arc of curvature ``(tx, ty)`` and length ``L`` into ``p``;
    returns ``(S_1, S_2, S_3, S_4)`` at its angle (module docstring)."""
    s1, s2, s3, s4 = arc_functions(math.hypot(tx, ty))
    p[0], p[1], p[2] = L * tx * s2, L * ty * s2, L * s1
    return s1, s2, s3, s4


@nb.njit(cache=True)
def _exp(tx, ty, a, b, out):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """``out = I + a [w] + b [w]^2`` (3, 3), ``w = (-ty, tx, 0)``: the arc's rotation
    (``a, b = S_1, S_2``) or its left Jacobian ``J_l`` (``S_2, S_3``)."""
    w0, w1 = -ty, tx
    t2 = tx * tx + ty * ty
    for r in range(3):
        for c in range(3):
            wr = w0 if r == 0 else (w1 if r == 1 else 0.0)
            wc = w0 if c == 0 else (w1 if c == 1 else 0.0)
            W = 0.0  # [w]_rc: the only non-zero entries are (0, 2), (1, 2) and their opposites
            if r == 0 and c == 2:
                W = w1
            elif r == 1 and c == 2:
                W = -w0
            elif r == 2 and c == 0:
                W = -w1
            elif r == 2 and c == 1:
                W = w0
            W2 = wr * wc - (t2 if r == c else 0.0)
            out[r, c] = (1.0 if r == c else 0.0) + a * W + b * W2


@nb.njit(cache=True)
def _arc(tx, ty, L, p, dp, R, Jl):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """The arc of curvature ``(tx, ty)`` and length ``L``: ``p_seg`` (3,), ``dp_seg/dc``
    (3, 2), ``R`` and ``J_l`` (3, 3), written in place (module docstring)."""
    s1, s2, s3, s4 = _arc_point(tx, ty, L, p)
    d1, d2 = s3 - s2, 2.0 * s4 - s3
    dp[0, 0], dp[1, 0], dp[2, 0] = L * (s2 + tx * tx * d2), L * tx * ty * d2, L * tx * d1
    dp[0, 1], dp[1, 1], dp[2, 1] = L * tx * ty * d2, L * (s2 + ty * ty * d2), L * ty * d1
    _exp(tx, ty, s1, s2, R)
    _exp(tx, ty, s2, s3, Jl)


@nb.njit(cache=True)
def _times(A, B, out):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """``out = A B`` for a (3, 3) ``A`` and a (3, k) ``B`` (no temporaries)."""
    for a in range(3):
        for b in range(B.shape[1]):
            out[a, b] = A[a, 0] * B[0, b] + A[a, 1] * B[1, b] + A[a, 2] * B[2, b]


@nb.njit(cache=True)
def _scratch():  # noqa: ANN202  # pragma: no cover - jit
    """Work arrays of one arc: ``p_seg`` (3, 1), ``dp_seg/dc`` (3, 2), ``R``, ``J_l``,
    ``J_l [e_x, e_y]`` (3, 2) and a rotated ``p_seg`` (3, 1)."""
    return (np.empty((3, 1)), np.empty((3, 2)), np.empty((3, 3)), np.empty((3, 3)),
            np.empty((3, 2)), np.empty((3, 1)))


@nb.njit(cache=True)
def _turn(R, a):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """``R <- R Rz(a)`` in place (nothing for ``a = 0``): a cross-section's twist."""
    if a == 0.0:
        return
    c, s = math.cos(a), math.sin(a)
    for r in range(3):
        x, y = R[r, 0], R[r, 1]
        R[r, 0], R[r, 1] = c * x + s * y, c * y - s * x


@nb.njit(cache=True)
def _link(Rb, ob, j, R, p, psi, Rp):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """``S_{j+1}`` from ``S_j`` (``Rb`` (n + 1, 3, 3), ``ob`` (n + 1, 3)) through the arc of
    rotation ``R`` and chord ``p`` (3, 1), turned by the twist ``psi``; ``Rp = R_j p``."""
    _times(Rb[j], R, Rb[j + 1])
    _turn(Rb[j + 1], psi)
    _times(Rb[j], p, Rp)
    for a in range(3):
        ob[j + 1, a] = ob[j, a] + Rp[a, 0]


@nb.njit(cache=True)
def _chain(curv, L, psi, R0, o0):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """The whole segments' frames ``S_0 .. S_n`` (``R`` (n + 1, 3, 3), ``o`` (n + 1, 3)) of
    the arcs ``curv`` (n, 2) of lengths ``L`` and twists ``psi`` (n,) from ``S_0 = (R0,
    o0)``, and per segment ``j`` the rigid motion of everything beyond it per coordinate
    (module docstring): ``omega = R_{j-1} J_l e`` (n, 3, 2), ``v_o = R_{j-1} dp_seg/dc``
    (n, 3, 2) and, per ``delta_L``, ``R_{j-1} p_seg / L`` (n, 3)."""
    n = L.size
    Rb = np.empty((n + 1, 3, 3))
    ob = np.empty((n + 1, 3))
    Rb[0], ob[0] = R0, o0
    om = np.empty((n, 3, 2))
    vo = np.empty((n, 3, 2))
    vl = np.empty((n, 3))
    p, dp, R, Jl, JD, Rp = _scratch()
    for j in range(n):
        _arc(curv[j, 0], curv[j, 1], L[j], p[:, 0], dp, R, Jl)
        _link(Rb, ob, j, R, p, psi[j], Rp)
        for a in range(3):
            vl[j, a] = Rp[a, 0] / L[j]
            JD[a, 0], JD[a, 1] = Jl[a, 1], -Jl[a, 0]
        _times(Rb[j], JD, om[j])
        _times(Rb[j], dp, vo[j])
    return Rb, ob, om, vo, vl


@nb.njit(cache=True)
def _frames(curv, L, psi, R0, o0):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """The frames ``(R, o)`` of :func:`_chain` alone (no Jacobians)."""
    n = L.size
    Rb = np.empty((n + 1, 3, 3))
    ob = np.empty((n + 1, 3))
    Rb[0], ob[0] = R0, o0
    p, R, Rp = np.empty((3, 1)), np.empty((3, 3)), np.empty((3, 1))
    for j in range(n):
        s1, s2 = _arc_point(curv[j, 0], curv[j, 1], L[j], p[:, 0])[:2]
        _exp(curv[j, 0], curv[j, 1], s1, s2, R)
        _link(Rb, ob, j, R, p, psi[j], Rp)
    return Rb, ob


@nb.njit(cache=True)
def _position(curv, L, Rb, ob, i, u, p, out):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """``out`` (3,): the point at ``u`` of segment ``i + 1`` (0-based ``i``) on the arcs
    ``curv``, ``L`` with the frames ``Rb``, ``ob`` of :func:`_frames` (``p`` (3,) scratch):
    the position of :func:`_points`, to the bit."""
    _arc_point(u * curv[i, 0], u * curv[i, 1], u * L[i], p)
    Ri = Rb[i]
    for a in range(3):
        out[a] = ob[i, a] + (Ri[a, 0] * p[0] + Ri[a, 1] * p[1] + Ri[a, 2] * p[2])


@nb.njit(cache=True)
def _positions(curv, L, psi, R0, o0, seg, u, pos):  # noqa: ANN001, ANN202  # pragma: no cover
    """``pos`` (k, 3): the positions of :func:`_points` (points ``(seg - 1, u)``) alone."""
    Rb, ob = _frames(curv, L, psi, R0, o0)
    p = np.empty(3)
    for k in range(seg.size):
        _position(curv, L, Rb, ob, seg[k] - 1, u[k], p, pos[k])


@nb.njit(cache=True)
def _shape(q, L0, d, ka, kt):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """The curvature vectors (n, 2), lengths (n,) [m] and twists (n,) [rad] of ``theta_xy``
    coordinates ``q`` with ``d`` per segment, ``delta_L`` at ``ka`` and ``psi`` at ``kt``
    in each (-1: none)."""
    n = L0.size
    curv = np.empty((n, 2))
    L = L0.copy()
    psi = np.zeros(n)
    for i in range(n):
        curv[i, 0], curv[i, 1] = q[d * i], q[d * i + 1]
        if ka >= 0:
            L[i] += q[d * i + ka]
        if kt >= 0:
            psi[i] = q[d * i + kt]
    return curv, L, psi


@nb.njit(cache=True)
def chain_frames_xy(q, L0, d, ka, kt, T0, out):  # noqa: ANN001, ANN202  # pragma: no cover
    """``out`` (n + 1, 4, 4): the world transforms of ``S_0 .. S_n`` at the ``theta_xy``
    coordinates ``q`` (:func:`_shape`; rest lengths ``L0``) from the base ``T0`` (4, 4): the
    compiled :func:`~.kinematics.chain_frames`."""
    n = L0.size
    curv, L, psi = _shape(q, L0, d, ka, kt)
    Rb, ob = _frames(curv, L, psi, np.ascontiguousarray(T0[:3, :3]), T0[:3, 3].copy())
    out[:] = 0.0
    for i in range(n + 1):
        out[i, :3, :3] = Rb[i]
        out[i, :3, 3] = ob[i]
        out[i, 3, 3] = 1.0


@nb.njit(cache=True)
def _points(curv, L, R0, o0, d, ka, kt, psi, seg, u, pos, rot, Jp, Jw):  # noqa: ANN001, ANN202
    """Fill ``pos`` (k, 3), ``rot`` (k, 3, 3), ``Jp``, ``Jw`` (k, 3, d n) (zeroed) of the
    points ``(seg - 1, u)`` on the arcs ``curv`` (n, 2) of lengths ``L`` and twists ``psi``
    from ``S_0 = (R0, o0)``; ``ka``, ``kt``: the slots of ``delta_L``, ``psi`` in a segment
    (-1: none) (module docstring)."""
    # pragma: no cover - jit
    Rb, ob, om, vo, vl = _chain(curv, L, psi, R0, o0)
    p, dp, R, Jl, JD, Rp = _scratch()
    own = np.empty((3, 2))
    ang = np.empty((3, 2))
    for k in range(seg.size):
        i = seg[k] - 1
        uk = u[k]
        _arc(uk * curv[i, 0], uk * curv[i, 1], uk * L[i], p[:, 0], dp, R, Jl)
        Ri = Rb[i]
        _times(Ri, p, Rp)
        for a in range(3):
            pos[k, a] = ob[i, a] + Rp[a, 0]
            JD[a, 0], JD[a, 1] = Jl[a, 1], -Jl[a, 0]
        _times(Ri, R, rot[k])
        _turn(rot[k], uk * psi[i])
        for j in range(i):
            r0, r1, r2 = pos[k, 0] - ob[j + 1, 0], pos[k, 1] - ob[j + 1, 1], \
                pos[k, 2] - ob[j + 1, 2]
            for a in range(2):
                w0, w1, w2 = om[j, 0, a], om[j, 1, a], om[j, 2, a]
                col = d * j + a
                Jp[k, 0, col] = vo[j, 0, a] + w1 * r2 - w2 * r1
                Jp[k, 1, col] = vo[j, 1, a] + w2 * r0 - w0 * r2
                Jp[k, 2, col] = vo[j, 2, a] + w0 * r1 - w1 * r0
                Jw[k, 0, col], Jw[k, 1, col], Jw[k, 2, col] = w0, w1, w2
            if ka >= 0:
                for a in range(3):
                    Jp[k, a, d * j + ka] = vl[j, a]
            if kt >= 0:  # psi_j turns everything beyond S_j about its z axis
                z0, z1, z2 = Rb[j + 1, 0, 2], Rb[j + 1, 1, 2], Rb[j + 1, 2, 2]
                col = d * j + kt
                Jw[k, 0, col], Jw[k, 1, col], Jw[k, 2, col] = z0, z1, z2
                Jp[k, 0, col] = z1 * r2 - z2 * r1
                Jp[k, 1, col] = z2 * r0 - z0 * r2
                Jp[k, 2, col] = z0 * r1 - z1 * r0
        _times(Ri, dp, own)
        _times(Ri, JD, ang)
        for a in range(3):
            for b in range(2):
                Jp[k, a, d * i + b] = uk * own[a, b]
                Jw[k, a, d * i + b] = uk * ang[a, b]
            if ka >= 0:
                Jp[k, a, d * i + ka] = Rp[a, 0] / L[i]
            if kt >= 0:
                Jw[k, a, d * i + kt] = uk * rot[k, a, 2]


def slots(arm: SoftArm) -> tuple[int, int]:
    """Where ``delta_L`` and ``psi`` sit in a segment's coordinates of ``arm`` (-1: none),
    as the compiled points and frames take them."""
    lay = arm.layout
    return (2 if lay.extensible else -1,
            lay.per_segment - 1 if lay.twist else -1)


@dataclass(frozen=True)
class BackbonePoints:
    """Points of the backbone at one configuration (all world axes, SI units).

    Attributes:
        position: (k, 3) [m].
        rotation: (k, 3, 3), the backbone's frame there (its z axis the tangent).
        linear: (k, 3, nq) ``J_p = dp/dq`` [m per unit of q].
        angular: (k, 3, nq) ``J_w``, the frame's angular velocity per ``qd``.
    """

    position: np.ndarray
    rotation: np.ndarray
    linear: np.ndarray
    angular: np.ndarray


def backbone_points(arm: SoftArm, q: object, segment: object, fraction: object
                    ) -> BackbonePoints:
    """Position, frame and Jacobians of the material points at ``fraction`` (k,) in [0, 1]
    of segments ``segment`` (k,) in ``1 .. n`` of ``arm`` at ``q`` (its own coordinates;
    module docstring for the formulas).

    Raises:
        ShapeError: ``segment`` and ``fraction`` of different shapes.
        ParameterError: a segment outside ``1 .. n``, a fraction outside [0, 1].
    """
    qv, seg, u, shape = _inputs(arm, q, segment, fraction)
    d, k, n = arm.layout.per_segment, seg.size, arm.n_segments
    pos, rot = np.empty((k, 3)), np.empty((k, 3, 3))
    Jp, Jw = np.zeros((k, 3, d * n)), np.zeros((k, 3, d * n))
    curv, L, psi, R0, o0 = shape
    _points(curv, L, R0, o0, d, *slots(arm), psi, seg, u, pos, rot, Jp, Jw)
    if arm.with_coordinates("theta_xy") is not arm:  # the chart's chain rule: times dc/dq
        eye = np.eye(arm.nq)
        dc = np.column_stack([arm.chart.to_curvature(qv, eye[a])[1] for a in range(arm.nq)])
        Jp, Jw = Jp @ dc, Jw @ dc
    return BackbonePoints(pos, rot, Jp, Jw)


def backbone_positions(arm: SoftArm, q: object, segment: object, fraction: object
                       ) -> np.ndarray:
    """(k, 3) [m] the positions of :func:`backbone_points` alone (same arguments, same
    floats; no frames, Jacobians or chain rule): for broad phases."""
    qv, seg, u, shape = _inputs(arm, q, segment, fraction)
    pos = np.empty((seg.size, 3))
    _positions(*shape, seg, u, pos)
    return pos


def _inputs(arm: SoftArm, q: object, segment: object, fraction: object) -> tuple:
    """The checked arguments of :func:`backbone_points`: ``q`` (contiguous), the segments
    (int64), the fractions and the compiled functions' ``(curv, L, psi, R0, o0)``."""
    seg = np.asarray(segment).reshape(-1)
    u = np.asarray(fraction, dtype=float).reshape(-1)
    n = arm.n_segments
    if seg.shape != u.shape:
        raise ShapeError(f"segment {seg.shape} and fraction {u.shape} must have one shape")
    if seg.size and (not np.issubdtype(seg.dtype, np.integer) or seg.min() < 1
                     or seg.max() > n):
        raise ParameterError(f"segment must hold integers in 1 .. {n}, got {seg.tolist()}")
    if not np.all((u >= 0.0) & (u <= 1.0)):
        raise ParameterError(f"fraction must lie in [0, 1], got {u.tolist()}")
    lay = arm.layout
    e = arm._engine
    qv = np.array(as_vector(q, e.m, "q", e.layout), order="C")  # checked: finite
    curv = np.ascontiguousarray(
        np.asarray(arm._bend.to_curvature(lay.bending(qv)), dtype=float).reshape(n, 2))
    L = np.ascontiguousarray(arm.segment_lengths(qv), dtype=float)
    shape = (curv, L, np.ascontiguousarray(lay.twists(qv), dtype=float),
             np.ascontiguousarray(arm.base[:3, :3]), arm.base[:3, 3].copy())
    return qv, seg.astype(np.int64), np.ascontiguousarray(u), shape


@functools.cache  # once a process
def load_compiled() -> None:
    """Load the frames and points from numba's cache now (``Engine``: with each arm, before
    any loop's clock starts), not at their first call: that took ~20-40 ms each inside the
    first tick of a hardware run (``SoftArm.tip`` and ``.frames``, the force observer's
    points, the dry run's ``PCCPlant.frames``), a deadline miss at its start. The signatures
    are those their callers pass (C-contiguous float64 / int64 arrays, ints); other argument
    types still compile lazily."""
    v, m, t, n = "float64[::1]", "float64[:, ::1]", "float64[:, :, ::1]", "int64[::1]"
    chain_frames_xy.compile(f"void({v}, {v}, int64, int64, int64, {m}, {t})")
    _points.compile(f"void({m}, {v}, {m}, {v}, int64, int64, int64, {v}, {n}, {v}, {m}, {t}, "
                    f"{t}, {t})")
    _positions.compile(f"void({m}, {v}, {v}, {m}, {v}, {n}, {v}, {m})")
