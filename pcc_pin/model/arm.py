r"""A multi-segment PCC soft arm: its augmented rigid robot and its reduced dynamics.

The reduced model (eqs. 12-16), with ``Jm = dm/dq`` and everything of the augmented robot
(``xi = m(q)``) from Pinocchio:

.. math::

    B(q) &= J_m^T B_\xi(\xi) J_m                                \quad [\mathrm{kg\,m^2}] \\
    C(q, \dot q) &= J_m^T \big(B_\xi \dot J_m + C_\xi(\xi, J_m \dot q) J_m\big) \\
    G(q) &= J_m^T G_\xi(\xi)                                     \quad [\mathrm{N\,m}] \\
    J(q) &= J_\xi(\xi) J_m \quad \text{(tip linear velocity Jacobian [m])} \\
    B \ddot q + C \dot q + G + K q + D(q) \dot q &= A(q) \tau_a   \qquad (16)

so the whole inverse dynamics is one RNEA on the augmented robot:
``B qdd + C qd + G = Jm^T RNEA(xi, Jm qd, Jm qdd + dJm/dt qd)``; the augmented robots carry
point masses only, so ``B`` and ``G`` come from one ``computeJointJacobians`` instead of a
CRBA. The map and everything around the Pinocchio calls run in compiled kernels
(:mod:`pcc_pin.model.kernels`, loaded when the first arm is built).

Several quantities at one state: :meth:`SoftArm.evaluate` returns an
:class:`~pcc_pin.model.state.ArmState` that computes each once. The one-shot methods below
(``mass_matrix(q)``, ``inverse_dynamics(q, dq, ddq)``, ...) run the same kernels directly,
without the state's bookkeeping (about a microsecond, a third of an RNEA at three segments).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import ParameterError
from ..validation import as_transform, as_vector, per_segment
from .charts import Chart, Coordinates, chart_for, get_chart
from .engine import MEMORY_FRACTION, Engine, available_memory, data_bytes
from .kinematics import chain_frames
from .layout import Layout
from .loads import Wrenches, wrench_vector
from .state import ArmState
from .torsion import torsion_arguments, torsion_parameters

#: Largest difference [m, or 1 for the rotation] accepted between a plant's or a recording's
#: ``S_0`` and ``arm.base`` (:meth:`SoftArm.check_base`).
BASE_TOLERANCE = 1e-6


class SoftArm:
    """A chain of ``n`` constant-curvature segments.

    Args:
        n_segments: number of segments ``n`` (>= 1).
        length: segment length(s) ``L_i`` [m], a number or ``n`` numbers, > 0.
        mass: segment mass(es) ``mu_i`` [kg], > 0.
        stiffness: ``k_i`` [N m / rad], >= 0 (elastic energy ``k theta^2 / 2``).
        damping: ``beta_i`` [N m s / rad], >= 0.
        base: 4x4 world placement of ``S_0`` (identity: z up).
        gravity: world gravity [m / s^2].
        coordinates: ``"phi_theta"`` (the paper's) or ``"theta_xy"`` (curvature vector); see
            :mod:`pcc_pin.model.charts` and ``docs/model.md``.
        extensible: segments that elongate: a third coordinate ``delta_L_i`` [m] per segment
            (length ``L_i + delta_L_i``; the augmented robot's prismatic joints carry
            ``b = (L_i + delta_L_i) beta(theta_i)``), a third entry of ``tau_a,i``, the axial
            force [N] (see :mod:`pcc_pin.model.layout`).
        axial_stiffness: ``ka_i`` [N/m], >= 0, elastic energy ``ka delta_L^2 / 2``
            (extensible arms only).
        axial_damping: ``ba_i`` [N s/m], >= 0 (extensible arms only).
        payload: a point mass [kg] >= 0 at the tip ``S_n``'s origin (a carried load).
        radius: ``r_i`` [m] > 0, the segments' surfaces: tubes of that radius about the
            backbone (contact, :mod:`pcc_pin.sim.contact`; default ``L_i / 10``, the
            slenderness of the pneumatic segments of the paper).
        twist, torsional_stiffness, torsional_damping, polar_inertia: segments that twist by
            ``psi_i`` [rad] (a last coordinate, passive), ``kt_i`` [N m/rad], ``bt_i``
            [N m s/rad], ``J_i`` [kg m^2] (:mod:`~pcc_pin.model.torsion`, ``docs/model.md``).

    Attributes:
        chart: the :class:`~pcc_pin.model.charts.Chart` of ``coordinates``: everything that
            depends on the coordinates (conversions, regularisations, ``A^-1``), on the arm's
            full ``q`` (an :class:`~pcc_pin.model.charts.ExtensibleChart` when extensible).
        layout: the :class:`~pcc_pin.model.layout.Layout`: where each segment's coordinates
            sit in ``q`` (``nq = layout.nq``: ``2 n``, or ``3 n`` when extensible).
        model, data: the augmented robot's Pinocchio model and its data (scratch: every
            method overwrites it).

    Raises:
        ParameterError: a parameter out of range, or an arm whose Pinocchio data would take
            more than :data:`~pcc_pin.model.engine.MEMORY_FRACTION` of the memory available
            (about 32 nv^3 bytes, nv = 10 n or 11 n; the message gives the estimate).
    """

    def __init__(
        self,
        n_segments: int,
        length: float | Sequence[float],
        mass: float | Sequence[float],
        stiffness: float | Sequence[float] = 0.0,
        damping: float | Sequence[float] = 0.0,
        *,
        base: np.ndarray | None = None,
        gravity: Sequence[float] = (0.0, 0.0, -9.81),
        coordinates: Coordinates = "phi_theta",
        extensible: bool = False,
        axial_stiffness: float | Sequence[float] = 0.0,
        axial_damping: float | Sequence[float] = 0.0,
        payload: float = 0.0,
        radius: float | Sequence[float] | None = None,
        twist: bool = False,
        torsional_stiffness: float | Sequence[float] = 0.0,
        torsional_damping: float | Sequence[float] = 0.0,
        polar_inertia: float | Sequence[float] | None = None,
    ) -> None:
        if isinstance(n_segments, bool) or not isinstance(n_segments, (int, np.integer)):
            raise ParameterError(f"n_segments must be a positive integer, got {n_segments!r}")
        if n_segments < 1:
            raise ParameterError(f"n_segments must be >= 1, got {n_segments}")
        self._bend: Chart = get_chart(coordinates)  # the pairs' chart (model building)
        n = int(n_segments)
        self.n_segments = n
        if not isinstance(extensible, (bool, np.bool_)):
            raise ParameterError(f"extensible must be True or False, got {extensible!r}")
        if not isinstance(twist, (bool, np.bool_)):
            raise ParameterError(f"twist must be True or False, got {twist!r}")
        self.layout = Layout(n, bool(extensible), bool(twist))
        self.chart: Chart = chart_for(coordinates, n, self.layout.extensible, self.layout.twist)
        self.extensible, self.twist = self.layout.extensible, self.layout.twist
        self.nq = self.layout.nq
        self.lengths = per_segment(length, n, "length", positive=True)
        self.masses = per_segment(mass, n, "mass", positive=True)
        self.stiffnesses = per_segment(stiffness, n, "stiffness", positive=False)
        self.dampings = per_segment(damping, n, "damping", positive=False)
        self.axial_stiffnesses = per_segment(axial_stiffness, n, "axial_stiffness [N/m]",
                                             positive=False)
        self.axial_dampings = per_segment(axial_damping, n, "axial_damping [N s/m]",
                                          positive=False)
        if not self.extensible and (self.axial_stiffnesses.any() or self.axial_dampings.any()):
            raise ParameterError("axial_stiffness and axial_damping need extensible=True")
        self.payload = float(per_segment(payload, 1, "payload [kg]", positive=False)[0])
        self._radius = None if radius is None else per_segment(radius, n, "radius [m]",
                                                               positive=True)
        self.radii = 0.1 * self.lengths if self._radius is None else self._radius
        kt, bt, self._polar, self.polar_inertias = torsion_parameters(
            self.twist, n, torsional_stiffness, torsional_damping, polar_inertia, self.masses,
            self.radii)
        self.torsional_stiffnesses, self.torsional_dampings = kt, bt
        self.base = np.eye(4) if base is None else as_transform(base, "base")
        self.gravity_vector = as_vector(gravity, 3, "gravity")
        self.coordinates: Coordinates = self._bend.name  # type: ignore[assignment]
        self._check_memory()
        self.model: pin.Model = self._bend.build_model(self.lengths, self.masses, self.base,
                                                       self.payload, self.polar_inertias)
        self.model.gravity.linear = self.gravity_vector
        self._tip_frame = self.model.getFrameId(f"S{n}")
        self._K = self.layout.block_diagonal(
            self._bend.stiffness_blocks(self.stiffnesses.tolist()), self.axial_stiffnesses,
            self.torsional_stiffnesses)
        self._K_frozen = self._K.copy()
        self._K_frozen.setflags(write=False)
        impedance = np.column_stack([self.stiffnesses, self.dampings, self.axial_stiffnesses,
                                     self.axial_dampings, kt, bt])
        self._engine = Engine(self._bend.kernel_id, self.model, self.layout.per_segment,
                              self.lengths, self.masses, self.gravity_vector, impedance,
                              self.layout.join(self._bend.inertia_floor(self.masses,
                                                                        self.lengths)),
                              self.payload, self._tip_frame, self.polar_inertias)
        self.data: pin.Data = self._engine.data
        self._D_frozen: np.ndarray | None = None
        if self._bend.constant_damping:
            self._D_frozen = self.damping_matrix(np.zeros(self.nq)).copy()
            self._D_frozen.setflags(write=False)

    def _check_memory(self) -> None:
        """Refuse an arm whose ``pin.Data`` would not fit (before allocating anything)."""
        nv, njoints = self._bend.model_size(self.n_segments)
        need, avail = data_bytes(nv, njoints), available_memory()
        if need > MEMORY_FRACTION * avail:
            raise ParameterError(
                f"n_segments = {self.n_segments} is too many for this machine: the augmented "
                f"robot (nv = {nv}) needs about {need / 2 ** 30:.1f} GiB of Pinocchio data "
                f"(32 nv^3 bytes), more than {MEMORY_FRACTION:.0%} of the "
                f"{avail / 2 ** 30:.1f} GiB available")

    # -- construction helpers ---------------------------------------------------------------
    def __repr__(self) -> str:
        extra = ""
        if self.extensible:
            extra += (f", extensible=True, axial_stiffness={self.axial_stiffnesses.tolist()}, "
                      f"axial_damping={self.axial_dampings.tolist()}")
        if self.twist:
            extra += (f", twist=True, torsional_stiffness={self.torsional_stiffnesses.tolist()}"
                      f", torsional_damping={self.torsional_dampings.tolist()}")
        if self.payload:
            extra += f", payload={self.payload!r}"
        return (f"SoftArm(n_segments={self.n_segments}, length={self.lengths.tolist()}, "
                f"mass={self.masses.tolist()}, stiffness={self.stiffnesses.tolist()}, "
                f"damping={self.dampings.tolist()}, coordinates={self.coordinates!r}{extra})")

    def replace(self, **changes: object) -> SoftArm:
        """A copy with some constructor arguments changed (e.g. identified stiffness)."""
        kwargs: dict[str, object] = dict(
            n_segments=self.n_segments, length=self.lengths, mass=self.masses,
            stiffness=self.stiffnesses, damping=self.dampings, base=self.base,
            gravity=self.gravity_vector, coordinates=self.coordinates,
            extensible=self.extensible, axial_stiffness=self.axial_stiffnesses,
            axial_damping=self.axial_dampings, payload=self.payload, radius=self._radius,
            **torsion_arguments(self, self._polar, changes))
        if changes.get("extensible") is False:  # dropping the elongation drops its impedance
            kwargs.update(axial_stiffness=0.0, axial_damping=0.0)
        kwargs.update(changes)
        return SoftArm(**kwargs)  # type: ignore[arg-type]

    def with_coordinates(self, coordinates: Coordinates) -> SoftArm:
        """This arm in ``coordinates`` (itself if it is in them already)."""
        if get_chart(coordinates) is self._bend:
            return self
        return self.replace(coordinates=coordinates)

    def check_base(self, frame: object, source: str) -> None:
        """Raise :class:`ParameterError` unless ``frame`` (a 4x4 ``S_0`` seen by ``source``, e.g.
        "the plant") is :attr:`base` within :data:`BASE_TOLERANCE`."""
        S0 = np.asarray(frame, dtype=float)
        if S0.shape != (4, 4) or not np.all(np.abs(S0 - self.base) <= BASE_TOLERANCE):
            raise ParameterError(f"{source}'s S_0 differs from arm.base: build the arm with "
                             f"base={np.round(S0, 6).tolist()} (arm.base = "
                             f"{np.round(self.base, 6).tolist()})")

    def urdf(self) -> str:
        """URDF text of the augmented robot (always Table I's chain, with the base and the
        payload; extensible arms widen the prismatic limits, see :mod:`pcc_pin.model.urdf`)."""
        from .urdf import augmented_urdf

        return augmented_urdf(self.lengths, self.masses, self.base, payload=self.payload,
                              extensible=self.extensible, polar=self.polar_inertias)

    # -- evaluation ---------------------------------------------------------------------------
    def evaluate(self, q: object, dq: object | None = None) -> ArmState:
        """Everything of the model at ``(q, qd)`` (default ``qd = 0``), each quantity computed
        once on first use: see :class:`~pcc_pin.model.state.ArmState`."""
        return ArmState(self, q, dq)

    def _map(self, q: object, dq: object | None = None, ddq: object | None = None) -> tuple:
        """Fill the scratch work array at ``(q, dq, ddq)`` (zeros by default)."""
        e = self._engine
        return e.inputs(e.W, q, e.zero if dq is None else dq, e.zero if ddq is None else ddq)

    # -- kinematics -------------------------------------------------------------------------
    def augmented_configuration(self, q: object) -> np.ndarray:
        """``xi = m(q)`` (eqs. 6-10), shape ``(model.nq,)``."""
        self._map(q)
        return self._engine.xi.copy()

    def augmented_jacobian(self, q: object) -> np.ndarray:
        """``Jm = dm/dq``, shape ``(model.nv, nq)`` (closed form)."""
        q, dq, _ = self._map(q)
        e = self._engine
        return e.kernels.e_jacobians(e.chart_id, q, dq, e.W)[0]

    def augmented_jacobian_dot(self, q: object, dq: object) -> np.ndarray:
        """``dJm/dt`` at ``(q, dq)``, shape ``(model.nv, nq)`` (closed form)."""
        q, dq, _ = self._map(q, dq)
        e = self._engine
        return e.kernels.e_jacobians(e.chart_id, q, dq, e.W)[1]

    def frames(self, q: object) -> list[np.ndarray]:
        """World 4x4 transforms of ``S_0 .. S_n`` (closed-form arcs, eqs. 1-4, of lengths
        ``L_i + delta_L_i``)."""
        q = as_vector(q, self.nq, "q")
        c = self._bend.to_curvature(self.layout.bending(q))
        return chain_frames(c, self.segment_lengths(q).tolist(), self.base,
                            self.layout.twists(q) if self.twist else None)

    def segment_lengths(self, q: object) -> np.ndarray:
        """``L_i + delta_L_i`` [m] at ``q`` (the rest lengths when inextensible).

        Raises:
            ParameterError: an elongation with ``L_i + delta_L_i <= 0``.
        """
        q = as_vector(q, self.nq, "q")
        out = self.lengths + self.layout.elongation(q)
        if not np.all(out > 0):
            raise ParameterError(f"q's elongations delta_L_i [m] must keep every segment's "
                                 f"length L_i + delta_L_i > 0, got lengths {out.tolist()}")
        return out

    def tip(self, q: object) -> np.ndarray:
        """World position of ``S_n``'s origin [m]."""
        return self.frames(q)[-1][:3, 3]

    def tip_jacobian(self, q: object) -> np.ndarray:
        """``J = J_xi Jm``: (3, nq) linear velocity of ``S_n``'s origin in the world."""
        return self.evaluate(q).J.copy()

    # -- dynamics ---------------------------------------------------------------------------
    def mass_matrix(self, q: object) -> np.ndarray:
        """``B(q) = Jm^T B_xi Jm`` [kg m^2 for angles], shape ``(nq, nq)``, from the joint
        Jacobians (the point masses' Jacobians; no CRBA)."""
        e = self._engine
        code = e.k_inputs(e.chart_id, q, e.zero, e.zero, e.W)  # Engine.inputs, inlined
        if code:
            e.check(code, ("q",), (q,))
        return e.mass(q, e.W, e.xi)[0]

    def coriolis_matrix(self, q: object, dq: object) -> np.ndarray:
        """``C(q, qd) = Jm^T (B_xi dJm/dt + C_xi Jm)``; ``dB/dt - 2C`` is skew-symmetric."""
        return self.evaluate(q, dq).C.copy()

    def gravity(self, q: object) -> np.ndarray:
        """``G(q) = Jm^T G_xi`` [N m]."""
        q, _, _ = self._map(q)
        e = self._engine
        e.touch()
        f = pin.computeGeneralizedGravity(self.model, self.data, e.xi)
        return e.pullback(q, f, e.W)

    def inverse_dynamics(self, q: object, dq: object, ddq: object, *,
                         tip_force: object = None, wrenches: Wrenches | None = None
                         ) -> np.ndarray:
        """``B qdd + C qd + G`` in one RNEA on the augmented robot [N m], minus the
        generalised force ``Q = J^T tip_force + sum_i J_i^T w_i`` of world loads
        (:mod:`~pcc_pin.model.loads`; ``tip_force`` (3,) [N] at ``S_n``, ``wrenches``
        ``{i: (f [N], m [N m])}`` at ``S_i``)."""
        if tip_force is not None or wrenches is not None:
            return self.evaluate(q, dq).inverse_dynamics(ddq, tip_force=tip_force,
                                                         wrenches=wrenches)
        e = self._engine
        code = e.k_inputs(e.chart_id, q, dq, ddq, e.W)  # Engine.inputs, inlined (hot path)
        if code:
            e.check(code, ("q", "dq", "ddq"), (q, dq, ddq))
        e.stamp += 1
        out = np.empty(self.nq)
        e.k_pullback(e.chart_id, q, e.pin_rnea(e.model, e.data, e.xi, e.v, e.a), e.W, out)
        return out

    def stiffness_matrix(self) -> np.ndarray:
        """``K`` (constant), shape ``(nq, nq)`` [N m / rad; N/m on ``delta_L``]."""
        return self._K.copy()

    def damping_matrix(self, q: object) -> np.ndarray:
        """``D(q)`` (eq. 14), shape ``(nq, nq)`` [N m s / rad; N s/m on ``delta_L``]."""
        e = self._engine
        return e.impedance(q, e.zero, e.zero)[1]

    def actuation_matrix(self, q: object) -> np.ndarray:
        """``A(q)``: generalised forces of the segment moments ``tau_a`` (virtual work)."""
        e = self._engine
        return e.impedance(q, e.zero, e.zero)[0]

    def actuation_blocks(self, q: object) -> np.ndarray:
        """The bending 2x2 blocks ``A_i`` of :meth:`actuation_matrix`, shape ``(n, 2, 2)``
        (an extensible segment's axial row is 1 and the moments do no work on ``delta_L``)."""
        q = as_vector(q, self.nq, "q")
        return self._bend.actuation_blocks(self.layout.bending(q))

    def forward_dynamics(self, q: object, dq: object, tau_a: object, *,
                         tip_force: object = None, wrenches: Wrenches | None = None
                         ) -> np.ndarray:
        """``qdd`` of (16): ``B qdd = A tau_a + Q - C qd - G - K q - D qd`` (``Q`` of the
        world loads ``tip_force``, ``wrenches``, as in :meth:`inverse_dynamics`).

        Where the chart is singular (``phi_theta`` at ``theta_i = 0``, where ``B`` loses rank
        in phi_i and its row reads 0 = 0), the chart's inertia floor keeps ``B`` invertible
        (``docs/model.md``). Cholesky (LU if a pivot fails).
        """
        if tip_force is not None or wrenches is not None:
            return self.evaluate(q, dq).forward_dynamics(
                tau_a, tip_force=tip_force, wrenches=wrenches).copy()
        e = self._engine
        code = e.k_inputs(e.chart_id, q, dq, e.zero, e.W)  # Engine.inputs, inlined
        if code:
            e.check(code, ("q", "dq"), (q, dq))
        f = e.pin_rnea(e.model, e.data, e.xi, e.v, e.a)
        e.joint_jacobians(e.xi)
        out = np.empty(self.nq * (self.nq + 3))
        e.check(e.e_forward(e.chart_id, q, dq, tau_a, f, e.J1, e.W, e.P, 0.0, e.zero, out),
                ("q", "dq", "", "tau_a"), (q, dq, None, tau_a))
        return out[: self.nq]

    # -- derivatives ----------------------------------------------------------------------------
    def inverse_dynamics_derivatives(self, q: object, dq: object, ddq: object, *,
                                     tip_force: object = None,
                                     wrenches: Wrenches | None = None
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(dtau_dq, dtau_dv, B)``: the derivatives of :meth:`inverse_dynamics`
        ``tau = B qdd + C qd + G - Q`` in ``q``, ``qd`` and ``qdd`` (each (nq, nq)), from one
        ``pin.computeRNEADerivatives`` on the augmented robot pulled back through ``Jm`` and
        the closed-form second and third derivatives of ``m`` (``kernels.id_derivatives``;
        the loads' ``dQ/dq`` from ``kernels.e_wrenches``)."""
        w = wrench_vector(self.n_segments, tip_force, wrenches)
        return self._engine.id_derivatives(q, dq, ddq, w)

    def forward_dynamics_derivatives(self, q: object, dq: object, tau_a: object, *,
                                     tip_force: object = None,
                                     wrenches: Wrenches | None = None
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(ddq_dq, ddq_dv, ddq_dtau)``: the derivatives of :meth:`forward_dynamics`,
        stiffness ``K``, damping ``D(q)``, actuation ``A(q)`` and the loads included
        (``kernels.e_forward_derivatives``; one forward dynamics, one
        ``computeRNEADerivatives``, one Cholesky solve with ``3 nq`` right-hand sides)."""
        if tip_force is not None or wrenches is not None:
            return self.evaluate(q, dq).forward_dynamics_derivatives(
                tau_a, tip_force=tip_force, wrenches=wrenches)
        e = self._engine  # one shot: on the scratch work array, no state kept
        q, dq, _ = self._map(q, dq)
        qdd = e.forward(q, dq, tau_a, 0.0, e.W, (e.xi, e.v, e.a))[0]
        return e.fd_derivatives(q, dq, qdd, tau_a, 0.0)

    def external_force(self, q: object, tip_force: object = None,
                       wrenches: Wrenches | None = None) -> np.ndarray:
        """``Q = J^T tip_force + sum_i J_i^T w_i`` (nq,) [N m; N on ``delta_L``]: the
        generalised force of world loads (:mod:`~pcc_pin.model.loads`)."""
        return self.evaluate(q).external_force(tip_force, wrenches)

    def actuation_derivative(self, q: object, tau_a: object) -> np.ndarray:
        """``d(A(q) tau_a)/dq`` (nq, nq) [N m/rad], closed form."""
        e = self._engine
        return e.impedance(q, e.zero, tau_a)[2]

    def damping_derivative(self, q: object, dq: object) -> np.ndarray:
        """``d(D(q) dq)/dq`` (nq, nq) [N m s/rad^2] (zero in theta_xy)."""
        e = self._engine
        return e.impedance(q, dq, e.zero)[3]

    # -- energy -----------------------------------------------------------------------------
    def kinetic_energy(self, q: object, dq: object) -> float:
        """``qd^T B qd / 2`` [J]."""
        return self.evaluate(q, dq).kinetic_energy

    def potential_energy(self, q: object) -> float:
        """Gravity plus elastic energy ``q^T K q / 2`` [J]."""
        return self.evaluate(q).potential_energy

    # -- control helpers ----------------------------------------------------------------------
    def feedforward(self, q: object, dq: object, dq_des: object, ddq_des: object) -> np.ndarray:
        """``B(q) qdd_des + C(q, qd) qd_des + G(q)`` [N m], the model part of eq. (17).

        ``C`` here is the Christoffel form (Pinocchio's ``C_xi`` is, and ``dJm/dt(u) w`` is
        the Hessian of ``m``), so ``C(q, u) w`` is symmetric in ``(u, w)`` and follows from the
        quadratic ``C(q, u) u`` by polarisation. With ``ID(u, a) = B a + C(q, u) u + G``:

            B qdd_d + C(q, qd) qd_d + G = ID((qd + qd_d)/2, qdd_d) - ID((qd - qd_d)/2, 0) + G

        two RNEAs on the augmented robot (the second without gravity), no Coriolis matrix.
        """
        q, dq, _ = self._map(q, dq)
        return self._engine.feedforward(q, dq, dq_des, ddq_des)

    def tip_kinematics(self, q: object, dq: object) -> tuple[np.ndarray, np.ndarray]:
        """``(J, dJ/dt qd)`` of the tip in one evaluation (what CLIK needs each tick)."""
        s = self.evaluate(q, dq)
        return s.J.copy(), s.tip_bias.copy()

