"""The bodies of the other plants as balls for :func:`~.contact.ball_contacts`.

Every plant's surface is sampled as :class:`~.contact.Surface` samples the PCC tube: balls of
the body's radius ``r`` at most one radius apart along its axis, each moving rigidly with a
material point, so that the contact law, its Jacobians and the log are one
(:mod:`.contact`); only the balls' centres ``p`` and their Jacobians ``J_p = dp/dq`` differ:

* :class:`LinkContact`, :class:`~.discretized.DiscretizedArm`'s links: link ``l`` of segment
  ``i`` is a capsule of radius ``r`` about its axis (length ``l_i``), sampled by
  ``N = ceil(l_i / r)`` balls at ``z = l_i j / N`` (``j = 1 .. N``) on the axis of the link's
  last joint frame ``(R, o)`` (the first link's base point is fixed): ``p = o + z R e_z`` and,
  with Pinocchio's joint Jacobian ``[v_0; omega]`` of that joint (world axes, the velocity of
  the body point at the world origin), ``J_p = v_0 + omega x p``, i.e.
  ``J_p = J_v - [p]_x J_omega``.
* :class:`HybridContact`, the soft arm on a rigid robot (:class:`~pcc_pin.model.hybrid.HybridArm`):
  the arm's :class:`~.contact.Surface` in the frame ``F = (R_F, o_F)`` of ``S_0`` (flange times
  mount), ``p = o_F + R_F p_s(q_s)`` with the closed-form backbone point ``p_s``
  (:func:`~pcc_pin.model.backbone.backbone_points`); the soft columns ``R_F dp_s/dq_s``, the
  rigid ones those of the point carried by ``S_0``: ``J_v - [p - o_F]_x J_omega`` of ``S_0``'s
  frame Jacobian (``HybridArm.frame_jacobian(q, 0)``); the rigid robot's own collision
  objects are obstacles too, moving with its joints (:mod:`.robot_contact`).

A contact's ``segment`` and ``fraction`` are where its ball lies on the arm (for a link ball,
its arc length from ``S_{i-1}`` over ``L_i``). With ``self_contact``, the balls of
non-adjacent segments also touch each other (:mod:`.self_contact`, on the same centres and
Jacobians); the hard-contact modes take the balls' centres and Jacobians from here too
(:meth:`LinkContact.balls`, :meth:`HybridContact.centres`, :meth:`HybridContact.jacobians`).

:func:`stick_step` is the step ``PCCPlant`` and ``HybridPlant`` take where ROS2 would carry a
slide through stick in one step.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..errors import ParameterError
from ..model.backbone import backbone_points, backbone_positions
from ..model.hybrid import HybridArm
from .contact import ContactModel, Contacts, Surface, ball_contacts, checked_model
from .robot_contact import RobotGeometry
from .scene import Scene
from .self_contact import ball_pair_contacts, near_pairs, segment_pairs, tube_pairs

if TYPE_CHECKING:
    from .discretized import DiscretizedArm


def _skew_times(p: np.ndarray, J: np.ndarray) -> np.ndarray:
    """``[p_k]_x J_k`` (k, 3, m) of points ``p`` (k, 3) and ``J`` (k, 3, m)."""
    return np.cross(p[:, :, None], J, axis=1)


def stick_step(q: np.ndarray, v: np.ndarray, h: float, M: np.ndarray, R_q: np.ndarray,
               R_v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(q+, v+)`` of the linearly implicit Euler step of ``M qdd = f(q, qd)`` with
    ``R_q = -df/dq``, ``R_v = -df/dqd`` (friction's secant slope in them)::

        (M + h R_v + h^2 R_q) k = f - h R_q v,    v+ = v + h k,    q+ = q + h v+.

    Where a slide would reverse through stick in one step ROS2 overshoots (friction's slope
    jumps from ~0 to ``2 mu F_n / v_s``); this step does not: with the secant slope a slide
    slows by the factor ``1 - (mu F_n - f) / (mu F_n)`` at most."""
    k = scipy.linalg.lu_solve(scipy.linalg.lu_factor(M + h * R_v + h * h * R_q), f - h * (R_q @ v))
    vn = v + h * k
    return q + h * vn, vn


class LinkContact:
    """The links of a chain of rigid capsules (module docstring) against a :class:`Scene`.

    Args:
        joints: (N,) the Pinocchio joint carrying each link (its last joint).
        lengths: (N,) the links' lengths [m].
        segments: (N,) the segment (1-based) of each link; ``starts``: (N,) each link's arc
            length from its segment's base [m]; ``segment_lengths``: (n,) [m].
        radius: the capsules' radius ``r`` [m], > 0.
        scene: the obstacles; model: the contact's parameters.
        self_contact: the capsules of non-adjacent segments touch each other too
            (:mod:`.self_contact`).
    """

    def __init__(self, joints: np.ndarray, lengths: np.ndarray, segments: np.ndarray,
                 starts: np.ndarray, segment_lengths: np.ndarray, radius: float,
                 scene: Scene, model: ContactModel, self_contact: bool = False) -> None:
        if not radius > 0:
            raise ParameterError(f"contact needs links of radius > 0 [m], got {radius}")
        self.scene, self.model = scene, model
        self.joints = np.asarray(joints, dtype=int)
        self.lengths = np.asarray(lengths, dtype=float)
        self.radius = float(radius)
        link, z = [], []
        for j, l in enumerate(self.lengths):
            N = max(1, math.ceil(l / radius - 1e-9))
            link += [j] * N
            z += list(l * np.arange(1, N + 1) / N)
        self.link, self.offset = np.array(link), np.array(z)
        seg = np.asarray(segments, dtype=int)
        self._link_segment = seg
        self.segment = seg[self.link]
        self.fraction = np.minimum(1.0, (np.asarray(starts)[self.link] + self.offset)
                                   / np.asarray(segment_lengths)[self.segment - 1])
        self._pairs = segment_pairs(int(seg.max())) if self_contact else None
        self._ends = (np.array([np.flatnonzero(seg == i)[0] for i in range(1, seg.max() + 1)]),
                      np.array([np.flatnonzero(seg == i)[-1] for i in range(1, seg.max() + 1)]))
        self._reach = 0.5 * np.asarray(segment_lengths, dtype=float) + self.radius

    @classmethod
    def of_links(cls, arm: DiscretizedArm, scene: Scene, model: ContactModel | None,
                 self_contact: bool = False) -> LinkContact:
        """The links of ``arm`` (default model: ``ContactModel.for_weight`` of its weight
        and its links' radius)."""
        n, N = arm.n_segments, arm.links_per_segment
        last = (arm.z_joints if arm.twist_stiffness is not None else arm.y_joints).ravel() + 1
        weight = (float(np.linalg.norm(arm.gravity)) or 9.81) * float(arm.masses.sum())
        model = checked_model(scene, model, lambda: ContactModel.for_weight(weight, arm.radius))
        lengths = np.repeat(arm.link_lengths, N)
        return cls(last, lengths, np.repeat(np.arange(1, n + 1), N),
                   np.tile(np.arange(N), n) * lengths, arm.lengths, arm.radius, scene, model,
                   self_contact)

    def _axes(self, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
        """The links' axes ``R e_z`` and origins ``o`` (N, 3) in ``data``."""
        R = np.array([data.oMi[int(j)].rotation[:, 2] for j in self.joints])
        o = np.array([data.oMi[int(j)].translation for j in self.joints])
        return R, o

    def _near_scene(self, R: np.ndarray, o: np.ndarray, margin: float) -> np.ndarray:
        """(N,) bool: the links whose bounding ball (centre at mid-link, radius ``l / 2 +
        r``) comes within ``margin`` [m] of an obstacle."""
        mid = o + 0.5 * self.lengths[:, None] * R
        reach = 0.5 * self.lengths + self.radius + margin
        near = np.zeros(len(self.joints), dtype=bool)
        for ob in self.scene.obstacles:
            near |= ob.near(mid, reach)
        return near

    def _balls(self, model: pin.Model, data: pin.Data, R: np.ndarray, o: np.ndarray,
               links: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(rows, centre, J_p)`` of the balls on the ``links`` (N,) bool (module
        docstring)."""
        rows = np.flatnonzero(links[self.link])
        lk = self.link[rows]
        centre = o[lk] + self.offset[rows, None] * R[lk]
        J6 = {int(j): pin.getJointJacobian(model, data, int(self.joints[j]), pin.WORLD)
              for j in np.flatnonzero(links)}
        Jv = np.array([J6[int(j)][:3] for j in lk])
        Jw = np.array([J6[int(j)][3:] for j in lk])
        return rows, centre, Jv - _skew_times(centre, Jw)

    def balls(self, model: pin.Model, data: pin.Data, margin: float
              ) -> tuple[np.ndarray, ...] | None:
        """``(centre, J_p, radius, segment, fraction)`` of the balls on the links that may
        come within ``margin`` [m] of the scene (``data`` as :meth:`evaluate`), None if no
        link may."""
        R, o = self._axes(data)
        links = self._near_scene(R, o, margin)
        if not links.any():
            return None
        rows, centre, Jp = self._balls(model, data, R, o, links)
        return (centre, Jp, np.full(len(rows), self.radius), self.segment[rows],
                self.fraction[rows])

    def evaluate(self, model: pin.Model, data: pin.Data, v: np.ndarray) -> Contacts:
        """The contacts at the chain's state, ``data`` holding its forward kinematics and
        joint Jacobians (``computeJointJacobians``) at ``q``, ``v`` (nv,) its velocity; the
        broad phase first, on each link's bounding ball against the scene, on each
        segment's (centre midway between its ends, radius ``L / 2 + r``) against the
        others'."""
        R, o = self._axes(data)
        near = self._near_scene(R, o, 0.0)
        pairs = self._pairs
        if pairs is not None:
            first, last = self._ends
            centre = 0.5 * (o[first] + o[last] + self.lengths[last, None] * R[last])
            pairs = near_pairs(pairs, centre, self._reach, 0.0)
        own = pairs is not None and len(pairs) > 0
        links = near | (np.isin(self._link_segment, pairs) if own else False)
        if not links.any():
            return Contacts.none(model.nv)
        rows, centre, Jp = self._balls(model, data, R, o, links)
        radius = np.full(len(rows), self.radius)
        seg, frac = self.segment[rows], self.fraction[rows]
        on = near[self.link[rows]]
        out = ball_contacts(self.scene, self.model, centre[on], Jp[on], radius[on], seg[on],
                            frac[on], v) if on.any() else Contacts.none(model.nv)
        if own:
            out = out.join(ball_pair_contacts(self.model, centre, Jp, radius, seg, frac, v,
                                              pairs))
        return out


class HybridContact:
    """The soft arm of a :class:`HybridArm` (in ``theta_xy``) against a :class:`Scene`
    and the rigid robot's own geometry (module docstring).

    Args:
        hybrid: the model; scene: the obstacles; model: the contact's parameters (default
            ``ContactModel.for_arm(hybrid.arm)``).
        robot: the rigid robot's collision objects the arm touches (:mod:`.robot_contact`),
            or None.
        self_contact: the arm's tube touches itself too, between non-adjacent segments
            (:mod:`.self_contact`; the broad phase in the flange's frame, where the
            distances are the world's).
    """

    def __init__(self, hybrid: HybridArm, scene: Scene, model: ContactModel | None = None,
                 robot: RobotGeometry | None = None, self_contact: bool = False) -> None:
        self.hybrid, self.scene, self.robot = hybrid, scene, robot
        self.model = checked_model(scene, model, lambda: ContactModel.for_arm(hybrid.arm))
        self.surface = Surface.of(hybrid.arm)
        # the segment pairs that may touch (the broad phase of :mod:`.self_contact`), or None
        self._own = segment_pairs(hybrid.arm.n_segments) if self_contact else None
        self._last: tuple[np.ndarray, np.ndarray, Contacts] | None = None

    def evaluate(self, q: np.ndarray, v: np.ndarray) -> Contacts:
        """The contacts at ``(q, qd)`` (``[q_rigid, q_soft]``); the last state's kept: a
        plant's record at a step's end and its next step's first stage evaluate the same."""
        last = self._last
        if last is not None and np.array_equal(q, last[0]) and np.array_equal(v, last[1]):
            return last[2]
        out = self._evaluate(q, v)
        self._last = (np.array(q, dtype=float), np.array(v, dtype=float), out)
        return out

    def _evaluate(self, q: np.ndarray, v: np.ndarray) -> Contacts:
        hy, sf = self.hybrid, self.surface
        qr, qs = hy.split(q)
        flange, centre = self.centres(q)
        robot = None if self.robot is None else self.robot.scene()  # moved by flange_placement

        def near(scene: Scene | None) -> bool:
            return scene is not None and any(ob.near(centre, sf.radius).any()
                                             for ob in scene.obstacles)

        on_scene, on_robot = near(self.scene), near(robot)
        own = None if self._own is None else tube_pairs(hy.soft, qs, self._own, 0.0)
        if not (on_scene or on_robot or (own is not None and len(own))):
            return Contacts.none(hy.nq)
        J = self.jacobians(q, flange, centre)
        out = ball_contacts(self.scene, self.model, centre, J, sf.radius, sf.segment,
                            sf.fraction, v) if on_scene else Contacts.none(hy.nq)
        if on_robot:
            out = out.join(self.robot.contacts(robot, qr, centre, J, sf.radius,  # type: ignore
                                               sf.segment, sf.fraction, v, self.model,
                                               len(self.scene)))
        if own is not None and len(own):
            out = out.join(ball_pair_contacts(self.model, centre, J, sf.radius, sf.segment,
                                              sf.fraction, v, own))
        return out

    def centres(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F (4, 4), centre (k, 3) [m])``: the flange's placement and the
        :class:`Surface`'s ball centres at ``q`` (positions alone, for the broad phase)."""
        hy, sf = self.hybrid, self.surface
        qr, qs = hy.split(q)
        flange = hy.flange_placement(qr)
        return flange, backbone_positions(hy.soft, qs, sf.segment, sf.fraction) @ \
            flange[:3, :3].T + flange[:3, 3]

    def jacobians(self, q: np.ndarray, flange: np.ndarray, centre: np.ndarray) -> np.ndarray:
        """(k, 3, nq) the Jacobians of the balls at ``centre`` (module docstring), the
        flange at ``flange`` (4, 4) at ``q``."""
        hy, sf = self.hybrid, self.surface
        pts = backbone_points(hy.soft, hy.split(q)[1], sf.segment, sf.fraction)
        J = np.zeros((len(centre), 3, hy.nq))
        J[:, :, hy.soft_rows] = np.einsum("ab,kbm->kam", flange[:3, :3], pts.linear)
        J0 = hy.frame_jacobian(q, 0)[:, hy.rigid]  # S_0's [v; omega], rigid columns
        o0 = (flange @ hy.mount)[:3, 3]
        J[:, :, hy.rigid] = J0[:3] - _skew_times(centre - o0, np.broadcast_to(
            J0[3:], (len(centre), 3, hy.n_rigid)))
        return J
