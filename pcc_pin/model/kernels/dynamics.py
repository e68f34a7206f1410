"""The impedance and actuation terms with their ``q``-derivatives, and the assembly of the
inverse-dynamics derivatives from ``computeRNEADerivatives``."""

from __future__ import annotations

import math

import numpy as np

from .blocks import blocks
from .common import PHI_THETA, jit
from .linalg import _left, _right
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
    Zq, Zv, Zm = np.empty((m, nv)), np.empty((m, nv)), np.empty((m, nv))
    _left(Jb, Rq, Zq)
    _left(Jb, Rv, Zv)
    _left(Jb, MT, Zm)
    Dq, Dv, B = np.empty((m, m)), np.empty((m, m)), np.empty((m, m))
    _right(Zq, Jb, Dq, False)
    _right(Zv, Vq, Dq, True)
    _right(Zm, Aq, Dq, True)
    _right(Zv, Jb, Dv, False)
    _right(Zm, Jd + Vq, Dv, True)
    _right(Zm, Jb, B, False)
    for i in range(m // 2):
        for c in range(2):
            for d in range(2):
                Dq[2 * i + c, 2 * i + d] += Ff[i, c, d]
    return Dq, Dv, B
