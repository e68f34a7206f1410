r"""Constant-curvature kinematics in Table I's convention (eqs. 1-5; ``docs/model.md``).

A segment of length ``L`` [m] bent by ``theta`` [rad] in the plane turned by ``phi`` [rad]
about the base z axis has the relative transform

.. math::

    T = \begin{bmatrix} R_z(\phi) R_y(\theta) R_z(-\phi) &
        \frac{L}{\theta} \begin{bmatrix} \cos\phi \, (1 - \cos\theta) \\
        \sin\phi \, (1 - \cos\theta) \\ \sin\theta \end{bmatrix} \\
        0 & 1 \end{bmatrix}

so ``theta > 0`` bends the tip toward +x of the turned plane. Everything here is written in the
curvature vector ``(theta_x, theta_y) = theta (cos phi, sin phi)``, in which the map is smooth
and exact at ``theta = 0``: ``R = exp([w])`` with ``w = (-theta_y, theta_x, 0)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def chain_frames(c: np.ndarray, lengths: Sequence[float], base: np.ndarray,
                 twists: Sequence[float] | None = None) -> list[np.ndarray]:
    """World transforms of ``S_0 .. S_n`` of curvature vectors ``c = [theta_x1, theta_y1,
    ...]`` and segment lengths [m]: ``S_i = base T^1_0 ... T^i_{i-1}``, each ``T^i_{i-1}``
    followed by ``Rz(psi_i)`` when ``twists`` [rad] are given (the end cross-section's turn
    about its axis). Compiled: the plants' ``backbone.chain_frames_xy`` (``R = exp([w])``,
    the chord by the backbone's series, exact at ``theta = 0``) on ``[theta_x, theta_y(,
    psi)]`` per segment."""
    from .backbone import chain_frames_xy  # compiled: numba loads with the first arm

    L = np.array(lengths, dtype=float)
    n = L.size
    x = np.array(c, dtype=float).reshape(n, 2)
    if twists is not None:
        x = np.column_stack([x, np.asarray(twists, dtype=float)])
    out = np.empty((n + 1, 4, 4))
    chain_frames_xy(x.reshape(-1), L, x.shape[1], -1, 2 if twists is not None else -1,
                    np.ascontiguousarray(base, dtype=float), out)  # the loaded layout
    return list(out)
