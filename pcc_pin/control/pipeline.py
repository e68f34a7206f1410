"""One control tick, shared by the simulated and the hardware loop: frames in, moments out.

    frames -> estimator (c, cd) -> reference (tip: IK; configuration: as is) -> controller (17)

The estimator's curvature vectors and the IK's (or the configuration reference's) go to the
controller directly; the arm's own coordinates ``q`` are what the log keeps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ShapeError
from ..model.arm import SoftArm
from .controller import PccController
from .estimation import ConfigurationEstimator
from .gains import DEFAULT_RATE_HZ
from .ik import TipIK, check_reach
from .trajectories import Reference, blend
from .twist import TwistController


@dataclass
class Tick:
    """What one tick saw and decided (everything the log keeps)."""

    q: np.ndarray
    dq: np.ndarray
    q_des: np.ndarray
    dq_des: np.ndarray
    ddq_des: np.ndarray
    tip: np.ndarray
    tip_des: np.ndarray
    tau_a: np.ndarray
    #: the momentum observer's external tip force (3,) [N, world], None where none runs
    #: (:mod:`~pcc_pin.control.observer`; the log records NaN then)
    force: np.ndarray | None = None


def reference_kind(reference: Reference, arm: SoftArm) -> str:
    """``"tip"`` for (3,) targets, ``"configuration"`` for (nq,), else a clear error."""
    try:
        out = reference(0.0)
        shapes = [np.shape(x) for x in out]
    except Exception as exc:  # a user's callable: say what failed
        raise InputError(f"reference(0.0) failed: {exc}") from exc
    if len(shapes) != 3 or len(set(shapes)) != 1:
        raise ShapeError(f"reference(t) must return (x, dx, ddx) of equal shapes, got {shapes}")
    if shapes[0] == (3,):
        return "tip"
    if shapes[0] == (arm.nq,):
        return "configuration"
    raise ShapeError(f"reference(t) must return arrays of shape (3,) (tip) or ({arm.nq},) "
                     f"(configuration), got {shapes[0]}")


class ControlPipeline:
    """Estimator, reference (with IK for tip targets) and controller for ``arm``.

    Args:
        arm: the controller's model (its base must be the plant's S_0).
        reference: callable ``t -> (x, dx, ddx)``, tip (3,) or configuration (nq,) in the
            arm's coordinates (convert others with :func:`pcc_pin.model.charts.convert`).
        controller, ik, estimator: defaults are built from ``arm`` (the controller:
            ``PccController(arm, rate_hz=rate_hz)``, ``TwistController`` for a twisting arm,
            with PccController's default gains, the compliant rule at
            :data:`~pcc_pin.control.gains.TIME_CONSTANT_TARGET`).
        blend_time: a tip reference is reached from the initial tip over this time [s]
            (quintic blend; the lemniscate starts far from a straight arm).
        measured_tip_velocity: the IK's velocity term uses the tip velocity the estimator
            takes from the frames (default: it corrects the model's mismatch with the arm;
            10x smaller errors on the discretized arm) rather than the model's ``J qd_d``.
        rate_hz: the control rate [Hz] the default controller is designed for.
    """

    def __init__(self, arm: SoftArm, reference: Reference, *,
                 controller: PccController | None = None, ik: TipIK | None = None,
                 estimator: ConfigurationEstimator | None = None, blend_time: float = 5.0,
                 measured_tip_velocity: bool = True, rate_hz: float = DEFAULT_RATE_HZ) -> None:
        self.arm = arm
        self.reference = reference
        self.kind = reference_kind(reference, arm)
        self.controller = controller or (TwistController if arm.twist else PccController)(
            arm, rate_hz=rate_hz)
        self.ik = ik or TipIK(arm)
        self.estimator = estimator or ConfigurationEstimator.for_arm(arm)
        self.blend_time = float(blend_time)
        self._target: Reference = reference
        self.measured_tip_velocity = measured_tip_velocity
        self._t0: float | None = None
        self._t_prev = 0.0

    def check_reference(self, duration: float) -> None:
        """Raise before a run of ``duration`` [s] if the reference cannot be followed: a tip
        target out of the arm's reach (:func:`~pcc_pin.control.ik.check_reach`), or a
        configuration that bends a segment beyond the IK's curvature limit ``theta_max``.

        Raises:
            InputError: one line naming the time and what is out of range.
        """
        theta_max = self.ik.theta_max
        if self.kind == "tip":
            check_reach(self.arm, self.reference, duration, theta_max,
                        max_elongation=self.ik.max_elongation)
            return
        chart, lay = self.arm.chart, self.arm.layout
        for t in np.linspace(0.0, duration, int(min(2000, math.ceil(duration / 0.01))) + 1):
            c = chart.to_curvature(np.asarray(self.reference(float(t))[0], float))
            theta = np.linalg.norm(lay.pairs(c), axis=-1)
            if theta.max() > theta_max:
                i = int(theta.argmax())
                raise InputError(f"configuration reference bends segment {i + 1} to "
                                 f"{theta[i]:.3g} rad at t = {t:.2f} s, beyond the curvature "
                                 f"limit theta_max = {theta_max:.3g} rad (TipIK(theta_max=...))")

    def tick(self, t: float, frames: Sequence[np.ndarray], stamp: float | None = None) -> Tick:
        """Frames seen at time ``t`` [s] -> segment moments and everything in between.

        ``stamp``: the frames' own timestamp [s] (a motion capture's clock), on which the
        estimator differentiates; default ``t``. The reference runs on ``t``.
        """
        est = self.estimator.estimate(t if stamp is None else stamp, frames)
        if self._t0 is None:
            self.arm.check_base(frames[0], "the plant")
            self._t0 = self._t_prev = t
            self.ik.reset(est.q)
            self.controller.reset()  # the integral action starts from 0
            if self.kind == "tip" and self.blend_time > 0:
                self._target = blend(self.reference, est.tip, self.blend_time)
        dt = t - self._t_prev
        self._t_prev = t
        x, dx, ddx = self._target(t - self._t0)
        if self.kind == "tip":
            if self.arm.twist:  # psi is passive: the IK takes it from the estimate
                self.ik.follow_twist(est.c, est.dc)
            if dt > 0:
                vel = est.tip_velocity if self.measured_tip_velocity else None
                step = self.ik.step(dt, est.tip, x, dx, ddx, vel)
            else:  # no time has passed: hold the desired state
                step = self.ik.hold()
            q_des, dq_des, ddq_des = step.q, step.dq, step.ddq
            c_des, dc_des, ddc = step.c, step.dc, step.ddc
            tip_des = np.asarray(x, float)
        else:
            q_des, dq_des, ddq_des = (np.asarray(v, float) for v in (x, dx, ddx))
            c_des, dc_des, ddc = self.arm.chart.to_curvature(q_des, dq_des, ddq_des)
            tip_des = self.arm.tip(q_des)
        tau = self.controller.torque_curvature(est.c, est.dc, c_des, dc_des, ddc)
        # log the measurement under the name nearest the desired one
        q, dq = self.arm.chart.align(est.q, est.dq, q_des)
        return Tick(q, dq, q_des, dq_des, ddq_des, est.tip, tip_des, tau)
