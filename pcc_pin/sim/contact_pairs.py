"""The contact forces of :class:`~pcc_pin.sim.pcc_plant.PCCPlant`'s step, compiled.

:class:`~.contact.ContactForces` gives the contacts of a state as a
:class:`~.contact.Contacts` (for logs, the energy, the viewer); the plant's step needs only
their generalised force ``Q`` and its Jacobians ``dQ/dq``, ``dQ/dqd`` (:mod:`.contact`'s
module docstring), twice a step. Here they take two compiled calls (one per stage) and, where
the closed forms below do not apply, coal's narrow phase on the pairs that can touch:

1. Broad phase, once per step (:meth:`ContactPairs.start`, compiled, on positions only:
   the whole segments' frames, then each point's arc): the segments' arc midpoints
   (:mod:`pcc_pin.model.backbone`'s compiled points); an obstacle farther than ``margin``
   [m] from a segment's ball of radius ``L_i / 2`` + tube radius about its midpoint (which
   holds the arc) is skipped for that segment's balls; the centres of the balls of the
   :class:`~.contact.Surface` of the segments not skipped altogether, and for each ball and
   obstacle not skipped their signed distance, or a
   lower bound on it (:func:`_bound`: exact for planes, balls, and boxes, cylinders and
   capsules with the centre outside the solid; else the distance to the obstacle's local
   bounding box and bounding sphere). The pairs within ``margin`` are the step's
   candidates: a far obstacle costs one bound per segment and nothing else.
2. Per stage (the start's in the same call, the second's in one more): the candidate balls'
   centres (the start's those of the broad phase), their signed distances and normals
   (coal's, :meth:`~.scene.Scene.distance`, only for the pairs whose bound overlaps and is
   not exact: a ball's centre inside a solid, meshes), then the Jacobians of the balls that
   overlap something and the force law (:func:`~.contact._law`) on the overlapping pairs:
   ``[Q | dQ/dq | dQ/dqd]``, or ``Q`` (zero without overlap, no Jacobian computed).

The candidates are fixed for the step (a ball farther than ``margin`` at the start would
need to move ``margin`` within one step to touch: 20 m/s at the plant's 1 ms steps and
radius margin).
"""

from __future__ import annotations

import functools
import math

import numba as nb
import numpy as np

from ..model.backbone import _frames, _points, _position, _shape, slots
from .contact import ContactForces, _law

#: Obstacle kinds of the compiled bounds (:func:`_bound`): coal's distance for the others.
PLANE, BOX, SPHERE, CYLINDER, CAPSULE, OTHER = 0, 1, 2, 3, 4, 5

#: Floats per obstacle in the constants: normal (3), offset, rotation (9), origin (3), local
#: box lo (3), hi (3), bounding sphere centre (3), radius; the shape's radius and half-length
#: (cylinder, capsule).
OBSTACLE = 28
#: Ints in the header of the integer constants: n, d, balls, obstacles, m, the slots of
#: ``delta_L`` and ``psi`` in a segment (-1: none).
HEADER = 7


@nb.njit(cache=True)
def _constants(C, I):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """Views of the packed constants (:class:`ContactPairs`)."""
    n, d, k, J, ka, kt = I[0], I[1], I[2], I[3], I[5], I[6]
    o = 0
    L0 = C[o: o + n]
    o += n
    R0 = C[o: o + 9].reshape((3, 3))
    o0 = C[o + 9: o + 12]
    o += 12
    u, rad = C[o: o + k], C[o + k: o + 2 * k]
    o += 2 * k
    G = C[o: o + OBSTACLE * J].reshape((J, OBSTACLE))
    law = C[o + OBSTACLE * J: o + OBSTACLE * J + 5]
    seg, kind = I[HEADER: HEADER + k], I[HEADER + k: HEADER + k + J]
    return n, (d, ka, kt), k, J, L0, R0, o0, u, rad, G, law, seg, kind


@nb.njit(cache=True)
def _work(X, Y, k, J, m):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """Views of the work arrays: floats ``X``: ball centres (k, 3) and Jacobians (k, 3, m) of
    the step's candidate balls, the pairs' signed distances (P) and normals (P, 3), the
    overlapping pairs' normals and Jacobians of both stages, the force ``[Q | dQ/dq |
    dQ/dqd]``; ints ``Y``: ``[pairs, balls, active pairs at the start, pairs for coal]``
    then the pairs (P, 2), the candidate balls (k), each pair's ball row (P), the pairs that
    need coal's distance (P); ``P = k J``."""
    P = k * J
    o = 0
    pos = X[o: o + 3 * k].reshape((k, 3))
    o += 3 * k
    Jp = X[o: o + 3 * k * m].reshape((k, 3, m))
    o += 3 * k * m
    dist = X[o: o + P]
    normal = X[o + P: o + 4 * P].reshape((P, 3))
    o += 4 * P
    act_n = X[o: o + 6 * P].reshape((2, P, 3))
    o += 6 * P
    act_J = X[o: o + 6 * P * m].reshape((2, P, 3, m))
    o += 6 * P * m
    out = X[o: o + m + 2 * m * m]
    pairs = Y[4: 4 + 2 * P].reshape((P, 2))
    balls = Y[4 + 2 * P: 4 + 2 * P + k]
    index = Y[4 + 2 * P + k: 4 + 3 * P + k]
    coal = Y[4 + 3 * P + k: 4 + 4 * P + k]
    return pos, Jp, dist, normal, act_n, act_J, out, pairs, balls, index, coal


def _sizes(k: int, J: int, m: int) -> tuple[int, int]:
    """Sizes of the work arrays ``X``, ``Y`` of :func:`_work`."""
    P = k * J
    return 3 * k + 3 * k * m + 4 * P + 6 * P + 6 * P * m + m + 2 * m * m, 4 + 4 * P + k


@nb.njit(cache=True)
def _bound(p, r, g, kind, normal):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """The signed distance [m] of the ball ``(p, r)`` to the obstacle of record ``g``
    (:data:`OBSTACLE`) of ``kind``, or a lower bound on it: ``(distance or bound, exact)``,
    the unit normal out of the obstacle into ``normal`` where exact. Exact for a plane, for
    a ball (centres apart), and for a box, cylinder or capsule with the centre outside the
    solid; else the larger of the centre's distances to the obstacle's box (its local
    bounding box in its frame) and to its bounding sphere, less ``r`` (negative where the
    ball may touch: coal decides there)."""
    if kind == PLANE:
        normal[0], normal[1], normal[2] = g[0], g[1], g[2]
        return g[0] * p[0] + g[1] * p[1] + g[2] * p[2] - g[3] - r, True
    dx, dy, dz = p[0] - g[22], p[1] - g[23], p[2] - g[24]
    centre = math.sqrt(dx * dx + dy * dy + dz * dz)
    if kind == SPHERE and centre > 0.0:
        normal[0], normal[1], normal[2] = dx / centre, dy / centre, dz / centre
        return centre - g[25] - r, True
    # the centre in the obstacle's frame: R^T (p - origin), R row-major at g[4:13]
    rx, ry, rz = p[0] - g[13], p[1] - g[14], p[2] - g[15]
    x = g[4] * rx + g[7] * ry + g[10] * rz
    y = g[5] * rx + g[8] * ry + g[11] * rz
    z = g[6] * rx + g[9] * ry + g[12] * rz
    ex = x - min(max(x, g[16]), g[19])  # its offset from the local bounding box
    ey = y - min(max(y, g[17]), g[20])
    ez = z - min(max(z, g[18]), g[21])
    box = math.sqrt(ex * ex + ey * ey + ez * ez)
    if kind == BOX and box > 0.0:
        return _outward(g, ex, ey, ez, box, normal) - r, True
    if kind == CAPSULE:  # the centre's offset from the axis segment (radius g[26])
        ex, ey, ez = x, y, z - math.copysign(min(abs(z), g[27]), z)
        t = math.sqrt(ex * ex + ey * ey + ez * ez)
        if t > 0.0:
            return _outward(g, ex, ey, ez, t, normal) - g[26] - r, True
    if kind == CYLINDER:  # axis z, radius g[26], half-length g[27]
        rho = math.hypot(x, y)
        side, over = rho - g[26], abs(z) - g[27]
        if side > 0.0 or over > 0.0:  # outside the solid
            f = max(side, 0.0) / rho if rho > 0.0 else 0.0
            ex, ey, ez = x * f, y * f, math.copysign(max(over, 0.0), z)
            t = math.sqrt(ex * ex + ey * ey + ez * ez)
            return _outward(g, ex, ey, ez, t, normal) - r, True
    return max(box, centre - g[25]) - r, False


@nb.njit(cache=True)
def _outward(g, ex, ey, ez, t, normal):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """``t``, with ``normal`` the world direction of the local offset ``(ex, ey, ez)``
    (length ``t``) from the obstacle of record ``g`` to a point."""
    for a in range(3):
        normal[a] = (g[4 + 3 * a] * ex + g[5 + 3 * a] * ey + g[6 + 3 * a] * ez) / t
    return t


@nb.njit(cache=True)
def _bounds(C, I, X, Y):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """The candidate pairs' distance bounds and normals from the balls' centres in the work
    array, and the pairs that need coal (those whose bound overlaps and is not exact);
    returns their number."""
    n, d, k, J, L0, R0, o0, u, rad, G, law, seg, kind = _constants(C, I)
    pos, Jp, dist, normal, act_n, act_J, out, pairs, balls, index, coal = _work(
        X, Y, k, J, I[4])
    c = 0
    for p in range(Y[0]):
        j = pairs[p, 1]
        dist[p], exact = _bound(pos[index[p]], rad[pairs[p, 0]], G[j], kind[j], normal[p])
        if not exact and dist[p] < 0.0:
            coal[c] = p
            c += 1
    Y[3] = c
    return c


@nb.njit(cache=True)
def _stage(q, v, C, I, X, Y, stage):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """The force law (:func:`~.contact._law`) on the overlapping pairs (distances and
    normals in the work array) at ``(q, v)``: ``[Q | dQ/dq | dQ/dqd]`` (stage 0) or ``Q``
    into the work array's force; their normals and Jacobians kept (the Jacobians computed
    here, of the overlapping balls only); returns their number."""
    n, d, k, J, L0, R0, o0, u, rad, G, law, seg, kind = _constants(C, I)
    m = v.size
    pos, Jp, dist, normal, act_n, act_J, out, pairs, balls, index, coal = _work(X, Y, k, J, m)
    K, B = Y[0], Y[1]
    touch = np.zeros(B, np.bool_)
    for p in range(K):
        touch[index[p]] |= dist[p] < 0.0
    rows = np.flatnonzero(touch)
    if stage == 0:
        Y[2] = 0
    if rows.size == 0:  # what the law gives without contacts
        out[:m if stage else m + 2 * m * m] = 0.0
        return 0
    b = balls[rows]
    R = rows.size
    curv, L, psi = _shape(q, L0, *d)
    Jr = np.zeros((R, 3, m))
    _points(curv, L, R0, o0, *d, psi, seg[b], u[b], np.empty((R, 3)), np.empty((R, 3, 3)),
            Jr, np.zeros((R, 3, m)))
    for r in range(R):
        Jp[rows[r]] = Jr[r]
    depth = np.empty(K)
    pdot = np.empty((K, 3))
    an, aJ = act_n[stage], act_J[stage]
    A = 0
    for p in range(K):
        if not dist[p] < 0.0:
            continue
        i = index[p]
        depth[A] = -dist[p]
        for a in range(3):
            an[A, a] = normal[p, a]
            acc = 0.0
            for r in range(m):
                aJ[A, a, r] = Jp[i, a, r]
                acc += Jp[i, a, r] * v[r]
            pdot[A, a] = acc
        A += 1
    _, _, Q, Dq, Dv = _law(an[:A], depth[:A], pdot[:A], aJ[:A], law[0], law[1], law[2],
                           law[3], law[4])
    out[:m] = Q
    if stage == 0:
        out[m: m + m * m] = Dq.ravel()
        out[m + m * m:] = Dv.ravel()
        Y[2] = A
    return A


@nb.njit(cache=True)
def _start(q, v, C, I, X, Y, margin):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """Step 1 (module docstring) at ``q``: the candidate pairs (ball by ball) and balls into
    the work arrays; then, unless some need coal, the stage-0 force at ``(q, v)``. Returns
    the number of pairs, negative if coal is needed first. Positions only (the frames of
    the whole segments once, then each point's arc)."""
    n, d, k, J, L0, R0, o0, u, rad, G, law, seg, kind = _constants(C, I)
    m = q.size
    pos, Jp, dist, normal, act_n, act_J, out, pairs, balls, index, coal = _work(X, Y, k, J, m)
    curv, L, psi = _shape(q, L0, *d)
    Rb, ob = _frames(curv, L, psi, R0, o0)
    p, c, n3 = np.empty(3), np.empty(3), np.empty(3)
    near = np.zeros(J, np.bool_)  # the obstacles near the current segment
    tube = rad.max()
    K = B = 0
    last, any_near = -1, False
    for b in range(k):
        i = seg[b] - 1
        if i != last:
            # an arc of length L_i lies in the ball of radius L_i / 2 about its midpoint: a
            # ball of it is tested only against the obstacles that ball (with the tube)
            # comes within margin of (a bound is 1-Lipschitz in the centre, so no pair is
            # lost; inside a solid both are below zero)
            last = i
            _position(curv, L, Rb, ob, i, 0.5, p, c)
            any_near = False
            for j in range(J):
                near[j] = _bound(c, 0.5 * L[i] + tube, G[j], kind[j], n3)[0] <= margin
                any_near |= near[j]
        if not any_near:
            continue
        _position(curv, L, Rb, ob, i, u[b], p, c)
        new = True
        for j in range(J):
            if near[j] and _bound(c, rad[b], G[j], kind[j], n3)[0] <= margin:
                pairs[K, 0], pairs[K, 1] = b, j
                if new:
                    balls[B] = b
                    pos[B] = c  # the centre of _points, to the bit
                    B += 1
                    new = False
                index[K] = B - 1
                K += 1
    Y[0], Y[1], Y[2] = K, B, 0
    if K == 0:
        return 0
    if _bounds(C, I, X, Y):
        return -K
    _stage(q, v, C, I, X, Y, 0)
    return K


@nb.njit(cache=True)
def _second(q, v, C, I, X, Y):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """The second stage's force ``Q`` at ``(q, v)`` into the work array, on the step's pairs;
    returns -1 (nothing done but the centres and bounds) if some pairs need coal first,
    else 0."""
    n, d, k, J, L0, R0, o0, u, rad, G, law, seg, kind = _constants(C, I)
    pos, Jp, dist, normal, act_n, act_J, out, pairs, balls, index, coal = _work(
        X, Y, k, J, q.size)
    curv, L, psi = _shape(q, L0, *d)
    Rb, ob = _frames(curv, L, psi, R0, o0)
    p = np.empty(3)
    for r in range(Y[1]):
        _position(curv, L, Rb, ob, seg[balls[r]] - 1, u[balls[r]], p, pos[r])
    if _bounds(C, I, X, Y):
        return -1
    _stage(q, v, C, I, X, Y, 1)
    return 0


@nb.njit(cache=True)
def _slip_reverses(v, v1, C, I, X, Y):  # noqa: ANN001, ANN202  # pragma: no cover - jit
    """:meth:`~.contact.Contacts.slip_reverses` of the start's overlapping pairs."""
    n, d, k, J, L0, R0, o0, u, rad, G, law, seg, kind = _constants(C, I)
    m = v.size
    pos, Jp, dist, normal, act_n, act_J, out, pairs, balls, index, coal = _work(X, Y, k, J, m)
    for p in range(Y[2]):
        N, Jc = act_n[0, p], act_J[0, p]
        a = np.zeros(3)
        b = np.zeros(3)
        for x in range(3):
            for r in range(m):
                a[x] += Jc[x, r] * v[r]
                b[x] += Jc[x, r] * v1[r]
        a -= (N @ a) * N
        b -= (N @ b) * N
        if math.sqrt(a @ a) > law[4] and a @ b < 0.0:
            return True
    return False


class ContactPairs:
    """The compiled contact of a :class:`~.contact.ContactForces` (module docstring), for a
    plant whose arm is in ``theta_xy`` coordinates. Its constants and work live in four
    arrays (every array argument of a compiled call costs ~0.1 us).

    Args:
        contact: the arm, scene, surface and contact model.
    """

    def __init__(self, contact: ContactForces) -> None:
        arm, scene, sf, cm = contact.arm, contact.scene, contact.surface, contact.model
        self.scene = scene
        obs = scene.obstacles
        k, J, m = len(sf.segment), len(obs), arm.nq
        G = np.zeros((J, OBSTACLE))
        for j, o in enumerate(obs):
            R, t = o.placement[:3, :3], o.placement[:3, 3]
            if o.kind == "plane":
                G[j, :3], G[j, 3] = R[:, 2], R[:, 2] @ t
                continue
            box = o.geometry.aabb_local  # computed by Obstacle
            lo, hi = np.asarray(box.min_), np.asarray(box.max_)
            centre = R @ (0.5 * (lo + hi)) + t
            radius = o.size[0] if o.kind == "sphere" else 0.5 * np.linalg.norm(hi - lo)
            shape = (o.size[0], 0.5 * o.size[1]) if o.kind in ("cylinder", "capsule") \
                else (0.0, 0.0)
            G[j, 4:] = np.concatenate([R.ravel(), t, lo, hi, centre, [radius], shape])
        self._C = np.concatenate([arm.lengths, arm.base[:3, :3].ravel(), arm.base[:3, 3],
                                  sf.fraction, sf.radius, G.ravel(),
                                  [cm.stiffness, cm.exponent, cm.dissipation, cm.friction,
                                   cm.stiction_speed]]).astype(float)
        kind = [{"plane": PLANE, "box": BOX, "sphere": SPHERE, "cylinder": CYLINDER,
                 "capsule": CAPSULE}.get(o.kind, OTHER) for o in obs]
        self._I = np.array([arm.n_segments, arm.layout.per_segment, k, J, m, *slots(arm)]
                           + list(sf.segment) + kind, dtype=np.int64)
        nx, ny = _sizes(k, J, m)
        self._X, self._Y = np.zeros(nx), np.zeros(ny, np.int64)
        _load_compiled()
        self._rad = sf.radius
        (self._pos, _, self._dist, self._normal, _, _, self._out, self._pairs, _,
         self._index, self._coal) = _work(self._X, self._Y, k, J, m)
        self._m = m

    @property
    def pairs(self) -> np.ndarray:
        """The step's candidate pairs (K, 2): ball (of the :class:`~.contact.Surface`),
        obstacle."""
        return self._pairs[: self._Y[0]]

    def start(self, q: np.ndarray, v: np.ndarray, margin: float) -> int:
        """Broad phase at ``q`` (module docstring; the pairs within ``margin`` [m]) and, if
        any, the stage-0 force at ``(q, qd)`` for :meth:`forces`; returns their number."""
        K = _start(q, v, self._C, self._I, self._X, self._Y, float(margin))
        if K < 0:
            self._narrow()
            _stage(q, v, self._C, self._I, self._X, self._Y, 0)
        return abs(K)

    def _narrow(self) -> None:
        """coal's signed distance and normal of the pairs that need them."""
        pairs, pos, index, rad = self._pairs, self._pos, self._index, self._rad
        for p in self._coal[: self._Y[3]]:
            b, j = pairs[p]
            hit = self.scene.distance(int(j), pos[index[p]], float(rad[b]))
            self._dist[p], self._normal[p] = (1.0, 0.0) if hit is None else hit[:2]

    def forces(self, q: np.ndarray, v: np.ndarray, stage: int) -> np.ndarray:
        """``[Q | dQ/dq | dQ/dqd]`` at the start of the step (stage 0: that of
        :meth:`start`), or ``Q`` at ``(q, qd)`` (stage 1), of the step's pairs (a copy)."""
        m = self._m
        if stage == 0:
            return self._out.copy()
        if _second(q, v, self._C, self._I, self._X, self._Y):
            self._narrow()
            _stage(q, v, self._C, self._I, self._X, self._Y, 1)
        return self._out[:m].copy()

    def slip_reverses(self, v: np.ndarray, v1: np.ndarray) -> bool:
        """Whether a contact at the start of the step sliding faster than the stiction speed
        at ``v`` would slide the other way at ``v1``
        (:meth:`~.contact.Contacts.slip_reverses`)."""
        return bool(self._Y[2]) and _slip_reverses(v, v1, self._C, self._I, self._X,
                                                   self._Y)


@functools.cache  # once a process
def _load_compiled() -> None:
    """Load the broad phase and the stages from numba's cache at a plant's construction, not
    inside its first step, which took ~50-70 ms for them (the force dry run's first period,
    against 0.5 ms). Other argument types still compile lazily."""
    v, n = "float64[::1]", "int64[::1]"
    _start.compile(f"int64({v}, {v}, {v}, {n}, {v}, {n}, float64)")
    _stage.compile(f"int64({v}, {v}, {v}, {n}, {v}, {n}, int64)")
    _second.compile(f"int64({v}, {v}, {v}, {n}, {v}, {n})")
    _slip_reverses.compile(f"boolean({v}, {v}, {v}, {n}, {v}, {n})")
