"""Obstacles in the world the arm can touch: :class:`Scene`, built on coal (Pinocchio's
collision library).

An :class:`Obstacle` is a coal shape at a world placement: a half-space (a table or a wall:
the solid is on the side ``z <= 0`` of its frame, ``plane`` places that frame from a point and
the outward normal), a box, a sphere, a cylinder and a capsule (axes along their frame's z),
or a mesh from a file (any format coal's loader reads: STL, OBJ, DAE, ...; contact with its
convex hull, where coal's signed distance is defined). Shapes are static.

:meth:`Scene.query` finds where spheres (the arm's tube about its backbone points,
:mod:`pcc_pin.sim.contact`) touch or come within a margin of an obstacle: a broad phase on
world bounding boxes (and the plane's signed distance) in one numpy pass, then coal's
narrow-phase ``distance`` on the pairs left, whose result gives the signed distance
(negative: penetration), the normal and the nearest point on the obstacle.

A scene is loadable from TOML (:func:`scene_from_toml`, :func:`scene_from_dict`)::

    [[obstacles]]
    kind = "plane"            # plane | box | sphere | cylinder | capsule | mesh
    point = [0, 0, -0.3]      # plane: a point on it [m] and its outward normal
    normal = [0, 0, 1]

    [[obstacles]]
    kind = "box"
    size = [0.2, 0.2, 0.1]    # full extents [m]; sphere: radius; cylinder, capsule: radius,
    position = [0.3, 0, -0.25]  # length; mesh: file (relative to the TOML's folder), scale
    rpy = [0, 0, 0.3]         # roll, pitch, yaw [rad] (optional)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import coal
import numpy as np
import pinocchio as pin

from ..errors import ParameterError, ShapeError
from ..validation import as_vector, positive_number, tomllib

Kind = Literal["plane", "box", "sphere", "cylinder", "capsule", "mesh"]
KINDS: tuple[str, ...] = ("plane", "box", "sphere", "cylinder", "capsule", "mesh")


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A static coal shape at ``placement`` (4x4, world). Build with the functions
    :func:`plane`, :func:`box`, :func:`sphere`, :func:`cylinder`, :func:`capsule`,
    :func:`mesh`.

    Attributes:
        kind: one of :data:`KINDS`.
        size: the shape's dimensions [m] (box: full extents; sphere: radius; cylinder and
            capsule: radius, length; plane: none; mesh: the scale).
        placement: the shape's frame in the world.
        geometry: the coal shape (in its own frame).
        name: for logs and the viewer.
        source: the mesh file, if any.
    """

    kind: str
    size: tuple[float, ...]
    placement: np.ndarray
    geometry: coal.CollisionGeometry = field(repr=False)
    name: str = ""
    source: str | None = None
    _transform: coal.Transform3s = field(init=False, repr=False)
    _bounds: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)
    _corners: np.ndarray | None = field(init=False, repr=False)  # local box's (8, 3)

    def __post_init__(self) -> None:
        corners = None
        if self.kind != "plane":
            self.geometry.computeLocalAABB()
            lo, hi = self.geometry.aabb_local.min_, self.geometry.aabb_local.max_
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                for z in (lo[2], hi[2])])
        object.__setattr__(self, "_corners", corners)
        object.__setattr__(self, "_transform", coal.Transform3s())
        self.place(self.placement)

    def place(self, placement: np.ndarray) -> None:
        """Put the shape at ``placement`` (4x4, world; kept read-only): its coal transform
        and world bounds (of the local box's corners, computed once). Obstacles are static
        but for :class:`~.robot_contact.RobotGeometry`'s, re-placed as the robot moves."""
        placement.setflags(write=False)
        object.__setattr__(self, "placement", placement)
        R, p = placement[:3, :3], placement[:3, 3]
        self._transform.setTransform(R, p)
        if self._corners is None:
            inf = np.full(3, math.inf)
            object.__setattr__(self, "_bounds", (-inf, inf))
            return
        world = self._corners @ R.T + p
        object.__setattr__(self, "_bounds", (world.min(axis=0), world.max(axis=0)))

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World axis-aligned bounding box ``(lo, hi)`` [m] (infinite for a plane)."""
        return self._bounds

    def near(self, centres: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """Broad phase: which spheres of ``centres`` (k, 3) and radii ``reach`` (k,) [m] can
        touch (a plane: the signed distance of the centre; else the bounding box)."""
        if self.kind == "plane":
            n, p0 = self.placement[:3, 2], self.placement[:3, 3]
            return (centres - p0) @ n <= reach
        lo, hi = self._bounds
        r = reach[:, None]
        return np.all((centres + r >= lo) & (centres - r <= hi), axis=1)


def _placement(position: object, rotation: object, rpy: object) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = as_vector(position, 3, "position [m]")
    if rotation is not None and rpy is not None:
        raise ParameterError("give rotation or rpy, not both")
    if rpy is not None:
        T[:3, :3] = pin.rpy.rpyToMatrix(as_vector(rpy, 3, "rpy [rad]"))
    elif rotation is not None:
        R = np.asarray(rotation, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                or np.linalg.det(R) <= 0:
            raise ParameterError(f"rotation must be a 3x3 rotation matrix, got {R.tolist()}")
        T[:3, :3] = R
    return T


def plane(point: object = (0.0, 0.0, 0.0), normal: object = (0.0, 0.0, 1.0), name: str = ""
          ) -> Obstacle:
    """The half-space below the plane through ``point`` [m] with outward unit ``normal``."""
    n = as_vector(normal, 3, "normal")
    if not np.linalg.norm(n) > 0:
        raise ParameterError("normal must be a non-zero vector")
    n = n / np.linalg.norm(n)
    T = np.eye(4)
    T[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), n).matrix()
    T[:3, 3] = as_vector(point, 3, "point [m]")
    return Obstacle("plane", (), T, coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0),
                    name or "plane")


def box(size: object, position: object = (0.0, 0.0, 0.0), *, rotation: object = None,
        rpy: object = None, name: str = "") -> Obstacle:
    """A box of full extents ``size`` (3,) [m] centred at ``position``."""
    s = as_vector(size, 3, "size (full extents [m])")
    for v in s:
        positive_number(v, "size (full extents [m])")
    return Obstacle("box", tuple(s.tolist()), _placement(position, rotation, rpy),
                    coal.Box(*s), name or "box")


def sphere(radius: float, position: object = (0.0, 0.0, 0.0), *, name: str = "") -> Obstacle:
    """A ball of ``radius`` [m] centred at ``position``."""
    r = positive_number(radius, "radius [m]")
    return Obstacle("sphere", (r,), _placement(position, None, None), coal.Sphere(r),
                    name or "sphere")


def cylinder(radius: float, length: float, position: object = (0.0, 0.0, 0.0), *,
             rotation: object = None, rpy: object = None, name: str = "") -> Obstacle:
    """A solid cylinder of ``radius`` and ``length`` [m] along its frame's z, centred."""
    r, h = positive_number(radius, "radius [m]"), positive_number(length, "length [m]")
    return Obstacle("cylinder", (r, h), _placement(position, rotation, rpy),
                    coal.Cylinder(r, h), name or "cylinder")


def capsule(radius: float, length: float, position: object = (0.0, 0.0, 0.0), *,
            rotation: object = None, rpy: object = None, name: str = "") -> Obstacle:
    """A capsule: the points within ``radius`` of a segment of ``length`` [m] along z."""
    r, h = positive_number(radius, "radius [m]"), positive_number(length, "length [m]")
    return Obstacle("capsule", (r, h), _placement(position, rotation, rpy),
                    coal.Capsule(r, h), name or "capsule")


def mesh(path: str | Path, position: object = (0.0, 0.0, 0.0), *, scale: object = 1.0,
         rotation: object = None, rpy: object = None, name: str = "") -> Obstacle:
    """The convex hull of the mesh in ``path`` (scaled by ``scale``, a number or (3,))."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"mesh file {str(p)!r} does not exist")
    s = np.broadcast_to(np.asarray(scale, dtype=float), (3,)).copy()
    for v in s:
        positive_number(v, "scale")
    try:
        bvh = coal.MeshLoader().load(str(p), s)
        bvh.buildConvexHull(True, "Qt")
    except Exception as exc:  # coal raises its own C++ errors: one family here
        raise ParameterError(f"mesh file {str(p)!r} could not be read: {exc}") from None
    return Obstacle("mesh", tuple(s.tolist()), _placement(position, rotation, rpy),
                    bvh.convex, name or p.stem, str(p))


@dataclass(frozen=True)
class Proximity:
    """Sphere-obstacle pairs within the margin (``k`` rows; world axes, SI units).

    Attributes:
        sphere: (k,) index of the sphere in the query.
        obstacle: (k,) index of the obstacle in the scene.
        distance: (k,) signed distance between the sphere and the obstacle [m] (< 0: they
            overlap by that depth).
        normal: (k, 3) unit normal out of the obstacle, towards the sphere.
        point: (k, 3) nearest point on the obstacle [m].
    """

    sphere: np.ndarray
    obstacle: np.ndarray
    distance: np.ndarray
    normal: np.ndarray
    point: np.ndarray


class Scene:
    """Static obstacles (module docstring).

    Args:
        obstacles: the :class:`Obstacle` s.
    """

    def __init__(self, obstacles: Iterable[Obstacle] = ()) -> None:
        self.obstacles: tuple[Obstacle, ...] = tuple(obstacles)
        for o in self.obstacles:
            if not isinstance(o, Obstacle):
                raise ParameterError(f"a Scene holds Obstacle objects, got {o!r}")
        self._spheres: dict[float, coal.Sphere] = {}
        self._request = coal.DistanceRequest()
        self._result = coal.DistanceResult()
        self._tf = coal.Transform3s()

    def __repr__(self) -> str:
        return f"Scene({[o.kind for o in self.obstacles]})"

    def __len__(self) -> int:
        return len(self.obstacles)

    def query(self, centres: object, radii: object, margin: float = 0.0) -> Proximity:
        """The pairs of spheres (``centres`` (k, 3) [m], ``radii`` (k,) [m]) and obstacles
        closer than ``margin`` [m] (>= 0): broad phase, then coal's distance."""
        c = np.asarray(centres, dtype=float).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(radii, dtype=float), (len(c),))
        parts: list[tuple[np.ndarray, ...]] = []
        for j, o in enumerate(self.obstacles):
            near = np.flatnonzero(o.near(c, r + margin))
            if not near.size:
                continue
            if o.kind == "plane":  # a half-space's distance is one dot product
                n, p0 = o.placement[:3, 2], o.placement[:3, 3]
                h = (c[near] - p0) @ n
                parts.append((near, np.full(near.size, j), h - r[near],
                              np.broadcast_to(n, (near.size, 3)), c[near] - h[:, None] * n))
                continue
            for k in near:
                hit = self.distance(j, c[k], float(r[k]))
                if hit is None or hit[0] > margin:
                    continue
                parts.append((np.array([k]), np.array([j]), np.array([hit[0]]), hit[1][None],
                              hit[2][None]))
        if not parts:
            z = np.zeros(0)
            return Proximity(z.astype(int), z.astype(int), z, np.zeros((0, 3)),
                             np.zeros((0, 3)))
        cols = [np.concatenate(x) for x in zip(*parts)]
        return Proximity(cols[0].astype(int), cols[1].astype(int), cols[2], cols[3], cols[4])


    def distance(self, j: int, centre: np.ndarray, radius: float
                 ) -> tuple[float, np.ndarray, np.ndarray] | None:
        """coal's signed distance [m] of the sphere (``centre`` (3,) [m], ``radius`` [m]) to
        obstacle ``j`` (not a plane), the unit normal out of the obstacle and the nearest
        point on it [m]; None where the normal is undefined (a centre on a medial axis)."""
        s = self._spheres.get(radius)
        if s is None:
            s = self._spheres[radius] = coal.Sphere(radius)
        tf, res, o = self._tf, self._result, self.obstacles[j]
        tf.setTranslation(centre)
        res.clear()
        d = coal.distance(s, tf, o.geometry, o._transform, self._request, res)
        n = -np.array(res.normal)
        if not abs(math.sqrt(n @ n) - 1.0) < 1e-6:
            return None
        return d, n, np.array(res.getNearestPoint2())


_KEYS = {"plane": ("point", "normal"), "box": ("size", "position", "rotation", "rpy"),
         "sphere": ("radius", "position"),
         "cylinder": ("radius", "length", "position", "rotation", "rpy"),
         "capsule": ("radius", "length", "position", "rotation", "rpy"),
         "mesh": ("file", "scale", "position", "rotation", "rpy")}
#: the keys each kind needs (its constructor's arguments without a default)
_REQUIRED = {"plane": (), "box": ("size",), "sphere": ("radius",),
             "cylinder": ("radius", "length"), "capsule": ("radius", "length"), "mesh": ("file",)}


def scene_from_dict(table: Mapping[str, object], folder: str | Path = ".") -> Scene:
    """A :class:`Scene` of a parsed TOML table with an ``obstacles`` array (module
    docstring); mesh files relative to ``folder``.

    Raises:
        ParameterError: an unknown kind or key, a missing key, a value out of range (the
            message names the obstacle by its index and the key).
    """
    entries = table.get("obstacles", [])
    if not isinstance(entries, Sequence) or isinstance(entries, str):
        raise ParameterError("obstacles must be an array of tables ([[obstacles]])")
    out = []
    for i, e in enumerate(entries):
        where = f"obstacles[{i}]"
        if not isinstance(e, Mapping):
            raise ParameterError(f"{where} must be a table")
        kind = e.get("kind")
        if kind not in KINDS:
            raise ParameterError(f"{where}.kind must be one of {', '.join(KINDS)}, got {kind!r}")
        extra = set(e) - {"kind", "name", *_KEYS[kind]}
        if extra:
            raise ParameterError(f"{where} ({kind}): unknown keys {sorted(extra)}; expected "
                                 f"{', '.join(_KEYS[kind])}")
        missing = [k for k in _REQUIRED[kind] if k not in e]
        if missing:
            raise ParameterError(f"{where} ({kind}): missing keys {missing}; expected "
                                 f"{', '.join(_KEYS[kind])}")
        kw = {k: v for k, v in e.items() if k not in ("kind", "file")}
        try:
            if kind == "mesh":
                out.append(mesh(Path(folder) / str(e["file"]), **kw))
            else:
                out.append(globals()[kind](**kw))
        except (ParameterError, ShapeError) as exc:
            raise type(exc)(f"{where} ({kind}): {exc}") from None
    return Scene(out)


def scene_from_toml(path: str | Path) -> Scene:
    """:func:`scene_from_dict` of the TOML file ``path`` (its ``[[obstacles]]``)."""
    p = Path(path)
    try:
        table = tomllib.loads(p.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"scene file {str(p)!r}: {exc}") from None
    return scene_from_dict(table, p.parent)
