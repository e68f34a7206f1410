"""A soft arm mounted on a rigid robot's flange, both drawn in one meshcat scene.

Frame bookkeeping: the rigid robot's world is the scene's world. The soft arm's ``S_0`` is put
at ``W_S0 = oMf[flange](q_rigid) @ mount`` (``mount`` is a fixed 4x4 offset, default identity:
``S_0`` = the flange frame, the arm growing along the flange's z axis). The arm's own
``arm.base`` is replaced by that placement, so the soft viewer's scene node gets the transform
``placement = W_S0 @ inv(arm.base)`` (see :attr:`ArmViewer.placement`); targets and logs given
to the soft viewer stay in the arm's own world frame.

Rigid robots come from example-robot-data's URDFs and meshes
(:func:`pcc_pin.model.robots.load_rigid_robot`). :meth:`HybridViewer.of` draws a
:class:`~pcc_pin.model.hybrid.HybridArm` built from one of them.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Sequence
from pathlib import Path

import meshcat
import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.robots import RIGID_ROBOTS, RigidSpec, load_rigid_robot, robot_data_share
from ..validation import as_transform, as_vector
from . import scene
from .arm_viewer import ArmViewer
from .logs import ArmLike

__all__ = ["RIGID_ROBOTS", "HybridViewer", "RigidSpec", "load_rigid_robot", "robot_data_share"]


class HybridViewer:
    """A rigid robot (pinocchio's MeshcatVisualizer) carrying a soft arm (:class:`ArmViewer`).

    Args:
        arm: the soft arm.
        robot_name: ``"ur5"`` or ``"panda"``, or a ``pin.RobotWrapper`` with visual models
            (e.g. ``HybridArm.from_robot``'s ``robot``; then ``flange_frame`` is required).
        q_rigid: the rigid robot's configuration (default: flange pointing down, or the
            wrapper's ``q0``).
        flange_frame: name of the rigid model's frame ``S_0`` is attached to (default per robot).
        mount: fixed 4x4 offset from the flange frame to ``S_0``.
        vis, open: as for :class:`ArmViewer`; other keyword arguments go to :class:`ArmViewer`.
    """

    def __init__(
        self,
        arm: ArmLike,
        robot_name: str | pin.RobotWrapper = "ur5",
        q_rigid: Sequence[float] | None = None,
        flange_frame: str | None = None,
        mount: np.ndarray | None = None,
        *,
        vis: meshcat.Visualizer | None = None,
        open: bool = False,
        **arm_viewer_options: object,
    ) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        if isinstance(robot_name, str):
            self.robot = load_rigid_robot(robot_name)
            spec = RIGID_ROBOTS[robot_name]
            default_flange, q_default = spec.flange, spec.q_default
        else:
            self.robot, default_flange = robot_name, flange_frame
            q_default = getattr(robot_name, "q0", np.zeros(robot_name.model.nq))
            robot_name = robot_name.model.name
        self.flange_frame = default_flange if flange_frame is None else flange_frame
        if self.flange_frame is None or not self.robot.model.existFrame(self.flange_frame):
            raise InputError(f"flange_frame {self.flange_frame!r} is not a frame of "
                             f"{robot_name}")
        self._flange_id = self.robot.model.getFrameId(self.flange_frame)
        self.mount = np.eye(4) if mount is None else as_transform(mount, "mount")
        self._owns_vis = vis is None
        self.vis = scene.start_visualizer() if vis is None else vis
        self.rigid_viz = MeshcatVisualizer(
            self.robot.model, self.robot.collision_model, self.robot.visual_model
        )
        with contextlib.redirect_stdout(io.StringIO()):  # pinocchio prints the URL too
            self.rigid_viz.initViewer(viewer=self.vis)
        self.rigid_viz.loadViewerModel(rootNodeName="rigid")
        self.soft = ArmViewer(arm, vis=self.vis, **arm_viewer_options)  # type: ignore[arg-type]
        scene.draw_grid(self.vis, 1.0)  # a rigid arm's reach, rather than the soft arm's
        self.q_rigid = np.array(q_default if q_rigid is None else q_rigid, dtype=float)
        self.set_rigid(self.q_rigid)
        if open:
            self.vis.open()

    @classmethod
    def of(cls, hybrid: object, *, vis: meshcat.Visualizer | None = None, open: bool = False,
           **arm_viewer_options: object) -> HybridViewer:
        """A viewer of a :class:`~pcc_pin.model.hybrid.HybridArm` built with
        ``HybridArm.from_robot`` (whose robot wrapper has the meshes); :meth:`show` draws its
        ``q = [q_rigid, q_soft]``."""
        robot = getattr(hybrid, "robot", None)
        if robot is None:
            raise InputError("HybridViewer.of needs a HybridArm built with "
                             "HybridArm.from_robot (its robot wrapper carries the meshes)")
        out = cls(hybrid.arm, robot, None, hybrid.flange, hybrid.mount,  # type: ignore[attr-defined]
                  vis=vis, open=open, **arm_viewer_options)
        out.hybrid = hybrid
        return out

    def show(self, q: object) -> None:
        """Draw a :class:`HybridArm` configuration ``[q_rigid, q_soft]`` (see :meth:`of`)."""
        q_rigid, q_soft = self.hybrid.split(q)  # type: ignore[attr-defined]
        self.set_rigid(q_rigid)
        self.soft.display(q_soft)

    def show_target(self, p: object, radius: float = 0.01, name: str = "target") -> None:
        """A sphere at the world point ``p`` [m] (the soft viewer's targets are in the arm's
        own frame, which moves with the flange)."""
        T = np.eye(4)
        T[:3, 3] = as_vector(p, 3, "p")
        self.vis[f"world/{name}"].set_object(meshcat.geometry.Sphere(float(radius)),
                                             scene.material(scene.TARGET_COLOR))
        self.vis[f"world/{name}"].set_transform(T)

    def show_path(self, points: object, name: str, color: object = None) -> None:
        """A polyline through the world points ``points`` (M, 3) [m] (e.g. the tip's or the
        flange's path over a run)."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
            raise InputError(f"points must have shape (M >= 2, 3) [m], got {pts.shape}")
        self.vis[f"world/{name}"].set_object(
            scene.polyline(pts, scene.DARK if color is None else color))

    @property
    def url(self) -> str:
        """URL of the live viewer page."""
        return self.vis.url()

    def flange_in_world(self) -> np.ndarray:
        """World 4x4 of the flange frame at the current rigid configuration."""
        return self.robot.data.oMf[self._flange_id].homogeneous.copy()

    def soft_base_world(self) -> np.ndarray:
        """World 4x4 of the soft arm's ``S_0``: ``oMf[flange] @ mount``."""
        return self.flange_in_world() @ self.mount

    def set_rigid(self, q_rigid: Sequence[float]) -> None:
        """Move the rigid robot to ``q_rigid`` and carry the soft arm along with its flange."""
        q = as_vector(q_rigid, self.robot.model.nq, "q_rigid")
        self.q_rigid = q
        pin.framesForwardKinematics(self.robot.model, self.robot.data, q)
        self.rigid_viz.display(q)
        base = np.asarray(self.soft.arm.base, dtype=float)
        self.soft.placement = self.soft_base_world() @ np.linalg.inv(base)

    def display(self, q: object, q_rigid: Sequence[float] | None = None) -> None:
        """Draw the soft arm at ``q`` (and first the rigid robot at ``q_rigid``, if given)."""
        if q_rigid is not None:
            self.set_rigid(q_rigid)
        self.soft.display(q)

    def frame_camera(self, azimuth: float = -120.0, elevation: float = 20.0) -> None:
        """Point the camera at the rigid robot and the displayed soft arm.

        The robot is represented by cubes of 0.1 m half-width around its joints: its link
        meshes reach that far beyond the joint origins."""
        joints = np.array([M.translation for M in self.robot.data.oMi])
        corners = 0.1 * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        pts = (joints[:, None, :] + corners[None]).reshape(-1, 3)
        self.soft.frame_camera(azimuth, elevation, extra_points=pts)

    def save_html(self, path: str | Path) -> Path:
        """Write the offline page (rigid meshes included, a few MB)."""
        return self.soft.save_html(path)

    def close(self) -> None:
        """Stop the meshcat server if this viewer started it."""
        if self._owns_vis:
            scene.stop_visualizer(self.vis)
            self._owns_vis = False
