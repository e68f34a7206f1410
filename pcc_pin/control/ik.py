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

Extensible segments: ``c`` holds each ``delta_L_i`` too. The pseudo-inverse and the null space
then weigh the strain ``delta_L_i / L_i`` like a radian of bend (``J`` is taken in the
coordinates ``y = S^-1 c``, ``S = diag(1, 1, L_i)``: a metre of elongation would otherwise be
cheap against a radian), and ``|delta_L_i| <= max_elongation L_i``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..errors import InputError, NonFiniteError, PccPinError, ShapeError
from ..model.arm import SoftArm
from ..model.conversions import PHI_RATE_EPS, STRAIGHT_BELOW
from ..validation import as_vector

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
    remove the outward part of each of ``rates``. Returns the mask of segments on the
    curvature limit (n,)."""
    d = per_segment
    n = c.size // d
    on = np.zeros(n, dtype=bool)
    for i in range(n):
        a = d * i
        if elongation is not None and abs(c[a + 2]) > elongation[i]:
            c[a + 2] = math.copysign(elongation[i], c[a + 2])
            for r in rates:
                if r[a + 2] * c[a + 2] > 0.0:
                    r[a + 2] = 0.0
        tx, ty = c[a], c[a + 1]
        th = math.hypot(tx, ty)
        if th < theta_max:
            continue
        on[i] = True
        ex, ey = tx / th, ty / th
        c[a], c[a + 1] = theta_max * ex, theta_max * ey
        for r in rates:
            out = r[a] * ex + r[a + 1] * ey
            if out > 0.0:
                r[a] -= out * ex
                r[a + 1] -= out * ey
    return on


class TipIK:
    """Online CLIK producing ``(q_d, qd_d, qdd_d)`` from a tip target (module docstring).

    Args:
        arm: the model.
        kp: position gain [1/s^2] (the paper's lambda); kd: velocity gain [1/s].
        pinv_damping: lambda of the damped pseudo-inverse [m]; default
            :data:`PINV_DAMPING_RATIO` times the arm's length.
        null_damping: k_null [1/s].
        rest: the rest posture the null space is pulled toward, in the arm's coordinates
            (2n,); default straight.
        rest_stiffness: k_rest [1/s^2] (default 1: a slow pull, about ``k_null / k_rest`` =
            5 s, that steers the redundancy without competing with the task).
        theta_max: the curvature limit [rad], in (0, pi).
        max_elongation: extensible segments: ``|delta_L_i| <= max_elongation L_i``, in
            (0, 1).

    Attributes:
        c, dc, ddc: the desired curvature vectors and their rates of the last update.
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
        self._scale = lay.join(np.ones(2 * arm.n_segments), arm.lengths)  # S (module doc)
        self._xy_arm = arm.with_coordinates("theta_xy")  # where the integration runs
        self.kp, self.kd = float(kp), float(kd)
        length = float(arm.lengths.sum())
        self.pinv_damping = (PINV_DAMPING_RATIO * length if pinv_damping is None
                             else float(pinv_damping))
        self.null_damping = float(null_damping)
        self.rest_stiffness = float(rest_stiffness)
        self.theta_max = float(theta_max)
        self.c_rest = (np.zeros(arm.nq) if rest is None
                       else arm.chart.to_curvature(np.asarray(rest, float)))
        # the compiled step's: the theta_xy robot's engine and a work array of its own
        self._e = self._xy_arm._engine
        self._W = self._e.new_work()
        self._views = self._e.views(self._W)
        self._no_velocity = np.zeros(3)
        self.ddc = np.zeros(arm.nq)
        self.reset(np.zeros(arm.nq))

    def reset(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        """Start from configuration ``q`` (arm's coordinates, e.g. the first estimate)."""
        q = np.array(q, dtype=float)
        dq = np.zeros(self.arm.nq) if dq is None else np.array(dq, dtype=float)
        self.q, self.dq = q, dq
        self.c, self.dc = self.arm.chart.to_curvature(q, dq)
        self.ddc = np.zeros(self.arm.nq)
        c0 = self.c.copy()
        clamp_curvature(self.c, self.theta_max, self.dc, **self._clamp)
        if not np.array_equal(c0, self.c):
            self.q, self.dq = self.arm.chart.from_curvature(self.c, self.dc, previous=q)

    def update(self, dt: float, tip: np.ndarray, p_d: np.ndarray, dp_d: np.ndarray,
               ddp_d: np.ndarray, tip_velocity: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One control period ``dt`` [s] with the measured ``tip`` [m] (and, if given, its
        measured velocity [m/s], used in place of the model's ``J qd_d``); returns the new
        ``(q_d, qd_d, qdd_d)``.

        Pinocchio gives the joint Jacobians and the tip's bias acceleration ``dJ/dt qd_d`` of
        the theta_xy robot at ``(c_d, cd_d)``; one compiled call (``kernels.e_clik``) does
        the rest (the tip Jacobian, the damped pseudo-inverse, the step, the clamp, the
        chart's names). Every attribute is a fresh array. Extensible arms take
        :meth:`update_reference` (the compiled step covers bending-only arms).
        """
        if self.arm.extensible:
            return self.update_reference(dt, tip, p_d, dp_d, ddp_d, tip_velocity)
        e, W, (xi, v, a) = self._e, self._W, self._views
        K, c, dc = e.K, self.c, self.dc
        try:
            K.k_inputs(K.THETA_XY, c, dc, e.zero, W)
        except (TypeError, ValueError) as exc:
            raise self._state_error(exc) from None
        e.touch()
        pin.forwardKinematics(e.model, e.data, xi, v, a)
        pin.computeJointJacobians(e.model, e.data)  # from the placements just computed
        bias = pin.getFrameClassicalAcceleration(e.model, e.data, e.tip_frame,
                                                 pin.LOCAL_WORLD_ALIGNED).linear
        P = np.array((self.kp, self.kd, self.pinv_damping ** 2, self.null_damping,
                      self.rest_stiffness, self.theta_max, dt, PHI_RATE_EPS, STRAIGHT_BELOW))
        m = c.size
        out = np.empty(8 * m)
        has_vel = 0 if tip_velocity is None else 1
        # (a strided view, e.g. a frame's column, would fail the kernel's dispatch: slow)
        asc = np.ascontiguousarray
        vel = self._no_velocity if tip_velocity is None else asc(tip_velocity, dtype=float)
        p_d, dp_d, ddp_d = asc(p_d, dtype=float), asc(dp_d, dtype=float), asc(ddp_d, dtype=float)
        tip = asc(tip, dtype=float)
        chart = self.arm.chart.kernel_id
        try:
            K.e_clik(chart, c, dc, p_d, dp_d, ddp_d, tip, vel, bias, self.q, has_vel, P,
                     self.c_rest, e.J1, W, out)
        except (TypeError, ValueError) as exc:
            for x, name in zip((p_d, dp_d, ddp_d, tip, vel),
                               ("p_d", "dp_d", "ddp_d", "tip", "tip_velocity")):
                as_vector(x, 3, name)  # raises the PccPinError naming the argument
            raise self._state_error(exc) from None
        self.c, self.dc, self.ddc = out[:m], out[m: 2 * m], out[2 * m: 3 * m]
        self.q, self.dq = out[3 * m: 4 * m], out[4 * m: 5 * m]
        return out[6 * m: 7 * m], out[7 * m:], out[5 * m: 6 * m]

    def _state_error(self, exc: Exception) -> PccPinError:
        """The error of a kernel refusing the IK's own state (``c, dc, q`` as set by hand)."""
        if isinstance(exc, ValueError) and str(exc)[1:] == "f":
            return NonFiniteError("the IK's desired state (c_d, cd_d) is not finite: reset it")
        return ShapeError(f"the IK's state c, dc, q must be float64 vectors of shape "
                          f"({self.arm.nq},): set it with reset()")

    def update_reference(self, dt: float, tip: np.ndarray, p_d: np.ndarray,
                         dp_d: np.ndarray, ddp_d: np.ndarray,
                         tip_velocity: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`update` in numpy from the arm's own ``tip_kinematics`` (the formula of the
        module docstring as written; what the compiled step is tested against)."""
        c, dc = self.c, self.dc
        J, bias = self._xy_arm.tip_kinematics(c, dc)
        Jdc = J @ dc
        v = Jdc if tip_velocity is None else tip_velocity
        a = ddp_d + self.kd * (dp_d - v) + self.kp * (p_d - tip) - bias
        S = self._scale  # in y = S^-1 c (module docstring; ones when inextensible)
        Js = J * S
        Jp = Js.T @ _inverse_spd3(Js @ Js.T, self.pinv_damping ** 2)
        z = (-self.null_damping * dc - self.rest_stiffness * (c - self.c_rest)) / S
        ddc = S * (Jp @ a + z - Jp @ (Js @ z))
        dc = dc + dt * ddc
        c = c + dt * dc
        clamp_curvature(c, self.theta_max, dc, ddc, **self._clamp)
        self.c, self.dc, self.ddc = c, dc, ddc
        self.q, self.dq, ddq = self.arm.chart.from_curvature(c, dc, ddc, previous=self.q)
        return self.q.copy(), self.dq.copy(), ddq


def _limits(arm: SoftArm, max_elongation: float) -> dict:
    """``clamp_curvature``'s layout arguments for ``arm``."""
    if not arm.extensible:
        return {}
    return {"per_segment": arm.layout.per_segment, "elongation": max_elongation * arm.lengths}


def _inverse_spd3(A: np.ndarray, reg: float) -> np.ndarray:
    """``(A + reg I)^-1`` of a symmetric 3x3 by its adjugate (numpy's solve costs ~20x more
    at this size, and ``A + reg I`` is positive definite for ``reg > 0``)."""
    (a, b, c), (_, d, e), (_, _, f) = A.tolist()
    a, d, f = a + reg, d + reg, f + reg
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    return np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]]) / det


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
            c = c + J.T @ _inverse_spd3(J @ J.T, lam2) @ e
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
