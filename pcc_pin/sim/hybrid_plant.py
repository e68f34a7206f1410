"""A rigid robot carrying a soft arm as a plant: :class:`HybridPlant`, the coupled dynamics of
:class:`~pcc_pin.model.hybrid.HybridArm` stepped as :class:`~pcc_pin.sim.PCCPlant` steps the arm.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..errors import NonFiniteError, ParameterError
from ..model.hybrid import HybridArm
from ..model.loads import Wrenches
from ..validation import as_vector
from .contact import ContactModel, Contacts
from .contact_bodies import HybridContact, stick_step
from .contact_log import ContactRecord
from .forces import Value, frame_wrenches, loads_of
from .hard_contact import RigidContact
from .pcc_plant import MAX_STEP, ROS2_GAMMA, AdaptiveSteps
from .robot_contact import RobotGeometry
from .scene import Scene


class HybridPlant(AdaptiveSteps):
    """``B qdd + C qd + G = [tau_r; A tau_a - K q_s - D qd_s]`` of a :class:`HybridArm`, one
    two-stage Rosenbrock step (ROS2, ``PCCPlant``'s before its RA34PW2) per ``max_step``.

    With ``y = (q, v)``, ``y' = f(y) = (v, a(q, v))`` and the exact Jacobian
    ``[[0, I], [a_q, a_v]]`` (``HybridArm.forward_dynamics_derivatives``), a stage
    ``(I - g h J) k = r`` reduces to ``S k_v = r_v + g h a_q r_q``, ``k_q = r_q + g h k_v``
    with ``S = I - g h a_v - g^2 h^2 a_q`` (one LU for both stages); ``y+ = y + h (3/2 k1 +
    1/2 k2)``, ``k2`` from ``r = f(y + h k1) - 2 k1``. A step whose local error estimate (the
    embedded first-order solution's distance) exceeds
    :data:`~pcc_pin.sim.pcc_plant.STEP_TOLERANCE` is redone smaller (``AdaptiveSteps``). The
    soft coordinates are ``theta_xy`` (with ``delta_L`` if extensible) whatever the hybrid's.

    External loads (``tip_force``, ``wrenches``, :meth:`set_loads`; constants or functions of
    time, at the frames ``S_i``) enter through the model's own wrench terms
    (``HybridArm.forward_dynamics(..., wrenches=)`` and their exact derivatives), taken at
    each stage's time.

    Contact with a ``scene`` (the soft arm's tube, :class:`~.contact_bodies.HybridContact`):
    its generalised force ``Q(q, v)`` and Jacobians join the dynamics and their derivatives
    (``HybridArm.forward_dynamics_and_derivatives(..., force=)``: one factor of ``M`` for
    all); where a slide would reverse through stick in one step, the step is the linearly
    implicit Euler one, :func:`~.contact_bodies.stick_step` with ``M = I``, ``R_v = -a_v``,
    ``R_q = -a_q`` (as ``PCCPlant``: ROS2 overshoots there).

    Args:
        hybrid: the model.
        max_step: largest step [s].
        tip_force, wrenches: external loads (:meth:`set_loads`).
        scene: obstacles the soft arm touches; contact: their parameters (default
            ``ContactModel.for_arm(hybrid.arm)``).
        record_contacts: keep the contacts after every ``step`` in :attr:`contact_record`
            (a :class:`~pcc_pin.sim.contact_log.ContactRecord`), as ``PCCPlant`` does.
        robot_geometry: the rigid robot's collision objects the arm touches besides the
            scene (:class:`~.robot_contact.RobotGeometry`; those on the flange's body left
            out); default: with a scene, the ``collision_model`` of the hybrid's ``robot``
            (``HybridArm.from_robot``: example-robot-data's), if it has one; False: none.
        self_contact: the arm's tube touches itself too, between non-adjacent segments
            (:mod:`.self_contact`).
        hard_contact: the scene is rigid (``contact``'s friction coefficient, the rigid
            robot's geometry not touched): a step with a ball within one radius of it is
            the linearly implicit Euler step ``(M + h R_v + h^2 R_q) (v+ - v) = h (f - h
            R_q v) + J^T P`` (``M qdd = f``, ``M`` with the chart floor:
            ``HybridArm.residual_derivatives``) with the impulses ``P`` of Pinocchio's PGS on
            its Delassus matrix (:class:`~.hard_contact.RigidContact`, as
            ``HardContactPlant``); its :meth:`contacts` are the last step's.

    Attributes:
        q, v: the state ``[q_rigid, q_soft]``, ``[qd_rigid, qd_soft]``.
        tau: the inputs held, ``[tau_rigid (joint torques [N m]), tau_a]``.
    """

    def __init__(self, hybrid: HybridArm, max_step: float = MAX_STEP, *,
                 tip_force: Value = None, wrenches: Wrenches | None = None,
                 scene: Scene | None = None, contact: ContactModel | None = None,
                 record_contacts: bool = False,
                 robot_geometry: pin.GeometryModel | bool | None = None,
                 self_contact: bool = False, hard_contact: bool = False) -> None:
        if not 0 < max_step < math.inf:
            raise ParameterError(f"max_step must be a finite number > 0 [s], got {max_step}")
        if robot_geometry is True:
            raise ParameterError("robot_geometry must be a pin.GeometryModel, None (the "
                                 "hybrid robot's collision_model) or False (none), got True")
        self.hybrid = hybrid.with_coordinates("theta_xy")
        self.n_segments = hybrid.arm.n_segments
        self.max_step = float(max_step)
        self.set_loads(tip_force, wrenches)
        if self_contact and hard_contact:
            raise ParameterError("self_contact is compliant only: not with hard_contact")
        if robot_geometry is None and scene is not None and not hard_contact:
            robot_geometry = getattr(getattr(hybrid, "robot", None), "collision_model", None)
        robot = RobotGeometry(self.hybrid, robot_geometry) if isinstance(
            robot_geometry, pin.GeometryModel) and not hard_contact else None
        touchable = (scene is not None and len(scene)) or (robot is not None and len(robot)) \
            or self_contact
        self.contact = HybridContact(self.hybrid, Scene() if scene is None else scene, contact,
                                     robot, self_contact) if touchable else None
        self.rigid = RigidContact(scene, 0.0 if self.contact is None else  # checks the scene
                                  self.contact.model.friction,
                                  float(hybrid.arm.radii.max())) if hard_contact else None
        self._last = Contacts.none(self.hybrid.nq)  # the last rigid step's contacts
        self.contact_record = ContactRecord.of(self.contact) if record_contacts else None
        self.reset()

    def set_loads(self, tip_force: Value = None, wrenches: Wrenches | None = None) -> None:
        """Hold ``tip_force`` (3,) [N] at ``S_n`` and ``wrenches`` ``{i: (f [N], m [N m])}`` at
        ``S_i`` (world axes; each a constant or a function of time [s]) from now on."""
        self.loads = loads_of(self.n_segments, tip_force, wrenches)

    def reset(self, q_rigid: object = None) -> None:
        """Rigid joints at ``q_rigid`` (default: the hybrid's default pose or zeros), the arm
        straight, all at rest, no input held, ``time = 0``."""
        self.q = self.hybrid.configuration(q_rigid)
        self.v = np.zeros(self.hybrid.nq)
        self.tau = np.zeros(self.hybrid.nq)
        self._restart()

    def set_state(self, q: object, v: object) -> None:
        """The state, ``[q_rigid, q_soft (theta_xy)]`` and its rates (the next step is
        attempted whole again)."""
        self.q = as_vector(q, self.hybrid.nq, "q").copy()
        self.v = as_vector(v, self.hybrid.nq, "v").copy()
        self._h = math.inf

    def frames(self) -> list[np.ndarray]:
        """World 4x4 of ``S_0 .. S_n`` (``S_0`` on the flange)."""
        return self.hybrid.frames(self.q)

    def apply(self, tau: object) -> None:
        """Hold ``[tau_rigid, tau_a]`` (nq,)."""
        self.tau = as_vector(tau, self.hybrid.nq, "tau ([tau_rigid, tau_a])").copy()

    def energy(self) -> float:
        """Kinetic + gravity + elastic energy [J]."""
        h, c = self.hybrid, None if self.rigid is not None else self.contacts()
        contact = 0.0 if c is None else c.potential(self.contact.model)
        return h.kinetic_energy(self.q, self.v) + h.potential_energy(self.q) + contact

    def contacts(self) -> Contacts | None:
        """The contacts at the current state (None without a scene; rigid: the last
        step's)."""
        if self.rigid is not None:
            return self._last
        return None if self.contact is None else self.contact.evaluate(self.q, self.v)

    def _contact(self, q: np.ndarray, v: np.ndarray) -> Contacts | None:
        """The compliant contacts at ``(q, v)``, None without any (always with
        ``hard_contact``: a free step is free at both stages, as ``HardContactPlant``'s)."""
        c = None if self.contact is None or self.rigid is not None else \
            self.contact.evaluate(q, v)
        return c if c is not None and len(c) else None

    def _stage(self, lu: tuple, r_q: np.ndarray, r_v: np.ndarray, aq: np.ndarray, gh: float
               ) -> tuple[np.ndarray, np.ndarray]:
        k_v = scipy.linalg.lu_solve(lu, r_v + gh * (aq @ r_q))
        return r_q + gh * k_v, k_v

    def _try(self, q: np.ndarray, v: np.ndarray, h: float) -> tuple:
        hy = self.hybrid
        n = self.n_segments
        w0 = frame_wrenches(self.loads, n, self.time)
        c0 = self._contact(q, v)
        a0, aq, av, _ = hy.forward_dynamics_and_derivatives(
            q, v, self.tau, wrenches=w0, force=None if c0 is None else (c0.generalised, c0.dq,
                                                                         c0.dv))
        gh = ROS2_GAMMA * h
        S = np.eye(hy.nq) - gh * av - gh * gh * aq
        lu = scipy.linalg.lu_factor(S)
        k1q, k1v = self._stage(lu, v, a0, aq, gh)
        q1, v1 = q + h * k1q, v + h * k1v
        c1 = self._contact(q1, v1)
        a1 = hy.forward_dynamics(q1, v1, self.tau,
                                 wrenches=frame_wrenches(self.loads, n, self.time + h),
                                 force=None if c1 is None else c1.generalised)
        k2q, k2v = self._stage(lu, v1 - 2.0 * k1q, a1 - 2.0 * k1v, aq, gh)
        qn, vn = q + h * (1.5 * k1q + 0.5 * k2q), v + h * (1.5 * k1v + 0.5 * k2v)
        err = float(np.abs(0.5 * h * (k1q + k2q)).max())
        m = None if c0 is None else self.contact.model
        if m is not None and m.friction > 0 and c0.slip_reverses(v, vn, m.stiction_speed):
            qn, vn = stick_step(q, v, h, np.eye(hy.nq), -aq, -av, a0)
            err = 0.0
        return qn, vn, err if np.isfinite(qn).all() and np.isfinite(vn).all() else math.inf

    def _rigid(self, q: np.ndarray, v: np.ndarray, h: float) -> tuple | None:
        """``(q+, v+, 0)`` of the rigid step (``hard_contact``), None without a ball within
        the margin (the step is then the compliant one, here free)."""
        flange, centre = self.contact.centres(q)
        sf = self.contact.surface
        prox = self.rigid.candidates(centre, sf.radius)
        if prox is None:
            self._last = Contacts.none(self.hybrid.nq)
            return None
        # M = B + F (the chart floor) as the dynamics solve with, so the Delassus matrix too
        _, M, f, Rq, Rv, _ = self.hybrid.residual_derivatives(
            q, v, self.tau, wrenches=frame_wrenches(self.loads, self.n_segments, self.time))
        vn, self._last = self.rigid.step(M + h * Rv + h * h * Rq, f - h * (Rq @ v), v, h, prox,
                                         centre, self.contact.jacobians(q, flange, centre),
                                         sf.radius, sf.segment, sf.fraction)
        return q + h * vn, vn, 0.0 if np.isfinite(vn).all() else math.inf

    def _attempt(self, q: np.ndarray, v: np.ndarray, h: float
                 ) -> tuple[np.ndarray, np.ndarray, float, float]:
        try:
            out = None if self.rigid is None else self._rigid(q, v, h)
            q1, v1, err = self._try(q, v, h) if out is None else out
        except (NonFiniteError, np.linalg.LinAlgError, ValueError):
            return q, v, math.inf, math.nan
        soft = q1[self.hybrid.soft_rows]
        bend = (float(np.linalg.norm(self.hybrid.arm.layout.pairs(soft), axis=-1).max())
                if np.isfinite(soft).all() else math.nan)
        return q1, v1, err, bend
