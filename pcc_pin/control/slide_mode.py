"""The slide's tangential damping under :class:`~pcc_pin.control.interaction.HybridForceControl`:
a damping of the posture's slow motion along the surface that leaves the tip's own inertia
and the force law's normal row alone.

**The stick-slip it removes.** In a slide the tangential tip acceleration loads the force
law's normal row (``r^T B cdd``, :mod:`~.contact_mode`'s slide), so the plant's normal force
``F``, and with it the friction ``mu F``, falls while the tip accelerates into a slip and rises
while it sticks: friction that weakens with the slip, with nothing in the loop to damp the
slip itself (the observer's ``K_O`` ~50 1/s sees only part of the swing, so the force loop
does not reject it). Measured on seed 1798180339 arm 3 of ``scripts/press_random_arms.py``
(4 segments, 0.73 m, 0.87 kg): from ~4.4 s a 15 Hz oscillation of the slide grows into a
stick-slip limit cycle (the tip sticks, ``F`` up to 0.58 N; slips at up to 28 mm/s, the plan's
10, ``F`` down to 0.43 N): 31.61 % off 0.5 N in the slide. Its shape, from the posture's
motion over 4.8-5.2 s (two singular vectors, both at 15 Hz), moves the tip 0.16 mm along the
slide and 0.011 mm along the normal (the contact's ``k_c`` = 6.7e3 N/m: 0.07 N); it is neither
the contact's normal mode (``m_w`` 0.11 kg on ``k_c``: 39 Hz) nor the tip's tangential posture
mode of the closed loop (``k_t = 1 / (J_t S^-1 J_t^T)`` 6.9 N/m on 0.037 kg: 2.2 Hz, ``zeta``
0.7), but a posture motion between them that the tip's slip carries.

**The damping.** A plain tip damping ``J^T D (v_d - v)`` acts first on the tip's own
point-mass inertia (``lambda_t = (J_t B^-1 J_t^T)^-1`` ~2e-5 kg there: ``D / lambda_t`` no 1 kHz
loop samples; :mod:`~.contact_mode`). The generalised force is built instead on the inertia
``M = B - J^T Lambda J`` (nq, nq) [kg m^2 per unit of the coordinates], ``Lambda = (J B^-1
J^T)^-1`` the tip's task-space inertia: ``M = N^T B N`` with ``N = I - B^-1 J^T Lambda J``, the
arm's inertia with the tip's own taken out (``J B^-1 M = 0``). With the force law's weighted
generalised inverse ``R = W^-1 J^T (J W^-1 J^T)^+`` (nq, 3) (``J R = I``; its normal column is
the force law's row ``r = R n``, :func:`~.press_check.normal_row`: ``W = D + K_O B``; any
weight whose row the force law uses keeps the identities below) and the slow inertia of the
tip's directions ``Gamma = R^T M R`` (3, 3) [kg],

    u_s = -w_D M R (a - n (n^T Gamma a) / (n^T Gamma n)),    a = (I - n n^T) (v - v_d),

for the measured tip velocity ``v`` and the IK's own tip rate ``v_d = J(c_d) cd_d`` [m/s] (the
plan and the IK's correction: what the friction feed-forward follows), ``w_D`` [1/s] the
damping's rate. Then

* ``J B^-1 u_s = 0``: it gives the tip no acceleration (the fast tip modes are not in its loop);
* ``r^T u_s = n^T Gamma (a - n ...) = 0``: the force law's normal balance (its row ``r^T``) is
  untouched, so the static identity ``n . f_c = -phi`` holds as before;
* on a tangential posture motion ``cd = R a`` its power is ``-w_D (a^T Gamma a - (n^T Gamma
  a)^2 / (n^T Gamma n)) <= 0`` (Cauchy-Schwarz on ``Gamma``): it dissipates the slow slide
  relative to the IK's, at the rate ``w_D`` whatever the slow inertia (``Gamma``'s smallest
  eigenvalue falls to 1e-6 kg on some draws: built as ``M R Gamma^-1 f`` on a tip force ``f =
  -w_D Gamma_T a`` it amplified that direction and seed 1798165029 arm 4 diverged at 6.46 s);
* it is zero at rest and in a slide that follows the IK (``v = v_d``).

Its loop, a damper on the slow inertia, is held like the contact mode's: ``w_D`` =
:data:`~.interaction.FORCE_BANDWIDTH_RATIO` x the estimator's velocity low-pass ``w_v``
(157 1/s at 1 kHz), the most the sampled loop carries at the same margin.

**Measured** (``scripts/press_random_arms.py --seed S --first i --arms i+1``; slide worst [% of
0.5 N] / touch-down peak [N], without -> with; every draw stable with it), on the law with the
stiffness-weighted row (``W = K``, before the impedance-weighted ``normal_row``):

=============  ===========================================================================
seed           arm: without -> with
=============  ===========================================================================
1798180339     0: 4.32 / 0.546 -> 4.10 / 0.547; 2: 3.65 / 0.580 -> 4.12 / 0.638;
               **3: 31.61 / 0.546 -> 3.33 / 0.540**; 4: 0.36 / 0.556 -> 1.42 / 0.556;
               5: 6.14 / 0.540 -> 2.74 / 0.540 (1 refused)
1798180346     0: 1.62 / 0.562 -> 0.96 / 0.565; 1: 0.52 / 0.541 -> 1.91 / 0.541;
               **2: 15.55 / 0.573 -> 9.96 / 0.571**; 3: 4.61 / 0.587 -> 3.07 / 0.568;
               4: 5.65 / 0.562 -> 5.41 / 0.557; 5: 7.05 / 0.625 -> 3.73 / 0.611
1798180332     0: 1.12 / 0.561 -> 1.13 / 0.567; 2: 3.77 / 0.574 -> 2.99 / 0.574;
               3: 1.63 / 0.619 -> 1.25 / 0.615; 4: 2.32 / 0.562 -> 2.96 / 0.563 (5 refused)
1798164267     0: 8.35 / 0.569 -> 3.91 / 0.566; 3: 4.17 / 0.562 -> 3.04 / 0.563;
               4: 2.23 / 0.584 -> 1.79 / 0.580
1798165029     2: 1.79 / 0.580 -> 3.55 / 0.584; **3: 13.94 / 0.584 -> 4.90 / 0.579**;
               4: 2.46 / 0.607 -> 1.51 / 0.608; 5: 0.45 / 0.547 -> 1.49 / 0.547
1798155996     0: 7.41 / 0.643 -> 7.48 / 0.642; 1: 2.41 / 0.646 -> 3.79 / 0.646;
               2: 2.26 / 0.572 -> 3.03 / 0.572; 4: 5.75 / 0.549 -> 7.47 / 0.555
=============  ===========================================================================

The break-away dips (1798165029 arm 3, 1798180346 arm 2) are the same coupling at the slide's
start: the damping takes the break-away's slip as well. ``examples/press_and_slide.py``
(both coordinate sets): 1.19x, 2.54 % with and without. With the tare held above the touching
level and the body check from the start posture (the law since): 1798180339 arm 3 3.42 % /
0.538 N, arm 1 (pressed now) 0.43 / 0.540, 1798165029 arm 3 4.94 / 0.579, 1798155996 arm 4
5.39 / 0.541, 1798184627 arms 0, 1, 3-5 4.43, 2.49, 4.47, 2.71, 2.51 % (2 refused; without the
damping 2.96, 0.85, 4.58, 2.11, 3.64: on draws that slide smoothly it raised the worst by up
to 1.6 %, 1798180339 arm 4 0.36 -> 1.42; not analysed), but
1798180346 arm 2 10.21 % / 0.570 (15.82 % without the damping); ``press_and_slide.py`` 1.18x,
2.73 % (both coordinate sets), discretized 1.01x, 8.67 %.
On the impedance-weighted row (``normal_row``, ``W = D + K_O B``; without -> with, touch-down
peaks within 0.001 N alike): 1798180339 arm 3 30.55 -> 3.05 % (the same stick-slip), arm 4
0.46 -> 0.31; 1798155996 arm 4 1.75 -> 1.44; 1798180346 arm 2 12.74 -> 10.85 %, off;
``press_and_slide.py`` 1.16x, 2.74 % (both coordinate sets; 2.75 % without), discretized 1.00x,
8.57 % (8.55 %); on the law since (the settling integral held in contact, the friction's
feed-forward on the observer's ``f_n``) 1.16x, 2.23 % and 0.99x, 8.57 % (README).
Tried: the force ``M R Gamma^-1 f`` on the tip force ``f = -w_D Gamma_T a`` (``Gamma_T``
Gamma's tangential block): 2.72 % on 1798180339 arm 3, but 1798165029 arm 4 and 1798180346
arm 2 diverged (6.46 s, 6.56 s: ``Gamma^-1`` amplified its near-zero direction) and 1798155996
arm 0 went to 10.81 %; ``w_D`` a tenth of ``w_v``: 3.55 % on 1798180339 arm 3.
"""

from __future__ import annotations

import numpy as np

from .press_check import weighted_range

#: Smallest ``n^T Gamma n / n^T R^T B R n`` for which the normal's slow inertia is told from
#: the tip's own (below it :func:`slide_damping` returns 0: nothing slower to project on).
SEPARATION = 1e-3


def slow_inertia(B: np.ndarray, J: np.ndarray, Winv: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(R, M R, Gamma)`` of the module docstring for the mass matrix ``B`` (nq, nq), the tip
    Jacobian ``J`` (3, nq) and the inverse ``Winv`` (nq, nq) of the force law's weight (``(D +
    K_O B)^-1`` for :func:`~.press_check.normal_row`'s): the generalised inverse ``R`` (nq, 3),
    ``M R`` (nq, 3) and ``Gamma = R^T M R`` (3, 3) [kg]."""
    w, V = weighted_range(J, Winv)  # the pseudo-inverse on J's range
    R = Winv @ J.T @ (V / w) @ V.T
    Lam = np.linalg.inv(J @ np.linalg.solve(B, J.T))
    MR = B @ R - J.T @ (Lam @ (J @ R))
    return R, MR, R.T @ MR


def slide_damping(B: np.ndarray, J: np.ndarray, Winv: np.ndarray, normal: np.ndarray,
                  slip: np.ndarray, rate: float) -> np.ndarray:
    """The generalised force ``u_s`` (nq,) [N m] of the module docstring: ``B``, ``J``,
    ``Winv`` as :func:`slow_inertia`'s, the unit ``normal`` (3,), ``slip = v - v_d`` (3,) [m/s]
    the measured tip velocity less the IK's own tip rate (its normal part dropped here),
    ``rate = w_D`` [1/s] >= 0."""
    R, MR, Gam = slow_inertia(B, J, Winv)
    n = np.asarray(normal, float)
    a = np.asarray(slip, float)
    a = a - (n @ a) * n
    m_n = float(n @ Gam @ n)
    if not m_n > SEPARATION * float(n @ R.T @ B @ R @ n):  # the normal is the tip's own
        return np.zeros(B.shape[0])
    return -rate * (MR @ (a - n * (float(n @ Gam @ a) / m_n)))
