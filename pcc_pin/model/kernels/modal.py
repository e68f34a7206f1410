"""Compiled per-tick maths of the modal feedback law and its integral action
(:mod:`pcc_pin.control.feedback` states the law, its stability argument and the integral's
rule): the gains ``Kw, Dw`` from the mass-normalised modes of ``(S0, B)``, the integral's
tick, and eq. (17) with both in one call from the controller's workspace
(:meth:`~pcc_pin.model.workspace.ControlWorkspace.torque` with ``modal``), whose mass matrix
comes from the joint Jacobians of the same state (no second evaluation).

The modes: ``B = L L^T`` (Cholesky), ``L^-1 S0 L^-T = V diag(lambda) V^T`` (LAPACK's
symmetric eigensolver, numba's ``np.linalg.eigh``), so ``Phi = L^-T V`` has
``Phi^T B Phi = I``, ``Phi^T S0 Phi = diag(lambda)`` and ``B Phi = L V``. Accuracy: ``B``'s
eigenvalues span ~1e-7 to ~1 kg m^2; the triangular solves keep the congruence symmetric to
rounding (it is symmetrised) and the eigensolver is backward stable on it. The tests compare
with ``scipy.linalg.eigh(S0, B)`` and with the law assembled from scipy's ``block_diag``.
"""

from __future__ import annotations

import math

import numpy as np

from .actuation import solve_rows
from .blocks import jm_blocks
from .common import _F, _V, THETA_XY, _sig, entry, jit, twist_slot
from .control import bracket, gain_pair, law_parts
from .linalg import _mass_work, cholesky_factor, lower_solve, mass_from_jacobians

#: numba's names of a C-contiguous matrix and of an integer vector.
_M, _IV = "float64[:, ::1]", "int64[::1]"

#: Status of :func:`e_modal_control` / :func:`e_modal_gains` when ``B`` has a pivot that is
#: not positive (not numerically positive definite): nothing is written.
NOT_SPD = -1


@jit
def congruence(L, S):
    """``L^-1 S L^-T`` (symmetric ``S``), symmetrised."""
    X = S.copy()
    lower_solve(L, X)
    Y = np.ascontiguousarray(X.T)
    lower_solve(L, Y)
    return 0.5 * (Y + Y.T)


@jit
def modal_gains(B, S0, D0, w, zeta, Kw, Dw):
    """``Kw, Dw`` (m, m) of :mod:`pcc_pin.control.feedback`'s law for ``B, S0, D0``
    (symmetric (m, m)), the bandwidth ``w`` [rad/s] and ``zeta``::

        Omega_i^2 = max(lambda_i, w^2),  s_i = Omega_i^2 - lambda_i,
        d_i = max(2 zeta Omega_i - (Phi^T D0 Phi)_ii, 0),
        Kw = (L V) diag(s) (L V)^T,      Dw = (L V) diag(d) (L V)^T

    (``lambda_i`` clipped at 0). False, nothing written, if ``B`` is not positive definite
    to working precision."""
    m = B.shape[0]
    L = np.zeros((m, m))
    if not cholesky_factor(B, L):
        return False
    lam, V = np.linalg.eigh(congruence(L, S0))
    Dh = congruence(L, D0)
    BP = np.zeros((m, m))  # L V = B Phi
    for a in range(m):
        for k in range(a + 1):
            w_ = L[a, k]
            for i in range(m):
                BP[a, i] += w_ * V[k, i]
    s, dd = np.empty(m), np.empty(m)
    for i in range(m):
        li = max(lam[i], 0.0)
        om2 = max(li, w * w)
        s[i] = om2 - li
        dii = 0.0
        for a in range(m):
            y = 0.0
            for b in range(m):
                y += Dh[a, b] * V[b, i]
            dii += V[a, i] * y
        dd[i] = max(2.0 * zeta * math.sqrt(om2) - dii, 0.0)
    for a in range(m):
        for b in range(a, m):
            x = 0.0
            y = 0.0
            for i in range(m):
                p = BP[a, i] * BP[b, i]
                x += p * s[i]
                y += p * dd[i]
            Kw[a, b], Kw[b, a] = x, x
            Dw[a, b], Dw[b, a] = y, y
    return True


@entry(_sig(_M, _M, _M, _F, _F, _M, _M))
def e_modal_gains(B, S0, D0, w, zeta, Kw, Dw):
    """:func:`modal_gains` into ``Kw, Dw``; 0, or :data:`NOT_SPD`."""
    return 0 if modal_gains(B, S0, D0, w, zeta, Kw, Dw) else NOT_SPD


@jit
def integral_tick(I, S, e, de, cd, dcd, limit, P):
    """One tick of the integral action (``IntegralAction``'s docstring) on its state
    ``I = [d (m) | c_d of the last tick (m) | started | r]``: reset ``d`` and ``r`` on the
    first tick or where the reference moved by more than ``jump`` beyond ``dc_d T``; the
    rate's envelope ``r <- max(|de| tau_I, r exp(-T / tau_L))``; hold while ``r > |e|``
    (conditional integration); else
    ``d <- clip(d + (T / tau_I) clip(S clip(e, -e_max, e_max), -limit, limit), -limit,
    limit)``. ``P = [T, tau_I, jump, e_max, tau_L]``; ``S`` (m, m) the loop's static
    stiffness [N m/rad]."""
    m = e.size
    T, ti, jump, emax, tl = P[0], P[1], P[2], P[3], P[4]
    reset = I[2 * m] == 0.0
    for j in range(m):
        if abs(cd[j] - I[m + j] - T * dcd[j]) > jump:
            reset = True
        I[m + j] = cd[j]
    I[2 * m] = 1.0
    if reset:
        I[:m] = 0.0
        I[2 * m + 1] = 0.0
    ne, nde = 0.0, 0.0
    for j in range(m):
        ne += e[j] * e[j]
        nde += de[j] * de[j]
    env = max(math.sqrt(nde) * ti, I[2 * m + 1] * math.exp(-T / tl))
    I[2 * m + 1] = env
    if env > math.sqrt(ne):
        return
    g = T / ti
    for r in range(m):
        acc = 0.0
        for j in range(m):
            acc += S[r, j] * min(max(e[j], -emax), emax)
        acc = min(max(acc, -limit[r]), limit[r])
        I[r] = min(max(I[r] + g * acc, -limit[r]), limit[r])


@entry(_sig(_V, _M, _V, _V, _V, _V, _V, _V))
def e_integral(I, S, e, de, cd, dcd, limit, P):
    """:func:`integral_tick` (``IntegralAction.update``); 0."""
    integral_tick(I, S, e, de, cd, dcd, limit, P)
    return 0


@entry(_sig(_V, _V, _V, _V, _V, _V, _IV, _V, _V, _V))
def e_modal_control(L, C, f, f2, W, J1, idx, P, I, out):
    """Eq. (17) plus the modal law and the integral action (``PccController``'s default) in
    the theta_xy coordinates: :func:`~.control.e_control`'s inputs (the packed law ``L``,
    :func:`~.control.law_parts`; ``C = [c | dc | c_d | dc_d | ddc_d]``, the feed-forward's
    RNEAs ``f, f2``, ``W`` at ``c``) and the joint
    Jacobians ``J1`` at ``c`` (flat ``data.J``), ``idx`` the coordinates the law acts on
    (empty: no law), ``P = [w, zeta, integral on, T, tau_I, jump, e_max, tau_L, share]``,
    ``I`` the integral's state (:func:`integral_tick`). With ``B, G`` at ``c`` (the point-mass mass
    matrix), ``S0 = K + Kp(c)``, ``D0 = D + Kd(c)`` and ``(Kw, Dw)`` of :func:`modal_gains`
    on ``idx``::

        u = (17)'s bracket + Kw (c_d - c) + Dw (dc_d - dc) + d_I,
        out = A(c)^-1 u,

    ``d_I`` the integral's tick with ``S = S0 + Kw`` and the bound ``share (|K c_d| + |G(c)|
    + 0.1 diag K)`` (the model's hold moment, per coordinate). 0, or :data:`NOT_SPD`."""
    m = out.size
    gains, d, eps, kp, kd, k, K1, D1 = law_parts(L, m)
    u = bracket(gains, d, C, f, f2, W, kp, kd, k, K1, D1, m)
    c, dc, cd, dcd = C[:m], C[m: 2 * m], C[2 * m: 3 * m], C[3 * m: 4 * m]
    nv = J1.size // 6
    B, G = np.empty((m, m)), np.empty(m)
    Jb = jm_blocks(THETA_XY, c, W)
    mass_from_jacobians(THETA_XY, J1.reshape((nv, 6)).T, W, Jb, B, G,
                        np.empty(_mass_work(Jb.shape[0], Jb.shape[2])))
    S, Dm = K1.reshape((m, m)).copy(), D1.reshape((m, m)).copy()
    for i in range(m // d):
        o = d * i
        p00, p11, p01, d00, d11, d01 = gain_pair(gains, c[o], c[o + 1], kp, kd, k, i, o)
        S[o, o] += p00
        S[o + 1, o + 1] += p11
        S[o, o + 1] += p01
        S[o + 1, o] += p01
        Dm[o, o] += d00
        Dm[o + 1, o + 1] += d11
        Dm[o, o + 1] += d01
        Dm[o + 1, o] += d01
        for j in range(o + 2, o + d):
            S[j, j] += kp[j]
            Dm[j, j] += kd[j]
    e, de = np.empty(m), np.empty(m)
    for j in range(m):
        e[j], de[j] = cd[j] - c[j], dcd[j] - dc[j]
    ni = idx.size
    if ni:
        Bs, Ss, Ds = np.empty((ni, ni)), np.empty((ni, ni)), np.empty((ni, ni))
        for a in range(ni):
            for b in range(ni):
                Bs[a, b], Ss[a, b], Ds[a, b] = B[idx[a], idx[b]], S[idx[a], idx[b]], \
                    Dm[idx[a], idx[b]]
        Kw, Dw = np.empty((ni, ni)), np.empty((ni, ni))
        if not modal_gains(Bs, Ss, Ds, P[0], P[1], Kw, Dw):
            return NOT_SPD
        for a in range(ni):
            ra = idx[a]
            for b in range(ni):
                rb = idx[b]
                u[ra] += Kw[a, b] * e[rb] + Dw[a, b] * de[rb]
                S[ra, rb] += Kw[a, b]
    if P[2] != 0.0:
        limit = np.empty(m)
        for r in range(m):
            h = 0.0
            for j in range(m):
                h += K1[r * m + j] * cd[j]
            limit[r] = P[8] * (abs(h) + abs(G[r]) + 0.1 * K1[r * m + r])
        integral_tick(I, S, e, de, cd, dcd, limit, P[3:8])
        for r in range(m):
            u[r] += I[r]
    solve_rows(THETA_XY, d, twist_slot(W), c, u, eps * eps, out)
    return 0
