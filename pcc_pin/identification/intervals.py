"""The confidence intervals of the integrated least squares (:mod:`.fit`, :mod:`~pcc_pin.identification.torsion`,
:mod:`.axial`, :mod:`.payload`): a Newey-West covariance for the half-overlapping windows'
correlated rows, and the bias bounds added to the half-widths (the sampling's and a
simulated plant's discretisation)."""

from __future__ import annotations

import numpy as np

__all__ = ["NEWEY_WEST_LAGS", "bias_bounds", "newey_west_lstsq"]

#: Neighbouring windows whose correlation the covariance accounts for (they overlap by half).
NEWEY_WEST_LAGS = 2


def newey_west_lstsq(Phi: np.ndarray, y: np.ndarray, rows_per_window: int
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


def bias_bounds(x: np.ndarray, x_2dt: np.ndarray | None, x_coarse: np.ndarray | None
                ) -> tuple[np.ndarray, np.ndarray]:
    """The two bias bounds of an estimate ``x`` added to its interval's half-width:
    the sampling's ``|x - x(2 dt)|`` and a simulated plant's ``|x - x(coarse)|`` (zero
    where there is no such refit or run).

    The whole ``2 dt`` change, not Richardson's third of it for an order ``p = 2`` (the
    error at ``dt`` is the change / ``(2^p - 1)``): at 1 ms the observed order is 1.5-2,
    and the third left 5 % of 39 random-arm intervals short of the truth. The plant's term
    is the change on the ``max_step / 16`` rerun (:func:`~.experiments.run_refined`).
    """
    def change(other: np.ndarray | None) -> np.ndarray:
        return np.zeros_like(x) if other is None else np.abs(x - other)

    return change(x_2dt), change(x_coarse)
