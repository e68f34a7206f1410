"""Hard contact: :class:`HardContactPlant`, PCCPlant with rigid obstacles, solved by
Pinocchio's constraint solver on the reduced Delassus matrix.

A step with a ball of the tube within ``margin`` of an obstacle (gap ``phi`` [m], unit normal
``n`` out of the obstacle, ball centre ``p`` with Jacobian ``J_p``; :class:`~.contact.Surface`,
:meth:`~.scene.Scene.query`) is the linearly implicit Euler step of (16) with contact impulses
``P_k`` [N s] (Moreau's time stepping, velocity level)::

    S (v+ - v) = h (A tau - K q - D qd - C qd - G + Q - h R_q v) + J^T P,    q+ = q + h v+,
    S = B + h R_v + h^2 R_q     (R_q, R_v: dID/dq + K + ..., dID/dqd + D, as PCCPlant's),

with ``J`` the balls' Jacobians in their contact frames (rows ``t_1, t_2, n``). The contact
velocities ``u = J v+ = g + W P``, ``W = J S^-1 J^T`` (the Delassus matrix of the reduced
coordinates: ``J B^-1 J^T`` with the step's implicit springs and dampers in ``B``) and
``g = J v_free + (0, 0, phi / h)`` (the gap closed over the step) satisfy, per contact, the
Coulomb problem Pinocchio's ``PGSConstraintSolver`` solves (``solve_ncp``, De Saxce's
correction): ``P`` in the friction cone ``|P_t| <= mu P_n``, ``u`` in its dual, ``P . u = 0``:
no penetration at the step's end (to first order: ``phi + h u_n >= 0``), no impulse at a
separation, sticking or sliding with ``|P_t| = mu P_n`` against the slip. At rest, ``v+ = v =
0`` makes the step the statics ``G + K q - A tau - Q = J^T P / h`` exactly.

The reported contacts (:meth:`HardContactPlant.contacts`) are those of the last step, with the
mean forces ``P / h`` [N] of the step (normal, friction) and ``max(0, -phi)`` as penetration.
Steps without a ball within the margin are PCCPlant's. No damping of the contact itself: an
impact is plastic (the normal velocity goes to zero).

``S`` enters symmetrised, ``(S + S^T) / 2`` (its skew part, from the derivatives of the
Coriolis and gravity terms, is ``O(h)`` of it: the step stays first order), so that ``W`` is
symmetric as PGS needs and ``v+`` is the velocity for which the solver's complementarity
holds (symmetrising ``W`` alone left a sticking contact creeping at 3e-6 m/s in
``HybridPlant``, whose ``W`` spans the rigid robot's and the arm's inertias).

The same solve serves every plant (:class:`RigidContact`): any step that can be written
``S (v+ - v) = h f + J^T P`` with its own ``S`` and ``f`` (``DiscretizedArm``: ``S = M +
h D + h^2 K``, the links' capsules as balls; ``HybridPlant``: ``S = M (I - h a_v - h^2
a_q)``, ``f = M (a + h a_q v)`` of its forward dynamics' derivatives), with its balls'
centres and Jacobians.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import NonFiniteError, ParameterError
from ..model.arm import SoftArm
from ..model.backbone import backbone_points
from .contact import ContactModel, Contacts
from .pcc_plant import MAX_STEP, PCCPlant
from .scene import Proximity, Scene

#: The solver's tolerance on the complementarity and feasibility [m/s, N s].
TOLERANCE = 1e-12


class RigidContact:
    """The rigid contact of balls with a :class:`Scene` in a velocity-level step, solved by
    Pinocchio's PGS on the Delassus matrix (module docstring).

    Args:
        scene: the obstacles; friction: Coulomb ``mu`` >= 0; margin: the gap [m] within
            which a ball is a candidate, >= 0; max_iterations: of the PGS solver.
    """

    def __init__(self, scene: Scene, friction: float, margin: float,
                 max_iterations: int = 1000) -> None:
        if not isinstance(scene, Scene) or not len(scene):
            raise ParameterError(f"hard contact needs a Scene with obstacles, got {scene!r}")
        if not 0 <= margin < math.inf:
            raise ParameterError(f"margin must be a finite number >= 0 [m], got {margin}")
        if not (isinstance(friction, (int, float)) and 0 <= friction < math.inf):
            raise ParameterError(f"friction must be a finite number >= 0, got {friction!r}")
        self.scene, self.friction, self.margin = scene, float(friction), float(margin)
        self._settings = pin.PGSSolverSettings()
        self._settings.max_iterations = int(max_iterations)
        self._settings.solve_ncp = True
        for name in ("absolute_complementarity_tol", "absolute_feasibility_tol"):
            setattr(self._settings, name, TOLERANCE)
        self._solver = pin.PGSConstraintSolver()
        self._model = pin.Model()  # the point contacts' size and friction are all PGS reads

    def candidates(self, centre: np.ndarray, radius: np.ndarray) -> Proximity | None:
        """The pairs of the balls of ``radius`` (k,) [m] at ``centre`` (k, 3) [m] and the
        obstacles within the margin (:meth:`~.scene.Scene.query`), None if there is none."""
        prox = self.scene.query(centre, radius, self.margin)
        return prox if len(prox.sphere) else None

    def step(self, S: np.ndarray, f: np.ndarray, v: np.ndarray, h: float, prox: Proximity,
             centre: np.ndarray, linear: np.ndarray, radius: np.ndarray, segment: np.ndarray,
             fraction: np.ndarray) -> tuple[np.ndarray, Contacts]:
        """``(v+, contacts)`` of the step ``S (v+ - v) = h f + J^T P`` (``S`` (m, m), ``f``,
        ``v`` (m,), ``h`` [s]) with the impulses ``P`` of the candidate pairs ``prox``
        (:meth:`candidates`) of the balls of ``radius`` (k,) [m] at ``centre`` (k, 3) [m],
        Jacobians ``linear`` (k, 3, m), on the arm at ``segment``, ``fraction``."""
        k, m = len(prox.sphere), len(v)
        # contact frames: z along the normal
        frames = np.array([pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), n).matrix()
                           for n in prox.normal])
        Jp = linear[prox.sphere]
        J = np.einsum("kab,kbm->kam", frames.transpose(0, 2, 1), Jp).reshape(3 * k, m)
        # symmetric S, so that W is as PGS needs and v+ the velocity its solution holds for
        X = np.linalg.solve(0.5 * (S + S.T), np.column_stack([f, J.T]))
        v_free, SJ = v + h * X[:, 0], X[:, 1:]  # and S^-1 J^T
        W = J @ SJ
        g = J @ v_free
        g[2::3] += prox.distance / h
        P = self._solve(W, g, k)
        P3 = P.reshape(k, 3)
        world = np.einsum("kab,kb->ka", frames, P3) / h  # mean force of the step [N]
        n, r = prox.normal, radius[prox.sphere]
        on = P3[:, 2] > 0.0
        rows = prox.sphere[on]
        out = Contacts((centre[prox.sphere] - r[:, None] * n)[on], n[on], P3[on, 2] / h,
                       (world - (P3[:, 2:] / h) * n)[on], np.maximum(0.0, -prox.distance)[on],
                       prox.obstacle[on], segment[rows], fraction[rows], J.T @ P / h,
                       np.zeros((m, m)), np.zeros((m, m)), Jp[on])
        return v_free + SJ @ P, out

    def _solve(self, W: np.ndarray, g: np.ndarray, k: int) -> np.ndarray:
        """The impulses ``P`` (3 k,) of the Coulomb problem on ``W``, ``g`` (PGS)."""
        models, datas = pin.StdVec_ConstraintModel(), pin.StdVec_ConstraintData()
        for _ in range(k):
            c = pin.PointContactConstraintModel(self._model)
            c.setFriction(self.friction)
            models.append(c)
            datas.append(c.createData())
        result = pin.PGSSolverResult()
        self._solver.solve(pin.DelassusOperatorDense(W), g, models, datas, self._settings,
                           result)
        P = np.zeros(3 * k)
        result.retrievePrimalSolution(P)
        return P


class HardContactPlant(PCCPlant):
    """PCCPlant whose ``scene`` is rigid (module docstring).

    Args:
        arm, max_step: as :class:`PCCPlant`.
        scene: the obstacles.
        friction: Coulomb ``mu`` >= 0.
        margin: gap [m] within which a ball is a contact candidate (default: its radius).
        max_iterations: of the PGS solver.
        **loads: ``tip_force``, ``wrenches``, ``loads`` as :class:`PCCPlant`.
    """

    def __init__(self, arm: SoftArm, max_step: float = MAX_STEP, *, scene: Scene,
                 friction: float = 0.5, margin: float | None = None,
                 max_iterations: int = 1000, **loads: object) -> None:
        self.rigid = RigidContact(scene, friction, float(
            arm.radii.max() if margin is None else margin), max_iterations)
        model = ContactModel.for_arm(arm, friction=friction, dissipation=0.0)
        super().__init__(arm, max_step, scene=scene, contact=model, **loads)
        self._last = Contacts.none(self.arm.nq)

    @property
    def margin(self) -> float:
        """The candidates' gap [m]."""
        return self.rigid.margin

    def contacts(self) -> Contacts:
        """The contacts of the last step (module docstring)."""
        return self._last

    def energy(self) -> float:
        """Kinetic + gravity + elastic energy [J] (rigid contacts store none)."""
        s = self.arm.evaluate(self.q, self.v)
        return s.kinetic_energy + s.potential_energy

    def _attempt(self, q: np.ndarray, v: np.ndarray, h: float
                 ) -> tuple[np.ndarray, np.ndarray, float, float]:
        sf = self.contact.surface
        pts = backbone_points(self.arm, q, sf.segment, sf.fraction)
        prox = self.rigid.candidates(pts.position, sf.radius)
        if prox is None:
            self._last = Contacts.none(self.arm.nq)
            return super()._attempt(q, v, h)
        try:
            s = self.arm.evaluate(q, v)
            dIDq, dIDv, B = s.inverse_dynamics_derivatives(np.zeros(self.arm.nq))
            Rq = dIDq + s.K + s.damping_derivative() - s.actuation_derivative(self.tau_a)
            Rv = dIDv + s.D
            Q = self.loads.generalised(self.time, q, v) if self.loads else 0.0
            rhs = s.A @ self.tau_a - s.K @ q - s.D @ v - s.h + Q - h * (Rq @ v)
            vn, self._last = self.rigid.step(B + h * Rv + h * h * Rq, rhs, v, h, prox,
                                             pts.position, pts.linear, sf.radius, sf.segment,
                                             sf.fraction)
            qn = q + h * vn
        except (NonFiniteError, np.linalg.LinAlgError, ValueError):
            return q, v, math.inf, math.nan
        if not (np.isfinite(qn).all() and np.isfinite(vn).all()):
            return q, v, math.inf, math.nan
        bend = float(np.linalg.norm(self.arm.layout.pairs(qn), axis=-1).max())
        return qn, vn, 0.0, bend
