"""A multi-segment PCC soft arm: its augmented rigid robot and its reduced dynamics.

The reduced model (eqs. 12-16), with ``Jm = dm/dq`` and everything of the augmented robot
from Pinocchio::

    B(q)     = Jm^T B_xi(xi) Jm                       [kg m^2]
    C(q, qd) = Jm^T (B_xi dJm/dt + C_xi(xi, Jm qd) Jm)
    G(q)     = Jm^T G_xi(xi)                          [N m]
    J(q)     = J_xi(xi) Jm                            tip linear velocity Jacobian [m]
    B qdd + C qd + G + K q + D(q) qd = A(q) tau_a     (16)

so the whole inverse dynamics is one RNEA on the augmented robot:
``B qdd + C qd + G = Jm^T RNEA(xi, Jm qd, Jm qdd + dJm/dt qd)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import NonFiniteError, ParameterError
from ..validation import as_transform, as_vector, per_segment
from .charts import Chart, Coordinates, Point, get_chart
from .kinematics import chain_frames

#: From this many segments on, ``Jm^T X Jm`` is formed block by block (dense is faster below).
BLOCKS_FROM = 6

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

    Attributes:
        chart: the :class:`~pcc_pin.model.charts.Chart` of ``coordinates``: everything that
            depends on the coordinates (conversions, regularisations, ``A^-1``).
        model, data: the augmented robot's Pinocchio model and a data of it.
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
    ) -> None:
        if isinstance(n_segments, bool) or not isinstance(n_segments, (int, np.integer)):
            raise ParameterError(f"n_segments must be a positive integer, got {n_segments!r}")
        if n_segments < 1:
            raise ParameterError(f"n_segments must be >= 1, got {n_segments}")
        self.chart: Chart = get_chart(coordinates)
        n = int(n_segments)
        self.n_segments = n
        self.nq = 2 * n
        self.lengths = per_segment(length, n, "length", positive=True)
        self.masses = per_segment(mass, n, "mass", positive=True)
        self.stiffnesses = per_segment(stiffness, n, "stiffness", positive=False)
        self.dampings = per_segment(damping, n, "damping", positive=False)
        self.base = np.eye(4) if base is None else as_transform(base, "base")
        self.gravity_vector = as_vector(gravity, 3, "gravity")
        self.coordinates: Coordinates = self.chart.name  # type: ignore[assignment]
        self.model: pin.Model = self.chart.build_model(self.lengths, self.masses, self.base)
        self.model.gravity.linear = self.gravity_vector
        self.data: pin.Data = self.model.createData()
        self._lengths = self.lengths.tolist()
        self._tip_frame = self.model.getFrameId(f"S{n}")
        self._K = self._block_diag(self.chart.stiffness_blocks(self.stiffnesses.tolist()))

    # -- construction helpers ---------------------------------------------------------------
    def __repr__(self) -> str:
        return (f"SoftArm(n_segments={self.n_segments}, length={self.lengths.tolist()}, "
                f"mass={self.masses.tolist()}, stiffness={self.stiffnesses.tolist()}, "
                f"damping={self.dampings.tolist()}, coordinates={self.coordinates!r})")

    def replace(self, **changes: object) -> SoftArm:
        """A copy with some constructor arguments changed (e.g. identified stiffness)."""
        kwargs: dict[str, object] = dict(
            n_segments=self.n_segments, length=self.lengths, mass=self.masses,
            stiffness=self.stiffnesses, damping=self.dampings, base=self.base,
            gravity=self.gravity_vector, coordinates=self.coordinates)
        kwargs.update(changes)
        return SoftArm(**kwargs)  # type: ignore[arg-type]

    def with_coordinates(self, coordinates: Coordinates) -> SoftArm:
        """This arm in ``coordinates`` (itself if it is in them already)."""
        if get_chart(coordinates) is self.chart:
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
        """URDF text of the augmented robot (always Table I's chain, with the base)."""
        from .urdf import augmented_urdf

        return augmented_urdf(self.lengths, self.masses, self.base)

    # -- input checks -----------------------------------------------------------------------
    def _list(self, v: object, name: str) -> list[float]:
        """``v`` as a list of ``nq`` finite floats, or a clear error naming ``name``."""
        if type(v) is np.ndarray and v.shape == (self.nq,) and v.dtype == np.float64:
            out = v.tolist()
        else:
            out = as_vector(v, self.nq, name).tolist()
        # One Python sum is far cheaper than np.isfinite; NaN and inf both survive a sum.
        if not math.isfinite(sum(out)) and not np.all(np.isfinite(out)):
            raise NonFiniteError(f"{name} must be finite, got {out}")
        return out

    @staticmethod
    def _block_diag(blocks: np.ndarray) -> np.ndarray:
        n = blocks.shape[0]
        out = np.zeros((2 * n, 2 * n))
        for i in range(n):
            out[2 * i: 2 * i + 2, 2 * i: 2 * i + 2] = blocks[i]
        return out

    def point(self, q: object) -> Point:
        """The evaluation of ``m`` at ``q`` (xi, Jm, ...), for repeated use at one ``q``."""
        return self.chart.point(self._list(q, "q"), self._lengths)

    # -- kinematics -------------------------------------------------------------------------
    def augmented_configuration(self, q: object) -> np.ndarray:
        """``xi = m(q)`` (eqs. 6-10), shape ``(model.nq,)``."""
        return self.point(q).xi()

    def augmented_jacobian(self, q: object) -> np.ndarray:
        """``Jm = dm/dq``, shape ``(model.nv, 2n)`` (closed form)."""
        return self.point(q).jacobian()

    def augmented_jacobian_dot(self, q: object, dq: object) -> np.ndarray:
        """``dJm/dt`` at ``(q, dq)``, shape ``(model.nv, 2n)`` (closed form)."""
        return self.point(q).jacobian_dot(self._list(dq, "dq"))

    def frames(self, q: object) -> list[np.ndarray]:
        """World 4x4 transforms of ``S_0 .. S_n`` (closed-form arcs, eqs. 1-4)."""
        c = self.chart.to_curvature(np.asarray(self._list(q, "q")))
        return chain_frames(c, self._lengths, self.base)

    def tip(self, q: object) -> np.ndarray:
        """World position of ``S_n``'s origin [m]."""
        return self.frames(q)[-1][:3, 3]

    def tip_jacobian(self, q: object) -> np.ndarray:
        """``J = J_xi Jm``: (3, 2n) linear velocity of ``S_n``'s origin in the world."""
        p = self.point(q)
        Jx = pin.computeFrameJacobian(self.model, self.data, p.xi(), self._tip_frame,
                                      pin.LOCAL_WORLD_ALIGNED)
        return Jx[:3] @ p.jacobian()

    # -- dynamics ---------------------------------------------------------------------------
    def mass_matrix(self, q: object) -> np.ndarray:
        """``B(q) = Jm^T B_xi Jm`` [kg m^2 for angles], shape ``(2n, 2n)``."""
        p = self.point(q)
        return _sandwich(p, pin.crba(self.model, self.data, p.xi()), self.n_segments)

    def coriolis_matrix(self, q: object, dq: object) -> np.ndarray:
        """``C(q, qd) = Jm^T (B_xi dJm/dt + C_xi Jm)``; ``dB/dt - 2C`` is skew-symmetric."""
        p = self.point(q)
        dql = self._list(dq, "dq")
        xi = p.xi()
        Cx = pin.computeCoriolisMatrix(self.model, self.data, xi, p.velocity(dql))
        Mx = pin.crba(self.model, self.data, xi)
        if self.n_segments >= BLOCKS_FROM:
            Jb = p.jacobian_blocks()
            return _left(Jb, _right(Mx, p.jacobian_dot_blocks(dql)) + _right(Cx, Jb))
        J = p.jacobian()
        return J.T @ (Mx @ p.jacobian_dot(dql) + Cx @ J)

    def gravity(self, q: object) -> np.ndarray:
        """``G(q) = Jm^T G_xi`` [N m]."""
        p = self.point(q)
        return p.pullback(pin.computeGeneralizedGravity(self.model, self.data, p.xi()))

    def inverse_dynamics(self, q: object, dq: object, ddq: object) -> np.ndarray:
        """``B qdd + C qd + G`` in one RNEA on the augmented robot [N m]."""
        p = self.point(q)
        dql, ddql = self._list(dq, "dq"), self._list(ddq, "ddq")
        return p.pullback(pin.rnea(self.model, self.data, *p.rnea_inputs(dql, ddql)))

    def stiffness_matrix(self) -> np.ndarray:
        """``K`` (constant), shape ``(2n, 2n)`` [N m / rad]."""
        return self._K.copy()

    def damping_matrix(self, q: object) -> np.ndarray:
        """``D(q)`` (eq. 14), shape ``(2n, 2n)`` [N m s / rad]."""
        return self._block_diag(self.chart.damping_blocks(self._list(q, "q"),
                                                           self.dampings.tolist()))

    def actuation_matrix(self, q: object) -> np.ndarray:
        """``A(q)``: generalised forces of the segment moments ``tau_a`` (virtual work)."""
        return self._block_diag(self.actuation_blocks(q))

    def actuation_blocks(self, q: object) -> np.ndarray:
        """The diagonal 2x2 blocks ``A_i`` of :meth:`actuation_matrix`, shape ``(n, 2, 2)``."""
        return self.chart.actuation_blocks(self._list(q, "q"))

    def forward_dynamics(self, q: object, dq: object, tau_a: object) -> np.ndarray:
        """``qdd`` of (16): ``B qdd = A tau_a - C qd - G - K q - D qd``.

        Where the chart is singular (``phi_theta`` at ``theta_i = 0``, where ``B`` loses rank
        in phi_i and its row reads 0 = 0), ``chart.regularize_mass_matrix`` keeps ``B``
        invertible (``docs/model.md``).
        """
        ql, dql = self._list(q, "q"), self._list(dq, "dq")
        ta = self._list(tau_a, "tau_a")
        p = self.chart.point(ql, self._lengths)
        xi, v, a = p.rnea_inputs(dql, [0.0] * self.nq)
        h = p.pullback(pin.rnea(self.model, self.data, xi, v, a))
        B = _sandwich(p, pin.crba(self.model, self.data, xi), self.n_segments)
        self.chart.regularize_mass_matrix(B, self.masses, self.lengths)
        qv, dqv = np.asarray(ql), np.asarray(dql)
        rhs = (self.actuation_matrix(ql) @ np.asarray(ta) - h - self._K @ qv
               - self.damping_matrix(ql) @ dqv)
        return np.linalg.solve(B, rhs)

    # -- energy -----------------------------------------------------------------------------
    def kinetic_energy(self, q: object, dq: object) -> float:
        """``qd^T B qd / 2`` [J]."""
        p = self.point(q)
        return float(pin.computeKineticEnergy(self.model, self.data, p.xi(),
                                              p.velocity(self._list(dq, "dq"))))

    def potential_energy(self, q: object) -> float:
        """Gravity plus elastic energy ``q^T K q / 2`` [J]."""
        ql = self._list(q, "q")
        p = self.chart.point(ql, self._lengths)
        qv = np.asarray(ql)
        return float(pin.computePotentialEnergy(self.model, self.data, p.xi())
                     + 0.5 * qv @ self._K @ qv)

    # -- control helpers ----------------------------------------------------------------------
    def feedforward(self, q: object, dq: object, dq_des: object, ddq_des: object) -> np.ndarray:
        """``B(q) qdd_des + C(q, qd) qd_des + G(q)`` [N m], the model part of eq. (17).

        ``C`` here is the Christoffel form (Pinocchio's ``C_xi`` is, and ``dJm/dt(u) w`` is
        the Hessian of ``m``), so ``C(q, u) w`` is symmetric in ``(u, w)`` and follows from the
        quadratic ``C(q, u) u`` by polarisation. With ``ID(u, a) = B a + C(q, u) u + G``:

            B qdd_d + C(q, qd) qd_d + G = ID((qd + qd_d)/2, qdd_d) - ID((qd - qd_d)/2, 0) + G

        two RNEAs and a gravity call on the augmented robot, no Coriolis matrix.
        """
        p = self.point(q)
        dql, dqd = self._list(dq, "dq"), self._list(dq_des, "dq_des")
        ddqd = self._list(ddq_des, "ddq_des")
        plus = [0.5 * (u + w) for u, w in zip(dql, dqd)]
        minus = [0.5 * (u - w) for u, w in zip(dql, dqd)]
        model, data = self.model, self.data
        xi, v, a = p.rnea_inputs(plus, ddqd)
        f = pin.rnea(model, data, xi, v, a).copy()
        _, v, a = p.rnea_inputs(minus, [0.0] * self.nq)
        f -= pin.rnea(model, data, xi, v, a)
        f += pin.computeGeneralizedGravity(model, data, xi)
        return p.pullback(f)

    def tip_kinematics(self, q: object, dq: object) -> tuple[np.ndarray, np.ndarray]:
        """``(J, dJ/dt qd)`` of the tip in one evaluation (what CLIK needs each tick)."""
        p = self.point(q)
        xi, v, a = p.rnea_inputs(self._list(dq, "dq"), [0.0] * self.nq)
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, xi, v, a)
        bias = pin.getFrameClassicalAcceleration(model, data, self._tip_frame,
                                                 pin.LOCAL_WORLD_ALIGNED).linear
        pin.computeJointJacobians(model, data)
        Jx = pin.getFrameJacobian(model, data, self._tip_frame, pin.LOCAL_WORLD_ALIGNED)
        return Jx[:3] @ p.jacobian(), bias.copy()


def _right(A: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """``A @ blockdiag(blocks)`` for blocks ``(n, r, c)``, without forming the zeros."""
    n, r, c = blocks.shape
    out = A.reshape(A.shape[0], n, r).transpose(1, 0, 2) @ blocks  # (n, rows, c)
    return out.transpose(1, 0, 2).reshape(A.shape[0], n * c)


def _left(blocks: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """``blockdiag(blocks)^T @ Z``."""
    n, r, c = blocks.shape
    return (blocks.transpose(0, 2, 1) @ Z.reshape(n, r, Z.shape[1])).reshape(n * c, Z.shape[1])


def _sandwich(p: Point, M: np.ndarray, n_segments: int) -> np.ndarray:
    """``Jm^T M Jm``, block-sparse for long arms."""
    if n_segments >= BLOCKS_FROM:
        Jb = p.jacobian_blocks()
        return _left(Jb, _right(M, Jb))
    J = p.jacobian()
    return J.T @ M @ J
