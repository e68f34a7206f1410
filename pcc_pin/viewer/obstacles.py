"""Obstacles, contact points and contact-force arrows in a meshcat scene (the live viewer).

:func:`draw_scene` draws a :class:`~pcc_pin.sim.scene.Scene` or the obstacles a contact record
kept (:func:`~pcc_pin.sim.contact_log.recorded_obstacles`): a plane as a square slab of
``plane_size``, its top face on the plane; meshes from their files. :func:`draw_contacts`
draws the :class:`~pcc_pin.sim.contact.Contacts` of a state: a dot at each contact point and
an arrow of the force ``f`` on the arm, ``scale`` metres per newton (default: the largest
force drawn as long as ``arrow`` [m]), coloured :data:`STICK_COLOR` where the contact sticks
(:func:`~pcc_pin.sim.contact_log.sticking`, with the friction ``mu`` given) and
:data:`SLIDE_COLOR` otherwise. Both draw under a meshcat node in the arm's world frame (e.g.
``ArmViewer.root``), so they follow the viewer's placement; a loop that calls
``viewer.display(q)`` and ``draw_contacts(viewer.root, plant.contacts(), mu=...)`` each tick
shows them live. The replay animates the same objects (:mod:`.contact_replay`).

An arrow (:func:`arrow_frames`) is a node at the contact point ``p`` turned by ``R`` (taking
``y``, the axis of meshcat's cylinders, to ``f / |f|``) holding a child scaled by
``diag(1, l, 1)``, ``l = scale |f|``, that holds a unit arrow along ``y`` (a shaft to 0.8, a
cone to 1): its tip lies at ``p + scale f``.
"""

from __future__ import annotations

from collections.abc import Iterable

import meshcat
import meshcat.geometry as mg
import numpy as np

from ..sim.contact import Contacts
from ..sim.contact_log import RecordedObstacle, sticking
from ..sim.scene import Obstacle, Scene
from . import scene as sc
from .tube import capsule_mesh

OBSTACLE_COLOR: sc.RGB = (0.62, 0.64, 0.68)
PLANE_COLOR: sc.RGB = (0.85, 0.86, 0.88)
SLIDE_COLOR: sc.RGB = (0.95, 0.45, 0.0)
STICK_COLOR: sc.RGB = (0.08, 0.08, 0.08)
#: scale of a hidden arrow or dot (three.js cannot invert a zero scale)
HIDDEN = 1e-6


def draw_scene(node: meshcat.Visualizer,
               scene: Scene | Iterable[Obstacle | RecordedObstacle], *,
               plane_size: float = 1.5, flat: bool = False) -> None:
    """Draw the obstacles of ``scene`` under ``node["obstacles"]`` (module docstring)."""
    obstacles = scene.obstacles if isinstance(scene, Scene) else list(scene)
    for k, o in enumerate(obstacles):
        mat = sc.material(PLANE_COLOR if o.kind == "plane" else OBSTACLE_COLOR, flat=flat)
        T = np.array(o.placement)
        if o.kind == "plane":
            geom = mg.Box([plane_size, plane_size, 0.01])
            T[:3, 3] -= 0.005 * T[:3, 2]  # the slab's top face on the plane
        elif o.kind == "box":
            geom = mg.Box(list(o.size))
        elif o.kind == "sphere":
            geom = mg.Sphere(o.size[0])
        elif o.kind == "cylinder":  # meshcat's cylinders run along y, coal's along z
            geom = mg.Cylinder(o.size[1], o.size[0])
            T = T @ np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]])
        elif o.kind == "capsule":
            geom = sc.NormalMeshGeometry(capsule_mesh(o.size[1], o.size[0]))
        else:
            geom = mg.ObjMeshGeometry.from_file(o.source) if str(o.source).endswith(".obj") \
                else mg.StlMeshGeometry.from_file(o.source)
            T = T @ np.diag([*o.size, 1.0])
        node["obstacles"][f"{k}_{o.name}"].set_object(geom, mat)
        node["obstacles"][f"{k}_{o.name}"].set_transform(T)


def draw_contacts(node: meshcat.Visualizer, contacts: Contacts, *, mu: float | None = None,
                  scale: float | None = None, arrow: float = 0.1, dot: float = 0.004) -> None:
    """Draw ``contacts`` under ``node["contacts"]`` (replacing the last ones; module
    docstring); ``mu``: the contact model's friction, for the stick colour."""
    node["contacts"].delete()
    if not len(contacts):
        return
    f = contacts.force
    s = arrow / max(float(np.linalg.norm(f, axis=1).max()), 1e-12) if scale is None \
        else float(scale)
    stuck = np.zeros(len(contacts), bool) if mu is None else sticking(
        contacts.friction_force, contacts.normal_force, mu)
    for k, (group, stretch) in enumerate(arrow_frames(contacts.point, f, s)):
        node_k, shown = node["contacts"][f"c{k}"], "stick" if stuck[k] else "slide"
        draw_arrow(node_k, dot, (shown,))  # the other one only a replay switches to
        node_k.set_transform(group)
        node_k[shown].set_transform(stretch)


def draw_arrow(node: meshcat.Visualizer, dot: float,
               arrows: tuple[str, ...] = ("stick", "slide")) -> None:
    """The objects of one contact under ``node``: ``dot`` (a sphere of radius ``dot`` [m]) and
    unit arrows along ``y`` (shaft radius ``0.4 dot``), those of ``arrows`` among ``stick``
    and ``slide``, in their colours (module docstring)."""
    node["dot"].set_object(mg.Sphere(dot), sc.material(SLIDE_COLOR))
    for name, rgb in (("stick", STICK_COLOR), ("slide", SLIDE_COLOR)):
        if name not in arrows:
            continue
        mat = sc.material(rgb)
        shaft, head = np.eye(4), np.eye(4)
        shaft[1, 3], head[1, 3] = 0.4, 0.9
        node[name]["shaft"].set_object(mg.Cylinder(0.8, 0.4 * dot), mat)
        node[name]["shaft"].set_transform(shaft)
        node[name]["head"].set_object(mg.Cylinder(0.2, radiusTop=0.0, radiusBottom=dot), mat)
        node[name]["head"].set_transform(head)


def arrow_frames(point: np.ndarray, force: np.ndarray, scale: float
                 ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per contact, the arrow's node transform ``[R, p]`` and its child's ``diag(1, l, 1)``
    (``HIDDEN`` for a zero force; module docstring)."""
    out = []
    for p, f in zip(np.asarray(point, float), np.asarray(force, float)):
        size = float(np.linalg.norm(f))
        T = np.eye(4)
        T[:3, 3] = p
        length = scale * size
        if length > 0:
            T[:3, :3] = _y_to(f / size)
        out.append((T, np.diag([1.0, length, 1.0, 1.0]) if length > 0
                    else np.diag([HIDDEN] * 3 + [1.0])))
    return out


def _y_to(axis: np.ndarray) -> np.ndarray:
    """A rotation taking y to the unit ``axis``."""
    y = np.array([0.0, 1.0, 0.0])
    c = float(y @ axis)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    w = np.cross(y, axis)
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    return np.eye(3) + W + W @ W / (1.0 + c)
