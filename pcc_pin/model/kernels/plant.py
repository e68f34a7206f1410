"""The plant's step (``PCCPlant``): the two-stage Rosenbrock method ROS2 on ``y = (q, v)``,
its step matrix and first stage with the exact Jacobian (:func:`e_plant_jacobian`) or with
the inertial terms' derivatives of an earlier state (:func:`e_plant_reuse`, a W-step), and
its second stage (:func:`e_plant_finish`)."""

from __future__ import annotations

import math

import numpy as np

from .common import _F, _I, _V, _check, _sig, dofs, entry, jit
from .dynamics import _add_stiffness, _impedance_all, id_derivatives, params
from .entries import _forward, e_mass, k_inputs, k_pullback
from .linalg import lu_apply, lu_factor

#: ``gamma`` of the plant's two-stage Rosenbrock method (ROS2): a root of
#: ``gamma^2 - 2 gamma + 1/2 = 0``, the smaller one (smaller error constant; both are
#: L-stable).
ROS2_GAMMA = 1.0 - 1.0 / math.sqrt(2.0)


@jit
def _plant_stage(chart, q, v, tau, h, B, hb, P, ext, buf, piv, W1):
    """The step matrix and first stage of :func:`e_plant_jacobian` from ``B``, ``hb = C v +
    G`` and the ``dID/dq``, ``dID/dqd`` in ``buf``."""
    m = q.size
    mm = m * m
    o = 3 * mm + 3 * m
    Dq = buf[o: o + mm].reshape((m, m))
    Dv = buf[o + mm: o + 2 * mm].reshape((m, m))
    A, Dm, dAt, dDw, rhs = _impedance_all(chart, q, v, tau, P)
    o_f = params(P)[1]
    gh = ROS2_GAMMA * h
    S = buf[:mm].reshape((m, m))
    M = buf[mm: 2 * mm].reshape((m, m))
    Q = buf[2 * mm: 3 * mm].reshape((m, m))
    k1 = buf[3 * mm: 3 * mm + m].reshape((m, 1))
    Pv = Dv.copy()  # dID/dqd - dQ_e/dqd, then + D below (the order of main's sums)
    forced = ext.size > 0
    for a in range(m):
        for b in range(m):
            M[a, b] = B[a, b]
            Q[a, b] = Dq[a, b] + dDw[a, b] - dAt[a, b]
            if forced:
                Q[a, b] -= ext[m + a * m + b]
                Pv[a, b] -= ext[m + mm + a * m + b]
        M[a, a] += P[o_f + a]
    _add_stiffness(chart, P, Q, 1.0)
    for a in range(m):
        acc = rhs[a] - hb[a]
        if forced:
            acc += ext[a]
        for b in range(m):
            S[a, b] = M[a, b] + gh * (Pv[a, b] + Dm[a, b]) + gh * gh * Q[a, b]
            acc -= gh * Q[a, b] * v[b]
        k1[a, 0] = acc
    lu_factor(S, piv)
    lu_apply(S, piv, k1)
    o = 3 * mm + m
    for a in range(m):
        buf[o + a] = q[a] + h * (v[a] + gh * k1[a, 0])
        buf[o + m + a] = v[a] + h * k1[a, 0]
    return -1 if k_inputs(chart, buf[o: o + m], buf[o + m: o + 2 * m], np.zeros(m), W1) else 0


@entry(_sig(_I, _V, _V, _V, _F, _V, _V, _V, _V, _V, _V, _V, _V, "int64[::1]", _V))
def e_plant_jacobian(chart, q, v, tau, h, W, f, Rq1, Rv1, MT1, P, ext, buf, piv, W1):
    """The plant's step matrix and first stage (``PCCPlant``), after
    ``computeRNEADerivatives`` at ``(q, v, 0)`` (``f`` = its ``data.tau``, ``C v + G``).

    The ODE ``y' = (v, a(q, v))`` has the Jacobian ``[[0, I], [-M^-1 Q, -M^-1 Pv]]`` with the
    residual ``R = ID(q, v, a) + F a + K q + D(q) v - A(q) tau`` of (16), ``M = dR/da = B + F``,
    ``Q = dR/dq = dID/dq + K + d(D v)/dq - d(A tau)/dq``, ``Pv = dR/dv = dID/dv + D``; here
    ``dID/dq``, ``dID/dv`` are taken at ``qdd = 0`` (this leaves out ``d(B qdd)/dq``: the method
    keeps its order for any Jacobian, being a W-method, and needs no forward dynamics first).
    A Rosenbrock stage ``(I - g h J) k = r`` (``g = ROS2_GAMMA``) reads

        S k_v = M r_v - g h Q r_q,    k_q = r_q + g h k_v,    S = M + g h Pv + g^2 h^2 Q

    and for the first, ``r = f(y) = (v, a)``, ``M r_v = M a = A tau - C v - G - K q - D v``.
    Writes ``buf = [LU of S | M | Q (each 4n^2, row-major) | k1_v | q1 | v1 | dID/dq |
    dID/dqd]`` (``y1 = y + h k1``, where the second stage evaluates ``f``; the last two for
    :func:`e_plant_reuse`), the pivots ``piv`` and ``W1`` at
    ``(q1, v1, 0)`` (:func:`k_inputs`; status -1 if ``y1`` is not a state: not finite, or a
    length <= 0).

    External forces ``ext = [Q_e (m) | dQ_e/dq | dQ_e/dqd (m^2 each, row-major)]`` (or empty:
    none) enter as ``R - Q_e``: ``Q -= dQ_e/dq``, ``Pv -= dQ_e/dqd`` and ``M a += Q_e``.
    """
    m = q.size
    nv = f.size
    mm = m * m
    st = _check(tau, m, 3)
    if st:
        return st
    Dq, Dv, B = id_derivatives(chart, q, v, np.zeros(m), W, f, Rq1.reshape((nv, nv)),
                               Rv1.reshape((nv, nv)), MT1.reshape((nv, nv)))
    o = 3 * mm + 3 * m
    buf[o: o + mm] = Dq.ravel()
    buf[o + mm: o + 2 * mm] = Dv.ravel()
    hb = np.empty(m)
    k_pullback(chart, q, f, W, hb)
    return _plant_stage(chart, q, v, tau, h, B, hb, P, ext, buf, piv, W1)


@entry(_sig(_I, _V, _V, _V, _F, _V, _V, _V, _V, _V, _V, "int64[::1]", _V))
def e_plant_reuse(chart, q, v, tau, h, W, f, J1, P, ext, buf, piv, W1):
    """:func:`e_plant_jacobian` with the ``dID/dq``, ``dID/dqd`` it stored in ``buf`` at an
    earlier state (a Rosenbrock-W step: ROS2 keeps its order 2 for any approximation of the
    Jacobian, Verwer et al. 1999), after ``pin.rnea`` (``f``) and
    ``computeJointJacobians`` (``J1``) at ``W``'s ``(xi, v, 0)`` instead of
    ``computeRNEADerivatives``: ``B`` (:func:`~.entries.e_mass`), the springs,
    damping, actuation and ``ext`` (with its derivatives) are those of ``(q, v)``; only the
    inertial terms' derivatives are stale."""
    m = q.size
    st = _check(tau, m, 3)
    if st:
        return st
    B = e_mass(chart, q, J1, W)[0]
    hb = np.empty(m)
    k_pullback(chart, q, f, W, hb)
    return _plant_stage(chart, q, v, tau, h, B, hb, P, ext, buf, piv, W1)


@entry(_sig(_I, _V, _V, _V, _V, _V, _V, _V, _V, _F, _V, "int64[::1]", _V))
def e_plant_finish(chart, q, v, tau, f, J1, W1, P, ext, h, buf, piv, out):
    """``out = [q+ | v+ | err | bend]`` of the two-stage Rosenbrock step (ROS2, Verwer et al.
    1999; second order, L-stable) from :func:`e_plant_jacobian`'s ``buf`` and the forward
    dynamics ``a1`` at ``y1`` (:func:`e_forward` with the external force ``ext`` (m, or empty),
    ``f`` the RNEA and ``J1`` the joint Jacobians at ``W1``'s ``xi``):
    ``k2 = (I - g h J)^-1 (f(y1) - 2 k1)``,
    ``y+ = y + h (3/2 k1 + 1/2 k2)``. ``err = max |q+ - q_E|`` [rad], ``q_E = q + h k1q`` the
    embedded first-order solution (the step's local error estimate; inf if ``y+`` is not
    finite); ``bend``: the largest ``|(theta_x, theta_y)|`` of ``q+`` [rad] (theta_xy, ``d``
    coordinates per segment)."""
    m = q.size
    mm = m * m
    d = dofs(W1)
    gh = ROS2_GAMMA * h
    LU = buf[:mm].reshape((m, m))
    M = buf[mm: 2 * mm].reshape((m, m))
    Q = buf[2 * mm: 3 * mm].reshape((m, m))
    k1v = buf[3 * mm: 3 * mm + m]
    q1 = buf[3 * mm + m: 3 * mm + 2 * m]
    v1 = buf[3 * mm + 2 * m: 3 * mm + 3 * m]
    fd = np.empty(m * (m + 3))
    _forward(chart, q1, v1, tau, f, J1, W1, P, 0.0, ext if ext.size else np.zeros(m), fd)
    a1 = fd[:m]
    k1q = np.empty(m)
    rq = np.empty(m)
    rv = np.empty(m)
    for a in range(m):
        k1q[a] = v[a] + gh * k1v[a]
        rq[a] = v1[a] - 2.0 * k1q[a]
        rv[a] = a1[a] - 2.0 * k1v[a]
    k2 = np.zeros((m, 1))
    for a in range(m):
        for b in range(m):
            k2[a, 0] += M[a, b] * rv[b] - gh * Q[a, b] * rq[b]
    lu_apply(LU, piv, k2)
    err = 0.0
    total = 0.0
    for a in range(m):
        k2q = rq[a] + gh * k2[a, 0]
        out[a] = q[a] + h * (1.5 * k1q[a] + 0.5 * k2q)
        out[m + a] = v[a] + h * (1.5 * k1v[a] + 0.5 * k2[a, 0])
        total += out[a] + out[m + a]
        err = max(err, abs(0.5 * h * (k1q[a] + k2q)))
    bend = 0.0
    for i in range(m // d):
        bend = max(bend, math.sqrt(out[d * i] ** 2 + out[d * i + 1] ** 2))
    out[2 * m] = err if math.isfinite(total) else math.inf
    out[2 * m + 1] = bend
