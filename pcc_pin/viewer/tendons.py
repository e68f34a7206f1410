"""Tendon lines in the viewer: each tendon drawn along its routing, hole to hole.

Tendon ``j`` (:class:`~pcc_pin.model.tendons.TendonLayout`) runs through segment ``i <= a_j``
at ``r_ij (cos gamma_ij, sin gamma_ij, 0)`` of the cross-section frames along the arc (the
no-twist frames ``Rz(phi) Ry(s theta) Rz(-phi)`` the tubes are built from), so its path is
the polyline through those points at the viewer's stations; its length tends to the closed
form ``l_j(q)`` of :meth:`~pcc_pin.model.tendons.TendonLayout.lengths` as the stations
refine (second order: chords of an arc).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..model.tendons import TendonLayout
from . import scene

__all__ = ["draw_tendons", "tendon_paths"]


class _Stations(Protocol):
    def segment_stations(self, q: np.ndarray, fractions: np.ndarray) -> list[np.ndarray]: ...


def tendon_paths(viewer: _Stations, layout: TendonLayout, q: np.ndarray,
                 n_stations: int = 33) -> list[np.ndarray]:
    """Per tendon, its path (M, 3) [m] in the arm's world frame at ``q``: ``n_stations``
    points per routed segment, base to anchor (a disk's point shared by the segments on
    either side where the hole stays put; else the path steps across the disk)."""
    fractions = np.linspace(0.0, 1.0, int(n_stations))
    stations = viewer.segment_stations(q, fractions)
    out = []
    for j in range(layout.n_tendons):
        pts, prev = [], None
        for i in range(int(layout.anchors[j]) + 1):
            g = np.deg2rad(layout.angles_deg[j, i])
            hole = np.array([np.cos(g), np.sin(g), 0.0]) * layout.radii[j, i]
            same = prev is not None and np.array_equal(hole, prev)
            F = stations[i][1:] if same else stations[i]
            pts.append(F[:, :3, :3] @ hole + F[:, :3, 3])
            prev = hole
        out.append(np.concatenate(pts))
    return out


def draw_tendons(root: object, viewer: _Stations, layout: TendonLayout, q: np.ndarray,
                 colors: list[scene.RGB], n_stations: int) -> None:
    """Draw the tendons under ``root["arm/tendons/t{j}"]``, each in a darker shade of its
    anchor segment's colour."""
    for j, path in enumerate(tendon_paths(viewer, layout, q, n_stations)):
        rgb = tuple(0.55 * c for c in colors[int(layout.anchors[j])])
        root[f"arm/tendons/t{j + 1}"].set_object(scene.polyline(path, rgb))  # type: ignore[index]
