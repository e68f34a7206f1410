"""Browser viewer of a PCC soft arm on meshcat: smooth tubes, frames, augmented robot, target.

Scene layout under ``/<root>`` (default ``/soft_arm``), whose transform is
:attr:`ArmViewer.placement` (identity unless the arm is mounted on something, see
:mod:`pcc_pin.viewer.hybrid`)::

    arm/tube/seg{i}           one smooth tube mesh per segment (i = 1..n)
    arm/stripes/seg{i}        chamber stripes (optional)
    arm/tendons/t{j}          tendon lines (optional, ``tendons``)
    arm/frames/S{i}           triads of S_0..S_n
    arm/augmented/...         joints, links and point masses of the augmented rigid robot
    target, trail             tip target sphere, recent tip positions
    replay/...                the animated stand-ins used by :meth:`ArmViewer.animate`

All positions handed to the viewer (``q``'s frames, targets, logs) are in the arm's world frame
(the frame ``arm.base`` is expressed in); :meth:`tube_vertices` returns scene coordinates,
i.e. ``placement @ arm-world``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from pathlib import Path

import meshcat
import meshcat.animation
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.backbone import backbone_points
from ..model.tendons import TendonLayout
from ..validation import as_transform, as_vector, per_segment
from . import scene
from .html import save_static_html
from .logs import ArmLike
from .tendons import draw_tendons
from .tube import Mesh, merge, stripe_mesh, tube_mesh


def _y_to(axis: np.ndarray) -> np.ndarray:
    """4x4 rotation taking +y (three.js cylinders' axis) to the unit vector ``axis``."""
    y = np.array([0.0, 1.0, 0.0])
    v = np.cross(y, axis)
    c = float(np.dot(y, axis))
    T = np.eye(4)
    if np.linalg.norm(v) < 1e-12:
        T[:3, :3] = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
        return T
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    T[:3, :3] = np.eye(3) + K + K @ K / (1.0 + c)
    return T


def _segment_frames(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Two frames (2, 4, 4) at ``a`` and ``b`` whose z axis points from ``a`` to ``b``."""
    z = (b - a) / np.linalg.norm(b - a)
    # Rx(-pi/2) takes z to y, then _y_to takes y to the link direction
    R = _y_to(z)[:3, :3] @ np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    F = np.array([np.eye(4), np.eye(4)])
    F[:, :3, :3] = R
    F[0, :3, 3], F[1, :3, 3] = a, b
    return F


def _joint_shape(jmodel: object) -> tuple[str, np.ndarray]:
    """(``"R"``, ``"P"`` or ``"S"`` (spherical / other), unit axis in the joint frame)."""
    name = jmodel.shortname().removeprefix("JointModel")
    if name.startswith(("Spherical", "FreeFlyer", "Planar", "Composite")):
        return "S", np.array([0.0, 0.0, 1.0])
    kind = "P" if name.startswith("P") else "R"
    axis = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0)}.get(name[-1:], (0.0, 0.0, 1.0))
    return kind, np.array(axis)


class ArmViewer:
    """Draw a soft arm (``pcc_pin.SoftArm`` or anything with its attributes) in meshcat.

    Args:
        arm: the arm (``n_segments, nq, lengths, base, coordinates, chart, frames(q)``;
            ``model`` and ``augmented_configuration(q)`` when ``show_augmented``).
        radius: tube radius [m], one number or one per segment.
        colors: one RGB triple in [0, 1] (or ``0xRRGGBB``) per segment; default a palette of
            saturated, well separated hues.
        open: open the viewer page in the default web browser.
        vis: an existing ``meshcat.Visualizer`` to draw into (else a local server is started;
            :meth:`close` stops only a server this viewer started).
        show_frames: draw the segment frames ``S_0..S_n`` as triads.
        show_augmented: draw the augmented rigid robot (the tubes then default to translucent).
        chamber_stripes: dark strips along each tube at the chamber angles 0/90/180/270 deg
            (material lines: on twisting arms they turn by ``u psi_i`` along segment ``i``).
        tendons: a :class:`~pcc_pin.model.tendons.TendonLayout` to draw as lines along its
            routing (:mod:`pcc_pin.viewer.tendons`); draw the tubes translucent to see them.
        n_stations: rings per segment along the arc; n_sides: vertices per ring.
        tube_opacity: tube opacity in (0, 1]; default 1, or 0.35 with ``show_augmented``.
        flat: unlit materials (exact colours on screen) instead of Phong shading.
        root: meshcat path of the arm's scene node.
        style_scene: light background, no world axes.
    """

    def __init__(
        self,
        arm: ArmLike,
        radius: float | Sequence[float] = 0.01,
        colors: Sequence[object] | None = None,
        open: bool = False,
        vis: meshcat.Visualizer | None = None,
        show_frames: bool = True,
        show_augmented: bool = False,
        chamber_stripes: bool = False,
        *,
        n_stations: int = 33,
        n_sides: int = 24,
        tube_opacity: float | None = None,
        flat: bool = False,
        trail_length: int = 300,
        root: str = "soft_arm",
        style_scene: bool = True,
        tendons: TendonLayout | None = None,
    ) -> None:
        self.arm = arm
        self.tendons = tendons
        self.n_segments = int(arm.n_segments)
        self.radii = per_segment(radius, self.n_segments, "radius", positive=True)
        self.colors = scene.parse_colors(colors, self.n_segments)
        if int(n_stations) < 2 or int(n_sides) < 3:
            raise InputError(
                f"n_stations must be >= 2 and n_sides >= 3, got {n_stations}, {n_sides}"
            )
        self.n_stations, self.n_sides = int(n_stations), int(n_sides)
        opacity = (0.35 if show_augmented else 1.0) if tube_opacity is None else float(tube_opacity)
        if not 0.0 < opacity <= 1.0:
            raise InputError(f"tube_opacity must be in (0, 1], got {tube_opacity}")
        self.tube_opacity = opacity
        self.show_frames = bool(show_frames)
        self.show_augmented = bool(show_augmented)
        self.chamber_stripes = bool(chamber_stripes)
        self.flat = bool(flat)
        self._owns_vis = vis is None
        self.vis = scene.start_visualizer() if vis is None else vis
        self.root = self.vis[root]
        self._placement = np.eye(4)
        self._trail: deque[np.ndarray] = deque(maxlen=max(2, int(trail_length)))
        self._vertices: list[np.ndarray | None] = [None] * self.n_segments
        self._meshes: list[Mesh | None] = [None] * self.n_segments
        self._q: np.ndarray | None = None
        self._target: np.ndarray | None = None
        self._animated = False
        self._static_objects_sent = False
        self._camera_set = False  # the first display frames the arm unless the camera was set
        self._pin_data = None
        self._xy_arm = None  # the arm in theta_xy, for segment_stations
        self.last_animation_bytes = 0  # estimated size of the last replay in the page
        self.last_keyframes = 0
        if show_augmented:
            self._pin_data = arm.model.createData()
        if style_scene:
            scene.set_background(self.vis)
            reach = float(np.sum(self.arm.lengths))
            scene.draw_grid(self.vis, reach + abs(float(np.asarray(arm.base)[2, 3])))
        if open:
            self.vis.open()

    # ------------------------------------------------------------------ bookkeeping
    @property
    def url(self) -> str:
        """URL of the live viewer page."""
        return self.vis.url()

    @property
    def placement(self) -> np.ndarray:
        """4x4 transform from the arm's world frame to the meshcat scene (default identity)."""
        return self._placement.copy()

    @placement.setter
    def placement(self, T: np.ndarray) -> None:
        self._placement = as_transform(T, "placement")
        self.root.set_transform(self._placement)

    def base_in_scene(self) -> np.ndarray:
        """World (scene) transform of ``S_0``: ``placement @ arm.base``."""
        return self._placement @ np.asarray(self.arm.base, dtype=float)

    def tube_vertices(self, i: int) -> np.ndarray:
        """Vertices (V, 3) [m] of segment ``i``'s tube (0-based) as last displayed, scene frame."""
        if not 0 <= int(i) < self.n_segments:
            raise InputError(f"segment index i must be in [0, {self.n_segments}), got {i}")
        v = self._vertices[int(i)]
        if v is None:
            raise InputError("no configuration displayed yet: call display(q) first")
        R, p = self._placement[:3, :3], self._placement[:3, 3]
        return v @ R.T + p

    def tube_mesh(self, i: int) -> Mesh:
        """Segment ``i``'s tube mesh (0-based) as last displayed, in the scene frame."""
        self.tube_vertices(i)
        return self._meshes[int(i)].transformed(self._placement)  # type: ignore[union-attr]

    def check_q(self, q: object, name: str = "q") -> np.ndarray:
        """``q`` as a finite vector of the arm's ``nq``; raises ShapeError / NonFiniteError."""
        return as_vector(q, int(self.arm.nq), name)

    # ------------------------------------------------------------------ geometry
    def segment_stations(self, q: np.ndarray, fractions: np.ndarray) -> list[np.ndarray]:
        """Per segment, the frames (N, 4, 4) at arc ``fractions`` in the arm's world frame.

        They are the backbone's material frames (:func:`~pcc_pin.model.backbone.
        backbone_points`): the sub-arc's exact transform, turned by ``u psi_i`` about the
        tangent on twisting arms, so a fixed angle of the cross-section (a chamber stripe,
        a tendon hole) follows one material line of the tube as it twists.
        """
        fractions = np.asarray(fractions, dtype=float)
        n, k = self.n_segments, fractions.size
        if self._xy_arm is None:  # in theta_xy: no chart chain rule on the unused Jacobians
            self._xy_arm = self.arm.with_coordinates("theta_xy")  # type: ignore[attr-defined]
        x = self.arm.chart.to_curvature(self.check_q(q))
        pts = backbone_points(self._xy_arm, x, np.repeat(np.arange(1, n + 1), k),
                              np.tile(fractions, n))
        F = np.zeros((n * k, 4, 4))
        F[:, :3, :3], F[:, :3, 3], F[:, 3, 3] = pts.rotation, pts.position, 1.0
        return list(F.reshape(n, k, 4, 4))

    def triad_scale(self) -> float:
        """Length [m] of the drawn frame axes: a third of the shortest segment."""
        return float(np.min(self.arm.lengths)) / 3.0

    def _send_static_objects(self) -> None:
        """Objects whose geometry never changes (triads, joint shapes, masses): sent once."""
        if self._static_objects_sent:
            return
        self._static_objects_sent = True
        arm_node = self.root["arm"]
        if self.show_frames:
            for k in range(self.n_segments + 1):
                arm_node[f"frames/S{k}"].set_object(mg.triad(self.triad_scale()))
        if self.show_augmented:
            r = float(np.min(self.radii))
            model = self.arm.model
            for jid in range(1, model.njoints):
                kind, axis = _joint_shape(model.joints[jid])
                node = arm_node[f"augmented/joints/{model.names[jid]}/shape"]
                if kind == "R":
                    node.set_object(
                        mg.Cylinder(1.2 * r, 0.28 * r), scene.material((0.25, 0.25, 0.25))
                    )
                elif kind == "P":
                    node.set_object(
                        mg.Box([0.5 * r, 1.4 * r, 0.5 * r]), scene.material((0.45, 0.45, 0.45))
                    )
                else:
                    node.set_object(mg.Sphere(0.35 * r), scene.material((0.25, 0.25, 0.25)))
                node.set_transform(_y_to(axis))
            for k in range(len(self.mass_bodies())):
                arm_node[f"augmented/masses/m{k + 1}"].set_object(
                    mg.Sphere(0.55 * r), scene.material((0.05, 0.05, 0.05))
                )

    # ------------------------------------------------------------------ drawing
    def display(self, q: object) -> None:
        """Draw the arm at configuration ``q`` (shape ``(nq,)``, the arm's coordinates).

        Each segment becomes one tube mesh around its arc, built from the exact sub-arc frames
        at ``n_stations`` arc fractions. The first display frames the camera on the arm
        (unless :meth:`set_camera` or :meth:`frame_camera` was called before).
        """
        q = self.check_q(q)
        if self._animated:
            self._stop_replay()
        self._send_static_objects()
        fractions = np.linspace(0.0, 1.0, self.n_stations)
        stations = self.segment_stations(q, fractions)
        for i, fr in enumerate(stations):
            mesh = tube_mesh(fr, float(self.radii[i]), self.n_sides)
            self._meshes[i], self._vertices[i] = mesh, mesh.vertices
            mat = scene.material(
                self.colors[i],
                self.tube_opacity,
                flat=self.flat,
                depth_write=self.tube_opacity == 1.0,
            )
            self.root[f"arm/tube/seg{i + 1}"].set_object(scene.NormalMeshGeometry(mesh), mat)
            if self.chamber_stripes:
                stripes = stripe_mesh(fr, float(self.radii[i]))
                self.root[f"arm/stripes/seg{i + 1}"].set_object(
                    scene.NormalMeshGeometry(stripes), scene.material(scene.DARK, flat=True)
                )
        if self.tendons is not None:
            draw_tendons(self.root, self, self.tendons, q, self.colors, self.n_stations)
        if not self._camera_set:
            self.frame_camera()
        frames = self.arm.frames(q)
        if self.show_frames:
            for k, T in enumerate(frames):
                self.root[f"arm/frames/S{k}"].set_transform(np.asarray(T, dtype=float))
        if self.show_augmented:
            self._display_augmented(q)
        self._trail.append(np.asarray(frames[-1], dtype=float)[:3, 3].copy())
        if len(self._trail) >= 2:
            self.root["trail"].set_object(scene.polyline(np.array(self._trail), scene.DARK))
        self._q = q

    def augmented_placements(self, q: np.ndarray) -> list[np.ndarray]:
        """World 4x4 placements ``oMi`` of the augmented model's joints 1.. at ``q``."""
        model, data = self.arm.model, self._pin_data
        if data is None:
            data = self._pin_data = model.createData()
        pin.forwardKinematics(
            model, data, np.asarray(self.arm.augmented_configuration(q), dtype=float)
        )
        return [data.oMi[j].homogeneous.copy() for j in range(1, model.njoints)]

    def mass_bodies(self) -> list[tuple[int, np.ndarray]]:
        """(joint index into :meth:`augmented_placements`, centre of mass in that joint's
        frame [m]) of every body of the augmented model that carries mass: the segments'
        point masses (on ``seg{i}_j5``'s body, at its origin, in Table I's chain)."""
        model = self.arm.model
        return [
            (j - 1, np.array(model.inertias[j].lever))
            for j in range(1, model.njoints)
            if model.inertias[j].mass > 0.0
        ]

    def mass_placements(self, oMi: list[np.ndarray]) -> list[np.ndarray]:
        """World 4x4 (translation only) of every point mass, from joint placements ``oMi``."""
        out = []
        for j, c in self.mass_bodies():
            T = np.eye(4)
            T[:3, 3] = oMi[j][:3, :3] @ c + oMi[j][:3, 3]
            out.append(T)
        return out

    def _display_augmented(self, q: np.ndarray) -> None:
        model = self.arm.model
        oMi = self.augmented_placements(q)
        for jid, T in enumerate(oMi, start=1):
            self.root[f"arm/augmented/joints/{model.names[jid]}"].set_transform(T)
        for k, T in enumerate(self.mass_placements(oMi)):
            self.root[f"arm/augmented/masses/m{k + 1}"].set_transform(T)
        links = []
        r = 0.12 * float(np.min(self.radii))
        for jid in range(2, model.njoints):
            a, b = oMi[model.parents[jid] - 1][:3, 3], oMi[jid - 1][:3, 3]
            if model.parents[jid] > 0 and np.linalg.norm(b - a) > 1e-9:
                links.append(tube_mesh(_segment_frames(a, b), r, 8, caps=False))
        if links:
            # one mesh for all links: their lengths change with q, so it is rebuilt each time
            self.root["arm/augmented/links"].set_object(
                scene.NormalMeshGeometry(merge(links)), scene.material((0.1, 0.1, 0.1))
            )

    def display_target(self, p: object, radius: float | None = None) -> None:
        """Draw the tip target ``p`` (3,) [m, arm's world frame] as a sphere."""
        p = as_vector(p, 3, "p")
        r = 0.8 * float(np.min(self.radii)) if radius is None else float(radius)
        if self._target is None:
            self.root["target"].set_object(
                mg.Sphere(r), scene.material(scene.TARGET_COLOR, flat=self.flat)
            )
        T = np.eye(4)
        T[:3, 3] = p
        self.root["target"].set_transform(T)
        self._target = p

    def set_camera(self, eye: Sequence[float], target: Sequence[float]) -> None:
        """Look from ``eye`` at ``target`` (scene frame, [m])."""
        scene.set_camera(self.vis, as_vector(eye, 3, "eye"), as_vector(target, 3, "target"))
        self._camera_set = True

    def frame_camera(
        self, azimuth: float = 35.0, elevation: float = 20.0, extra_points: np.ndarray | None = None
    ) -> None:
        """Point the camera at the displayed tubes (and ``extra_points`` (M, 3), scene frame)
        from ``azimuth``/``elevation`` [deg]."""
        pts = [
            self.tube_vertices(i) for i in range(self.n_segments) if self._vertices[i] is not None
        ]
        if extra_points is not None:
            pts.append(np.asarray(extra_points, dtype=float).reshape(-1, 3))
        if self._target is not None:
            pts.append((self._placement[:3, :3] @ self._target + self._placement[:3, 3])[None])
        if not pts:
            raise InputError("no configuration displayed yet: call display(q) first")
        eye, target = scene.auto_camera(np.concatenate(pts), azimuth, elevation)
        scene.set_camera(self.vis, eye, target)
        self._camera_set = True

    # ------------------------------------------------------------------ replay
    def animate(
        self,
        log: object,
        fps: float = 30.0,
        speed: float = 1.0,
        *,
        pieces_per_segment: int = 12,
        max_html_mb: float = 15.0,
        loop: bool = False,
        show_desired: bool = True,
        contacts: dict[str, np.ndarray] | None = None,
    ) -> None:
        """Replay a closed-loop log (or an ``.npz`` path) with meshcat's animation controls.

        ``fps`` is the highest keyframe rate taken from the log [1/s] (lowered so the saved page
        stays under ``max_html_mb``); ``speed`` scales playback (2 = twice real time). The
        viewer interpolates between keyframes (lerp/slerp), so playback stays smooth. See
        :mod:`pcc_pin.viewer.replay` for how the deforming tubes are drawn; ``contacts``, a
        contact record of the run, adds its obstacles and force arrows.
        """
        from .replay import build_replay  # local: replay imports this module's types

        build_replay(self, log, fps=fps, speed=speed, pieces_per_segment=pieces_per_segment,
                     max_html_mb=max_html_mb, loop=loop, show_desired=show_desired,
                     contacts=contacts)
        self._animated = True

    def _stop_replay(self) -> None:
        """Back from a replay to static display: drop the animation, show the static nodes."""
        self.vis.set_animation(meshcat.animation.Animation(), play=False)
        self.root["replay"].delete()
        for node in ("arm/tube", "arm/stripes", "arm/augmented/links", "trail"):
            self.root[node].set_property("visible", True)
        self._animated = False

    # ------------------------------------------------------------------ output
    def static_html(self) -> str:
        """The whole scene (and animation) as one self-contained HTML page."""
        return self.vis.static_html()

    def save_html(self, path: str | Path) -> Path:
        """Write the replay page to ``path``: it opens from disk, no server, no network."""
        return save_static_html(self.vis, path)

    def close(self) -> None:
        """Stop the meshcat server if this viewer started it."""
        if self._owns_vis:
            scene.stop_visualizer(self.vis)
            self._owns_vis = False

    def __enter__(self) -> ArmViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
