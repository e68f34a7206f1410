"""Stiffness, damping, tendon gains and input delay of a tendon arm from any recording.

Model (``theta_xy``, :mod:`pcc_pin.model.tendons`): motor ``j`` pulls an antagonistic pair
anchored at the end of segment ``a_j``, its ``+`` tendon at angle ``gamma_j`` and radius
``r``, so ``W_j q = -r d_j . sum_{i <= a_j} q_i`` with ``d_j = (cos gamma_j, sin gamma_j)``.
With both tendons taut the pair's tension difference is ``g_j u_j(t - T) + c W_j q``
(``g_j = 2 k_t rho_j`` [N/rad], ``c = 2 k_t`` [N/m]: the pretension cancels), and

    B qdd + C qd + G = -k_i q_i - beta_i qd_i + sum_j r d_j (g_j u_j(t - T) - c r d_j . S_j q)

on segment ``i``'s rows (``S_j q = sum_{i <= a_j} q_i``), linear in ``(k, beta, g, c)``.

Method (equation error with the filtered state).

1. ``q`` from the bodies' positions (:func:`~.recording_io.chord_configurations`);
   ``q, qd, qdd`` from a Savitzky-Golay filter (quintic, window :data:`FILTER_SECONDS`,
   at least 7 samples): the derivatives of the local polynomial, not differences of samples.
   The inputs are held between samples (row ``k`` from ``t_k`` to ``t_k+1``), so around
   ``t_k`` the mean of rows ``k-1`` and ``k`` acts; that mean gets the same filter (a light
   arm's velocity follows its input within a sample: filtering one side only biases the fit).
2. ``B qdd + C qd + G`` by one RNEA per sample (the template's lengths and masses: the
   masses fix the scale of everything else, since scaling masses, stiffness, damping and gains
   together leaves the motion unchanged).
3. At every whole-sample delay ``T = d dt``, ``d = 0 .. max_delay``, the motors' angles
   (not assumed: a disk's tendons may sit at any angle relative to the base frame) by
   alternation: each motor's ``r g_j d_j`` as a free 2-vector, with the tendon-stiffness
   term of the current angles and ``c`` taken out of the equation (none at first), gives the
   angles ``gamma_j``; at those angles, ``(k, beta, g, c)`` by linear least squares gives
   ``c``; :data:`RANK_ALTERNATIONS` times. This ranks the delays.
4. At the best-ranked delay and its two neighbours, everything at once (``k, beta, g, c``
   and the angles) by Levenberg-Marquardt (``scipy.optimize.least_squares``) on the same
   equation error, with its closed-form Jacobian (the angles enter through ``d_j``), started
   from step 3; the delay of the least cost is kept; with
   the covariance ``s^2 (X^T X)^-1`` widened by ``sqrt(w)`` for the filter's ``w``-sample
   correlation of neighbouring rows (a Bartlett-style effective sample size), and confidence
   intervals from the normal quantile. A fitted ``c <= 0`` (a recording that does not tell
   the tendons' stiffness from the segments') refits without it; negative ``k`` or ``beta``
   are clipped to 0 in ``TendonFit.arm`` (the table shows it).
5. The fit is judged (:attr:`TendonFit.problems`): a stiffness or damping that is not
   positive beyond its confidence half-width, no tendon stiffness, or an equation residual
   above :data:`MAX_RESIDUAL` of ``|y|`` (the model does not describe the recording; the
   message gives the inertial share of ``y``, ``B qdd + C qd``, whose ``qdd`` comes from
   positions differentiated twice). With any, :func:`identify_from_recording` raises
   :class:`~pcc_pin.errors.IdentificationError` listing them (``allow_nonphysical=True``
   returns the fit instead), and :func:`predict` refuses an undamped fit.

The check is an output error: the identified arm (:class:`~pcc_pin.sim.tendon_plant.
TendonPlant`) simulated from the recorded inputs alone, started at the first estimated state,
compared with the measured bodies per body [mm] (:func:`predict`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import savgol_filter
from scipy.stats import norm

from ..errors import IdentificationError, InputError, ParameterError
from ..model.arm import SoftArm
from ..model.tendons import TendonLayout, Transmission
from ..sim.tendon_plant import TENSION_STEP, TendonPlant
from .recording_io import Recording, RestCalibration, chord_configurations

__all__ = ["TendonFit", "identify_from_recording", "predict", "rms_per_body"]

#: Savitzky-Golay window [s] (at least 7 samples) and degree. The filter's own error grows
#: with the window against the motion, and falls with the degree: the relative equation
#: residual on a simulated trunk-like arm (exact data, 10 ms samples) is 0.8 % / 3.8 % at 7 /
#: 15 samples with cubics, 0.12 % at 9-15 samples with quintics (the floor: the plant's own
#: steps), while noise calls for a longer window: pass ``window`` [samples] for noisy data.
FILTER_SECONDS, FILTER_DEGREE = 0.11, 5

#: Pretension [N] per unit of the largest fitted tension difference given to the simulated
#: pairs, so that both tendons of a pair stay taut as the fit assumes.
TAUT_MARGIN = 10.0

#: When the fit finds no tendon stiffness, the simulated pairs get ``c`` this small relative
#: to ``max g / r`` [N/m]: a tension source in effect (``rho = g/c`` large).
NO_TENDON_STIFFNESS = 1e-6

#: The largest relative equation residual ``|X p - y| / |y|`` of a fit that describes its
#: recording (simulated arms recorded at 100 Hz: ~1e-3; the ASL trunk: 0.3 to 0.8).
MAX_RESIDUAL = 0.1

#: Alternations between the motors' angles and the full linear fit that rank the delays (and
#: start the joint fit at the chosen one).
RANK_ALTERNATIONS = 4


@dataclass(frozen=True)
class TendonFit:
    """An identified tendon arm.

    Attributes:
        arm: the template with the identified stiffness ``k_i`` [N m/rad] and damping
            ``beta_i`` [N m s/rad], in ``theta_xy``, ``base`` from the calibration.
        transmission: the motors (``k_t = c/2``, ``rho_j = g_j / c``, taut pretension).
        gains: ``g_j = 2 k_t rho_j`` [N/rad]; tendon_stiffness: ``c = 2 k_t`` [N/m];
        angles_deg: each motor's ``+`` tendon angle ``gamma_j`` in ``S_{i-1}`` [deg];
        delay: the input delay in samples; dt: the sampling period [s];
        confidence: ``{name: half-width}`` of the ``level`` confidence intervals;
        offsets: the bodies' offsets in ``S_i`` [m] (the calibration's);
        residual_by_delay: pass 1's relative residual at each delay tried;
        residual: the joint fit's relative equation residual ``|X p - y| / |y|``;
        inertial_share: ``|B qdd + C qd| / |y|`` over the rows fitted;
        problems: why the parameters are not physical (empty: none; step 5).
    """

    arm: SoftArm
    transmission: Transmission
    gains: np.ndarray
    tendon_stiffness: float
    angles_deg: np.ndarray
    delay: int
    dt: float
    confidence: dict[str, np.ndarray]
    level: float
    offsets: np.ndarray
    residual_by_delay: np.ndarray
    residual: float = 0.0
    inertial_share: float = 0.0
    problems: tuple[str, ...] = ()

    def table(self) -> str:
        """The parameters with their confidence half-widths, one per line."""
        a = self.arm
        lines = [f"delay: {self.delay} samples ({self.delay * self.dt * 1e3:.0f} ms)"]
        ci = self.confidence
        for i in range(a.n_segments):
            lines.append(f"segment {i + 1}: k = {a.stiffnesses[i]:.4g} +- {ci['k'][i]:.2g} "
                         f"N m/rad, beta = {a.dampings[i]:.4g} +- {ci['beta'][i]:.2g} "
                         f"N m s/rad")
        for j, g in enumerate(self.gains):
            lines.append(f"motor {j + 1}: g = {g:.4g} +- {ci['g'][j]:.2g} N/rad, "
                         f"angle {self.angles_deg[j]:.1f} deg")
        lines.append(f"tendon pair stiffness c = 2 k_t = {self.tendon_stiffness:.4g} +- "
                     f"{float(ci['c'][0]):.2g} N/m")
        lines.append(f"equation residual {100 * self.residual:.1f} % of |y| (inertial share "
                     f"of y {100 * self.inertial_share:.0f} %)")
        lines += [f"NOT PHYSICAL: {p}" for p in self.problems]
        return "\n".join(lines)


def _pairs_of(layout: TendonLayout, pairs: list[tuple[int, int | None]]) -> tuple:
    """Per motor: anchor, radius, ``+`` tendon angle [rad]."""
    plus = [p[0] for p in pairs]
    return (layout.anchors[plus], layout.radii[plus, 0],
            np.deg2rad(layout.angles_deg[plus, 0]))


def _least_squares(X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``argmin |X p - y|`` by the normal equations of the column-equilibrated ``X`` (a
    Cholesky solve of a small matrix: an SVD of the tall ``X`` costs ~100 times more, and
    the equilibrated columns keep the squared condition number to a few 1e6 here)."""
    norms = np.linalg.norm(X, axis=0)
    norms[norms == 0] = 1.0
    Xs = X / norms
    sol = np.linalg.solve(Xs.T @ Xs, Xs.T @ y)
    return sol / (norms if sol.ndim == 1 else norms[:, None])


def _filtered(Q: np.ndarray, dt: float, window: int) -> tuple[np.ndarray, ...]:
    return tuple(savgol_filter(Q, window, FILTER_DEGREE, deriv=k, delta=dt, axis=0)
                 for k in range(3))


def identify_from_recording(template: SoftArm, layout: TendonLayout,
                            pairs: list[tuple[int, int | None]], recording: Recording,
                            calibration: RestCalibration, *, max_delay: int = 10,
                            window: int | None = None, level: float = 0.95,
                            allow_nonphysical: bool = False) -> TendonFit:
    """Fit ``k, beta, g, c`` and the delay (module docstring) to ``recording``.

    Args:
        template: lengths, masses, gravity (its stiffness and damping are not used).
        layout, pairs: the tendons and which motor pulls which (``(plus, minus)``); the
            layout's radii are used, its angles are fitted.
        recording: positions of the segment ends' bodies and the motor angles [rad].
        calibration: base frame and body offsets (:func:`~.recording_io.calibrate_rest`).
        max_delay: the longest input delay tried [samples].
        window: the Savitzky-Golay window [samples, odd, >= 7] (default
            :data:`FILTER_SECONDS` at the recording's rate, at least 7).
        level: confidence level of the intervals.
        allow_nonphysical: return a fit with :attr:`TendonFit.problems` instead of raising.

    Raises:
        IdentificationError: the parameters are not physical (module docstring, step 5):
            the message says why, ``exc.fit`` holds the fit.
        InputError: a recording too short for the filter, or inputs that do not match the
            motors; ParameterError: a bad ``max_delay`` or ``level``.
    """
    n, dt = template.n_segments, recording.dt
    m = len(pairs)
    if recording.inputs.shape[1] != m:
        raise InputError(f"the recording has {recording.inputs.shape[1]} inputs, the pairs "
                         f"name {m} motors")
    if not 0 <= int(max_delay) < recording.inputs.shape[0] // 4:
        raise ParameterError(f"max_delay must be in [0, N/4) samples, got {max_delay}")
    if not 0 < level < 1:
        raise ParameterError(f"level must be in (0, 1), got {level}")
    w = max(7, int(round(FILTER_SECONDS / dt)) | 1) if window is None else int(window)
    if w < FILTER_DEGREE + 2 or w % 2 == 0:
        raise ParameterError(f"window must be an odd number of samples >= "
                             f"{FILTER_DEGREE + 2}, got {window}")
    N = recording.positions.shape[0]
    if N < 4 * w + max_delay:
        raise InputError(f"the recording has {N} samples; the fit needs at least "
                         f"{4 * w + max_delay}")
    arm0 = template.replace(stiffness=0.0, damping=0.0, coordinates="theta_xy",
                            base=calibration.base)
    q, qd, qdd = _filtered(chord_configurations(recording.positions, calibration), dt, w)
    keep = np.arange(max(w, max_delay), N - w)  # the filter's edges are one-sided: dropped
    y = np.concatenate([arm0.inverse_dynamics(q[k], qd[k], qdd[k]) for k in keep])
    gravity = np.concatenate([arm0.gravity(q[k]) for k in keep])
    inertial = float(np.linalg.norm(y - gravity) / max(np.linalg.norm(y), 1e-300))
    anchors, radii, gamma0 = _pairs_of(layout, pairs)
    S = (np.arange(n)[None, :] <= anchors[:, None]).astype(float)  # (m, n) routed
    Qs, Qds = q[keep].reshape(-1, n, 2), qd[keep].reshape(-1, n, 2)
    K_cols = -np.einsum("kid,ij->kidj", Qs, np.eye(n)).reshape(-1, n)
    B_cols = -np.einsum("kid,ij->kidj", Qds, np.eye(n)).reshape(-1, n)

    # inputs are held over [t_k, t_k+1): around t_k they act on average as the mean of rows
    # k-1 and k; they get the state's filter, so that its smoothing cancels from the equation
    held = recording.inputs.copy()
    held[1:] = 0.5 * (held[1:] + held[:-1])
    held = savgol_filter(held, w, FILTER_DEGREE, axis=0)

    def motor_cols(d: int) -> np.ndarray:  # (rows, m, 2): r u_j e_x/e_y on routed segments
        u = held[keep - d]
        out = np.einsum("kj,ji,de->kidje", u * radii, S, np.eye(2))
        return out.reshape(len(keep) * 2 * n, 2 * m)

    scale = np.abs(y).max()

    def lsq(cols: list[np.ndarray], target: np.ndarray) -> tuple[np.ndarray, ...]:
        X = np.hstack(cols) / scale
        return (sol := _least_squares(X, target / scale)), X @ sol - target / scale, X

    def columns(mc: np.ndarray, gamma: np.ndarray) -> tuple[np.ndarray, ...]:
        """At the angles ``gamma``: the gains' columns (rows, m), c's column (rows,) and
        their derivatives in each gamma_j, (rows, m) each (closed form)."""
        dirs = np.column_stack([np.cos(gamma), np.sin(gamma)])  # d_j
        perp = np.column_stack([-np.sin(gamma), np.cos(gamma)])  # d d_j / d gamma_j
        mc4 = mc.reshape(-1, n, 2, m, 2)
        G = np.einsum("kidje,je->kidj", mc4, dirs).reshape(-1, m)
        dG = np.einsum("kidje,je->kidj", mc4, perp).reshape(-1, m)
        Sq = np.einsum("kie,ji->kje", Qs, S)  # S_j q (rows k, j, 2)
        proj, dproj = np.einsum("je,kje->kj", dirs, Sq), np.einsum("je,kje->kj", perp, Sq)
        w2 = -(radii ** 2)[None, :] * S.T  # (i, j): -r_j^2 on the segments j is routed in
        T = np.einsum("kj,jd,ij->kidj", proj, dirs, w2)  # each motor's share (k,i,d,j)
        dT = (np.einsum("kj,jd,ij->kidj", proj, perp, w2)
              + np.einsum("kj,jd,ij->kidj", dproj, dirs, w2))
        return G, T.sum(-1).reshape(-1), dG, dT.reshape(-1, m)

    def fit_at(d: int, alternations: int) -> tuple[np.ndarray, ...]:
        """Angles and the full fit at delay ``d``: free 2-vectors with the tendon-stiffness
        term of the current angles removed, alternated with the full fit at their angles."""
        mc = motor_cols(d)
        free = lsq([K_cols, B_cols, mc], y)[0]
        for _ in range(alternations):
            vec = free[2 * n:].reshape(m, 2)
            gamma = np.arctan2(vec[:, 1], vec[:, 0])
            G, c_col = columns(mc, gamma)[:2]
            full, resid, X = lsq([K_cols, B_cols, G, c_col[:, None]], y)
            free = lsq([K_cols, B_cols, mc], y - full[-1] * c_col)[0]
        return gamma, full, resid, mc

    # the angles and linear fit per delay, kept for the joint fit (not its large columns)
    ranked = [fit_at(d, RANK_ALTERNATIONS)[:3] for d in range(int(max_delay) + 1)]
    res = [float(np.linalg.norm(r[2]) * scale / max(np.linalg.norm(y), 1e-300))
           for r in ranked]
    base_cols = np.hstack([K_cols, B_cols]) / scale

    def joint(d: int) -> tuple:
        """All parameters at once at delay ``d``, the angles included: Levenberg-Marquardt
        on the equation error with its closed-form Jacobian, from the ranking's answer."""
        (gamma, lin, _), mc = ranked[d], motor_cols(d)

        def residual(p: np.ndarray) -> np.ndarray:
            G, c_col = columns(mc, p[-m:])[:2]
            return base_cols @ p[:2 * n] + (G @ p[2 * n:2 * n + m] + p[2 * n + m] * c_col
                                            - y) / scale

        def jacobian(p: np.ndarray) -> np.ndarray:
            G, c_col, dG, dT = columns(mc, p[-m:])
            dgamma = (dG * p[2 * n:2 * n + m] + p[2 * n + m] * dT) / scale
            return np.hstack([base_cols, G / scale, c_col[:, None] / scale, dgamma])

        out = least_squares(residual, np.concatenate([lin, gamma]), jac=jacobian,
                            method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
        return out.cost, d, out, mc

    # the ranking's best delay and its neighbours, each fitted jointly: the least cost wins
    best = int(np.argmin(res))
    _, delay, out, mc = min(joint(d) for d in range(max(0, best - 1),
                                                    min(int(max_delay), best + 1) + 1))
    sol, gamma = out.x[:-m], np.angle(np.exp(1j * out.x[-m:]))
    resid, X = out.fun, out.jac
    cols = [K_cols, B_cols, columns(mc, gamma)[0]]
    proj = np.einsum("je,kie,ji->kj", np.column_stack([np.cos(gamma), np.sin(gamma)]), Qs, S)

    def intervals(X: np.ndarray, resid: np.ndarray) -> np.ndarray:
        s2 = resid @ resid / max(1, X.shape[0] - X.shape[1])
        cov = s2 * np.linalg.pinv(X.T @ X) * w
        return norm.ppf(0.5 + level / 2) * np.sqrt(np.diag(cov))

    half = intervals(X, resid)[:-m]
    if not sol[-1] > 0:
        # the recording does not tell the tendons' stiffness from the segments' (or it has
        # none): fit without it; the pairs then act as tension sources g_j u_j
        sol, resid, X = lsq(cols, y)
        sol, half = np.append(sol, 0.0), np.append(intervals(X, resid), np.nan)
    k, beta, g = sol[:n], sol[n:2 * n], sol[2 * n:2 * n + m]
    c = max(float(sol[-1]), NO_TENDON_STIFFNESS * float(np.abs(g).max()) / max(
        float(radii.max()), 1e-300))
    ci = {"k": half[:n], "beta": half[n:2 * n], "g": half[2 * n:2 * n + m],
          "c": half[-1:]}
    arm = arm0.replace(stiffness=np.maximum(k, 0.0), damping=np.maximum(beta, 0.0))
    angles = np.rad2deg(gamma)
    fitted = TendonLayout(n, np.repeat(anchors, 2), np.repeat(radii, 2),
                          np.column_stack([angles, angles + 180.0]).ravel())
    span = np.abs(g)[None, :] * np.abs(recording.inputs).max(axis=0)[None, :]
    pre = TAUT_MARGIN * float(span.max() + c * np.abs(proj * radii).max())
    # a negative gain winds the other way: the pair's tendons swap roles
    tr = Transmission(fitted, [(2 * j, 2 * j + 1) if g[j] >= 0 else (2 * j + 1, 2 * j)
                               for j in range(m)],
                      pulley_radius=np.abs(g) / c, stiffness=c / 2, pretension=pre,
                      limits=np.full(m, max(np.pi, 2 * float(np.abs(recording.inputs).max()))))
    rel = float(np.linalg.norm(resid) * scale / max(np.linalg.norm(y), 1e-300))
    problems = _problems(k, beta, float(sol[-1]), ci, rel, inertial, w)
    fit = TendonFit(arm, tr, g, c, angles, delay, dt, ci, level, calibration.offsets.copy(),
                    np.array(res), rel, inertial, problems)
    if problems and not allow_nonphysical:
        raise IdentificationError("the tendon model does not fit this recording physically: "
                                  + "; ".join(problems), fit)
    return fit


def _problems(k: np.ndarray, beta: np.ndarray, c: float, ci: dict[str, np.ndarray],
              residual: float, inertial: float, window: int) -> tuple[str, ...]:
    """Why a fit is not physical (module docstring, step 5), one sentence each."""
    out = []
    for name, values, unit in (("k", k, "N m/rad"), ("beta", beta, "N m s/rad")):
        bad = [i for i in range(len(values)) if not values[i] > ci[name][i]]
        if bad:
            out.append(f"{name} of segment(s) {[i + 1 for i in bad]} = "
                       f"{[float(f'{values[i]:.3g}') for i in bad]} +- "
                       f"{[float(f'{ci[name][i]:.2g}') for i in bad]} {unit}, not positive "
                       "beyond its interval")
    if not c > 0:
        out.append("no tendon stiffness (c <= 0): the recording does not tell the tendons' "
                   "stiffness from the segments'")
    if residual > MAX_RESIDUAL:
        out.append(f"the equation leaves {100 * residual:.0f} % of |y| = |B qdd + C qd + G| "
                   f"unexplained (at most {100 * MAX_RESIDUAL:.0f} % for a model that "
                   f"describes its recording); {100 * inertial:.0f} % of |y| is inertial, "
                   f"from positions differentiated twice over {window} samples: noise there "
                   "calls for a longer window, a structural misfit (routing, friction, "
                   "servo compliance) for another model (identification.quasi_static)")
    return tuple(out)


def predict(fit: TendonFit, recording: Recording, q0: np.ndarray | None = None,
            max_step: float = TENSION_STEP) -> np.ndarray:
    """The bodies' positions (N, n, 3) [m] of the identified arm simulated from the recorded
    inputs alone (delayed by ``fit.delay`` samples), started at rest at ``q0`` (default:
    the recording's first estimated configuration); ``max_step``: the plant's step [s]
    (:class:`~pcc_pin.sim.tendon_plant.TendonPlant`)."""
    arm = fit.arm
    if not np.all(arm.dampings > 0):
        raise ParameterError(f"the fit's damping is {arm.dampings.tolist()} N m s/rad: an "
                             "undamped point-mass arm has no meaningful open-loop simulation "
                             "(its fast modes ring unresolved); the recording may not excite "
                             "the dynamics (see identification.quasi_static)")
    cal = RestCalibration(arm.base, fit.offsets, 0.0)
    if q0 is None:
        q0 = chord_configurations(recording.positions[:1], cal)[0]
    plant = TendonPlant(arm, fit.transmission, max_step=max_step)
    plant.set_state(q0, np.zeros(arm.nq))
    U = recording.inputs
    N = U.shape[0]
    out = np.empty((N, arm.n_segments, 3))
    for k in range(N):
        F = plant.frames()
        for i in range(arm.n_segments):
            out[k, i] = F[i + 1][:3, 3] + F[i + 1][:3, :3] @ fit.offsets[i]
        if k + 1 < N:
            plant.apply_motors(U[max(0, k - fit.delay)])
            plant.step(fit.dt)
    return out


def rms_per_body(predicted: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """RMS distance per body [mm] between two (N, n, 3) position arrays [m]."""
    return np.sqrt(((np.asarray(predicted) - measured) ** 2).sum(-1).mean(0)) * 1e3
