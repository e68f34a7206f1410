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
(MODEL.md: R^2 = 0.45 that way on the discretized arm). Multiply (16') by a weight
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
rows' errors correlated). The time discretization of the fit (differences, trapezoid rule) is
estimated Richardson-style by refitting on every other sample (``2 dt``, second order: the
error at ``dt`` is about a third of the change) and added to the confidence half-width.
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

import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..control.estimation import estimate_configuration
from ..errors import DivergenceError, InputError, ParameterError, ShapeError
from ..model.arm import SoftArm
from ..sim.plant import Plant
from ..validation import per_segment

__all__ = ["AXES", "EquationSetFit", "IdentificationReport", "identify_from_steps"]

#: Default step amplitudes, as multiples of each segment's gravity moment ``mu_i |g| L_i``
#: [N m] (0.16 N m for the Sec. VII arm, 0.61 N m for Sec. VI's): for both arms (``k`` about
#: 3-4 ``mu |g| L``) they bend the actuated segment by about 0.1-0.5 rad hanging, more upright.
DEFAULT_AMPLITUDE_FACTORS = (0.5, 1.0, 1.5)

#: Directions of the moment in ``S_{i-1}``'s x-y plane, by name (unit vectors).
AXES: dict[str, tuple[float, float]] = {
    "x": (1.0, 0.0), "y": (0.0, 1.0), "-x": (-1.0, 0.0), "-y": (0.0, -1.0),
    "xy": (math.sqrt(0.5), math.sqrt(0.5)), "-xy": (-math.sqrt(0.5), -math.sqrt(0.5))}

#: Neighbouring windows whose correlation the covariance accounts for (they overlap by half).
NEWEY_WEST_LAGS = 2

#: A segment bent beyond this [rad] stops the run: the estimator (eqs. 19-20) is exact only
#: below pi, where the rotation's logarithm wraps.
MAX_BEND = 0.9 * math.pi


@dataclass(frozen=True)
class EquationSetFit:
    """How well one set of equations is met by the identified parameters, per segment.

    Attributes:
        name: ``"integrated"`` (the fit) or ``"level ends"`` (the pointwise check).
        unit: unit of a row: ``"N m s"`` (weighted integral over a window) or ``"N m"``.
        rms: ``(n,)`` root mean square of the residual rows.
        r2: ``(n,)`` ``1 - sum(residual^2) / sum((alpha A tau_cmd)^2)`` over the rows: the
            share of the applied (generalised) moment the model accounts for.
        n_rows: rows per segment (two per window, or per level end).
    """

    name: str
    unit: str
    rms: np.ndarray
    r2: np.ndarray
    n_rows: int


@dataclass(frozen=True)
class IdentificationReport:
    """What :func:`identify_from_steps` found (attached to its result as ``identification``).

    Attributes:
        k, beta, alpha: ``(n,)`` stiffness [N m/rad], damping [N m s/rad], gain [1].
        k_se, beta_se, alpha_se: ``(n,)`` standard errors (Newey-West covariance of the
            least squares; 0 for a fixed gain).
        k_disc, beta_disc, alpha_disc: ``(n,)`` estimated time-discretization errors of the
            fit (a third of the change when refitted at ``2 dt``).
        confidence: level of the intervals.
        k_ci, beta_ci, alpha_ci: ``(n, 2)`` intervals ``x -+ (t se + disc)``, ``t`` Student's
            quantile on the residual degrees of freedom.
        covariance: ``(n, 3, 3)`` covariance of ``(k_i, beta_i, alpha_i)``.
        fits: the equation sets (``integrated``: the fit; ``level ends``: the check).
        gain_fixed: the gain was given, not fitted.
        n_samples: frames recorded over all experiments.
        n_experiments: step experiments run (one ``reset`` each).
        amplitudes: ``(n, m)`` step moments used per segment [N m].
        axes: directions of the moments, unit ``(x, y)`` in ``S_{i-1}``.
        segments: ``"each"`` or ``"all"`` (see :func:`identify_from_steps`).
        duration, dt, window: level duration, sampling period, window length [s].
        simulated_time, wall_time: plant time stepped and time taken [s].
    """

    k: np.ndarray
    beta: np.ndarray
    alpha: np.ndarray
    k_se: np.ndarray
    beta_se: np.ndarray
    alpha_se: np.ndarray
    k_disc: np.ndarray
    beta_disc: np.ndarray
    alpha_disc: np.ndarray
    confidence: float
    k_ci: np.ndarray
    beta_ci: np.ndarray
    alpha_ci: np.ndarray
    covariance: np.ndarray = field(repr=False)
    fits: tuple[EquationSetFit, ...] = ()
    gain_fixed: bool = False
    n_samples: int = 0
    n_experiments: int = 0
    amplitudes: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    axes: tuple[tuple[float, float], ...] = ()
    segments: str = "each"
    duration: float = 0.0
    dt: float = 0.0
    window: float = 0.0
    simulated_time: float = 0.0
    wall_time: float = 0.0

    def fit(self, name: str) -> EquationSetFit:
        """The equation set called ``name`` (``"integrated"`` or ``"level ends"``)."""
        for f in self.fits:
            if f.name == name:
                return f
        raise KeyError(f"no equation set {name!r}; have {[f.name for f in self.fits]}")

    def __str__(self) -> str:
        pm = f"+-{100 * self.confidence:g}%"
        head = (f"{'seg':>3} | {'k [N m/rad]':>11} {pm:>9} | {'beta [N m s/rad]':>16} "
                f"{pm:>9} | {'alpha':>7} {pm:>9}")
        lines = ["PCC identification from step responses (Sec. VII.B.1)", head,
                 "-" * len(head)]

        def half(ci: np.ndarray) -> np.ndarray:
            return 0.5 * (ci[:, 1] - ci[:, 0])

        hk, hb, ha = half(self.k_ci), half(self.beta_ci), half(self.alpha_ci)
        for i in range(self.k.size):
            a = f"{'(fixed)':>9}" if self.gain_fixed else f"{ha[i]:>9.2g}"
            lines.append(f"{i + 1:>3} | {self.k[i]:>11.4g} {hk[i]:>9.2g} | {self.beta[i]:>16.4g}"
                         f" {hb[i]:>9.2g} | {self.alpha[i]:>7.4g} {a}")
        lines.append("")
        for f in self.fits:
            rms = ", ".join(f"{x:.2g}" for x in f.rms)
            r2 = ", ".join(f"{x:.4f}" for x in f.r2)
            lines.append(f"{f.name + ' equations':>21}: {f.n_rows} rows/segment, "
                         f"RMS residual [{f.unit}] {rms}; R^2 {r2}")
        who = "one segment at a time" if self.segments == "each" else "all segments at once"
        lines.append(f"{self.n_experiments} experiments ({who}, {self.amplitudes.shape[1]} "
                     f"levels + release, {self.duration:g} s each), "
                     f"{self.n_samples} samples at dt = {self.dt:g} s, windows of "
                     f"{self.window:g} s; {self.simulated_time:.1f} s simulated in "
                     f"{self.wall_time:.1f} s")
        return "\n".join(lines)


# ----------------------------------------------------------------------------- inputs
def _positive(value: object, name: str) -> float:
    """``value`` as a finite float > 0, or a :class:`ParameterError` naming ``name``."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be a number > 0, got {value!r}") from exc
    if not (math.isfinite(x) and x > 0):
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    return x


def _axes(axes: object) -> tuple[tuple[float, float], ...]:
    """Unit ``(x, y)`` directions from names of :data:`AXES` or pairs."""
    if isinstance(axes, str):
        axes = (axes,)
    try:
        items = list(axes)  # type: ignore[call-overload]
    except TypeError as exc:
        raise InputError(f"axes must be a sequence of {sorted(AXES)} or (x, y) pairs, "
                         f"got {axes!r}") from exc
    out = []
    for a in items:
        if isinstance(a, str):
            if a not in AXES:
                raise InputError(f"axes: unknown axis {a!r}; known: {sorted(AXES)}")
            out.append(AXES[a])
            continue
        try:
            v = np.asarray(a, dtype=float)
        except (TypeError, ValueError):
            v = np.zeros(0)
        if v.shape != (2,) or not np.all(np.isfinite(v)) or not np.hypot(*v) > 0:
            raise InputError(f"axes: each axis must be a name in {sorted(AXES)} or a nonzero "
                             f"(x, y) pair, got {a!r}")
        v = v / np.hypot(*v)
        out.append((float(v[0]), float(v[1])))
    if not out:
        raise InputError("axes must name at least one direction")
    return tuple(out)


def _amplitudes(amplitudes: object, arm: SoftArm) -> np.ndarray:
    """``(n, m)`` step moments [N m] per segment."""
    n = arm.n_segments
    if amplitudes is None:
        g = float(np.linalg.norm(arm.gravity_vector))
        if g > 0:
            scale = arm.masses * g * arm.lengths
        elif np.all(arm.stiffnesses > 0):
            scale = arm.stiffnesses / 3.0  # k ~ 3 mu g L on both of the paper's arms
        else:
            raise ParameterError("amplitudes must be given: the arm has neither gravity nor "
                                 "stiffness to scale the default steps by")
        return np.outer(scale, DEFAULT_AMPLITUDE_FACTORS)
    try:
        a = np.asarray(amplitudes, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"amplitudes must be moments [N m], got {amplitudes!r}") from exc
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim != 1 or a.size == 0:
        raise ShapeError(f"amplitudes must be a non-empty sequence of moments [N m], "
                         f"got shape {a.shape}")
    if not np.all(np.isfinite(a)) or not np.any(a != 0):
        raise ParameterError(f"amplitudes must be finite and not all zero, got {a.tolist()}")
    return np.tile(a, (n, 1))


class _Progress:
    """Report work done to a callable ``f(done, total)``, a tqdm-like bar, or nothing."""

    def __init__(self, progress: object, total: int) -> None:
        self.total, self.done = total, 0
        self._bar: object | None = None
        self._fn: Callable[[int, int], object] | None = None
        self._own = False
        if progress is True:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc="identification", unit="step",
                             mininterval=0.5, leave=False)
            self._own = True
        elif progress is None or progress is False:
            pass
        elif hasattr(progress, "update"):
            self._bar = progress
            if getattr(progress, "total", 0) is None:
                progress.total = total  # type: ignore[attr-defined]
        elif callable(progress):
            self._fn = progress
        else:
            raise InputError(f"progress must be None, True, a callable f(done, total) or a "
                             f"tqdm bar, got {progress!r}")

    def add(self, k: int) -> None:
        if k <= 0:
            return
        self.done += k
        if self._bar is not None:
            self._bar.update(k)  # type: ignore[attr-defined]
        elif self._fn is not None:
            self._fn(self.done, self.total)

    def close(self) -> None:
        if self._own:
            self._bar.close()  # type: ignore[union-attr]


# ----------------------------------------------------------------------------- experiments
def _schedule(amps: np.ndarray, axes: Sequence[tuple[float, float]], segments: str,
              n: int) -> list[list[np.ndarray]]:
    """Experiments, each a staircase of held moments ``a_1, .., a_m, 0`` (one reset each)."""
    groups = [[i] for i in range(n)] if segments == "each" else [list(range(n))]
    out = []
    for group in groups:
        for ax in axes:
            levels = []
            for j in range(amps.shape[1]):
                tau = np.zeros(2 * n)
                for i in group:
                    tau[2 * i: 2 * i + 2] = amps[i, j] * np.asarray(ax)
                levels.append(tau)
            levels.append(np.zeros(2 * n))
            out.append(levels)
    return out


def _run(plant: Plant, arm: SoftArm, levels: list[np.ndarray], steps: int, dt: float,
         bar: _Progress) -> tuple[np.ndarray, np.ndarray]:
    """Reset, hold each level for ``steps`` steps: ``q`` at every sample ``(N, 2n)`` (in
    ``theta_xy``) and the moment held over every interval ``(N - 1, 2n)``."""
    plant.reset()
    frames = plant.frames()
    arm.check_base(frames[0], "the plant")
    n = arm.n_segments
    Q = np.empty((len(levels) * steps + 1, 2 * n))
    Q[0] = estimate_configuration(frames, "theta_xy")
    k = 1
    for tau in levels:
        plant.apply(tau.copy())
        for _ in range(steps):
            plant.step(dt)
            Q[k] = estimate_configuration(plant.frames(), "theta_xy")
            k += 1
        bend = np.hypot(Q[k - steps: k, 0::2], Q[k - steps: k, 1::2]).max()
        if not bend < MAX_BEND:
            raise DivergenceError(
                f"a segment bent by {bend:.2f} rad (> {MAX_BEND:.2f}) under the moments "
                f"{np.round(tau, 4).tolist()} N m: the estimate is no longer unique; "
                "give smaller amplitudes")
        bar.add(steps)
    T = np.repeat(np.asarray(levels), steps, axis=0)
    return Q, T


# ----------------------------------------------------------------------------- model terms
def _derivative(X: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """Second-order differences of ``X`` within each level of ``steps`` intervals.

    ``qdd`` jumps where the moment switches: a central difference across a switch would be
    off by ``dt/4`` times the jump (first order, and aligned with the moment: it would bias
    alpha), so each level is differenced on its own, one-sided at its ends.
    """
    out = np.empty_like(X)
    for a in range(0, X.shape[0] - 1, steps):
        b = min(a + steps, X.shape[0] - 1)
        out[a: b + 1] = np.gradient(X[a: b + 1], dt, axis=0, edge_order=2)
    return out


@dataclass
class _Model:
    """``B``, ``A`` and the unit damping ``D1`` at every sample of one experiment."""

    B: np.ndarray  # (N, 2n, 2n)
    A: np.ndarray  # (N, 2n, 2n)
    D1: np.ndarray  # (N, 2n, 2n)


def _bias_forces(fit_arm: SoftArm, Q: np.ndarray, Qd: np.ndarray, bar: _Progress) -> np.ndarray:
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


def _model(fit_arm: SoftArm, unit: SoftArm, Q: np.ndarray, bar: _Progress) -> _Model:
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


def _lstsq(Phi: np.ndarray, y: np.ndarray, rows_per_window: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solution, covariance and residual of ``Phi x ~ y`` (columns scaled for conditioning).

    The covariance is Newey-West's (Bartlett weights over :data:`NEWEY_WEST_LAGS`
    neighbouring windows): the windows overlap, so neighbouring rows' errors are correlated
    and the textbook ``s^2 (Phi^T Phi)^-1`` would be too optimistic.
    """
    scale = np.linalg.norm(Phi, axis=0)
    scale[scale == 0] = 1.0
    Xs = Phi / scale
    x, *_ = np.linalg.lstsq(Xs, y, rcond=None)
    r = y - Xs @ x
    p = Phi.shape[1]
    score = (Xs * r[:, None]).reshape(-1, rows_per_window, p).sum(axis=1)
    S = score.T @ score
    for lag in range(1, NEWEY_WEST_LAGS + 1):
        G = score[lag:].T @ score[:-lag]
        S += (1.0 - lag / (NEWEY_WEST_LAGS + 1)) * (G + G.T)
    Minv = np.linalg.pinv(Xs.T @ Xs)
    cov = Minv @ S @ Minv * (y.size / max(1, y.size - p))
    return x / scale, cov / np.outer(scale, scale), r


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
            x[i], cov[i], r = _lstsq(Phi, yi, 2)
        else:
            x2, cov[i, :2, :2], r = _lstsq(Phi[:, :2], yi - Phi[:, 2] * fixed[i], 2)
            x[i] = (x2[0], x2[1], fixed[i])
        res.append(r)
    return x, cov, res


def _r2(residual: np.ndarray, actuation: np.ndarray) -> float:
    den = float(actuation @ actuation)
    return 1.0 - float(residual @ residual) / den if den > 0 else float("nan")


def _equation_set(name: str, unit: str, res: Sequence[np.ndarray],
                  act: Sequence[np.ndarray]) -> EquationSetFit:
    return EquationSetFit(
        name=name, unit=unit, rms=np.array([math.sqrt(float(np.mean(r * r))) for r in res]),
        r2=np.array([_r2(r, a) for r, a in zip(res, act)]), n_rows=int(res[0].size))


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
) -> SoftArm:
    """Identify ``k_i``, ``beta_i`` and the gain ``alpha_i`` from moment steps on ``plant``.

    For every group of segments (each segment alone, or all at once) and every axis, the plant
    is reset and held at the moments ``a_1, ..., a_m`` and then 0, ``duration`` seconds each (a
    staircase: steps up, then the release), and sampled every ``dt`` through
    ``plant.frames()`` and the estimator. (16') of the module docstring, weighted and
    integrated over half-overlapping windows of ``window`` seconds, is solved per segment by
    linear least squares for ``(k_i, beta_i, alpha_i)``.

    Cost: ``n_groups * len(axes) * (len(amplitudes) + 1) * duration`` seconds of plant time
    (16 s for the Sec. VI arm with the defaults), plus about 0.2 ms of model evaluation per
    sample: 2.5-6 s of wall time in all on the discretized arm.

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
        ``arm.replace(stiffness=k, damping=beta)`` (in the arm's own coordinates; negative
        estimates clipped to 0), with the :class:`IdentificationReport` as its attribute
        ``identification`` (``print`` it for a table).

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
    from scipy import stats

    start = _time.perf_counter()
    if not isinstance(arm, SoftArm):
        raise InputError(f"arm must be a SoftArm, got {type(arm).__name__}")
    if not isinstance(plant, Plant):
        raise InputError("plant must meet the Plant protocol (reset, frames, apply, step, "
                         f"n_segments, time), got {type(plant).__name__}")
    n = arm.n_segments
    if plant.n_segments != n:
        raise ShapeError(f"plant has {plant.n_segments} segments but arm has {n}: "
                         "identify with an arm of the plant's segment count")
    dt = _positive(dt, "dt")
    duration = _positive(duration, "duration")
    window = _positive(window, "window")
    steps = int(round(duration / dt))
    if steps < 4:
        raise ParameterError(f"duration must hold at least 4 steps of dt = {dt:g} s, "
                             f"got {duration:g} s")
    w = 4 * int(round(window / (4 * dt)))  # windows hop by w/2; the 2 dt refit needs w/4
    if w < 4:
        raise ParameterError(f"window must span at least 4 samples of dt = {dt:g} s, "
                             f"got {window:g} s")
    confidence = float(confidence)
    if not 0 < confidence < 1:
        raise ParameterError(f"confidence must be in (0, 1), got {confidence}")
    if segments not in ("each", "all"):
        raise InputError(f"segments must be 'each' or 'all', got {segments!r}")
    ax = _axes(axes)
    amps = _amplitudes(amplitudes, arm)
    fixed = None if gain is None else per_segment(gain, n, "gain", positive=True)

    fit_arm = arm.replace(coordinates="theta_xy", stiffness=0.0, damping=0.0)
    unit = fit_arm.replace(stiffness=1.0, damping=1.0)
    K1 = unit.stiffness_matrix()
    plan = _schedule(amps, ax, segments, n)
    n_samples = len(plan[0]) * steps + 1
    even = steps % 2 == 0  # the 2 dt refit needs the switches on even samples
    per_run = (n_samples - 1) + n_samples // 2 + n_samples + (n_samples + 1) // 2 * even
    bar = _Progress(progress, len(plan) * per_run)
    full, half, ends = [], [], []
    try:
        for levels in plan:
            Q, T = _run(plant, arm, levels, steps, dt, bar)
            m = _model(fit_arm, unit, Q, bar)
            Qd = _derivative(Q, dt, steps)
            t = _terms(Q, T, Qd, _bias_forces(fit_arm, Q, Qd, bar), m, K1)
            full.append(_integrated_rows(t, w, dt))
            ends.append(_level_end_rows(fit_arm, unit, t, steps, w, dt))
            if even:
                Q2, m2 = Q[::2], _Model(B=m.B[::2], A=m.A[::2], D1=m.D1[::2])
                Qd2 = _derivative(Q2, 2 * dt, steps // 2)
                t2 = _terms(Q2, T[::2], Qd2, _bias_forces(fit_arm, Q2, Qd2, bar), m2, K1)
                half.append(_integrated_rows(t2, w // 2, 2 * dt))
    finally:
        bar.close()

    x, cov, res = _fit(full, fixed)
    disc = np.abs(_fit(half, fixed)[0] - x) / 3.0 if even else np.zeros_like(x)
    if fixed is not None:
        disc[:, 2] = 0.0
    k, beta, alpha = x.T
    Pa = np.concatenate([r[3] for r in full])
    sy, sk, sb, sa = (np.concatenate([r[j] for r in ends]) for j in range(4))
    act_int, res_end, act_end = [], [], []
    for i in range(n):
        s = slice(2 * i, 2 * i + 2)
        act_int.append(alpha[i] * Pa[:, s].ravel())
        act = alpha[i] * sa[:, s].ravel()
        res_end.append(k[i] * sk[:, s].ravel() + beta[i] * sb[:, s].ravel() + act
                       - sy[:, s].ravel())
        act_end.append(act)

    se = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0))
    n_par = 3 if fixed is None else 2
    tq = float(stats.t.ppf(0.5 + confidence / 2, max(1, res[0].size - n_par)))
    ci = np.stack([x - (tq * se + disc), x + (tq * se + disc)], axis=2)  # (n, 3, 2)
    report = IdentificationReport(
        k=k.copy(), beta=beta.copy(), alpha=alpha.copy(),
        k_se=se[:, 0], beta_se=se[:, 1], alpha_se=se[:, 2],
        k_disc=disc[:, 0], beta_disc=disc[:, 1], alpha_disc=disc[:, 2],
        confidence=confidence, k_ci=ci[:, 0], beta_ci=ci[:, 1], alpha_ci=ci[:, 2],
        covariance=cov,
        fits=(_equation_set("integrated", "N m s", res, act_int),
              _equation_set("level ends", "N m", res_end, act_end)),
        gain_fixed=fixed is not None, n_samples=len(plan) * n_samples,
        n_experiments=len(plan), amplitudes=amps, axes=ax, segments=segments,
        duration=steps * dt, dt=dt, window=w * dt,
        simulated_time=len(plan) * (n_samples - 1) * dt,
        wall_time=_time.perf_counter() - start)
    out = arm.replace(stiffness=np.maximum(k, 0.0), damping=np.maximum(beta, 0.0))
    out.identification = report  # type: ignore[attr-defined]
    return out
