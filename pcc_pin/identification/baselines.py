"""Data-driven baselines for recordings: a static linear map and an ARX model.

Both fit body positions ``y_k`` (n * 3 numbers [m]) to the inputs ``u_k`` by linear least
squares on a training part, and predict a held-out part from its inputs alone:

* static linear map: ``y_k = M u_k + b``;
* ARX (``na``, ``nb``): ``y_k = sum_{a=1..na} A_a y_{k-a} + sum_{b=0..nb-1} B_b u_{k-b} + c``,
  fitted one step ahead, predicted open loop (its own outputs fed back), started from the
  held-out part's first ``na`` measured samples;
* :func:`select_arx`: the orders ``(na, nb)`` chosen by validation inside the training part
  (each fitted on its first part, simulated open loop on the rest), so that a comparison
  with ARX is with the best ARX the training data can pick, not with one fixed order.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError, ParameterError
from .tendon_fit import rms_per_body

__all__ = ["ARX_ORDERS", "apply_linear_map", "fit_arx", "fit_linear_map", "select_arx",
           "simulate_arx"]

#: The orders ``(na, nb)`` :func:`select_arx` chooses from by default.
ARX_ORDERS: tuple[tuple[int, int], ...] = tuple(
    (na, nb) for na in (1, 2, 3) for nb in (1, 2, 5, 10, 20))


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


def select_arx(inputs: np.ndarray, positions: np.ndarray,
               orders: Sequence[tuple[int, int]] = ARX_ORDERS, split: float = 2 / 3
               ) -> tuple[np.ndarray, int, int, float]:
    """The ARX model of the orders that predict best by validation inside the data: each
    ``(na, nb)`` of ``orders`` fitted on the first ``split`` of the rows, simulated open loop
    (:func:`simulate_arx`) on the rest and scored by the RMS over the bodies [mm] of its
    predicted rows (not the measured start it copies; one diverging past floating point
    scores inf); the best refitted on all rows. ``positions`` (N, n, 3) [m], ``inputs``
    (N, m). Returns (theta, na, nb, its validation RMS [mm]).

    Raises:
        ParameterError: no orders, an order below 1, or ``split`` outside (0, 1);
        InputError: fewer than two rows per coefficient in either part.
    """
    P = np.asarray(positions, dtype=float)
    U = np.asarray(inputs, dtype=float)
    orders = [(int(a), int(b)) for a, b in orders]
    if not orders or min(min(o) for o in orders) < 1:
        raise ParameterError(f"orders must be a non-empty list of (na, nb) >= 1, got {orders}")
    if not 0 < split < 1:
        raise ParameterError(f"split must be in (0, 1), got {split}")
    cut = int(round(split * len(P)))
    width = max(a * P[0].size + b * U.shape[1] + 1 for a, b in orders)
    if min(cut, len(P) - cut) < 2 * width:
        raise InputError(f"positions has {len(P)} rows; validating these orders needs at "
                         f"least {2 * width} in each part (twice the coefficients; split "
                         f"{split:.3g})")

    def score(na: int, nb: int) -> float:
        theta = fit_arx(U[:cut], P[:cut], na, nb)
        # only the predicted rows: the first max(na, nb - 1) are the measured start, copied
        # with no error, and counting them would favour the longer orders
        start = max(na, nb - 1)
        with np.errstate(over="ignore", invalid="ignore"):  # an unstable model diverges
            e = rms_per_body(simulate_arx(theta, U[cut:], P[cut:], na, nb)[start:],
                             P[cut + start:])
        err = float(np.sqrt(np.mean(e ** 2)))
        return err if np.isfinite(err) else np.inf

    scores = [score(*o) for o in orders]
    na, nb = orders[int(np.argmin(scores))]
    return fit_arx(U, P, na, nb), na, nb, float(min(scores))
