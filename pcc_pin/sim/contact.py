"""Compliant contact with friction between the arm's tube and a :class:`~.scene.Scene`.

The surface. Segment ``i`` is a tube of radius ``r_i`` (``SoftArm(..., radius=)``) about its
backbone, sampled by :class:`Surface`: ``N_i = ceil(L_i / r_i)`` material points per segment
at ``u = 1/N_i .. 1`` (spacing at most one radius; the base point never moves), each the
centre of a ball of radius ``r_i``. A ball overlapping an obstacle by ``delta`` [m] (coal's
signed distance, :meth:`~.scene.Scene.query`) with the unit normal ``n`` out of the obstacle
carries, at its centre ``p(s, q)`` (:mod:`pcc_pin.model.backbone`), the force ``f``:

Normal (Hunt and Crossley 1975): ``F_n = k delta^e (1 + c ddelta/dt)`` clipped at 0, with
``ddelta/dt = -n . pdot``: zero at separation (no jump at first touch), never pulling (no
tension), dissipative (``c`` [s/m]; the energy lost in an impact grows with the approach speed,
restitution ``~ 1 - 2/3 c v`` for small ``c v``; ``c = 0`` is conservative, with the potential
``k delta^(e + 1) / (e + 1)``).

Friction (regularised Coulomb, the stiction model of Drake's point contact): with the
tangential velocity ``v_t = (I - n n^T) pdot`` and ``s = |v_t| / v_s``::

    f_t = -F_n mu(s) v_t / |v_t|,     mu(s) = mu s (2 - s)  (s < 1),  mu  (s >= 1),

so ``|f_t| <= mu F_n`` always (the cone), a tangential load ``rho mu F_n`` (``rho < 1``) is held
at the creep speed ``v_s (1 - sqrt(1 - rho))`` (stick: ``v_s`` is the largest creep), and above
``mu F_n`` the contact slides with ``|f_t| = mu F_n``. ``mu = 0``: frictionless.

The force's derivatives in the point's position and velocity, the Jacobian the plants'
implicit step takes (``g_d = dF_n/ddelta``, ``g_v = dF_n/d(ddelta/dt)``,
``phi = mu(s) v_t / |v_t|``)::

    df/dp    = -g_d (n - phi) n^T,
    df/dpdot = -g_v (n - phi) n^T - F_n (mu(s) / |v_t|) (I - n n^T)

with friction's *secant* slope ``|phi| / |v_t|`` (isotropic) in place of its tangent
``dphi/dv_t``: along a slide the tangent is zero, and a step linearised there overshoots
through stick, where the slope is ``2 mu F_n / v_s`` (measured: a 1 ms step reversed the
deceleration of a sliding tip); the secant treats friction as an implicit viscous damper
``mu(s) F_n / |v_t|``, which cannot push the velocity through zero. ROS2 keeps its order
for any Jacobian (a W-method). The obstacle's curvature ``F_n dn/dp`` is left out, as the
loads' geometric stiffness (:mod:`.forces`). The force acts at the backbone point, so
friction's moment ``r n x f_t`` about the backbone (a twist, which PCC segments do not have)
is not modelled.

Defaults (:meth:`ContactModel.for_arm`): ``e = 3/2`` (Hertz), ``k`` such that the arm's whole
weight on one ball sinks it by a tenth of the smallest radius, ``c = 0.5 s/m``,
``mu = 0.5``, ``v_s = 1e-5 m/s`` (a load at 90 % of the cone creeps 0.07 mm in 10 s).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numba as nb
import numpy as np

from ..errors import ParameterError
from ..model.arm import SoftArm
from ..model.backbone import backbone_points, backbone_positions
from .scene import Scene

#: Reference penetration of the default stiffness, as a fraction of the smallest radius.
PENETRATION_FRACTION = 0.1


@dataclass(frozen=True)
class ContactModel:
    """Parameters of the compliant contact (module docstring), SI units.

    Attributes:
        stiffness: ``k`` [N / m^e], > 0.
        exponent: ``e`` >= 1 (3/2: Hertz).
        dissipation: Hunt-Crossley ``c`` [s/m], >= 0.
        friction: Coulomb ``mu`` >= 0.
        stiction_speed: ``v_s`` [m/s] > 0, the largest creep speed of a sticking contact.
    """

    stiffness: float
    exponent: float = 1.5
    dissipation: float = 0.5
    friction: float = 0.5
    stiction_speed: float = 1e-5

    def __post_init__(self) -> None:
        for name, lo, strict in (("stiffness", 0.0, True), ("exponent", 1.0, False),
                                 ("dissipation", 0.0, False), ("friction", 0.0, False),
                                 ("stiction_speed", 0.0, True)):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and math.isfinite(v) and (v > lo if strict
                                                                      else v >= lo)
            if not ok:
                raise ParameterError(f"ContactModel.{name} must be a finite number "
                                     f"{'>' if strict else '>='} {lo}, got {v!r}")

    @classmethod
    def for_arm(cls, arm: SoftArm, **changes: float) -> ContactModel:
        """The defaults for ``arm`` (module docstring): ``k = W / (r_min / 10)^e`` with
        ``W`` the arm's weight [N] (``|g| = 9.81`` if the arm has no gravity); ``changes``
        override any field."""
        g = float(np.linalg.norm(arm.gravity_vector)) or 9.81
        return cls.for_weight(g * (float(arm.masses.sum()) + arm.payload),
                              float(arm.radii.min()), **changes)

    @classmethod
    def for_weight(cls, weight: float, radius: float, **changes: float) -> ContactModel:
        """The defaults for a body of ``weight`` [N] whose thinnest part has ``radius`` [m]:
        ``k = weight / (radius / 10)^e`` (:meth:`for_arm`)."""
        e = float(changes.get("exponent", cls.exponent))
        depth = PENETRATION_FRACTION * radius
        return replace(cls(stiffness=weight / depth ** e), **changes)


@dataclass(frozen=True)
class Surface:
    """The sampled tube of an arm (module docstring): point ``k`` at ``fraction[k]`` of
    segment ``segment[k]`` with radius ``radius[k]`` [m]."""

    segment: np.ndarray
    fraction: np.ndarray
    radius: np.ndarray

    @classmethod
    def of(cls, arm: SoftArm) -> Surface:
        seg, frac, rad = [], [], []
        for i, (L, r) in enumerate(zip(arm.lengths, arm.radii), start=1):
            N = max(1, math.ceil(L / r - 1e-9))
            seg += [i] * N
            frac += list(np.arange(1, N + 1) / N)
            rad += [r] * N
        return cls(np.array(seg), np.array(frac), np.array(rad))


@dataclass(frozen=True)
class Contacts:
    """The contacts at one state (``k`` rows; world axes, SI units).

    Attributes:
        point: (k, 3) the contact point on the arm's surface, ``p - r n`` [m].
        normal: (k, 3) unit normal out of the obstacle.
        normal_force: (k,) ``F_n`` [N] >= 0.
        friction_force: (k, 3) ``f_t`` [N], tangential.
        penetration: (k,) ``delta`` [m] > 0.
        obstacle: (k,) index in the scene; segment, fraction: where on the arm.
        generalised: ``Q`` (nq,) [N m] of all of them; dq, dv: its Jacobians (module
            docstring), (nq, nq).
    """

    point: np.ndarray
    normal: np.ndarray
    normal_force: np.ndarray
    friction_force: np.ndarray
    penetration: np.ndarray
    obstacle: np.ndarray
    segment: np.ndarray
    fraction: np.ndarray
    generalised: np.ndarray
    dq: np.ndarray = field(repr=False)
    dv: np.ndarray = field(repr=False)
    jacobian: np.ndarray = field(repr=False)  # (k, 3, nq) J_p of the points

    def __len__(self) -> int:
        return len(self.penetration)

    @classmethod
    def none(cls, m: int) -> Contacts:
        """No contact, for a plant of ``m`` velocities."""
        z3 = np.zeros((0, 3))
        return cls(z3, z3, np.zeros(0), z3, np.zeros(0), np.zeros(0, int), np.zeros(0, int),
                   np.zeros(0), np.zeros(m), np.zeros((m, m)), np.zeros((m, m)),
                   np.zeros((0, 3, m)))

    def slip_reverses(self, v: np.ndarray, v1: np.ndarray, speed: float) -> bool:
        """Whether a contact sliding faster than ``speed`` [m/s] at the velocities ``v``
        would slide the opposite way at ``v1`` (same points, normals and Jacobians)."""
        if not len(self):
            return False
        P = np.eye(3) - self.normal[:, :, None] * self.normal[:, None, :]
        a = np.einsum("kab,kbm,m->ka", P, self.jacobian, v)
        b = np.einsum("kab,kbm,m->ka", P, self.jacobian, v1)
        fast = np.linalg.norm(a, axis=1) > speed
        return bool(np.any(fast & (np.einsum("ka,ka->k", a, b) < 0.0)))

    def join(self, other: Contacts) -> Contacts:
        """These contacts and ``other`` (of the same plant) as one set."""
        if not len(other):
            return self
        if not len(self):
            return other
        cat = {k: np.concatenate([getattr(self, k), getattr(other, k)]) for k in (
            "point", "normal", "normal_force", "friction_force", "penetration", "obstacle",
            "segment", "fraction", "jacobian")}
        return Contacts(**cat, generalised=self.generalised + other.generalised,
                        dq=self.dq + other.dq, dv=self.dv + other.dv)

    @property
    def force(self) -> np.ndarray:
        """(k, 3) the total force on the arm at each contact [N]."""
        return self.normal_force[:, None] * self.normal + self.friction_force

    def potential(self, model: ContactModel) -> float:
        """The contacts' elastic energy ``sum k delta^(e + 1) / (e + 1)`` [J] under
        ``model`` (conservative when its dissipation is zero)."""
        e = model.exponent
        return float(np.sum(model.stiffness * self.penetration ** (e + 1.0)) / (e + 1.0))


@nb.njit(cache=True)
def _law(n, depth, pdot, Jp, k, e, c, mu, vs):  # noqa: ANN001, ANN202  # pragma: no cover
    """The force law (module docstring) at ``K`` contacts: ``(F_n (K,), f_t (K, 3), Q (m,),
    dQ/dq (m, m), dQ/dqd (m, m))`` of the normals ``n``, depths, point velocities ``pdot``
    (K, 3) and point Jacobians ``Jp`` (K, 3, m) (compiled: one pass, no temporaries)."""
    K, m = depth.size, Jp.shape[2]
    Fn = np.zeros(K)
    ft = np.zeros((K, 3))
    Q = np.zeros(m)
    Dq = np.zeros((m, m))
    Dv = np.zeros((m, m))
    Fp = np.empty((3, 3))
    Fv = np.empty((3, 3))
    A = np.empty((3, m))
    for j in range(K):
        n0, n1, n2 = n[j, 0], n[j, 1], n[j, 2]
        vn = n0 * pdot[j, 0] + n1 * pdot[j, 1] + n2 * pdot[j, 2]
        rate = -vn
        spring = k * depth[j] ** e
        F = spring * (1.0 + c * rate)
        if F <= 0.0:
            continue
        g_d = k * e * depth[j] ** (e - 1.0) * (1.0 + c * rate)
        g_v = spring * c
        vt = np.array([pdot[j, 0] - vn * n0, pdot[j, 1] - vn * n1, pdot[j, 2] - vn * n2])
        speed = math.sqrt(vt[0] ** 2 + vt[1] ** 2 + vt[2] ** 2)
        s = speed / vs
        phi = np.zeros(3)
        dphi = np.zeros((3, 3))
        if mu > 0.0 and speed > 0.0:
            slope = mu * (2.0 - s) / vs if s < 1.0 else mu / speed  # |phi| / |v_t|
            for a in range(3):
                phi[a] = slope * vt[a]
                dphi[a, a] = slope
        Fn[j] = F
        nv = (n0, n1, n2)
        f = np.empty(3)
        for a in range(3):
            ft[j, a] = -F * phi[a]
            f[a] = F * nv[a] + ft[j, a]
        for a in range(3):
            for b in range(3):
                outer = (nv[a] - phi[a]) * nv[b]
                Fp[a, b] = -g_d * outer
                acc = 0.0
                for c3 in range(3):  # dphi (I - n n^T)
                    acc += dphi[a, c3] * ((c3 == b) - nv[c3] * nv[b])
                Fv[a, b] = -g_v * outer - F * acc
        J = Jp[j]
        for r in range(m):
            Q[r] += J[0, r] * f[0] + J[1, r] * f[1] + J[2, r] * f[2]
        for M, Dm in ((Fp, Dq), (Fv, Dv)):
            for a in range(3):  # A = M J
                for r in range(m):
                    A[a, r] = M[a, 0] * J[0, r] + M[a, 1] * J[1, r] + M[a, 2] * J[2, r]
            for r in range(m):
                for t in range(m):
                    Dm[r, t] += J[0, r] * A[0, t] + J[1, r] * A[1, t] + J[2, r] * A[2, t]
    return Fn, ft, Q, Dq, Dv


def checked_model(scene: Scene, model: ContactModel | None,
                  default: Callable[[], ContactModel]) -> ContactModel:
    """``model``, or ``default()`` (a plant's :meth:`ContactModel.for_arm` or
    :meth:`ContactModel.for_weight`) where it is None, after checking both types."""
    if not isinstance(scene, Scene):
        raise ParameterError(f"scene must be a Scene, got {scene!r}")
    model = default() if model is None else model
    if not isinstance(model, ContactModel):
        raise ParameterError(f"contact must be a ContactModel, got {model!r}")
    return model


class ContactForces:
    """The contact of an arm's :class:`Surface` with a :class:`Scene` under a
    :class:`ContactModel`: :meth:`evaluate` at a state.

    Args:
        arm: the plant's arm (its own coordinates).
        scene: the obstacles.
        model: the parameters (default :meth:`ContactModel.for_arm`).
        self_contact: also the tube against itself, between non-adjacent segments
            (:mod:`.self_contact`; its contacts' ``obstacle`` is minus the other segment).
    """

    def __init__(self, arm: SoftArm, scene: Scene, model: ContactModel | None = None,
                 self_contact: bool = False) -> None:
        self.model = checked_model(scene, model, lambda: ContactModel.for_arm(arm))
        self.arm, self.scene = arm, scene
        self.surface = Surface.of(arm)
        n = arm.n_segments
        self._mid = (np.arange(1, n + 1), np.full(n, 0.5))
        from .self_contact import SelfContact  # it builds on this module

        self.self_contact = SelfContact(arm, self.model) if self_contact else None

    def near(self, q: np.ndarray, margin: float) -> np.ndarray:
        """Broad phase on whole segments: which segments' tubes can come within ``margin``
        [m] of an obstacle (an arc of length ``L`` lies in the ball of radius ``L/2`` about
        its midpoint)."""
        mid = backbone_positions(self.arm, q, *self._mid)
        reach = 0.5 * self.arm.segment_lengths(q) + self.arm.radii + margin
        hit = np.zeros(self.arm.n_segments, dtype=bool)
        for o in self.scene.obstacles:
            hit |= o.near(mid, reach)
        return hit

    def within(self, q: np.ndarray, margin: float) -> np.ndarray:
        """The segments (n,) bool with a ball of the :class:`Surface` that may come within
        ``margin`` [m] of an obstacle: :meth:`near`, then each obstacle's broad phase on the
        balls of those segments (exact for a plane, the bounding box otherwise); with
        self-contact, also the segments of the pairs that may touch."""
        near = self.near(q, margin)
        out = np.zeros_like(near)
        if self.self_contact is not None:
            out[self.self_contact.candidates(q, margin).ravel() - 1] = True
        if not near.any():
            return out
        sf = self.surface
        rows = np.flatnonzero(near[sf.segment - 1])
        pos = backbone_positions(self.arm, q, sf.segment[rows], sf.fraction[rows])
        hit = np.zeros(len(rows), dtype=bool)
        for o in self.scene.obstacles:
            hit |= o.near(pos, sf.radius[rows] + margin)
        out[sf.segment[rows[hit]] - 1] = True
        return out

    def evaluate(self, q: np.ndarray, v: np.ndarray, near: np.ndarray | None = None
                 ) -> Contacts:
        """The contacts at ``(q, qd)``, on the segments ``near`` (n,) bool (default:
        :meth:`near` at ``q``, no margin)."""
        sf = self.surface
        out = Contacts.none(self.arm.nq)
        if self.self_contact is not None:
            pairs = self.self_contact.candidates(q, 0.0)
            if near is not None:
                pairs = pairs[near[pairs - 1].all(axis=1)]
            out = self.self_contact.evaluate(q, v, pairs)
        near = self.near(q, 0.0) if near is None else near
        rows = np.flatnonzero(near[sf.segment - 1])
        if not rows.size:
            return out
        pts = backbone_points(self.arm, q, sf.segment[rows], sf.fraction[rows])
        return ball_contacts(self.scene, self.model, pts.position, pts.linear, sf.radius[rows],
                             sf.segment[rows], sf.fraction[rows], v).join(out)


def ball_contacts(scene: Scene, model: ContactModel, centre: np.ndarray, linear: np.ndarray,
                  radius: np.ndarray, segment: np.ndarray, fraction: np.ndarray,
                  v: np.ndarray) -> Contacts:
    """The contacts of balls of ``radius`` (k,) [m] at ``centre`` (k, 3) [m], whose centres
    move with ``pdot = linear v`` (``linear`` (k, 3, m) their Jacobians, ``v`` (m,) the
    plant's velocity), with the ``scene`` under ``model`` (module docstring); ``segment``,
    ``fraction`` (k,) say where each ball is on the arm. Every plant's body is such balls
    (:class:`Surface`, :mod:`.contact_bodies`)."""
    prox = scene.query(centre, radius, 0.0)
    hit = prox.distance < 0.0
    if not hit.any():
        return Contacts.none(linear.shape[2])
    k = prox.sphere[hit]
    return overlap_contacts(model, prox.normal[hit], -prox.distance[hit], centre[k], linear[k],
                            radius[k], prox.obstacle[hit], segment[k], fraction[k], v)


def overlap_contacts(model: ContactModel, normal: np.ndarray, depth: np.ndarray,
                     centre: np.ndarray, linear: np.ndarray, radius: np.ndarray,
                     obstacle: np.ndarray, segment: np.ndarray, fraction: np.ndarray,
                     v: np.ndarray) -> Contacts:
    """The contacts of balls overlapping something by ``depth`` (k,) [m] > 0 along the unit
    ``normal`` (k, 3) out of it: the law (module docstring) with the balls' ``linear`` (k, 3,
    m) as the Jacobians of the gap (for a ball pressed on another, the difference of theirs),
    ``v`` (m,) the plant's velocity; the rest (as :class:`Contacts`) says where."""
    Jp = np.ascontiguousarray(linear)
    n = np.ascontiguousarray(normal)
    pdot = np.einsum("kam,m->ka", Jp, v)
    Fn, ft, Q, dq, dv = _law(n, np.asarray(depth, dtype=float), pdot, Jp, model.stiffness,
                             model.exponent, model.dissipation, model.friction,
                             model.stiction_speed)
    return Contacts(centre - radius[:, None] * n, n, Fn, ft, depth, obstacle, segment,
                    fraction, Q, dq, dv, Jp)
