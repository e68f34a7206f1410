"""The contact's normal mode under :class:`~pcc_pin.control.interaction.HybridForceControl`,
and the damping that keeps a touch-down from bouncing.

In contact the force law's projection ``P = I - J_n^T r^T`` removes the settling controller's
generalised force along ``J_n^T`` (:mod:`~pcc_pin.control.interaction`'s docstring): the
closed loop's joint stiffness ``S = K + Kp + Kw`` (``PccController.joint_stiffness``, the
model's ``K c`` cancelled by the hold ``u_0``) leaves ``P S`` one direction without
stiffness,

    w = S^-1 J_n^T / (J_n S^-1 J_n^T)        (J_n w = 1),

along which the posture moves when the tip moves along ``n``: on the plane the tip is held
there by the contact's stiffness ``k_c = dF/ddelta`` alone. That mode's inertia is the arm's
along ``w``, ``m_w = w^T B w`` [kg] (0.04-2.8 kg on the settling issue's arms), far above the
point-mass tip's own normal inertia ``lambda = (J_n B^-1 J_n^T)^-1`` (1e-5-1e-2 kg; ``m_w >=
lambda`` by Cauchy-Schwarz, ``J_n w = 1``). So ``sqrt(k_c / m_w)`` is 45-330 rad/s, above the
observer's ``K_O`` (50 1/s): the force loop cannot damp it, and the settling controller's
normal damping (0.5-6 N s/m) gives it ``zeta`` 0.01-0.09. A touch-down at the approach's
~2 cm/s then rebounds (restitution ``exp(-pi zeta)`` ~0.9: the force swings by
``v sqrt(k_c m_w)`` ~1.6 N about 0.5 N, the tip leaves the plane), and the force law's push
brings it back at up to ``F / D_n`` (~0.1 m/s): a bounce sustained at 3-8 Hz
(``scripts/press_random_arms.py``, seed 1798142280 arm 5).

The damping that removes it, :func:`mode_damping`: the mode's damping raised to critical,
``D_w = 2 sqrt(k_c m_w) - beta`` (``beta`` what it has already), which no touch-down speed
overshoots into a separation (a critically damped contact from ``x = 0`` with any inward
speed crosses its equilibrium at most once and never comes back to 0). Its loop, a damper
on the mode's mass, crosses over at ``D_w / m_w`` through the estimator's velocity low-pass
``w_v`` and the tick's delay: held to ``w_v / 4`` (phase margin ~60 deg at 1 kHz,
``w_v`` = 2 pi 100 Hz; on a 0.33 kg arm, ``m_w`` = 0.045 kg, critical asks 420 1/s and the
loop diverged at touch-down), so light stiff arms get ``zeta`` below 1 (0.4 there).

It cannot be fed back at the tip: a normal damping ``D`` along ``J_n^T`` acts first on the
tip's own ``lambda``, a rate ``D / lambda`` (1e4-1e6 1/s) that no 1 kHz loop samples
(tried: it diverged at touch-down). :func:`mode_direction` gives the generalised force's
direction instead,

    g = (B r - lambda J_n^T) / (r^T B r - lambda),

with ``J_n B^-1 g = 0`` (it gives the tip no normal acceleration: the fast tip mode is not
in its loop) and ``r^T g = 1``: in the force law's exact normal balance (its row ``r^T``,
which ``P`` leaves free of the settling controller) it is a tip damping of ``D_w``
(``r^T B r >= lambda`` by Cauchy-Schwarz, ``J_n r = 1``). Built on ``w`` instead (``B w``,
``g^T w = 1``) it entered that row with ``(r^T B w - lambda) / (m_w - lambda)``, negative
where ``r^T B w`` is (seed 0 arm 5: a 16 Hz oscillation, 40 % over the slide; 3.6 % on
``r``). It is fed
with the measured normal tip rate ``n . v``: zero at rest and while the tip slides on the
plane, so the static force identity and the slide are untouched.

What no damping after the detector removes is the first impact: the mode meets the plane
with the approach's speed ``v`` and, before the damping acts, converts ``m_w v^2 / 2`` into
the contact's potential (``~ v sqrt(k_c m_w)`` of force). Nor is the arm's inertia all that
the approach brings: the settling controller moves the posture at ``cd_v v``
(``J cd_v = n``) against the arm's own damping by feeding that damping forward, a push on
the force law's normal row of ``d v``, ``d = |r^T D cd_v|`` (:func:`drive_damping`; 0.4-100
N s/m on the draws that ``scripts/press_random_arms.py`` presses, read on the stiffness-weighted
row the law had before :func:`~.press_check.normal_row`, largest where ``r`` is,
near the arm's most compliant directions) that stays on the contact until the detector
switches (the path goes on into the plane), and the switch replaces it at once by the force
law's ``-phi`` (from the observer's lagging estimate). Measured on seed 1798155996 arm 1 of
``scripts/press_random_arms.py`` (0.26 kg, ``m_w`` 0.20 kg, ``d`` 50 N s/m at the
touch-down's posture, 0.12 kg and 20 N s/m at rest), touching at 28 mm/s (planned 32 mm/s:
the inertia alone): the contact force rose to 0.42 N under the 1.4 N push, the switch took
1.6 N off the normal row in one tick, the tip left the plane at 133 mm/s (5x its approach)
and bounced on it at 19 Hz (the soft middle segment, ``k`` 0.36 N m/rad, swinging) with
peaks of 0.85 and 1.77 N (3.5x). With the drive held after the touch the mode is
``m x'' = d (v - x') - F(x)``, and ``E = m x'^2 / 2 + V(x) - d v x`` (``V`` the contact's
potential) does not grow (``dE/dt = -d x'^2``): :func:`touch_speed` is the speed at which
that bound peaks at the set force, so the push and the step the switch takes off are at most
``F_d / (e + 1)`` too; :func:`mode_touch_speed` takes ``m_w`` and ``d`` at the posture where
the tip touches (:func:`approach_posture`);
:func:`~pcc_pin.control.force_task.press_and_slide` (``touch_speed=``) meets the surface at
it. On the draw above 4.0 mm/s: 1.29x at touch-down, stable.

**The slide's friction.** Coulomb friction ``mu F`` resists the slide at the tip; without a
feed-forward only the posture loop's tangential tip stiffness ``k_t`` overcomes it, by a lag
``mu F / k_t`` (5-12 mm on the random arms of ``scripts/press_random_arms.py``, 0.25 N on
20-50 N/m) held by static friction until the break-away releases it at several times the
plan's speed; the break-away's acceleration loads the force law's normal row with ``r^T B
cdd`` (measured: -0.16 N of a 0.5 N press on seed 1798142192 arm 5, the dip there).
:func:`friction_feed_forward` is the tip force ``mu F_r tanh(|v_p| / v_c) v_p / |v_p|``
along the tangential part ``v_p`` of the IK's own tip rate ``J(c_d) cd_d`` (the plan and the
IK's correction of the tip's error), fed as ``J^T f`` (tangential: ``r^T J^T f = n . f = 0``,
the force law's normal identity is untouched); ``v_c`` (:data:`FRICTION_CREEP`) spreads its
onset over the plan's speed ramp instead of Coulomb's step at the slide's start. Along the
plan's velocity instead, a correction in the press (of the touch-down's offset) wound up
against static friction first (seed 2 arm 1: the IK 12 mm ahead of the tip) and was released
with the feed-forward on top at the slide's start (a 24 mm lurch, 36 % off 0.5 N). ``F_r`` is
the force law's ramped set force, not its command ``F_cmd``: the break-away's ``r^T B cdd``
dips the plant's normal force ``F``, so its friction ``mu F``, while the command rises against
the dip (``k_F (F_r - f_n) + F_I``), and ``mu F_cmd`` pushed the tip on with the surplus ``mu
(F_cmd - F)``, growing with the dip it causes: a positive feedback through the force loop's
gain (seed 1798154730 arm 5 of ``scripts/press_random_arms.py``: ``F_cmd`` 0.53 N at a plant's
0.46 N, 10.65 % in the slide; on ``F_r`` 7.56 %). On the observer's ``f_n`` the surplus is
only its lag (5.86 % there), but a draw stable on ``F_cmd`` and on ``F_r`` went to 10.24 % on
it (seed 1798155996 arm 0; 7.58 % and 8.54 %; on the law before the slide damping). The law's
``F`` is now the observer's ``f_n`` (the last section).

**The break-away's load.** The settling controller's (17) carries the planned posture's
inertia as ``B(c) cdd_d``, and ``P`` removes its normal row ``r^T B cdd_d`` with the rest of
``u``: in contact the identity reads ``n . f_c = -phi + r^T B cdd``, the whole of the
posture's acceleration a load on the force, the plan's included. The force law gives that row
back, ``phi + r^T B cdd_d`` (held to the cap of ``r^T f``), so that only the plant's departure
from the plan loads it, ``r^T B (cdd - cdd_d)``: a slide's speed ramp and the IK's correction
of the tip's error (its ``cdd_d``, from the IK's own state, not a measurement: no loop through
the force) are no longer a disturbance the force loop has to reject (the force loop's integral
follows the slow part of it anyway). Measured on ``scripts/press_random_arms.py`` (``r^T B
cdd_d`` within +-0.06 N over the slides): seed 1798164267 arm 0 10.80 -> 8.35 % off 0.5 N in
the slide, seed 1798165029 arm 3 14.45 -> 13.94 %. The break-away's own part, the plant's
``cdd`` away from the plan (-0.09 to -0.11 N there), is not covered. Predicting it from the
generalised forces instead, ``r^T B cdd - lambda J_n cdd = q^T (u' - h + J^T f_t)``, ``q = r -
lambda B^-1 J_n^T`` (``q^T J_n^T = 0``: the contact's normal force, so the force law itself,
leaves it, no algebraic loop), was tried: its terms, ``q^T (u - u_0)`` and ``q^T (C + D) cd``,
are 0.4-0.8 N each where the load is 0.003 N (``B``'s fast point-mass directions through
``lambda B^-1``), and fed forward it drove seed 1798165029 arm 3 to a 10 Hz oscillation in the
slide (115 % off 0.5 N; 14.45 % without).

**The feed-forward's shape does not remove it.** On seed 1798165029 arm 3 (13.94 %) static
friction holds the tip from the slide's start (5.21 s) to 5.47 s, the feed-forward at 0.240 N
of ``mu F`` = 0.25 N, the IK's tip rate 5.8 mm/s (the plan's 5.4; the IK's correction 0.04
mm/s), the tip 0.45 mm behind; it catches up (9.7 mm/s at 5.56 s, the plan's 8.4) and the
plant's force dips to 0.432 N (5.51 s). While it sticks the force rises by the plan's load
given back (``cdd = 0``), 0.502 -> 0.514 N at the plan's peak 0.0375 m/s^2: the normal row
takes ~0.3 kg x the tip's tangential acceleration, and the break-away's ~0.25 m/s^2 (0 to 5
mm/s in ~20 ms) is the 0.07 N dip. The law replaced in the run, slide worst [% of 0.5 N] on
that draw (in brackets seed 1798164267 arms 3, 0, 1798155996 arms 0, 1, 1798142280 arm 2 of
``scripts/press_random_arms.py``; this law: 4.17, 8.35, 7.41, 2.41, 6.68):

* the magnitude from the plan's tangential speed, the direction from the IK's rate: 13.59
  (5.80, 7.98, 7.75, 3.20, 6.86; ``examples/press_and_slide.py`` 3.37, this law 2.54): the
  two speeds within 0.4 mm/s up to the break-away, which comes at the same instant;
* that on the observer's normal force ``f_n``: 10.21 (6.62, 7.08, 8.50, 3.24, 6.02); this law
  on ``f_n``: 10.21 (4.67, 6.79, 8.74, 2.51, 5.84);
* the plan's speed and direction with the onset at the contact's ``v_s`` (the compensation on
  the reference's sign): 9.36, but 1798164267 arm 3 10.02, 1798155996 arm 4 16.88 (5.75),
  1798142280 arms 4, 5 10.00, 11.88 (2.34, 4.69), ``press_and_slide.py`` 4.64: given all of
  ``mu F`` the tip slides ahead of the plan, sticks again (0.525 N) and breaks away a second
  time (0.454 N);
* the plan's speed at ``v_s``, the IK's direction: 17.99 (``mu F`` within 40 ms along the
  IK's correction, mostly across the slide);
* 0.9 ``mu F_r`` held along the slide's direction from the touch-down on (a preload inside
  the cone), this law's 0.1 on top: 9.97 (1.47, 8.36, 9.33, 9.28, 3.30; ``press_and_slide.py``
  3.86): the IK's rate runs at -4.3 mm/s against static friction through the press, the
  break-away comes later (5.55 s, 0.450 N).

**The row's weight.** A feed-forward's shape moves the break-away; the normal row's coupling
to the posture's acceleration stays. At that posture (5.2 s) the stiffness-weighted row
(``r = K^-1 J^T (J K^-1 J^T)^-1 n``, the law's before) read ``r^T B cdd`` = -0.68 kg x a
unit tangential tip acceleration along the slide made by the ``K``-weighted posture rate
(-0.70 by ``J^+``); the dynamically consistent row ``B^-1 J^T Lambda n`` (``Lambda = (J B^-1
J^T)^-1``, ``B``'s condition number 1e7) the tip's own ``n^T Lambda t`` = -0.15 kg. The
law's row is now :func:`~.press_check.normal_row`, weighted by the arm's impedance at the
observer's bandwidth, ``W = D + K_O B``: on that run's trajectory at the break-away (5.51 s)
its ``r^T B (cdd - cdd_d)`` reads -0.033 N where the stiffness-weighted row reads -0.080 N
(``W = D``: -0.074, ``D + 25 B``: -0.044, ``D + 100 B``: -0.024). What was tried, slide worst
[% of 0.5 N] on seed 1798165029 arm 3 (13.94 with ``K``), the weight replaced in the force law
alone (the touch speed's drive and ``check_press`` still on ``K``; measured before the tare
stopped following at the touching level):

* ``W = K + w^2 B`` (the posture's dynamic stiffness at ``w``), ``w`` = 10, 20, 30, 50, 100,
  300, 3000 1/s: 11.05, 7.06, 4.89, 3.92, 14.58, 12.55, 14.29 (``B`` dominating from 100 on);
  at ``w = K_O`` = 50 twelve of 13 other draws (seeds 1798165029 arms 2, 4, 5, 1798164267
  arms 0, 3, 4, 1798155996 arms 0, 1, 2, 4, 1798142280 arms 2, 4, 5) stayed stable, but seed
  1798142280 arm 5 lost the contact at touch-down for 4 s (the tip 5.8 mm off the
  plane, 100 % "not settled"): its row read the damping of the IK's null-space relaxation,
  ``r^T (C + D) cd_t``, at -0.5 to -10 N (0.01-0.07 N with ``K``), past what the damping's
  feed-forward covered;
* ``W = K + K_O D + K_O^2 B``: 5.15 (1798142280 arm 5: 3.38, 4.69 with ``K``);
* ``W = D + K_O B``: 4.33 (1798142280 arm 5: 3.09; ``K_O / 2`` = 25 1/s: 5.83); the other 13
  draws stable, worst 7.56 % (1798155996 arm 0; 7.41 with ``K``).

With the drive and the check read on that row as well (1798155996 arm 0's drive ``r^T D cd_v`` 134
against 101 N s/m at the touch-down's posture, so a slower approach), that draw went 11.74 % off
at the slide's start: its slide loads the row with ``r^T (C + D) cd_t`` = 0.355 N at 1 cm/s
(0.275 N with ``K``), above the 0.25 N (``INTEGRAL_SHARE`` x 0.5 N) the damping's
feed-forward was held to, the rest left to the integral, which lags the slide's start. Held
to ``2 INTEGRAL_SHARE`` x the force, the load :func:`~.press_check.check_press` admits (the
integral left for the model's error): 5.81 %. Both adopted: on the README's 48 draws (eight
seeds of ``scripts/press_random_arms.py --arms 6``) all 34 pressed are stable (slide worst
0.24-6.95 %, seed 1798165029 arm 3 4.34 %, 13.99 % without them; touch-down peaks at most
0.728 N, 1.46x; the stiffness-weighted row's at most 0.646 N); ``examples/press_and_slide.py``
1.16x, 2.75 % in both coordinate sets, discretized 1.00x, 8.55 %.

**The press's stored load and the friction's level.** Static friction holds the tip through the
press, and two integrators whose error only the tip's tangential motion removes wind up against
it: the IK's position error on the measured tip (its tip runs at ``(K_P / K_D) e`` while the
tip holds, and the feed-forward follows that rate) and the settling controller's integral ``d``
(its quasi-static tip force ``(J S^-1 J^T)^-1 J S^-1 d``). The slide's feed-forward then fills
the cone along the slide on top of what they store across it, and the break-away releases that
across the slide, where the normal row couples the slip's acceleration 1.2-2.3 kg (``r^T B R
e``, ``R`` the force law's inverse; 0.25-0.55 kg along it). Measured on
``scripts/press_random_arms.py`` (its forces from the run's postures): seed 1798181654 arm 5 (a
6.4 s press) hunted, the friction across the slide at the cone one way (3.7 s), then the other
(8.0 s), the integral's share 0.39 N at 5.6 s, the IK's tip 5.5 mm off the tip (1.45 mm/s) and
the feed-forward 0.11 N across with it; the slide's start found the cone full and the tip broke
away across at 4.4 mm/s: 13.03 % off 0.5 N. Seed 1798181665 arm 2: 0.20 N across at the slide's
start (the integral 0.11 N, the IK's lead 0.08 N), 10.73 %. Held at its touch-down value in
force mode (:meth:`~.feedback.IntegralAction.hold`; reset at the contact's end as before): 7.83
and 13.17 % (the cross load had filled the cone sooner, at a lower plan speed). That is the
second part: on ``F_r`` the feed-forward saturates at ``mu F_r``, below the plant's ``mu F``
while the tip sticks (``F`` rises by the plan's load given back, 0.503-0.509 N on these), and
the rest is left to the posture's soft tangential stiffness (12.5 N/m along 1798181665 arm 2's
slide: 0.8 mm more lag per 0.01 N): the tip breaks away late, at a higher plan speed, and snaps
to the IK's rate in ~10 ms (1798180346 arm 2: 0 to 2.5 mm/s, the force 0.508 -> 0.447 N in 30
ms). On the observer's ``f_n`` it meets the plant's friction, and a dip lowers the two together
below ``K_O`` (the weakening of the slide damping's docstring). Both adopted: 1798180346 arm 2,
1798181654 arm 5, 1798181665 arm 2 10.85, 13.03, 10.73 -> 9.68, 7.97, 8.93 % (``f_n`` alone
9.80, 12.03, 9.25); on the README's sixteen seeds all 74 pressed draws stable (slide worst
0.12-9.68 %; 1798155996 arm 0, off on ``f_n`` before, 4.94 %), ``examples/press_and_slide.py``
1.16x, 2.23 % (discretized 0.99x, 8.57 %). Tried on those three (the law before):
``FRICTION_CREEP`` 1 mm/s 6.17, 12.17, 14.26 (with the integral held 1798181654 arm 5 10.27,
1798181665 arm 2 11.31: in the press the feed-forward follows the IK's drift at more of ``mu
F``); the slide damping's rate x0.3 12.17, 13.74, 8.74 (x3: 1798181665 arm 2 10.01); ``w_F`` 25
1/s 10.80, 10.51, 10.56; the break-away's load fed forward from the measured slip's rate, ``phi
+= (R^T B r) . d/dt (v - v_d)`` (a washout at ``w_v / 4``): 8.67, 1.53, 13.72, the last a 100
Hz oscillation of +-0.6 N in that term from 4.58 s (through the tip's own mode: the generalised
forces' prediction's failure above, on a measurement). The slide's slow tangential inertia
against the friction's weakening, ``Gamma_dd + mu r^T B R d`` (:mod:`~.slide_mode`'s
``Gamma``), is negative on the three at the touch-down's posture (-0.100, -0.078, -0.021 kg),
but on ten stable draws of the sixteen seeds too (down to -0.046 kg): no predictor.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..errors import InputError
from ..model.arm import SoftArm
from ..sim.contact import ContactModel
from .controller import PccController
from .force_task import ForceTask
from .gains import DEFAULT_RATE_HZ
from .ik import TipIK
from .press_check import check_normal_stiffness, contact_stiffness, normal_row

#: The commanded tangential tip speed ``v_c`` [m/s] at which :func:`friction_feed_forward`
#: reaches ``tanh(1)`` = 76 % of ``mu F`` (a choice, measured on ``examples/press_and_slide.py``,
#: a 0.5 s minimum-jerk ramp to 1 cm/s: 1 mm/s, the onset within 0.14 s of the ramp's start,
#: dipped 8.8 % there; 3 mm/s 2.2 %; 10 mm/s 3.2 %; none 4.3 %).
FRICTION_CREEP = 3e-3
#: Smallest ``(m_w - lambda) / m_w`` for which the mode is told from the tip's own (below it
#: :func:`mode_direction` returns ``g = 0``).
SEPARATION = 1e-3


def mode_direction(B: np.ndarray, Jn: np.ndarray, S: np.ndarray, r: np.ndarray
                   ) -> tuple[np.ndarray, float, float]:
    """``(g, m_w, lambda)`` of the module docstring: the direction (nq,) [m] of the mode's
    damping force, the mode's inertia [kg] and the tip's own normal inertia [kg], for the
    mass matrix ``B`` (nq, nq), the tip Jacobian's normal row ``Jn`` (nq,), the closed
    loop's joint stiffness ``S`` (nq, nq) [N m/rad] and the force law's normal inverse ``r``
    (nq,) (``J_n r = 1``); ``g = 0`` where ``r^T B r - lambda`` is below
    :data:`SEPARATION` x ``r^T B r``."""
    w = np.linalg.solve(S, Jn)
    w = w / float(Jn @ w)
    lam = 1.0 / float(Jn @ np.linalg.solve(B, Jn))
    m_r = float(r @ B @ r)
    if not m_r - lam > SEPARATION * m_r:  # the mode is the tip's own: nothing slower to damp
        return np.zeros_like(w), float(w @ B @ w), lam
    return (B @ r - lam * Jn) / (m_r - lam), float(w @ B @ w), lam


def mode_damping(k_c: float, m_w: float, beta: float, rate: float = math.inf) -> float:
    """``D_w = max(0, min(2 sqrt(k_c m_w) - beta, m_w rate))`` [N s/m] (module docstring):
    what raises the contact mode of stiffness ``k_c`` [N/m] and inertia ``m_w`` [kg], with the
    damping ``beta`` [N s/m] it has, to critical, the damping loop's own bandwidth
    ``D_w / m_w`` held to ``rate`` [1/s]."""
    return max(0.0, min(2.0 * math.sqrt(k_c * m_w) - beta, m_w * rate))


def touch_speed(contact: ContactModel, force: float, m: float, peak: float = 1.0,
                damping: float = 0.0) -> float:
    """The normal speed [m/s] at which a mass ``m`` [kg] >= 0, driven at that speed against a
    damping ``d`` = ``damping`` [N s/m] >= 0 (the drive ``p = d v`` stays on after the
    touch) and meeting ``contact``'s undissipated law ``F = k delta^e``, peaks at most at
    ``F_p = peak x force`` [N] (module docstring): with ``E = m x'^2 / 2 + V(x) - p x``
    (``V = k x^(e+1) / (e+1)``, ``dE/dt = -d x'^2 <= 0``) the peak ``x_p = (F_p / k)^(1/e)``
    needs ``x_p (F_p / (e + 1) - d v) >= m v^2 / 2``, whose root is

        v = 2 a / (d x_p + sqrt((d x_p)^2 + 2 m a)),    a = F_p x_p / (e + 1);

    ``d = 0``: ``v = sqrt(2 e / (e + 1)) F_p / sqrt(k_c(F_p) m)`` (``k_c = dF/ddelta``,
    :func:`~.press_check.contact_stiffness`; ``F_p = v sqrt(k m)`` for the linear ``e = 1``;
    the peak grows as ``v^(2e/(e+1))``); ``m = 0``: ``v = F_p / ((e + 1) d)`` (the bound
    ignores the drive's own damping, so it is conservative by up to ``e + 1`` where the
    damping dominates: there the force only creeps up to ``p``). The contact's dissipation
    only lowers the peak. With ``peak = 1`` a touch-down at this speed stays below ``2 F_d``
    even with the set force already on (the ramp starts at 0)."""
    if not (m >= 0.0 and damping >= 0.0 and m + damping > 0.0 and force > 0.0 and peak > 0.0):
        raise InputError("m [kg] and damping [N s/m] must be >= 0, not both 0, force [N] and "
                         f"peak > 0, got {m}, {damping}, {force}, {peak}")
    e, f_p = contact.exponent, peak * force
    x_p = (f_p / contact.stiffness) ** (1.0 / e)
    a = f_p * x_p / (e + 1.0)
    dx = damping * x_p
    return 2.0 * a / (dx + math.sqrt(dx * dx + 2.0 * m * a))


def drive_damping(arm: SoftArm, c: np.ndarray, normal: np.ndarray,
                  bandwidth: float | None = None) -> float:
    """``d = |r^T D cd_v|`` [N s/m] (module docstring): the arm's own damping ``D`` (at the
    curvature vectors ``c`` of ``arm``'s ``theta_xy`` chart) of the least-squares posture
    rate ``cd_v = J^+ n`` that moves the tip at unit speed along the unit ``normal`` (3,)
    (the IK's, its damping aside), read in the force law's normal row ``r``
    (:func:`~.press_check.normal_row` at the observer's ``bandwidth`` [1/s], default
    :func:`~.observer.default_bandwidth` at the default rate): the settling controller's
    feed-forward of that damping, ``d v``, is what pushes an approach at ``v`` on into the
    surface."""
    xy = arm.with_coordinates("theta_xy")
    n = np.asarray(normal, float)
    s = xy.evaluate(c)
    r = normal_row(s.J, s.D, s.B, n, bandwidth)
    return abs(float(r @ s.D @ (np.linalg.pinv(s.J) @ n)))


def approach_posture(arm: SoftArm, task: ForceTask, c: np.ndarray, ik: TipIK | None = None,
                     rate_hz: float = DEFAULT_RATE_HZ) -> np.ndarray:
    """The IK's posture (nq,) (``theta_xy``) where ``task``'s path first reaches its touching
    level (``task.level``; the path's end if it never does), followed from the curvature
    vectors ``c`` of ``arm`` at ``rate_hz`` with the tip where the IK puts it (perfect
    tracking); ``ik`` default ``TipIK(arm)`` (reset to ``c`` here). The posture at the
    touch-down is where :func:`mode_touch_speed` reads the mode and the drive: both vary fast
    near the arm's most compliant directions and the IK's null-space pull toward rest moves the
    posture along the way (on ``scripts/press_random_arms.py``'s seed 1798155068 arm 2 the
    drive was 3.7 N s/m at rest, 118 at the nearest posture reaching the touch point, 9-10
    measured in the run).

    Raises:
        InputError: ``task.level`` is None (no touching level to reach).
    """
    if task.level is None:
        raise InputError("approach_posture needs a task with a touching level (task.level)")
    xy = arm.with_coordinates("theta_xy")
    ik = ik or TipIK(arm)
    ik.reset(arm.chart.from_curvature(np.asarray(c, float), np.zeros(arm.nq))[0])
    dt, n = 1.0 / rate_hz, task.normal
    for k in range(int(math.ceil(task.duration * rate_hz))):
        p, dp, ddp = (np.asarray(x, float) for x in task.path(k * dt))
        if n @ p <= task.level:
            break
        ik.step(dt, xy.tip(ik.c), p, dp, ddp)
    return ik.c.copy()


def mode_touch_speed(arm: SoftArm, c: np.ndarray, normal: np.ndarray, force: float,
                     contact: ContactModel | None = None,
                     controller: PccController | None = None,
                     bandwidth: float | None = None) -> float:
    """:func:`touch_speed` [m/s] (``peak = 1``) of the contact mode's inertia ``m_w``
    (:func:`mode_direction`) and the approach's drive :func:`drive_damping`, both at the
    curvature vectors ``c`` of ``arm`` (its ``theta_xy`` chart), the posture where the tip
    touches (e.g. :func:`approach_posture`'s), for the plane's unit ``normal`` (3,) and the set
    ``force`` [N]; ``contact`` default :meth:`ContactModel.for_arm`, ``controller`` (whose
    joint stiffness ``S`` shapes the mode) default ``PccController(arm)``,
    HybridForceControl's; ``bandwidth`` the observer's (:func:`drive_damping`).

    Raises:
        ContactError: the arm is stiffer along ``normal`` there than the contact
            (:func:`~.press_check.check_normal_stiffness`): no approach speed is meaningful.
    """
    xy = arm.with_coordinates("theta_xy")
    n = np.asarray(normal, float)
    J = xy.tip_jacobian(c)
    contact = contact or ContactModel.for_arm(arm)
    Kinv = np.linalg.inv(xy.stiffness_matrix())
    check_normal_stiffness(J, Kinv, n, contact_stiffness(contact, force),
                           "mode_touch_speed: at the touch-down's posture")
    s = xy.evaluate(c)
    r = normal_row(J, s.D, s.B, n, bandwidth)
    S = (controller or PccController(arm)).joint_stiffness(c)
    m_w = mode_direction(s.B, n @ J, S, r)[1]
    return touch_speed(contact, force, m_w, damping=drive_damping(arm, c, n, bandwidth))


def planned_touch_speed(arm: SoftArm, c: np.ndarray, normal: np.ndarray, force: float,
                        plan: Callable[[float], ForceTask], ik: TipIK | None = None,
                        contact: ContactModel | None = None,
                        controller: PccController | None = None,
                        bandwidth: float | None = None) -> float:
    """:func:`mode_touch_speed` [m/s] at the posture where the approach touches: the speed at
    the rest posture ``c`` plans the approach (``plan(v)``: the task meeting the surface at
    ``v`` [m/s], e.g. ``press_and_slide(..., touch_speed=v)``), and the speed is read again at
    :func:`approach_posture` of that plan (``ik``, the force law's IK, reset to ``c`` there);
    the other arguments as :func:`mode_touch_speed`'s.

    Raises:
        ContactError: as :func:`mode_touch_speed`, at either posture.
    """
    v = mode_touch_speed(arm, c, normal, force, contact, controller, bandwidth)
    c_t = approach_posture(arm, plan(v), c, ik)
    return mode_touch_speed(arm, c_t, normal, force, contact, controller, bandwidth)


def friction_feed_forward(contact: ContactModel, normal: np.ndarray, velocity: np.ndarray,
                          force: float, creep: float = FRICTION_CREEP) -> np.ndarray:
    """The tip force (3,) [N] of the module docstring that meets the slide's Coulomb friction:
    ``mu F tanh(|v_p| / v_c) v_p / |v_p|`` with ``mu`` the ``contact``'s friction, ``F`` the
    normal ``force`` [N] (HybridForceControl's observer estimate; negative: none), ``v_p`` the
    commanded tip ``velocity`` (3,) [m/s] less its part along the unit ``normal`` (3,),
    ``v_c`` = ``creep`` [m/s] > 0; zero where the command does not move along the surface."""
    if not creep > 0.0:
        raise InputError(f"creep must be > 0 [m/s], got {creep}")
    n = np.asarray(normal, float)
    v = np.asarray(velocity, float)
    v = v - (n @ v) * n
    speed = float(np.linalg.norm(v))
    if not speed > creep * 1e-6:  # the plan holds (round-off of a normal-only motion)
        return np.zeros(3)
    return contact.friction * max(force, 0.0) * math.tanh(speed / creep) * v / speed
