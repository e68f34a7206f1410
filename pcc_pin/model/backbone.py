"""Points of the backbone at any arc length: closed-form position and Jacobians.

A point at the fraction ``u`` in [0, 1] of segment ``i``'s arc (arc length ``s = u L_i``, a
material point: it stays at ``u`` when the segment elongates) lies on the sub-arc of length
``u L`` and curvature vector ``u c`` (``c = (theta_x, theta_y)``, :mod:`.kinematics`):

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
``(J_p^T f + J_w^T m) . qd``: the generalised force of a load on the backbone. Arms in
``phi_theta`` get their Jacobians through the chart's chain rule (``dc/dq`` from
``chart.to_curvature(q, dq)``, linear in ``dq``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError, ShapeError

if TYPE_CHECKING:
    from .arm import SoftArm

#: Below this bending angle [rad] the ``S_j`` are summed as series (terms to ``x^SERIES``).
SERIES_BELOW = 2.0
SERIES = 24


def arc_functions(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(S_1, S_2, S_3, S_4)`` (module docstring) at angles ``t`` [rad], any shape."""
    t = np.abs(np.asarray(t, dtype=float))
    x = t * t
    out = []
    small = t < SERIES_BELOW
    xs = np.where(small, x, 0.0)
    tb = np.where(small, 1.0, t)  # closed forms only where they do not cancel
    closed = (np.sin(tb) / tb, (1.0 - np.cos(tb)) / tb ** 2, (tb - np.sin(tb)) / tb ** 3,
              (0.5 * tb * tb - 1.0 + np.cos(tb)) / tb ** 4)
    for j, c in zip(range(1, 5), closed):
        acc = np.zeros_like(xs)
        for k in range(SERIES, -1, -1):  # Horner in x with coefficients (-1)^k / (2k + j)!
            acc = acc * (-xs) + 1.0 / _factorial(2 * k + j)
        out.append(np.where(small, acc, c))
    return out[0], out[1], out[2], out[3]


def _factorial(n: int) -> float:
    return float(np.prod(np.arange(1, n + 1, dtype=float)))


def _skew(w: np.ndarray) -> np.ndarray:
    """``[w]`` (..., 3, 3) of vectors ``w`` (..., 3)."""
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    return out


def _arc(c: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per arc of curvature vectors ``c`` (k, 2) and lengths ``length`` (k,):
    ``(p_seg (k, 3), dp_seg/dc (k, 3, 2), R (k, 3, 3), J_l (k, 3, 3))``."""
    tx, ty = c[:, 0], c[:, 1]
    s1, s2, s3, s4 = arc_functions(np.hypot(tx, ty))
    d1, d2 = s3 - s2, 2.0 * s4 - s3
    L = length
    p = np.stack([L * tx * s2, L * ty * s2, L * s1], axis=-1)
    dp = np.empty((len(L), 3, 2))
    dp[:, 0, 0], dp[:, 1, 0], dp[:, 2, 0] = L * (s2 + tx * tx * d2), L * tx * ty * d2, L * tx * d1
    dp[:, 0, 1], dp[:, 1, 1], dp[:, 2, 1] = L * tx * ty * d2, L * (s2 + ty * ty * d2), L * ty * d1
    W = _skew(np.stack([-ty, tx, np.zeros_like(tx)], axis=-1))
    W2 = W @ W
    eye = np.eye(3)
    R = eye + s1[:, None, None] * W + s2[:, None, None] * W2
    Jl = eye + s2[:, None, None] * W + s3[:, None, None] * W2
    return p, dp, R, Jl


#: ``dw/dtheta_x``, ``dw/dtheta_y`` as columns (3, 2).
_DW = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 0.0]])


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
    qv = arm._engine.vector(q, "q", check=True)
    curv = np.asarray(arm._bend.to_curvature(lay.bending(qv))).reshape(n, 2)
    L = arm.segment_lengths(qv)
    p_w, dp_w, R_w, Jl_w = _arc(curv, L)  # whole segments
    Rs, os = [np.eye(3) @ arm.base[:3, :3]], [arm.base[:3, 3].copy()]
    for i in range(n):
        os.append(os[-1] + Rs[-1] @ p_w[i])
        Rs.append(Rs[-1] @ R_w[i])
    Rb, ob = np.array(Rs), np.array(os)  # S_0 .. S_n
    d = lay.per_segment
    k = seg.size
    i0 = seg - 1
    p_u, dp_u, R_u, Jl_u = _arc(u[:, None] * curv[i0], u * L[i0])
    Rprev = Rb[i0]
    pos = ob[i0] + np.einsum("kab,kb->ka", Rprev, p_u)
    nc = d * n
    Jp = np.zeros((k, 3, nc))
    Jw = np.zeros((k, 3, nc))
    for j in range(n):  # the segments before each point move it rigidly
        mask = i0 > j
        if not mask.any():
            continue
        omega = Rb[j] @ Jl_w[j] @ _DW  # (3, 2)
        v_o = Rb[j] @ dp_w[j]  # (3, 2)
        r = pos[mask] - ob[j + 1]
        Jp[mask, :, d * j: d * j + 2] = v_o + np.cross(omega.T[None], r[:, None]).transpose(0, 2, 1)
        Jw[mask, :, d * j: d * j + 2] = omega
        if d == 3:
            Jp[mask, :, d * j + 2] = Rb[j] @ p_w[j] / L[j]
    rows = np.arange(k)
    for a in range(2):  # the point's own segment
        cols = d * i0 + a
        Jp[rows, :, cols] = u[:, None] * np.einsum("kab,kb->ka", Rprev, dp_u[:, :, a])
        Jw[rows, :, cols] = u[:, None] * np.einsum("kab,kbc,c->ka", Rprev, Jl_u, _DW[:, a])
    if d == 3:
        Jp[rows, :, d * i0 + 2] = np.einsum("kab,kb->ka", Rprev, p_u) / L[i0][:, None]
    Jp, Jw = _chain_rule(arm, qv, Jp), _chain_rule(arm, qv, Jw)
    return BackbonePoints(pos, Rprev @ R_u, Jp, Jw)


def _chain_rule(arm: SoftArm, q: np.ndarray, J: np.ndarray) -> np.ndarray:
    """``J`` (k, 3, nq) in the curvature coordinates as a Jacobian in ``arm``'s own: times
    ``dc/dq``, column by column from the chart's (linear) rate map."""
    if arm.coordinates == "theta_xy":
        return J
    eye = np.eye(arm.nq)
    dc = np.column_stack([arm.chart.to_curvature(q, eye[a])[1] for a in range(arm.nq)])
    return J @ dc
