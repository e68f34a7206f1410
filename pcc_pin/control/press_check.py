"""Whether a force task can be pressed: checks before a run of
:class:`~pcc_pin.control.interaction.HybridForceControl`.

:func:`normal_inverse` is a weighted generalised inverse of the tip Jacobian's normal row,
:func:`normal_row` the force law's (``r``, weighted by the arm's impedance ``D + K_O B``;
:mod:`~pcc_pin.control.interaction`'s docstring);
:func:`check_press` plans the contact phase of a task (where its path is at or below the
surface's ``level``, its force > 0) on the model and raises before any work where the force law
cannot hold the contact along it.

The plan. At each sample the tip is put on the surface (the path's tangential part at
``level``; :func:`~pcc_pin.control.ik.nearest_reachable`, warm-started along the whole path
from its start, the approach included) and
moves with the path's tangential velocity ``v``, the posture rate the least-squares one
``cd = J^+ v``. In contact the law's normal row is ``n . f_c = -phi + r^T (B cdd + (C + D) cd)``
less what it feeds forward of the measured motion's own damping, held to ``2
INTEGRAL_SHARE`` x the force (a posture running away is not fed back without bound; the
integral, at most ``INTEGRAL_SHARE`` x the force, is left for the model's error). The plan's
normal load ``|r^T (C + D) cd|`` [N] above that, ``2 INTEGRAL_SHARE F_d`` (= ``F_d``), is
more than the feed-forward covers: the contact
force is predicted to fall to zero (or, pressing the other way, to run away), whatever its
gains. It grows without bound where the slide takes the tip to the edge of the arm's
workspace on the surface (``r`` and ``cd`` both diverge where ``J W^-1 J^T`` loses rank along
``n``): measured on random arms (``scripts/press_random_arms.py``), seed 0 arm 3 (82 kN at
4.1 s; the run lost the contact at 2.8 s, where the plan reads 2.3 N) and seed 3 arm 5 (the
run pressed 15.6 N at 4.9 s). The inertial part ``r^T B cdd`` is left out (slides at cm/s).

The stiffness along the normal. Where ``n`` nears the edge of ``J``'s range (the arm nearly
straight along it) ``r`` grows as ``sqrt(k_n)``, ``k_n = r^T K r = n^T (J K^-1 J^T)^+ n``
the tip's normal stiffness through the arm's own bending: so does the arm's own damping
along the normal, and with it the drive an approach brings to the contact
(:func:`~pcc_pin.control.contact_mode.drive_damping`, ``mode_touch_speed``: its speed tends
to zero). :func:`check_normal_stiffness` refuses where the arm is stiffer there than the
contact it presses (``k_n > k_c``, :func:`contact_stiffness` at the task's force): the tip's
normal compliance is then the contact's, not the arm's that the force law bends; the limit
:func:`normal_inverse` refuses is ``k_n`` infinite. On the draws of
``scripts/press_random_arms.py`` (seeds 1798155996, 1798142280, 1798155068, 1798154730,
1798142192, 1798164267, 1798165029; 2, 3) ``k_n`` at the IK's touch-down posture is 6-1600
N/m where the press ran (``k_c`` 1.8e3-1.5e4 N/m); the check refused five draws, each refused
before by the other checks (reach, load, a straight arm).

The body off the surface. The force law holds one contact, the tip's ball's; a second one
along the body takes part of the normal force where the law's tip Jacobian does not see it
(the observer's tip force reads low, the law presses harder, the body carries it).
:func:`check_body_clearance` refuses a plan posture where a ball of the tube
(:class:`~pcc_pin.sim.contact.Surface`, radii ``arm.radii``) other than the tip's is nearer the
plane than a margin: the depth the tip's ball sinks into the surface at the task's force
(:func:`penetration`, the contact law inverted: the posture carries the body down with the tip
by about as much) plus the plan's own tip error (the IK's distance to the surface point). The
loop's tracking is not in it. The run's redundant posture is the IK's
(:class:`~pcc_pin.control.ik.TipIK`), which starts at the arm's posture and relaxes in the
null space toward its rest posture (straight) with the slow root of ``s^2 + k_null s +
k_rest`` (defaults 5 1/s, 1 1/s^2: 0.21 1/s, 4.8 s); the plan's (Gauss-Newton from straight)
is where it relaxes to, so on the plan's postures the check refuses a press whose body
would come down if held long enough, also one that ends before it does; given the run's
start (:func:`ik_postures`: ``HybridForceControl(..., start=q0)``) it checks the IK's postures
followed from there instead, the margin's tip error then the IK's. Measured on
``scripts/press_random_arms.py`` (the check skipped): seed 1798173718 arm 1 (6 segments,
a 37.6 mm tube on segment 5 ahead of a 122 mm, 12.2 mm tip segment) plans segment 5's end
22.6 mm into the plane from touch-down on; the run held it 11.3 mm off at touch-down
(2.4 s), its posture 0.75 -> 0.55 rad from the plan's by 4.0 s, touched at the slide's start
(4.1 s) and pressed 6.4 N there (12.8x the set force); seed 2 arm 0 (19.7 mm into it)
pressed 9.7 N on segment 5 (19.5x). Seed 1 arm 5 (7.2 mm into it, segment 4's end) ran
stable: its posture relaxed from 0.70 to 0.23 rad off the plan's (the 4.8 s above) and
segment 4 came from 93 to 13 mm off the plane by the lift; refused on the plan. Followed
from the run's start the check refuses 1798173718 arm 1 at 4.04 s (the run touched at 4.1 s)
and seed 2 arm 0 at 5.29 s, and passes seed 1 arm 5 and seed 1798180339 arm 1 (the plan:
segment 4 13.4 mm into the plane; run without the check, the tip's ball its only contact, 0.21
% off the force in the slide); on the draws of 21 seeds nothing else changes. The pressed draws
of seeds 1798164267, 1798155996, 1798142280, 1798155068, 1798165799, 1798165029 and
1798173718's others plan at least 4.1 mm (margins 0.07-0.42 mm).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..errors import ContactError, InputError
from ..model.arm import SoftArm
from ..model.backbone import backbone_positions
from ..sim import scene as sc
from ..sim.contact import ContactModel, Surface
from .force_task import ForceTask
from .gains import DEFAULT_RATE_HZ
from .ik import REACH_TOLERANCE, THETA_MAX, TipIK, nearest_reachable
from .observer import default_bandwidth

#: Largest part of the unit normal outside the tip Jacobian's range (:func:`normal_inverse`).
RANGE_TOL = 1e-6


def weighted_range(J: np.ndarray, Winv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(w, V)``: the eigenvalues ``w`` (k,) and unit eigenvectors ``V`` (3, k) of ``J W^-1
    J^T`` kept for the pseudo-inverse on ``J``'s range (those below ``1e-12`` of the largest
    dropped), for the tip Jacobian ``J`` (3, nq) and an inverse weight ``Winv`` (nq, nq)."""
    w, V = np.linalg.eigh(J @ Winv @ J.T)
    keep = w > 1e-12 * w.max()
    return w[keep], V[:, keep]


def impedance_inverse(D: np.ndarray, B: np.ndarray, bandwidth: float | None = None
                      ) -> np.ndarray:
    """``(D + K_O B)^-1`` (nq, nq): the inverse of :func:`normal_row`'s weight for the damping
    ``D`` [N m s] and mass matrix ``B`` [kg m^2], ``K_O`` = ``bandwidth`` [1/s] (default
    :func:`~.observer.default_bandwidth` at the default rate, HybridForceControl's).

    Raises:
        InputError: ``bandwidth`` not finite and > 0.
    """
    k_o = default_bandwidth(DEFAULT_RATE_HZ) if bandwidth is None else float(bandwidth)
    if not 0.0 < k_o < math.inf:
        raise InputError(f"bandwidth must be finite and > 0 [1/s], got {bandwidth}")
    return np.linalg.inv(D + k_o * B)


def normal_inverse(J: np.ndarray, Kinv: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``r = K^-1 J^T (J K^-1 J^T)^+ n`` (nq,) (module docstring): for the tip Jacobian ``J``
    (3, nq), the inverse weight ``Kinv`` (nq, nq; the stiffness's for ``k_n``,
    :func:`normal_row`'s impedance for the force law) and the unit normal ``n`` (3,), with
    ``r^T J^T = n^T`` (then ``r^T J_n^T = 1``); the pseudo-inverse on ``J``'s range where
    ``J`` loses rank (its eigenvalues below ``1e-12`` of the largest dropped).

    Raises:
        ContactError: ``n`` is not in that range (its part outside above
            :data:`RANGE_TOL`): a normal along a straight arm's axis.
    """
    w, V = weighted_range(J, Kinv)
    a = V.T @ n
    if np.linalg.norm(n - V @ a) > RANGE_TOL:
        raise ContactError(
            "HybridForceControl: the surface's normal has a part no bending moment produces "
            f"(the tip Jacobian has rank {V.shape[1]}, the normal along the arm's axis: "
            "a straight arm pressing along itself); bend the arm before the contact (a task "
            "whose press point is not straight below or above the base)")
    return Kinv @ J.T @ (V @ (a / w))


def normal_row(J: np.ndarray, D: np.ndarray, B: np.ndarray, n: np.ndarray,
               bandwidth: float | None = None) -> np.ndarray:
    """The force law's normal row ``r`` (nq,): :func:`normal_inverse` weighted by the arm's
    own impedance at the observer's bandwidth, ``W = D + K_O B`` (``D`` (nq, nq) [N m s] its
    damping, ``B`` (nq, nq) [kg m^2] its mass matrix, ``K_O`` = ``bandwidth`` [1/s] as
    :func:`impedance_inverse`'s; ``J`` (3, nq), the unit ``n`` (3,) as there): ``r = W^-1 J^T
    (J W^-1 J^T)^+ n``, ``J r = n``.

    It minimises ``r^T W r`` under ``J r = n``, so ``r^T W N = 0`` for ``J N = 0``: a posture
    motion the tip does not make, ``cd = N a``, loads the contact's normal balance
    (:mod:`~pcc_pin.control.interaction`: ``n . f_c = -phi + r^T (B cdd + (C + D) cd)``) with
    ``r^T (D cd + B cdd) = 0`` where it moves at the rate ``cdd = K_O cd``: the arm's damping
    and inertia cancel in the row at the rate where the force loop (``w_F = K_O / 4``) stops
    rejecting loads, the damping's share dominating the slower motions (the IK's null-space
    relaxation) and the inertia's the faster (a stick-slip's break-away). The stiffness ``K``
    instead (:func:`normal_inverse` with ``K^-1``) left the break-away's posture acceleration
    in the row (``r^T B`` -0.68 kg x a tangential tip acceleration on
    ``scripts/press_random_arms.py``'s seed 1798165029 arm 3: 13.94 % off 0.5 N in the slide;
    this row 4.34 %); ``K + K_O^2 B`` left the damping of the null-space relaxation in it
    (-0.5 to -10 N on seed 1798142280 arm 5, beyond what the force law fed forward: the tip
    off the plane for 4 s), and toward ``B`` alone (dynamically consistent: ``K + w^2 B``,
    ``w >= 100`` 1/s) the 13-15 % came back (:mod:`~pcc_pin.control.contact_mode`'s "the
    row's weight").

    Raises:
        InputError: ``bandwidth`` not finite and > 0.
        ContactError: as :func:`normal_inverse`.
    """
    return normal_inverse(J, impedance_inverse(D, B, bandwidth), n)


def contact_stiffness(contact: ContactModel, force: float) -> float:
    """``k_c = dF/ddelta = e k^(1/e) F^(1 - 1/e)`` [N/m] of ``contact``'s normal law at the
    normal force ``force`` [N] > 0 (dissipation aside)."""
    e = contact.exponent
    return e * contact.stiffness ** (1.0 / e) * force ** (1.0 - 1.0 / e)


def check_normal_stiffness(J: np.ndarray, Kinv: np.ndarray, n: np.ndarray, k_c: float,
                           where: str) -> float:
    """``k_n = n^T (J K^-1 J^T)^+ n = r^T K r`` [N/m], the tip's stiffness along the unit
    ``n`` (3,) through the arm's own ``K`` (``Kinv`` (nq, nq) its inverse, ``J`` (3, nq) the
    tip Jacobian; ``r`` :func:`normal_inverse`), checked against the contact's ``k_c`` [N/m]
    (module docstring); ``where`` names the place in the error.

    Raises:
        ContactError: ``k_n > k_c``, or ``n`` outside ``J``'s range (:func:`normal_inverse`).
    """
    r = normal_inverse(J, Kinv, n)
    k_n = float(r @ np.linalg.solve(Kinv, r))
    if k_n > k_c:
        raise ContactError(
            f"{where}: the arm is stiffer along the surface's normal (k_n = "
            f"{k_n:.3g} N/m through its own bending stiffness) than the contact it presses "
            f"(k_c = {k_c:.3g} N/m at the task's force): the normal is nearly along the arm's "
            "axis, where no bounded moment presses (its own damping along the normal grows as "
            "k_n, so a touch-down that does not overshoot has no finite speed); bend the arm "
            "before the contact or turn the surface")
    return k_n


def penetration(contact: ContactModel, force: float) -> float:
    """``delta = (F / k)^(1/e)`` [m], the depth of ``contact``'s normal law at the normal force
    ``force`` [N] >= 0 (dissipation aside; the inverse of ``F = k delta^e``)."""
    return (max(force, 0.0) / contact.stiffness) ** (1.0 / contact.exponent)


def body_clearance(arm: SoftArm, c: np.ndarray, normal: np.ndarray, level: float
                   ) -> tuple[np.ndarray, Surface]:
    """The signed distance [m] (k,) of each ball of ``arm``'s tube
    (:class:`~pcc_pin.sim.contact.Surface`, the tip's ball last) at the curvature vectors
    ``c`` (``theta_xy``) to the plane touching the tip's ball where the tip is at ``level``
    (the plane ``n . x = level - r_n``, ``normal`` ``n`` (3,) unit, out of it; ``r_n`` the
    tip's radius): ``n . p_k - level + r_n - r_k`` (< 0: the ball cuts the plane), and the
    tube's sampling."""
    xy = arm.with_coordinates("theta_xy")
    sf = Surface.of(xy)
    n = np.asarray(normal, float)
    pos = backbone_positions(xy, c, sf.segment, sf.fraction)
    plane = sc.Scene([sc.plane((level - float(sf.radius[-1])) * n, n)])
    prox = plane.query(pos, sf.radius, math.inf)
    d = np.full(len(pos), math.inf)
    d[prox.sphere] = prox.distance
    return d, sf


def check_body_clearance(arm: SoftArm, c: np.ndarray, normal: np.ndarray, level: float,
                         margin: float, where: str) -> float:
    """The smallest :func:`body_clearance` [m] of the tube's balls but the tip's (the tip's
    own contact), checked to be at least ``margin`` [m] (module docstring); ``where`` names
    the place in the error.

    Raises:
        ContactError: a ball nearer the plane than ``margin`` (or cutting it), named by its
            segment and the fraction of it along the arc.
    """
    d, sf = body_clearance(arm, c, normal, level)
    k = int(np.argmin(d[:-1]))
    if d[k] < margin:
        raise ContactError(
            f"{where}: the arm's body at {sf.fraction[k]:.2f} of segment {sf.segment[k]} "
            f"(its tube of radius {sf.radius[k]:.3g} m) is {d[k]:.3g} m from the surface, "
            f"within the {margin:.3g} m margin (the contact's depth at the task's force and "
            "the posture's tip error): a second contact along the body, which the tip's force "
            "law does not hold; move the surface or the slide, or bend the arm away from it")
    return float(d[k])


def ik_postures(arm: SoftArm, task: ForceTask, start: np.ndarray, ik: TipIK,
                rate_hz: float) -> Callable[[float], tuple[np.ndarray, float]]:
    """``at(t)``: the posture (nq,) (``theta_xy``) of ``ik`` at ``t`` [s] (non-decreasing
    over the calls) and its tip's distance [m] from the target, ``ik`` reset to the arm's
    configuration ``start`` (its coordinates) and stepped at ``rate_hz`` along ``task``'s path
    with the tip where it puts it (perfect tracking), the path put on the surface where it is
    at or below ``task.level`` (HybridForceControl's IK in contact: the normal error taken
    out)."""
    xy = arm.with_coordinates("theta_xy")
    ik.reset(np.asarray(start, float))
    dt, n, level, k = 1.0 / rate_hz, task.normal, task.level, 0
    p = np.asarray(task.path(0.0)[0], float)

    def at(t: float) -> tuple[np.ndarray, float]:
        nonlocal k, p
        while k * dt < t:
            k += 1
            p, dp, ddp = (np.asarray(x, float) for x in task.path(k * dt))
            if level is not None and n @ p <= level:
                p, dp, ddp = (p - (n @ p - level) * n, dp - (n @ dp) * n, ddp - (n @ ddp) * n)
            ik.step(dt, xy.tip(ik.c), p, dp, ddp)
        return ik.c, float(np.linalg.norm(xy.tip(ik.c) - p))
    return at


def check_press(arm: SoftArm, task: ForceTask, share: float, theta_max: float = THETA_MAX,
                step: float = 0.05, contact: ContactModel | None = None,
                follow: Callable[[float], tuple[np.ndarray, float]] | None = None,
                bandwidth: float | None = None) -> None:
    """Raise before a run if the plan of the module docstring's contact phase of ``task``
    (sampled every ``step`` s, at most 2000 samples) leaves ``arm``'s reach on the surface
    or loads its normal row (:func:`normal_row` at the observer's ``bandwidth`` [1/s],
    default :func:`~.observer.default_bandwidth` at the default rate) above ``2 share F_d``
    [N] (``share``: the force law's ``INTEGRAL_SHARE``). Nothing to plan where ``task.level``
    is None.

    Raises:
        ContactError: one line naming the first time, the load there and the plan's worst
            (or the distance out of reach, or the arm there stiffer along the normal than the
            contact, :func:`check_normal_stiffness` against ``contact``'s slope at
            ``task.force(0)``; default :meth:`ContactModel.for_arm`), and the bound; after
            those, the first sample whose body comes within the margin of the surface
            (:func:`check_body_clearance`, the margin ``penetration(contact, F) +`` the
            plan's tip error there), on the plan's postures or, with ``follow``
            (:func:`ik_postures`), on the IK's from the run's start.
    """
    if task.level is None:
        return
    xy = arm.with_coordinates("theta_xy")
    Kinv = np.linalg.inv(xy.stiffness_matrix())
    F0 = float(task.force(0.0))
    model = contact or ContactModel.for_arm(arm)
    k_c = contact_stiffness(model, F0) if F0 > 0 else math.inf
    n, level = task.normal, float(task.level)
    tol = REACH_TOLERANCE * float(arm.lengths.sum())
    c, first, worst, body = None, None, (0.0, 0.0), None
    for t in np.linspace(0.0, task.duration, int(min(2000, math.ceil(task.duration / step))) + 1):
        F = float(task.force(float(t)))
        p, v, _ = (np.asarray(x, float) for x in task.path(float(t)))
        if F <= 0.0 or n @ p > level + 1e-9 * tol:  # out of contact by the plan (the
            c = nearest_reachable(xy, p, theta_max, start=c)[0]  # path's level to round-off)
            continue
        p, v = p - (n @ p - level) * n, v - (n @ v) * n
        c, err = nearest_reachable(xy, p, theta_max, start=c)
        where = (f"force task: at t = {t:.2f} s the tip on the surface at "
                 f"{np.round(p, 4).tolist()} m")
        if err > tol:
            raise ContactError(f"{where} is {err:.3g} m from the nearest tip the arm reaches "
                               f"(tolerance {tol:.3g} m): move the surface or the slide")
        J = xy.tip_jacobian(c)
        check_normal_stiffness(J, Kinv, n, k_c, where)
        if body is None:
            cb, e_b = (c, err) if follow is None else follow(float(t))
            try:
                check_body_clearance(xy, cb, n, level, penetration(model, F) + e_b, where)
            except ContactError as exc:
                body = exc
        dc = np.linalg.lstsq(J, v, rcond=None)[0]
        s = xy.evaluate(c, dc)
        load = abs(float(normal_row(J, s.D, s.B, n, bandwidth) @ ((s.C + s.D) @ dc)))
        worst = max(worst, (load, float(t)))
        if first is None and load > 2.0 * share * F:
            first = (where, float(np.linalg.norm(v)), load, F)
    if first is not None:
        where, speed, load, F = first
        raise ContactError(
            f"{where}, moving at {speed:.3g} m/s, loads the force law's normal row with "
            f"{load:.3g} N of the arm's own damping (the plan's worst {worst[0]:.3g} N at t = "
            f"{worst[1]:.2f} s), above the {2.0 * share * F:.3g} N its feed-forward and "
            f"integral cover (2 x {share} x the {F:.3g} N asked): the slide nears the edge of "
            "the arm's workspace on the surface, where no bounded moment holds the contact; "
            "slow, shorten or turn the slide, or move the surface")
    if body is not None:
        raise body
