"""The allocation's solvers, vectorised over the segments that share a layout kind (see
:mod:`~pcc_pin.hardware.valves.chambers` for the problem: the reachable moment closest to the
request, then the least pressure).

* :class:`PairSolver`: closed form, two orthogonal opposite pairs (e.g. 0/90/180/270 deg).
* :class:`TriSolver`: closed form, three chambers around the axis (e.g. 0/120/240 deg).
* :class:`EnumSolver`: any layout, and a saturated three-chamber segment: exact enumeration
  of the active sets.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["EnumSolver", "PairSolver", "TriSolver"]


class PairSolver:
    """Closed form for segments with two orthogonal opposite pairs (vectorised over them).

    With ``u_a, u_b`` the unit moment directions of the pairs' "+" chambers, the components
    ``t_k = u_k . tau`` decouple: ``t_k = a+ p+ - a- p-``. Least pressure presses only the side
    ``t_k`` needs: ``p+ = p_lo + max(t_k - t0, 0) / a+``, ``p- = p_lo + max(t0 - t_k, 0) / a-``
    with ``t0 = (a+ - a-) p_lo`` the floor's own moment; clipping at ``p_max`` is the closest
    reachable moment because the two axes are orthogonal.
    """

    def __init__(self, segs: list[int], basis: np.ndarray, idx_plus: np.ndarray,
                 idx_minus: np.ndarray, a_plus: np.ndarray, a_minus: np.ndarray,
                 p_lo: float, p_hi: float) -> None:
        self.segs = np.asarray(segs)
        self.basis = basis  # (k, 2, 2): rows u_a, u_b
        self.idx_plus, self.idx_minus = idx_plus, idx_minus  # (k, 2) global chamber indices
        self.a_plus, self.a_minus = a_plus, a_minus  # (k, 2) [N m / bar]
        self.t0 = (a_plus - a_minus) * p_lo
        self.p_lo, self.p_hi = p_lo, p_hi
        # per segment, as Python numbers: (segment, basis rows, + and - chambers, gains, t0)
        self._floats = [(int(s), *(x.tolist() for x in (b, ip, im, ap, am, t0)))
                        for s, b, ip, im, ap, am, t0 in zip(
                            self.segs, basis, idx_plus, idx_minus, a_plus, a_minus, self.t0)]

    def solve(self, tau: np.ndarray, p: np.ndarray) -> None:
        t = np.einsum("kij,kj->ki", self.basis, tau[self.segs]) - self.t0
        p[self.idx_plus] = np.minimum(self.p_lo + np.maximum(t, 0.0) / self.a_plus, self.p_hi)
        p[self.idx_minus] = np.minimum(self.p_lo + np.maximum(-t, 0.0) / self.a_minus, self.p_hi)

    def solve_floats(self, tau: list[float], p: list[float]) -> None:
        """:meth:`solve` on Python floats: ``tau`` the flat ``(tx, ty)`` of every segment,
        ``p`` the flat pressures (written). The same operations in the same order (the same
        bits: ``u . tau`` is ``u_x tx + u_y ty``, as the ``einsum`` adds them), without
        numpy's ~1 us a call (~8 us a tick at three segments, the hardware loop's and the
        environments' every tick)."""
        lo, hi = self.p_lo, self.p_hi
        for s, basis, ip, im, ap, am, t0 in self._floats:
            x, y = tau[2 * s], tau[2 * s + 1]
            for (ux, uy), i_p, i_m, a_p, a_m, t0k in zip(basis, ip, im, ap, am, t0):
                t = ux * x + uy * y - t0k
                p[i_p] = min(lo + max(t, 0.0) / a_p, hi)
                p[i_m] = min(lo + max(-t, 0.0) / a_m, hi)


class TriSolver:
    """Closed form for three chambers around the axis (positive null vector ``n`` of ``M``).

    The exact solutions are ``d = M^+ r + s n`` (``r = tau - M p_lo 1``). ``M^+ r`` is
    orthogonal to ``n`` so it has a negative entry (unless r = 0); with ``n > 0`` both
    ``||d||`` and ``sum(d)`` grow with ``s`` beyond the smallest feasible one,
    ``s = max_j(-(M^+ r)_j / n_j)``: one chamber sits at the floor. If that ``d`` exceeds
    ``p_max - p_lo`` no exact solution exists (any other has a larger ``s``): the segment is
    handed to the enumeration solver.
    """

    def __init__(self, segs: list[int], pinv: np.ndarray, null: np.ndarray,
                 floor_moment: np.ndarray, idx: np.ndarray, p_lo: float, p_hi: float) -> None:
        self.segs = np.asarray(segs)
        self.pinv, self.null, self.floor_moment = pinv, null, floor_moment  # (k,3,2) (k,3) (k,2)
        self.idx = idx  # (k, 3)
        self.p_lo, self.span = p_lo, p_hi - p_lo

    def solve(self, tau: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Write the exact solutions into ``p``; return the segments out of reach."""
        # (ufunc methods rather than np.max/np.clip: this runs every control tick)
        r = tau[self.segs] - self.floor_moment
        d = np.einsum("kij,kj->ki", self.pinv, r)
        d += np.maximum.reduce(-d / self.null, axis=1)[:, None] * self.null
        out = np.maximum.reduce(d, axis=1) > self.span * (1.0 + 1e-12)
        p[self.idx] = self.p_lo + np.minimum(np.maximum(d, 0.0), self.span)
        return self.segs[out] if out.any() else self.segs[:0]


class EnumSolver:
    """Exact lexicographic solution for any layout, by active-set enumeration.

    For every assignment of a segment's ``m`` chambers to {floor, p_max, free}, the free ones
    are ``d_F = pinv(M_F) (r - M_B d_B)``: the minimum-norm least-squares solution of the rest.
    The optimum's own active set is among them (strictly inside the box it is the
    unconstrained lexicographic optimum of its subproblem), so the answer is: among the
    candidates inside the box, the least moment error, then the least ``||d||``. All
    ``3**m`` candidates are affine in ``r``, ``d = D0 + K r``, precomputed here for every
    segment with ``m`` chambers and evaluated for several segments in one batch. The blocks
    ``M`` are ``(k, m)``: ``k = 2`` moment rows, or 3 with a (weighted) axial-force row.
    """

    def __init__(self, blocks: list[np.ndarray], span: float) -> None:
        rows, m = blocks[0].shape
        codes = np.array(list(itertools.product((0, 1, 2), repeat=m)))
        Ks, D0s = [], []
        for M in blocks:
            K_all, D0_all = np.zeros((codes.shape[0], m, rows)), np.zeros((codes.shape[0], m))
            for c, code in enumerate(codes):
                free = np.flatnonzero(code == 2)
                d_bound = np.where(code == 1, span, 0.0)
                if free.size:
                    K_all[c, free] = np.linalg.pinv(M[:, free], rcond=1e-10)
                D0_all[c] = d_bound - K_all[c] @ (M @ d_bound)
            Ks.append(K_all)
            D0s.append(D0_all)
        K, self.D0 = np.array(Ks), np.array(D0s)  # (S, P, m, rows), (S, P, m)
        self.M = np.array(blocks)  # (S, rows, m)
        S, P = K.shape[:2]
        self.P, self.m, self.rows = P, m, rows
        # the residual M d - r of every candidate is affine in r too: E0 + G r
        G = np.einsum("sij,spjk->spik", self.M, K) - np.eye(rows)
        self.E0 = np.einsum("sij,spj->spi", self.M, self.D0)  # (S, P, rows)
        self.Kf, self.Gf = K.reshape(S, P * m, rows), G.reshape(S, P * rows, rows)
        self.span = span
        self.tol = 1e-12 * span  # [bar] rounding slack of a free chamber at its bound
        self.scale = span * np.abs(self.M).sum(axis=(1, 2))  # [N m] moment scale per segment

    def solve(self, rows: np.ndarray, r: np.ndarray) -> np.ndarray:
        """``d = p - p_lo`` ``(k, m)`` for bank rows ``rows`` and moments ``r`` ``(k, 2)``
        (or ``(k, 3)`` with the axial row) measured from the floor's moment."""
        k, rc = len(rows), r[:, :, None]
        D = self.D0[rows] + np.matmul(self.Kf[rows], rc).reshape(k, self.P, self.m)
        ok = np.all((D >= -self.tol) & (D <= self.span + self.tol), axis=2)
        res = self.E0[rows] + np.matmul(self.Gf[rows], rc).reshape(k, self.P, self.rows)
        # (inside the box up to tol, so the unclipped residual is the clipped one's to rounding)
        err = np.where(ok, np.sqrt(np.einsum("spi,spi->sp", res, res)), np.inf)
        # ties within rounding: several active sets can give the same (optimal) moment
        slack = 1e-11 * (self.scale[rows] + np.sqrt(np.einsum("si,si->s", r, r)))
        best = err <= (err.min(axis=1) + slack)[:, None]
        cost = np.where(best, np.einsum("spi,spi->sp", D, D), np.inf)
        d = D[np.arange(k), np.argmin(cost, axis=1)]
        return np.minimum(np.maximum(d, 0.0), self.span)
