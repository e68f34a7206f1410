"""Where each segment's coordinates sit in ``q``, ``qd``, ``tau_a`` and the reduced matrices.

Everything is laid out segment by segment, ``per_segment`` entries each:

* inextensible arms (the paper's): the chart's bending pair, ``(phi_i, theta_i)`` or
  ``(theta_x,i, theta_y,i)`` [rad]; ``tau_a,i`` = the moment ``(x, y)`` in ``S_{i-1}`` [N m];
* extensible arms (``SoftArm(..., extensible=True)``): the pair, then the elongation
  ``delta_L_i`` [m] (segment length ``L_i + delta_L_i``); ``tau_a,i`` gains the axial force
  [N] (the generalised force of ``delta_L_i``: a common-mode chamber pressure);
* twisting arms (``SoftArm(..., twist=True)``): the twist ``psi_i`` [rad] last (after
  ``delta_L_i`` if both); ``tau_a,i``'s entry there drives nothing (no chamber twists: ``A``'s
  psi column is zero), so ``tau_a`` keeps the layout of ``q``.

The charts (:mod:`pcc_pin.model.charts`) work on bending pairs only (``2 n`` numbers): code
that needs a chart's view of ``q`` takes :meth:`Layout.bending`, and puts the result back with
:meth:`Layout.join`. Nothing else needs to know whether there are two or three coordinates per
segment: use :attr:`Layout.nq`, :meth:`Layout.segment` and the index arrays.
"""

from __future__ import annotations

import numpy as np

from ..errors import ShapeError


class Layout:
    """The coordinates of ``n_segments`` segments: the pair, ``delta_L`` if ``extensible``,
    ``psi`` if ``twist``.

    Attributes:
        n_segments, extensible, twist: as given.
        per_segment: coordinates per segment (2, 3 or 4).
        nq: ``per_segment * n_segments``.
        bend_index: indices of the bending pairs in ``q`` (2n,), segment by segment.
        axial_index: indices of the elongations ``delta_L_i`` (n,; empty if inextensible).
        twist_index: indices of the twists ``psi_i`` (n,; empty without twist).
    """

    __slots__ = ("n_segments", "extensible", "twist", "per_segment", "nq", "bend_index",
                 "axial_index", "twist_index")

    def __init__(self, n_segments: int, extensible: bool = False, twist: bool = False) -> None:
        self.n_segments = int(n_segments)
        self.extensible = bool(extensible)
        self.twist = bool(twist)
        self.per_segment = 2 + self.extensible + self.twist
        self.nq = self.per_segment * self.n_segments
        idx = np.arange(self.nq).reshape(self.n_segments, self.per_segment)
        none = np.zeros(0, dtype=int)
        self.bend_index = idx[:, :2].ravel()
        self.axial_index = idx[:, 2].copy() if self.extensible else none.copy()
        self.twist_index = idx[:, -1].copy() if self.twist else none
        for a in (self.bend_index, self.axial_index, self.twist_index):
            a.setflags(write=False)

    def __repr__(self) -> str:
        extra = ", twist=True" if self.twist else ""
        return f"Layout(n_segments={self.n_segments}, extensible={self.extensible}{extra})"

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Layout) and other.n_segments == self.n_segments
                and other.extensible == self.extensible and other.twist == self.twist)

    def __hash__(self) -> int:
        return hash((self.n_segments, self.extensible, self.twist))

    def segment(self, i: int) -> slice:
        """The slice of segment ``i`` (0-based) in ``q``."""
        if not 0 <= i < self.n_segments:
            raise ShapeError(f"segment index must be in [0, {self.n_segments}), got {i}")
        return slice(self.per_segment * i, self.per_segment * (i + 1))

    def _check(self, x: np.ndarray, name: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.ndim == 0 or x.shape[-1] != self.nq:
            raise ShapeError(f"{name} must have shape (..., {self.nq}) ({self.per_segment} "
                             f"coordinates per segment), got shape {x.shape}")
        return x

    def bending(self, q: object, name: str = "q") -> np.ndarray:
        """The bending pairs of ``q`` (..., 2n) (a copy; ``q`` itself when inextensible)."""
        q = self._check(q, name)  # type: ignore[arg-type]
        return q if self.per_segment == 2 else q[..., self.bend_index]

    def pairs(self, q: object, name: str = "q") -> np.ndarray:
        """The bending pairs of ``q`` as ``(..., n, 2)`` (e.g. ``norm(..., axis=-1)`` of a
        curvature vector is each segment's bend [rad])."""
        b = self.bending(q, name)
        return b.reshape(b.shape[:-1] + (self.n_segments, 2))

    def elongation(self, q: object, name: str = "q") -> np.ndarray:
        """The elongations ``delta_L_i`` [m] of ``q`` (..., n) (zeros when inextensible)."""
        q = self._check(q, name)  # type: ignore[arg-type]
        if not self.extensible:
            return np.zeros(q.shape[:-1] + (self.n_segments,))
        return q[..., self.axial_index]

    def twists(self, q: object, name: str = "q") -> np.ndarray:
        """The twists ``psi_i`` [rad] of ``q`` (..., n) (zeros without twist)."""
        q = self._check(q, name)  # type: ignore[arg-type]
        if not self.twist:
            return np.zeros(q.shape[:-1] + (self.n_segments,))
        return q[..., self.twist_index]

    def join(self, bending: object, elongation: object | None = None,
             twist: object | None = None) -> np.ndarray:
        """``q`` of bending pairs (..., 2n), elongations and twists (..., n; zero if None)."""
        b = np.asarray(bending, dtype=float)
        if b.ndim == 0 or b.shape[-1] != 2 * self.n_segments:
            raise ShapeError(f"the bending pairs must have shape (..., {2 * self.n_segments}), "
                             f"got shape {b.shape}")
        if self.per_segment == 2:
            return b.copy()
        out = np.zeros(b.shape[:-1] + (self.nq,))
        out[..., self.bend_index] = b
        if elongation is not None and self.extensible:
            out[..., self.axial_index] = elongation
        if twist is not None and self.twist:
            out[..., self.twist_index] = twist
        return out

    def extras(self, q: object) -> tuple[np.ndarray, np.ndarray]:
        """``(elongation(q), twists(q))``: what :meth:`join` puts back after the pairs."""
        return self.elongation(q), self.twists(q)

    def block_diagonal(self, bending_blocks: np.ndarray, axial: object = 0.0,
                       torsional: object = 0.0) -> np.ndarray:
        """The ``(nq, nq)`` matrix with the 2x2 ``bending_blocks`` (n, 2, 2) and ``axial``,
        ``torsional`` (a number or n numbers) on the ``delta_L``, ``psi`` diagonals."""
        n, d = self.n_segments, self.per_segment
        out = np.zeros((self.nq, self.nq))
        for i in range(n):
            out[d * i: d * i + 2, d * i: d * i + 2] = bending_blocks[i]
        if self.extensible:
            out[self.axial_index, self.axial_index] = np.broadcast_to(
                np.asarray(axial, dtype=float), (n,))
        if self.twist:
            out[self.twist_index, self.twist_index] = np.broadcast_to(
                np.asarray(torsional, dtype=float), (n,))
        return out
