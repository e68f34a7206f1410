"""A soft arm on a rigid robot: one Pinocchio model, coupled dynamics (:class:`HybridArm`).

The arm's augmented chain (:class:`~pcc_pin.model.arm.SoftArm`'s, built with its ``S_0`` at
``mount`` in the flange frame) is appended to the rigid ``pinocchio.Model`` at the frame
``flange`` (``pin.appendModel``). Its configuration is ``xi = [q_r, m(q_s)]`` and, with the block
map ``T(q) = diag(I, Jm(q_s))``, the reduced dynamics in ``q = [q_r, q_s]`` follow as for the
arm alone (``docs/model.md``):

    B = T^T M_xi T,   h = C qd + G = T^T RNEA(xi, T qd, dT/dt qd),   tau_ID = T^T RNEA(xi, T qd,
    T qdd + dT/dt qd)

    B qdd + C qd + G = [tau_r; A(q_s) tau_a - K q_s - D(q_s) qd_s] + Q

with ``tau_r`` the rigid joints' torques [N m] (forces [N] for prismatic joints), ``tau_a``
the segment moments (and axial forces when extensible) and ``Q`` the generalised force of world
loads (:mod:`~pcc_pin.model.loads`). The coupling is exact: the rigid rows feel the arm's
inertia and weight, the soft rows the flange's motion. The derivatives are those of
Pinocchio's ``computeRNEADerivatives`` on the whole model, pulled back through ``T`` and the
closed-form second and third derivatives of ``m`` (``kernels.e_map_derivatives``); the loads'
``dQ/dq`` from the joint Jacobians (``ad(S_k) S_j``, :mod:`~pcc_pin.model.kernels.forces`).
Nothing is differenced. Rigid joints must have as many coordinates as velocities (revolute
and prismatic joints: no free flyer).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import ParameterError
from ..validation import as_transform, as_vector
from .arm import SoftArm
from .engine import MEMORY_FRACTION, available_memory, data_bytes
from .loads import Wrenches, wrench_vector


def _solve(M: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``M^-1 rhs`` for the symmetric positive definite ``M``: Cholesky, LU if it fails."""
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        return np.linalg.solve(M, rhs)
    return np.linalg.solve(L.T, np.linalg.solve(L, rhs))


class HybridArm:
    """A rigid robot carrying the soft ``arm`` at its frame ``flange`` (module docstring).

    Args:
        robot_model: the rigid robot (``pinocchio.Model``, e.g. ``load_rigid_robot("panda",
            lock=True).model``); its gravity is the world's.
        arm: the soft arm; its lengths, masses, impedance, coordinates, extensibility and
            payload are used, its ``base`` and ``gravity`` are not (``S_0`` rides on the flange).
        flange: name of the rigid model's frame that carries ``S_0``.
        mount: fixed 4x4 placement of ``S_0`` in the flange frame (default identity: the arm
            grows along the flange's z axis).

    Attributes:
        nq: ``n_rigid + arm.nq``; ``q = [q_rigid, q_soft]``, the same layout for ``qd``,
            ``qdd`` and the inputs ``[tau_rigid, tau_a]``.
        rigid, soft_rows: slices of the rigid and the soft coordinates.
        soft: the arm with ``S_0`` at ``mount`` (its model is the appended chain).
        model, data: the whole Pinocchio model and its (scratch) data.

    Raises:
        ParameterError: not a Pinocchio model, an unknown flange (the message lists the
            frames), joints with ``nq != nv``, or a model too large for the memory.
    """

    def __init__(self, robot_model: pin.Model, arm: SoftArm, flange: str, *,
                 mount: np.ndarray | None = None) -> None:
        if not isinstance(robot_model, pin.Model):
            raise ParameterError(f"robot_model must be a pinocchio.Model, got "
                                 f"{type(robot_model).__name__}")
        if not isinstance(arm, SoftArm):
            raise ParameterError(f"arm must be a SoftArm, got {type(arm).__name__}")
        names = [f.name for f in robot_model.frames]
        if not isinstance(flange, str) or not robot_model.existFrame(flange):
            raise ParameterError(f"flange {flange!r} is not a frame of the robot model "
                                 f"{robot_model.name!r}; its frames: {', '.join(names)}")
        if robot_model.nq != robot_model.nv:
            raise ParameterError(f"the rigid model has nq = {robot_model.nq} != nv = "
                                 f"{robot_model.nv} (a free flyer, spherical or continuous "
                                 "joint): HybridArm needs one coordinate per velocity")
        self.rigid_model, self.flange, self.arm = robot_model, flange, arm
        self.mount = np.eye(4) if mount is None else as_transform(mount, "mount")
        self._flange_id = robot_model.getFrameId(flange)
        self.rigid_data = robot_model.createData()
        gravity = robot_model.gravity.linear.copy()
        self.soft = arm.replace(base=self.mount, gravity=gravity)
        nv = robot_model.nv + self.soft.model.nv
        if data_bytes(nv, robot_model.njoints + self.soft.model.njoints) > \
                MEMORY_FRACTION * available_memory():
            raise ParameterError(f"the hybrid model (nv = {nv}) does not fit in memory")
        self.model = pin.appendModel(robot_model, self.soft.model, self._flange_id,
                                     pin.SE3.Identity())
        self.model.gravity.linear = gravity
        self.data = self.model.createData()
        self.model0 = self.model.copy()  # zero gravity: the feed-forward's second RNEA
        self.model0.gravity.linear = np.zeros(3)
        self.n_rigid = nr = robot_model.nv
        self.nq = nr + arm.nq
        self.rigid, self.soft_rows = slice(0, nr), slice(nr, self.nq)
        first = self.model.getJointId(self.soft.model.names[1])
        if self.model.joints[first].idx_v != nr or self.model.nv != nv:
            raise RuntimeError("pin.appendModel did not put the soft chain after the rigid "
                               "joints")
        self._e = e = self.soft._engine
        self._W = e.new_work()
        self._xs, self._vs, self._as = e.views(self._W)
        self._xi = np.empty(self.model.nq)
        self._v, self._a = np.empty(nv), np.empty(nv)
        self._floor = e.P[6 * arm.n_segments: 6 * arm.n_segments + arm.nq].copy()
        self._frames = [self.model.getFrameId(f"S{i}") for i in range(arm.n_segments + 1)]
        jid = np.empty(nv, dtype=int)  # joint of each velocity row
        for j in range(1, self.model.njoints):
            jm = self.model.joints[j]
            jid[jm.idx_v: jm.idx_v + jm.nv] = j
        self._row_joint = jid

    def __repr__(self) -> str:
        return (f"HybridArm({self.rigid_model.name!r} nv={self.n_rigid}, flange={self.flange!r}, "
                f"arm={self.arm!r})")

    @classmethod
    def from_robot(cls, robot_name: str, arm: SoftArm, flange: str | None = None, *,
                   mount: np.ndarray | None = None) -> HybridArm:
        """``arm`` on the UR5 or the Panda of example-robot-data (the Panda's fingers locked;
        default flange: ``tool0``, ``panda_hand_tcp``); keeps the robot wrapper (meshes) as
        :attr:`robot` and its default pose as :attr:`q_rigid_default`."""
        from .robots import RIGID_ROBOTS, load_rigid_robot

        robot = load_rigid_robot(robot_name, lock=True)
        out = cls(robot.model, arm, RIGID_ROBOTS[robot_name].flange if flange is None
                  else flange, mount=mount)
        out.robot, out.q_rigid_default = robot, np.array(robot.q0, dtype=float)
        return out

    def with_coordinates(self, coordinates: str) -> HybridArm:
        """This hybrid with the arm in ``coordinates`` (itself if it is in them already)."""
        arm = self.arm.with_coordinates(coordinates)  # type: ignore[arg-type]
        if arm is self.arm:
            return self
        out = HybridArm(self.rigid_model, arm, self.flange, mount=self.mount)
        for name in ("robot", "q_rigid_default"):
            if hasattr(self, name):
                setattr(out, name, getattr(self, name))
        return out

    # -- inputs --------------------------------------------------------------------------------
    def split(self, x: object, name: str = "q") -> tuple[np.ndarray, np.ndarray]:
        """``(x_rigid, x_soft)`` of a hybrid vector (checked: shape, finite)."""
        x = as_vector(x, self.nq, f"{name} ([rigid joints ({self.n_rigid}), soft arm "
                                  f"({self.arm.nq})])")
        return x[self.rigid], x[self.soft_rows]

    def _inputs(self, q: object, dq: object, ddq: object
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_s, dq_s, ddq_s)`` after filling ``xi, v, a`` (``a = T qdd + dT/dt qd``)."""
        (qr, qs), (vr, vs), (ar, as_) = (self.split(x, k) for x, k in
                                         ((q, "q"), (dq, "dq"), (ddq, "ddq")))
        qs, vs, as_ = (np.ascontiguousarray(x) for x in (qs, vs, as_))
        self._e.inputs(self._W, qs, vs, as_)
        nr = self.n_rigid
        self._xi[:nr], self._xi[nr:] = qr, self._xs
        self._v[:nr], self._v[nr:] = vr, self._vs
        self._a[:nr], self._a[nr:] = ar, self._as
        return qs, vs, as_

    def _reduce(self, qs: np.ndarray, f: np.ndarray) -> np.ndarray:
        """``T^T f`` (nq,) of a vector on the whole model's velocity rows."""
        out = np.empty(self.nq)
        out[self.rigid] = f[: self.n_rigid]
        out[self.soft_rows] = self._e.pullback(qs, np.ascontiguousarray(f[self.n_rigid:]),
                                               self._W)
        return out

    def _T(self, Jm: np.ndarray) -> np.ndarray:
        nr = self.n_rigid
        T = np.zeros((self.model.nv, self.nq))
        T[:nr, :nr] = np.eye(nr)
        T[nr:, nr:] = Jm
        return T

    def _soft_block(self, X: np.ndarray) -> np.ndarray:
        """``diag(0, X)`` (nq, nq) of a soft-rows matrix."""
        out = np.zeros((self.nq, self.nq))
        out[self.soft_rows, self.soft_rows] = X
        return out

    # -- kinematics ----------------------------------------------------------------------------
    def flange_placement(self, q_rigid: object) -> np.ndarray:
        """World 4x4 of the flange frame at ``q_rigid``."""
        qr = as_vector(q_rigid, self.n_rigid, "q_rigid")
        pin.framesForwardKinematics(self.rigid_model, self.rigid_data, qr)
        return self.rigid_data.oMf[self._flange_id].homogeneous.copy()

    def flange_motion(self, q_rigid: object, dq_rigid: object, ddq_rigid: object
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(F, v, omega, a, alpha)`` of the flange frame: its world 4x4, the velocity [m/s]
        and classical acceleration [m/s^2] of its origin, its angular velocity [rad/s] and
        acceleration [rad/s^2], world axes (``pin.forwardKinematics`` of the rigid model)."""
        m, d = self.rigid_model, self.rigid_data
        qr, vr, ar = (as_vector(x, self.n_rigid, k) for x, k in
                      ((q_rigid, "q_rigid"), (dq_rigid, "dq_rigid"), (ddq_rigid, "ddq_rigid")))
        pin.forwardKinematics(m, d, qr, vr, ar)
        F = pin.updateFramePlacement(m, d, self._flange_id).homogeneous.copy()
        rf = pin.LOCAL_WORLD_ALIGNED
        V = pin.getFrameVelocity(m, d, self._flange_id, rf)
        A = pin.getFrameClassicalAcceleration(m, d, self._flange_id, rf)
        return F, V.linear.copy(), V.angular.copy(), A.linear.copy(), A.angular.copy()

    def frames(self, q: object) -> list[np.ndarray]:
        """World 4x4 transforms of ``S_0 .. S_n``: ``flange @ mount @ arcs`` (closed form)."""
        qr, qs = self.split(q)
        F = self.flange_placement(qr)
        return [F @ T for T in self.soft.frames(qs)]

    def tip(self, q: object) -> np.ndarray:
        """World position of ``S_n``'s origin [m]."""
        return self.frames(q)[-1][:3, 3]

    def frame_jacobian(self, q: object, i: int) -> np.ndarray:
        """``(6, nq)``: ``[v; omega]`` of ``S_i``'s origin in world axes per ``qd``
        (``J_xi T``; ``S_0``'s has only rigid columns)."""
        qs = self._inputs(q, np.zeros(self.nq), np.zeros(self.nq))[0]
        pin.computeJointJacobians(self.model, self.data, self._xi)
        J = pin.getFrameJacobian(self.model, self.data, self._frames[i], pin.LOCAL_WORLD_ALIGNED)
        Jm = self._e.kernels.e_jacobians(self._e.chart_id, qs, np.zeros(self.arm.nq), self._W)[0]
        return J @ self._T(Jm)

    def tip_jacobian(self, q: object) -> np.ndarray:
        """``(3, nq)`` linear velocity of the tip per ``qd`` [m/rad, 1]."""
        return self.frame_jacobian(q, self.arm.n_segments)[:3]

    # -- dynamics ------------------------------------------------------------------------------
    def mass_matrix(self, q: object) -> np.ndarray:
        """``B = T^T M_xi T`` (nq, nq) [kg m^2, kg], ``M_xi`` from ``pin.crba``; SPD."""
        zero = np.zeros(self.nq)
        qs = self._inputs(q, zero, zero)[0]
        M = pin.crba(self.model, self.data, self._xi)
        M = np.triu(M) + np.triu(M, 1).T
        e = self._e
        T = self._T(e.kernels.e_jacobians(e.chart_id, qs, zero[self.soft_rows], self._W)[0])
        B = T.T @ M @ T
        return 0.5 * (B + B.T)  # symmetric to the last bit

    def gravity(self, q: object) -> np.ndarray:
        """``G = T^T G_xi`` [N m] (the arm's weight on the rigid rows included)."""
        zero = np.zeros(self.nq)
        qs = self._inputs(q, zero, zero)[0]
        return self._reduce(qs, pin.computeGeneralizedGravity(self.model, self.data, self._xi))

    def inverse_dynamics(self, q: object, dq: object, ddq: object, *, tip_force: object = None,
                         wrenches: Wrenches | None = None) -> np.ndarray:
        """``B qdd + C qd + G - Q`` [N m] in one RNEA on the whole model (``Q`` of world loads
        at ``S_i``: :mod:`~pcc_pin.model.loads`)."""
        qs = self._inputs(q, dq, ddq)[0]
        tau = self._reduce(qs, pin.rnea(self.model, self.data, self._xi, self._v, self._a))
        w = wrench_vector(self.arm.n_segments, tip_force, wrenches)
        return tau if w is None else tau - self._loads(qs, w, 0)[0]

    def _loads(self, qs: np.ndarray, w: np.ndarray, order: int
               ) -> tuple[np.ndarray, np.ndarray | None]:
        """``(Q, dQ/dq or None)`` of the world wrenches ``w`` at ``xi`` (set by the caller):
        ``Q = T^T sum_i J_i^T w_i`` and its derivative (``kernels.forces``' formula on the
        rows that move each ``S_i``, rigid ones included)."""
        pin.computeJointJacobians(self.model, self.data, self._xi)
        J = self.data.J
        nv = self.model.nv
        Qx, X = np.zeros(nv), np.zeros((nv, nv))
        for i in range(1, self.arm.n_segments + 1):
            wi = w[6 * i: 6 * i + 6]
            if not wi.any():
                continue
            fid = self._frames[i]
            p = pin.updateFramePlacement(self.model, self.data, fid).translation.copy()
            f, nO = wi[:3], wi[3:] + np.cross(p, wi[:3])
            rows = np.flatnonzero(np.isin(self._row_joint, self.model.supports[
                self.model.frames[fid].parentJoint]))
            V, Om = J[:3, rows].T, J[3:, rows].T  # (r, 3)
            Qx[rows] += V @ f + Om @ nO
            if order:
                g = np.cross(V + np.cross(Om, p), f)  # (k): dp/dxi_k x f
                lin = np.cross(Om[None, :, :], V[:, None, :]) + np.cross(V[None, :, :],
                                                                         Om[:, None, :])
                ang = np.cross(Om[None, :, :], Om[:, None, :])  # [j, k]: omega_k x omega_j
                jj = self._row_joint[rows]
                moves = jj[None, :] <= jj[:, None]  # [j, k]: S_j moves with row k
                X[np.ix_(rows, rows)] += Om @ g.T + moves * (lin @ f + ang @ nO)
        Q = self._reduce(qs, Qx)
        if not order:
            return Q, None
        e, zs = self._e, np.zeros(self.arm.nq)
        Jm, *_, Ff = e.kernels.e_map_derivatives(e.chart_id, qs, zs, zs, self._W,
                                           np.ascontiguousarray(Qx[self.n_rigid:]))
        T = self._T(Jm)
        return Q, T.T @ X @ T + self._soft_block(Ff)

    def external_force(self, q: object, tip_force: object = None,
                       wrenches: Wrenches | None = None) -> np.ndarray:
        """``Q = T^T sum_i J_i^T w_i`` (nq,) of world loads at ``S_i``."""
        zero = np.zeros(self.nq)
        qs = self._inputs(q, zero, zero)[0]
        w = wrench_vector(self.arm.n_segments, tip_force, wrenches)
        return zero if w is None else self._loads(qs, w, 0)[0]

    def _impedance(self, qs: np.ndarray, dqs: np.ndarray, tau_a: np.ndarray) -> tuple:
        """The arm's ``(A, D, d(A tau)/dq, d(D qd)/dq, A tau - K q - D qd)`` on its rows."""
        return self._e.impedance(qs, dqs, tau_a)

    def forward_dynamics(self, q: object, dq: object, tau: object, *, tip_force: object = None,
                         wrenches: Wrenches | None = None, force: np.ndarray | None = None
                         ) -> np.ndarray:
        """``qdd`` of ``B qdd = [tau_r; A tau_a - K q_s - D qd_s] + Q - C qd - G`` (``tau =
        [tau_r, tau_a]``; the arm's chart floor on its rows, as ``SoftArm.forward_dynamics``);
        ``force``: a further generalised force (nq,) [N m] in ``Q`` (a contact's)."""
        return self._forward(q, dq, tau, wrench_vector(self.arm.n_segments, tip_force,
                                                       wrenches), force)[0]

    def _forward(self, q: object, dq: object, tau: object, w: np.ndarray | None,
                 force: np.ndarray | None = None) -> tuple:
        tr, ta = self.split(tau, "tau")
        qr, qs = self.split(q)
        zero = np.zeros(self.nq)
        qs, dqs, _ = self._inputs(q, dq, zero)
        h = self._reduce(qs, pin.rnea(self.model, self.data, self._xi, self._v, self._a))
        M = self.mass_matrix(q) + np.diag(np.r_[np.zeros(self.n_rigid), self._floor])
        rhs = -h
        rhs[self.rigid] += tr
        rhs[self.soft_rows] += self._impedance(qs, dqs, np.ascontiguousarray(ta))[4]
        if w is not None:
            self._inputs(q, dq, zero)
            rhs += self._loads(qs, w, 0)[0]
        if force is not None:
            rhs += force
        return _solve(M, rhs), M, rhs

    # -- derivatives ---------------------------------------------------------------------------
    def inverse_dynamics_derivatives(self, q: object, dq: object, ddq: object, *,
                                     tip_force: object = None,
                                     wrenches: Wrenches | None = None
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(dtau/dq, dtau/dqd, B)`` of :meth:`inverse_dynamics`:
        ``dID/dq = T^T (R_q T + R_v Vq + M Aq) + Ff - dQ/dq``,
        ``dID/dqd = T^T (R_v T + M (dT/dt + Vq))`` (``docs/model.md``'s pullback, with
        ``Vq``, ``Aq``, ``Ff`` zero on the rigid rows)."""
        w = wrench_vector(self.arm.n_segments, tip_force, wrenches)
        qs, dqs, ddqs = self._inputs(q, dq, ddq)
        pin.computeRNEADerivatives(self.model, self.data, self._xi, self._v, self._a)
        Rq, Rv = self.data.dtau_dq.copy(), self.data.dtau_dv.copy()
        M = np.triu(self.data.M) + np.triu(self.data.M, 1).T
        e, nr = self._e, self.n_rigid
        Jm, dJm, Vq, Aq, Ff = e.kernels.e_map_derivatives(e.chart_id, qs, dqs, ddqs, self._W,
                                                    np.ascontiguousarray(self.data.tau[nr:]))
        T = self._T(Jm)
        Vh, Ah, dTh = (self._T(X) for X in (Vq, Aq, dJm))
        for X in (Vh, Ah, dTh):
            X[:nr, :nr] = 0.0
        Dq = T.T @ (Rq @ T + Rv @ Vh + M @ Ah) + self._soft_block(Ff)
        Dv = T.T @ (Rv @ T + M @ (dTh + Vh))
        if w is not None:
            Dq -= self._loads(qs, w, 1)[1]  # type: ignore[operator]
        B = T.T @ M @ T
        return Dq, Dv, 0.5 * (B + B.T)

    def forward_dynamics_derivatives(self, q: object, dq: object, tau: object, *,
                                     tip_force: object = None, wrenches: Wrenches | None = None
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(dqdd/dq, dqdd/dqd, dqdd/dtau)`` of :meth:`forward_dynamics`: with
        ``R = ID - Q + F qdd + [0; K q_s + D qd_s - A tau_a] - [tau_r; 0]`` and
        ``M = B + F``, ``dqdd/dx = -M^-1 dR/dx``, ``dqdd/dtau = M^-1 diag(I, A)``."""
        return self.forward_dynamics_and_derivatives(q, dq, tau, tip_force=tip_force,
                                                     wrenches=wrenches)[1:]

    def forward_dynamics_and_derivatives(self, q: object, dq: object, tau: object, *,
                                         tip_force: object = None, wrenches: Wrenches |
                                         None = None, force: tuple | None = None) -> tuple:
        """``(qdd, dqdd/dq, dqdd/dqd, dqdd/dtau)`` in one pass (what the plant's step needs):
        :meth:`residual_derivatives` solved with its one factor of ``M``."""
        qdd, M, _, Rq, Rv, A = self.residual_derivatives(q, dq, tau, tip_force=tip_force,
                                                         wrenches=wrenches, force=force)
        n, Bt = self.nq, np.eye(self.nq)
        Bt[self.soft_rows, self.soft_rows] = A
        out = _solve(M, np.hstack([-Rq, -Rv, Bt]))
        return qdd, out[:, :n], out[:, n: 2 * n], out[:, 2 * n:]

    def residual_derivatives(self, q: object, dq: object, tau: object, *,
                             tip_force: object = None, wrenches: Wrenches | None = None,
                             force: tuple | None = None) -> tuple:
        """``(qdd, M, f, dR/dq, dR/dqd, A)`` of ``M qdd = f`` (``M = B + F``, the chart floor
        ``F`` on the soft rows, as :meth:`forward_dynamics`) with ``R = M qdd - f``'s
        Jacobians at that ``qdd``; ``A`` the arm's actuation matrix. ``force``: a further
        generalised force ``(Q, dQ/dq, dQ/dqd)`` (a contact's): ``Q`` joins ``f`` and its
        Jacobians ``dR/dq``, ``dR/dqd`` with the opposite sign (exact: ``dID`` is taken at
        the ``qdd`` that ``Q`` drives)."""
        w = wrench_vector(self.arm.n_segments, tip_force, wrenches)
        qdd, M, f = self._forward(q, dq, tau, w, None if force is None else force[0])
        Dq, Dv, _ = self.inverse_dynamics_derivatives(q, dq, qdd, tip_force=tip_force,
                                                      wrenches=wrenches)
        ta, qs, dqs = self.split(tau, "tau")[1], self.split(q)[1], self.split(dq, "dq")[1]
        A, D, dAt, dDw, _ = self._impedance(np.ascontiguousarray(qs), np.ascontiguousarray(dqs),
                                            np.ascontiguousarray(ta))
        Rq = Dq + self._soft_block(self.soft.stiffness_matrix() + dDw - dAt)
        Rv = Dv + self._soft_block(D)
        if force is not None:
            Rq, Rv = Rq - force[1], Rv - force[2]
        return qdd, M, f, Rq, Rv, A

    # -- control helpers and energy ------------------------------------------------------------
    def feedforward(self, q: object, dq: object, dq_des: object, ddq_des: object) -> np.ndarray:
        """``B qdd_d + C(q, qd) qd_d + G`` [N m] by polarisation, as ``SoftArm.feedforward``:
        ``ID((qd + qd_d)/2, qdd_d) - ID_0((qd - qd_d)/2, 0)`` (``ID_0`` without gravity)."""
        dq, dq_des = (np.asarray(as_vector(x, self.nq, k)) for x, k in
                      ((dq, "dq"), (dq_des, "dq_des")))
        tau = self.inverse_dynamics(q, 0.5 * (dq + dq_des), ddq_des)
        qs = self._inputs(q, 0.5 * (dq - dq_des), np.zeros(self.nq))[0]
        return tau - self._reduce(qs, pin.rnea(self.model0, self.data, self._xi, self._v,
                                               self._a))

    def actuation_matrix(self, q: object) -> np.ndarray:
        """``diag(I, A(q_s))`` (nq, nq): the generalised force of ``[tau_r, tau_a]``."""
        qs = np.ascontiguousarray(self.split(q)[1])
        out = np.eye(self.nq)
        out[self.soft_rows, self.soft_rows] = self._impedance(qs, np.zeros(self.arm.nq),
                                                              np.zeros(self.arm.nq))[0]
        return out

    def kinetic_energy(self, q: object, dq: object) -> float:
        """``qd^T B qd / 2`` [J]."""
        self._inputs(q, dq, np.zeros(self.nq))
        return float(pin.computeKineticEnergy(self.model, self.data, self._xi, self._v))

    def potential_energy(self, q: object) -> float:
        """Gravity (rigid links and arm) plus the arm's elastic energy [J]."""
        zero = np.zeros(self.nq)
        qs = self._inputs(q, zero, zero)[0]
        return float(pin.computePotentialEnergy(self.model, self.data, self._xi)
                     + 0.5 * qs @ self.soft.stiffness_matrix() @ qs)

    def configuration(self, q_rigid: Sequence[float] | None = None,
                      q_soft: Sequence[float] | None = None) -> np.ndarray:
        """``[q_rigid, q_soft]`` (zeros, or :attr:`q_rigid_default` if set, by default)."""
        qr = getattr(self, "q_rigid_default", np.zeros(self.n_rigid)) if q_rigid is None \
            else q_rigid
        qs = np.zeros(self.arm.nq) if q_soft is None else q_soft
        return np.concatenate([as_vector(qr, self.n_rigid, "q_rigid"),
                               as_vector(qs, self.arm.nq, "q_soft")])
