"""Triangle meshes of a constant-curvature tube, as plain numpy arrays (no meshcat here).

The stations of a tube are the backbone's material frames at arc fractions ``s`` in [0, 1]
(:meth:`~pcc_pin.viewer.arm_viewer.ArmViewer.segment_stations`): the z axis is the backbone
tangent and the x-y plane the cross-section, transported along the arc without twist and
then turned by ``s psi_i`` on twisting arms, so a fixed angle in that plane follows one
material line of the tube (e.g. one pneumatic chamber) as the segment bends and twists.

A tube of radius ``r`` puts ring vertex ``k`` of station ``j`` at
``p_j + r (cos a_k x_j + sin a_k y_j)``, ``a_k = 2 pi k / sides``: every vertex lies exactly at
distance ``r`` from the backbone. The end caps are fans over copies of the end rings (no centre
vertex), so that statement holds for every vertex of the mesh, caps included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Chamber angles [rad] about the local z axis, measured from the local x axis (4 chambers).
CHAMBER_ANGLES: tuple[float, ...] = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi)


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh: ``vertices`` (V, 3) [m], ``faces`` (F, 3) indices, unit ``normals``
    (V, 3)."""

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray

    def transformed(self, T: np.ndarray) -> Mesh:
        """The mesh moved by the 4x4 transform ``T`` (normals rotated only)."""
        R, p = T[:3, :3], T[:3, 3]
        return Mesh(self.vertices @ R.T + p, self.faces, self.normals @ R.T)


def merge(meshes: list[Mesh]) -> Mesh:
    """One mesh holding all of ``meshes`` (face indices shifted)."""
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
        np.concatenate([m.normals for m in meshes]),
    )


def _ring_directions(sides: int, angles: np.ndarray | None = None) -> np.ndarray:
    """Unit vectors (sides, 2) ``(cos a_k, sin a_k)`` in the cross-section plane."""
    a = 2.0 * np.pi * np.arange(sides) / sides if angles is None else np.asarray(angles)
    return np.stack([np.cos(a), np.sin(a)], axis=1)


def _rings(
    frames: np.ndarray, radius: float, directions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Ring vertices and outward normals (N * M, 3) around the stations ``frames`` (N, 4, 4)."""
    x, y, p = frames[:, :3, 0], frames[:, :3, 1], frames[:, :3, 3]
    # normal[j, k] = cos a_k x_j + sin a_k y_j
    normals = (
        directions[None, :, 0, None] * x[:, None, :] + directions[None, :, 1, None] * y[:, None, :]
    )
    vertices = p[:, None, :] + radius * normals
    return vertices.reshape(-1, 3), normals.reshape(-1, 3)


def _side_faces(n_stations: int, sides: int, closed: bool = True) -> np.ndarray:
    """Two triangles per quad between consecutive rings, wound outward (counter-clockwise)."""
    j, k = np.meshgrid(
        np.arange(n_stations - 1), np.arange(sides if closed else sides - 1), indexing="ij"
    )
    a = j * sides + k
    b = j * sides + (k + 1) % sides
    c = a + sides
    d = b + sides
    return np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)]).reshape(-1, 3)


def _cap(frame: np.ndarray, radius: float, directions: np.ndarray, outward: float) -> Mesh:
    """A flat disk closing a ring, fanned from its own first vertex (no centre vertex)."""
    v, _ = _rings(frame[None], radius, directions)
    m = len(v)
    fan = np.stack([np.zeros(m - 2, int), np.arange(1, m - 1), np.arange(2, m)], -1)
    if outward < 0:
        fan = fan[:, ::-1]
    return Mesh(v, fan, np.tile(outward * frame[:3, 2], (m, 1)))


def tube_mesh(frames: np.ndarray, radius: float, sides: int = 24, caps: bool = True) -> Mesh:
    """Tube of ``radius`` [m] around the stations ``frames`` (N, 4, 4), with flat end caps.

    Every vertex is at distance ``radius`` from the backbone point of its station; normals are
    the exact radial directions (smooth shading without the viewer recomputing them).
    """
    directions = _ring_directions(sides)
    vertices, normals = _rings(frames, radius, directions)
    side = Mesh(vertices, _side_faces(len(frames), sides), normals)
    if not caps:
        return side
    return merge(
        [side, _cap(frames[0], radius, directions, -1.0), _cap(frames[-1], radius, directions, 1.0)]
    )


def stripe_mesh(
    frames: np.ndarray,
    radius: float,
    angles: tuple[float, ...] = CHAMBER_ANGLES,
    half_width: float = 0.09,
    lift: float = 1.02,
) -> Mesh:
    """Thin strips along the tube at the chamber ``angles`` [rad], ``half_width`` [rad] wide.

    The strips sit at ``lift * radius`` so they are drawn on top of the tube surface.
    """
    parts = []
    for a in angles:
        directions = _ring_directions(2, np.array([a - half_width, a + half_width]))
        v, n = _rings(frames, lift * radius, directions)
        parts.append(Mesh(v, _side_faces(len(frames), 2, closed=False), n))
    return merge(parts)


def capsule_mesh(length: float, radius: float, sides: int = 16, cap_rings: int = 4) -> Mesh:
    """Cylinder of ``length`` [m] along z, centred at the origin, with hemispherical ends.

    A chain of such pieces placed on the chords of an arc reads as one smooth tube: the
    spheres at the stations fill the wedge-shaped gaps on the outside of the bend.
    """
    # Meridian profile: (z, rho) from the bottom pole to the top pole.
    lat = np.linspace(-0.5 * np.pi, 0.0, cap_rings + 1)[1:]
    bottom = [
        (-0.5 * length + radius * math.sin(t), radius * math.cos(t), math.sin(t)) for t in lat
    ]
    top = [
        (0.5 * length - radius * math.sin(t), radius * math.cos(t), -math.sin(t)) for t in lat[::-1]
    ]
    profile = bottom + top
    directions = _ring_directions(sides)
    rows_v, rows_n = [], []
    for z, rho, nz in profile:
        nr = math.sqrt(max(0.0, 1.0 - nz * nz))
        rows_v.append(np.column_stack([rho * directions, np.full(sides, z)]))
        rows_n.append(np.column_stack([nr * directions, np.full(sides, nz)]))
    vertices = np.concatenate(
        rows_v + [np.array([[0, 0, -0.5 * length - radius], [0, 0, 0.5 * length + radius]])]
    )
    normals = np.concatenate(rows_n + [np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])])
    faces = [_side_faces(len(profile), sides)]
    south, north = len(profile) * sides, len(profile) * sides + 1
    k = np.arange(sides)
    faces.append(np.stack([np.full(sides, south), (k + 1) % sides, k], -1))
    last = (len(profile) - 1) * sides
    faces.append(np.stack([last + k, last + (k + 1) % sides, np.full(sides, north)], -1))
    return Mesh(vertices, np.concatenate(faces), normals)


def cylinder_mesh(length: float, radius: float, sides: int = 16) -> Mesh:
    """Open cylinder of ``length`` [m] along z, centred at the origin (for translucent ghosts)."""
    frames = np.array([np.eye(4), np.eye(4)])
    frames[0, 2, 3], frames[1, 2, 3] = -0.5 * length, 0.5 * length
    return tube_mesh(frames, radius, sides, caps=False)
