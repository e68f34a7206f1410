"""Clearance from obstacles: distances of the arm's tube to a scene, with their Jacobians, and
tip IK that keeps every arc point a margin away.

The tube is the contact's :class:`~pcc_pin.sim.contact.Surface` (balls of radius ``r_i`` at most
one radius apart on the backbone). Ball ``k`` (centre ``p_k(c)``,
:func:`~pcc_pin.model.backbone.backbone_points`) and an obstacle are ``d_k`` apart (coal's
signed distance, :meth:`~pcc_pin.sim.scene.Scene.query`; < 0: they overlap), with ``n_k`` the
unit normal out of the obstacle at the nearest points; moving the centre by ``dp`` changes
the distance by ``n_k . dp`` (the gradient of the distance between convex shapes), so::

    d d_k / dc = n_k^T J_p,k(c)          (1, nq), closed form.

:func:`clear_reach` solves the tip IK as the constrained least squares::

    min_c |tip(c) - p*|^2 / 2 + w |c - c_rest|^2 / 2
    s.t.  d_k(c) >= margin,  |theta_i| <= theta_max

by SLSQP (:func:`scipy.optimize.minimize`) with those Jacobians and the model's tip
Jacobian, from a warm start; ``w`` (default ``1e-4 L^2``, ``L`` the arm's length) only picks
a posture among the redundant ones. :func:`clear_path` follows a tip path through a sequence of
such solves (each warm-started from the last), so the whole motion keeps the margin, and says
where a target is out of reach without contact (the nearest tip with clearance is farther
than the tolerance).

The executed motion trails the plan: the loop's tracking error moves every ball of the tube
off its planned place. :func:`tracking_allowance` is the largest such deviation when the
default loop tracks the plan on the nominal plant (the controller's model, free space: the
loop's own error, feed-forward, sampling and delay included; model error not); planning with
``margin + allowance`` (:func:`tracked_path`) keeps the *executed* tube the margin away, the
new plan's allowance checked not to exceed the one it was planned with. (A bound from the
delay alone, ``|v_k| T``, came out ten times too small on Sec. VI's arm: the error is the
loop's dynamics, not its delay.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ..errors import InputError
from ..model.arm import SoftArm
from ..model.backbone import backbone_points
from ..sim.contact import Surface
from ..sim.scene import Scene
from .ik import REACH_TOLERANCE, THETA_MAX

#: Sampling step [s] of the tube's deviation (:func:`tracking_allowance`): waypoint splines
#: vary over their knots' spacing (~0.1 s), far slower.
SPEED_STEP = 0.005
#: Distances beyond this [m] are not queried (coal's narrow phase only runs where it matters).
QUERY_RANGE = 0.2


def clearances(arm: SoftArm, scene: Scene, c: np.ndarray, reach: float = QUERY_RANGE
               ) -> tuple[np.ndarray, np.ndarray]:
    """``(d, dd/dc)``: each ball-obstacle pair's signed distance [m] (k,) within ``reach``
    [m] and its Jacobian (k, nq) in ``theta_xy`` (module docstring) at the curvature vectors
    ``c``."""
    return _pairs(arm, scene, c, reach)[1:]


def _pairs(arm: SoftArm, scene: Scene, c: np.ndarray, reach: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`clearances` with each pair's key (``ball * len(scene) + obstacle``), sorted by
    it: ``(keys (k,), d (k,), dd/dc (k, nq))``."""
    xy = arm.with_coordinates("theta_xy")
    sf = Surface.of(xy)
    pts = backbone_points(xy, c, sf.segment, sf.fraction)
    prox = scene.query(pts.position, sf.radius, reach)
    J = np.einsum("ka,kam->km", prox.normal, pts.linear[prox.sphere])
    keys = prox.sphere * len(scene) + prox.obstacle
    order = np.argsort(keys, kind="stable")
    return keys[order], prox.distance[order], J[order]


@dataclass(frozen=True)
class ClearReach:
    """A solve of :func:`clear_reach`: the curvature vectors ``c`` (nq,), the tip's distance
    to the target ``error`` [m], the smallest ``clearance`` [m] of the tube (inf: nothing
    within range), and ``reached`` (``error`` within the tolerance)."""

    c: np.ndarray
    error: float
    clearance: float
    reached: bool


def clear_reach(arm: SoftArm, scene: Scene, target: object, margin: float,
                start: np.ndarray | None = None, rest: np.ndarray | None = None,
                theta_max: float = THETA_MAX, weight: float | None = None,
                max_change: float | None = None) -> ClearReach:
    """The constrained tip IK of the module docstring for ``target`` (3,) [m], keeping the
    tube ``margin`` [m] >= 0 from every obstacle, from ``start`` (theta_xy, default
    straight); ``reached`` within :data:`~pcc_pin.control.ik.REACH_TOLERANCE` of the length.
    ``max_change`` [rad]: each coordinate stays within that of ``start`` (a trust region: a
    path's postures then change continuously instead of jumping to another branch).

    The answer is a converged pass's (Kraft's test at ``ftol = 1e-12``: the last step changed
    the cost by < 1e-12 m^2 and the constraints are violated by < 1e-12 m in sum, so the
    margin holds to that; a tip rounded differently or a target moved by up to 1e-9 m give
    the same answer, tested); a pass stopped at the iteration limit is continued from where
    it stopped (at most 4 passes).

    Raises:
        InputError: a negative margin, a target not (3,), an extensible arm.
    """
    if not 0.0 <= margin < math.inf:
        raise InputError(f"margin must be finite and >= 0 [m], got {margin}")
    if arm.extensible:
        raise InputError("clear_reach takes arms of bending segments (not extensible)")
    p = np.asarray(target, dtype=float)
    if p.shape != (3,):
        raise InputError(f"target must be (3,) [m], got shape {p.shape}")
    xy = arm.with_coordinates("theta_xy")
    n, nq = arm.n_segments, arm.nq
    length = float(arm.lengths.sum())
    w = 1e-4 * length ** 2 if weight is None else float(weight)
    c0 = np.zeros(nq) if start is None else np.asarray(start, float).copy()
    cr = np.zeros(nq) if rest is None else np.asarray(rest, float)
    reach = margin + QUERY_RANGE

    def cost(c: np.ndarray) -> tuple[float, np.ndarray]:
        e = xy.tip(c) - p
        dc = c - cr
        return (0.5 * e @ e + 0.5 * w * dc @ dc, xy.tip_jacobian(c).T @ e + w * dc)

    # SLSQP takes constraints of a fixed size: one per ball-obstacle pair within reach where
    # a pass starts (each pair its own smooth distance: the k smallest, sorted, permute their
    # Jacobian rows as the order changes, and SLSQP then stalled at its iteration limit on a
    # point that one ulp of the tip moved), passes repeated until one converges on them all
    def bends(c: np.ndarray) -> np.ndarray:
        return theta_max ** 2 - np.sum(c.reshape(n, 2) ** 2, axis=1)

    def bends_jac(c: np.ndarray) -> np.ndarray:
        out = np.zeros((n, nq))
        for i in range(n):
            out[i, 2 * i: 2 * i + 2] = -2.0 * c[2 * i: 2 * i + 2]
        return out

    c = c0
    for _ in range(4):
        keys = _pairs(xy, scene, c, reach)[0]  # the pairs within reach where the pass starts

        def pairs(x: np.ndarray, keys: np.ndarray = keys) -> tuple[np.ndarray, np.ndarray]:
            """Each pair's ``d - margin`` (a pair that left the query range at ``reach -
            margin``, where it left: continuous) and its Jacobian."""
            k, d, J = _pairs(xy, scene, x, reach)
            at = np.searchsorted(keys, k)
            kept = at < keys.size
            kept[kept] = keys[at[kept]] == k[kept]
            out, jac = np.full(keys.size, reach - margin), np.zeros((keys.size, nq))
            out[at[kept]], jac[at[kept]] = d[kept] - margin, J[kept]
            return out, jac

        cons = [{"type": "ineq", "fun": bends, "jac": bends_jac}]
        if keys.size:
            cons.append({"type": "ineq", "fun": lambda x, f=pairs: f(x)[0],
                         "jac": lambda x, f=pairs: f(x)[1]})
        bounds = None if max_change is None else list(zip(c0 - max_change, c0 + max_change))
        res = scipy.optimize.minimize(cost, c, jac=True, method="SLSQP", constraints=cons,
                                      bounds=bounds, options={"maxiter": 500, "ftol": 1e-12})
        c = res.x
        k, d, _ = _pairs(xy, scene, c, reach)
        if res.success and np.isin(k, keys).all():  # converged, on every pair within reach
            break
    err = float(np.linalg.norm(xy.tip(c) - p))
    return ClearReach(c, err, float(d.min()) if d.size else math.inf,
                      err <= REACH_TOLERANCE * length)


@dataclass(frozen=True)
class ClearPath:
    """:func:`clear_path`'s result: ``c`` (T, nq) the postures, ``error`` (T,) [m] each tip's
    distance to its target, ``clearance`` (T,) [m] the tube's smallest distance to the scene,
    ``reached``: the last target reached with the margin kept everywhere."""

    c: np.ndarray
    error: np.ndarray
    clearance: np.ndarray
    reached: bool


def clear_path(arm: SoftArm, scene: Scene, targets: object, margin: float,
               start: np.ndarray | None = None, theta_max: float = THETA_MAX,
               max_change: float = 0.05) -> ClearPath:
    """Postures following the tip ``targets`` (T, 3) [m] with the tube ``margin`` [m] from
    the scene (:func:`clear_reach` at each, warm-started from the last and within
    ``max_change`` [rad] of it; the first from ``start``, theta_xy, default
    straight). Intermediate targets the constraint forbids are approached as near as the
    margin allows; ``reached`` says whether the last one is within the tolerance with the
    margin kept on the whole path (else the target is out of reach without contact)."""
    P = np.asarray(targets, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 1:
        raise InputError(f"targets must be (T, 3) [m], got shape {P.shape}")
    c = np.zeros(arm.nq) if start is None else np.asarray(start, float)
    out = []
    for p in P:
        r = clear_reach(arm, scene, p, margin, start=c, theta_max=theta_max,
                        max_change=max_change)
        c = r.c
        out.append(r)
    cl = np.array([r.clearance for r in out])
    return ClearPath(np.array([r.c for r in out]), np.array([r.error for r in out]), cl,
                     bool(out[-1].reached and cl.min() >= margin * (1 - 1e-6)))


def tracking_allowance(arm: SoftArm, reference: object, duration: float, rate_hz: float
                       ) -> float:
    """The largest distance [m] between a tube ball's executed and planned places (module
    docstring) when the default loop at ``rate_hz`` [Hz] tracks the configuration
    ``reference`` (``t -> (c, dc, ddc)``, ``theta_xy``) for ``duration`` [s] on the nominal
    plant (:class:`~pcc_pin.sim.pcc_plant.PCCPlant` of ``arm``, free space), checked every
    :data:`SPEED_STEP`."""
    from ..sim.pcc_plant import PCCPlant
    from .closed_loop import run_closed_loop

    if not (0.0 < rate_hz < math.inf and 0.0 < duration < math.inf):
        raise InputError(f"rate_hz [Hz] and duration [s] must be finite and > 0, got "
                         f"{rate_hz}, {duration}")
    xy = arm.with_coordinates("theta_xy")
    log = run_closed_loop(PCCPlant(xy), xy, reference, duration, rate_hz, progress=False)
    sf = Surface.of(xy)
    worst = 0.0
    for k in range(0, len(log.t), max(1, round(SPEED_STEP * rate_hz))):
        done = backbone_points(xy, log.q[k], sf.segment, sf.fraction).position
        plan = backbone_points(xy, np.asarray(reference(log.t[k])[0], float),  # type: ignore[operator]
                               sf.segment, sf.fraction).position
        worst = max(worst, float(np.linalg.norm(done - plan, axis=1).max()))
    return worst


def tracked_path(arm: SoftArm, scene: Scene, targets: object, times: object, margin: float,
                 rate_hz: float, start: np.ndarray | None = None
                 ) -> tuple[ClearPath, object, float]:
    """The postures of :func:`clear_path` whose *executed* motion keeps ``margin`` [m] (module
    docstring): planned at the margin, made a configuration reference through the ``times``
    (T,) [s] (:func:`~pcc_pin.control.waypoints.waypoint_reference`, quintic), then planned
    again at ``margin +`` :func:`tracking_allowance` of it (the loop at ``rate_hz``, run
    until 0.5 s after the last time) until the new plan's allowance is within 5 % of the one
    it was planned with (at most three passes). Returns ``(plan, reference, allowance
    [m])``; ``plan.reached`` refers to ``margin + allowance``."""
    from .waypoints import Waypoints, waypoint_reference

    T = np.asarray(times, dtype=float)

    def plan_at(m: float) -> tuple[ClearPath, object, float]:
        p = clear_path(arm, scene, targets, m, start=start)
        ref = waypoint_reference(Waypoints(T, p.c, "configuration", "theta_xy"))
        return p, ref, tracking_allowance(arm, ref, float(T[-1]) + 0.5, rate_hz)

    allowance = plan_at(margin)[2]
    for _ in range(3):
        plan, ref, new = plan_at(margin + allowance)
        if new <= 1.05 * allowance:
            break
        allowance = new
    return plan, ref, allowance
