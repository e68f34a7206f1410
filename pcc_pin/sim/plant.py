"""The protocol every simulated or real arm meets: what motion capture sees, what moments act."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Plant(Protocol):
    """A soft arm that can be stepped: the closed loop sees only :meth:`frames`.

    Attributes:
        n_segments: number of actuated segments ``n``.
        time: simulated time [s] since :meth:`reset`.
    """

    n_segments: int
    time: float

    def reset(self) -> None:
        """Straight, at rest, ``time = 0``, no moment applied."""

    def frames(self) -> list[np.ndarray] | np.ndarray:
        """World 4x4 transforms of ``S_0 .. S_n`` (what motion capture reports): a list of
        them, or an ``(n + 1, 4, 4)`` array."""

    def apply(self, tau_a: np.ndarray) -> None:
        """Hold the segment moments ``[tx_1, ty_1, ..., tx_n, ty_n]`` [N m], x/y in ``S_{i-1}``."""

    def step(self, dt: float) -> None:
        """Advance the simulation by ``dt`` [s]."""
