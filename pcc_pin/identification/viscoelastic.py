"""A quasi-static tendon arm with viscoelastic memory: one standard linear solid per segment.

Each segment bends against an equilibrium spring ``k_inf`` in parallel with a Maxwell
branch (a spring ``k_1`` in series with a damper ``eta``). Driven by a moment ``tau(t)``
whose relaxed response is ``q_e = tau / k_inf`` (the quasi-static map ``q_e = M u(t - T) +
b`` of :mod:`.quasi_static`), the segment's curvature creeps: with ``z`` the branch's
internal state (one per bending coordinate)::

    q = (1 - delta) q_e + delta z,     dz/dt = (q_e - z) / tau_c,

    delta = k_1 / (k_inf + k_1)          (the share of the relaxed response that creeps),
    tau_c = eta (k_inf + k_1) / (k_inf k_1)   (the retardation time [s]),

which is the standard linear solid's creep compliance ``J(t) = (1 - delta exp(-t/tau_c)) /
k_inf``: a step of moment bends the segment at once by ``(1 - delta) q_e`` (the two springs
together, ``k_0 = k_inf / (1 - delta)``), then creeps to ``q_e``. ``delta`` and ``tau_c``
are shared by a segment's two coordinates (an isotropic material). With the inputs held over
each sample, ``z`` is advanced exactly: ``z_{k+1} = a z_k + (1 - a) q_e,k``, ``a =
exp(-dt / tau_c)``, started relaxed (``z_0 = q_e,0``). Since the filter is linear and starts
relaxed, ``q = M ((1 - delta) u + delta LP(u)) + b`` with ``LP`` the same filter on the
delayed inputs: for fixed ``(delta, tau_c)`` linear in ``M, b``.

Fit (:func:`fit_viscoelastic_map`). The lengths are the memoryless map's
(:func:`~.quasi_static.fit_curvature_map`). Per segment, ``(delta, tau_c)`` by variable
projection: ``M``'s and ``b``'s two rows by linear least squares inside, the projected
residual minimised over ``(delta, log tau_c)`` by Nelder-Mead (derivative-free: nothing
is differentiated numerically) from the best point of a coarse grid (:data:`GRID_MEMORY` x
:data:`GRID_POINTS` retardation times, log-spaced from ``2 dt`` to a quarter of the
recording). The delay is the whole number of samples whose fit leaves the least residual
summed over the segments (memory looks like a lag to a memoryless fit, whose delay would be
too long: the delay is chosen with the memory).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize
from scipy.signal import lfilter

from ..errors import InputError, ParameterError, ShapeError
from .quasi_static import CurvatureMap
from .recording_io import Recording, RestCalibration, chord_configurations, chord_shapes
from .tendon_fit import _least_squares

__all__ = ["ViscoelasticMap", "creep", "fit_viscoelastic_map"]

#: The largest creeping share ``delta`` the fit considers (``k_1 <= 19 k_inf``).
MAX_MEMORY = 0.95

#: The coarse grid that starts each segment's search: these creeping shares ``delta`` times
#: ``GRID_POINTS`` retardation times log-spaced from ``2 dt`` to a quarter of the recording.
GRID_MEMORY = (0.1, 0.3, 0.6)
GRID_POINTS = 10


def creep(relaxed: np.ndarray, memory: np.ndarray, retardation: np.ndarray, dt: float
          ) -> np.ndarray:
    """``q`` (N, 2n) of the relaxed configurations ``q_e`` (N, 2n) [rad] through one standard
    linear solid per segment (module docstring): ``memory`` ``delta`` (n,), ``retardation``
    ``tau_c`` (n,) [s], sampling period ``dt`` [s]; started relaxed.

    Raises:
        ShapeError: ``relaxed`` not (N, 2n) or the parameters not (n,); ParameterError: a
            share outside [0, 1), a retardation time or ``dt`` not positive.
    """
    Qe = np.asarray(relaxed, dtype=float)
    d, tau = np.asarray(memory, dtype=float), np.asarray(retardation, dtype=float)
    if Qe.ndim != 2 or d.shape != tau.shape or d.shape != (Qe.shape[1] // 2,) \
            or Qe.shape[1] % 2:
        raise ShapeError(f"relaxed must be (N, 2n) with memory and retardation (n,), got "
                         f"{Qe.shape}, {d.shape}, {tau.shape}")
    if not (np.all((d >= 0) & (d < 1)) and np.all(tau > 0) and dt > 0):
        raise ParameterError(f"memory must be in [0, 1), retardation [s] and dt [s] > 0, got "
                             f"{d.tolist()}, {tau.tolist()}, {dt}")
    out = np.empty_like(Qe)
    for i in range(len(d)):
        cols = Qe[:, 2 * i:2 * i + 2]
        out[:, 2 * i:2 * i + 2] = (1 - d[i]) * cols + d[i] * _relax(cols, float(tau[i]), dt)
    return out


def _relax(X: np.ndarray, tau: float, dt: float) -> np.ndarray:
    """``z_{k+1} = a z_k + (1 - a) x_k``, ``z_0 = x_0`` (x held over each sample)."""
    a = np.exp(-dt / tau)
    return lfilter([0.0, 1.0 - a], [1.0, -a], X - X[0], axis=0) + X[0]


@dataclass(frozen=True)
class ViscoelasticMap(CurvatureMap):
    """:class:`~.quasi_static.CurvatureMap` whose segments creep: ``memory`` ``delta`` (n,),
    ``retardation`` ``tau_c`` (n,) [s], ``dt`` [s] (module docstring); ``residual`` [rad]."""

    memory: np.ndarray
    retardation: np.ndarray
    dt: float

    def configurations(self, inputs: np.ndarray) -> np.ndarray:
        """``q`` (N, 2n) of motor angles (N, m) [rad], started relaxed at the first row."""
        return creep(super().configurations(inputs), self.memory, self.retardation, self.dt)

    def instantaneous_ratio(self) -> np.ndarray:
        """``k_0 / k_inf = 1 / (1 - delta)`` per segment: how much stiffer a segment is to a
        fast moment than at rest."""
        return 1.0 / (1.0 - self.memory)


def fit_viscoelastic_map(recording: Recording, calibration: RestCalibration,
                         lengths: np.ndarray | None = None, *, max_delay: int = 10
                         ) -> ViscoelasticMap:
    """Fit ``M, b``, the delay and each segment's ``(delta, tau_c)`` (module docstring) on
    ``recording``; ``lengths`` [m] as :func:`~.quasi_static.fit_curvature_map`'s.

    Raises:
        ParameterError: a bad ``max_delay``; InputError: a recording too short.
    """
    if lengths is None:  # as fit_curvature_map's: the chain from the same fixed point
        Q, lengths = chord_shapes(recording.positions, calibration)
    else:
        Q = chord_configurations(recording.positions, calibration)
    U = recording.inputs
    N, m = U.shape
    n, dt = len(lengths), recording.dt
    if not 0 <= int(max_delay) < N // 4:
        raise ParameterError(f"max_delay must be in [0, N/4) samples, got {max_delay}")
    if N < 20 * (m + 1):
        raise InputError(f"the recording has {N} samples; the viscoelastic map needs at "
                         f"least {20 * (m + 1)}")
    ones = np.ones((N, 1))
    tau_lo, tau_hi = 2 * dt, N * dt / 4
    bounds = [(0.0, MAX_MEMORY), (np.log(tau_lo), np.log(tau_hi))]
    grid = [np.array([d, lt]) for d in GRID_MEMORY
            for lt in np.linspace(*bounds[1], GRID_POINTS)]

    def solve(Ud: np.ndarray, i: int, p: np.ndarray) -> tuple[float, np.ndarray]:
        d, tau = p[0], float(np.exp(p[1]))
        X = np.hstack([(1 - d) * Ud + d * _relax(Ud, tau, dt), ones])
        sol = _least_squares(X, Q[:, 2 * i:2 * i + 2])
        r = X @ sol - Q[:, 2 * i:2 * i + 2]
        return float(np.sum(r * r)), sol

    def at(delay: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """Each segment's ``(delta, tau_c)`` at ``delay``, from the grid's best point refined
        by Nelder-Mead; the summed cost, the points and the linear parts."""
        Ud = U[np.maximum(np.arange(N) - delay, 0)]
        pts, sols, total = np.empty((n, 2)), [], 0.0
        for i in range(n):
            def cost(p: np.ndarray, i: int = i) -> float:
                return solve(Ud, i, p)[0]

            start = min(grid, key=cost)
            out = minimize(cost, start, method="Nelder-Mead",
                           bounds=bounds, options={"xatol": 1e-7, "fatol": 1e-14,
                                                   "maxiter": 2000})
            pts[i] = out.x
            c, sol = solve(Ud, i, out.x)
            total += c
            sols.append(sol)
        return total, pts, np.vstack([s[:m].T for s in sols]), np.concatenate(
            [s[m] for s in sols])

    # memory looks like a lag to a memoryless fit: the delay is chosen with it
    fits = [at(d) for d in range(int(max_delay) + 1)]
    delay = int(np.argmin([f[0] for f in fits]))
    _, pts, M, b = fits[delay]
    memory, retardation = pts[:, 0], np.exp(pts[:, 1])
    fit = ViscoelasticMap(M, b, delay, np.asarray(lengths, dtype=float), calibration, 0.0,
                          memory, retardation, dt)
    return replace(fit, residual=float(np.sqrt(np.mean((fit.configurations(U) - Q) ** 2))))
