"""The impedance and actuation terms with their ``q``-derivatives, and the assembly of the
inverse-dynamics derivatives from ``computeRNEADerivatives``."""

from __future__ import annotations

import math

import numpy as np

from .blocks import blocks
from .common import PHI_THETA, jit
from .scalars import xy_actuation_scalars


# ----------------------------------------------------------------------------- impedance
@jit
def impedance(chart, q, w, tau, P, A, Dm, dAt, dDw, rhs):
    """The chart's ``A(q)``, ``D(q)``, ``d(A tau)/dq``, ``d(D w)/dq`` (block-diagonal 2x2,
    into zeroed (m, m) arrays) and ``rhs = A tau - K q - D w`` [N m].

    ``P = [k_1, beta_1, ..., k_n, beta_n, floor (2n)]``.

    * phi_theta: ``A_i = [[-c st, -s st], [-s, c]]`` (``c, s`` of phi, ``st = sin theta``),
      ``D_i = beta diag(theta^2, 1)``, ``K_i = diag(0, k)``; with ``tau_i = (u, v)``:
      ``d(A tau)_i/dphi = [s st u - c st v, -c u - s v]``,
      ``d(A tau)_i/dtheta = [-(c u + s v) cos theta, 0]``, ``d(D w)_phi/dtheta = 2 beta theta
      w_phi``.
    * theta_xy: ``A_i = [[-g tx ty, a + g tx^2], [-a - g ty^2, g tx ty]]`` with
      ``a = sin(t)/t``, ``g = (t - sin t)/t^3``, ``d a/d tx = tx Da`` etc.
      (:func:`xy_actuation_scalars`); ``D_i = beta I``, ``K_i = k I``.
    """
    for i in range(q.size // 2):
        k, beta = P[2 * i], P[2 * i + 1]
        a0, a1 = 2 * i, 2 * i + 1
        t0, t1 = tau[a0], tau[a1]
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
def _add_stiffness(chart, P, X, c):
    """``X += c K`` (``K_i = diag(0, k)`` in phi_theta, ``k I`` in theta_xy)."""
    for i in range(X.shape[0] // 2):
        if chart != PHI_THETA:
            X[2 * i, 2 * i] += c * P[2 * i]
        X[2 * i + 1, 2 * i + 1] += c * P[2 * i]


@jit
def _impedance_all(chart, q, w, tau, P):
    m = q.size
    A, Dm, dAt, dDw = np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m))
    rhs = np.empty(m)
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
    n, R = Jb.shape[0], Jb.shape[1]
    Zq, Zv, Zm = np.zeros((m, nv)), np.zeros((m, nv)), np.zeros((m, nv))
    for i in range(n):  # Z = Jm^T X, one contiguous row update per non-zero of Jm
        for c in range(2):
            a = 2 * i + c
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
            for c in range(2):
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
                Dq[a, 2 * j + c] = xq
                Dv[a, 2 * j + c] = xv
                B[a, 2 * j + c] = xb
    for i in range(m // 2):
        for c in range(2):
            for d in range(2):
                Dq[2 * i + c, 2 * i + d] += Ff[i, c, d]
    return Dq, Dv, B
