"""One evaluation of an arm at a state ``(q, qd)``: :class:`ArmState`.

Built by :meth:`SoftArm.evaluate <pcc_pin.model.arm.SoftArm.evaluate>`. The map ``xi = m(q)``,
``Jm qd`` and ``dJm/dt qd`` are evaluated at once (which also checks ``q`` and ``qd``); every
other quantity is computed by the first access that needs it, by the cheapest algorithm that
gives it, and kept: ``state.B`` and ``state.G`` come from one ``computeJointJacobians`` (the
augmented robots carry point masses only, so no CRBA), which also gives ``state.J`` and
``state.tip`` if asked next; ``state.h = C qd + G`` is one RNEA. :attr:`ArmState.computed`
lists what has run, in order (like pink's ``Configuration``).

Arrays handed out are the state's own, marked read-only: copy them to modify. A state stays
valid while other states of the same arm are evaluated (each keeps its own work array; the
arm's Pinocchio ``Data`` is scratch that every access recomputes what it reads from, except
``J``/``tip`` straight after ``B``, guarded by a stamp).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..validation import kernel_vector
from .loads import Wrenches, wrench_vector
from .stepper import PlantStepper

if TYPE_CHECKING:
    from .arm import SoftArm


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)  # (cheaper than a.flags.writeable = False)
    return a


class ArmState:
    """The arm's model quantities at ``(q, qd)``, each computed once, on first use.

    Attributes (lazy; units for angles in rad):
        q, dq: the state (copies).
        xi, xi_velocity, xi_drift: ``m(q)``, ``Jm qd``, ``dJm/dt qd`` of the augmented robot.
        Jm, dJm: ``dm/dq`` and ``dJm/dt``, (nv, nq).
        B [kg m^2], G [N m], h = C qd + G [N m], C (Coriolis matrix, Christoffel form).
        A: actuation, ``A tau_a`` the generalised force of the segment moments; D: damping
        [N m s/rad]; K: stiffness [N m/rad] (the arm's, constant).
        tip [m], J (3, nq) [m/rad], tip_bias = ``dJ/dt qd`` [m/s^2]: the tip ``S_n``.

    Methods take what the state lacks: :meth:`inverse_dynamics` (``qdd``),
    :meth:`forward_dynamics` (``tau_a``), their derivatives, :meth:`feedforward` (eq. 17's
    model part), :meth:`solve_actuation`, :meth:`step` (the plant's implicit step).
    """

    __slots__ = ("arm", "_q", "_dq", "_e", "_W", "_views", "_c", "_stamp")

    def __init__(self, arm: SoftArm, q: object, dq: object | None = None) -> None:
        e = arm._engine
        self.arm, self._e = arm, e
        W = e.new_work()
        # the state's own copies, converted once here (checked by the kernel, by name)
        self._q = kernel_vector(q)
        self._dq = e.zero.copy() if dq is None else kernel_vector(dq)
        e.inputs(W, self._q, self._dq, e.zero, given=(q, dq, None))
        self._W = W
        self._views = e.views(W)
        self._c: dict[str, object] = {"map": None}
        self._stamp = -1

    def __repr__(self) -> str:
        return (f"ArmState(n_segments={self.arm.n_segments}, "
                f"coordinates={self.arm.coordinates!r}, computed={self.computed})")

    @property
    def q(self) -> np.ndarray:
        """The configuration (the state's copy, read-only)."""
        return _frozen(self._q.view())

    @property
    def dq(self) -> np.ndarray:
        """The velocity (the state's copy, read-only)."""
        return _frozen(self._dq.view())

    @property
    def computed(self) -> tuple[str, ...]:
        """What has been evaluated so far, in order: ``map`` (``xi``, ``Jm qd``,
        ``dJm/dt qd``), ``jacobians`` (``Jm``, ``dJm/dt``), ``rnea`` (``h``), ``mass``
        (``computeJointJacobians``: ``B``, ``G``), ``tip`` (``tip``, ``J``), ``tip_bias``
        (``forwardKinematics`` with accelerations), ``coriolis`` (``crba`` +
        ``computeCoriolisMatrix``), ``impedance`` (``A``, ``D``), and the keys of method
        results kept for their last arguments (``forward_dynamics``)."""
        return tuple(self._c)

    # -- the map -------------------------------------------------------------------------------
    @property
    def xi(self) -> np.ndarray:
        """``m(q)``, Pinocchio configuration of the augmented robot (a view, read-only)."""
        return _frozen(self._views[0].view())

    @property
    def xi_velocity(self) -> np.ndarray:
        """``Jm qd`` (nv,)."""
        return _frozen(self._views[1].view())

    @property
    def xi_drift(self) -> np.ndarray:
        """``dJm/dt qd`` (nv,)."""
        return _frozen(self._views[2].view())

    def _jacobians(self) -> tuple[np.ndarray, np.ndarray]:
        out = self._c.get("jacobians")
        if out is None:
            e = self._e
            Jm, dJm = e.kernels.e_jacobians(e.chart_id, self._q, self._dq, self._W)
            out = self._c["jacobians"] = (_frozen(Jm), _frozen(dJm))
        return out  # type: ignore[return-value]

    @property
    def Jm(self) -> np.ndarray:
        """``Jm = dm/dq`` (nv, nq), closed form."""
        return self._jacobians()[0]

    @property
    def dJm(self) -> np.ndarray:
        """``dJm/dt`` at ``qd`` (nv, nq), closed form."""
        return self._jacobians()[1]

    # -- dynamics ------------------------------------------------------------------------------
    @property
    def h(self) -> np.ndarray:
        """``C(q, qd) qd + G(q)`` [N m]: ``Jm^T RNEA(xi, Jm qd, dJm/dt qd)``."""
        h = self._c.get("rnea")
        if h is None:
            e = self._e
            h = self._c["rnea"] = _frozen(e.pullback(self._q, e.rnea(*self._views), self._W))
        return h  # type: ignore[return-value]

    def _mass(self) -> tuple[np.ndarray, np.ndarray]:
        out = self._c.get("mass")
        if out is None:
            B, G, self._stamp = self._e.mass(self._q, self._W, self._views[0])
            out = self._c["mass"] = (_frozen(B), _frozen(G))
        return out  # type: ignore[return-value]

    @property
    def B(self) -> np.ndarray:
        """``B(q) = Jm^T B_xi Jm`` [kg m^2] (no inertia floor)."""
        return self._mass()[0]

    @property
    def G(self) -> np.ndarray:
        """``G(q) = Jm^T G_xi`` [N m]."""
        return self._mass()[1]

    @property
    def C(self) -> np.ndarray:
        """``C(q, qd) = Jm^T (B_xi dJm/dt + C_xi Jm)`` (Christoffel form: ``dB/dt - 2C`` is
        skew-symmetric), from ``crba`` and ``computeCoriolisMatrix``."""
        C = self._c.get("coriolis")
        if C is None:
            e = self._e
            xi, v, _ = self._views
            e.touch()
            pin.crba(e.model, e.data, xi)
            pin.computeCoriolisMatrix(e.model, e.data, xi, v)
            C = self._c["coriolis"] = _frozen(
                e.kernels.e_coriolis(e.chart_id, self._q, self._dq, self._W, e.MT1, e.C1))
        return C  # type: ignore[return-value]

    @property
    def K(self) -> np.ndarray:
        """The stiffness matrix [N m/rad] (constant, the arm's)."""
        return self.arm._K_frozen

    def _impedance(self) -> tuple[np.ndarray, ...]:
        out = self._c.get("impedance")
        if out is None:
            A, D, _, dD, _ = self._e.impedance(self._q, self._dq, self._e.zero)
            out = self._c["impedance"] = (_frozen(A), _frozen(D), _frozen(dD))
        return out  # type: ignore[return-value]

    @property
    def A(self) -> np.ndarray:
        """``A(q)`` (nq, nq), block-diagonal: ``A tau_a`` is the generalised force of the
        segment moments (x, y in ``S_{i-1}``)."""
        return self._impedance()[0]

    @property
    def D(self) -> np.ndarray:
        """``D(q)`` [N m s/rad] (eq. 14; the arm's constant one where the chart's is)."""
        D = self.arm._D_frozen
        return self._impedance()[1] if D is None else D

    def damping_derivative(self) -> np.ndarray:
        """``d(D(q) qd)/dq`` [N m s/rad^2] (zero in theta_xy)."""
        return self._impedance()[2]

    def actuation_derivative(self, tau_a: object) -> np.ndarray:
        """``d(A(q) tau_a)/dq`` (nq, nq) [N m/rad], closed form."""
        return self._e.impedance(self._q, self._dq, tau_a)[2]

    def solve_actuation(self, u: object, eps: float = 0.0) -> np.ndarray:
        """``tau_a`` with ``A(q) tau_a = u`` [N m]; ``eps`` regularises ``A``'s singular
        factor (theta = 0 in phi_theta, theta = pi in theta_xy; ``kernels.e_solve_actuation``;
        0: exact). A twisting arm's rows of psi are not actuated: the pairs' rows are solved,
        ``u``'s psi entries ignored and ``tau_a``'s zero."""
        e = self._e
        out = np.empty(e.m)
        e.check(e.kernels.e_solve_actuation(e.chart_id, e.d, e.twist_slot, self._q, u,
                                            float(eps), out),
                ("q", "", "", "u"), (self._q, None, None, u))
        return out

    def external_force(self, tip_force: object = None, wrenches: Wrenches | None = None
                       ) -> np.ndarray:
        """``Q = J^T tip_force + sum_i J_i^T w_i`` [N m; N on ``delta_L``] of world loads
        (:mod:`~pcc_pin.model.loads`; ``kernels.e_wrenches``)."""
        w = wrench_vector(self.arm.n_segments, tip_force, wrenches)
        return np.zeros(self.arm.nq) if w is None else self._loads(w, 0)[0]

    def _loads(self, w: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
        e = self._e
        if self._stamp != e.stamp:
            self._stamp = e.joint_jacobians(self._views[0])
        return e.loads(self._q, self._W, w, order)

    def inverse_dynamics(self, ddq: object, *, tip_force: object = None,
                         wrenches: Wrenches | None = None) -> np.ndarray:
        """``B qdd + C qd + G - Q`` [N m] (one RNEA; ``h`` if ``qdd`` is zero; ``Q`` of the
        world loads, :meth:`external_force`)."""
        e = self._e
        ddq = e.vector(ddq, "ddq")
        w = wrench_vector(self.arm.n_segments, tip_force, wrenches)
        if not ddq.any():
            tau = self.h.copy()
        else:
            e.inputs(e.W, self._q, self._dq, ddq)
            tau = e.pullback(self._q, e.rnea(e.xi, e.v, e.a), e.W)
        if w is not None:
            tau -= self._loads(w, 0)[0]
        return tau

    def forward_dynamics(self, tau_a: object, h: float = 0.0, *, tip_force: object = None,
                         wrenches: Wrenches | None = None) -> np.ndarray:
        """``qdd`` of (16), with the chart's inertia floor; with ``h > 0`` [s] the implicit
        step's ``(B + h D + h^2 K) qdd = A tau_a + Q - C qd - G - K (q + h qd) - D qd``
        (``kernels.e_forward``; ``Q`` of the world loads, :meth:`external_force`). Kept for
        the last ``(tau_a, h)`` without loads; fills ``B``, ``G``, ``h``."""
        w = wrench_vector(self.arm.n_segments, tip_force, wrenches)
        if w is not None:
            return _frozen(self._e.forward(self._q, self._dq, tau_a, h, self._W, self._views,
                                           w)[0])
        return _frozen(self._forward(tau_a, h)[0].view())

    def _forward(self, tau_a: object, h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(qdd, tau_a)`` of :meth:`forward_dynamics` without loads (the cached, writable
        array, and the state's copy of ``tau_a``, checked by the kernel)."""
        last = self._c.get("forward_dynamics")
        if last is not None and last[1] == h and np.array_equal(last[0], tau_a):
            return last[2], last[0]
        tau = kernel_vector(tau_a)
        qdd, B, G, hb, self._stamp, _ = self._e.forward(self._q, self._dq, tau, h, self._W,
                                                        self._views)
        self._c.setdefault("mass", (_frozen(B), _frozen(G)))
        self._c.setdefault("rnea", _frozen(hb))
        self._c["forward_dynamics"] = (tau, h, qdd)
        return qdd, tau

    def inverse_dynamics_derivatives(self, ddq: object, *, tip_force: object = None,
                                     wrenches: Wrenches | None = None
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(dtau_dq, dtau_dv, B)`` of :meth:`inverse_dynamics` (``SoftArm``'s method)."""
        e = self._e
        w = wrench_vector(self.arm.n_segments, tip_force, wrenches)
        return e.id_derivatives(self._q, self._dq, ddq, w)

    def forward_dynamics_derivatives(self, tau_a: object, h: float = 0.0, *,
                                     tip_force: object = None,
                                     wrenches: Wrenches | None = None
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(ddq_dq, ddq_dv, ddq_dtau)`` of :meth:`forward_dynamics` (same ``h``, loads)."""
        e = self._e
        w = wrench_vector(self.arm.n_segments, tip_force, wrenches)
        if w is None:
            qdd, tau = self._forward(tau_a, h)
            return e.fd_derivatives(self._q, self._dq, qdd, tau, h)
        qdd, *_, dQ = e.forward(self._q, self._dq, tau_a, h, self._W, self._views, w, 1)
        return e.fd_derivatives(self._q, self._dq, qdd.copy(), tau_a, h, dQ)

    def feedforward(self, dq_des: object, ddq_des: object) -> np.ndarray:
        """``B qdd_d + C(q, qd) qd_d + G`` [N m], the model part of eq. (17), by polarisation
        (``SoftArm.feedforward``): two RNEAs, no Coriolis matrix."""
        return self._e.feedforward(self._q, self._dq, dq_des, ddq_des)

    def step(self, tau_a: object, h: float) -> tuple[np.ndarray, np.ndarray, float, float]:
        """``(q+, qd+, err, bend)`` after ``h`` [s] under ``tau_a``: one step of the four-stage
        Rosenbrock-W method of ``PCCPlant`` (RA34PW2, ``kernels.e_plant_jacobian``: one
        ``computeRNEADerivatives``, one LU, three forward dynamics); ``err`` [rad] estimates
        the step's local error against the embedded second-order solution (``PCCPlant``'s
        norm, velocities included; inf if the step is not finite), ``bend`` [rad] is the
        largest ``|(theta_x, theta_y)|`` of ``q+`` (theta_xy)."""
        e = self._e
        tau = e.vector(tau_a, "tau_a")
        if e.stepper is None:
            e.stepper = PlantStepper(self.arm)
        return e.stepper.step(self._q, self._dq, tau, float(h))

    # -- energy --------------------------------------------------------------------------------
    @property
    def kinetic_energy(self) -> float:
        """``qd^T B qd / 2`` [J]."""
        if "mass" in self._c:
            return float(0.5 * self._dq @ self.B @ self._dq)
        e = self._e
        e.touch()
        return float(pin.computeKineticEnergy(e.model, e.data, self._views[0], self._views[1]))

    @property
    def potential_energy(self) -> float:
        """Gravity plus elastic energy ``q^T K q / 2`` [J]."""
        e = self._e
        e.touch()
        return float(pin.computePotentialEnergy(e.model, e.data, self._views[0])
                     + 0.5 * self._q @ self.K @ self._q)

    # -- the tip -------------------------------------------------------------------------------
    def _tip(self) -> tuple[np.ndarray, np.ndarray]:
        out = self._c.get("tip")
        if out is None:
            e = self._e
            if self._stamp != e.stamp:
                self._stamp = e.joint_jacobians(self._views[0])
            p, J = e.tip_jacobian(self._q, self._W)
            out = self._c["tip"] = (_frozen(p), _frozen(J))
        return out  # type: ignore[return-value]

    @property
    def tip(self) -> np.ndarray:
        """World position of ``S_n``'s origin [m]."""
        return self._tip()[0]

    @property
    def J(self) -> np.ndarray:
        """``J = J_xi Jm`` (3, nq): linear velocity of the tip in the world per ``qd``."""
        return self._tip()[1]

    @property
    def tip_bias(self) -> np.ndarray:
        """``dJ/dt qd`` [m/s^2]: the tip's acceleration at ``qdd = 0``."""
        b = self._c.get("tip_bias")
        if b is None:
            e = self._e
            e.touch()
            pin.forwardKinematics(e.model, e.data, *self._views)
            acc = pin.getFrameClassicalAcceleration(e.model, e.data, e.tip_frame,
                                                    pin.LOCAL_WORLD_ALIGNED)
            b = self._c["tip_bias"] = _frozen(acc.linear.copy())
        return b  # type: ignore[return-value]

    def tip_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """``(J, dJ/dt qd)`` of the tip (what second-order CLIK needs)."""
        return self.J, self.tip_bias

