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
FORCE_COLOR: sc.RGB = (0.95, 0.45, 0.0)


def draw_scene(node: meshcat.Visualizer, scene: Scene, *, plane_size: float = 1.5,
               flat: bool = False) -> None:
    """Draw the obstacles of ``scene`` under ``node["obstacles"]`` (module docstring)."""
    mat = sc.material(OBSTACLE_COLOR, flat=flat)
    for k, o in enumerate(scene.obstacles):
        T = np.array(o.placement)
        if o.kind == "plane":
            geom = mg.Box([plane_size, plane_size, 0.01])
            T = T @ np.diag([1.0, 1.0, 1.0, 1.0])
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
    tips = p + s * f
    node["contacts"]["arrows"].set_object(sc.line_segments(
        np.stack([p, tips], axis=1).reshape(-1, 3), FORCE_COLOR))
    for k, pk in enumerate(p):
        T = np.eye(4)
        T[:3, 3] = pk
        node["contacts"][f"dot{k}"].set_object(mg.Sphere(dot), sc.material(FORCE_COLOR))
        node["contacts"][f"dot{k}"].set_transform(T)
        T = np.eye(4)
        T[:3, 3] = tips[k]
        node["contacts"][f"head{k}"].set_object(mg.Sphere(0.6 * dot), sc.material(FORCE_COLOR))
        node["contacts"][f"head{k}"].set_transform(T)
