"""Contact of an arm's body with itself, between non-adjacent segments.

Every plant's body is balls (:class:`~.contact.Surface` on the PCC backbone, the links'
capsules of :mod:`.contact_bodies`). Two balls, ``a`` on segment ``i`` and ``b`` on segment
``j`` with ``|i - j| >= 2`` (adjacent segments share an end, where their tubes always
overlap), centres ``p_a``, ``p_b`` and radii ``r_a``, ``r_b``, overlap by::

    delta = r_a + r_b - |p_a - p_b|,      n = (p_a - p_b) / |p_a - p_b|,

which is the contact of :mod:`.contact` with ``b`` as the obstacle, the gap moving with the
relative velocity ``(J_a - J_b) qd``: the law's force ``f`` acts on ``a`` and ``-f`` on ``b``
(equal and opposite, both at the balls' centres), so its generalised force is ``(J_a -
J_b)^T f`` and its Jacobians those of the law with ``J_a - J_b`` in place of the point's
Jacobian (:func:`~.contact.overlap_contacts`; the normal's turning, ``F_n / |p_a - p_b|``
across it, is left out of the Jacobians as an obstacle's curvature is: about ``delta / (e
|p_a - p_b|)``, a few per cent, of the normal stiffness). The pair's power is ``f . (J_a -
J_b) qd``: the potential's rate, the Hunt-Crossley and friction losses, nothing else, so the
contact is passive as the obstacles' is. Equal and opposite forces at the two centres carry no
net force; with friction they carry the couple ``(p_a - p_b) x f_t`` (the two forces act on
parallel lines ``|p_a - p_b|`` apart), which a real contact at one point does not: friction's
moment about the backbone is not modelled (as against obstacles, :mod:`.contact`).

A contact's ``point`` is on ``a``'s surface, ``p_a - r_a n``, its ``obstacle`` ``-j`` (the other
segment, negated: scene indices are >= 0), ``segment``, ``fraction`` are ``a``'s; its force is
the one on ``a``.

Broad phase: the segment pairs whose bounding balls overlap (an arc or a chain of links of
length ``L`` between the points ``x_0``, ``x_1`` lies in the ball of radius ``L / 2`` about any
of its points at arc length ``L / 2`` from both ends, and about ``(x_0 + x_1) / 2``; plus the
radius), then every ball pair of the two segments at once.
"""

from __future__ import annotations

import numpy as np

from ..model.arm import SoftArm
from ..model.backbone import backbone_points, backbone_positions
from .contact import ContactModel, Contacts, Surface, overlap_contacts


def segment_pairs(n: int) -> np.ndarray:
    """(p, 2) the pairs ``(i, j)`` of non-adjacent segments, ``1 <= i``, ``i + 2 <= j <= n``."""
    return np.array([(i, j) for i in range(1, n + 1) for j in range(i + 2, n + 1)],
                    dtype=int).reshape(-1, 2)


def near_pairs(pairs: np.ndarray, centre: np.ndarray, reach: np.ndarray, margin: float
               ) -> np.ndarray:
    """The rows of ``pairs`` (p, 2) (1-based segments) whose bounding balls, ``centre``
    (n, 3) [m] and radius ``reach`` (n,) [m] (body radius included), come within ``margin``."""
    if not len(pairs):
        return pairs
    i, j = pairs[:, 0] - 1, pairs[:, 1] - 1
    close = np.linalg.norm(centre[i] - centre[j], axis=1) <= reach[i] + reach[j] + margin
    return pairs[close]


def tube_pairs(arm: SoftArm, q: np.ndarray, pairs: np.ndarray, margin: float) -> np.ndarray:
    """The rows of ``pairs`` (p, 2) (1-based segments) whose tubes of the PCC ``arm`` at
    ``q`` may come within ``margin`` [m]: bounding balls about the segments' mid-arc points,
    of radius half the segment's length plus its tube's (module docstring)."""
    if not len(pairs):
        return pairs
    n = arm.n_segments
    mid = backbone_positions(arm, q, np.arange(1, n + 1), np.full(n, 0.5))
    return near_pairs(pairs, mid, 0.5 * arm.segment_lengths(q) + arm.radii, margin)


def ball_pair_contacts(model: ContactModel, centre: np.ndarray, linear: np.ndarray,
                       radius: np.ndarray, segment: np.ndarray, fraction: np.ndarray,
                       v: np.ndarray, pairs: np.ndarray) -> Contacts:
    """The contacts (module docstring) between the balls of the segment ``pairs`` (p, 2):
    balls of ``radius`` (k,) [m] at ``centre`` (k, 3) [m] with Jacobians ``linear`` (k, 3, m),
    on ``segment`` at ``fraction`` (k,), ``v`` (m,) the plant's velocity."""
    m = linear.shape[2]
    a_idx, b_idx = [], []
    for i, j in pairs:
        a, b = np.flatnonzero(segment == i), np.flatnonzero(segment == j)
        a_idx.append(np.repeat(a, len(b)))
        b_idx.append(np.tile(b, len(a)))
    if not a_idx:
        return Contacts.none(m)
    a, b = np.concatenate(a_idx), np.concatenate(b_idx)
    d = centre[a] - centre[b]
    dist = np.linalg.norm(d, axis=1)
    depth = radius[a] + radius[b] - dist
    hit = (depth > 0.0) & (dist > 0.0)
    if not hit.any():
        return Contacts.none(m)
    a, b, d, dist, depth = a[hit], b[hit], d[hit], dist[hit], depth[hit]
    return overlap_contacts(model, d / dist[:, None], depth, centre[a],
                            linear[a] - linear[b], radius[a], -segment[b], segment[a],
                            fraction[a], v)


class SelfContact:
    """Self-contact of a PCC ``arm``'s tube (module docstring) under ``model``."""

    def __init__(self, arm: SoftArm, model: ContactModel) -> None:
        self.arm, self.model = arm, model
        self.surface = Surface.of(arm)
        self._pairs = segment_pairs(arm.n_segments)

    def candidates(self, q: np.ndarray, margin: float) -> np.ndarray:
        """(p, 2) the segment pairs (1-based) whose tubes may come within ``margin`` [m]."""
        return tube_pairs(self.arm, q, self._pairs, margin)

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
        return ball_pair_contacts(self.model, pts.position, pts.linear, sf.radius[rows],
                                  sf.segment[rows], sf.fraction[rows], v, pairs)
