"""The entry points, with explicit signatures (package docstring): what the front end
(:mod:`pcc_pin.model.engine`) calls."""

from __future__ import annotations

import numpy as np

from .blocks import blocks, jm_blocks, jm_blocks_into
from .common import (
    _F,
    _I,
    _V,
    NS,
    PHI_THETA,
    ROWS,
    _check2,
    _check3,
    _sig,
    dofs,
    entry,
    jit,
    segments,
    set_lengths,
)
from .dynamics import (
    _add_stiffness,
    _impedance_all,
    _impedance_into,
    id_derivatives,
    impedance,
    params,
    stiffness_diagonal,
)
from .linalg import (
    _dense,
    _left,
    _mass_work,
    _right,
    mass_from_jacobians,
    point_jacobian,
    spd_solve,
    tip_point,
)
from .maps import polarised_inputs, pt_pullback, pt_rnea_inputs, xy_pullback, xy_rnea_inputs
from .scalars import pt_shapes, xy_segment
from .views import shaped

# ----------------------------------------------------------------------------- entry points


@entry(_sig(_I, _V, _V, _V, _V))
def k_inputs(chart, q, dq, ddq, W):
    """Scalars and ``(xi, v, a)`` at ``(q, qd, qdd)`` into ``W``; returns the status (sizes
    and finiteness of slots 0-2; with ``delta_L`` the current lengths ``L0 + delta_L`` go to
    ``W[:n]`` first, ``LENGTH`` of slot 0 unless all are > 0)."""
    n, d = segments(W), dofs(W)
    m = d * n
    st = _check3(q, 0, dq, 1, ddq, 2, m)
    if st:
        return st
    st = set_lengths(q, W, chart)
    if st:
        return st
    if chart == PHI_THETA:
        pt_rnea_inputs(q, dq, ddq, W)
    else:
        xy_rnea_inputs(q, dq, ddq, W)
    return 0


@entry(_sig(_I, _V, _V, _V, _V))
def k_pullback(chart, q, f, W, out):
    """``out = Jm^T f`` (2n,) from the scalars in ``W`` (``out`` allocated by the caller: a
    returned array costs more to hand back from compiled code)."""
    if chart == PHI_THETA:
        pt_pullback(f, W, out)
    else:
        xy_pullback(q, f, W, out)


@entry(_sig(_I, _V, _V, _V))
def e_mass(chart, q, J1, W):
    """``(B, G)`` from the flat view ``J1 = data.J.T.ravel()`` of the joint Jacobians."""
    m = q.size
    nv = J1.size // 6
    Jb = jm_blocks(chart, q, W)
    B, G = np.empty((m, m)), np.empty(m)
    mass_from_jacobians(chart, J1.reshape((nv, 6)).T, W, Jb, B, G,
                        np.empty(_mass_work(Jb.shape[0], Jb.shape[2])))
    return B, G


@entry(_sig(_I, _V, _V, _V))
def e_jacobians(chart, q, dq, W):
    """Dense ``(Jm, dJm/dt)`` (nv, 2n) at the scalars in ``W`` and velocity ``dq``."""
    Jb, Jd, _, _, _ = blocks(chart, q, dq, dq, W, np.zeros(ROWS[chart] * segments(W)), 1)
    return _dense(Jb), _dense(Jd)


@entry(_sig(_I, _V, _V, _V, _V, _V))
def e_map_derivatives(chart, q, dq, ddq, W, f):
    """Dense ``(Jm, dJm/dt, Vq, Aq, Ff)`` (``Ff`` (m, m); the rest (nv, m)) at the scalars
    in ``W``, velocity ``dq``, acceleration ``ddq`` and joint forces ``f`` (nv,): what a
    model carrying the augmented chain (``HybridArm``) needs to pull its derivatives back."""
    Jb, Jd, Vq, Aq, Ff = blocks(chart, q, dq, ddq, W, f, 1)
    n, d = Jb.shape[0], Jb.shape[2]
    F = np.zeros((d * n, d * n))
    for i in range(n):
        for a in range(d):
            for b in range(d):
                F[d * i + a, d * i + b] = Ff[i, a, b]
    return _dense(Jb), _dense(Jd), _dense(Vq), _dense(Aq), F


@entry(_sig(_I, _V, _V, _V, _V, _V))
def e_coriolis(chart, q, dq, W, MT1, C1):
    """``C = Jm^T (M dJm/dt + C_xi Jm)`` from flat views of ``data.M.T`` and ``data.C``
    (column-major, so ``C1`` reads ``C_xi^T`` by rows)."""
    m = q.size
    nv = ROWS[chart] * segments(W)
    Jb, Jd, _, _, _ = blocks(chart, q, dq, dq, W, np.zeros(nv), 1)
    Cx = C1.reshape((nv, nv)).T
    Z = np.empty((m, nv))
    out = np.empty((m, m))
    _left(Jb, MT1.reshape((nv, nv)), Z)
    _right(Z, Jd, out, False)
    _left(Jb, Cx.copy(), Z)
    _right(Z, Jb, out, True)
    return out


def forward_work(chart: int, n: int, d: int) -> int:
    """Length of :func:`_forward`'s scratch ``T`` for ``n`` segments of ``d`` coordinates."""
    return _forward_work(chart, n, d)


@jit
def _forward_work(chart, n, d):
    m = d * n
    return n * ROWS[chart] * d + _mass_work(n, d) + 6 * m * m + m


@jit
def _forward(chart, q, dq, tau, f, J1, W, P, h, ext, out, T):
    """:func:`e_forward` of checked arguments (``T``: scratch of :func:`forward_work`
    entries)."""
    m = q.size
    mm = m * m
    nv = J1.size // 6
    n, d = segments(W), dofs(W)
    B = shaped(out[m: m + mm], (m, m))
    G = out[m + mm: 2 * m + mm]
    hb = out[2 * m + mm: 3 * m + mm]
    o = n * ROWS[chart] * d
    Jb = shaped(T[:o], (n, ROWS[chart], d))
    jm_blocks_into(chart, q, W, Jb)
    mass_from_jacobians(chart, shaped(J1, (nv, 6)).T, W, Jb, B, G, T[o:])
    o += _mass_work(n, d)
    k_pullback(chart, q, f, W, hb)
    A, Dm, dAt, dDw, rhs = _impedance_into(chart, q, dq, tau, P, T[o:])
    o += 4 * mm + m
    ML = shaped(T[o: o + 2 * mm], (2, m, m))
    M = ML[0]
    M[:, :] = B
    o_f = params(P)[1]
    for a in range(m):
        if h != 0.0:  # (h D and h^2 K: zero in the forward dynamics itself)
            for b in range(m):
                M[a, b] += h * Dm[a, b]
        M[a, a] += P[o_f + a]
    if h != 0.0:
        _add_stiffness(chart, P, M, h * h)
    qdd = shaped(out[:m], (m, 1))
    for a in range(m):
        qdd[a, 0] = rhs[a] - hb[a] + ext[a]
    if h != 0.0:  # - h K qd
        k = stiffness_diagonal(chart, P, m)
        for a in range(m):
            qdd[a, 0] -= h * k[a] * dq[a]
    spd_solve(M, qdd, ML[1])


@entry(_sig(_I, _V, _V, _V, _V, _V, _V, _V, _F, _V, _V))
def e_forward(chart, q, dq, tau, f, J1, W, P, h, ext, out):
    """``out = [qdd (m) | B (m^2, row-major) | G (m) | C qd + G (m)]`` of (16) with an
    implicit step ``h`` [s] and the generalised force ``ext`` (m) of external wrenches:

        (B + F + h D + h^2 K) qdd = A tau + ext - (C qd + G) - K (q + h qd) - D qd

    (``F`` the chart's diagonal inertia floor ``P[4n:]``); ``h = 0`` is the forward dynamics,
    ``h > 0`` makes ``qd+ = qd + h qdd``, ``q+ = q + h qd+`` the backward-Euler step in the
    damping and springs (the MPC's model). ``f = RNEA(xi, Jm qd, dJm/dt qd)``, ``J1`` the
    joint Jacobians at ``xi``. Cholesky; LU if a pivot fails. (One output buffer: every
    array argument or returned array costs ~0.1-0.2 us at the call.)
    """
    st = _check2(tau, 3, ext, 3, q.size)
    if st:
        return st
    _forward(chart, q, dq, tau, f, J1, W, P, h, ext, out,
             np.empty(_forward_work(chart, segments(W), dofs(W))))
    return 0


@entry(_sig(_I, _V, _V, _V, _V, _V, _V, _V, _V))
def e_id_derivatives(chart, q, dq, ddq, W, f, Rq1, Rv1, MT1):
    """``(dID/dq, dID/dqd, B)`` from flat views of ``dtau_dq``, ``dtau_dv``, ``M.T``."""
    nv = f.size
    return id_derivatives(chart, q, dq, ddq, W, f, Rq1.reshape((nv, nv)),
                          Rv1.reshape((nv, nv)), MT1.reshape((nv, nv)))


@entry(_sig(_I, _V, _V, _V, _V, _V, _V, _V, _V, _V, _V, _F, _V))
def e_forward_derivatives(chart, q, dq, qdd, tau, W, f, Rq1, Rv1, MT1, P, h, dext):
    """``[d qdd/dq | d qdd/dqd | d qdd/dtau]`` (m, 3m) of :func:`e_forward` after
    ``computeRNEADerivatives`` at ``(xi, v, a(qdd))``. With the residual
    ``R = ID(q, qd, qdd) + F qdd + K (q + h qd + h^2 qdd) + D(q) (qd + h qdd) - A(q) tau - Q``
    (``Q`` the external wrenches' generalised force, ``dext`` = ``dQ/dq`` (m, m) row-major, or
    empty without wrenches) and ``M = dR/dqdd = B + F + h D + h^2 K``:

        d qdd/dq   = -M^-1 (dID/dq + K + d(D w)/dq - d(A tau)/dq - dQ/dq),   w = qd + h qdd
        d qdd/dqd  = -M^-1 (dID/dqd + D + h K)
        d qdd/dtau =  M^-1 A

    (``dID/dq`` at the forward-dynamics ``qdd`` holds the ``dB/dq qdd`` term, as in
    Pinocchio's ABA derivatives).
    """
    m = q.size
    nv = f.size
    Dq, Dv, B = id_derivatives(chart, q, dq, qdd, W, f, Rq1.reshape((nv, nv)),
                               Rv1.reshape((nv, nv)), MT1.reshape((nv, nv)))
    w = np.empty(m)
    for k in range(m):
        w[k] = dq[k] + h * qdd[k]
    A, Dm, dAt, dDw, _ = _impedance_all(chart, q, w, tau, P)
    out = np.empty((m, 3 * m))
    M = B
    o_f = params(P)[1]
    for a in range(m):
        for b in range(m):
            out[a, b] = dAt[a, b] - Dq[a, b] - dDw[a, b]
            out[a, m + b] = -(Dv[a, b] + Dm[a, b])
            out[a, 2 * m + b] = A[a, b]
            M[a, b] += h * Dm[a, b]
        M[a, a] += P[o_f + a]
    if dext.size:
        for a in range(m):
            for b in range(m):
                out[a, b] += dext[a * m + b]
    _add_stiffness(chart, P, out[:, :m], -1.0)
    _add_stiffness(chart, P, out[:, m: 2 * m], -h)
    _add_stiffness(chart, P, M, h * h)
    spd_solve(M, out, np.empty((m, m)))
    return out


@entry(_sig(_I, _V, _V, _V, _V, _V))
def e_impedance(chart, q, w, tau, P, out):
    """``out = [A | D | d(A tau)/dq | d(D w)/dq (each (2n, 2n), row-major) | A tau - K q - D w]``
    (:func:`~.dynamics.impedance`)."""
    m = q.size
    mm = m * m
    st = _check3(q, 0, w, 1, tau, 3, m)
    if st:
        return st
    out[: 4 * mm] = 0.0
    impedance(chart, q, w, tau, P, out[:mm].reshape((m, m)), out[mm: 2 * mm].reshape((m, m)),
              out[2 * mm: 3 * mm].reshape((m, m)), out[3 * mm: 4 * mm].reshape((m, m)),
              out[4 * mm:])
    return 0


@entry(_sig(_I, _V, _V, _V, _V, _V, _V))
def k_feedforward_inputs(chart, q, dq, dq_des, ddq_des, W, W2):
    """The inputs of the feed-forward's two RNEAs (``SoftArm.feedforward``): ``W`` at
    ``(q, (qd + qd_d)/2, qdd_d)``, ``W2`` at ``(q, (qd - qd_d)/2, 0)``."""
    m = q.size
    st = _check2(dq_des, 1, ddq_des, 2, m)
    if st:
        return st
    polarised_inputs(chart, q, dq, dq_des, ddq_des, W, W2)
    return 0


@entry(_sig(_I, _F))
def e_shapes(chart, theta):
    """The per-segment scalars ``S`` at bending angle ``theta`` [rad] (module doc), for the
    tests and ``shapes.shape_functions``."""
    out = np.empty(NS[chart])
    if chart == PHI_THETA:
        pt_shapes(theta, out)
    else:
        xy_segment(theta * theta, out, 0)
    return out


@entry(_sig(_I, _V, _V, _V, _V))
def e_tip(chart, q, J1, W, out):
    """``out = [p (3) | J (3, m), row-major]``: the tip ``S_n``'s world position and its
    linear Jacobian ``J = sum_r (v_O,r + omega_r x p) Jm[r, :]`` from the flat view of the
    joint Jacobians (``data.J``; every row moves the tip; ``p`` read off ``J``:
    :func:`~.linalg.tip_point`)."""
    n = segments(W)
    m = q.size
    nv = ROWS[chart] * n
    J = J1.reshape((nv, 6)).T
    Jb = jm_blocks(chart, q, W)
    d = Jb.shape[2]
    p = tip_point(chart, J, n)
    out[0], out[1], out[2] = p
    S = np.zeros((n, 6, d))
    for j in range(n):
        for r in range(Jb.shape[1]):
            for c in range(d):
                jc = Jb[j, r, c]
                if jc != 0.0:
                    for a in range(6):
                        S[j, a, c] += J[a, j * Jb.shape[1] + r] * jc
    T = out[3:].reshape((3, m))
    point_jacobian(S, p, n - 1, T)
