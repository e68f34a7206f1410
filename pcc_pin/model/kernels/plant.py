"""The plant's step (``PCCPlant``): a Rosenbrock-W method on ``y = (q, v)`` with an embedded
solution of lower order, one of :data:`METHODS` (the four-stage RA34PW2, or the two-stage
ROS2), its step matrix and first stage with the exact inertial derivatives
(:func:`e_plant_jacobian`) or with those of an earlier state (:func:`e_plant_reuse`), and its
later stages (:func:`e_plant_next`); the methods share every formula but their coefficients."""

from __future__ import annotations

import math

import numpy as np

from .common import _F, _I, _V, _check, _sig, dofs, entry, jit, offsets
from .dynamics import _add_stiffness, _impedance_all, id_derivatives, params, stiffness_diagonal
from .entries import _forward, e_mass, k_inputs, k_pullback
from .linalg import lu_apply, lu_factor, spd_solve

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
# RA34PW2's stages (the most of any method: the buffer's room for ``z_i``) and their times
# ``c_i = sum_j alpha_ij`` [fractions of ``h``].
_STAGES = 4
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
#: Offset of the stage's point ``Y`` in the plant's buffer (:func:`buffer_size`) of ``m``
#: coordinates: ``PLANT_Y * m * m``.
PLANT_Y = 3


def buffer_size(m: int) -> int:
    """Length of the plant's step buffer for ``m`` coordinates (``mm = m^2``): ``[LU of S | M
    | Q | Y (the stage's point: q, v) | z_1 .. z_4 (q, v each) | dID/dq | dID/dqd | D |
    k_min]`` (``D`` the damping at the step's start, ``k_min`` of :func:`plant_work`)."""
    return _buffer_size(m)


@jit
def _buffer_size(m):
    return _derivatives(m) + 3 * m * m + 1


@jit
def work_offsets(chart, n, m):
    """Offsets in a plant's work array (:func:`plant_work`) of an ``n``-segment arm of ``m``
    coordinates: ``(W, W1, P, buffer, q, v, tau, pivots, zero, size)``."""
    size_w = offsets(chart, n)[5]
    o_w1 = 2 + size_w
    o_p = o_w1 + size_w
    o_b = o_p + 6 * n + m + 2
    o_q = o_b + _buffer_size(m)
    return 2, o_w1, o_p, o_b, o_q, o_q + m, o_q + 2 * m, o_q + 3 * m, o_q + 4 * m, o_q + 5 * m


@jit
def _parts(chart, PW):
    """The views of a plant's work array (:func:`plant_work`): ``(W, W1, P, buf, q, v, tau,
    piv, zero)``."""
    n = int(PW[0])
    m = int(PW[1]) * n
    o_w, o_w1, o_p, o_b, o_q, o_v, o_t, o_piv, o_z, size = work_offsets(chart, n, m)
    return (PW[o_w: o_w1], PW[o_w1: o_p], PW[o_p: o_b], PW[o_b: o_q], PW[o_q: o_v],
            PW[o_v: o_t], PW[o_t: o_piv], PW[o_piv: o_z].view(np.int64), PW[o_z: size])


def plant_work(chart: int, W: np.ndarray, P: np.ndarray, n: int, d: int) -> np.ndarray:
    """A plant's work array, all a step's kernels take but the Pinocchio results (one
    argument: each array argument costs ~0.06 us at the call): ``[n | d | W (the step's
    start, at (q, v, 0)) | W1 (the stages' points) | P | buffer (:func:`buffer_size`) | q | v
    | tau | pivots (int64) | zero]``, the two work arrays copies of the arm's template ``W``,
    ``P`` its parameters (both fixed per arm); the buffer's last entry ``k_min``, the
    smallest positive diagonal entry of ``K`` (inf if none; of :func:`velocity_error`), set
    once here; the kernels write the rest (:func:`k_plant_start`: ``W``, ``q``, ``v``; the
    caller ``tau``; ``zero`` stays zero)."""
    m = d * n
    o_w, o_w1, o_p, o_b, o_q, _, _, _, _, size = work_offsets(chart, n, m)
    PW = np.zeros(size)
    PW[0], PW[1] = n, d
    PW[o_w: o_w1] = W
    PW[o_w1: o_p] = W
    PW[o_p: o_b] = P
    k = stiffness_diagonal(chart, P, m)
    PW[o_q - 1] = k[k > 0.0].min() if (k > 0.0).any() else math.inf
    return PW


@jit
def _stage(m, j):
    """Offset of ``z_(j+1)`` (0-based ``j``) in the plant's buffer (:func:`buffer_size`)."""
    return PLANT_Y * m * m + 2 * m * (j + 1)


@jit
def _derivatives(m):
    """Offset of ``dID/dq`` in the plant's buffer (:func:`buffer_size`; then ``dID/dqd`` and
    ``D``, ``m^2`` each, and ``k_min``)."""
    return _stage(m, _STAGES)


@jit
def _solve(S, M, Q, piv, gh, rq, rv, z):
    """``(I - g h J) z = r`` on ``y = (q, v)`` into ``z = [z_q | z_v]``: ``S z_v = M r_v - g h Q
    r_q``, ``z_q = r_q + g h z_v`` (:func:`e_plant_jacobian`), ``S`` factored."""
    m = rq.size
    x = np.empty((m, 1))
    for a in range(m):
        acc = 0.0
        for b in range(m):
            acc += M[a, b] * rv[b] - gh * Q[a, b] * rq[b]
        x[a, 0] = acc
    lu_apply(S, piv, x)
    for a in range(m):
        z[m + a] = x[a, 0]
        z[a] = rq[a] + gh * x[a, 0]


@jit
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


@entry(_sig(_I, _V, _V, _V))
def k_plant_start(chart, q, dq, PW):
    """A step's start: the plant's work array ``PW`` (:func:`plant_work`) at ``(q, qd)``:
    its ``W`` at ``(q, qd, 0)`` (:func:`k_inputs`, whose status it returns: sizes and
    finiteness of slots 0 and 1, the lengths), its ``q``, ``v`` copies of them."""
    W, _, _, _, q0, v0, _, _, zero = _parts(chart, PW)
    st = k_inputs(chart, q, dq, zero, W)
    if st:
        return st
    q0[:] = q
    v0[:] = dq
    return 0


@jit
def _plant_stage(chart, method, q, v, tau, h, B, hb, P, ext, buf, piv, W1, zero):
    """The step matrix and first stage of :func:`e_plant_jacobian` from ``B``, ``hb = C v +
    G`` and the ``dID/dq``, ``dID/dqd`` in ``buf``; stores ``D`` there (for the last stage's
    :func:`velocity_error`)."""
    m = q.size
    mm = m * m
    o = _derivatives(m)
    Dq = buf[o: o + mm].reshape((m, m))
    Dv = buf[o + mm: o + 2 * mm].reshape((m, m))
    A, Dm, dAt, dDw, rhs = _impedance_all(chart, q, v, tau, P)
    buf[o + 2 * mm: o + 3 * mm] = Dm.ravel()
    o_f = params(P)[1]
    g = _GAMMA_OF[method]
    gh = g * h
    S = buf[:mm].reshape((m, m))
    M = buf[mm: 2 * mm].reshape((m, m))
    Q = buf[2 * mm: 3 * mm].reshape((m, m))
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
    z = buf[_stage(m, 0): _stage(m, 1)]
    x = np.empty((m, 1))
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


@entry(_sig(_I, _I, _F, _V, _V, _V, _V, _V, _V))
def e_plant_jacobian(chart, method, h, f, Rq1, Rv1, MT1, PW, ext):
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
    evaluates ``f``; ``dID/dq``, ``dID/dqd`` for :func:`e_plant_reuse`, ``D`` for
    :func:`e_plant_next`'s last stage), the pivots and ``W1`` at ``(Y_q, Y_v, 0)``
    (:func:`k_inputs`; status -1 if ``Y`` is not a state: not finite, or a length <= 0).

    External forces ``ext = [Q_e (m) | dQ_e/dq | dQ_e/dqd (m^2 each, row-major)]`` (or empty:
    none) enter as ``R - Q_e``: ``Q -= dQ_e/dq``, ``Pv -= dQ_e/dqd`` and ``M a += Q_e``.
    """
    W, W1, P, buf, q, v, tau, piv, zero = _parts(chart, PW)
    m = q.size
    nv = f.size
    mm = m * m
    st = _check(tau, m, 3)
    if st:
        return st
    Dq, Dv, B = id_derivatives(chart, q, v, zero, W, f, Rq1.reshape((nv, nv)),
                               Rv1.reshape((nv, nv)), MT1.reshape((nv, nv)))
    o = _derivatives(m)
    buf[o: o + mm] = Dq.ravel()
    buf[o + mm: o + 2 * mm] = Dv.ravel()
    hb = np.empty(m)
    k_pullback(chart, q, f, W, hb)
    return _plant_stage(chart, method, q, v, tau, h, B, hb, P, ext, buf, piv, W1, zero)


@entry(_sig(_I, _I, _F, _V, _V, _V, _V))
def e_plant_reuse(chart, method, h, f, J1, PW, ext):
    """:func:`e_plant_jacobian` with the ``dID/dq``, ``dID/dqd`` it stored in ``PW`` at an
    earlier state (both methods are W-methods: they keep their order for any approximation of
    the Jacobian), after ``pin.rnea`` (``f``) and ``computeJointJacobians`` (``J1``) at ``W``'s
    ``(xi, v, 0)`` instead of ``computeRNEADerivatives``: ``B`` (:func:`~.entries.e_mass`),
    the springs, damping, actuation and ``ext`` (with its derivatives) are those of ``(q,
    v)``; only the inertial terms' derivatives are stale."""
    W, W1, P, buf, q, v, tau, piv, zero = _parts(chart, PW)
    m = q.size
    st = _check(tau, m, 3)
    if st:
        return st
    B = e_mass(chart, q, J1, W)[0]
    hb = np.empty(m)
    k_pullback(chart, q, f, W, hb)
    return _plant_stage(chart, method, q, v, tau, h, B, hb, P, ext, buf, piv, W1, zero)


@jit
def velocity_error(kmin, M, D, ev):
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
    the first alone; 0 if no coordinate has a spring (``kmin`` inf) and ``D`` is singular."""
    m = ev.size
    e = 0.0
    x = np.empty((m, 1))
    for a in range(m):
        acc = 0.0
        for b in range(m):
            acc += M[a, b] * ev[b]
        e += ev[a] * acc
        x[a, 0] = acc
    energy = math.sqrt(max(e, 0.0) / kmin) if kmin < math.inf else math.inf
    spd_solve(D, x)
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
    _, W1, P, buf, q, v, tau, piv, zero = _parts(chart, PW)
    m = q.size
    mm = m * m
    g = _GAMMA_OF[method]
    stages = _STAGES_OF[method]
    o = PLANT_Y * mm
    fd = np.empty(m * (m + 3))
    _forward(chart, buf[o: o + m], buf[o + m: o + 2 * m], tau, f, J1, W1, P, 0.0,
             ext if ext.size else zero, fd)
    rq = np.empty(m)
    rv = np.empty(m)
    for a in range(m):
        dq = buf[o + m + a]
        dv = fd[a]
        for j in range(i):
            z = _stage(m, j)
            dq += _C_OF[method, i, j] * buf[z + a]
            dv += _C_OF[method, i, j] * buf[z + m + a]
        rq[a] = g * dq
        rv[a] = g * dv
    S = buf[:mm].reshape((m, m))
    M = buf[mm: 2 * mm].reshape((m, m))
    Q = buf[2 * mm: 3 * mm].reshape((m, m))
    zi = _stage(m, i)
    _solve(S, M, Q, piv, g * h, rq, rv, buf[zi: zi + 2 * m])
    if i < stages - 1:
        return _point(chart, method, i + 1, q, v, h, buf, W1, zero)
    eq = 0.0
    ev = np.zeros(m)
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
        D = buf[od: od + mm].reshape((m, m))
        err = max(eq, velocity_error(buf[od + mm], M, D, ev))
    d = dofs(W1)
    bend = 0.0
    for k in range(m // d):
        bend = max(bend, math.sqrt(out[d * k] ** 2 + out[d * k + 1] ** 2))
    out[2 * m] = err if math.isfinite(total) else math.inf
    out[2 * m + 1] = bend
    return 0
