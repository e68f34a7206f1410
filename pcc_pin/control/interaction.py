"""Hybrid force/motion control of the tip, composed with the settling controller.

One tick (:meth:`HybridForceControl.tick`, a :class:`~pcc_pin.control.loop.TickPipeline`)::

    frames -> estimator (c, cd, tip) -> momentum observer (force at the tip, contact flag)
      -> tip IK (the whole path in free motion; only its tangential part in contact)
      -> settling controller (17) + modal law: A(c) tau_0 = u
      -> in contact: the normal tip direction taken from u and given to the force law

In free motion it is the pipeline's loop (:class:`~pcc_pin.control.pipeline.ControlPipeline`). In
contact (the observer's normal force above the detector's threshold while the task asks for a
force) the normal direction ``n`` of the surface is force-controlled:

* **The IK** keeps tracking the path's tangential part ``(I - n n^T) p_d`` while its normal
  error is removed: its target's normal component is the measured tip's, its rate error its
  own ``dp_d - J(c_d) cd_d`` (the paper's (21); along ``n`` the desired posture stops), not the
  measured tip's (zero while static friction holds the tip: an undamped double integrator).
* **The slide's friction** ``mu f_n`` (the observer's normal estimate: the plant's friction
  dips with its force) is fed forward along the IK's own tangential tip rate, ``J^T f_t``
  (:func:`~.contact_mode.friction_feed_forward`; ``mu = 0``: none); (17)'s ``B cdd_d``'s normal
  row, which ``P`` removes, is given back in ``phi`` (``r^T B cdd`` below becomes ``r^T B (cdd
  - cdd_d)``); the settling controller's integral is held (:mod:`~.contact_mode`'s break-away).
* **The settling controller's generalised force** ``u`` is split about the model's hold
  ``u_0 + f``: ``u_0 = G(c) + K c`` and ``f = (C(c, cd) + D) cd_t`` the arm's own damping of
  the measured motion without its normal tip rate, ``cd_t = cd - r (J_n cd)`` (its normal
  row ``r^T f`` ramped in with the force and held to the load :func:`~.press_check.check_press`
  admits, ``2 INTEGRAL_SHARE`` x the task's force: a posture running away under a slide
  friction blocks is not fed back without bound; held to half that, a slide loading the row
  0.35 N went 11.74 % off at its start, ``scripts/press_random_arms.py``'s seed 1798155996
  arm 0). With the tip Jacobian ``J(c)`` (3, nq) of the model, its normal row ``J_n = n^T
  J``, the weighted inverse's normal row ``r = W^-1 J^T (J W^-1 J^T)^-1 n`` (nq,) and the
  projector ``P = I - J_n^T r^T``,

      u' = u_0 + f + P (u - u_0 - f) + J_n^T phi.

  The balance ``B cdd + (C + D) cd + K c + G = u' + J^T f_c`` (``f_c`` the contact force at
  the tip, friction included), multiplied by ``r^T`` (``r^T J^T = n^T``, ``r^T J_n^T = 1``,
  ``r^T P = 0``), gives ``n . f_c = -phi + r^T (B cdd + (C + D) (cd - cd_t))``: ``-phi``
  at rest and in a steady slide (``cd = cd_t``), whatever posture error the configuration
  loop holds and whatever friction the tangential motion meets; ``r^T B cdd`` is a
  break-away's load (the slide's friction, below). Without ``f`` the arm's own damping of
  posture motion the tip does not make would take ``r^T D cd`` (0.1-0.9 N of 0.5 N on random
  arms). The tangential rows of the generalised inverse see ``P`` as the identity, so the
  tangential motion and the null space (the IK's posture pulled toward rest) keep the
  settling controller's stiffness and damping, and the normal direction has the force law
  only. The weight is the arm's own impedance at the observer's bandwidth, ``W = D + K_O B``
  (:func:`~.press_check.normal_row`): ``r^T W N = 0`` on ``J``'s null space, so the damping
  and the inertia of a posture motion the tip does not make cancel in the row at the rate
  ``K_O`` (a break-away's catch-up: the stiffness ``K`` as weight left -0.68 kg x its
  tangential tip acceleration); ``B`` alone (dynamically consistent) left the damping of the
  slow null-space relaxation in it. Where ``J`` loses rank (a straight arm)
  ``(J W^-1 J^T)^-1`` is the pseudo-inverse on its range (:func:`~.press_check.normal_inverse`):
  the identities hold while ``n`` lies in it (a straight arm pressed sideways); a normal along
  a straight arm's axis (no moment presses along it) is a :class:`~pcc_pin.errors.ContactError`.
* **The force law** along ``n``: ``phi = -(F_r + F_I) - D_n (n . v_tip)``, with ``F_r`` the
  task's force ramped from the estimate at touch-down over ``ramp_time`` (minimum jerk: no
  step at contact), the integral ``F_I += T k_I (F_r - F_hat)`` of the observer's estimate
  (removes the model's error; ``|F_I| <= F_r / 2``), the proportional ``k_F (F_r - F_hat)``
  (against the transients of break-away and stopping, which the static consistency of ``P``
  does not cover), and the damping ``D_n`` [N s/m] of the tip's normal motion, which the
  projection took from the settling controller.
* **The contact mode's damping** ``g psi``, ``psi = -D_w (n . v_tip)``
  (:mod:`~pcc_pin.control.contact_mode`: the posture's free direction under ``P``, inertia
  ``m_w``, on the contact's stiffness): ``D_w`` (at touch-down) makes it critical, its rate
  ``D_w / m_w`` held to :data:`FORCE_BANDWIDTH_RATIO` x the velocity low-pass; ``g`` spares
  the tip's own inertia (``J_n B^-1 g = 0``), ``r^T g = 1``; ``psi`` is zero at rest and
  while sliding. Ramped in over a quarter period of the mode from the first touch-down (its
  step tripped the rig's 100 bar/s slew limit, ``tests/test_rig_force.py``).
* **The slide's tangential damping** (:mod:`~.slide_mode`): the tip's tangential slip from the
  IK's rate damped on the arm's inertia without the tip's (``J B^-1 u_s = 0``, ``r^T u_s = 0``).

The force loop's gains (:meth:`HybridForceControl.gains`, at touch-down). Along ``n`` the static
gain from ``F_cmd = -phi`` to the contact force is 1 (the identity above), the contact's normal
mode is a first-order lag ``1 / (1 + s tau_c)`` (the tip's normal damping ``beta = D_n + 1 / (J_n
D^-1 J_n^T) + c F + D_w`` against the contact's stiffness ``k_c = dF/ddelta = e k^(1/e) F^(1 -
1/e)`` at the task's force: ``tau_c = beta / k_c``; quasi-static, the tip's inertia ``(J_n B^-1
J_n^T)^-1`` is negligible), and the estimate another, ``K_O / (s + K_O)``. The PI's zero ``k_I /
k_F`` is put on the observer's pole (``k_F = w_F / K_O``, ``k_I = w_F``), which leaves the loop
gain ``w_F / (s (1 + s tau_c))``: a force loop of bandwidth ``w_F`` whose phase margin is ``90 deg
- atan(w_F tau_c)``, with ``w_F`` :data:`FORCE_BANDWIDTH_RATIO` x the slower of ``K_O`` and ``1 /
tau_c`` (>= 76 deg). For the plants' contacts (``k_c`` 2e3-2e4 N/m against ``beta = 2 sqrt(k_c
m_w)`` 20-180 N s/m: ``1 / tau_c = sqrt(k_c / m_w) / 2`` 30-160 1/s) the observer is mostly the
slower: ``w_F = K_O / 4`` (12.5 1/s at 1 kHz), ``k_F = 0.25``.

The default estimator low-passes the velocities at :func:`velocity_cutoff` (a tenth of the rate:
100 Hz at 1 kHz). In contact the tip's normal mode is far above the rate (the point-mass tip's
``(J_n B^-1 J_n^T)^-1`` ~1e-4 kg on the contact's ``k_c`` ~5e3 N/m: ~1 kHz), and the settling
controller's damping (the modal law's, sized for the slow modes through ``B``) fed back on raw
differences turned a touch-down's bounce into a make-and-break every tick that grew until the
moments ran out (seed 0 arm 4: diverged at 0.96 s). The filter takes that alternation (``z = -1``)
down to ``a / (2 - a) = 0.24`` (``a = T / (T + 1 / (2 pi f_c))``) while lagging the modal law's
fastest modes (<= 100 rad/s) by <= 9 deg; the free loop's sampled margin with the filter is checked
against raw differences (``tests/test_interaction.py``: within 1e-4, stable).

The force loop and the detector read the observer's estimate less its free-motion baseline (a tare:
low-passed at :data:`BASELINE_RATIO` x ``K_O`` out of contact, frozen in contact): on a plant the
model does not match (``DiscretizedArm``, the rig) the residual reads the model's error at the
posture as a force, which would bias the held force and trigger the detector in free motion; a
touch-down rises in ``~1 / K_O``, ten times faster. It is frozen too once the target reaches the
touching level (the tip follows it with a lag): a slow touch-down's force, rising ~0.5 s below the
detector's threshold (a touch speed of 0.3 mm/s), went into the tare (seed 1798181676 arm 0 of
``scripts/press_random_arms.py``: 0.567 N held, 13 % high). In contact the force law adds the
baseline's normal part to ``-phi`` (the identity balances the total normal load: the contact's and
the one the baseline stands for). The detector is armed once the baseline has settled, ``3 /
(BASELINE_RATIO K_O)`` after the start (0.6 s at 1 kHz: the task must not touch before).

Contact ends where the task's force falls to 0, not where the detector loses it: while the task
asks a force, the force law's push along ``n`` (its normal damping against it) is the approach back
to the surface (a touch-down bounce, a stick-slip's lift; leaving force mode there put the path's
touching level back in command, which holds the tip on the surface with no force: seed 1 arm 3 of
``scripts/press_random_arms.py`` chattered in and out and ended its slide at 0.02 N, 98 %; held,
5.2 %). A loss restarts the ramp from the estimate and the integral from zero, the integral frozen
while nothing is touched (wound up over a flight, it cost the rig's dry run 4.4 -> 42 % over its
slide). Before a run :func:`~.press_check.check_press` plans the contact phase. At the end of
contact the IK restarts from the measured posture, the settling controller's integral from zero,
and the path is blended in from the measured tip over ``blend_time``. The normal damping defaults
to the settling controller's normal tip damping at touch-down (``1 / (J_n D_cl^-1 J_n^T)``, ``D_cl
= D + Kd + Dw``: what the projection removed), the detector's thresholds to 10 % / 4 % of the
task's force at its start.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..model.arm import SoftArm
from ..sim.contact import ContactModel
from ..validation import float_vector
from .contact_mode import friction_feed_forward, mode_damping, mode_direction
from .controller import PccController
from .estimation import ConfigurationEstimator
from .force_record import InteractionRecord
from .force_task import ForceTask
from .gains import DEFAULT_RATE_HZ
from .ik import TipIK, check_reach
from .observer import ContactDetector, MomentumObserver
from .pipeline import Tick
from .press_check import (
    check_press,
    contact_stiffness,
    ik_postures,
    impedance_inverse,
    normal_inverse,
    normal_row,
)
from .slide_mode import slide_damping
from .trajectories import Reference, blend, smooth_step

#: Default gains of the tip IK [1/s^2], [1/s] (a critically damped 5 rad/s loop, softer than the
#: free-space IK's): the CLIK integrates the measured tip's tangential error, which winds up while
#: friction holds the tip; on the Sec. VI arm sliding on a plane the free-space gains (100, 20)
#: let the normal force dip by 23 % at break-away, these by 3 %.
IK_KP, IK_KD = 25.0, 10.0
#: Default force-loop bandwidth ``w_F`` over the faster loop it closes around (the slower
#: of the observer's ``K_O`` and the contact's ``1 / tau_c``; :meth:`HybridForceControl.gains`).
FORCE_BANDWIDTH_RATIO = 0.25
#: Bandwidth of the free-motion baseline subtracted from the estimate, over the observer's.
BASELINE_RATIO = 0.1
#: Default detector thresholds as fractions of the task's force at its start.
DETECT_ON, DETECT_OFF = 0.1, 0.04
#: Largest share of the ramped force the integral may add or remove.
INTEGRAL_SHARE = 0.5
#: Default estimator's velocity cutoff over the control rate (module docstring: 100 Hz at 1 kHz).
VELOCITY_CUTOFF_RATIO = 0.1


def velocity_cutoff(rate_hz: float) -> float:
    """The default estimator's velocity cutoff [Hz]: ``VELOCITY_CUTOFF_RATIO`` x ``rate_hz``."""
    return VELOCITY_CUTOFF_RATIO * float(rate_hz)


def _normal_admittance(Jn: np.ndarray, D: np.ndarray) -> float:
    """``J_n D^-1 J_n^T`` [m/(N s)]: the tip's normal speed per normal force through the
    generalised damping ``D`` (nq, nq) [N m s], ``Jn`` (nq,) the tip Jacobian's normal row."""
    return float(Jn @ np.linalg.solve(D, Jn))


def _shifted_blend(reference: Reference, t_s: float, start: np.ndarray, duration: float
                   ) -> Reference:
    """``reference`` from time ``t_s`` on, reached from ``start`` over ``duration`` [s]."""
    b = blend(lambda tau: reference(tau + t_s), start, duration)
    return lambda t: b(t - t_s)


class HybridForceControl:
    """The loop of the module docstring for ``arm`` following ``task``.

    Args:
        arm: the controller's model (any coordinates).
        task: the :class:`~pcc_pin.control.force_task.ForceTask`.
        controller, ik, estimator, observer: defaults built from ``arm`` at ``rate_hz`` (the
            IK with the gains :data:`IK_KP`, :data:`IK_KD`).
        contact: the contact's law (default :meth:`ContactModel.for_arm`, the plants'): its
            stiffness, exponent and dissipation set the force loop's :meth:`gains` at touch-down.
        force_bandwidth: ``w_F`` [1/s]; force_gain: ``k_I`` [1/s]; force_proportional: ``k_F``
            (dimensionless): each None for :meth:`gains`'s (the attributes of the same names,
            read at each touch-down: a later write is honoured); normal_damping: ``D_n`` [N
            s/m] (default :meth:`settling_damping` at touch-down).
        detect_on, detect_off: the detector's thresholds [N] (default :data:`DETECT_ON`,
            :data:`DETECT_OFF` x ``task.force(0)``).
        ramp_time, blend_time: the force's ramp at touch-down, the path's blend at the start
            and after contact [s]; rate_hz: the control rate [Hz].
        damp_mode: add the contact mode's damping to critical at touch-down and the slide's
            (:mod:`~.contact_mode`, :mod:`~.slide_mode`; False: the settling damping alone).
        start: the arm's configuration (nq,) at the run's start, if known: the body check of
            :meth:`check_reference` follows the IK from it (default: the plan's postures).
    """

    def __init__(self, arm: SoftArm, task: ForceTask, *,
                 controller: PccController | None = None, ik: TipIK | None = None,
                 estimator: ConfigurationEstimator | None = None,
                 observer: MomentumObserver | None = None,
                 contact: ContactModel | None = None, force_bandwidth: float | None = None,
                 force_gain: float | None = None, force_proportional: float | None = None,
                 normal_damping: float | None = None, detect_on: float | None = None,
                 detect_off: float | None = None, ramp_time: float = 0.3,
                 blend_time: float = 0.5, rate_hz: float = DEFAULT_RATE_HZ,
                 damp_mode: bool = True, start: np.ndarray | None = None) -> None:
        if arm.n_segments < 2:
            raise InputError("HybridForceControl needs two segments or more (a tip Jacobian "
                             f"of rank 3), got {arm.n_segments}")
        if not isinstance(task, ForceTask):
            raise InputError(f"task must be a ForceTask, got {task!r}")
        f0 = float(task.force(0.0))
        if not 0.0 < f0 < math.inf:
            raise InputError(f"task.force(0) must be finite and > 0 [N], got {f0}")
        for name, v in (("ramp_time", ramp_time), ("blend_time", blend_time)):
            if not 0.0 < v < math.inf:
                raise InputError(f"{name} must be finite and > 0 [s], got {v}")
        self.arm, self.task = arm, task
        self.kind = "tip"
        self.controller = controller or PccController(arm, rate_hz=rate_hz)
        self.ik = ik or TipIK(arm, kp=IK_KP, kd=IK_KD)
        self.estimator = estimator or self.default_estimator(arm, rate_hz)
        self.observer = observer or MomentumObserver(arm, rate_hz=rate_hz)
        self.contact = contact or ContactModel.for_arm(arm)
        # what the user gives stays public (None: :meth:`gains`'s at touch-down, where the
        # resolved triple is held for the force law)
        self.force_bandwidth, self.force_gain, self.force_proportional = (
            None if v is None else float(v)
            for v in (force_bandwidth, force_gain, force_proportional))
        self._gains = (math.nan, math.nan, math.nan)
        self.detector = ContactDetector(DETECT_ON * f0 if detect_on is None else detect_on,
                                        DETECT_OFF * f0 if detect_off is None else detect_off)
        self.ramp_time, self.blend_time = float(ramp_time), float(blend_time)
        self._xy = arm.with_coordinates("theta_xy")
        self.normal_damping = None if normal_damping is None else float(normal_damping)
        self._damping = self.normal_damping
        self.damp_mode, self._mode_damping = bool(damp_mode), 0.0
        self.rate_hz = float(rate_hz)
        self.start = None if start is None else float_vector(start, arm.nq, "start")
        self._rows: list[tuple] = []
        self._t0: float | None = None
        self._touching = False

    @staticmethod
    def default_estimator(arm: SoftArm, rate_hz: float,
                          cutoff_hz: float | None = None) -> ConfigurationEstimator:
        """The estimator a force task reads with: velocities low-passed at
        :func:`velocity_cutoff` of ``rate_hz`` (or ``cutoff_hz`` [Hz] where lower), the bends
        read from the rotations (the chord reading's split of a link chain's bends between
        segments biases the observer's moment balance: 0.42 N on ``DiscretizedArm``)."""
        return ConfigurationEstimator.for_arm(arm, cutoff_hz=min(
            cutoff_hz or math.inf, velocity_cutoff(rate_hz)), positions=False)

    def _normal_row(self, c: np.ndarray, Jn: np.ndarray | None) -> np.ndarray:
        """``J_n = n^T J(c)`` (nq,), ``Jn`` where the caller has it."""
        return self.task.normal @ self._xy.tip_jacobian(c) if Jn is None else Jn

    def settling_damping(self, c: np.ndarray, Jn: np.ndarray | None = None) -> float:
        """``1 / (J_n D_cl^-1 J_n^T)`` [N s/m] at the curvature vectors ``c`` (module
        docstring): the normal tip damping of the settling controller there; ``Jn`` the
        tip Jacobian's normal row at ``c`` if known."""
        Dcl = self._xy.damping_matrix(c) + self.controller.joint_damping(c)
        return 1.0 / _normal_admittance(self._normal_row(c, Jn), Dcl)

    def _beta(self, c: np.ndarray, Jn: np.ndarray | None) -> float:
        """The tip's normal damping in contact [N s/m]: the force law's ``D_n``, the arm's own
        ``1 / (J_n D^-1 J_n^T)`` and the contact's ``c F`` at the task's force."""
        own = 1.0 / _normal_admittance(self._normal_row(c, Jn), self._xy.damping_matrix(c))
        return self._damping + own + self.contact.dissipation * float(self.task.force(0.0))

    def gains(self, c: np.ndarray, Jn: np.ndarray | None = None
              ) -> tuple[float, float, float]:
        """``(w_F, k_I, k_F)`` [1/s, 1/s, -] of the force loop at the curvature vectors ``c``
        (module docstring), each as set in :attr:`force_bandwidth`, :attr:`force_gain`,
        :attr:`force_proportional` where it is; ``Jn`` the tip Jacobian's normal row at
        ``c`` if known."""
        w, k_i, k_f = self.force_bandwidth, self.force_gain, self.force_proportional
        if w is None:
            k_c = contact_stiffness(self.contact, float(self.task.force(0.0)))
            w = FORCE_BANDWIDTH_RATIO * min(self.observer.bandwidth,
                                            k_c / (self._beta(c, Jn) + self._mode_damping))
        k_o = self.observer.bandwidth
        return (float(w), float(w if k_i is None else k_i),
                float(w / k_o if k_f is None else k_f))

    def check_reference(self, duration: float) -> None:
        """Raise before a run if the task's path leaves the arm's reach
        (:func:`~pcc_pin.control.ik.check_reach`) or its contact phase cannot be pressed
        (:func:`~pcc_pin.control.press_check.check_press`, from :attr:`start` if known)."""
        check_reach(self.arm, self.task.path, duration, self.ik.theta_max,
                    max_elongation=self.ik.max_elongation)
        follow = None if self.start is None else ik_postures(  # (the first tick resets ik)
            self.arm, self.task, self.start, self.ik, self.rate_hz)
        check_press(self.arm, self.task, INTEGRAL_SHARE, self.ik.theta_max, contact=self.contact,
                    follow=follow, bandwidth=self.observer.bandwidth)

    def record(self) -> InteractionRecord:
        """The rows so far (:class:`InteractionRecord`)."""
        nq = self.arm.nq
        if not self._rows:
            z, f = np.zeros(0), np.zeros(0, bool)
            return InteractionRecord(z, np.zeros((0, 3)), f, f, z, z, np.zeros((0, nq)))
        return InteractionRecord(*(np.array(c) for c in zip(*self._rows)))

    def tick(self, t: float, frames: Sequence[np.ndarray], stamp: float | None = None) -> Tick:
        """Frames seen at ``t`` [s] -> segment moments (module docstring)."""
        est = self.estimator.estimate(t if stamp is None else stamp, frames)
        task, n = self.task, self.task.normal
        if self._t0 is None:
            self.arm.check_base(frames[0], "the plant")
            self._t0 = self._t_prev = t
            for part in (self.controller, self.observer):
                part.reset()
            self.ik.reset(est.q)
            self.detector.contact, self._force_mode, self._mode_damping = False, False, 0.0
            self._baseline = np.zeros(3)
            self._target = _shifted_blend(task.path, 0.0, est.tip, self.blend_time)
        tt, dt = t - self._t0, t - self._t_prev
        self._t_prev = t
        residual = self.observer.update(t if stamp is None else stamp, est.c)
        f_hat = self.observer.force() - self._baseline
        fn = float(f_hat @ n)
        # the detector armed once the baseline has settled (3 of its time constants)
        armed = tt * BASELINE_RATIO * self.observer.bandwidth >= 3.0
        contact = self.detector.update(fn) if armed else False
        F_d = float(task.force(tt))
        if not self._force_mode and contact and F_d > 0.0:
            s0 = self._xy.evaluate(est.c)
            r0 = normal_row(s0.J, s0.D, s0.B, n, self.observer.bandwidth)  # before any work
            self._force_mode, self._t_touch, self._F_touch, self._F_I = True, tt, fn, 0.0
            self._touching = True
            Jn = n @ s0.J
            if self.normal_damping is None:
                self._damping = self.settling_damping(est.c, Jn)
            self._S = self.controller.joint_stiffness(est.c)  # the contact mode's (at touch)
            m_w = mode_direction(s0.B, Jn, self._S, r0)[1]
            k_c = contact_stiffness(self.contact, F_d)
            w_v = 2.0 * math.pi * min(self.estimator.cutoff_hz or math.inf,
                                      velocity_cutoff(self.rate_hz))  # [rad/s]
            self._mode_damping = (mode_damping(k_c, m_w, self._beta(est.c, Jn),
                                               FORCE_BANDWIDTH_RATIO * w_v)
                                  if self.damp_mode else 0.0)
            self._slide_rate = FORCE_BANDWIDTH_RATIO * w_v if self.damp_mode else 0.0
            self._t_mode, self._mode_time = tt, 0.5 * math.pi * math.sqrt(m_w / k_c)
            self._gains = self.gains(est.c, Jn)
            self._held = None if self.controller.integral is None else self.controller.integral.d
        elif self._force_mode and F_d <= 0.0:  # not on a lost contact (module docstring)
            self._force_mode = False
            self.ik.reset(est.q, est.dq)
            self.controller.reset()  # its integral, held in contact
            self._target = _shifted_blend(task.path, tt, est.tip, self.blend_time)
        elif self._force_mode and contact != self._touching:  # lost (or back): module docstring
            self._touching = contact
            if not contact:  # the ramp restarted from the estimate, the integral from zero
                self._t_touch, self._F_touch, self._F_I = tt, max(fn, 0.0), 0.0
        x, dx, ddx = self._target(tt)
        tip, vel = est.tip, est.tip_velocity
        if self._force_mode:  # the IK's normal error removed, its own rate damped (docstring)
            Jd = self._xy.tip_jacobian(self.ik.c)
            vel = Jd @ self.ik.dc
            x = x - (n @ (x - tip)) * n
            dx = dx - (n @ dx) * n
            ddx = ddx - (n @ ddx) * n
        step = (self.ik.step(dt, tip, x, dx, ddx, vel) if dt > 0
                else self.ik.hold())
        if self._force_mode and self._held is not None:  # held in contact (module docstring)
            self.controller.integral.hold(self._held)
        tau = self.controller.torque_curvature(est.c, est.dc, step.c, step.dc, step.ddc)
        F_cmd = 0.0
        if self._force_mode:
            ramp = smooth_step((tt - self._t_touch) / self.ramp_time)[0]
            F_cmd = self._force_law(ramp, dt, F_d, fn)
            # the baseline's load is the arm's to carry too: the identity holds the total
            tau = self._split(est.c, est.dc, est.dc, tau,
                              -F_cmd - float(n @ self._baseline)
                              - self._damping * float(n @ est.tip_velocity),
                              ramp * 2.0 * INTEGRAL_SHARE * F_d,
                              -self._mode_damping * float(n @ est.tip_velocity)
                              * smooth_step((tt - self._t_mode) / self._mode_time)[0],
                              friction_feed_forward(self.contact, n, vel, fn), step.ddc,
                              est.tip_velocity - vel)
        if not (self._force_mode or contact) and dt > 0 and self._clear(x):  # the baseline
            self._baseline += (1.0 - math.exp(-BASELINE_RATIO * self.observer.bandwidth * dt)
                               ) * f_hat
        self.observer.commanded(tau)
        self._rows.append((t, f_hat, contact, self._force_mode, F_d, F_cmd, residual.copy()))
        q, dq = self.arm.chart.align(est.q, est.dq, step.q)
        return Tick(q, dq, step.q, step.dq, step.ddq, est.tip, np.asarray(x, float), tau,
                    f_hat)

    def _clear(self, x: np.ndarray) -> bool:
        """Whether the target ``x`` [m] is above the touching level (the tare follows there)."""
        return self.task.level is None or float(self.task.normal @ x) > self.task.level

    def _force_law(self, s: float, dt: float, F_d: float, fn: float) -> float:
        """``F_cmd`` [N] (module docstring) at the ramp's ``s`` (0 at touch-down, 1 after
        ``ramp_time``)."""
        F_r = self._F_touch + s * (F_d - self._F_touch)
        cap = INTEGRAL_SHARE * F_r
        _, k_i, k_f = self._gains
        if self._touching:  # out of contact nothing is measured to integrate
            self._F_I = min(max(self._F_I + dt * k_i * (F_r - fn), -cap), cap)
        return F_r + self._F_I + k_f * (F_r - fn)

    def _split(self, c: np.ndarray, dc: np.ndarray, dc_t: np.ndarray, tau: np.ndarray,
               phi: float, cap: float, mode: float = 0.0, friction: np.ndarray | None = None,
               accel: np.ndarray | None = None, slip: np.ndarray | None = None) -> np.ndarray:
        """The moments of ``u' = u_0 + f + P (u - u_0 - f) + J_n^T phi + g psi + J^T f_t``
        (module docstring) for the settling controller's ``tau`` at the measured ``c, cd``,
        ``f`` the own damping of the motion ``dc_t`` less its normal tip rate; ``u' - u_0 - P
        (u - u_0)`` is ``J_n^T (phi + r^T f) + g psi + J^T f_t``, ``|r^T f|`` held to ``cap``
        [N]; ``psi = mode`` [N] along :func:`~.contact_mode.mode_direction`'s ``g``; ``f_t =
        friction`` (3,) [N], tangential; ``accel`` (nq,) [rad/s^2], the IK's ``cdd_d``: ``phi``
        gains ``r^T B cdd_d`` (capped); ``slip`` (3,) [m/s]: :func:`~.slide_mode.slide_damping`."""
        s = self._xy.evaluate(c, dc)
        u0 = s.G + s.K @ c
        n, J = self.task.normal, s.J
        Winv = impedance_inverse(s.D, s.B, self.observer.bandwidth)  # normal_row's weight
        r = normal_inverse(J, Winv, n)
        Jn = n @ J
        f = float(r @ ((s.C + s.D) @ (dc_t - r * (Jn @ dc_t))))
        e = s.A @ tau - u0
        e = e - Jn * (r @ e)
        if mode:
            e = e + mode * mode_direction(s.B, Jn, self._S, r)[0]
        if friction is not None:
            e = e + J.T @ friction
        if slip is not None:  # the slide's tangential damping, on the same weight
            e = e + slide_damping(s.B, J, Winv, n, slip, self._slide_rate)
        if accel is not None:  # the plan's inertial load: P took it from the normal row
            phi += min(max(float(r @ (s.B @ accel)), -cap), cap)
        return self.controller.solve_actuation(c, u0 + e + (phi + min(max(f, -cap), cap)) * Jn)


