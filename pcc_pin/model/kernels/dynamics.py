"""The impedance and actuation terms with their ``q``-derivatives, and the assembly of the
inverse-dynamics derivatives from ``computeRNEADerivatives``."""

from __future__ import annotations

import math

import numpy as np

from .blocks import blocks
from .common import PHI_THETA, inline, jit
from .scalars import xy_actuation_scalars
from .views import shaped


# ----------------------------------------------------------------------------- impedance
@jit
def impedance(chart, q, w, tau, P, A, Dm, dAt, dDw, rhs):
    """The chart's ``A(q)``, ``D(q)``, ``d(A tau)/dq``, ``d(D w)/dq`` (block-diagonal ``d x d``,
    into zeroed (m, m) arrays) and ``rhs = A tau - K q - D w`` [N m].

    ``P = [k_1, beta_1, ka_1, ba_1, kt_1, bt_1, ..., | floor (m) | t | n]`` (see
    :func:`params`). With ``delta_L`` the third row and column of each block are axial:
    ``A = 1`` (the third entry of ``tau_i`` is the axial force [N], the generalised force of
    ``delta_L``), ``D = ba_i``, ``K = ka_i``; the moments do no work on ``delta_L`` (the
    relative rotation does not depend on it). With twist (``psi`` at slot ``t`` of each
    segment, the last): ``K = kt_i``, ``D = bt_i``, ``A``'s psi column is zero (chambers do
    not twist) and its psi row is the work of the moment on ``psi'``: the relative angular
    velocity gains ``psi' R_i e_z`` (``R_i`` the arc's rotation), so the row is
    ``(R_i e_z)_{x,y}`` = ``(c st, s st)`` in phi_theta, ``a (tx, ty)`` in theta_xy.
    * phi_theta: ``A_i = [[-c st, -s st], [-s, c]]`` (``c, s`` of phi, ``st = sin theta``),
      ``D_i = beta diag(theta^2, 1)``, ``K_i = diag(0, k)``; with ``tau_i = (u, v)``:
      ``d(A tau)_i/dphi = [s st u - c st v, -c u - s v]``,
      ``d(A tau)_i/dtheta = [-(c u + s v) cos theta, 0]``, ``d(D w)_phi/dtheta = 2 beta theta
      w_phi``.
    * theta_xy: ``A_i = [[-g tx ty, a + g tx^2], [-a - g ty^2, g tx ty]]`` with
      ``a = sin(t)/t``, ``g = (t - sin t)/t^3``, ``d a/d tx = tx Da`` etc.
      (:func:`xy_actuation_scalars`); ``D_i = beta I``, ``K_i = k I``.
    """
    n, tw = int(P[P.size - 1]), int(P[P.size - 2])
    d = q.size // n
    for i in range(n):
        k, beta = P[6 * i], P[6 * i + 1]
        a0, a1 = d * i, d * i + 1
        t0, t1 = tau[a0], tau[a1]
        if d - (1 if tw >= 0 else 0) == 3:
            a2 = a1 + 1
            ka, ba = P[6 * i + 2], P[6 * i + 3]
            A[a2, a2] = 1.0
            Dm[a2, a2] = ba
            rhs[a2] = tau[a2] - ka * q[a2] - ba * w[a2]
        if tw >= 0:
            _twist_row(chart, q[a0], q[a1], q[d * i + tw], w[d * i + tw], t0, t1, P[6 * i + 4],
                       P[6 * i + 5], a0, d * i + tw, A, Dm, dAt, rhs)
        if chart == PHI_THETA:
            phi, th = q[a0], q[a1]
            c, s, st, ct = math.cos(phi), math.sin(phi), math.sin(th), math.cos(th)
            A[a0, a0], A[a0, a1], A[a1, a0], A[a1, a1] = -c * st, -s * st, -s, c
            Dm[a0, a0], Dm[a1, a1] = beta * th * th, beta
            dAt[a0, a0] = s * st * t0 - c * st * t1
            dAt[a1, a0] = -c * t0 - s * t1
            dAt[a0, a1] = -(c * t0 + s * t1) * ct
            dDw[a0, a1] = 2.0 * beta * th * w[a0]
            rhs[a0] = -c * st * t0 - s * st * t1 - beta * th * th * w[a0]
            rhs[a1] = -s * t0 + c * t1 - k * th - beta * w[a1]
        else:
            tx, ty = q[a0], q[a1]
            a, g, Da, Dg = xy_actuation_scalars(tx * tx + ty * ty)
            m = g * tx * ty
            A[a0, a0], A[a0, a1] = -m, a + g * tx * tx
            A[a1, a0], A[a1, a1] = -a - g * ty * ty, m
            Dm[a0, a0], Dm[a1, a1] = beta, beta
            dAt[a0, a0] = (-(Dg * tx * tx * ty + g * ty) * t0
                           + (Da * tx + Dg * tx ** 3 + 2.0 * g * tx) * t1)
            dAt[a0, a1] = -(Dg * tx * ty * ty + g * tx) * t0 + (Da * ty + Dg * ty * tx * tx) * t1
            dAt[a1, a0] = -(Da * tx + Dg * tx * ty * ty) * t0 + (Dg * tx * tx * ty + g * ty) * t1
            dAt[a1, a1] = (-(Da * ty + Dg * ty ** 3 + 2.0 * g * ty) * t0
                           + (Dg * tx * ty * ty + g * tx) * t1)
            rhs[a0] = -m * t0 + (a + g * tx * tx) * t1 - k * tx - beta * w[a0]
            rhs[a1] = -(a + g * ty * ty) * t0 + m * t1 - k * ty - beta * w[a1]


@jit
def _twist_row(chart, x, y, psi, w, t0, t1, kt, bt, a0, r, A, Dm, dAt, rhs):
    """Row ``r`` (psi's) of :func:`impedance`: ``A[r, a0:a0+2] = (R e_z)_{x,y}`` at the pair
    ``(x, y)``, its derivative against ``tau = (t0, t1)``, ``D = bt``, and the right-hand
    side ``A tau - kt psi - bt w``."""
    if chart == PHI_THETA:
        c, s, st, ct = math.cos(x), math.sin(x), math.sin(y), math.cos(y)
        u, v = c * st, s * st
        dAt[r, a0] = -s * st * t0 + c * st * t1
        dAt[r, a0 + 1] = ct * (c * t0 + s * t1)
    else:
        a, _, Da, _ = xy_actuation_scalars(x * x + y * y)
        u, v = a * x, a * y
        p = Da * (x * t0 + y * t1)
        dAt[r, a0], dAt[r, a0 + 1] = p * x + a * t0, p * y + a * t1
    A[r, a0], A[r, a0 + 1] = u, v
    Dm[r, r] = bt
    rhs[r] = u * t0 + v * t1 - kt * psi - bt * w


@inline
def params(P):
    """``(n, floor offset)`` of the parameter array ``P`` (:func:`impedance`)."""
    n = int(P[P.size - 1])
    return n, 6 * n


@jit
def stiffness_diagonal(chart, P, m):
    """The diagonal of ``K`` (m,) (``K_i = diag(0, k)`` in phi_theta, ``k I`` in theta_xy,
    ``ka`` on ``delta_L``, ``kt`` on ``psi``): ``K`` is diagonal in both charts."""
    out = np.zeros(m)
    for a in range(m):
        out[a] = _stiffness(chart, P, m, a)
    return out


@inline
def _stiffness(chart, P, m, a):
    """``K[a, a]`` (:func:`stiffness_diagonal`)."""
    n, tw = int(P[P.size - 1]), int(P[P.size - 2])
    d = m // n
    i, c = divmod(a, d)
    if tw >= 0 and c == tw:
        return P[6 * i + 4]
    if c == 1 or (c == 0 and chart != PHI_THETA):
        return P[6 * i]
    if c == 2 and d - (1 if tw >= 0 else 0) == 3:
        return P[6 * i + 2]
    return 0.0


@inline
def _add_stiffness(chart, P, X, c):
    """``X += c K``."""
    m = X.shape[0]
    for a in range(m):
        X[a, a] += c * _stiffness(chart, P, m, a)


@jit
def _impedance_all(chart, q, w, tau, P):
    """:func:`impedance`'s ``(A, D, d(A tau)/dq, d(D w)/dq, rhs)`` in fresh arrays."""
    m = q.size
    return _impedance_into(chart, q, w, tau, P, np.empty(4 * m * m + m))


@inline
def _impedance_into(chart, q, w, tau, P, T):
    """:func:`impedance`'s ``(A, D, d(A tau)/dq, d(D w)/dq, rhs)`` as views of ``T`` (at
    least ``4 m^2 + m`` entries; the matrices zeroed first)."""
    m = q.size
    mm = m * m
    T[: 4 * mm] = 0.0
    X = shaped(T[: 4 * mm], (4, m, m))
    A, Dm, dAt, dDw = X[0], X[1], X[2], X[3]
    rhs = T[4 * mm: 4 * mm + m]
    impedance(chart, q, w, tau, P, A, Dm, dAt, dDw, rhs)
    return A, Dm, dAt, dDw, rhs


# ----------------------------------------------------------------------------- derivatives
@jit
def id_derivatives(chart, q, dq, ddq, W, f, Rq, Rv, MT):
    """``(dID/dq, dID/dqd, B)`` after ``computeRNEADerivatives`` at the ``(xi, v, a)`` of
    ``W`` (``f`` its ``data.tau``; ``Rq``, ``Rv`` row-major, ``MT`` = ``data.M.T``):

        dID/dq  = Jm^T (R_q Jm + R_v Vq + M Aq) + Ff
        dID/dqd = Jm^T (R_v Jm + M (dJm/dt + Vq))
        B       = Jm^T M Jm

    ``d(dJm/dt qd)/dqd = dJm/dt + Vq`` because ``dJm/dt qd`` is a quadratic form in ``qd``.
    In theta_xy Pinocchio's ``R_q`` is the derivative along ``pin.integrate`` (the spherical
    joints' local angular velocity), which is exactly what ``Jm`` maps ``qd`` to, so the chain
    rule keeps this form (``docs/model.md``). First the three ``Jm^T X`` (2n, nv) by
    contiguous row updates, then small products with the block-diagonal right factors.
    """
    m = q.size
    nv = f.size
    Jb, Jd, Vq, Aq, Ff = blocks(chart, q, dq, ddq, W, f, 1)
    n, R, d = Jb.shape[0], Jb.shape[1], Jb.shape[2]
    Zq, Zv, Zm = np.zeros((m, nv)), np.zeros((m, nv)), np.zeros((m, nv))
    for i in range(n):  # Z = Jm^T X, one contiguous row update per non-zero of Jm
        for c in range(d):
            a = d * i + c
            for r in range(R):
                w = Jb[i, r, c]
                if w != 0.0:
                    row = i * R + r
                    for k in range(nv):
                        Zq[a, k] += w * Rq[row, k]
                        Zv[a, k] += w * Rv[row, k]
                        Zm[a, k] += w * MT[row, k]
    Dq, Dv, B = np.empty((m, m)), np.empty((m, m)), np.empty((m, m))
    for a in range(m):  # the right factors are block-diagonal too
        for j in range(n):
            for c in range(d):
                xq = 0.0
                xv = 0.0
                xb = 0.0
                for r in range(R):
                    k = j * R + r
                    zq, zv, zm = Zq[a, k], Zv[a, k], Zm[a, k]
                    jb = Jb[j, r, c]
                    xq += zq * jb + zv * Vq[j, r, c] + zm * Aq[j, r, c]
                    xv += zv * jb + zm * (Jd[j, r, c] + Vq[j, r, c])
                    xb += zm * jb
                Dq[a, d * j + c] = xq
                Dv[a, d * j + c] = xv
                B[a, d * j + c] = xb
    for i in range(n):
        for c in range(d):
            for e in range(d):
                Dq[d * i + c, d * i + e] += Ff[i, c, e]
    return Dq, Dv, B
