"""A quasi-static tendon arm with a free actuation map: PCC kinematics plus ``q = M u + b``.

For an arm whose inertia and damping barely show at the recording's rate (a light arm on
position-controlled servos, such as the ASL trunk), the tendon model of :mod:`.tendon_fit`
linearised about rest is the equilibrium

    (K + c sum_j r_j^2 e_j e_j^T + dG/dq(0)) q = sum_j r_j g_j e_j u_j + (pretension terms)

i.e. ``q = M u(t - T) + b`` in ``theta_xy``, and a real arm's routing (tendons that do not
keep one angle through every disk, friction in the holes) only changes ``M``: fitting ``M``
and ``b`` freely (linear least squares on the configurations estimated from the positions,
:func:`~.recording_io.chord_configurations`; the error is in the output, so the fit is not
biased by it) keeps the geometry (the PCC chain, the calibrated lengths, base and offsets)
and gives up the split of ``M`` into stiffness and routing. The delay ``T`` is the whole
number of samples with the least residual. The bodies' positions are the chain's
(:func:`chain_positions`) at the predicted ``q``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ParameterError
from ..model.kinematics import chain_frames
from .recording_io import Recording, RestCalibration, chord_configurations, chord_shapes

__all__ = ["CurvatureMap", "chain_positions", "fit_curvature_map"]


@dataclass(frozen=True)
class CurvatureMap:
    """``q = M u(t - delay) + b`` [rad] in ``theta_xy``, ``M`` (2n, m) [rad/rad]; ``lengths``
    [m] and ``calibration`` place the chain's bodies; ``residual`` [rad]: the RMS fit."""

    M: np.ndarray
    b: np.ndarray
    delay: int
    lengths: np.ndarray
    calibration: RestCalibration
    residual: float

    def configurations(self, inputs: np.ndarray) -> np.ndarray:
        """``q`` (N, 2n) of motor angles (N, m) [rad], row ``k`` from row ``k - delay``."""
        U = np.asarray(inputs, dtype=float)
        idx = np.maximum(np.arange(len(U)) - self.delay, 0)
        return U[idx] @ self.M.T + self.b

    def predict(self, recording: Recording) -> np.ndarray:
        """The bodies' positions (N, n, 3) [m] from the recording's inputs alone."""
        return chain_positions(self.configurations(recording.inputs), self.lengths,
                               self.calibration)


def chain_positions(Q: np.ndarray, lengths: np.ndarray, calibration: RestCalibration
                    ) -> np.ndarray:
    """The bodies' positions (N, n, 3) [m] of configurations ``Q`` (N, 2n) in ``theta_xy``:
    ``S_i``'s origin plus its rotation times the body's offset."""
    n = len(lengths)
    out = np.empty((len(Q), n, 3))
    for k, q in enumerate(np.asarray(Q, dtype=float)):
        F = chain_frames(q, lengths, calibration.base)
        for i in range(n):
            out[k, i] = F[i + 1][:3, 3] + F[i + 1][:3, :3] @ calibration.offsets[i]
    return out


def fit_curvature_map(recording: Recording, calibration: RestCalibration,
                      lengths: np.ndarray | None = None, *, max_delay: int = 10
                      ) -> CurvatureMap:
    """Fit ``M``, ``b`` and the delay (module docstring) on ``recording``; ``lengths`` [m]
    (n,) place the chain (default: :func:`~.recording_io.chord_lengths` of the recording,
    from the same fixed point as its configurations).

    Raises:
        ParameterError: a bad ``max_delay``; InputError: fewer samples than parameters.
    """
    if lengths is None:
        Q, lengths = chord_shapes(recording.positions, calibration)
    else:
        Q = chord_configurations(recording.positions, calibration)
    U = recording.inputs
    N, m = U.shape
    if not 0 <= int(max_delay) < N // 4:
        raise ParameterError(f"max_delay must be in [0, N/4) samples, got {max_delay}")
    if N - max_delay < 4 * (m + 1):
        raise InputError(f"the recording has {N} samples; the map needs at least "
                         f"{4 * (m + 1) + max_delay}")
    rows = np.arange(int(max_delay), N)
    best = None
    for d in range(int(max_delay) + 1):
        X = np.column_stack([U[rows - d], np.ones(len(rows))])
        sol, *_ = np.linalg.lstsq(X, Q[rows], rcond=None)
        r = float(np.sqrt(np.mean((X @ sol - Q[rows]) ** 2)))
        if best is None or r < best[0]:
            best = (r, d, sol)
    r, d, sol = best  # type: ignore[misc]
    return CurvatureMap(sol[:m].T.copy(), sol[m].copy(), d, np.asarray(lengths, float),
                        calibration, r)
