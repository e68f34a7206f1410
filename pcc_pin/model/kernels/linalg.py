"""Products with the block-diagonal ``Jm``, the point-mass mass matrix from Pinocchio's
joint Jacobians, and small dense solves (Cholesky, LU)."""

from __future__ import annotations

import math

import numpy as np

from .common import MASS_ROWS, THETA_XY, jit


# ----------------------------------------------------------------------------- products
@jit
def _left(Jb, X, Z):
    """``Z = Jm^T X`` (2n, nv) for block-diagonal ``Jm``: one contiguous row update per
    non-zero of ``Jm`` (``X`` read by rows)."""
    n, R = Jb.shape[0], Jb.shape[1]
    nv = X.shape[1]
    Z[:, :] = 0.0
    for i in range(n):
        for c in range(2):
            a = 2 * i + c
            for r in range(R):
                w = Jb[i, r, c]
                if w != 0.0:
                    row = i * R + r
                    for k in range(nv):
                        Z[a, k] += w * X[row, k]


@jit
def _right(Z, Jb, out, accumulate):
    """``out (+)= Z Jm`` (rows of Z, 2n) for block-diagonal ``Jm`` (blocks (n, R, 2))."""
    n, R = Jb.shape[0], Jb.shape[1]
    for a in range(Z.shape[0]):
        for j in range(n):
            y0 = 0.0
            y1 = 0.0
            for r in range(R):
                z = Z[a, j * R + r]
                y0 += z * Jb[j, r, 0]
                y1 += z * Jb[j, r, 1]
            if accumulate:
                out[a, 2 * j] += y0
                out[a, 2 * j + 1] += y1
            else:
                out[a, 2 * j] = y0
                out[a, 2 * j + 1] = y1


@jit
def _dense(Jb):
    """The block-diagonal ``(n R, 2 n)`` matrix of blocks ``(n, R, 2)``."""
    n, R = Jb.shape[0], Jb.shape[1]
    out = np.zeros((n * R, 2 * n))
    for i in range(n):
        for r in range(R):
            out[i * R + r, 2 * i] = Jb[i, r, 0]
            out[i * R + r, 2 * i + 1] = Jb[i, r, 1]
    return out


@jit
def _mass_points(chart, J, Jb):
    """Per segment, the reduced spatial columns ``Sred = J Jm`` (6, 2) of all its rows and
    ``Shalf`` of the rows that move its mass point, and the mass point's position ``P``.

    ``P`` is read off ``J`` itself: a joint column through ``p`` has ``v_O = p x omega``, so
    for theta_xy's spherical joint at the mass (orthonormal axes ``omega_c``)
    ``p = (1/2) sum_c omega_c x v_O,c``, and for phi_theta's joints 4 and 5 (orthogonal unit
    axes ``z4, z5`` through the mass) ``p = z4 x v4 + ((z5 x v5) . z4) z4``.
    """
    n, R = Jb.shape[0], Jb.shape[1]
    Rm = MASS_ROWS[chart]
    Sred, Shalf, P = np.zeros((n, 6, 2)), np.zeros((n, 6, 2)), np.zeros((n, 3))
    for j in range(n):
        o = j * R
        for r in range(R):
            j0, j1 = Jb[j, r, 0], Jb[j, r, 1]
            if j0 == 0.0 and j1 == 0.0:
                continue
            for a in range(6):
                x = J[a, o + r]
                Sred[j, a, 0] += x * j0
                Sred[j, a, 1] += x * j1
                if r < Rm:
                    Shalf[j, a, 0] += x * j0
                    Shalf[j, a, 1] += x * j1
        if chart == THETA_XY:
            for c in range(4, 7):
                vx_, vy_, vz_ = J[0, o + c], J[1, o + c], J[2, o + c]
                wx, wy, wz = J[3, o + c], J[4, o + c], J[5, o + c]
                P[j, 0] += 0.5 * (wy * vz_ - wz * vy_)
                P[j, 1] += 0.5 * (wz * vx_ - wx * vz_)
                P[j, 2] += 0.5 * (wx * vy_ - wy * vx_)
        else:
            a4, b4 = o + 3, o + 4
            zx, zy, zz = J[3, a4], J[4, a4], J[5, a4]
            vx_, vy_, vz_ = J[0, a4], J[1, a4], J[2, a4]
            px, py, pz = zy * vz_ - zz * vy_, zz * vx_ - zx * vz_, zx * vy_ - zy * vx_
            yx, yy, yz = J[3, b4], J[4, b4], J[5, b4]
            ux_, uy_, uz_ = J[0, b4], J[1, b4], J[2, b4]
            qx, qy, qz = yy * uz_ - yz * uy_, yz * ux_ - yx * uz_, yx * uy_ - yy * ux_
            s = qx * zx + qy * zy + qz * zz
            P[j, 0], P[j, 1], P[j, 2] = px + s * zx, py + s * zy, pz + s * zz
    return Sred, Shalf, P


@jit
def mass_from_jacobians(chart, J, W, Jb, B, G):
    """``B = sum_i mu_i Jc_i^T Jc_i`` and ``G = -sum_i mu_i Jc_i^T g`` from Pinocchio's joint
    Jacobians ``J`` (6, nv; world frame, column = (v_O, omega) of each joint motion).

    Exact for the augmented robots here, whose only inertias are point masses ``mu_i`` at the
    origin of one joint per segment (the front end checks it). ``Jc_i`` (3, 2n), the Jacobian
    of mass point ``i`` in ``q``, is ``sum_r (v_O,r + omega_r x p_i) Jm[r, :]`` over the
    velocity rows ``r`` that move it (all rows of earlier segments, the first ``MASS_ROWS``
    of segment ``i``).
    """
    n = Jb.shape[0]
    Sred, Shalf, P = _mass_points(chart, J, Jb)
    B[:, :] = 0.0
    G[:] = 0.0
    gx, gy, gz = W[2 * n], W[2 * n + 1], W[2 * n + 2]
    Jc = np.empty((3, 2 * n))
    for i in range(n):
        mu = W[n + i]
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        m = 2 * (i + 1)
        for j in range(i + 1):
            Sx = Sred if j < i else Shalf
            for c in range(2):
                lx, ly, lz = Sx[j, 0, c], Sx[j, 1, c], Sx[j, 2, c]
                wx, wy, wz = Sx[j, 3, c], Sx[j, 4, c], Sx[j, 5, c]
                Jc[0, 2 * j + c] = lx + wy * pz - wz * py
                Jc[1, 2 * j + c] = ly + wz * px - wx * pz
                Jc[2, 2 * j + c] = lz + wx * py - wy * px
        for a in range(m):
            ja0, ja1, ja2 = Jc[0, a], Jc[1, a], Jc[2, a]
            G[a] -= mu * (ja0 * gx + ja1 * gy + ja2 * gz)
            for b in range(a, m):
                B[a, b] += mu * (ja0 * Jc[0, b] + ja1 * Jc[1, b] + ja2 * Jc[2, b])
    for a in range(2 * n):
        for b in range(a):
            B[a, b] = B[b, a]


# ----------------------------------------------------------------------------- solves
@jit
def cholesky_solve(B, rhs, out):
    """``out = B^-1 rhs`` for ``rhs`` (m, k) by Cholesky, row-oriented (the inner loops run
    over the k contiguous right-hand sides); ``out`` may be ``rhs``. Returns False, having
    written nothing, if a pivot is not positive (``B`` is SPD but badly conditioned: its
    eigenvalues span ~1e-7 with point masses, ~1e-16 in phi_theta at theta = 0)."""
    m = B.shape[0]
    kc = rhs.shape[1]
    Lc = np.zeros((m, m))
    for j in range(m):
        acc = B[j, j]
        for k in range(j):
            acc -= Lc[j, k] * Lc[j, k]
        if not acc > 0.0:
            return False
        d = math.sqrt(acc)
        Lc[j, j] = d
        for i in range(j + 1, m):
            acc = B[i, j]
            for k in range(j):
                acc -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = acc / d
    for i in range(m):  # L y = rhs
        for c in range(kc):
            out[i, c] = rhs[i, c]
        for k in range(i):
            w = Lc[i, k]
            for c in range(kc):
                out[i, c] -= w * out[k, c]
        d = 1.0 / Lc[i, i]
        for c in range(kc):
            out[i, c] *= d
    for i in range(m - 1, -1, -1):  # L^T x = y
        for k in range(i + 1, m):
            w = Lc[k, i]
            for c in range(kc):
                out[i, c] -= w * out[k, c]
        d = 1.0 / Lc[i, i]
        for c in range(kc):
            out[i, c] *= d
    return True


@jit
def lu_factor(S, piv):
    """``S <- L U`` in place with partial pivoting (row ``j`` swapped with ``piv[j]``): for
    the plant's non-symmetric step matrix, and where Cholesky refused a pivot."""
    m = S.shape[0]
    for j in range(m):
        p = j
        for i in range(j + 1, m):
            if abs(S[i, j]) > abs(S[p, j]):
                p = i
        piv[j] = p
        if p != j:
            for k in range(m):
                S[j, k], S[p, k] = S[p, k], S[j, k]
        d = S[j, j]
        for i in range(j + 1, m):
            S[i, j] /= d
            w = S[i, j]
            if w != 0.0:
                for k in range(j + 1, m):
                    S[i, k] -= w * S[j, k]


@jit
def lu_apply(LU, piv, rhs):
    """``rhs <- S^-1 rhs`` (rhs (m, k)) from :func:`lu_factor`'s ``LU``, ``piv``."""
    m = LU.shape[0]
    kc = rhs.shape[1]
    for j in range(m):  # the row swaps, in order (L holds the rows' final positions)
        p = piv[j]
        if p != j:
            for c in range(kc):
                rhs[j, c], rhs[p, c] = rhs[p, c], rhs[j, c]
    for j in range(m):
        for i in range(j + 1, m):
            w = LU[i, j]
            if w != 0.0:
                for c in range(kc):
                    rhs[i, c] -= w * rhs[j, c]
    for i in range(m - 1, -1, -1):
        for k in range(i + 1, m):
            w = LU[i, k]
            for c in range(kc):
                rhs[i, c] -= w * rhs[k, c]
        d = 1.0 / LU[i, i]
        for c in range(kc):
            rhs[i, c] *= d


@jit
def lu_solve(S, rhs):
    """``rhs <- S^-1 rhs``, ``S`` overwritten by its LU factors."""
    piv = np.empty(S.shape[0], np.int64)
    lu_factor(S, piv)
    lu_apply(S, piv, rhs)


@jit
def spd_solve(M, rhs):
    """``rhs <- M^-1 rhs``: Cholesky, or LU where a pivot fails (``M`` is kept)."""
    if not cholesky_solve(M, rhs, rhs):
        lu_solve(M.copy(), rhs)
