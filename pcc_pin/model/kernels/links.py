"""Compiled per-step maths of the link-chain plant (``pcc_pin.sim.discretized``): the segment
moments as joint torques and the linearly implicit update around Pinocchio's ``aba`` (the
maths is in that module's docstring; here because the kernels' cache is stamped with this
package's sources)."""

from __future__ import annotations

from .common import entry

_V = "float64[::1]"
_L = "int64[::1]"
_F = "float64"


def _sig(*args: str) -> str:
    return "(" + ", ".join(args) + ")"


@entry(_sig(_V, _V, _V, _V, _V, _V, _L, _L, _L, _V, _V))
def e_link_rhs(J1, q, v, neg_k, neg_c, tau, first_x, last_y, last_z, base_y, out):
    """``out = -K q - C v + tau_m(q)``: the springs, the dampers (``neg_k, neg_c``, the
    negated diagonals) and the segment moments ``tau = [tx_1, ty_1, ...]`` as joint torques,
    ``tau_m[j] = a_j . (tx_i X_i + ty_i Y_i)`` for the joints ``j`` of segment ``i``, from the
    world joint axes ``a_j`` (the angular rows of ``data.J``, flat view ``J1``: 6 per joint).
    ``X_i`` is the axis of segment ``i``'s first x joint (``first_x``); ``Y_i`` the axis of
    segment ``i-1``'s last y joint (``last_y``; ``base_y`` for segment 1), or with twist joints
    (``last_z[0] >= 0``) ``z x X_i`` with ``z`` the axis of segment ``i-1``'s last twist
    joint. The joints of a segment are contiguous, ``nv / n`` of them."""
    nv = q.size
    n = first_x.size
    per = nv // n
    for j in range(nv):
        out[j] = neg_k[j] * q[j] + neg_c[j] * v[j]
    for i in range(n):
        tx, ty = tau[2 * i], tau[2 * i + 1]
        if tx == 0.0 and ty == 0.0:
            continue
        o = 6 * first_x[i] + 3
        Xx, Xy, Xz = J1[o], J1[o + 1], J1[o + 2]
        if i == 0:
            Yx, Yy, Yz = base_y[0], base_y[1], base_y[2]
        elif last_z[0] >= 0:
            o = 6 * last_z[i - 1] + 3
            zx, zy, zz = J1[o], J1[o + 1], J1[o + 2]
            Yx, Yy, Yz = zy * Xz - zz * Xy, zz * Xx - zx * Xz, zx * Xy - zy * Xx
        else:
            o = 6 * last_y[i - 1] + 3
            Yx, Yy, Yz = J1[o], J1[o + 1], J1[o + 2]
        mx, my, mz = Xx * tx + Yx * ty, Xy * tx + Yy * ty, Xz * tx + Yz * ty
        for j in range(i * per, (i + 1) * per):
            o = 6 * j + 3
            out[j] += J1[o] * mx + J1[o + 1] * my + J1[o + 2] * mz


@entry(_sig(_V, _V, _V, _F, _F, _V, _V))
def e_link_update(q, v, a, h, limit, q_new, v_new):
    """``v+ = v + h a``, ``q+ = q + h v+``; returns False (nothing written) unless every
    ``|a|`` is below ``limit`` (NaN fails too)."""
    for j in range(a.size):
        if not abs(a[j]) < limit:
            return False
    for j in range(a.size):
        w = v[j] + h * a[j]
        v_new[j] = w
        q_new[j] = q[j] + h * w
    return True
