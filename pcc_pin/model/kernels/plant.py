"""The plant's step (``PCCPlant``): a Rosenbrock-W method on ``y = (q, v)`` with an embedded
solution of lower order, one of :data:`METHODS` (the four-stage RA34PW2, or the two-stage
ROS2), its step matrix and first stage with the exact inertial derivatives
(:func:`e_plant_jacobian`) or with those of an earlier state (:func:`e_plant_reuse`), and its
later stages (:func:`e_plant_next`); the methods share every formula but their coefficients."""

from __future__ import annotations

import math

import numpy as np

from .blocks import jm_blocks_into
from .common import _F, _I, _V, ROWS, _check, _sig, dofs, entry, inline, jit, segments
from .dynamics import _add_stiffness, _impedance_into, id_derivatives, params
from .entries import _forward, k_inputs, k_pullback
from .linalg import lu_apply, lu_factor, mass_from_jacobians, spd_solve
from .views import shaped, unowned
from .work import (
    _STAGES,
    BUFFER,
    PARAMS,
    PIVOTS,
    PLANT_Y,
    POINT,
    SCRATCH,
    START,
    STATE_Q,
    STATE_V,
    TAU,
    ZERO,
    _derivatives,
    _stage,
    part,
)

#: ``gamma`` of the two-stage Rosenbrock method ROS2 (``HybridPlant``'s step): a root of
#: ``gamma^2 - 2 gamma + 1/2 = 0``, the smaller one (smaller error constant; both are
#: L-stable).
ROS2_GAMMA = 1.0 - 1.0 / math.sqrt(2.0)

# RA34PW2 (ROS34PW2) of J. Rang and L. Angermann, "New Rosenbrock W-methods of order 3 for
# partial differential algebraic equations of index 1", BIT Numer. Math. 45 (2005) 761-787,
# in the notation of Hairer and Wanner, *Solving ODE II*, IV.7 (7.4):
#
#     (I - h gamma W) k_i = h f(y + sum_j alpha_ij k_j) + h W sum_{j<i} gamma_ij k_j,
#     y+ = y + sum_i b_i k_i,   y^ = y + sum_i b^_i k_i,
#
# with any matrix W in place of the Jacobian (a W-method: order 3 whatever W, embedded order
# 2), L-stable and stiffly accurate (b_i = alpha_4i + gamma_4i). The published 17 digits.
#: ``gamma`` (the diagonal of the stage table) of RA34PW2.
RA34PW2_GAMMA = 4.3586652150845900e-01
#: RA34PW2's ``alpha_ij`` (strictly lower triangular), ``gamma_ij`` (lower triangular, the
#: diagonal ``RA34PW2_GAMMA``), ``b_i`` (third order) and ``b^_i`` (embedded, second order).
RA34PW2_ALPHA = np.array([
    [0.0, 0.0, 0.0, 0.0],
    [8.7173304301691801e-01, 0.0, 0.0, 0.0],
    [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0]])
RA34PW2_GAMMAS = np.array([
    [RA34PW2_GAMMA, 0.0, 0.0, 0.0],
    [-8.7173304301691801e-01, RA34PW2_GAMMA, 0.0, 0.0],
    [-9.0338057013044082e-01, 5.4180672388095326e-02, RA34PW2_GAMMA, 0.0],
    [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01, RA34PW2_GAMMA]])
RA34PW2_B = np.array([2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00,
                      4.3586652150845900e-01])
RA34PW2_BHAT = np.array([3.7810903145819369e-01, -9.6042292212423178e-02, 0.5,
                         2.1793326075422950e-01])
# RA34PW2's stage times ``c_i = sum_j alpha_ij`` [fractions of ``h``] (its stages, the most
# of any method: the buffer's room for ``z_i``, are ``.work._STAGES``).
_NODES = RA34PW2_ALPHA.sum(axis=1)
# Hairer and Wanner's transformed form (IV.7, (7.25)), which needs no product with W: with
# u_i = sum_j gamma_ij k_j and z_i = u_i / h,
#
#     (I - h gamma W) z_i = gamma (f(y + h sum_{j<i} a_ij z_j) + sum_{j<i} c_ij z_j),
#     y+ = y + h sum_i m_i z_i,     y+ - y^ = h sum_i e_i z_i,
#
# a = alpha Gamma^-1, c = diag(1/gamma) - Gamma^-1, m = b Gamma^-1, e = (b - b^) Gamma^-1.
_GI = np.linalg.inv(RA34PW2_GAMMAS)
_A = RA34PW2_ALPHA @ _GI
_C = np.tril(np.diag(1.0 / np.diag(RA34PW2_GAMMAS)) - _GI, -1)
_M = RA34PW2_B @ _GI
_E = (RA34PW2_B - RA34PW2_BHAT) @ _GI
# ROS2 (Verwer, Spee, Blom and Hundsdorfer 1999) in its own form, with the embedded linearly
# implicit Euler solution y^ = y + h k_1 (first order),
#
#     (I - g h W) k_1 = f(y),   (I - g h W) k_2 = f(y + h k_1) - 2 k_1,
#     y+ = y + h (3/2 k_1 + 1/2 k_2),
#
# is the form above with z_i = g k_i: a_21 = 1/g, c_21 = -2/g, m = (3, 1) / (2 g),
# e = (1, 1) / (2 g).
_G2 = ROS2_GAMMA
#: The methods of the plant's step, in the order of the kernels' ``method`` index: RA34PW2
#: with the velocities in the error norm (:func:`velocity_error`), and ROS2 with the angles'
#: error alone, as it was before RA34PW2 (the velocities' part made the environments' steps
#: 25-40 % more on a tracked target: ``PCCPlant``'s ``method``).
METHODS = ("ra34pw2", "ros2")
#: Each method's stages and the order ``p`` of its error estimate (``err ~ h^p``).
METHOD_STAGES = (_STAGES, 2)
METHOD_ERROR_ORDER = (3, 2)
_ROS2_A = np.zeros((_STAGES, _STAGES))
_ROS2_A[1, 0] = 1.0 / _G2
_ROS2_C = np.zeros((_STAGES, _STAGES))
_ROS2_C[1, 0] = -2.0 / _G2
_ROS2_M = np.array([1.5 / _G2, 0.5 / _G2, 0.0, 0.0])
_ROS2_E = np.array([0.5 / _G2, 0.5 / _G2, 0.0, 0.0])
# The kernels' tables, one row per method (ROS2's padded with zeros to four stages).
_GAMMA_OF = np.array([RA34PW2_GAMMA, _G2])
_STAGES_OF = np.array(METHOD_STAGES)
_VELOCITY_OF = np.array([True, False])
_A_OF = np.stack([_A, _ROS2_A])
_C_OF = np.stack([_C, _ROS2_C])
_M_OF = np.stack([_M, _ROS2_M])
_E_OF = np.stack([_E, _ROS2_E])
#: Each method's stage times ``c_i`` [fractions of ``h``] (ROS2's second stage at ``t + h``).
METHOD_NODES = (_NODES, np.array([0.0, 1.0]))
@inline
def _solve(S, M, Q, piv, gh, rq, rv, z, x):
    """``(I - g h J) z = r`` on ``y = (q, v)`` into ``z = [z_q | z_v]``: ``S z_v = M r_v - g h Q
    r_q``, ``z_q = r_q + g h z_v`` (:func:`e_plant_jacobian`), ``S`` factored (``x``: (m, 1)
    scratch)."""
    m = rq.size
    for a in range(m):
        acc = 0.0
        for b in range(m):
            acc += M[a, b] * rv[b] - gh * Q[a, b] * rq[b]
        x[a, 0] = acc
    lu_apply(S, piv, x)
    for a in range(m):
        z[m + a] = x[a, 0]
        z[a] = rq[a] + gh * x[a, 0]


@inline
def _point(chart, method, i, q, v, h, buf, W1, zero):
    """Stage ``i``'s point ``Y_i = y + h sum_{j<i} a_ij z_j`` (0-based ``i``; the ``a`` of
    :data:`METHODS` ``[method]``) into ``buf``'s
    ``Y``, and ``W1`` at ``(Y_q, Y_v, 0)`` (:func:`k_inputs`; ``zero`` (m) zeros); -1 if it is
    not a state (not finite, a length <= 0), else 0."""
    m = q.size
    o = PLANT_Y * m * m
    for a in range(m):
        dq = 0.0
        dv = 0.0
        for j in range(i):
            z = _stage(m, j)
            dq += _A_OF[method, i, j] * buf[z + a]
            dv += _A_OF[method, i, j] * buf[z + m + a]
        buf[o + a] = q[a] + h * dq
        buf[o + m + a] = v[a] + h * dv
    return -1 if k_inputs(chart, buf[o: o + m], buf[o + m: o + 2 * m], zero, W1) else 0


@entry(_sig(_I, _V, _V, _V, _V))
def k_plant_start(chart, q, dq, PW, carry):
    """A step's start: the plant's work array ``PW`` (:func:`plant_work`) at ``(q, qd)``:
    its ``W`` at ``(q, qd, 0)`` (:func:`k_inputs`, whose status it returns: sizes and
    finiteness of slots 0 and 1, the lengths), its ``q``, ``v`` copies of them, its ``tau``
    and the buffer's ``dID/dq``, ``dID/dqd`` from the plant's ``carry``
    (:func:`~.work.carry_size`: ``PW`` may be shared by the plants of one engine)."""
    q, dq, carry = unowned(q), unowned(dq), unowned(carry)  # (alive through the call)
    W, zero = part(PW, START), part(PW, ZERO)
    st = k_inputs(chart, q, dq, zero, W)
    if st:
        return st
    part(PW, STATE_Q)[:] = q
    part(PW, STATE_V)[:] = dq
    m = q.size
    part(PW, TAU)[:] = carry[:m]
    o = _derivatives(m)
    part(PW, BUFFER)[o: o + 2 * m * m] = carry[m: m + 2 * m * m]
    return 0


@jit
def _plant_stage(chart, method, q, v, tau, h, B, hb, P, ext, buf, piv, W1, zero, T):
    """The step matrix and first stage of :func:`e_plant_jacobian` from ``B``, ``hb = C v +
    G`` and the ``dID/dq``, ``dID/dqd`` in ``buf``; stores ``D`` there (for the last stage's
    :func:`velocity_error`); ``T`` scratch (``6 m^2 + 2 m`` entries)."""
    m = q.size
    mm = m * m
    o = _derivatives(m)
    DD = shaped(buf[o: o + 2 * mm], (2, m, m))
    Dq, Dv = DD[0], DD[1]
    A, Dm, dAt, dDw, rhs = _impedance_into(chart, q, v, tau, P, T)
    Pv = shaped(T[4 * mm + m: 5 * mm + m], (m, m))
    x = shaped(T[5 * mm + m: 5 * mm + 2 * m], (m, 1))
    buf[o + 2 * mm: o + 3 * mm] = shaped(Dm, (mm,))
    o_f = params(P)[1]
    g = _GAMMA_OF[method]
    gh = g * h
    SMQ = shaped(buf[: 3 * mm], (3, m, m))
    S, M, Q = SMQ[0], SMQ[1], SMQ[2]
    Pv[:, :] = Dv  # dID/dqd - dQ_e/dqd, then + D below (the order of main's sums)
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
    z = buf[_stage(m, 0): _stage(m, 1)]
    for a in range(m):
        acc = rhs[a] - hb[a]  # M a
        if forced:
            acc += ext[a]
        for b in range(m):
            S[a, b] = M[a, b] + gh * (Pv[a, b] + Dm[a, b]) + gh * gh * Q[a, b]
            acc -= gh * Q[a, b] * v[b]
        x[a, 0] = g * acc
    lu_factor(S, piv)
    lu_apply(S, piv, x)
    for a in range(m):  # z_1 = (I - g h J)^-1 g f(y)
        z[m + a] = x[a, 0]
        z[a] = g * v[a] + gh * x[a, 0]
    return _point(chart, method, 1, q, v, h, buf, W1, zero)


@entry(_sig(_I, _I, _F, _V, _V, _V, _V, _V, _V, _V))
def e_plant_jacobian(chart, method, h, f, Rq1, Rv1, MT1, PW, carry, ext):
    """The plant's step matrix and first stage (``PCCPlant``; ``method`` the index of one of
    :data:`METHODS`, whose ``gamma`` is ``g`` below) from the plant's work array ``PW``
    (:func:`plant_work`, after :func:`k_plant_start` at ``(q, v)``; ``tau`` in it checked
    here, slot 3), after ``computeRNEADerivatives`` at its ``W``'s ``(xi, v, 0)`` (``f`` =
    its ``data.tau``, ``C v + G``; flat views of ``dtau_dq``, ``dtau_dv``, ``M.T``).

    The ODE ``y' = (v, a(q, v))`` has the Jacobian ``[[0, I], [-M^-1 Q, -M^-1 Pv]]`` with the
    residual ``R = ID(q, v, a) + F a + K q + D(q) v - A(q) tau`` of (16), ``M = dR/da = B + F``,
    ``Q = dR/dq = dID/dq + K + d(D v)/dq - d(A tau)/dq``, ``Pv = dR/dv = dID/dv + D``; here
    ``dID/dq``, ``dID/dv`` are taken at ``qdd = 0`` (this leaves out ``d(B qdd)/dq``: the method
    keeps its order for any Jacobian, being a W-method, and needs no forward dynamics first).
    A Rosenbrock stage ``(I - g h J) z = r`` reads

        S z_v = M r_v - g h Q r_q,    z_q = r_q + g h z_v,    S = M + g h Pv + g^2 h^2 Q

    and for the first, ``r = g f(y) = g (v, a)``, ``M a = A tau - C v - G - K q - D v``.
    Writes the buffer (:func:`buffer_size`: ``[LU of S | M | Q | Y | z_1 .. z_4 | dID/dq |
    dID/dqd | D]``, matrices row-major; ``Y = y + h a_21 z_1``, where the second stage
    evaluates ``f``; ``dID/dq``, ``dID/dqd`` for :func:`e_plant_reuse`, also into the
    plant's ``carry``, whence :func:`k_plant_start` restores them; ``D`` for
    :func:`e_plant_next`'s last stage), the pivots and ``W1`` at ``(Y_q, Y_v, 0)``
    (:func:`k_inputs`; status -1 if ``Y`` is not a state: not finite, or a length <= 0).

    External forces ``ext = [Q_e (m) | dQ_e/dq | dQ_e/dqd (m^2 each, row-major)]`` (or empty:
    none) enter as ``R - Q_e``: ``Q -= dQ_e/dq``, ``Pv -= dQ_e/dqd`` and ``M a += Q_e``.
    """
    f, Rq1, Rv1, MT1, ext = unowned(f), unowned(Rq1), unowned(Rv1), unowned(MT1), unowned(ext)
    W, W1, P, buf, T = part(PW, START), part(PW, POINT), part(PW, PARAMS), part(PW, BUFFER), \
        part(PW, SCRATCH)
    q, v, tau, piv, zero = part(PW, STATE_Q), part(PW, STATE_V), part(PW, TAU), part(PW, PIVOTS), \
        part(PW, ZERO)
    m = q.size
    nv = f.size
    mm = m * m
    st = _check(tau, m, 3)
    if st:
        return st
    Dq, Dv, B = id_derivatives(chart, q, v, zero, W, f, shaped(Rq1, (nv, nv)),
                               shaped(Rv1, (nv, nv)), shaped(MT1, (nv, nv)))
    o = _derivatives(m)
    buf[o: o + mm] = shaped(Dq, (mm,))
    buf[o + mm: o + 2 * mm] = shaped(Dv, (mm,))
    unowned(carry)[m: m + 2 * mm] = buf[o: o + 2 * mm]  # for later steps' reuse
    hb = T[:m]
    k_pullback(chart, q, f, W, hb)
    return _plant_stage(chart, method, q, v, tau, h, B, hb, P, ext, buf, piv, W1, zero, T[m:])


@entry(_sig(_I, _I, _F, _V, _V, _V, _V))
def e_plant_reuse(chart, method, h, f, J1, PW, ext):
    """:func:`e_plant_jacobian` with the ``dID/dq``, ``dID/dqd`` it stored in ``PW`` at an
    earlier state (both methods are W-methods: they keep their order for any approximation of
    the Jacobian), after ``pin.rnea`` (``f``) and ``computeJointJacobians`` (``J1``) at ``W``'s
    ``(xi, v, 0)`` instead of ``computeRNEADerivatives``: ``B`` (:func:`~.entries.e_mass`),
    the springs, damping, actuation and ``ext`` (with its derivatives) are those of ``(q,
    v)``; only the inertial terms' derivatives are stale."""
    f, J1, ext = unowned(f), unowned(J1), unowned(ext)
    W, W1, P, buf, T = part(PW, START), part(PW, POINT), part(PW, PARAMS), part(PW, BUFFER), \
        part(PW, SCRATCH)
    q, v, tau, piv, zero = part(PW, STATE_Q), part(PW, STATE_V), part(PW, TAU), part(PW, PIVOTS), \
        part(PW, ZERO)
    m = q.size
    mm = m * m
    st = _check(tau, m, 3)
    if st:
        return st
    n, d, R = segments(W), dofs(W), ROWS[chart]
    B, G, hb = shaped(T[:mm], (m, m)), T[mm: mm + m], T[mm + m: mm + 2 * m]
    o = mm + 2 * m + n * R * d
    Jb = shaped(T[mm + 2 * m: o], (n, R, d))
    jm_blocks_into(chart, q, W, Jb)
    mass_from_jacobians(chart, shaped(J1, (J1.size // 6, 6)).T, W, Jb, B, G, T[o:])
    k_pullback(chart, q, f, W, hb)
    return _plant_stage(chart, method, q, v, tau, h, B, hb, P, ext, buf, piv, W1, zero, T[o:])


@jit
def velocity_error(kmin, M, D, ev, x, Lc):
    """The velocity part of the step's error norm [rad, or m for ``delta_L``]: the swing a
    velocity error ``ev`` makes, ``min(sqrt(ev^T M ev / k_min), max |D^-1 M ev|)``. A mode of
    mass ``b``, damping ``beta`` and stiffness ``k`` answers a velocity error ``dv`` with a
    swing of about ``dv b / (beta + sqrt(b k))``: ``dv / w`` where it rings (``w = sqrt(k /
    b)``; then the first bound, the largest displacement of any one coordinate whose spring,
    ``k_min`` the smallest positive diagonal entry of ``K``, holds the error's kinetic energy
    ``ev^T M ev / 2``, is the tighter) and ``dv b / beta`` where damping stops it first (the
    point-mass arm's light, overdamped modes, ``beta / b`` to ~1e6 1/s: the second). So a
    slow mode's velocity error weighs most, and the large velocity errors of the stiff,
    overdamped modes, which a Rosenbrock step leaves at any ``h`` above ``b / beta`` and
    which move nothing, little. The second bound is inf where ``D`` is singular (no damping):
    the first alone; 0 if no coordinate has a spring (``kmin`` inf) and ``D`` is singular.
    ``x`` (m, 1) and ``Lc`` (m, m): scratch."""
    m = ev.size
    e = 0.0
    for a in range(m):
        acc = 0.0
        for b in range(m):
            acc += M[a, b] * ev[b]
        e += ev[a] * acc
        x[a, 0] = acc
    energy = math.sqrt(max(e, 0.0) / kmin) if kmin < math.inf else math.inf
    spd_solve(D, x, Lc)
    damped = 0.0
    for a in range(m):
        damped = max(damped, abs(x[a, 0]))
    if not math.isfinite(damped):
        damped = math.inf
    out = min(energy, damped)
    return out if out < math.inf else 0.0


@entry(_sig(_I, _I, _I, _F, _V, _V, _V, _V, _V))
def e_plant_next(chart, method, i, h, f, J1, PW, ext, out):
    """Stage ``i`` (1 to its stages - 1, 0-based) of the plant's step (:data:`METHODS`
    ``[method]``: ``gamma``, ``a``, ``c``, ``m``, ``e`` its table's; ``PW`` from
    :func:`e_plant_jacobian` and the earlier stages) at its point ``Y`` in ``PW``, from the
    forward dynamics ``a(Y)`` (:func:`e_forward` with the external force ``ext`` (m, or
    empty), ``f`` the RNEA and ``J1`` the joint Jacobians at ``W1``'s ``xi``):
    ``z_i = (I - g h J)^-1 g (f(Y) + sum_{j<i} c_ij z_j)``; then the next stage's point
    (``Y``, ``W1``; status -1 if it is not a state) or, after the last, ``out = [q+ | v+ | err
    | bend]``: ``y+ = y + h sum m_j z_j``, ``err = max(max |e_q|, velocity_error(e_v))`` (``M``
    and ``D`` at ``(q, v)``, as :func:`e_plant_jacobian` stored them) of
    ``e = y+ - y^ = h sum e_j z_j`` (the distance to the embedded second-order solution: the
    step's local error estimate, ``~ h^3``; inf if ``y+`` is not finite), ``bend`` the largest
    ``|(theta_x, theta_y)|`` of ``q+`` [rad] (theta_xy, ``d`` coordinates per segment). For
    ``"ros2"``: ``y^`` is first order (``e ~ h^2``) and ``err = max |e_q|``."""
    f, J1, ext, out = unowned(f), unowned(J1), unowned(ext), unowned(out)
    W1, P, buf, T = part(PW, POINT), part(PW, PARAMS), part(PW, BUFFER), part(PW, SCRATCH)
    q, v, tau, piv, zero = part(PW, STATE_Q), part(PW, STATE_V), part(PW, TAU), part(PW, PIVOTS), \
        part(PW, ZERO)
    m = q.size
    mm = m * m
    g = _GAMMA_OF[method]
    stages = _STAGES_OF[method]
    o = PLANT_Y * mm
    k = m * (m + 3)
    fd, rq, rv, ev = T[:k], T[k: k + m], T[k + m: k + 2 * m], T[k + 2 * m: k + 3 * m]
    x = shaped(T[k + 3 * m: k + 4 * m], (m, 1))
    _forward(chart, buf[o: o + m], buf[o + m: o + 2 * m], tau, f, J1, W1, P, 0.0,
             ext if ext.size else zero, fd, T[k + 5 * m + mm:])
    for a in range(m):
        dq = buf[o + m + a]
        dv = fd[a]
        for j in range(i):
            z = _stage(m, j)
            dq += _C_OF[method, i, j] * buf[z + a]
            dv += _C_OF[method, i, j] * buf[z + m + a]
        rq[a] = g * dq
        rv[a] = g * dv
    SMQ = shaped(buf[: 3 * mm], (3, m, m))
    S, M, Q = SMQ[0], SMQ[1], SMQ[2]
    zi = _stage(m, i)
    _solve(S, M, Q, piv, g * h, rq, rv, buf[zi: zi + 2 * m], x)
    if i < stages - 1:
        return _point(chart, method, i + 1, q, v, h, buf, W1, zero)
    eq = 0.0
    ev[:] = 0.0
    total = 0.0
    for a in range(m):
        yq = 0.0
        yv = 0.0
        e = 0.0
        for j in range(stages):
            z = _stage(m, j)
            yq += _M_OF[method, j] * buf[z + a]
            yv += _M_OF[method, j] * buf[z + m + a]
            e += _E_OF[method, j] * buf[z + a]
            ev[a] += _E_OF[method, j] * buf[z + m + a]
        out[a] = q[a] + h * yq
        out[m + a] = v[a] + h * yv
        ev[a] *= h
        total += out[a] + out[m + a]
        eq = max(eq, abs(h * e))
    err = eq
    if _VELOCITY_OF[method]:
        od = _derivatives(m) + 2 * mm
        D = shaped(buf[od: od + mm], (m, m))
        xe = shaped(T[k + 4 * m: k + 5 * m], (m, 1))
        Lc = shaped(T[k + 5 * m: k + 5 * m + mm], (m, m))
        err = max(eq, velocity_error(buf[od + mm], M, D, ev, xe, Lc))
    d = dofs(W1)
    bend = 0.0
    for k in range(m // d):
        bend = max(bend, math.sqrt(out[d * k] ** 2 + out[d * k + 1] ** 2))
    out[2 * m] = err if math.isfinite(total) else math.inf
    out[2 * m + 1] = bend
    return 0
