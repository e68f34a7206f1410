"""A chart of extensible or twisting segments: a bending chart's pair, then the elongation
``delta_L`` and/or the twist ``psi`` (:class:`~pcc_pin.model.layout.Layout`; both pass
through the conversions: ``psi`` is the end cross-section's turn about its own axis, the same
in both charts).

``q_i = (a_i, b_i, delta_L_i)`` with ``(a_i, b_i)`` the base chart's pair (``(phi, theta)`` or
``(theta_x, theta_y)``) and ``delta_L_i`` [m] the segment's elongation (length
``L_i + delta_L_i``). Everything the upper layers ask of a chart (conversions to and from the
``theta_xy`` coordinates, naming, gains, differences) acts on full ``q`` vectors: the
base chart on the pairs, the elongation passed through (it means the same in both charts;
its rate is its own). The model-building methods (:meth:`build_model`, the stiffness and
actuation blocks, the inertia floor) are the base chart's, on the pairs: ``SoftArm`` adds the
axial terms itself (``docs/model.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from ..layout import Layout
from .base import Chart


class ExtensibleChart(Chart):
    """``base`` on each segment's pair, ``delta_L`` after it (module docstring).

    Args:
        base: the bending chart.
        n_segments: number of segments (the layout of ``q``).
        extensible, twist: which coordinates follow the pair.
    """

    def __init__(self, base: Chart, n_segments: int, extensible: bool = True,
                 twist: bool = False) -> None:
        self.base = base
        self.layout = Layout(n_segments, extensible, twist)
        # instance attributes shadow the class variables of Chart
        self.name = base.name  # type: ignore[misc]
        self.constant_damping = base.constant_damping  # type: ignore[misc]
        self.kernel_id = base.kernel_id  # type: ignore[misc]
        self.dofs_per_segment = base.dofs_per_segment  # type: ignore[misc]
        self.joints_per_segment = base.joints_per_segment  # type: ignore[misc]
        self.coordinate_names = (*base.coordinate_names,  # type: ignore[misc]
                                 *(("delta_L{i}",) if extensible else ()),
                                 *(("psi{i}",) if twist else ()))

    def __repr__(self) -> str:
        lay = self.layout
        return (f"ExtensibleChart({self.base.name!r}, n_segments={lay.n_segments}, "
                f"extensible={lay.extensible}, twist={lay.twist})")

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, ExtensibleChart) and other.base is self.base
                and other.layout == self.layout)

    def __hash__(self) -> int:
        return hash((self.base.name, self.layout))

    def from_phi_theta_gains(self, kp: np.ndarray, kd: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """The base chart's, on the pairs only (2n,): eq. 23 has no axial gains
        (``default_gains`` adds them)."""
        return self.base.from_phi_theta_gains(kp, kd)

    # -- the model (the base chart's, on the pairs) ----------------------------------------------
    def build_model(self, lengths: Sequence[float], masses: Sequence[float],
                    base: np.ndarray, payload: float = 0.0,
                    polar: Sequence[float] | None = None) -> pin.Model:
        return self.base.build_model(lengths, masses, base, payload, polar)

    def stiffness_blocks(self, k: list[float]) -> np.ndarray:
        return self.base.stiffness_blocks(k)

    def actuation_blocks(self, q: np.ndarray) -> np.ndarray:
        """The bending blocks ``A_i`` (n, 2, 2) at the pairs of ``q`` (full or pairs only)."""
        q = np.asarray(q, float)
        return self.base.actuation_blocks(self.layout.bending(q) if q.shape[-1] ==
                                          self.layout.nq else q)

    def inertia_floor(self, masses: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        return self.base.inertia_floor(masses, lengths)

    # -- on full q -----------------------------------------------------------------------------
    def _through(self, fn: Callable[..., object], vectors: Sequence[np.ndarray | None],
                 **kw: object) -> np.ndarray | tuple[np.ndarray, ...]:
        lay = self.layout
        given = [np.asarray(v, float) for v in vectors if v is not None]
        out = fn(*(lay.bending(v) for v in given), **kw)
        out = out if isinstance(out, tuple) else (out,)
        joined = tuple(lay.join(b, *lay.extras(v)) for b, v in zip(out, given))
        return joined[0] if len(joined) == 1 else joined

    def to_curvature(self, q: np.ndarray, dq: np.ndarray | None = None,
                     ddq: np.ndarray | None = None) -> np.ndarray | tuple[np.ndarray, ...]:
        """The ``theta_xy`` coordinates ``(theta_x, theta_y, delta_L)`` per segment."""
        return self._through(self.base.to_curvature, (q, dq, ddq))

    def from_curvature(self, c: np.ndarray, dc: np.ndarray | None = None,
                       ddc: np.ndarray | None = None, previous: np.ndarray | None = None
                       ) -> np.ndarray | tuple[np.ndarray, ...]:
        prev = None if previous is None else self.layout.bending(previous)
        return self._through(self.base.from_curvature, (c, dc, ddc), previous=prev)

    def align(self, q: np.ndarray, dq: np.ndarray, reference: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        lay = self.layout
        b, db = self.base.align(lay.bending(q), lay.bending(dq), lay.bending(reference))
        return lay.join(b, *lay.extras(q)), lay.join(db, *lay.extras(dq))

    def curvature_gains(self, kp: np.ndarray, kd: np.ndarray, stiffness: np.ndarray,
                        c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(n, d, d)`` blocks: the base chart's 2x2 gains on the pairs, ``kp``, ``kd`` of
        ``delta_L`` [N/m], [N s/m] and ``psi`` [N m/rad], [N m s/rad] on the diagonal after
        them (the same coordinates in both charts)."""
        lay = self.layout
        kp, kd = np.asarray(kp, float), np.asarray(kd, float)
        d = lay.per_segment
        out = []
        for K2, k in zip(self.base.curvature_gains(lay.bending(kp), lay.bending(kd),
                                                   stiffness, lay.bending(c)), (kp, kd)):
            K = np.zeros((lay.n_segments, d, d))
            K[:, :2, :2] = K2
            for j in range(2, d):
                K[:, j, j] = k[j::d]
            out.append(K)
        return out[0], out[1]

    def difference(self, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
        lay = self.layout
        e = np.asarray(q, float) - np.asarray(reference, float)
        return lay.join(self.base.difference(lay.bending(q), lay.bending(reference)),
                        *lay.extras(e))
