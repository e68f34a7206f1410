"""The "real" soft arm of Sec. VI: each segment a chain of rigid links on x-y joint pairs.

Katzschmann et al. (2019) test their PCC controller against a finer model of the arm: every
segment is split into ``links_per_segment`` rigid links of equal length, consecutive links
joined by two revolute joints with a spring and a damper each. Read literally (a twist joint
then one bending joint) such an arm cannot bend about x when straight, so (``docs/model.md``)
each link here starts with a joint about its local x axis, then one about its local y axis.

Model (all SI units)
--------------------
Segment ``i`` (length ``L_i`` [m], mass ``mu_i`` [kg]) has ``N = links_per_segment`` links of
length ``l_i = L_i / N`` and mass ``m_i = mu_i / N``, each a uniform solid cylinder of radius
``r`` along its local z axis: centre of mass at ``l_i / 2`` on z, inertia about it
``Ixx = Iyy = m (3 r^2 + l^2) / 12``, ``Izz = m r^2 / 2``. Link ``k``'s x joint sits at the end
of link ``k - 1`` (``Tz(l)`` in that link's frame), or at ``S_0`` for the very first link; its
y joint sits at the same place. ``S_i`` is the distal end of segment ``i``'s last link.

Every joint of segment ``i`` has a linear spring ``k_i`` [N m/rad] with zero rest angle and a
damper ``beta_i`` [N m s/rad]:

    M(q) qdd + n(q, qd) = tau_m(q) - K q - D qd,     K = diag(k), D = diag(beta),

with ``n`` the Coriolis, centrifugal and gravity terms. The segment moment ``m_i`` (x, y in
``S_{i-1}``) acts as ``+m_i`` on the last link of segment ``i`` and ``-m_i`` on the link before
its first (the fixed base for segment 1). A pure moment ``m`` on a body of a serial chain does
the virtual work ``m . omega_body = sum_j (a_j . m) qd_j`` over the joints ``j`` upstream of the
body (``a_j`` the joint axis in the world), so the pair of opposite moments contributes only on
the joints of segment ``i`` themselves:

    tau_m[j] = a_j(q) . R_{S_{i-1}}(q) [tx_i, ty_i, 0]      for every joint j of segment i,

which equals ``Jw_last^T m_w - Jw_prev^T m_w`` with the angular frame Jacobians (tested).

Twist (``twist_stiffness``): each link gets a third joint about its own axis (local z), after
its x and y joints (:mod:`.links`, which says why and what it loads).

Integration
-----------
The springs and dampers are stiff against the tiny link inertias (``~2e-5 kg m^2``, damping
3 N m s/rad: rates ``~1e5 /s``), so explicit schemes need microsecond steps. ``step`` uses
linearly-implicit Euler with the spring and damper forces taken at the *new* state,
``-K q+ - D v+`` with ``q+ = q + h v+``, everything else (moments, Coriolis, gravity) at the
old one:

    M(q) (v+ - v) / h = tau_m(q) - n(q, v) - K (q + h v+) - D v+
    <=>  (M(q) + h D + h^2 K) a = tau_m(q) - n(q, v) - K q - (D + h K) v,
    v+ = v + h a,   q+ = q + h v+.

The matrix ``M + h D + h^2 K`` is ``M`` plus a diagonal, i.e. a mass matrix with "armature"
``h D + h^2 K``; Pinocchio's articulated-body algorithm solves such a system in O(n) without
forming it, so one ``aba`` call on a copy of the model carrying that armature performs the
whole solve (equal to a Cholesky solve of the dense system to round-off; tested); around it,
the right-hand side with the moment torques and the update are compiled
(``pcc_pin.model.kernels.links``: a step is ~1.2x its bare Pinocchio calls). The scheme
is unconditionally stable for the linear spring-damper part, L-stable on stiff modes, and
dissipates the energy of a mode of frequency ``w`` at the relative rate ``~h w^2`` per unit
time: it does not conserve energy. ``scheme="symplectic"`` keeps the damper implicit but
takes the spring at the old state (``(M + h D) a = tau_m - n - K q - D v``): with zero damping
this is (velocity-form) symplectic Euler, whose energy error is O(h) (about 1 % of the energy
above rest per second at h = 0.1 ms for the default arm, halving with h), but it is stable
only for ``h < 2 / w_max`` (about 0.9 ms undamped for the default arm, ``w_max ~ 2160
rad/s``): it is for energy checks, not for the closed loop.

Contact (``scene=``, ``self_contact=``): compliant, linearised at the new state, or rigid
(``hard_contact=True``), :mod:`.discretized_contact`. The joint Jacobians the moments, loads
and contacts need are computed once per substep.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import pinocchio as pin

from ..errors import DivergenceError, ParameterError
from ..model.loads import Wrenches
from ..validation import as_transform, as_vector, per_segment, positive_int, positive_number
from .contact import ContactModel, Contacts
from .contact_bodies import LinkContact
from .contact_log import ContactRecord
from .discretized_contact import compliant_acceleration, rigid_acceleration
from .forces import Value, frame_wrenches, loads_of
from .hard_contact import RigidContact
from .links import link_chain, twist_springs
from .scene import Scene

__all__ = ["DiscretizedArm"]

Scheme = Literal["implicit", "symplectic"]

# |qdd| [rad/s^2] above which a step is reported as diverged: far beyond any physical motion
# (the implicit springs bound |qdd| to ~1e5 per N m of moment), far below float overflow.
_ACCEL_LIMIT = 1e100


class DiscretizedArm:
    """A multi-segment soft arm as a chain of rigid links on x-y joint pairs (Sec. VI).

    Meets the :class:`pcc_pin.sim.plant.Plant` protocol.

    Args:
        n_segments: number of actuated segments ``n`` (>= 1).
        length: segment length(s) ``L_i`` [m]: a number or ``n_segments`` numbers, > 0.
        mass: segment mass(es) ``mu_i`` [kg]: a number or ``n_segments`` numbers, > 0.
        links_per_segment: rigid links per segment (>= 1); the arm has
            ``2 n links_per_segment`` joints.
        stiffness: per-joint spring ``k_i`` [N m/rad] of each segment's joints, >= 0.
        damping: per-joint damper ``beta_i`` [N m s/rad] of each segment's joints, >= 0.
        radius: link (cylinder) radius ``r`` [m], >= 0.
        base: 4x4 world placement of ``S_0``; default: hanging down (rotation of pi about x).
        gravity: gravity acceleration in the world [m/s^2].
        max_step: largest integration substep [s]; ``step(dt)`` takes
            ``ceil(dt / max_step)`` equal substeps.
        scheme: ``"implicit"`` (spring and damper implicit; default, for the closed loop) or
            ``"symplectic"`` (damper implicit, spring explicit; for energy checks at small
            steps). See the module docstring.
        twist_stiffness: per-joint torsional spring [N m/rad] of each segment's twist joints,
            >= 0 (a number or ``n_segments`` numbers); None (default): links do not twist.
        twist_damping: per-joint torsional damper [N m s/rad], >= 0; default
            ``damping * twist_stiffness / stiffness`` (``damping`` where the stiffness is 0).
        scene: obstacles the links' capsules (radius ``radius``) touch
            (:mod:`.discretized_contact`); contact: its parameters (default
            ``ContactModel.for_weight`` of the arm's weight); self_contact: the capsules of
            non-adjacent segments touch each other too; hard_contact: the scene is rigid
            (``contact``'s friction), :meth:`contacts` the last substep's.
        record_contacts: keep the contacts after every ``step`` in :attr:`contact_record` (a
            :class:`~pcc_pin.sim.contact_log.ContactRecord`), as ``PCCPlant`` does.

    Attributes:
        model: the Pinocchio model (no armature: its ``crba``/``aba`` are the arm's physics).
            Treat it as read-only: the integrator runs on a private copy made at construction.
        data: a ``Data`` of :attr:`model` for the caller's own Pinocchio calls (the arm keeps
            its own, private ones).
        base: 4x4 world placement of ``S_0``.
        n_segments, links_per_segment: as given.
        time: simulated time [s] since :meth:`reset`.
        lengths, masses, stiffness, damping: per-segment arrays ``(n,)``.
        link_lengths: ``(n,)`` link length ``l_i`` of each segment [m].
        joint_stiffness, joint_damping: ``(nv,)`` diagonals of ``K`` and ``D``.
        segment_joint_slices: ``n`` slices into ``q``/``v``; within a segment's slice the
            joints alternate x, y, x, y, ... (link by link, base to tip), or x, y, z, x, y,
            z, ... with twist joints.
        x_joints, y_joints: ``(n, links_per_segment)`` indices into ``q`` of the x and y joints.
        z_joints: the same for the twist joints (an empty ``(n, 0)`` array without twist).
        twist_stiffness, twist_damping: per-segment arrays ``(n,)`` (None without twist).
        frame_ids: Pinocchio frame ids of ``S_0 .. S_n``.
    """

    def __init__(self, n_segments: int = 4, length: float | Sequence[float] = 0.25,
                 mass: float | Sequence[float] = 0.25, links_per_segment: int = 6,
                 stiffness: float | Sequence[float] = 12.0,
                 damping: float | Sequence[float] = 3.0, radius: float = 0.02,
                 base: np.ndarray | None = None,
                 gravity: Sequence[float] | np.ndarray = (0.0, 0.0, -9.81), *,
                 max_step: float = 1e-3, scheme: Scheme = "implicit",
                 twist_stiffness: float | Sequence[float] | None = None,
                 twist_damping: float | Sequence[float] | None = None,
                 scene: Scene | None = None, contact: ContactModel | None = None,
                 self_contact: bool = False, hard_contact: bool = False,
                 record_contacts: bool = False) -> None:
        n = positive_int(n_segments, "n_segments")
        links = positive_int(links_per_segment, "links_per_segment")
        self.n_segments: int = n
        self.links_per_segment: int = links
        self.lengths: np.ndarray = per_segment(length, n, "length", positive=True)
        self.masses: np.ndarray = per_segment(mass, n, "mass", positive=True)
        self.stiffness: np.ndarray = per_segment(stiffness, n, "stiffness", positive=False)
        self.damping: np.ndarray = per_segment(damping, n, "damping", positive=False)
        self.radius: float = positive_number(radius, "radius", allow_zero=True)
        if base is None:
            # The paper's arm hangs down: S_0's z axis along world -z (rotation of pi about x).
            base = np.diag([1.0, -1.0, -1.0, 1.0])
        self.base: np.ndarray = as_transform(base, "base").copy()
        self.gravity: np.ndarray = as_vector(gravity, 3, "gravity").copy()
        self.max_step: float = positive_number(max_step, "max_step")
        if scheme not in ("implicit", "symplectic"):
            raise ParameterError(f"scheme must be 'implicit' or 'symplectic', got {scheme!r}")
        self.scheme: Scheme = scheme
        self.link_lengths: np.ndarray = self.lengths / links
        self.twist_stiffness, self.twist_damping = twist_springs(
            twist_stiffness, twist_damping, self.stiffness, self.damping)
        self._twist = self.twist_stiffness is not None

        self.model, self.frame_ids = link_chain(
            self.link_lengths, self.masses / links, self.radius, links, self.base, self.gravity,
            twist=self._twist)
        # The caller's Data; the arm computes on private ones, so Pinocchio calls on this one
        # can never desynchronise the arm's cached kinematics.
        self.data: pin.Data = self.model.createData()
        self._data: pin.Data = self.model.createData()  # kinematics at self._q (when fresh)
        nv = self.model.nv
        self.nv: int = nv

        per_link = 3 if self._twist else 2
        per_seg = per_link * links
        self.segment_joint_slices = [slice(i * per_seg, (i + 1) * per_seg) for i in range(n)]
        idx = np.arange(nv).reshape(n, links, per_link)
        self.x_joints: np.ndarray = idx[:, :, 0].copy()
        self.y_joints: np.ndarray = idx[:, :, 1].copy()
        self.z_joints: np.ndarray = idx[:, :, 2:].reshape(n, -1).copy()
        # Segment of each joint (for broadcasting per-segment quantities onto joints).
        self._seg_of_joint: np.ndarray = np.repeat(np.arange(n), per_seg)
        self.joint_stiffness: np.ndarray = self.stiffness[self._seg_of_joint].copy()
        self.joint_damping: np.ndarray = self.damping[self._seg_of_joint].copy()
        if self._twist:
            z = self.z_joints.ravel()
            self.joint_stiffness[z] = self.twist_stiffness[self._seg_of_joint[z]]
            self.joint_damping[z] = self.twist_damping[self._seg_of_joint[z]]

        self._int_model: pin.Model = self.model.copy()  # aba on it: the implicit solve
        self._int_data: pin.Data = self._int_model.createData()
        self._armature: np.ndarray = np.zeros(nv)  # its armature h D [+ h^2 K] (_set_armature)
        self._armature_h: float = float("nan")  # the h of _armature (nan: none yet)

        self.time: float = 0.0
        self._q: np.ndarray = np.zeros(nv)
        self._v: np.ndarray = np.zeros(nv)
        self._tau_a: np.ndarray = np.zeros(2 * n)
        self._active = False  # any nonzero held moment (skip the mapping when all are zero)
        self._kin_fresh = False  # data.oMi matches self._q
        self._jac_fresh = False  # data.J too
        from ..model import kernels
        from ..model.engine import _flat
        self._kernels = kernels
        self._first_x = np.ascontiguousarray(self.x_joints[:, 0], dtype=np.int64)
        self._prev_y = np.ascontiguousarray(self.y_joints[:, -1], dtype=np.int64)
        self._prev_z = (np.ascontiguousarray(self.z_joints[:, -1], dtype=np.int64)
                        if self._twist else np.full(n, -1, dtype=np.int64))
        self._base_y = self.base[:3, 1].copy()
        self._J1 = _flat(self._data.J)  # the joint Jacobians, 6 entries per joint
        self._zeros = np.zeros(nv)
        self._neg_k: np.ndarray = -self.joint_stiffness
        self._neg_c: np.ndarray = -self.joint_damping
        self.loads: list = []
        if self_contact and hard_contact:
            raise ParameterError("self_contact is compliant only: not with hard_contact")
        touchable = (scene is not None and len(scene)) or self_contact
        self.contact: LinkContact | None = None if not touchable else LinkContact.of_links(
            self, Scene() if scene is None else scene, contact, self_contact)
        mu = 0.0 if self.contact is None else self.contact.model.friction
        self.rigid = RigidContact(scene, mu, self.radius) if hard_contact else None
        self._last = Contacts.none(nv)  # the last rigid substep's contacts
        self.contact_record = ContactRecord.of(self.contact) if record_contacts else None
        self._now: tuple | None = None  # (q, v, contacts()) of the last contacts() call
        self.reset()

    def set_loads(self, tip_force: Value = None, wrenches: Wrenches | None = None) -> None:
        """Hold ``tip_force`` (3,) [N] at ``S_n`` and ``wrenches`` ``{i: (f [N], m [N m])}`` at
        ``S_i`` (world axes, as :mod:`pcc_pin.model.loads`; each a constant or a function of
        time [s]) from now on: ``sum_i J_i^T w_i`` (``J_i`` the frame Jacobian of ``S_i``,
        world axes at its origin) joins the explicit side of each substep, at its start."""
        self.loads = loads_of(self.n_segments, tip_force, wrenches)

    def reset(self) -> None:
        """Straight (``q = 0``), at rest (``v = 0``), ``time = 0``, no moment held."""
        self._q = np.zeros(self.nv)
        self._v = np.zeros(self.nv)
        self.apply(np.zeros(2 * self.n_segments))
        self._kin_fresh = self._jac_fresh = False
        self.time = 0.0

    def frames(self) -> list[np.ndarray]:
        """World 4x4 transforms of ``S_0 .. S_n`` (new arrays; ``S_0`` is :attr:`base`)."""
        self._update_kinematics()
        model, data = self.model, self._data
        # updateFramePlacement does the one SE3 product per frame in C++ (cheaper than numpy).
        return [self.base.copy()] + [
            pin.updateFramePlacement(model, data, f).homogeneous for f in self.frame_ids[1:]
        ]

    def apply(self, tau_a: np.ndarray | Sequence[float]) -> None:
        """Hold the segment moments ``[tx_1, ty_1, ..., tx_n, ty_n]`` [N m] until changed.

        ``(tx_i, ty_i)`` are the x, y components in ``S_{i-1}`` (which moves with the arm) of
        the moment acting on the tip of segment ``i`` against its base.

        Raises:
            ShapeError: ``tau_a`` is not of shape ``(2 n,)``.
            NonFiniteError: it holds NaN or inf.
        """
        if type(tau_a) is np.ndarray and tau_a.dtype == np.float64 and \
                tau_a.shape == (2 * self.n_segments,) and math.isfinite(tau_a.sum()):
            self._tau_a = tau_a.copy()  # the loop's case, checked in one reduction
        else:
            self._tau_a = np.array(as_vector(tau_a, 2 * self.n_segments, "tau_a"))
        self._active = bool(self._tau_a.any())  # the method: np.any() costs ~3 us here

    def step(self, dt: float, substeps: int | None = None) -> None:
        """Advance by ``dt`` [s] in equal linearly-implicit substeps.

        Args:
            dt: time to advance [s], > 0.
            substeps: number of equal substeps; default ``ceil(dt / max_step)`` (so with the
                default ``max_step`` a 1 ms step is a single substep).

        Raises:
            ParameterError: ``dt`` is not a finite number > 0, or ``substeps`` < 1.
            DivergenceError: the state became NaN/inf (the state is left at the last finite
                value and ``time`` at the start of the failing substep).
        """
        dt = positive_number(dt, "dt")
        n_sub = (max(1, math.ceil(dt / self.max_step - 1e-9)) if substeps is None  # 1 ms/1 ms: 1
                 else positive_int(substeps, "substeps"))
        h = dt / n_sub
        if h != self._armature_h:  # the armature depends on h: rebuild only when h changes
            self._set_armature(h)
        for _ in range(n_sub):
            self._substep(h)
            self.time += h
        if self.contact_record is not None:
            self.contact_record.add(self.time, self.contacts())

    @property
    def joint_positions(self) -> np.ndarray:
        """Copy of the joint angles ``q`` [rad], shape ``(nv,)`` (see ``segment_joint_slices``)."""
        return self._q.copy()

    @property
    def joint_names(self) -> list[str]:
        """Names of the joints in ``q`` order, e.g. ``seg2_link3_rx``."""
        return list(self.model.names)[1:]

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of ``(q, v)`` [rad], [rad/s], each of shape ``(nv,)``."""
        return self._q.copy(), self._v.copy()

    def set_state(self, q: np.ndarray | Sequence[float], v: np.ndarray | Sequence[float]) -> None:
        """Set the joint angles ``q`` [rad] and rates ``v`` [rad/s] (shapes ``(nv,)``);
        ``time`` and the held moment are kept."""
        self._q = as_vector(q, self.nv, "q").copy()
        self._v = as_vector(v, self.nv, "v").copy()
        self._kin_fresh = self._jac_fresh = False

    def energy(self) -> float:
        """Total energy [J]: ``v^T M v / 2 - sum m_b g . c_b + q^T K q / 2``.

        The gravity potential is zero with every centre of mass at the world origin's height
        (Pinocchio's convention); the springs are at rest when straight.
        """
        kinetic = pin.computeKineticEnergy(self.model, self._data, self._q, self._v)
        potential = pin.computePotentialEnergy(self.model, self._data, self._q)
        self._kin_fresh = True  # both ran the forward kinematics at self._q
        elastic = 0.5 * float(np.dot(self.joint_stiffness * self._q, self._q))
        c = None if self.rigid is not None else self.contacts()  # rigid: none stored
        contact = 0.0 if c is None else c.potential(self.contact.model)
        return float(kinetic + potential + elastic + contact)

    def contacts(self) -> Contacts | None:
        """The contacts of the links' capsules now (None without a scene); kept until the
        state changes (the record at a step's end, the next substep's start: one evaluation)."""
        if self.contact is None:
            return None
        if self.rigid is not None:
            return self._last
        if self._now is None or self._now[0] is not self._q or self._now[1] is not self._v:
            self._update_jacobians()  # _q, _v are rebound on every change, never written into
            self._now = (self._q, self._v, self.contact.evaluate(self.model, self._data, self._v))
        return self._now[2]

    def moment_torques(self, tau_a: np.ndarray | Sequence[float] | None = None) -> np.ndarray:
        """Generalised torques ``tau_m(q)`` [N m] of segment moments at the current state.

        Args:
            tau_a: ``(2 n,)`` moments as in :meth:`apply`; default the held ones.
        """
        tau_a = self._tau_a if tau_a is None else as_vector(tau_a, 2 * self.n_segments, "tau_a")
        self._update_kinematics()
        return self._moment_torques(tau_a)

    def link_points(self) -> np.ndarray:
        """World positions [m] of the base and every link's distal end, shape ``(N + 1, 3)``."""
        self._update_kinematics()
        oMi, ends = self._data.oMi, zip(self.y_joints.ravel() + 1, np.repeat(
            self.link_lengths, self.links_per_segment))
        return np.array([self.base[:3, 3]] + [oMi[int(j)].translation + l * oMi[int(j)].rotation[
            :, 2] for j, l in ends])

    def _update_kinematics(self) -> None:
        """Forward kinematics of :attr:`data` at the current ``q``, unless already done."""
        if not self._kin_fresh:
            pin.forwardKinematics(self.model, self._data, self._q)
            self._kin_fresh = True

    def _update_jacobians(self) -> None:
        """Kinematics and joint Jacobians of :attr:`data` at ``q`` unless done (from fresh FK)."""
        if not self._jac_fresh:  # the loop's frames() ran the FK: the Jacobians alone, ~2 us less
            if self._kin_fresh:
                pin.computeJointJacobians(self.model, self._data)
            else:
                pin.computeJointJacobians(self.model, self._data, self._q)
            self._kin_fresh = self._jac_fresh = True

    def _moment_torques(self, tau_a: np.ndarray) -> np.ndarray:
        """``tau_m[j] = a_j . m_w,i`` for the joints ``j`` of segment ``i``; needs fresh FK.
        ``m_w,i = R_{S_{i-1}} [tx_i, ty_i, 0]`` needs two world axes of ``S_{i-1}``, both joint
        axes in the Jacobian: segment ``i``'s first x joint's and segment ``i-1``'s last y
        joint's (with twist: ``y = z x x``, ``z`` its last twist axis); ``kernels.e_link_rhs``.
        """
        out = np.empty(self.nv)
        self._rhs(np.ascontiguousarray(tau_a, dtype=float), self._zeros, self._zeros, out)
        return out

    def _rhs(self, tau_a: np.ndarray, neg_k: np.ndarray, neg_c: np.ndarray,
             out: np.ndarray) -> None:
        """``out = neg_k q + neg_c v + tau_m(q)`` (``kernels.e_link_rhs``)."""
        self._update_jacobians()
        self._kernels.e_link_rhs(self._J1, self._q, self._v, neg_k, neg_c, tau_a, self._first_x,
                           self._prev_y, self._prev_z, self._base_y, out)

    def _set_armature(self, h: float) -> None:
        """Put the implicit diagonal into the private model's armature (and keep it here: the
        contact solves read it each substep, a read from Pinocchio copies it)."""
        K, D, implicit = self.joint_stiffness, self.joint_damping, self.scheme == "implicit"
        self._armature = h * D + h * h * K if implicit else h * D
        self._neg_c = -(D + h * K) if implicit else -D  # rhs = -K q - (D [+ h K]) v
        self._int_model.armature, self._armature_h = self._armature, h

    def _substep(self, h: float) -> None:
        """One linearly-implicit Euler step of length ``h`` [s] (see the module docstring)."""
        q, v = self._q, self._v
        rhs = np.empty(self.nv)
        if self._active:
            self._rhs(self._tau_a, self._neg_k, self._neg_c, rhs)  # incl. -h K v if implicit
        else:
            np.add(self._neg_k * q, self._neg_c * v, out=rhs)
        if self.loads:
            self._update_jacobians()
            for i, w in frame_wrenches(self.loads, self.n_segments, self.time).items():
                rhs += pin.getFrameJacobian(self.model, self._data, self.frame_ids[i],
                                            pin.LOCAL_WORLD_ALIGNED).T @ w
        a, arm = None, self._armature
        if self.rigid is not None:  # (with self.contact, the links' balls)
            self._update_jacobians()
            a, self._last = rigid_acceleration(self.rigid, self.contact, self.model, self._data,
                                               arm, q, v, rhs, h)
        elif self.contact is not None:  # contacts() updates the Jacobians
            a = compliant_acceleration(self.model, self._data, arm, q, v, rhs, h, self.contacts())
        if a is None:  # aba with armature A: (M(q) + A) a = rhs - n(q, v) in O(nv); WORLD faster
            a = pin.aba(self._int_model, self._int_data, q, v, rhs, pin.Convention.WORLD)
        q_new, v_new = np.empty(self.nv), np.empty(self.nv)
        # NaN compares false: NaN, inf and absurd values (overflowing v + h a) in one pass
        if not self._kernels.e_link_update(q, v, a, h, _ACCEL_LIMIT, q_new, v_new):
            raise DivergenceError(
                f"DiscretizedArm diverged at t = {self.time:.6f} s (substep {h:g} s): the "
                "joint accelerations became NaN/inf; lower max_step or check the inputs")
        self._q, self._v = q_new, v_new
        self._kin_fresh = self._jac_fresh = False
