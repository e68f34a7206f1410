"""Chamber layout of the pneumatic segments, and allocation of segment moments to pressures.

Geometry and sign (Table I's convention, ``docs/model.md``)
-----------------------------------------------------------
Chamber ``j`` of a segment lies at angle ``gamma_j`` around the cross-section, i.e. at the unit
direction ``r_j = (cos gamma_j, sin gamma_j, 0)`` of the segment's base frame ``S_{i-1}``.
Pressurising it lengthens that side, so the segment bends *away* from it, toward ``-r_j``.
A bend toward a direction ``d`` is a rotation about ``e_z x d`` (theta > 0 at phi = 0 bends
toward +x, a rotation about +y), hence chamber ``j`` at pressure ``p_j`` [bar] exerts

    M_j = alpha_j p_j (e_z x (-r_j))_xy = alpha_j p_j (sin gamma_j, -cos gamma_j)   [N m]

with the actuator gain ``alpha_j`` [N m / bar]. A segment's moment ``tau_a,i = (tx, ty)`` is
the sum over its chambers, and ``tau_a = blockdiag(M_1, .., M_n) p``
(:attr:`ChamberLayout.moment_matrix`, :meth:`ChamberLayout.moments`).

Extensible segments (``axial_gain``): chamber ``j`` also pushes the segment's end along its
axis with ``f_j = beta_j p_j`` [N] (``beta_j`` [N/bar]: the chamber's area times 1e5 Pa/bar),
so ``M_i`` gains a third row ``(beta_1, .., beta_m)`` and ``tau_a,i = (tx, ty, f)``: a
common-mode pressure ``p`` (all chambers alike) elongates, bending only by
``sum_j alpha_j p (sin gamma_j, -cos gamma_j)`` (nothing for a symmetric layout with equal
gains). The allocation below then runs on the three rows, the force row weighted by
``w_i = mean_j(alpha_j / beta_j)`` [m] (the chambers' moment arm): a missing force counts like
the moment it would make at that arm.

Allocation (:meth:`ChamberLayout.allocate`)
-------------------------------------------
Per segment, with the floor ``p_lo = p_min + bias`` and ``d = p - p_lo``:

1. the achieved moment is the reachable one closest to the request,
   ``argmin ||M (p_lo + d) - tau||_2`` over ``0 <= d <= p_max - p_lo`` (the request itself
   whenever it is reachable);
2. among the pressures giving that moment, the *least pressure*: minimum ``||p - p_lo||_2``.

For the default layouts (two opposite pairs at 90 deg, three chambers around the axis) this is
also the minimum of ``sum(p)``: only the chambers on the side the moment needs are pressed
(4 chambers: at most one per opposite pair; 3 chambers: at least one stays at the floor).
A ``bias`` raises every chamber to at least ``p_min + bias`` for stiffening; since the floor
enters the problem as a bound, unequal gains (where the bias does not cancel) are handled too.

Solvers: closed forms, vectorised over segments, for two orthogonal opposite pairs (any
rotation of 0/90/180/270 deg, any gains) and for three chambers surrounding the axis (e.g.
0/120/240 deg); every other layout, a saturated three-chamber segment and every segment with an
axial row go through an exact
enumeration of the active sets (each chamber at the floor, at ``p_max`` or free, the free ones
given by a pseudo-inverse), precomputed at construction for up to 8 chambers per segment.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...errors import ParameterError, ShapeError
from ...validation import as_vector
from .solvers import EnumSolver, PairSolver, TriSolver

MAX_CHAMBERS_PER_SEGMENT = 8  # the enumeration solver holds 3**m candidates per segment
_ANGLE_TOL_DEG = 1e-9  # two angles closer than this are "the same" / "exactly opposite"
_SAT_REL = 1e-9  # a segment is saturated when |error| > _SAT_REL * its reach [N m]
_HUGE_REL = 1e100  # requests beyond _HUGE_REL * reach are shrunk first (no inf - inf later)


@dataclass(frozen=True)
class Allocation:
    """The result of :meth:`ChamberLayout.allocate`.

    Attributes:
        pressures: chamber pressures ``(n_chambers,)`` [bar], always finite and within
            ``[p_min + bias, p_max]``.
        saturated: ``(n_segments,)`` bool, True where the requested moment is out of reach
            (``|error_i| > 1e-9 * reach_i``, reach_i = ``(p_max - p_lo) * sum_j alpha_j``).
        achieved: the moment the pressures produce, ``moments(pressures)``, ``(2n,)`` [N m]
            (``(3n,)`` with the axial force [N] after each segment's moment, ``axial_gain``).
        error: ``tau_a - achieved``, the same shape: what is missing (zero unless saturated).
    """

    pressures: np.ndarray
    saturated: np.ndarray
    achieved: np.ndarray
    error: np.ndarray

    @property
    def any_saturated(self) -> bool:
        """True if at least one segment is saturated."""
        return bool(self.saturated.any())


def _moment_directions(angles_rad: np.ndarray) -> np.ndarray:
    """``(2, m)`` columns ``(sin gamma, -cos gamma)``; tiny rounding residues snapped to 0.

    Snapping makes ``sin(pi)`` exactly 0, so opposite chambers are exactly antiparallel.
    """
    u = np.vstack([np.sin(angles_rad), -np.cos(angles_rad)])
    u[np.abs(u) < 1e-15] = 0.0
    return u


def _angle_diff_deg(a: float, b: float) -> float:
    """Signed difference ``a - b`` wrapped to (-180, 180] [deg]."""
    d = (a - b) % 360.0
    return d - 360.0 if d > 180.0 else d


def _find_pairs(angles_deg: np.ndarray) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """Two opposite pairs with orthogonal axes, as ``((a+, a-), (b+, b-))``, else None."""
    if angles_deg.size != 4:
        return None
    rest = [0, 1, 2, 3]
    pairs: list[tuple[int, int]] = []
    while rest:
        j = rest.pop(0)
        mates = [k for k in rest if abs(abs(_angle_diff_deg(angles_deg[k], angles_deg[j])) - 180.0)
                 < _ANGLE_TOL_DEG]
        if len(mates) != 1:
            return None
        rest.remove(mates[0])
        pairs.append((j, mates[0]))
    axis = _angle_diff_deg(angles_deg[pairs[1][0]], angles_deg[pairs[0][0]])
    if abs(abs(axis) - 90.0) >= _ANGLE_TOL_DEG:
        return None
    return pairs[0], pairs[1]


def _per_segment_lists(value: object, n_segments: int, name: str) -> list[np.ndarray]:
    """Angles: one sequence for every segment, or one sequence per segment."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):  # ragged (chamber counts differ) or not numbers
        arr = None
    if arr is not None and arr.ndim == 1:
        return [arr.copy() for _ in range(n_segments)]
    if arr is not None and arr.ndim == 2 and arr.shape[0] == n_segments:
        return [row.copy() for row in arr]
    if arr is None and isinstance(value, Sequence) and len(value) == n_segments:
        try:
            return [np.asarray(v, dtype=float).reshape(-1) for v in value]
        except (TypeError, ValueError):
            pass
    raise ShapeError(f"{name} must be a sequence of angles [deg] or {n_segments} such "
                     f"sequences (one per segment), got {value!r}")


class ChamberLayout:
    """Chambers of ``n_segments`` segments, their gains and pressure range; allocation.

    Args:
        n_segments: number of segments ``n``.
        angles_deg: chamber angles ``gamma_j`` [deg] around the cross-section, measured from
            the x axis of ``S_{i-1}`` toward y: one sequence for every segment (default
            0, 90, 180, 270) or one per segment. 2 to 8 chambers per segment, distinct angles.
        alpha: actuator gain ``alpha_j`` [N m / bar] (> 0): a number, one per segment, one per
            chamber (flat, ``(n_chambers,)``, segment by segment) or ``(n_segments, m)``.
            The default 1.0 is a placeholder: identify the real value on your arm.
        p_min, p_max: valve range [bar] (the paper's valves: 0 to 2 bar).
        bias: common stiffening pressure [bar] >= 0: every chamber stays at or above
            ``p_min + bias``, which must be below ``p_max``.
        axial_gain: for extensible segments, ``beta_j`` [N / bar] (> 0) of each chamber's
            axial force, shaped as ``alpha``; then moments and requests are ``(3n,)``
            ``(tx, ty, f)`` per segment (module docstring). Default None: moments only.

    Chambers are numbered segment by segment, in the order of ``angles_deg``.
    """

    def __init__(self, n_segments: int, angles_deg: Sequence[float] | Sequence[Sequence[float]]
                 = (0.0, 90.0, 180.0, 270.0), alpha: float | Sequence[float] | np.ndarray = 1.0,
                 p_min: float = 0.0, p_max: float = 2.0, bias: float = 0.0,
                 axial_gain: float | Sequence[float] | np.ndarray | None = None) -> None:
        if isinstance(n_segments, bool) or not isinstance(n_segments, (int, np.integer)) \
                or n_segments < 1:
            raise ParameterError(f"n_segments must be an integer >= 1, got {n_segments!r}")
        self.n_segments = int(n_segments)
        angles = _per_segment_lists(angles_deg, self.n_segments, "angles_deg")
        for i, a in enumerate(angles):
            if not 2 <= a.size <= MAX_CHAMBERS_PER_SEGMENT:
                raise ParameterError(f"angles_deg of segment {i} must list 2 to "
                                     f"{MAX_CHAMBERS_PER_SEGMENT} chambers, got {a.size}")
            if not np.all(np.isfinite(a)):
                raise ParameterError(f"angles_deg of segment {i} must be finite, got {a.tolist()}")
            for j, k in itertools.combinations(range(a.size), 2):
                if abs(_angle_diff_deg(a[j], a[k])) < _ANGLE_TOL_DEG:
                    raise ParameterError(f"angles_deg of segment {i}: chambers {j} and {k} are "
                                         f"both at {a[j]} deg")
        self._angles_deg = angles
        counts = [a.size for a in angles]
        self.n_chambers = int(sum(counts))
        self._offsets = np.concatenate([[0], np.cumsum(counts)]).astype(int)
        self._alpha = self._parse_alpha(alpha, counts)
        self._beta = None if axial_gain is None else self._parse_alpha(
            axial_gain, counts, "axial_gain", "N / bar")
        self.rows = 2 if self._beta is None else 3  # rows of M per segment

        for name, v in (("p_min", p_min), ("p_max", p_max), ("bias", bias)):
            if not np.isfinite(v):
                raise ParameterError(f"{name} must be finite, got {v!r}")
        if not p_max > p_min:
            raise ParameterError(f"p_max must be > p_min, got p_min={p_min}, p_max={p_max} [bar]")
        if bias < 0 or not p_min + bias < p_max:
            raise ParameterError(f"bias must be in [0, p_max - p_min) = [0, {p_max - p_min}) "
                                 f"[bar], got {bias}")
        self.p_min, self.p_max, self.bias = float(p_min), float(p_max), float(bias)
        self.p_lo = self.p_min + self.bias  # the allocation's floor [bar]
        span = self.p_max - self.p_lo

        self._blocks = [self._alpha[self._offsets[i]:self._offsets[i + 1]]
                        * _moment_directions(np.deg2rad(a)) for i, a in enumerate(angles)]
        self._weight = np.ones((self.n_segments, self.rows))  # the allocation's row weights
        if self._beta is not None:
            betas = [self._beta[self._offsets[i]:self._offsets[i + 1]]
                     for i in range(self.n_segments)]
            self._weight[:, 2] = [np.mean(self._alpha[self._offsets[i]:self._offsets[i + 1]]
                                          / b) for i, b in enumerate(betas)]
            self._blocks = [np.vstack([B, b]) for B, b in zip(self._blocks, betas)]
        r = self.rows
        M = np.zeros((r * self.n_segments, self.n_chambers))
        for i, B in enumerate(self._blocks):
            M[r * i:r * i + r, self._offsets[i]:self._offsets[i + 1]] = B
        M.flags.writeable = False
        self._M = M
        self._reach = np.array([span * self._alpha[self._offsets[i]:self._offsets[i + 1]].sum()
                                for i in range(self.n_segments)])
        self._build_solvers(span)

    def _parse_alpha(self, alpha: object, counts: list[int], name: str = "alpha",
                     unit: str = "N m / bar") -> np.ndarray:
        try:
            a = np.asarray(alpha, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"{name} must be a number or an array, got {alpha!r}") from exc
        n, nc = self.n_segments, self.n_chambers
        if a.ndim == 0:
            flat = np.full(nc, float(a))
        elif a.shape == (n,):
            flat = np.repeat(a, counts)
        elif a.shape == (nc,):
            flat = a.copy()
        elif a.ndim == 2 and a.shape[0] == n and all(c == a.shape[1] for c in counts):
            flat = a.reshape(-1).copy()
        else:
            raise ShapeError(f"{name} must be a number, ({n},) per segment, ({nc},) per chamber "
                             f"or ({n}, m), got shape {a.shape}")
        if not np.all(np.isfinite(flat)) or np.any(flat <= 0):
            raise ParameterError(f"{name} must be finite and > 0 [{unit}], got {flat.tolist()}")
        return flat

    def _build_solvers(self, span: float) -> None:
        self.kinds: list[str] = []
        pair: dict[str, list] = {k: [] for k in ("segs", "basis", "ip", "im", "ap", "am")}
        tri: dict[str, list] = {k: [] for k in ("segs", "pinv", "null", "floor", "idx")}
        for i, (ang, B) in enumerate(zip(self._angles_deg, self._blocks)):
            off, m = self._offsets[i], B.shape[1]
            pairs = _find_pairs(ang)
            null = None
            if m == 3:
                _, _, vt = np.linalg.svd(B)
                null = vt[-1] * np.sign(vt[-1][0])
            if self._beta is not None:
                self.kinds.append("general")
            elif pairs is not None:
                self.kinds.append("pair")
                (a_p, a_m), (b_p, b_m) = pairs
                u = _moment_directions(np.deg2rad(ang))
                pair["segs"].append(i)
                pair["basis"].append(np.vstack([u[:, a_p], u[:, b_p]]))
                pair["ip"].append([off + a_p, off + b_p])
                pair["im"].append([off + a_m, off + b_m])
                pair["ap"].append(self._alpha[[off + a_p, off + b_p]])
                pair["am"].append(self._alpha[[off + a_m, off + b_m]])
            elif null is not None and np.all(null > 1e-9):
                self.kinds.append("tri")
                tri["segs"].append(i)
                tri["pinv"].append(np.linalg.pinv(B))
                tri["null"].append(null)
                tri["floor"].append(B.sum(axis=1) * self.p_lo)
                tri["idx"].append(off + np.arange(3))
            else:
                self.kinds.append("general")
        self._pair = (PairSolver(pair["segs"], np.array(pair["basis"]), np.array(pair["ip"]),
                                  np.array(pair["im"]), np.array(pair["ap"]),
                                  np.array(pair["am"]), self.p_lo, self.p_max)
                      if pair["segs"] else None)
        self._tri = (TriSolver(tri["segs"], np.array(tri["pinv"]), np.array(tri["null"]),
                                np.array(tri["floor"]), np.array(tri["idx"]), self.p_lo,
                                self.p_max) if tri["segs"] else None)
        self._general = np.array([i for i, k in enumerate(self.kinds) if k == "general"], int)
        # enumeration banks, one per chamber count; they also back up saturated "tri" segments
        self._banks: dict[int, EnumSolver] = {}
        self._bank_of: dict[int, tuple[int, int]] = {}  # segment -> (m, row in its bank)
        enumerated = [i for i, k in enumerate(self.kinds) if k != "pair"]
        for m in sorted({self._blocks[i].shape[1] for i in enumerated}):
            segs = [i for i in enumerated if self._blocks[i].shape[1] == m]
            self._banks[m] = EnumSolver([self._weight[i][:, None] * self._blocks[i]
                                         for i in segs], span)
            self._bank_of.update({i: (m, row) for row, i in enumerate(segs)})
        self._pairs_only = self._pair is not None and len(self._pair.segs) == self.n_segments
        self._small = 0.5 * _HUGE_REL * float(self._reach.min())  # [N m] (allocate)
        self._floor_moment = np.array([w * B.sum(axis=1) * self.p_lo
                                       for w, B in zip(self._weight, self._blocks)])

    # ----------------------------------------------------------------------------- queries
    @property
    def moment_matrix(self) -> np.ndarray:
        """``(2n, n_chambers)`` block-diagonal map ``tau_a = M p`` [N m / bar] (read-only;
        ``(3n, n_chambers)`` with the axial rows [N / bar])."""
        return self._M

    @property
    def alpha(self) -> np.ndarray:
        """Per-chamber gains ``(n_chambers,)`` [N m / bar]."""
        return self._alpha.copy()

    @property
    def angles_deg(self) -> list[np.ndarray]:
        """Chamber angles of each segment [deg]."""
        return [a.copy() for a in self._angles_deg]

    @property
    def reach(self) -> np.ndarray:
        """``(p_max - p_lo) sum_j alpha_j`` per segment [N m]: a scale of reachable moments."""
        return self._reach.copy()

    def chambers_of(self, segment: int) -> slice:
        """The slice of the pressure vector holding ``segment``'s chambers."""
        if not 0 <= segment < self.n_segments:
            raise ParameterError(f"segment must be in [0, {self.n_segments}), got {segment}")
        return slice(int(self._offsets[segment]), int(self._offsets[segment + 1]))

    def moments(self, pressures_bar: object) -> np.ndarray:
        """Segment moments ``tau_a = M p`` ``(2n,)`` [N m] of chamber pressures [bar] (``(3n,)``
        with the axial forces [N], ``axial_gain``).

        The forward model (what simulated valves apply); pressures are not range-checked.
        """
        p = as_vector(pressures_bar, self.n_chambers, "pressures_bar")
        return self._M @ p

    # -------------------------------------------------------------------------- allocation
    def allocate(self, tau_a: object) -> Allocation:
        """Chamber pressures [bar] for the segment moments ``tau_a`` ``(2n,)`` [N m] (``(3n,)``
        ``(tx, ty, f)`` per segment with ``axial_gain``, ``f`` [N]).

        See the module docstring for the rule (closest reachable moment, then least
        ``||p - p_lo||_2``). Raises ShapeError / NonFiniteError on a malformed ``tau_a``.
        """
        tau = self._request(tau_a)
        p = self._pressures(tau)
        achieved = self._M @ p
        error = tau - achieved
        e2 = error.reshape(self.n_segments, self.rows) * self._weight
        saturated = np.hypot.reduce(e2, axis=1) > _SAT_REL * self._reach
        return Allocation(pressures=p, saturated=saturated, achieved=achieved, error=error)

    def pressures(self, tau_a: object) -> np.ndarray:
        """:meth:`allocate`'s pressures alone ``(n_chambers,)`` [bar], without the achieved
        moment, its error and the saturation (what a loop that sends only the command needs
        every tick; ~5 us less at three segments)."""
        return self._pressures(self._request(tau_a))

    def _request(self, tau_a: object) -> np.ndarray:
        """``tau_a`` checked: a finite vector of ``rows`` entries per segment."""
        r = self.rows
        return as_vector(tau_a, r * self.n_segments, "tau_a" + (" ((tx, ty, f) per segment "
                                                                "[N m, N m, N])" if r == 3
                                                                else ""))

    def _pressures(self, tau: np.ndarray) -> np.ndarray:
        """The allocation's pressures for the checked request ``tau`` (module docstring)."""
        if self._pairs_only and max(map(abs, t := tau.tolist())) <= self._small:
            # two pairs on every segment (row weights 1), the request far below the shrink's
            # cap (|tau_i| <= sqrt(2) max|tau| <= 0.71 cap: its test cannot fire): the
            # pair solver on Python floats
            pl = [0.0] * self.n_chambers
            self._pair.solve_floats(t, pl)  # type: ignore[union-attr]
            p = np.array(pl)
        else:
            p = self._solve(tau)
        # guaranteed range, whatever the rounding
        return np.minimum(np.maximum(p, self.p_lo, out=p), self.p_max, out=p)

    def _solve(self, tau: np.ndarray) -> np.ndarray:
        """The pressures of every segment's solver for ``tau`` (checked), before the range's
        clip."""
        t2 = tau.reshape(self.n_segments, self.rows) * self._weight
        # Shrink absurd requests (> 1e100 x reach) along their direction so that no solver
        # overflows to inf (inf - inf = NaN); below that the answer is the exact one.
        norms = np.hypot.reduce(t2, axis=1)
        cap = _HUGE_REL * self._reach
        if (norms > cap).any():
            t2 = t2 * np.minimum(1.0, cap / np.maximum(norms, 1e-300))[:, None]
        p = np.empty(self.n_chambers)
        if self._pair is not None:
            self._pair.solve(t2, p)
        redo = self._general
        if self._tri is not None:
            out = self._tri.solve(t2, p)
            if out.size:
                redo = np.concatenate([redo, out])
        if redo.size:
            self._solve_enumerated(redo, t2, p)
        return p

    def _solve_enumerated(self, segs: np.ndarray, t2: np.ndarray, p: np.ndarray) -> None:
        """Solve ``segs`` with the enumeration banks, one batch per chamber count."""
        for m, bank in self._banks.items():
            mine = [int(i) for i in segs if self._bank_of[int(i)][0] == m]
            if not mine:
                continue
            rows = np.array([self._bank_of[i][1] for i in mine])
            d = bank.solve(rows, t2[mine] - self._floor_moment[mine])
            for i, di in zip(mine, d):
                p[self.chambers_of(i)] = self.p_lo + di

    def __repr__(self) -> str:
        return (f"ChamberLayout(n_segments={self.n_segments}, n_chambers={self.n_chambers}, "
                f"kinds={self.kinds}, p=[{self.p_min}, {self.p_max}] bar, bias={self.bias})")
