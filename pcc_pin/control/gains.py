"""Default gains of controller (17) from the arm and the control rate, and their check.

Why a rule is needed
--------------------
The point-mass inertia ``B`` has eigenvalues down to ~1e-7 kg m^2, so most modes of a PCC
arm have time constants ``B / beta`` far below the control period ``T``: between two ticks
they are quasi-static, ``beta xd + s x = w`` with ``w`` the held generalised force. With the
estimator's backward difference and the PD of (17), such a mode obeys per tick
(``a = exp(-s T / beta)``, ``g = (1 - a) / s ~ T / beta``)::

    x_{k+1} = a x_k - g (k_P x_k + k_D (x_k - x_{k-1}) / T),

whose roots stay in the unit disc (Jury) iff

    k_D + k_P T / 2  <  beta x coth(x),        x = s T / (2 beta),   x coth x >= 1      (QS)

whatever the inertia; the root leaves through z = -1 (a tick-to-tick alternation). The
exact sampled loop (:mod:`pcc_pin.control.stability`) agrees, and (QS) is the binding limit
for arms of 5-40 cm segments, 20-500 g, k 0.2-10 N m/rad, beta/k 0.02-0.3, n <= 6, upright or
hanging, at 300 Hz-5 kHz. Across segments the quasi-static subspace sees the pencil
``(K_D + K_P T/2, D)``, whose eigenvalues lie between the per-segment ratios
``(k_D,i + k_P,i T/2) / beta_i``: making every ratio ``1/g`` gives a gain margin ``g``.

The rule
--------
With ``T = 1 / rate_hz``, gain margin ``g`` (default 2: the gains may double, or the real
damping be half the model's, before the loop goes unstable) and stiffness ratio ``c_P``
(default 2.5: closed-loop stiffness ``(1 + c_P) k``), per segment::

    k_P,i = min(c_P k_i, beta_i / (g T)),     k_D,i = beta_i / g - k_P,i T / 2

(so ``k_D,i + k_P,i T/2 = beta_i / g``). ``theta_xy``: ``(k_P,i, k_P,i)`` and
``(k_D,i, k_D,i)``. ``phi_theta``: ``(k_i + k_P,i, k_P,i)`` and ``(k_D,i, k_D,i)``: (17)'s
``K q_d = (0, k theta_d)`` gives no tangential stiffness, so the phi gain carries ``k`` and
the loop is the same isotropic one as in ``theta_xy`` (``chart.curvature_gains``). Eq. (23)
(the paper's, 3 segments) is kept where it passes the same test (QS with margin ``g`` at that
rate, in its curvature-vector form). A rate demands a margin ``rho <= 0.9`` cannot meet: the
slow inertial modes keep the spectral radius at 0.998-0.9999 at 1 kHz whatever the gains.

Limits: at low rates a heavy upright arm's slow gravity mode loses the damping
``|dG/dq| T / 2`` to the feed-forward's hold; at 100 Hz a few arms of the ranges above are
unstable whatever the diagonal gains (:func:`check_gains` says so); at 300 Hz or more none.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError, UnstableGainsError
from ..model.arm import SoftArm
from ..validation import as_vector
from .stability import MARGINAL, LoopModel, PlantModel

#: Eq. (23): the paper's gains for its 3-segment arm, on phi only [N m/rad], [N m s/rad].
PAPER_KP = (1.2, 0.0, 1.1, 0.0, 1.0, 0.0)
PAPER_KD = (0.002, 0.0, 0.002, 0.0, 0.002, 0.0)

#: Default gain margin of the rule.
GAIN_MARGIN = 2.0
#: Default ``K_P / k`` of the rule.
STIFFNESS_RATIO = 2.5
#: The compliant rule's floor on ``K_P / k`` (``default_gains(..., time_constant=)``, the
#: default controller's): the stiffness that rejects a model's error on a moving reference,
#: which the integral cannot follow. A model error ``d`` turning with the reference at ``w_r``
#: meets the PD's stiffness ``(1 + c) k`` and the integral ``tau_I`` (the integrand is that
#: stiffness over ``tau_I``), so it leaves ``e = e_0 x / ((1 + c) sqrt(1 + x^2))``,
#: ``x = w_r tau_I``, ``e_0 = d / k`` (the arm's own stiffness alone). Measured on the model
#: identified from the Sec. VII arm's ``DiscretizedArm`` (posture reference (24), ``w_r = 2``
#: rad/s, tip error over [5, 7] s; ``tau_I`` 0.207-0.256 s for c 2.5-1.3) the law holds
#: within 3 % with ``e_0`` = 5.4 mm for the RMS (c 1.3-2.5) and 6.6 mm for the largest error
#: (c 1.8-2.5; 7.1 mm at 1.5):
#: issue 20's 1 mm at the largest needs ``c >= 1.78`` (1.8: 1.000 mm, 2.0: 0.884 mm, 1.5:
#: 1.26 mm; RMS 0.791, 0.719, 0.944 mm). The floor is 2.0, not 1.8: the integral's wind-up
#: after a push (a second bump of ~1 % of the length ~1.9 s after it, which the PD alone does
#: not have: 1.40 s at any floor) crosses 1 % with a softer PD on one 6-segment arm (seed
#: 27128, arm 15: 2.13 s at 1.5, 2.10 s at 1.8, 2.06 s at 1.9, 1.44 s at 2.0 and 1.47 s at
#: 2.5; target 2 s; the bump's peak 0.983 % of the length at 2.0, 0.873 % at 2.5: thin).
#: That bump was measured before the integral's conditional test read the rate's envelope
#: (``IntegralAction``), which removes it (0.074 %, 1.40 s at 2.0); 2.0 is kept until the
#: settling tables are run at a softer floor.
#: ``stiffness_floor=0`` is the time constant's rule alone (``K_P = 0`` on the Sec. VII arm,
#: 5.0 mm RMS).
STIFFNESS_FLOOR = 2.0
#: Stiffness [N m/rad] the rule uses for a segment with k = 0 (its K_P would vanish).
MIN_STIFFNESS = 1e-3
#: The slowest closed-loop time constant [s] the modal law's defaults aim at (its one
#: compliance parameter, :func:`qs_stiffness_ratio` and ``feedback.settling_bandwidth``):
#: an error of the whole length (a push's) times the ``zeta = 0.7`` mode's overshoot
#: ``1/sqrt(1 - zeta^2) = 1.4`` is down to 1 % in ``0.3 ln(140) = 1.5 s``, inside issue 20's
#: 2 s.
TIME_CONSTANT_TARGET = 0.3
#: The quasi-static modes' share of that time constant in :func:`default_gains`: placed at
#: half of it, so that gravity and the segments' coupling (which move the pencil's
#: eigenvalues off the per-segment ratios) leave them clear of the target and the bandwidth
#: search (``feedback.settling_bandwidth``) is the inertial modes' alone. At the full target
#: a quasi-static mode at 0.301 s against 0.3 s sent that search to a 4x bandwidth (82 N/m
#: at the tip against 10.5) on one arm.
QS_SHARE = 0.5
#: Default control rate [Hz] wherever a rate is not given (the paper's loop runs at 1 kHz).
DEFAULT_RATE_HZ = 1000.0


def _ratio(need: np.ndarray, beta: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(need == 0.0, 0.0, np.where(beta > 0, need / beta, math.inf))


def quasi_static_ratio(arm: SoftArm, kp: Sequence[float], kd: Sequence[float],
                       rate_hz: float) -> np.ndarray:
    """Per segment, ``(k_D + k_P T/2) / beta_i`` of the largest curvature-vector gains
    (QS: stable only if below 1, up to the ``x coth x >= 1`` factor); inf where
    ``beta_i = 0`` and the gains are not 0; for extensible segments the larger of that and
    the axial ``(k_D + k_P T/2) / ba_i``. Closed form (microseconds)."""
    kp, kd = as_vector(kp, arm.nq, "kp"), as_vector(kd, arm.nq, "kd")
    T = 1.0 / rate_hz
    # the blocks' eigenvalues do not depend on the direction: take every segment along x
    Kp, Kd = arm.chart.curvature_gains(kp, kd, arm.stiffnesses, np.zeros(arm.nq))
    Kp, Kd = Kp[:, :2, :2], Kd[:, :2, :2]  # the bending blocks
    need = (np.maximum(np.linalg.eigvalsh(Kd).max(axis=1), 0.0)
            + np.maximum(np.linalg.eigvalsh(Kp).max(axis=1), 0.0) * T / 2)
    out = _ratio(need, arm.dampings)
    if arm.extensible:
        ax = arm.layout.axial_index
        axial = np.maximum(kd[ax], 0.0) + np.maximum(kp[ax], 0.0) * T / 2
        out = np.maximum(out, _ratio(axial, arm.axial_dampings))
    return out


def qs_stiffness_ratio(k: np.ndarray, beta: np.ndarray, rate_hz: float,
                       time_constant: float, gain_margin: float = GAIN_MARGIN) -> np.ndarray:
    """Per segment, the smallest ``c_P = k_P / k`` (>= 0) whose quasi-static mode decays
    within ``time_constant`` [s] under the rule's ``k_D = beta/g - k_P T/2``.

    A mode of tiny inertia obeys ``(beta + k_D) xd + (k + k_P) x = 0`` between ticks (the
    feed-forward holds gravity), time constant ``(beta + k_D) / (k + k_P)``; with the rule's
    ``k_D`` that is at most ``tau`` for::

        k_P >= (beta (1 + 1/g) - tau k) / (tau + T/2)

    (``T = 1/rate_hz``). Only ``K_P`` speeds these modes (the modal law vanishes there), so
    this is the softest ``K_P`` a time constant ``tau`` allows; 0 where the arm's own
    ``beta (1 + 1/g) / k`` is already fast enough. ``k`` floored at :data:`MIN_STIFFNESS`."""
    T, kk = 1.0 / rate_hz, np.maximum(k, MIN_STIFFNESS)
    kp = (beta * (1.0 + 1.0 / gain_margin) - time_constant * kk) / (time_constant + T / 2)
    return np.maximum(kp, 0.0) / kk


def default_gains(arm: SoftArm, rate_hz: float = DEFAULT_RATE_HZ,
                  gain_margin: float = GAIN_MARGIN,
                  stiffness_ratio: float = STIFFNESS_RATIO, paper: bool = True,
                  time_constant: float | None = None,
                  stiffness_floor: float = STIFFNESS_FLOOR
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(K_P, K_D)`` diagonals (nq,) [N m/rad], [N m s/rad] for ``arm`` at ``rate_hz``
    (default 1 kHz), by the rule of the module docstring:

        k_P,i = min(c_P k_i, beta_i / (g T)),    k_D,i = beta_i / g - k_P,i T / 2,

    ``T = 1 / rate_hz``, ``g = gain_margin``, ``c_P = stiffness_ratio``; in ``phi_theta`` the
    phi gain is ``k_i + k_P,i``. Eq. (23) for a 3-segment arm where it passes the same
    quasi-static test (``paper=False``: the rule always; under (23) a stiff, well damped
    segment's tangential mode creeps with ``beta / kp_phi``: 0.42 s on one arm, whatever
    the modal law does). ``time_constant`` [s] (the modal law's compliance parameter, the
    default controller's): in place of ``stiffness_ratio``, each segment's softest ratio whose
    quasi-static mode decays within :data:`QS_SHARE` of it (:func:`qs_stiffness_ratio`), at
    least ``stiffness_floor`` (default :data:`STIFFNESS_FLOOR`: what rejects a model's error on
    a moving reference), and never (23). Measured on ``DiscretizedArm`` with the identified
    model (posture reference (24), turning at 2 rad/s, which the integral cannot follow), tip
    RMS after 5 s: 0.719 mm (0.884 mm at the largest) with ``time_constant = 0.3`` (the floor
    binds there), 5.0 mm with ``stiffness_floor=0`` (``K_P = 0``), 0.60 mm (0.72) with the
    stiff rule (issue 20's target 1 mm).
    Extensible segments: the same rule on ``delta_L`` with the axial stiffness and damping
    ``ka_i``, ``ba_i`` [N/m], [N s/m] (the axial mode is quasi-static between ticks like the
    bending ones).

    Raises:
        InputError: ``rate_hz`` not finite and > 0, ``gain_margin`` not > 1,
            ``stiffness_ratio`` or ``stiffness_floor`` not >= 0 or ``time_constant`` not > 0.
    """
    if not 0.0 < rate_hz < math.inf:
        raise InputError(f"rate_hz must be finite and > 0 [Hz], got {rate_hz}")
    if not 1.0 < gain_margin < math.inf:
        raise InputError(f"gain_margin must be finite and > 1, got {gain_margin}")
    for name, v in (("stiffness_ratio", stiffness_ratio), ("stiffness_floor", stiffness_floor)):
        if not 0.0 <= v < math.inf:
            raise InputError(f"{name} must be finite and >= 0, got {v}")
    if time_constant is not None and not 0.0 < time_constant < math.inf:
        raise InputError(f"time_constant must be finite and > 0 [s], got {time_constant}")
    n, T, lay = arm.n_segments, 1.0 / rate_hz, arm.layout

    def rule(k: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ratio = (stiffness_ratio if time_constant is None else np.maximum(
            qs_stiffness_ratio(k, beta, rate_hz, QS_SHARE * time_constant, gain_margin),
            stiffness_floor))
        kp_s = np.minimum(ratio * np.maximum(k, MIN_STIFFNESS), beta / (gain_margin * T))
        return kp_s, beta / gain_margin - kp_s * T / 2

    axial = rule(arm.axial_stiffnesses, arm.axial_dampings) if arm.extensible else (None, None)
    if n == 3 and paper and time_constant is None:
        kp, kd = arm.chart.from_phi_theta_gains(np.array(PAPER_KP), np.array(PAPER_KD))
        kp, kd = lay.join(kp, axial[0]), lay.join(kd, axial[1])
        if np.all(quasi_static_ratio(arm, kp, kd, rate_hz) <= 1.0 / gain_margin):
            return kp, kd
    kp_s, kd_s = rule(arm.stiffnesses, arm.dampings)
    kp = np.repeat(kp_s, 2)
    kp[0::2] += _tangential_offset(arm)
    return lay.join(kp, axial[0]), lay.join(np.repeat(kd_s, 2), axial[1])


def _tangential_offset(arm: SoftArm) -> np.ndarray:
    """What the first gain of each segment needs on top of ``k_P`` for the chart's loop to be
    the isotropic curvature-vector one: ``k_i`` in ``phi_theta``, 0 in ``theta_xy`` (read
    from ``chart.curvature_gains`` at a bent state with unit gains)."""
    ones = np.ones(arm.nq)
    c = arm.layout.join(np.tile([0.5, 0.0], arm.n_segments))
    Kp, _ = arm.chart.curvature_gains(ones, ones, arm.stiffnesses, c)
    # tangential unit gain minus the radial one, per segment: 1 - k_i (phi_theta) or 0
    return 1.0 - Kp[:, 1, 1]


def check_gains(arm: SoftArm, kp: Sequence[float], kd: Sequence[float], rate_hz: float,
                *, configurations: Sequence[np.ndarray] | None = None,
                plant: PlantModel = "exact", cutoff_hz: float | None = None,
                model: LoopModel | None = None) -> float:
    """The spectral radius of the sampled loop with ``(kp, kd)`` at ``rate_hz``
    (:func:`~pcc_pin.control.stability.stability_margin`); raise if it is not below 1.

    Raises:
        UnstableGainsError: one line naming the stable bound at that rate, e.g. "kd = 0.2
            N m s/rad (with kp = 5 N m/rad) is unstable at 1000 Hz (spectral radius 2.03):
            along these gains the loop is stable below 0.494x (kd < 0.0987 N m s/rad with
            kp < 2.47 N m/rad); keeping kp, kd must stay below about 0.0975 N m s/rad
            (k_D + k_P T/2 < beta_i, ...); the default controller's, default_gains(arm, 1000,
            time_constant=0.3), are kp [...], kd [...]",
            that no kd is stable with that kp (``k_P T/2`` alone past ``beta_i``; the bound
            on kp), or that no scale of these gains is stable at this rate.
        ShapeError: gains not (2n,).
    """
    kp, kd = as_vector(kp, arm.nq, "kp"), as_vector(kd, arm.nq, "kd")
    lm = model or LoopModel(arm, rate_hz, configurations, plant, cutoff_hz)
    rho = lm.margin(kp, kd)
    if rho < 1.0 - MARGINAL:
        return rho
    raise UnstableGainsError(unstable_message(lm, kp, kd, rho))


def unstable_message(lm: LoopModel, kp: np.ndarray, kd: np.ndarray, rho: float) -> str:
    """The one-line diagnosis of unstable gains ``(kp, kd)`` on the loop ``lm``."""
    arm, rate = lm.arm, lm.rate_hz
    s = lm.stable_scale(kp, kd)
    # PccController's own default gains (the compliant rule), not the stiff rule's
    dkp, dkd = default_gains(arm, rate, time_constant=TIME_CONSTANT_TARGET)
    hint = (f"the default controller's, default_gains(arm, {rate:g}, time_constant="
            f"{TIME_CONSTANT_TARGET:g}), are kp {_fmt(dkp)}, kd {_fmt(dkd)}"
            if lm.stable(dkp, dkd) else
            "the default controller's gains are unstable too: raise the control rate")
    none = arm.dampings <= 0.0
    if arm.extensible:
        none |= arm.axial_dampings <= 0.0
    undamped = np.nonzero(none)[0]
    if undamped.size:
        what = "beta = 0 or axial_damping = 0" if arm.extensible else "beta = 0"
        return (f"the loop is unstable at {rate:g} Hz (spectral radius {rho:.4g}): segment(s) "
                f"{(undamped + 1).tolist()} have no damping ({what}), and (17) sampled with a "
                "velocity by differences cannot damp them (k_D + k_P T/2 must stay below about "
                "beta): give the arm's damping (identify it, e.g. identify_from_steps)")
    head = (f"kd = {kd.max():.3g} N m s/rad (with kp = {kp.max():.3g} N m/rad) is unstable at "
            f"{rate:g} Hz (spectral radius {rho:.4g})")
    if s == 0.0:
        return (f"{head} and no scale of these gains is stable at this rate (a heavy upright "
                f"arm's slow gravity mode loses the damping |dG/dq| T/2 to the hold); {hint}")
    T = 1.0 / rate
    Kp, _ = arm.chart.curvature_gains(kp, kd, arm.stiffnesses, np.zeros(arm.nq))
    need_kp = np.maximum(np.linalg.eigvalsh(Kp[:, :2, :2]).max(axis=1), 0.0)
    keep = float(np.min(arm.dampings - need_kp * T / 2))
    if keep <= 0.0:  # k_P T/2 alone is past beta: a negative bound on kd says nothing
        i = int(np.argmin(arm.dampings - need_kp * T / 2))
        return (f"{head}: no kd is stable with this kp: segment {i + 1}'s kp = "
                f"{need_kp[i]:.4g} N m/rad (in the curvature vector) alone breaks the sampled "
                f"quasi-static limit k_D + k_P T/2 < beta_i (T = {T:.3g} s, beta_i = "
                f"{arm.dampings[i]:.4g} N m s/rad): kp must stay below about "
                f"{2 * arm.dampings[i] / T:.4g} N m/rad there; {hint}")
    return (f"{head}: along these gains the loop is stable below {s:.3g}x (kd < "
            f"{s * kd.max():.3g} N m s/rad with kp < {s * kp.max():.3g} N m/rad); keeping kp, "
            f"kd must stay below about {keep:.3g} N m s/rad (the sampled quasi-static limit "
            f"k_D + k_P T/2 < beta_i, T = {T:.3g} s, beta = "
            f"{_fmt(arm.dampings)} N m s/rad); {hint}")


def _fmt(v: np.ndarray) -> str:
    return str([float(f"{x:.4g}") for x in np.asarray(v, float)])


def joint_gains(arm: SoftArm, kp: Sequence[float], kd: Sequence[float], c: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Controller (17)'s ``(Kp(c), Kd(c))`` (nq, nq) at the curvature vectors ``c`` for the
    per-segment gains ``kp, kd`` of ``arm``'s chart: ``chart.curvature_gains``'s blocks on
    the diagonal (what the modal law and the static tip stiffness take)."""
    Kp, Kd = arm.chart.curvature_gains(kp, kd, arm.stiffnesses, c)
    return _blocks(Kp), _blocks(Kd)


def _blocks(K: np.ndarray) -> np.ndarray:
    """The block-diagonal matrix of the (n, d, d) blocks ``K`` (scipy's ``block_diag`` costs
    ~100 us per call in the loop)."""
    n, d, _ = K.shape
    out = np.zeros((n, d, n, d))
    out[np.arange(n), :, np.arange(n), :] = K
    return out.reshape(n * d, n * d)
