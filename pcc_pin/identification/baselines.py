"""Data-driven baselines for recordings: a static linear map and an ARX model.

Both fit body positions ``y_k`` (n * 3 numbers [m]) to the inputs ``u_k`` by linear least
squares on a training part, and predict a held-out part from its inputs alone:

* static linear map: ``y_k = M u_k + b``;
* ARX (``na``, ``nb``): ``y_k = sum_{a=1..na} A_a y_{k-a} + sum_{b=0..nb-1} B_b u_{k-b} + c``,
  fitted one step ahead, predicted open loop (its own outputs fed back), started from the
  held-out part's first ``na`` measured samples.
"""

from __future__ import annotations

import numpy as np

__all__ = ["apply_linear_map", "fit_arx", "fit_linear_map", "simulate_arx"]


def fit_linear_map(inputs: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """``[M | b]`` (n * 3, m + 1) of ``y = M u + b`` by least squares."""
    X = np.column_stack([inputs, np.ones(len(inputs))])
    return np.linalg.lstsq(X, positions.reshape(len(positions), -1), rcond=None)[0].T


def apply_linear_map(Mb: np.ndarray, inputs: np.ndarray, n_bodies: int) -> np.ndarray:
    """Positions (N, n, 3) of :func:`fit_linear_map`'s map."""
    return (np.column_stack([inputs, np.ones(len(inputs))]) @ Mb.T).reshape(-1, n_bodies, 3)


def _arx_rows(Y: np.ndarray, U: np.ndarray, na: int, nb: int, k: int) -> np.ndarray:
    return np.concatenate([Y[k - a] for a in range(1, na + 1)]
                          + [U[k - b] for b in range(nb)] + [np.ones(1)])


def fit_arx(inputs: np.ndarray, positions: np.ndarray, na: int = 2, nb: int = 2
            ) -> np.ndarray:
    """ARX coefficients (n * 3, na * n * 3 + nb * m + 1), one step ahead least squares."""
    Y = positions.reshape(len(positions), -1)
    start = max(na, nb - 1)
    X = np.array([_arx_rows(Y, inputs, na, nb, k) for k in range(start, len(Y))])
    return np.linalg.lstsq(X, Y[start:], rcond=None)[0].T


def simulate_arx(theta: np.ndarray, inputs: np.ndarray, positions: np.ndarray, na: int = 2,
                 nb: int = 2) -> np.ndarray:
    """Open-loop ARX prediction (N, n, 3) from the inputs and the first samples only."""
    Y0 = positions.reshape(len(positions), -1)
    Y = np.zeros_like(Y0)
    start = max(na, nb - 1)
    Y[:start] = Y0[:start]
    for k in range(start, len(Y)):
        Y[k] = theta @ _arx_rows(Y, inputs, na, nb, k)
    return Y.reshape(positions.shape)
