"""Obstacles, contact points and contact-force arrows in a meshcat scene.

:func:`draw_scene` draws a :class:`~pcc_pin.sim.scene.Scene` (a plane as a square slab of
``plane_size``, its top face on the plane; meshes from their files), :func:`draw_contacts`
the :class:`~pcc_pin.sim.contact.Contacts` of a state: a dot at each contact point and an
arrow of the force on the arm, ``scale`` metres per newton (default: the largest force drawn
as long as ``arrow`` [m]). Both draw under a meshcat path in the arm's world frame (e.g.
``ArmViewer.root``), so they follow the viewer's placement.
"""

from __future__ import annotations

import meshcat
import meshcat.geometry as mg
import numpy as np

from ..sim.contact import Contacts
from ..sim.scene import Scene
from . import scene as sc
from .tube import capsule_mesh

OBSTACLE_COLOR: sc.RGB = (0.62, 0.64, 0.68)
PLANE_COLOR: sc.RGB = (0.85, 0.86, 0.88)
FORCE_COLOR: sc.RGB = (0.95, 0.45, 0.0)


def draw_scene(node: meshcat.Visualizer, scene: Scene, *, plane_size: float = 1.5,
               flat: bool = False) -> None:
    """Draw the obstacles of ``scene`` under ``node["obstacles"]`` (module docstring)."""
    for k, o in enumerate(scene.obstacles):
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


def draw_contacts(node: meshcat.Visualizer, contacts: Contacts, *, scale: float | None = None,
                  arrow: float = 0.1, dot: float = 0.004) -> None:
    """Draw ``contacts`` under ``node["contacts"]`` (replacing the last ones; module
    docstring)."""
    node["contacts"].delete()
    if not len(contacts):
        return
    f = contacts.force
    size = np.linalg.norm(f, axis=1)
    s = arrow / max(float(size.max()), 1e-12) if scale is None else float(scale)
    p = contacts.point
    mat = sc.material(FORCE_COLOR)
    for k, pk in enumerate(p):
        T = np.eye(4)
        T[:3, 3] = pk
        node["contacts"][f"dot{k}"].set_object(mg.Sphere(dot), mat)
        node["contacts"][f"dot{k}"].set_transform(T)
        length = s * size[k]
        if length <= 0:
            continue
        # a shaft (meshcat's cylinder runs along its y axis) and a head, along the force
        T = np.eye(4)
        T[:3, :3] = _y_to(f[k] / size[k])
        T[:3, 3] = pk + 0.5 * length * f[k] / size[k]
        node["contacts"][f"shaft{k}"].set_object(mg.Cylinder(length, 0.4 * dot), mat)
        node["contacts"][f"shaft{k}"].set_transform(T)
        T[:3, 3] = pk + length * f[k] / size[k]
        node["contacts"][f"head{k}"].set_object(mg.Sphere(0.9 * dot), mat)
        node["contacts"][f"head{k}"].set_transform(T)


def _y_to(axis: np.ndarray) -> np.ndarray:
    """A rotation taking y to the unit ``axis``."""
    y = np.array([0.0, 1.0, 0.0])
    c = float(y @ axis)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    w = np.cross(y, axis)
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    return np.eye(3) + W + W @ W / (1.0 + c)
