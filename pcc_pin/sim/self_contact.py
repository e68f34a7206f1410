"""Contact of the arm's tube with itself, between non-adjacent segments.

Two balls of the :class:`~.contact.Surface`, ``a`` on segment ``i`` and ``b`` on segment
``j`` with ``|i - j| >= 2`` (adjacent segments share an end, where their tubes always
overlap), centres ``p_a``, ``p_b`` and radii ``r_a``, ``r_b``, overlap by::

    delta = r_a + r_b - |p_a - p_b|,      n = (p_a - p_b) / |p_a - p_b|,

which is the contact of :mod:`.contact` with ``b`` as the obstacle, the gap moving with the
relative velocity ``(J_a - J_b) qd``: the law's force ``f`` acts on ``a`` (``-f`` on ``b``), so
its generalised force is ``(J_a - J_b)^T f`` and its Jacobians those of the law with
``J_a - J_b`` in place of the point's Jacobian (:func:`~.contact.overlap_contacts`; the
normal's turning, ``F_n / |p_a - p_b|`` across it, is left out as an obstacle's curvature
is). A contact's ``point`` is on ``a``'s surface, its ``obstacle`` ``-j`` (the other segment,
negated: scene indices are >= 0).

Broad phase: segment pairs whose bounding balls (centre at mid-arc, radius ``L / 2 + r``)
overlap, then every ball pair of the two segments at once.
"""

from __future__ import annotations

import numpy as np

from ..model.arm import SoftArm
from ..model.backbone import backbone_points, backbone_positions
from .contact import ContactModel, Contacts, Surface, overlap_contacts


class SelfContact:
    """Self-contact of ``arm``'s tube (module docstring) under ``model``."""

    def __init__(self, arm: SoftArm, model: ContactModel) -> None:
        self.arm, self.model = arm, model
        self.surface = Surface.of(arm)
        n = arm.n_segments
        self._pairs = np.array([(i, j) for i in range(1, n + 1) for j in range(i + 2, n + 1)],
                               dtype=int).reshape(-1, 2)
        self._mid = (np.arange(1, n + 1), np.full(n, 0.5))

    def candidates(self, q: np.ndarray, margin: float) -> np.ndarray:
        """(p, 2) the segment pairs (1-based) whose tubes may come within ``margin`` [m]."""
        if not len(self._pairs):
            return self._pairs
        mid = backbone_positions(self.arm, q, *self._mid)
        reach = 0.5 * self.arm.segment_lengths(q) + self.arm.radii
        i, j = self._pairs[:, 0] - 1, self._pairs[:, 1] - 1
        close = np.linalg.norm(mid[i] - mid[j], axis=1) <= reach[i] + reach[j] + margin
        return self._pairs[close]

    def evaluate(self, q: np.ndarray, v: np.ndarray, pairs: np.ndarray | None = None
                 ) -> Contacts:
        """The self-contacts at ``(q, qd)`` of the segment ``pairs`` (default
        :meth:`candidates` at ``q``, no margin)."""
        pairs = self.candidates(q, 0.0) if pairs is None else pairs
        if not len(pairs):
            return Contacts.none(self.arm.nq)
        sf = self.surface
        rows = np.flatnonzero(np.isin(sf.segment, pairs))
        pts = backbone_points(self.arm, q, sf.segment[rows], sf.fraction[rows])
        seg = sf.segment[rows]
        a_idx, b_idx = [], []
        for i, j in pairs:
            a, b = np.flatnonzero(seg == i), np.flatnonzero(seg == j)
            a_idx.append(np.repeat(a, len(b)))
            b_idx.append(np.tile(b, len(a)))
        a, b = np.concatenate(a_idx), np.concatenate(b_idx)
        d = pts.position[a] - pts.position[b]
        dist = np.linalg.norm(d, axis=1)
        r = sf.radius[rows]
        depth = r[a] + r[b] - dist
        hit = (depth > 0.0) & (dist > 0.0)
        if not hit.any():
            return Contacts.none(self.arm.nq)
        a, b, d, dist, depth = a[hit], b[hit], d[hit], dist[hit], depth[hit]
        return overlap_contacts(self.model, d / dist[:, None], depth, pts.position[a],
                                pts.linear[a] - pts.linear[b], r[a], -seg[b], seg[a],
                                sf.fraction[rows][a], v)
