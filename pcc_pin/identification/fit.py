"""Stiffness, damping and actuator gain from step responses (Sec. VII.B.1).

The paper identifies, per segment ``i``, the stiffness ``k_i`` [N m/rad], the damping
``beta_i`` [N m s/rad] and a gain ``alpha_i`` from pressure steps by least squares. Here the
steps are segment moments sent through the :class:`~pcc_pin.sim.plant.Plant` protocol only
(``reset``, ``apply``, ``step``, ``frames``), so any plant works: the PCC model, the
discretized arm of Sec. VI, or hardware behind the same protocol.

Model. In the singularity-free ``theta_xy`` coordinates (``K_i = k_i I``, ``D_i = beta_i I``;
the same energy and dissipation as the paper's ``(phi, theta)``), model (16) with a gain on
the commanded moment reads

    B(q) qdd + C(q, qd) qd + G(q) + k_i q_i + beta_i qd_i = alpha_i A_i(q) tau_cmd,i     (16')

(rows ``2i, 2i+1``, segment ``i``): linear in ``(k_i, beta_i, alpha_i)`` given the motion,
with ``B, C, G, A`` from the arm's known lengths and masses. ``K`` and ``D`` are
block-diagonal and each segment has one gain, so every segment is its own 3-parameter
linear least-squares problem.

Integrated, not pointwise. Accelerations differentiated from motion capture are noisy
(R^2 = 0.45 that way on the discretized arm). Multiply (16') by a weight
``psi(t) = sin^2(pi (t - t_a) / W)`` that vanishes, with its slope, at both ends of a window
``[t_a, t_a + W]``, and integrate; with ``B qdd + C qd = d/dt(B qd) - dB/dt qd + C qd`` and
``int psi d/dt(B qd) = -int psi' B qd``:

    -int psi' B qd - int psi dB/dt qd + int psi (C qd + G)
        + k_i int psi q_i + beta_i int psi qd_i - alpha_i int psi A_i tau_cmd,i = 0,

in which only ``q`` (from the frames, eqs. 19-20) and ``qd`` (second-order differences within
each level) appear, both under an integral (trapezoid rule; a weight that is flat at the
window's ends makes it fourth-order accurate on smooth stretches). Windows hop by ``W/2``, so
the weights add up to 1 everywhere and every switch sits inside some window. A window on a
settled level is the static equation ``G + k q = alpha A tau`` (times ``W/2``); one on a
transient carries the damping and the inertia: one fit uses both, and no level has to settle
(the hanging discretized arm swings for seconds after a step). Set ``gain`` to fix ``alpha``.

Uncertainty. The covariance is Newey-West's (the half-overlapping windows make neighbouring
rows' errors correlated). Two bias bounds are added to the half-width
(:func:`~.intervals.bias_bounds`): the time discretisation of the fit (differences,
trapezoid rule), the whole change on a refit at every other sample (``2 dt``), and, on a
simulated plant (one with a ``max_step``), its own integration error, the change when the
experiments are run again at ``max_step / 16`` (:func:`~.experiments.run_refined`; the
finer runs' estimate is returned). The velocities are fourth-order differences: the
second-order ones' error, ``(omega dt)^2 / 6`` on a segment ringing at ``omega``, was much of
the bias and not of a clean order, so the ``2 dt`` change misjudged it.

Measured (``scripts/fit_coverage.py``: random arms of the studies' ranges, both charts,
``PCCPlant``, default experiment; loaded machine): with a third of the ``2 dt`` change, no
plant term and second-order velocities, 37 of 39 intervals held the truth (up to 1.98x the
half-width outside); now 39 of 39 (at most 0.33 of the half-width; errors <= 0.45 %,
half-widths <= 1.4 %), and 28 of 28 on a second seed (<= 0.39). The plant term is small on
``PCCPlant`` (``5e-6`` of the value against a ``1e-3`` sampling term) but the rerun at
``max_step / 16`` costs 5-7x the wall time.

A second equation set, (16') pointwise at the end of every level (``q, qd, qdd`` from a cubic
fitted over the level's last window), is evaluated with the fitted parameters as a check.

Identifiability. ``k`` and ``alpha`` are told apart only by what is not proportional to the
command: gravity (known masses) and inertia. On the PCC model itself all three are recovered
exactly. On an arm that is not constant-curvature, the PCC gravity torque is off by a few
percent of itself, which is much of what separates ``alpha`` from ``k``: ``k / alpha`` and
``beta / alpha`` stay well determined, ``alpha`` (and ``k`` with it) can move by 5-25 % (the
discretized arm of Sec. VI, an ideal moment source, gives alpha = 0.77-0.96). Pass
``gain=1.0`` when the actuator is known to deliver the commanded moment.
"""

from __future__ import annotations

import dataclasses
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..model.arm import SoftArm
from ..sim.plant import Plant
from ..validation import per_segment
from .experiments import (
    Progress,
    _check_options,
    _check_plant,
    _timing,
    amplitudes_for,
    parse_axes,
    refinable,
    run_refined,
    run_staircase,
    schedule,
)
from .intervals import bias_bounds, newey_west_lstsq
from .report import IdentificationReport, IdentificationResult, equation_set

__all__ = ["identify_from_steps"]

# ----------------------------------------------------------------------------- model terms
#: Fourth-order first-derivative stencils [1/dt], centred and one-sided at a level's ends.
_CENTRAL = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0
_EDGES = np.array([[-25.0, 48.0, -36.0, 16.0, -3.0], [-3.0, -10.0, 18.0, -6.0, 1.0]]) / 12.0


def _derivative(X: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """Fourth-order differences of ``X`` within each level of ``steps`` intervals.

    ``qdd`` jumps where the moment switches: a central difference across a switch would be
    off by ``dt/4`` times the jump (first order, and aligned with the moment: it would bias
    alpha), so each level is differenced on its own, one-sided at its ends. Fourth order,
    not ``np.gradient``'s second: its ``(omega dt)^2 / 6`` relative error on a segment
    ringing at ``omega`` was much of the fit's bias (5e-4 of ``k`` at 1 ms on one random arm,
    1e-4 with these) and not of a clean order, so the ``2 dt`` refit misjudged it. Levels of
    fewer than 5 samples fall back to second order.
    """
    out = np.empty_like(X)
    for a in range(0, X.shape[0] - 1, steps):
        b = min(a + steps, X.shape[0] - 1)
        Y = X[a: b + 1]
        if Y.shape[0] < 5:
            out[a: b + 1] = np.gradient(Y, dt, axis=0, edge_order=2)
            continue
        D = np.empty_like(Y)
        D[2:-2] = sum(c * Y[j: Y.shape[0] - 4 + j] for j, c in enumerate(_CENTRAL) if c)
        D[:2] = _EDGES @ Y[:5]
        D[-2:] = -(_EDGES @ Y[:-6:-1])[::-1]
        out[a: b + 1] = D / dt
    return out


@dataclass
class _Model:
    """``B``, ``A`` and the unit damping ``D1`` at every sample of one experiment."""

    B: np.ndarray  # (N, 2n, 2n)
    A: np.ndarray  # (N, 2n, 2n)
    D1: np.ndarray  # (N, 2n, 2n)


def _bias_forces(fit_arm: SoftArm, Q: np.ndarray, Qd: np.ndarray, bar: Progress) -> np.ndarray:
    """``C(q, qd) qd + G(q)`` at every sample (one RNEA each)."""
    H = np.empty_like(Q)
    zero = np.zeros(Q.shape[1])
    chunk = max(1, Q.shape[0] // 20)
    for j in range(Q.shape[0]):
        H[j] = fit_arm.inverse_dynamics(Q[j], Qd[j], zero)
        if (j + 1) % chunk == 0:
            bar.add(chunk)
    bar.add(Q.shape[0] % chunk)
    return H


def _model(fit_arm: SoftArm, unit: SoftArm, Q: np.ndarray, bar: Progress) -> _Model:
    N, nq = Q.shape
    B, A, D1 = (np.empty((N, nq, nq)) for _ in range(3))
    for j in range(N):
        B[j] = fit_arm.mass_matrix(Q[j])
        A[j] = fit_arm.actuation_matrix(Q[j])
        D1[j] = unit.damping_matrix(Q[j])
    bar.add(N // 2)
    return _Model(B=B, A=A, D1=D1)


@dataclass
class _Terms:
    """Model terms of one experiment: at the ``N`` samples, and over the ``N - 1`` intervals."""

    Q: np.ndarray  # (N, 2n) q
    T: np.ndarray  # (N - 1, 2n) moment held over each interval
    P: np.ndarray  # (N, 2n) B qd
    H: np.ndarray  # (N, 2n) C qd + G
    KQ: np.ndarray  # (N, 2n) K1 q (unit stiffness)
    dB_qd: np.ndarray  # (N - 1, 2n) (B_k+1 - B_k) qd over the interval
    D_dq: np.ndarray  # (N - 1, 2n) D1 (q_k+1 - q_k) (unit damping)
    A_tau: np.ndarray  # (N - 1, 2n) A tau_cmd over the interval (trapezoid mean)


def _terms(Q: np.ndarray, T: np.ndarray, Qd: np.ndarray, H: np.ndarray, m: _Model,
           K1: np.ndarray) -> _Terms:
    def mv(M: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.einsum("kij,kj->ki", M, v)

    return _Terms(
        Q=Q, T=T, P=mv(m.B, Qd), H=H, KQ=Q @ K1.T,
        dB_qd=mv(m.B[1:] - m.B[:-1], 0.5 * (Qd[1:] + Qd[:-1])),
        D_dq=mv(0.5 * (m.D1[1:] + m.D1[:-1]), Q[1:] - Q[:-1]),
        A_tau=0.5 * (mv(m.A[:-1], T) + mv(m.A[1:], T)))


# ----------------------------------------------------------------------------- fitting
def _window_weights(w: int, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``psi = sin^2(pi s)`` over ``w`` intervals at the samples, ``psi'`` [1/s], and the
    trapezoid mean of ``psi`` over each interval."""
    s = np.arange(w + 1) / w
    psi = np.sin(np.pi * s) ** 2
    dpsi = np.pi / (w * dt) * np.sin(2 * np.pi * s)
    return psi, dpsi, 0.5 * (psi[1:] + psi[:-1])


def _integrated_rows(t: _Terms, w: int, dt: float) -> tuple[np.ndarray, ...]:
    """``(y, Phi_k, Phi_beta, Phi_alpha)``, each ``(windows, 2n)``, of (16') under ``psi``::

        y = int psi' B qd + int psi dB/dt qd - int psi (C qd + G)
        Phi_k = int psi K1 q,  Phi_beta = int psi D1 qd,  Phi_alpha = -int psi A tau_cmd
    """
    psi, dpsi, psi_mid = _window_weights(w, dt)
    starts = np.arange(0, t.Q.shape[0] - w, w // 2)
    view = np.lib.stride_tricks.sliding_window_view

    def at_samples(X: np.ndarray, weights: np.ndarray) -> np.ndarray:
        return view(X, w + 1, axis=0)[starts] @ weights

    def over_intervals(X: np.ndarray, weights: np.ndarray) -> np.ndarray:
        return view(X, w, axis=0)[starts] @ weights

    y = (dt * at_samples(t.P, dpsi) + over_intervals(t.dB_qd, psi_mid)
         - dt * at_samples(t.H, psi))
    return (y, dt * at_samples(t.KQ, psi), over_intervals(t.D_dq, psi_mid),
            -dt * over_intervals(t.A_tau, psi_mid))


def _level_end_rows(fit_arm: SoftArm, unit: SoftArm, t: _Terms, steps: int, w: int,
                    dt: float) -> tuple[np.ndarray, ...]:
    """Pointwise (16') near the end of every level, where the arm is slowest: ``q, qd, qdd``
    from a cubic fitted over the level's last window, at its centre (no difference across a
    switch, no raw second differences). Rows ``(y, K1 q, D1 qd, -A tau)`` with
    ``y = -(B qdd + C qd + G)``."""
    m = min(w, steps)
    s = (np.arange(m + 1) - m / 2) * dt
    fit = np.linalg.pinv(np.vander(s, 4, increasing=True))  # rows: coefficients of 1..s^3
    K1 = unit.stiffness_matrix()
    rows = []
    for end in range(steps, t.Q.shape[0], steps):
        c = fit @ t.Q[end - m: end + 1]
        q, qd, qdd = c[0], c[1], 2 * c[2]
        rows.append((-fit_arm.inverse_dynamics(q, qd, qdd), K1 @ q,
                     unit.damping_matrix(q) @ qd, -fit_arm.actuation_matrix(q) @ t.T[end - 1]))
    return tuple(np.array([r[j] for r in rows]) for j in range(4))


def _fit(rows: Sequence[tuple[np.ndarray, ...]], fixed: np.ndarray | None
         ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Per segment ``(k, beta, alpha)`` ``(n, 3)``, covariances ``(n, 3, 3)``, residuals."""
    y, Pk, Pb, Pa = (np.concatenate([r[j] for r in rows]) for j in range(4))
    n = y.shape[1] // 2
    x, cov, res = np.zeros((n, 3)), np.zeros((n, 3, 3)), []
    for i in range(n):
        s = slice(2 * i, 2 * i + 2)
        yi = y[:, s].ravel()
        Phi = np.stack([Pk[:, s].ravel(), Pb[:, s].ravel(), Pa[:, s].ravel()], axis=1)
        if fixed is None:
            x[i], cov[i], r = newey_west_lstsq(Phi, yi, 2)
        else:
            x2, cov[i, :2, :2], r = newey_west_lstsq(Phi[:, :2], yi - Phi[:, 2] * fixed[i], 2)
            x[i] = (x2[0], x2[1], fixed[i])
        res.append(r)
    return x, cov, res


# ----------------------------------------------------------------------------- entry point
def identify_from_steps(
    plant: Plant,
    arm: SoftArm,
    amplitudes: Sequence[float] | float | None = None,
    axes: Sequence[str | Sequence[float]] | str = ("xy",),
    duration: float = 1.0,
    dt: float = 1e-3,
    *,
    segments: str = "each",
    gain: float | Sequence[float] | None = None,
    window: float = 0.1,
    confidence: float = 0.95,
    progress: Callable[[int, int], object] | object | None = None,
) -> IdentificationResult:
    """Identify ``k_i``, ``beta_i`` and the gain ``alpha_i`` from moment steps on ``plant``.

    For every group of segments (each segment alone, or all at once) and every axis, the plant
    is reset and held at the moments ``a_1, ..., a_m`` and then 0, ``duration`` seconds each (a
    staircase: steps up, then the release), and sampled every ``dt`` through
    ``plant.frames()`` and the estimator. (16') of the module docstring, weighted and
    integrated over half-overlapping windows of ``window`` seconds, is solved per segment by
    linear least squares for ``(k_i, beta_i, alpha_i)``.

    Cost: ``n_groups * len(axes) * (len(amplitudes) + 1) * duration`` seconds of plant time
    (16 s for the Sec. VI arm with the defaults), plus about 0.2 ms of model evaluation per
    sample: 2.5-6 s of wall time in all on the discretized arm. A plant with a ``max_step``
    (a simulation) runs every experiment twice, the second time at ``max_step / 16``
    (restored afterwards; its estimate is returned): 5-7x the wall time on ``PCCPlant``.

    Args:
        plant: any :class:`~pcc_pin.sim.plant.Plant`; only ``reset``, ``apply``, ``step``,
            ``frames`` (and ``n_segments``) are used.
        arm: the model. Its lengths, masses, base and gravity are used; its stiffness and
            damping are not (they are what is identified).
        amplitudes: step moments [N m], the same for every segment. Default:
            :data:`DEFAULT_AMPLITUDE_FACTORS` times each segment's ``mu_i |g| L_i``.
        axes: directions of the moments in ``S_{i-1}``: names in :data:`AXES` or ``(x, y)``
            pairs; one staircase per axis. One axis suffices (``K``, ``D`` are isotropic).
        duration: how long each level is held [s]; no level needs to settle.
        dt: sampling (and plant step) period [s].
        segments: ``"each"`` (one staircase per segment, the others unactuated: best
            conditioned) or ``"all"`` (all segments at once: ``n`` times faster).
        gain: ``None`` fits ``alpha_i``; a number (or ``n`` numbers) fixes it, e.g. 1.0 for
            an ideal moment source such as the simulated arms.
        window: length of the integration windows [s] (at least 4 samples).
        confidence: level of the reported intervals, in (0, 1).
        progress: ``True`` for a tqdm bar, a tqdm bar of one's own, or a callable
            ``f(done, total)`` (units of work: plant steps and model evaluations).

    Returns:
        An :class:`~pcc_pin.identification.report.IdentificationResult`: ``.arm`` is
        ``arm.replace(stiffness=k, damping=beta)`` (in the arm's own coordinates; negative
        estimates clipped to 0), ``.report`` the report (``print`` it for a table).

    Raises:
        InputError: ``plant`` does not meet the Plant protocol, ``arm`` is not a SoftArm,
            or ``axes``, ``segments``, ``progress`` are bad.
        ShapeError: the plant and the arm have different numbers of segments.
        ParameterError: ``dt``, ``duration`` or ``window`` not a finite number > 0 (or too
            short), ``confidence`` not in (0, 1), bad ``amplitudes`` or ``gain``, or the
            plant's base frame ``S_0`` differs from ``arm.base``.
        DivergenceError: a segment bent beyond :data:`MAX_BEND` (amplitudes too large), or
            the plant diverged.
    """
    start = _time.perf_counter()
    n = _check_plant(plant, arm)
    dt, steps, w = _timing(dt, duration, window)
    confidence = _check_options(confidence, segments)
    ax = parse_axes(axes)
    amps = amplitudes_for(amplitudes, arm)
    fixed = None if gain is None else per_segment(gain, n, "gain", positive=True)
    plan = schedule(amps, ax, segments, n)
    runs = 2 if refinable(plant) else 1
    m = len(plan[0])
    bar = Progress(progress, len(plan) * (_work_per_experiment(m, steps) + (runs - 1)
                                          * _work_per_experiment(m, steps, checks=False)))
    made: list[_Rows] = []

    def experiments() -> _Rows:
        # of two runs the first is the coarse one (run_refined), whose fit alone is used
        rows = _Rows(arm, steps, w, dt, checks=len(made) + 1 == runs)
        made.append(rows)
        for levels in plan:
            rows.add(*run_staircase(plant, arm, levels, steps, dt, bar), bar)
        return rows

    try:
        rows, coarse = run_refined(plant, experiments)
    finally:
        bar.close()
    report = _report(rows, fixed, confidence, coarse)
    report = dataclasses.replace(
        report, n_samples=len(plan) * (len(plan[0]) * steps + 1), n_experiments=len(plan),
        amplitudes=amps, axes=ax, segments=segments, duration=steps * dt, dt=dt,
        window=w * dt, simulated_time=len(plan) * len(plan[0]) * steps * dt,
        wall_time=_time.perf_counter() - start)
    out = arm.replace(stiffness=np.maximum(report.k, 0.0), damping=np.maximum(report.beta, 0.0))
    return IdentificationResult(out, report)


def _work_per_experiment(n_levels: int, steps: int, checks: bool = True) -> int:
    """Units of progress (plant steps and model evaluations) of one experiment of
    ``n_levels`` levels of ``steps`` steps (:class:`_Rows`, ``checks`` as there): the
    plant's steps, ``_model``'s, the bias forces at ``dt`` and (an even ``steps``, with the
    checks) at ``2 dt``."""
    n = n_levels * steps + 1
    return (n - 1) + n // 2 + n + (n + 1) // 2 * (checks and steps % 2 == 0)


class _Rows:
    """The equations of every experiment: integrated at ``dt`` (the fit) and, with
    ``checks``, at ``2 dt`` (the discretization estimate) and pointwise at the level ends
    (the check); without (a coarse run, whose fit alone is used) only the former."""

    def __init__(self, arm: SoftArm, steps: int, w: int, dt: float, checks: bool = True
                 ) -> None:
        self.fit_arm = arm.replace(coordinates="theta_xy", stiffness=0.0, damping=0.0)
        self.unit = self.fit_arm.replace(stiffness=1.0, damping=1.0)
        self.K1 = self.unit.stiffness_matrix()
        self.steps, self.w, self.dt, self.checks = steps, w, dt, checks
        self.even = steps % 2 == 0  # the 2 dt refit needs the switches on even samples
        self.full: list[tuple[np.ndarray, ...]] = []
        self.half: list[tuple[np.ndarray, ...]] = []
        self.ends: list[tuple[np.ndarray, ...]] = []

    def add(self, Q: np.ndarray, T: np.ndarray, bar: Progress) -> None:
        """The rows of one recorded staircase: ``Q`` (N, 2n) in theta_xy, ``T`` (N-1, 2n)."""
        fa, steps, dt = self.fit_arm, self.steps, self.dt
        m = _model(fa, self.unit, Q, bar)
        Qd = _derivative(Q, dt, steps)
        t = _terms(Q, T, Qd, _bias_forces(fa, Q, Qd, bar), m, self.K1)
        self.full.append(_integrated_rows(t, self.w, dt))
        if not self.checks:
            return
        self.ends.append(_level_end_rows(fa, self.unit, t, steps, self.w, dt))
        if self.even:
            Q2, m2 = Q[::2], _Model(B=m.B[::2], A=m.A[::2], D1=m.D1[::2])
            Qd2 = _derivative(Q2, 2 * dt, steps // 2)
            t2 = _terms(Q2, T[::2], Qd2, _bias_forces(fa, Q2, Qd2, bar), m2, self.K1)
            self.half.append(_integrated_rows(t2, self.w // 2, 2 * dt))


def _report(rows: _Rows, fixed: np.ndarray | None, confidence: float,
            coarse: _Rows | None = None) -> IdentificationReport:
    """Least squares, intervals and residuals of the collected rows, with a simulated
    plant's integration error from the ``coarse`` run's rows when given (experiment facts
    are filled in by the caller)."""
    from scipy import stats

    full, ends = rows.full, rows.ends
    x, cov, res = _fit(full, fixed)
    disc, plant = bias_bounds(x, _fit(rows.half, fixed)[0] if rows.even else None,
                              None if coarse is None else _fit(coarse.full, fixed)[0])
    if fixed is not None:
        disc[:, 2] = plant[:, 2] = 0.0
    k, beta, alpha = x.T
    Pa = np.concatenate([r[3] for r in full])
    sy, sk, sb, sa = (np.concatenate([r[j] for r in ends]) for j in range(4))
    act_int, res_end, act_end = [], [], []
    for i in range(k.size):
        s = slice(2 * i, 2 * i + 2)
        act_int.append(alpha[i] * Pa[:, s].ravel())
        act = alpha[i] * sa[:, s].ravel()
        res_end.append(k[i] * sk[:, s].ravel() + beta[i] * sb[:, s].ravel() + act
                       - sy[:, s].ravel())
        act_end.append(act)
    se = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0))
    n_par = 3 if fixed is None else 2
    tq = float(stats.t.ppf(0.5 + confidence / 2, max(1, res[0].size - n_par)))
    half = tq * se + disc + plant
    ci = np.stack([x - half, x + half], axis=2)  # (n, 3, 2)
    return IdentificationReport(
        k=k.copy(), beta=beta.copy(), alpha=alpha.copy(),
        k_se=se[:, 0], beta_se=se[:, 1], alpha_se=se[:, 2],
        k_disc=disc[:, 0], beta_disc=disc[:, 1], alpha_disc=disc[:, 2],
        k_plant=plant[:, 0], beta_plant=plant[:, 1], alpha_plant=plant[:, 2],
        confidence=confidence, k_ci=ci[:, 0], beta_ci=ci[:, 1], alpha_ci=ci[:, 2],
        covariance=cov,
        fits=(equation_set("integrated", "N m s", res, act_int),
              equation_set("level ends", "N m", res_end, act_end)),
        gain_fixed=fixed is not None)
