"""Tendon actuation: routing, closed-form lengths, ``A(q)`` by virtual work, transmissions.

Geometry (Table I's convention, ``docs/model.md``)
--------------------------------------------------
Tendon ``j`` ends at the tip disk of segment ``a_j`` (its *anchor*, 0-based) and runs through
every segment ``i <= a_j`` at distance ``r_ij`` [m] from the backbone, at angle ``gamma_ij``
around it, i.e. at ``r_ij (cos gamma_ij, sin gamma_ij, 0)`` in the cross-section frame. A PCC
segment's frames along the arc are ``Rz(phi) Ry(s theta) Rz(-phi)`` (no twist), so a hole at
a fixed angle in every disk stays at that angle in ``S_{i-1}``. The tendon in segment ``i``
is then an arc of radius ``L_i/theta_i - r_ij cos(gamma_ij - phi_i)`` over the angle
``theta_i``, of length ``L_i - r_ij theta_i cos(gamma_ij - phi_i)``: in the curvature vector
``c_i = theta_i (cos phi_i, sin phi_i)``, with ``u_ij = r_ij (cos gamma_ij, sin gamma_ij)``,

    l_j(q) = sum_{i <= a_j} (L_i + delta_L_i - u_ij . c_i)            [m]

exact (not a small-angle approximation) while the tendon's own radius of curvature stays
positive, and linear in ``c``: ``l = l_0 + W c (+ elongations)`` with the constant
``W`` (m, 2n) of :attr:`TendonLayout.curvature_matrix`.

Actuation. A tension ``f_j >= 0`` [N] does the virtual work ``-f_j dl_j``, so the generalised
force is

    tau = A_T(q) f,   A_T(q) = -(dl/dq)^T = -(W dc/dq)^T (- 1 on each delta_L row it crosses)

(:meth:`TendonLayout.actuation_matrix`; ``dc/dq`` from the chart's velocity map, analytic;
constant in ``theta_xy``). :meth:`TendonLayout.moments` gives the segment moments ``tau_a``
with ``A(q) tau_a = A_T(q) f`` (``A(q)`` the arm's, solved per segment), i.e. what a plant of
the :class:`~pcc_pin.sim.plant.Plant` protocol is handed.

Transmission (:class:`Transmission`). Motor ``k`` (angle ``u_k`` [rad], pulley radius
``rho`` [m]) winds tendon ``+`` of its pair by ``rho u_k`` and unwinds tendon ``-`` (if any)
as much; a tendon of stiffness ``k_t`` [N/m] with pretension ``f_0`` [N] at rest carries

    f = max(0, f_0 + k_t (s rho u_k + l(q) - l(0)))     s = +1 / -1    (slack: never < 0)

While both tendons of a pair are taut the pretension cancels and the pair acts with the gain
``2 k_t rho`` [N/rad] on the tension difference, plus a tendon stiffness ``2 k_t`` [N/m] on
the pair's length change (how a position-controlled servo holds the arm).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear, minimize

from ..errors import ParameterError, ShapeError
from ..validation import as_vector

__all__ = ["TendonAllocation", "TendonLayout", "Transmission"]


def _per_tendon(value: object, m: int, n: int, name: str) -> np.ndarray:
    """``value`` (a number, ``m`` numbers, or ``m`` rows of ``n``) as an ``(m, n)`` array."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full((m, n), float(a))
    elif a.shape == (m,):
        a = np.repeat(a[:, None], n, axis=1)
    elif a.shape != (m, n):
        raise ShapeError(f"{name} must be a number, {m} numbers (one per tendon) or {m} rows "
                         f"of {n} (per tendon, per segment), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be finite, got {a.tolist()}")
    return a


class TendonLayout:
    """Tendons anchored at segment ends, routed at a radius and an angle (module docstring).

    Args:
        n_segments: segments of the arm ``n``.
        anchors: per tendon, the segment (0-based) at whose tip disk it ends.
        radii: distance of the tendon from the backbone [m] (> 0): a number, one per tendon,
            or ``(m, n)`` per tendon and segment (entries past the anchor are ignored).
        angles_deg: angle of the tendon around the backbone in ``S_{i-1}`` [deg], shaped as
            ``radii``.

    Attributes:
        n_segments, n_tendons, anchors: as given.
        curvature_matrix: ``W`` (m, 2n): ``l - l_0 = W c`` for inextensible arms [m/rad].
    """

    def __init__(self, n_segments: int, anchors: Sequence[int], radii: object,
                 angles_deg: object) -> None:
        self.n_segments = int(n_segments)
        anchors_a = np.asarray(anchors)
        if anchors_a.ndim != 1 or anchors_a.size == 0 or not np.issubdtype(anchors_a.dtype,
                                                                           np.integer):
            raise ShapeError(f"anchors must be a non-empty list of segment indices, got "
                             f"{anchors!r}")
        if anchors_a.min() < 0 or anchors_a.max() >= self.n_segments:
            raise ParameterError(f"anchors must be segment indices in [0, {self.n_segments}),"
                                 f" got {anchors_a.tolist()}")
        self.anchors = anchors_a.astype(int)
        self.anchors.setflags(write=False)
        m, n = self.anchors.size, self.n_segments
        self.n_tendons = m
        r = _per_tendon(radii, m, n, "radii [m]")
        g = np.deg2rad(_per_tendon(angles_deg, m, n, "angles_deg"))
        self.routed = np.arange(n)[None, :] <= self.anchors[:, None]  # (m, n)
        if np.any(r[self.routed] <= 0):
            raise ParameterError(f"radii [m] must be > 0 where the tendon is routed, got "
                                 f"{r.tolist()}")
        self.radii = np.where(self.routed, r, 0.0)
        self.angles_deg = np.rad2deg(g)
        u = np.stack([self.radii * np.cos(g), self.radii * np.sin(g)], axis=-1)  # (m, n, 2)
        self.curvature_matrix = -u.reshape(m, 2 * n)
        for a in (self.radii, self.angles_deg, self.curvature_matrix, self.routed):
            a.setflags(write=False)

    @classmethod
    def antagonistic(cls, n_segments: int, radius: object, first_angles_deg: object
                     ) -> tuple[TendonLayout, list[tuple[int, int]]]:
        """``(layout, pairs)``: per segment two antagonistic pairs anchored at its tip disk
        (the ASL trunk's routing), pair ``j`` of segment ``i`` at ``first_angles_deg[i, j]``
        and ``+ 180`` [deg] (an ``(n, 2)`` array; in quadrature: ``(a, a + 90)``), tendons
        numbered segment by segment, ``pairs`` their index pairs for :class:`Transmission`;
        ``radius`` as the constructor's ``radii``.

        Raises:
            ShapeError: ``first_angles_deg`` not of shape ``(n_segments, 2)``.
        """
        g = np.asarray(first_angles_deg, dtype=float)
        if g.shape != (n_segments, 2):
            raise ShapeError(f"first_angles_deg must have shape ({n_segments}, 2) [deg], got "
                             f"{g.shape}")
        angles = np.column_stack([g.ravel(), g.ravel() + 180.0]).ravel()
        pairs = [(2 * j, 2 * j + 1) for j in range(2 * n_segments)]
        return cls(n_segments, np.repeat(np.arange(n_segments), 4), radius, angles), pairs

    def __repr__(self) -> str:
        return (f"TendonLayout(n_segments={self.n_segments}, anchors={self.anchors.tolist()}, "
                f"radii={self.radii.tolist()}, angles_deg={self.angles_deg.tolist()})")

    def _check_arm(self, arm: object) -> None:
        if getattr(arm, "n_segments", None) != self.n_segments:
            raise ParameterError(f"the arm has {getattr(arm, 'n_segments', None)} segments, "
                                 f"the tendon layout {self.n_segments}")

    def rest_lengths(self, arm: object) -> np.ndarray:
        """``l_0`` (m,) [m]: each tendon's length with the arm straight at rest length."""
        self._check_arm(arm)
        return self.routed.astype(float) @ np.asarray(arm.lengths, dtype=float)  # type: ignore[attr-defined]

    def lengths(self, arm: object, q: object) -> np.ndarray:
        """``l(q)`` (m,) [m] (module docstring), ``q`` in the arm's coordinates."""
        self._check_arm(arm)
        q = as_vector(q, arm.nq, "q")  # type: ignore[attr-defined]
        c = arm.chart.to_curvature(arm.layout.bending(q))  # type: ignore[attr-defined]
        seg = arm.segment_lengths(q)  # type: ignore[attr-defined]
        return self.routed.astype(float) @ seg + self.curvature_matrix @ c

    def length_jacobian(self, arm: object, q: object) -> np.ndarray:
        """``dl/dq`` (m, nq) [m/rad; 1 on ``delta_L``], closed form (``W dc/dq``)."""
        self._check_arm(arm)
        q = as_vector(q, arm.nq, "q")  # type: ignore[attr-defined]
        lay, chart = arm.layout, arm.chart  # type: ignore[attr-defined]
        b = lay.bending(q)
        nb = 2 * self.n_segments
        dc = np.eye(nb)
        for k in range(nb):  # column k: dc/dt along the k-th bending coordinate
            dc[:, k] = chart.to_curvature(b, dc[:, k].copy())[1]
        J = np.zeros((self.n_tendons, lay.nq))
        J[:, lay.bend_index] = self.curvature_matrix @ dc
        if lay.extensible:
            J[:, lay.axial_index] = self.routed
        return J

    def actuation_matrix(self, arm: object, q: object) -> np.ndarray:
        """``A_T(q) = -(dl/dq)^T`` (nq, m): ``tau = A_T f`` for tensions ``f`` [N]."""
        return -self.length_jacobian(arm, q).T

    def moments(self, arm: object, q: object, tensions: object, *,
                matrices: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Segment moments ``tau_a`` (nq,) [N m; N on ``delta_L``] acting like the tensions
        [N]: ``A(q) tau_a = A_T(q) f`` with the arm's ``A(q)`` (block-diagonal, solved per
        segment; invertible in ``theta_xy`` below a bend of pi); ``matrices``: ``(A(q),
        A_T(q))`` when the caller has them at this ``q``."""
        f = as_vector(tensions, self.n_tendons, "tensions [N]")
        A, AT = matrices if matrices is not None else (
            arm.actuation_matrix(q), self.actuation_matrix(arm, q))  # type: ignore[attr-defined]
        tau = AT @ f
        d = arm.layout.per_segment  # type: ignore[attr-defined]
        out = np.empty_like(tau)
        for i in range(self.n_segments):
            s = slice(d * i, d * (i + 1))
            out[s] = np.linalg.solve(A[s, s], tau[s])
        return out

    def allocate(self, arm: object, q: object, tau: object, f_min: float = 0.0,
                 f_max: float = 100.0) -> TendonAllocation:
        """Tensions [N] in ``[f_min, f_max]`` (``0 <= f_min < f_max``) for the generalised
        force ``tau`` (nq,) [N m] at ``q`` (torque-controlled motors): the reachable
        ``A_T f`` closest to ``tau``, then the least ``||f - f_min||`` giving it."""
        if not 0 <= f_min < f_max < np.inf:
            raise ParameterError(f"need 0 <= f_min < f_max [N], got f_min = {f_min}, "
                                 f"f_max = {f_max}")
        t = as_vector(tau, arm.nq, "tau [N m]")  # type: ignore[attr-defined]
        m = self.n_tendons
        return _allocate(self.actuation_matrix(arm, q), t, np.full(m, float(f_min)),
                         np.full(m, float(f_max)), np.full(m, float(f_min)),
                         np.zeros(t.size))


def _allocate(M: np.ndarray, t: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              rest: np.ndarray, offset: np.ndarray) -> TendonAllocation:
    """``x`` in ``[lo, hi]`` for ``M x = t``: the reachable ``M x`` closest to ``t``
    (``lsq_linear``, bounded), then among the ``x`` giving it the nearest to ``rest``
    (equality-constrained least squares, SLSQP from the first answer); ``offset`` is added
    to the achieved force. Fast path, exact for the same problem: when the nearest ``x`` to
    ``rest`` solving ``M x = t`` (``rest + pinv(M) (t - M rest)``) lies within the bounds, it
    is the answer of both stages (the request is reached, and no other solution is nearer)."""
    reach = np.abs(M) @ np.maximum(np.abs(lo), np.abs(hi))  # the largest |tau| per row
    x0 = rest + np.linalg.lstsq(M, t - M @ rest, rcond=None)[0]
    err0 = t - M @ x0
    if np.all(x0 >= lo) and np.all(x0 <= hi) and np.all(
            np.abs(err0) <= 1e-12 * max(float(reach.max()), 1e-300)):
        return TendonAllocation(commands=x0, achieved=M @ x0 + offset, error=err0,
                                saturated=False)
    first = lsq_linear(M, t, bounds=(lo, hi), method="bvls", tol=1e-14).x
    target = M @ first
    res = minimize(lambda x: 0.5 * (x - rest) @ (x - rest), first, jac=lambda x: x - rest,
                   method="SLSQP", bounds=list(zip(lo, hi)),
                   constraints=[{"type": "eq", "fun": lambda x: M @ x - target,
                                 "jac": lambda x: M}], options={"ftol": 1e-15})
    x = np.clip(res.x if res.success else first, lo, hi)
    err = t - M @ x
    return TendonAllocation(commands=x, achieved=M @ x + offset, error=err,
                            saturated=bool(np.any(np.abs(err) > 1e-9 * reach.max())))


@dataclass(frozen=True)
class TendonAllocation:
    """The result of :meth:`Transmission.allocate`.

    Attributes:
        commands: motor angles [rad] (or tensions [N] for a tension-controlled layout).
        achieved: the generalised force ``tau`` those commands give (nq,) [N m].
        error: ``requested - achieved`` (nq,).
        saturated: whether the request was out of reach (``|error| > 1e-9 |reach|``).
    """

    commands: np.ndarray
    achieved: np.ndarray
    error: np.ndarray
    saturated: bool


class Transmission:
    """Motors driving the tendons of a :class:`TendonLayout` (module docstring).

    Args:
        layout: the tendons.
        pairs: per motor ``(plus, minus)`` tendon indices (``minus`` None: a single tendon).
        pulley_radius: ``rho`` [m] (> 0), a number or one per motor.
        stiffness: tendon stiffness ``k_t`` [N/m] (> 0), a number or one per tendon.
        pretension: ``f_0`` [N] (>= 0) at rest, a number or one per tendon.
        limits: motor angle limits [rad] (> 0), ``|u_k| <= limits_k``.
    """

    def __init__(self, layout: TendonLayout, pairs: Sequence[tuple[int, int | None]],
                 pulley_radius: object, stiffness: object, pretension: object = 0.0,
                 limits: object = np.pi) -> None:
        self.layout = layout
        m = layout.n_tendons
        self.n_motors = len(pairs)
        P = np.zeros((m, self.n_motors))
        for k, pair in enumerate(pairs):
            for sign, t in zip((1.0, -1.0), pair):
                if t is None:
                    continue
                if not 0 <= int(t) < m or P[int(t)].any():
                    raise ParameterError(f"pairs[{k}] = {pair!r}: tendon indices must be in "
                                         f"[0, {m}) and each tendon on one motor")
                P[int(t), k] = sign
        self.signs = P
        self.pulley_radius = self._positive(pulley_radius, self.n_motors, "pulley_radius [m]")
        self.stiffness = self._positive(stiffness, m, "stiffness [N/m]")
        self.pretension = self._positive(pretension, m, "pretension [N]", allow_zero=True)
        self.limits = self._positive(limits, self.n_motors, "limits [rad]")

    @staticmethod
    def _positive(value: object, size: int, name: str, allow_zero: bool = False) -> np.ndarray:
        a = np.broadcast_to(np.asarray(value, dtype=float), (size,)).copy() if np.ndim(
            value) == 0 else as_vector(value, size, name)
        if not np.all(np.isfinite(a)) or not np.all(a >= 0 if allow_zero else a > 0):
            raise ParameterError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got "
                                 f"{a.tolist()}")
        return a

    def winding(self) -> np.ndarray:
        """``S rho`` (m, n_motors) [m/rad]: how far each motor winds each tendon."""
        return self.signs * self.pulley_radius[None, :]

    def stretch(self, arm: object, q: object) -> np.ndarray:
        """``l(q) - l_0`` (m,) [m]: how far the arm's posture pulls each tendon."""
        lay = self.layout
        return lay.lengths(arm, q) - lay.rest_lengths(arm)

    def posture(self, arm: object, q: object) -> tuple[np.ndarray, np.ndarray]:
        """What the tendons' forces need of ``q``: ``(A_T(q) (nq, m),`` :meth:`stretch` ``)``."""
        return self.layout.actuation_matrix(arm, q), self.stretch(arm, q)

    def tensions(self, arm: object, q: object, motors: object, *,
                 posture: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """``f = max(0, f_0 + k_t (S rho u + l(q) - l_0))`` (m,) [N] at motor angles [rad]
        (``posture``: :meth:`posture` at this ``q``, when the caller has it)."""
        u = as_vector(motors, self.n_motors, "motors [rad]")
        stretch0 = posture[1] if posture is not None else self.stretch(arm, q)
        return np.maximum(0.0, self.pretension + self.stiffness * (self.winding() @ u
                                                                   + stretch0))

    def generalized_force(self, arm: object, q: object, motors: object) -> np.ndarray:
        """``tau = A_T(q) f(q, u)`` (nq,) [N m]."""
        posture = self.posture(arm, q)
        return posture[0] @ self.tensions(arm, q, motors, posture=posture)

    def allocate(self, arm: object, q: object, tau: object, *,
                 posture: tuple[np.ndarray, np.ndarray] | None = None) -> TendonAllocation:
        """Motor angles for the generalised force ``tau`` (nq,) [N m] at ``q``, within
        ``|u| <= limits``, with the tendons taut (``tau`` affine in ``u``:
        ``tau = M u + tau_0``, ``M = A_T diag(k_t) S rho``): first the reachable ``tau``
        closest to the request (``scipy.optimize.lsq_linear``, bounded), then among the
        motor angles giving it the least ``||u||`` (an equality-constrained least squares,
        SLSQP, started at the first answer). A tendon the answer would slacken is not modelled
        by the affine map: check :meth:`tensions` when pretensions are small. ``posture``:
        :meth:`posture` at this ``q``, when the caller has it."""
        nq = arm.nq  # type: ignore[attr-defined]
        t = as_vector(tau, nq, "tau [N m]")
        A, stretch0 = posture if posture is not None else self.posture(arm, q)
        M = A @ (self.stiffness[:, None] * self.winding())
        t0 = A @ (self.pretension + self.stiffness * stretch0)
        return _allocate(M, t - t0, -self.limits, self.limits, np.zeros(self.n_motors), t0)
