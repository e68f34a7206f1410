"""Second-order closed-loop inverse kinematics of the tip (eq. 21), online, and a reach check.

    cdd_d = J^+ (pdd_d + K_D (pd_d - J cd_d) + K_P (p_d - p) - dJ/dt cd_d)
            + (I - J^+ J) (-k_null cd_d - k_rest (c_d - c_rest))

with ``J`` the tip Jacobian of the PCC model at ``c_d``, ``p`` the MEASURED tip (so the loop
also corrects the model's mismatch with the real arm) and the damped pseudo-inverse
``J^+ = J^T (J J^T + lambda^2 I)^-1``. The redundant motion is damped and pulled toward a rest
posture ``c_rest`` (default straight) in the null space, so the configuration does not drift
along the redundancy over a long run; every segment's bend is kept within
``|theta_i| <= theta_max`` (default 3 pi/4, well below the model's singularity at pi): a segment
reaching the limit is held on it, its outward rate and acceleration removed. ``c_d, cd_d``
are integrated by semi-implicit Euler at the control period.

Everything runs in the curvature vector ``c`` (``theta_xy``) whatever the arm's coordinates:
in ``(phi, theta)`` a target path that takes a segment past straight asks for an unbounded
phi rate. For a ``phi_theta`` arm the result is also handed out in ``(phi, theta)``, under the
name nearest the previous output (for logs; the controller takes ``c`` itself).

Twisting segments: ``c`` holds each ``psi_i``, which the IK does not move (its scale is 0:
no column of ``J``, no null-space pull); :meth:`TipIK.follow_twist` sets it, and its rate,
from the estimate each period, so ``J`` is the twisted arm's.

Extensible segments: ``c`` holds each ``delta_L_i`` too. The pseudo-inverse and the null space
then weigh the strain ``delta_L_i / L_i`` like a radian of bend (``J`` is taken in the
coordinates ``y = S^-1 c``, ``S = diag(1, 1, L_i)``: a metre of elongation would otherwise be
cheap against a radian), and ``|delta_L_i| <= max_elongation L_i``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..errors import InputError, NonFiniteError
from ..model.arm import SoftArm
from ..model.conversions import PHI_RATE_EPS, STRAIGHT_BELOW
from ..model.workspace import CLIK_HEAD, ControlWorkspace, clik_constants
from ..validation import float_vector
from .estimation import _new

#: Default curvature limit of the IK [rad], 3 pi / 4: a quarter turn below pi (where the PCC
#: model's actuation and the estimate's direction become singular), above what the paper's
#: references need (the lemniscate (22) bends Sec. VI's segment 3 by up to 1.9 rad).
THETA_MAX = 0.75 * math.pi

#: Default pseudo-inverse damping of the IK as a fraction of the arm's length (the tip
#: Jacobian's singular values scale with it): 0.02 m on the paper's 1 m arm, as before.
PINV_DAMPING_RATIO = 0.02

#: Default elongation limit of extensible segments, a fraction of each rest length: the IK
#: keeps ``|delta_L_i| <= MAX_ELONGATION L_i``.
MAX_ELONGATION = 0.3


def clamp_curvature(c: np.ndarray, theta_max: float, *rates: np.ndarray,
                    per_segment: int = 2, elongation: np.ndarray | None = None) -> np.ndarray:
    """Bring each segment of ``c`` (``per_segment`` entries each: the curvature vector, then
    ``delta_L`` if 3) within ``|theta_i| <= theta_max`` in place (radially) and, with
    ``elongation`` (n,) [m], within ``|delta_L_i| <= elongation_i``; for a segment on a limit,
    remove the outward part of each of ``rates`` (at most two; ``kernels.k_clamp``, what the
    CLIK step runs). ``c`` and ``rates`` must be contiguous float64 arrays (changed in place).
    Returns the mask of segments on the curvature limit (n,)."""
    from ..model import kernels

    if len(rates) > 2:
        raise InputError(f"clamp_curvature takes at most two rates, got {len(rates)}")
    r1, r2 = (tuple(rates) + (c, c))[:2]
    on = np.empty(c.size // per_segment)
    limits = np.zeros(0) if elongation is None else float_vector(elongation, on.size,
                                                                 "elongation")
    code = kernels.k_clamp(c, per_segment, float(theta_max), limits, r1, r2, len(rates), on)
    if code:
        raise NonFiniteError("c must be finite")
    return on > 0.0


def _constant(slot: int, doc: str) -> property:
    """A scalar of the IK's packed constants (``kernels.e_clik``'s ``K``): read as a float,
    written in place."""
    def get(self: TipIK) -> float:
        return float(self._K[slot])

    def put(self: TipIK, value: float) -> None:
        self._K[slot] = float(value)
    return property(get, put, doc=doc)


class IKStep(NamedTuple):
    """One CLIK period's result (:meth:`TipIK.step`): the desired state in the arm's
    coordinates ``q, dq, ddq`` and in ``theta_xy`` ``c, dc, ddc`` (what the controller takes)."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    c: np.ndarray
    dc: np.ndarray
    ddc: np.ndarray


class TipIK:
    """Online CLIK producing ``(q_d, qd_d, qdd_d)`` from a tip target (module docstring).

    Args:
        arm: the model.
        kp: position gain [1/s^2] (the paper's lambda); kd: velocity gain [1/s].
        pinv_damping: lambda of the damped pseudo-inverse [m]; default
            :data:`PINV_DAMPING_RATIO` times the arm's length.
        null_damping: k_null [1/s].
        rest: the rest posture the null space is pulled toward, in the arm's coordinates
            (nq,); default straight.
        rest_stiffness: k_rest [1/s^2] (default 1: a slow pull, about ``k_null / k_rest`` =
            5 s, that steers the redundancy without competing with the task).
        theta_max: the curvature limit [rad], in (0, pi).
        max_elongation: extensible segments: ``|delta_L_i| <= max_elongation L_i``, in
            (0, 1).

    Attributes:
        c, dc, ddc: the desired curvature vectors and their rates of the last update
            (assigned values are converted and checked once, on assignment).
        q, dq: the same in the arm's coordinates.
    """

    def __init__(self, arm: SoftArm, kp: float = 100.0, kd: float = 20.0,
                 pinv_damping: float | None = None, null_damping: float = 5.0,
                 rest: np.ndarray | None = None, rest_stiffness: float = 1.0,
                 theta_max: float = THETA_MAX, max_elongation: float = MAX_ELONGATION) -> None:
        if not 0.0 < theta_max < math.pi:
            raise InputError(f"theta_max must be in (0, pi) [rad], got {theta_max}")
        if not 0.0 < max_elongation < 1.0:
            raise InputError(f"max_elongation must be in (0, 1) (a fraction of L_i), got "
                             f"{max_elongation}")
        self.arm = arm
        self.max_elongation = float(max_elongation)
        self._clamp = _limits(arm, max_elongation)
        lay = arm.layout
        self._d = lay.per_segment
        self._ws = ControlWorkspace(arm)  # the model's tip terms, on the theta_xy robot
        self._xy_arm = self._ws.arm  # where the integration runs
        length = float(arm.lengths.sum())
        self._pinv_damping = (PINV_DAMPING_RATIO * length if pinv_damping is None
                              else float(pinv_damping))
        c_rest = (np.zeros(arm.nq) if rest is None
                  else float_vector(arm.chart.to_curvature(np.asarray(rest, float)), arm.nq,
                                    "rest"))
        # the step's constants packed once (kernels.e_clik's K); the attributes below read
        # and write them: gains, curvature limit, rest posture, S (module docstring), limits
        self._K = clik_constants(
            arm.chart.kernel_id, self._d, (kp, kd, self._pinv_damping ** 2, null_damping,
                                           rest_stiffness), theta_max, PHI_RATE_EPS,
            STRAIGHT_BELOW, c_rest, lay.join(np.ones(2 * arm.n_segments), arm.lengths),
            self._clamp.get("elongation", np.zeros(0)))
        self._no_velocity = np.zeros(0)  # (kernels.e_clik: empty, no measured velocity)
        self.reset(np.zeros(arm.nq))

    kp = _constant(0, "Position gain [1/s^2].")
    kd = _constant(1, "Velocity gain [1/s].")
    null_damping = _constant(3, "k_null [1/s].")
    rest_stiffness = _constant(4, "k_rest [1/s^2].")
    theta_max = _constant(5, "The curvature limit [rad].")

    @property
    def pinv_damping(self) -> float:
        """lambda of the damped pseudo-inverse [m]."""
        return self._pinv_damping

    @pinv_damping.setter
    def pinv_damping(self, value: float) -> None:
        self._pinv_damping = float(value)
        self._K[2] = self._pinv_damping ** 2

    @property
    def c_rest(self) -> np.ndarray:
        """The rest posture in theta_xy coordinates (nq,) (a view of the packed constants)."""
        m = self.arm.nq
        return self._K[CLIK_HEAD: CLIK_HEAD + m]

    @c_rest.setter
    def c_rest(self, value: object) -> None:
        self.c_rest[:] = float_vector(value, self.arm.nq, "c_rest")

    # the state the next step starts from: converted (and checked) once, where it is set
    c = property(lambda self: self._c, lambda self, v: self._set("_c", v, "c"),
                 doc="The desired theta_xy coordinates (nq,) of the last update.")
    dc = property(lambda self: self._dc, lambda self, v: self._set("_dc", v, "dc"),
                  doc="Their rates (nq,).")
    q = property(lambda self: self._q, lambda self, v: self._set("_q", v, "q"),
                 doc="The desired configuration in the arm's coordinates (nq,).")
    dq = property(lambda self: self._dq, lambda self, v: self._set("_dq", v, "dq"),
                  doc="Its rate (nq,).")

    def _set(self, slot: str, value: object, name: str) -> None:
        setattr(self, slot, float_vector(value, self.arm.nq, f"the IK's {name} (set it with "
                                                             "reset())"))

    def reset(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        """Start from configuration ``q`` (arm's coordinates, e.g. the first estimate)."""
        q = np.array(q, dtype=float)
        dq = np.zeros(self.arm.nq) if dq is None else np.array(dq, dtype=float)
        c, dc = self.arm.chart.to_curvature(q, dq)
        c0 = c.copy()
        clamp_curvature(c, self.theta_max, dc, **self._clamp)
        if not np.array_equal(c0, c):
            q, dq = self.arm.chart.from_curvature(c, dc, previous=q)
        self.q, self.dq, self.c, self.dc = q, dq, c, dc
        self.ddc = np.zeros(self.arm.nq)

    def follow_twist(self, c: np.ndarray, dc: np.ndarray) -> None:
        """Take a twisting arm's ``psi`` and its rate from the estimate ``c, dc`` (theta_xy
        coordinates, nq) into the desired state (new arrays: those handed out stay)."""
        idx = self.arm.layout.twist_index
        self._c, self._dc, self._q, self._dq = (x.copy() for x in (self._c, self._dc,
                                                                    self._q, self._dq))
        self._c[idx] = self._q[idx] = np.asarray(c, float)[idx]
        self._dc[idx] = self._dq[idx] = np.asarray(dc, float)[idx]

    def update(self, dt: float, tip: np.ndarray, p_d: np.ndarray, dp_d: np.ndarray,
               ddp_d: np.ndarray, tip_velocity: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One control period ``dt`` [s] with the measured ``tip`` [m] (and, if given, its
        measured velocity [m/s], used in place of the model's ``J qd_d``); returns the new
        ``(q_d, qd_d, qdd_d)`` (:meth:`step`'s first three)."""
        out = self._advance(dt, tip, p_d, dp_d, ddp_d, tip_velocity)
        m = self.arm.nq
        return out[6 * m: 7 * m], out[7 * m:], out[5 * m: 6 * m]  # copies of q, dq (kernel)

    def step(self, dt: float, tip: np.ndarray, p_d: np.ndarray, dp_d: np.ndarray,
             ddp_d: np.ndarray, tip_velocity: np.ndarray | None = None) -> IKStep:
        """:meth:`update` returning the whole :class:`IKStep`: ``q, dq, ddq`` as :meth:`update`
        hands them out, ``c, dc, ddc`` the attributes' arrays (a fresh buffer per step:
        nothing here writes them again)."""
        out = self._advance(dt, tip, p_d, dp_d, ddp_d, tip_velocity)
        m = self.arm.nq
        return _new(IKStep, (out[6 * m: 7 * m], out[7 * m:], out[5 * m: 6 * m], self._c,
                             self._dc, self.ddc))  # (estimation._new: once a tick)

    def hold(self) -> IKStep:
        """The desired state as it is, at rest (a period of no time: no step): ``q, dq``
        copies, zero accelerations."""
        zero = np.zeros(self.arm.nq)
        return IKStep(self._q.copy(), self._dq.copy(), zero, self._c, self._dc, zero)

    def _advance(self, dt: float, tip: np.ndarray, p_d: np.ndarray, dp_d: np.ndarray,
                 ddp_d: np.ndarray, tip_velocity: np.ndarray | None) -> np.ndarray:
        """The step's buffer ``[c | dc | ddc | q | dq | ddq | q | dq]``, the state moved on
        to it. The model's workspace (:meth:`ControlWorkspace.clik`) runs the Pinocchio passes
        for the tip Jacobian and bias acceleration ``dJ/dt qd_d`` of the theta_xy robot at
        ``(c_d, cd_d)`` and one compiled call (``kernels.e_clik``) for the rest (the damped
        pseudo-inverse, the step, the clamp, the chart's names)."""
        vel = self._no_velocity if tip_velocity is None else tip_velocity
        out = self._ws.clik(self._K, dt, self._c, self._dc, p_d, dp_d, ddp_d, tip, vel,
                            self._q, _CLIK_NAMES)
        m = self.arm.nq
        self._c, self._dc, self.ddc = out[:m], out[m: 2 * m], out[2 * m: 3 * m]
        self._q, self._dq = out[3 * m: 4 * m], out[4 * m: 5 * m]
        return out


#: The names of ``kernels.e_clik``'s status slots (the IK's own state, then the 3-vectors).
_CLIK_NAMES = ("the IK's c_d (set it with reset())", "the IK's cd_d (set it with reset())",
               "", "3:p_d", "3:dp_d", "3:ddp_d", "3:tip", "3:tip_velocity")


def _limits(arm: SoftArm, max_elongation: float) -> dict:
    """``clamp_curvature``'s layout arguments for ``arm`` (a twisting arm's ``psi`` is not
    clamped)."""
    if arm.layout.per_segment == 2:
        return {}
    if not arm.extensible or arm.twist:
        return {"per_segment": arm.layout.per_segment}
    return {"per_segment": arm.layout.per_segment, "elongation": max_elongation * arm.lengths}


def _damped_step(J: np.ndarray, e: np.ndarray, reg: float) -> np.ndarray:
    """``J^T (J J^T + reg I)^-1 e``: the damped least-squares step of Gauss-Newton."""
    return J.T @ np.linalg.solve(J @ J.T + reg * np.eye(J.shape[0]), e)


# ------------------------------------------------------------------------------ reach
#: A tip target farther than this fraction of the arm's length from every tip the model
#: reaches within the curvature limit is out of reach.
REACH_TOLERANCE = 0.01


def reach(arm: SoftArm, max_elongation: float = MAX_ELONGATION) -> float:
    """How far the tip reaches from ``S_0`` [m]: the arm's length, elongated by
    ``max_elongation`` when extensible."""
    return float(arm.lengths.sum()) * (1.0 + (max_elongation if arm.extensible else 0.0))


def nearest_reachable(arm: SoftArm, p: np.ndarray, theta_max: float = THETA_MAX,
                      start: np.ndarray | None = None, iterations: int = 60,
                      max_elongation: float = MAX_ELONGATION) -> tuple[np.ndarray, float]:
    """The ``theta_xy`` coordinates (nq,) whose tip is nearest ``p`` [m] among
    ``|theta_i| <= theta_max`` (and ``|delta_L_i| <= max_elongation L_i``), and that distance
    [m]: damped Gauss-Newton from ``start`` (default straight), projected on the limits after
    each step, then from bends toward ``p`` in eight directions if that leaves more than
    :data:`REACH_TOLERANCE` of the length.
    """
    xy = arm.with_coordinates("theta_xy")
    length = float(arm.lengths.sum())
    tol = REACH_TOLERANCE * length
    lam2 = (1e-3 * length) ** 2
    limits = _limits(arm, max_elongation)

    def solve(c: np.ndarray) -> tuple[np.ndarray, float]:
        c = c.copy()
        clamp_curvature(c, theta_max, **limits)
        best, best_err = c.copy(), math.inf
        for _ in range(iterations):
            e = p - xy.tip(c)
            err = float(np.linalg.norm(e))
            if err < best_err:
                best, best_err = c.copy(), err
            if err < 1e-3 * tol:
                break
            J = xy.tip_jacobian(c)
            c = c + _damped_step(J, e, lam2)
            clamp_curvature(c, theta_max, **limits)
        return best, best_err

    c, err = solve(np.zeros(arm.nq) if start is None else np.asarray(start, float))
    if err <= tol:
        return c, err
    for phi in np.arange(8) * math.pi / 4:
        seed = arm.layout.join(np.tile([0.5 * math.cos(phi), 0.5 * math.sin(phi)],
                                       arm.n_segments))
        c2, err2 = solve(seed)
        if err2 < err:
            c, err = c2, err2
        if err <= tol:
            break
    return c, err


def check_reach(arm: SoftArm, reference: Callable[[float], tuple], duration: float,
                theta_max: float = THETA_MAX, step: float = 0.05,
                max_elongation: float = MAX_ELONGATION) -> None:
    """Raise unless the tip reference stays within reach over ``[0, duration]`` [s].

    Samples every ``step`` s (at most 2000 samples) and follows the path with
    :func:`nearest_reachable` (warm-started).

    Raises:
        InputError: one line naming the first time and point out of reach (farther than
            :data:`REACH_TOLERANCE` of the length from what the arm reaches), its distance
            from ``S_0``, the arm's reach (its length) and the curvature limit.
    """
    length = reach(arm, max_elongation)
    base = arm.base[:3, 3]
    xy = arm.with_coordinates("theta_xy")
    n = int(min(2000, math.ceil(duration / step))) + 1
    c = None
    for t in np.linspace(0.0, duration, n):
        p = np.asarray(reference(float(t))[0], float)
        r = float(np.linalg.norm(p - base))
        where = (f"tip reference out of reach at t = {t:.2f} s: {np.round(p, 4).tolist()} m "
                 f"is {r:.3g} m from S_0")
        if r > length * (1.0 + REACH_TOLERANCE):
            raise InputError(f"{where}, the arm reaches {length:.3g} m (its length): scale the "
                             "reference to the arm (e.g. lemniscate_for(arm))")
        c, err = nearest_reachable(xy, p, theta_max, start=c, max_elongation=max_elongation)
        if err > REACH_TOLERANCE * length:
            raise InputError(f"{where} (the arm is {length:.3g} m long) but {err:.3g} m from "
                             f"the nearest tip the arm reaches with |theta_i| <= "
                             f"{theta_max:.3g} rad: move or scale the reference")
