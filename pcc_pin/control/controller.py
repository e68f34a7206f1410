"""The paper's controller (17): model feed-forward plus a low-gain PD in configuration space.

    tau_a = A(q)^-1 ( B qdd_d + C(q, qd) qd_d + G + K q_d + D(q) qd_d
                      + K_P (q_d - q) + K_D (qd_d - qd) )                    (17)

evaluated in the curvature vector ``c`` (``theta_xy``) whatever the arm's coordinates::

    tau_a = A(c)^-1 ( B(c) cdd_d + C(c, cd) cd_d + G(c) + K c_d + D cd_d
                      + Kp(c) (c_d - c) + Kd(c) (cd_d - cd) )

with ``Kp(c), Kd(c)`` the arm's gains read as curvature-vector gains
(``chart.curvature_gains``: themselves in ``theta_xy``; in ``phi_theta`` a tangential and a
radial gain per segment). The model part of (17) is the inverse dynamics of the desired motion,
which is chart-covariant (``B_pt qdd + C_pt qd + G_pt = Jh^T (B_xy cdd + C_xy cd + G_xy)``),
and the PD is (17)'s to first order in the error: on the desired trajectory the command is
(17)'s, about any rest state it has (17)'s linearisation (hence its stability margin). What it
avoids: in ``(phi, theta)`` the measured state meets the desired rates, and a path passing
straight at a distance ``delta`` has ``phi_d'' ~ v^2 / delta^2``, so (17) evaluated literally
commands ``O(theta v^2 / delta^2)`` off the trajectory (bursts of 10-1000 N m where 0.03 N m
is needed). Here nothing is singular at straight: ``A(c)`` is regular below ``theta = pi``.

By default (``feedback="modal"``) the bracket also holds :mod:`~pcc_pin.control.feedback`'s
modal law ``Kw(c) (c_d - c) + Dw(c) (cd_d - cd)`` (every mode raised to a bandwidth and
damped: the slow inertial modes of long arms settle) and its integral action against
steady errors; ``feedback="paper"`` is (17) alone, with (23) where it passes (the Sec. VI/VII
reproductions).

Gains are designed for the control rate (:func:`~pcc_pin.control.gains.default_gains`) and
checked at it (:func:`~pcc_pin.control.gains.check_gains`): unstable gains are refused.

Extensible segments (``SoftArm(..., extensible=True)``): ``c`` holds ``delta_L`` after each
curvature vector (the ``theta_xy`` coordinates), their gains are axial [N/m], [N s/m] and the
third entry of each ``tau_a,i`` is the axial force [N] (its row of ``A`` is 1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..model.arm import SoftArm
from ..model.workspace import ControlWorkspace, law_constants, law_views
from ..validation import as_vector
from .feedback import (
    FEEDBACKS,
    INTEGRAL_FACTOR,
    INTEGRAL_SHARE,
    ZETA,
    Feedback,
    IntegralAction,
    ModalLaw,
    law_for,
    settling_bandwidth,
    softest_direction,
    tip_stiffness,
)
from .gains import (
    DEFAULT_RATE_HZ,
    PAPER_KD,
    PAPER_KP,
    STIFFNESS_FLOOR,
    TIME_CONSTANT_TARGET,
    check_gains,
    default_gains,
    joint_gains,
)
from .settling import LoopFigures
from .stability import LoopModel

__all__ = ["PAPER_KD", "PAPER_KP", "PccController", "default_gains"]


class PccController:
    """Eq. (17) for ``arm``, evaluated in the curvature vector (module docstring).

    Args:
        arm: the controller's model.
        kp, kd: diagonal gains (2n,) in the arm's coordinates [N m/rad], [N m s/rad];
            default :func:`default_gains` at ``rate_hz``.
        eps: regularisation of ``A^-1`` near ``theta = pi``, where ``det A_i =
            sin(theta)/theta`` vanishes: ``1/det`` becomes ``d / (d^2 + eps^2
            exp(-d^2/eps^2))``, exact to 1e-7 while ``d > 4 eps`` (theta below 2.6 rad at the
            default 0.05; the IK keeps theta below ``theta_max`` = 3 pi/4 = 2.36 rad),
            bounded by ``0.74/eps`` beyond.
        rate_hz: the control rate the gains are designed and checked for [Hz] (default 1 kHz;
            ``run_closed_loop`` passes its own).
        check: refuse gains whose sampled loop is unstable at ``rate_hz`` (``False``: take
            them as given). The check assumes raw velocity differences (a low-pass in the
            estimator only raises the bound: :func:`~pcc_pin.control.gains.check_gains` takes
            its ``cutoff_hz``).

        feedback: ``"modal"`` (default) or ``"paper"`` (module docstring).
        time_constant: the modal law's compliance parameter [s], the slowest closed-loop
            time constant aimed at (default
            :data:`~pcc_pin.control.gains.TIME_CONSTANT_TARGET`, 0.3 s): each segment's
            softest ``K_P`` whose quasi-static mode meets it, at least ``stiffness_floor``
            ``k`` (``default_gains(..., time_constant=)``), and the softest bandwidth whose
            sampled loop meets it (:func:`~pcc_pin.control.feedback.settling_bandwidth`);
            larger is softer and slower. None: the stiff rule ``K_P = 2.5 k`` with the
            bandwidth for 0.3 s (the default before; 0.60 mm on the paper's arm driving its
            ``DiscretizedArm``, against 0.72 mm by default).
        stiffness_floor: the floor on ``K_P / k`` with ``time_constant`` (default
            :data:`~pcc_pin.control.gains.STIFFNESS_FLOOR`: what rejects a model's error on
            a moving reference; 0: the time constant's rule alone, 5.0 mm on that arm).
        bandwidth: the modal law's ``w`` [rad/s] (overrides ``time_constant``'s).
        zeta: the modal law's damping ratio.
        integral: the integral action (:class:`~pcc_pin.control.feedback.IntegralAction`);
            default on with ``"modal"`` where the sampled loop with it is stable.
        integral_time: its ``tau_I`` [s]; default ``INTEGRAL_FACTOR`` x the loop's slowest
            time constant.

    Attributes:
        margin: the spectral radius of the checked loop (None with ``check=False``).
        law: the modal law (None with ``"paper"``); integral: the integral action or None.

    Raises:
        UnstableGainsError: with ``check``, gains unstable at ``rate_hz``; the message names
            the stable bound.
        InputError: gains not (2n,) or not finite, ``rate_hz`` or ``eps`` out of range.
    """

    def __init__(self, arm: SoftArm, kp: Sequence[float] | None = None,
                 kd: Sequence[float] | None = None, eps: float = 0.05, *,
                 rate_hz: float = DEFAULT_RATE_HZ, check: bool = True,
                 feedback: Feedback = "modal",
                 time_constant: float | None = TIME_CONSTANT_TARGET,
                 stiffness_floor: float = STIFFNESS_FLOOR, bandwidth: float | None = None,
                 zeta: float = ZETA, integral: bool | None = None,
                 integral_time: float | None = None) -> None:
        if feedback not in FEEDBACKS:
            raise InputError(f"feedback must be one of {list(FEEDBACKS)}, got {feedback!r}")
        if not 0.0 < rate_hz < math.inf:
            raise InputError(f"rate_hz must be finite and > 0 [Hz], got {rate_hz}")
        if not 0.0 <= eps < math.inf:
            raise InputError(f"eps must be finite and >= 0, got {eps}")
        self.arm = arm
        self.rate_hz = float(rate_hz)
        if time_constant is not None and not 0.0 < time_constant < math.inf:
            raise InputError(f"time_constant must be finite and > 0 [s], got {time_constant}")
        #: the compliant rule's time constant [s] (None: the stiff rule, and "paper")
        self.time_constant = (None if time_constant is None or feedback == "paper" else
                              float(time_constant))
        # the modal law's default gains are the rule's: (23) leaves quasi-static modes slow
        dkp, dkd = (default_gains(arm, rate_hz, paper=feedback == "paper",
                                  time_constant=self.time_constant,
                                  stiffness_floor=stiffness_floor)
            if kp is None or kd is None else (None, None))
        from ..model import kernels  # compiled (loaded with the arm)

        self._kernels = kernels
        self._ws = ControlWorkspace(arm)  # the model's terms, on the theta_xy robot
        self._xy = self._ws.arm
        self._d = arm.layout.per_segment
        self._gains, self._xy_chart = arm.chart.kernel_id, self._xy.chart.kernel_id
        self._K = self._xy.stiffness_matrix()  # the modal law's and the integral's
        self._D = self._xy.damping_matrix(np.zeros(arm.nq))
        # the law packed once for the compiled step (law_constants): the gains (the kernels
        # take contiguous, writable float64 vectors: views of it), the segments'
        # stiffnesses, theta_xy's K and D flat
        self._law = law_constants(
            self._gains, self._d, eps, dkp if kp is None else as_vector(kp, arm.nq, "kp"),
            dkd if kd is None else as_vector(kd, arm.nq, "kd"), arm.stiffnesses, self._K,
            self._D)
        self._kp, self._kd, self._k, self._K1, self._D1 = law_views(self._law, arm.nq,
                                                                     arm.n_segments)
        self.margin: float | None = None
        self.feedback_law = feedback
        self._loop: LoopModel | None = None
        self.law: ModalLaw | None = None
        if feedback == "modal":
            w = (settling_bandwidth(self.loop_model(), self.kp, self.kd, zeta, time_constant)
                 if bandwidth is None else bandwidth)
            self.law = law_for(arm, w, zeta)
        self.integral = self._integral_action(integral, integral_time, arm.nq)
        self._modal = self._modal_step(self.integral, np.arange(arm.nq), arm.nq)
        if check:
            self.margin = check_gains(arm, self.kp, self.kd, rate_hz, model=self.loop_model())

    def _integral_action(self, integral: bool | None, integral_time: float | None,
                         size: int) -> IntegralAction | None:
        """The constructor's integral action on ``size`` coordinates (its docstring:
        ``integral``, ``integral_time``), or None."""
        if not (self.feedback_law == "modal" if integral is None else integral):
            return None
        tl = self.loop_model().figures(self.kp, self.kd).time_constant  # the PD loop's
        ti = INTEGRAL_FACTOR * tl if integral_time is None else integral_time
        if integral or self.loop_model().with_extra(self.law, ti).stable(self.kp, self.kd):
            # default: where stable
            # the unfiltered PD model may be unstable where the filtered loop is not (gains
            # checked with the filter, check=False): then tau_I's own share stands in
            return IntegralAction(ti, 1.0 / self.rate_hz, size,
                                  transient_time=tl if 0.0 < tl < math.inf else None)
        return None

    def _modal_step(self, integral: IntegralAction | None, index: np.ndarray,
                    size: int) -> tuple | None:
        """The compiled step's modal part (``ControlWorkspace.torque``'s ``modal``, None
        without the law and ``integral``) for a robot of ``size`` coordinates: the law's
        coordinates mapped through ``index`` (the robot's positions of this arm's
        coordinates), ``[w, zeta, integral on, T, tau_I, jump, e_max, tau_L, share]`` and the
        integral's state (``kernels.e_modal_control``)."""
        if self.law is None and integral is None:
            return None
        ia = integral or IntegralAction(1.0, 1.0 / self.rate_hz, size)
        idx = (np.ascontiguousarray(index[self.law.coordinates(self.arm.nq)], dtype=np.int64)
               if self.law is not None else np.zeros(0, dtype=np.int64))
        w, z = (self.law.bandwidth, self.law.zeta) if self.law is not None else (0.0, 0.0)
        return (idx, np.r_[w, z, float(integral is not None), ia.params, INTEGRAL_SHARE],
                ia.state)

    # the gains and eps live in the packed law the compiled step takes (set: written there)
    kp = property(lambda self: self._kp, lambda self, v: self._set(self._kp, v, "kp"),
                  doc="The diagonal gains K_P (nq,) in the arm's coordinates [N m/rad].")
    kd = property(lambda self: self._kd, lambda self, v: self._set(self._kd, v, "kd"),
                  doc="The diagonal gains K_D (nq,) [N m s/rad].")

    def _set(self, view: np.ndarray, value: object, name: str) -> None:
        view[:] = as_vector(value, self.arm.nq, name)

    @property
    def eps(self) -> float:
        """The regularisation of ``A^-1`` (the constructor's ``eps``)."""
        return float(self._law[2])

    def reset(self) -> None:
        """Forget the integral action's estimate (a new run: the pipeline's first tick)."""
        if self.integral is not None:
            self.integral.reset()

    @property
    def bandwidth(self) -> float | None:
        """The modal law's ``w`` [rad/s] (None with ``feedback="paper"``)."""
        return None if self.law is None else self.law.bandwidth

    def figures(self) -> LoopFigures:
        """Margin, slowest time constant and smallest damping ratio of this controller's
        sampled loop (:meth:`LoopModel.figures`)."""
        return self.loop_model().figures(self.kp, self.kd)

    def report(self) -> str:
        """Two lines: the feedback with its bandwidth and the static tip stiffness beside the
        arm's own; the sampled loop's figures (:meth:`figures`)."""
        law = ("(17) alone (feedback='paper')" if self.law is None else
               f"(17) + modal law for a time constant of "
               f"{self.time_constant or TIME_CONSTANT_TARGET:g} s, bandwidth "
               f"{self.law.bandwidth:.3g} rad/s, zeta {self.law.zeta:g}")
        if self.integral is not None:
            law += f", integral action tau_I {self.integral.integral_time:.3g} s"
        return f"controller: {law}; {self.stiffness_report()}\nsampled loop: {self.figures()}"

    def stiffness_report(self) -> str:
        """The static tip stiffness (:meth:`tip_stiffness`) beside the arm's own, with the
        integral's bound at rest (:meth:`integral_tip_force`) when it is on."""
        k_cl, k_own = self.tip_stiffness()
        rest = ("" if self.integral is None else
                f" for times below tau_I; at rest infinite up to "
                f"{self.integral_tip_force():.3g} N, the integral's bound")
        return (f"static tip stiffness {k_cl:.4g} N/m{rest} (arm alone {k_own:.4g} N/m, "
                "straight)")

    def integral_tip_force(self, c: np.ndarray | None = None) -> float:
        """The largest tip force [N] along the softest direction
        (:func:`~pcc_pin.control.feedback.softest_direction`) that the integral action's
        anti-windup bound absorbs at rest at the curvature vectors ``c`` (default straight,
        the reference there): its generalised force ``J^T u F`` within the bound
        ``share (|K c| + |G(c)| + 0.1 diag K)`` per coordinate. A lasting force below it
        leaves no deflection (the integral removes it in ~``tau_I``), one above it
        deflects the arm by the excess over the stiffness of :meth:`tip_stiffness`
        (0 without the integral action)."""
        if self.integral is None:
            return 0.0
        c = np.zeros(self.arm.nq) if c is None else as_vector(c, self.arm.nq, "c")
        J = self._xy.tip_jacobian(c)
        u = softest_direction(self.joint_stiffness(c), J)[1]
        bound = INTEGRAL_SHARE * (np.abs(self._K @ c) + np.abs(self._xy.gravity(c))
                                  + 0.1 * np.diag(self._K))
        g = np.abs(J.T @ u)
        with np.errstate(divide="ignore"):
            return float(np.min(np.where(g > 0, bound / g, math.inf)))

    def tip_stiffness(self, c: np.ndarray | None = None) -> tuple[float, float]:
        """``(closed loop, arm's own)`` static tip stiffness [N/m] at the curvature vectors
        ``c`` (default straight), in the softest direction
        (:func:`~pcc_pin.control.feedback.tip_stiffness`): the closed loop's joint stiffness
        is ``K + Kp(c) + Kw(c)`` (the feed-forward holds gravity), the arm's own ``K``."""
        c = np.zeros(self.arm.nq) if c is None else as_vector(c, self.arm.nq, "c")
        J = self._xy.tip_jacobian(c)
        return tip_stiffness(self.joint_stiffness(c), J), tip_stiffness(self._K, J)

    def joint_stiffness(self, c: np.ndarray) -> np.ndarray:
        """The closed loop's static joint stiffness ``K + Kp(c) + Kw(c)`` (nq, nq) [N m/rad]
        at the curvature vectors ``c`` (``Kw = 0`` without the modal law)."""
        S, _, Kw, _ = self._law_gains(c)
        return S + Kw

    def joint_damping(self, c: np.ndarray) -> np.ndarray:
        """The feedback's joint damping ``Kd(c) + Dw(c)`` (nq, nq) [N m s/rad] at the
        curvature vectors ``c`` (``Dw = 0`` without the modal law; the arm's own ``D``
        not included)."""
        _, Kd, _, Dw = self._law_gains(c)
        return Kd + Dw

    def loop_model(self) -> LoopModel:
        """The linearised sampled loop of this arm at this rate with this controller's
        feedback (the plants built once)."""
        if self._loop is None:
            self._loop = LoopModel(self.arm, self.rate_hz)
        integral = getattr(self, "integral", None)  # None while the constructor sizes it
        return self._loop.with_extra(self.law, integral and integral.integral_time)

    def torque(self, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray, dq_des: np.ndarray,
               ddq_des: np.ndarray) -> np.ndarray:
        """Segment moments ``tau_a`` (nq,) [N m], x/y in ``S_{i-1}``, from the measured and the
        desired state in the arm's coordinates (any name of a shape: the law sees curvatures).

        The model's workspace (:meth:`ControlWorkspace.torque`) runs the feed-forward's two
        polarised RNEAs and one compiled call for the curvature vectors, the pullback, the PD,
        the modal law and the integral's tick (if any; with the joint Jacobians for ``B``)
        and ``A(c)^-1``, the law packed once (:func:`~pcc_pin.model.workspace.law_constants`).
        Tested against (17) assembled from ``B, C, G, K, D, A`` and the law from scipy.
        """
        return self._ws.torque(self._gains, (q, dq, q_des, dq_des, ddq_des), self._law,
                               _NAMES, self._modal)

    def torque_curvature(self, c: np.ndarray, dc: np.ndarray, c_des: np.ndarray,
                         dc_des: np.ndarray, ddc_des: np.ndarray) -> np.ndarray:
        """``tau_a`` (nq,) from measured curvature vectors and rates ``c, dc`` and desired
        ``c_des, dc_des, ddc_des`` [rad, rad/s, rad/s^2] (what the estimator and the IK hold;
        ``delta_L`` [m] and its rates too when extensible): :meth:`torque` in theta_xy."""
        return self._ws.torque(self._xy_chart, (c, dc, c_des, dc_des, ddc_des), self._law,
                               _CURVATURE_NAMES, self._modal)

    def feedback(self, c: np.ndarray, dc: np.ndarray, c_des: np.ndarray, dc_des: np.ndarray
                 ) -> np.ndarray:
        """(17)'s impedance part ``K c_d + D cd_d + Kp(c) (c_d - c) + Kd(c) (cd_d - cd)``
        [N m] in the curvature vector, plus :meth:`modal_feedback` (what is added to the
        model's inverse dynamics; ``HybridController`` adds it to the coupled one;
        ``kernels.e_feedback``)."""
        ws = self._ws
        names = ("c", "dc", "c_des", "dc_des")
        c, dc, c_des, dc_des = (ws.vector(x, k) for x, k in zip((c, dc, c_des, dc_des), names))
        out = np.empty(self.arm.nq)
        ws.check(self._kernels.e_feedback(self._gains, self._d, c, dc, c_des, dc_des, self.kp,
                                          self.kd, self._k, self._K1, self._D1, out), names)
        if self.law is None:
            return out
        return out + self.modal_feedback(c, dc, c_des, dc_des)

    def modal_feedback(self, c: np.ndarray, dc: np.ndarray, c_des: np.ndarray,
                       dc_des: np.ndarray) -> np.ndarray:
        """The modal law's ``Kw (c_d - c) + Dw (cd_d - cd)`` [N m] at ``c``
        (:mod:`pcc_pin.control.feedback`; zeros with ``feedback="paper"``; what
        ``HybridController`` adds to the coupled feed-forward)."""
        if self.law is None:
            return np.zeros(self.arm.nq)
        Kw, Dw = self._law_gains(c)[2:]
        return Kw @ (np.asarray(c_des) - c) + Dw @ (np.asarray(dc_des) - dc)

    def _law_gains(self, c: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(K + Kp(c), Kd(c), Kw, Dw)`` (nq, nq) at the curvature vectors ``c``
        (``Kw = Dw = 0`` without the modal law)."""
        Kp, Kd = joint_gains(self.arm, self.kp, self.kd, c)
        if self.law is None:
            return self._K + Kp, Kd, np.zeros_like(Kp), np.zeros_like(Kd)
        Kw, Dw = self.law(self._xy.mass_matrix(c), self._K, self._D, Kp, Kd)
        return self._K + Kp, Kd, Kw, Dw

    def solve_actuation(self, c: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``tau_a`` with ``A(c) tau_a = u`` per segment at the curvature vectors ``c``, the
        2x2 inverses with the regularised ``1/det`` (``eps``; ``det A_i = sin(theta)/theta``,
        1 when straight); an axial row is the identity (:meth:`ArmState.solve_actuation`)."""
        return self._xy.evaluate(c).solve_actuation(u, self.eps)


#: The names of :meth:`PccController.torque`'s and ``torque_curvature``'s arguments (for
#: the errors).
_NAMES = ("q", "dq", "q_des", "dq_des", "ddq_des")
_CURVATURE_NAMES = ("c", "dc", "c_des", "dc_des", "ddc_des")
