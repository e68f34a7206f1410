"""The rigid robot's own collision geometry as obstacles for the soft arm of a
:class:`~pcc_pin.model.hybrid.HybridArm` (:class:`RobotGeometry`).

Each collision object of the robot (a ``pin.GeometryModel``: example-robot-data's
``collision_model``, kept by ``HybridArm.from_robot`` as ``robot``) is a shape fixed in its
joint's frame, at ``oMi(q_r) @ placement`` in the world: a primitive as it is, a mesh by its
convex hull (where coal's signed distance is defined, as :func:`~.scene.mesh`). The objects on
the joint that carries the flange are left out: the arm is mounted on that body, its first
balls inside the hand's hull.

A ball of the arm (centre ``p``, its Jacobian ``J_p``, :class:`~.contact_bodies.HybridContact`)
overlapping object ``g`` (joint ``j``) by ``delta``, with the unit normal ``n`` out of it and the
nearest point ``x`` on it, takes the contact law with the Jacobian of the gap, ``J_p - J_x``:
``J_x = J_v - [x]_x J_omega`` of joint ``j``'s Jacobian ``[v_0; omega]`` (world axes, the velocity
of the body point at the world origin), in the rigid columns. So ``Q = (J_p - J_x)^T f``: the
force ``f`` on the arm at its ball and ``-f`` on the link at ``x``, and the approach speed
``-n . (J_p - J_x) qd`` is the ball's relative to the moving link. The objects' index in the
contacts is ``len(scene) + g`` (``g`` among the objects kept).
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from ..model.hybrid import HybridArm
from .contact import ContactModel, Contacts, overlap_contacts
from .scene import Obstacle, Scene

_KINDS = {coal.Box: "box", coal.Sphere: "sphere", coal.Cylinder: "cylinder",
          coal.Capsule: "capsule"}


class RobotGeometry:
    """The collision objects of ``geometry`` on ``hybrid``'s rigid joints (module docstring).

    Attributes:
        joints: (G,) the joint of each object kept; names: their names.
    """

    def __init__(self, hybrid: HybridArm, geometry: pin.GeometryModel) -> None:
        self.hybrid = hybrid
        rm = hybrid.rigid_model
        carrier = rm.frames[rm.getFrameId(hybrid.flange)].parentJoint
        self.joints, self.names, self._local, parts = [], [], [], []
        for g in geometry.geometryObjects:
            if g.parentJoint == carrier or g.parentJoint >= rm.njoints:
                continue
            shape = g.geometry
            if isinstance(shape, coal.BVHModelBase):
                shape.buildConvexHull(True, "Qt")
                shape, kind = shape.convex, "mesh"
            else:
                kind = _KINDS.get(type(shape), "mesh")
            self.joints.append(int(g.parentJoint))
            self.names.append(g.name)
            self._local.append(g.placement.homogeneous.copy())
            parts.append(Obstacle(kind, (), self._local[-1].copy(), shape, g.name))
        self.joints = np.array(self.joints, dtype=int)
        self._scene = Scene(parts)  # one, re-placed by scene(): its shapes and boxes kept

    def __len__(self) -> int:
        return len(self.joints)

    def scene(self) -> Scene:
        """The objects where the rigid robot is now: ``hybrid.rigid_data``'s joint placements
        (``HybridArm.flange_placement`` of the state computed them). One scene, re-placed on
        every call: it holds the latest placement only."""
        oMi = self.hybrid.rigid_data.oMi
        for ob, j, T in zip(self._scene.obstacles, self.joints, self._local):
            ob.place(oMi[int(j)].homogeneous @ T)
        return self._scene

    def contacts(self, now: Scene, q_rigid: np.ndarray, centre: np.ndarray, linear: np.ndarray,
                 radius: np.ndarray, segment: np.ndarray, fraction: np.ndarray, v: np.ndarray,
                 model: ContactModel, first: int) -> Contacts:
        """The contacts of the arm's balls (``centre`` (k, 3), their Jacobians ``linear``
        (k, 3, nq), ``radius``, ``segment``, ``fraction`` (k,)) with the objects placed as
        ``now`` (:meth:`scene`) at ``q_rigid``, velocities ``v`` (nq,); objects numbered from
        ``first``."""
        hy = self.hybrid
        prox = now.query(centre, radius, 0.0)
        hit = prox.distance < 0.0
        if not hit.any():
            return Contacts.none(hy.nq)
        k, part, x = prox.sphere[hit], prox.obstacle[hit], prox.point[hit]
        pin.computeJointJacobians(hy.rigid_model, hy.rigid_data, q_rigid)
        gap = np.array(linear[k])
        for row, (g, xr) in enumerate(zip(part, x)):
            j = int(self.joints[g])
            if j == 0:  # on the universe: fixed
                continue
            J6 = pin.getJointJacobian(hy.rigid_model, hy.rigid_data, j, pin.WORLD)
            gap[row, :, hy.rigid] -= J6[:3] - np.cross(xr[:, None], J6[3:], axis=0)
        return overlap_contacts(model, prox.normal[hit], -prox.distance[hit], centre[k], gap,
                                radius[k], first + part, segment[k], fraction[k], v)
