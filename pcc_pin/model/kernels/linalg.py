"""Products with the block-diagonal ``Jm``, the point-mass mass matrix from Pinocchio's
joint Jacobians, and small dense solves (Cholesky, LU)."""

from __future__ import annotations

import math

import numpy as np

from .common import MASS_ROWS, ROWS, THETA_XY, inline, jit, offsets, twist_slot
from .views import shaped


# ----------------------------------------------------------------------------- products
@jit
def _left(Jb, X, Z):
    """``Z = Jm^T X`` (m, nv) for block-diagonal ``Jm``: one contiguous row update per
    non-zero of ``Jm`` (``X`` read by rows)."""
    n, R, d = Jb.shape[0], Jb.shape[1], Jb.shape[2]
    nv = X.shape[1]
    Z[:, :] = 0.0
    for i in range(n):
        for c in range(d):
            a = d * i + c
            for r in range(R):
                w = Jb[i, r, c]
                if w != 0.0:
                    row = i * R + r
                    for k in range(nv):
                        Z[a, k] += w * X[row, k]


@jit
def _right(Z, Jb, out, accumulate):
    """``out (+)= Z Jm`` (rows of Z, m) for block-diagonal ``Jm`` (blocks (n, R, d))."""
    n, R, d = Jb.shape[0], Jb.shape[1], Jb.shape[2]
    for a in range(Z.shape[0]):
        for j in range(n):
            for c in range(d):
                y = 0.0
                for r in range(R):
                    y += Z[a, j * R + r] * Jb[j, r, c]
                if accumulate:
                    out[a, d * j + c] += y
                else:
                    out[a, d * j + c] = y


@jit
def _dense(Jb):
    """The block-diagonal ``(n R, d n)`` matrix of blocks ``(n, R, d)``."""
    n, R, d = Jb.shape[0], Jb.shape[1], Jb.shape[2]
    out = np.zeros((n * R, d * n))
    for i in range(n):
        for r in range(R):
            for c in range(d):
                out[i * R + r, d * i + c] = Jb[i, r, c]
    return out


@inline
def _mass_points(chart, J, Jb, Sred, Shalf, P):
    """Per segment, the reduced spatial columns ``Sred = J Jm`` (6, 2) of all its rows and
    ``Shalf`` of the rows that move its mass point (the same sums, stopped there), and the
    mass point's position ``P`` (n, 3), into the arrays given.

    ``P`` is read off ``J`` itself: a joint column through ``p`` has ``v_O = p x omega``, so
    for theta_xy's spherical joint at the mass (orthonormal axes ``omega_c``)
    ``p = (1/2) sum_c omega_c x v_O,c``, and for phi_theta's joints 4 and 5 (orthogonal unit
    axes ``z4, z5`` through the mass) ``p = z4 x v4 + ((z5 x v5) . z4) z4``.
    """
    n, R, d = Jb.shape[0], Jb.shape[1], Jb.shape[2]
    Rm = MASS_ROWS[chart]
    for j in range(n):
        o = j * R
        for c in range(d):  # six running sums over the rows (in scalars: ~4x faster)
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            s4 = 0.0
            s5 = 0.0
            for r in range(R):
                if r == Rm:
                    Shalf[j, 0, c], Shalf[j, 1, c], Shalf[j, 2, c] = s0, s1, s2
                    Shalf[j, 3, c], Shalf[j, 4, c], Shalf[j, 5, c] = s3, s4, s5
                jc = Jb[j, r, c]
                if jc == 0.0:
                    continue
                s0 += J[0, o + r] * jc
                s1 += J[1, o + r] * jc
                s2 += J[2, o + r] * jc
                s3 += J[3, o + r] * jc
                s4 += J[4, o + r] * jc
                s5 += J[5, o + r] * jc
            Sred[j, 0, c], Sred[j, 1, c], Sred[j, 2, c] = s0, s1, s2
            Sred[j, 3, c], Sred[j, 4, c], Sred[j, 5, c] = s3, s4, s5
        if chart == THETA_XY:
            px = 0.0
            py = 0.0
            pz = 0.0
            for c in range(4, 7):
                vx_, vy_, vz_ = J[0, o + c], J[1, o + c], J[2, o + c]
                wx, wy, wz = J[3, o + c], J[4, o + c], J[5, o + c]
                px += 0.5 * (wy * vz_ - wz * vy_)
                py += 0.5 * (wz * vx_ - wx * vz_)
                pz += 0.5 * (wx * vy_ - wy * vx_)
            P[j, 0], P[j, 1], P[j, 2] = px, py, pz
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


@jit
def _mass_work(n, d):
    """Length of :func:`mass_from_jacobians`'s scratch ``T`` for ``n`` segments of ``d``
    coordinates: ``Sred``, ``Shalf`` (n, 6, d), ``P`` (n, 3), ``Jc`` (3, d n)."""
    return 12 * n * d + 3 * n + 3 * d * n


@inline
def tip_point(chart, J, n):
    """The tip ``S_n``'s world position from the joint Jacobians ``J`` (6, nv): a joint column
    through ``p`` has ``v_O = p x omega``, and the last joint(s) pass through the tip
    (theta_xy's ``s3``, orthonormal axes: ``p = (1/2) sum_c omega_c x v_O,c``; phi_theta's
    joints 9 and 10, orthogonal unit axes ``y, z``: ``p = z x v_z + ((y x v_y) . z) z``)."""
    o = (n - 1) * ROWS[chart]
    px = 0.0
    py = 0.0
    pz = 0.0
    if chart == THETA_XY:
        for c in range(o + 8, o + 11):
            vx, vy, vz, wx, wy, wz = J[0, c], J[1, c], J[2, c], J[3, c], J[4, c], J[5, c]
            px += 0.5 * (wy * vz - wz * vy)
            py += 0.5 * (wz * vx - wx * vz)
            pz += 0.5 * (wx * vy - wy * vx)
        return px, py, pz
    a, b = o + 9, o + 8
    zx, zy, zz = J[3, a], J[4, a], J[5, a]
    vx, vy, vz = J[0, a], J[1, a], J[2, a]
    yx, yy, yz = J[3, b], J[4, b], J[5, b]
    ux, uy, uz = J[0, b], J[1, b], J[2, b]
    s = (yy * uz - yz * uy) * zx + (yz * ux - yx * uz) * zy + (yx * uy - yy * ux) * zz
    return zy * vz - zz * vy + s * zx, zz * vx - zx * vz + s * zy, zx * vy - zy * vx + s * zz


@inline
def point_jacobian(S, p, upto, Jc):
    """``Jc`` (3, m) of a point ``p`` moved by the reduced columns ``S`` (n, 6, d) of segments
    ``0 .. upto`` (``v + omega x p`` per column; the other columns are left as they are)."""
    d = S.shape[2]
    px, py, pz = p
    for j in range(upto + 1):
        for c in range(d):
            lx, ly, lz = S[j, 0, c], S[j, 1, c], S[j, 2, c]
            wx, wy, wz = S[j, 3, c], S[j, 4, c], S[j, 5, c]
            Jc[0, d * j + c] = lx + wy * pz - wz * py
            Jc[1, d * j + c] = ly + wz * px - wx * pz
            Jc[2, d * j + c] = lz + wx * py - wy * px


@inline
def _add_point_mass(mu, Jc, m, gx, gy, gz, B, G):
    """``B += mu Jc^T Jc`` (upper triangle), ``G -= mu Jc^T g`` over the first ``m`` columns."""
    for a in range(m):
        ja0, ja1, ja2 = Jc[0, a], Jc[1, a], Jc[2, a]
        G[a] -= mu * (ja0 * gx + ja1 * gy + ja2 * gz)
        for b in range(a, m):
            B[a, b] += mu * (ja0 * Jc[0, b] + ja1 * Jc[1, b] + ja2 * Jc[2, b])


@jit
def mass_from_jacobians(chart, J, W, Jb, B, G, T):
    """``B = sum_i mu_i Jc_i^T Jc_i`` and ``G = -sum_i mu_i Jc_i^T g`` from Pinocchio's joint
    Jacobians ``J`` (6, nv; world frame, column = (v_O, omega) of each joint motion).

    Exact for the augmented robots here, whose only inertias are point masses ``mu_i`` at the
    origin of one joint per segment, and the tip payload at ``S_n`` (the front end checks
    it). ``Jc_i`` (3, m), the Jacobian of mass point ``i`` in ``q``, is
    ``sum_r (v_O,r + omega_r x p_i) Jm[r, :]`` over the velocity rows ``r`` that move it (all
    rows of earlier segments, the first ``MASS_ROWS`` of segment ``i``; every row for the
    payload). A twisting arm's segments also carry the polar inertia ``J_i`` of their end
    cross-section about its axis ``z_i`` (the last joint's axis, on the body of ``S_i``):
    ``B += J_i a_i^T a_i`` with ``a_i = z_i^T sum_r omega_r Jm[r, :]`` over the rows up to
    ``S_i``. ``T``: scratch of at least :func:`_mass_work` entries.
    """
    n, d = Jb.shape[0], Jb.shape[2]
    k = 6 * n * d
    S2 = shaped(T[: 2 * k], (2, n, 6, d))
    Sred, Shalf = S2[0], S2[1]
    P = shaped(T[2 * k: 2 * k + 3 * n], (n, 3))
    Jc = shaped(T[2 * k + 3 * n: 2 * k + 3 * n + 3 * d * n], (3, d * n))
    _mass_points(chart, J, Jb, Sred, Shalf, P)
    B[:, :] = 0.0
    G[:] = 0.0
    gx, gy, gz = W[2 * n], W[2 * n + 1], W[2 * n + 2]
    for i in range(n):
        point_jacobian(Sred, (P[i, 0], P[i, 1], P[i, 2]), i - 1, Jc)
        point_jacobian(Shalf[i: i + 1], (P[i, 0], P[i, 1], P[i, 2]), 0, Jc[:, d * i:])
        _add_point_mass(W[n + i], Jc, d * (i + 1), gx, gy, gz, B, G)
    mp = W[W.size - 3]
    if mp != 0.0:
        point_jacobian(Sred, tip_point(chart, J, n), n - 1, Jc)
        _add_point_mass(mp, Jc, d * n, gx, gy, gz, B, G)
    if twist_slot(W) >= 0:
        _add_polar_inertias(chart, J, W, Sred, B)
    for a in range(d * n):
        for b in range(a):
            B[a, b] = B[b, a]


@jit
def _add_polar_inertias(chart, J, W, Sred, B):
    """``B += J_i a_i^T a_i`` (upper triangle) of :func:`mass_from_jacobians`."""
    n, d = Sred.shape[0], Sred.shape[2]
    R = ROWS[chart]
    o_j = offsets(chart, n)[4] + n
    a = np.empty(d * n)
    for i in range(n):
        Jp = W[o_j + i]
        if Jp == 0.0:
            continue
        c_z = i * R + R - 1
        zx, zy, zz = J[3, c_z], J[4, c_z], J[5, c_z]
        m = d * (i + 1)
        for j in range(i + 1):
            for c in range(d):
                a[d * j + c] = zx * Sred[j, 3, c] + zy * Sred[j, 4, c] + zz * Sred[j, 5, c]
        for r in range(m):
            for k in range(r, m):
                B[r, k] += Jp * a[r] * a[k]


# ----------------------------------------------------------------------------- solves
@inline
def cholesky_factor(B, Lc):
    """``B = Lc Lc^T`` into the lower triangle of ``Lc`` (m, m; its upper triangle left as it
    is); False at the first pivot that is not positive."""
    m = B.shape[0]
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
    return True


@inline
def lower_solve(L, X):
    """``X <- L^-1 X`` for lower-triangular ``L`` (m, m) and ``X`` (m, k): forward
    substitution over the rows (the inner loop runs over the k contiguous columns)."""
    m, kc = X.shape[0], X.shape[1]
    for i in range(m):
        for j in range(i):
            w = L[i, j]
            if w != 0.0:
                for c in range(kc):
                    X[i, c] -= w * X[j, c]
        d = 1.0 / L[i, i]
        for c in range(kc):
            X[i, c] *= d


@inline
def cholesky_solve(B, rhs, out, Lc):
    """``out = B^-1 rhs`` for ``rhs`` (m, k) by Cholesky, row-oriented (the inner loops run
    over the k contiguous right-hand sides); ``out`` may be ``rhs``. Returns False, having
    written nothing, if a pivot is not positive (``B`` is SPD but badly conditioned: its
    eigenvalues span ~1e-7 with point masses, ~1e-16 in phi_theta at theta = 0). ``Lc``:
    (m, m) scratch for the factor (its lower triangle written, the rest not read)."""
    m = B.shape[0]
    kc = rhs.shape[1]
    if not cholesky_factor(B, Lc):
        return False
    for i in range(m):
        for c in range(kc):
            out[i, c] = rhs[i, c]
    lower_solve(Lc, out)  # L y = rhs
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


@inline
def lu_apply(LU, piv, rhs):
    """``rhs <- S^-1 rhs`` (rhs (m, k)) from :func:`lu_factor`'s ``LU``, ``piv``."""
    m = LU.shape[0]
    kc = rhs.shape[1]
    for j in range(m):  # the row swaps, in order (L holds the rows' final positions)
        p = int(piv[j])  # (a plant's pivots are floats: ``work.PIVOTS``)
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


@inline
def spd_solve(M, rhs, Lc):
    """``rhs <- M^-1 rhs``: Cholesky, or LU where a pivot fails (``M`` is kept; ``Lc``:
    (m, m) scratch, :func:`cholesky_solve`)."""
    if not cholesky_solve(M, rhs, rhs, Lc):
        lu_solve(M.copy(), rhs)
