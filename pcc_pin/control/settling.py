"""How the sampled loop settles: figures from its eigenvalues (issue 20).

For a loop map with eigenvalues ``z`` at period ``T``, each mode is ``z^k = exp(s k T)`` with
``s = ln(z) / T``: its time constant is ``-T / ln |z|`` [s] and its damping ratio
``-Re(s) / |s|`` (1 for a real positive ``z``; a real negative ``z``, a tick-to-tick
alternation, has ``s = (ln |z| + i pi) / T``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Modes lasting fewer ticks than this do not count for :attr:`LoopFigures.damping_ratio`
#: (a fast mode gone within a few ticks decides no settling, whatever its angle).
LASTING_TICKS = 10.0


@dataclass(frozen=True)
class LoopFigures:
    """How the sampled loop settles, worst over the checked states.

    Attributes:
        margin: the spectral radius ``max |z|`` (below 1: stable).
        time_constant: the slowest mode's ``-T / ln |z|`` [s] (inf if not stable).
        damping_ratio: the smallest ``-Re(s) / |s|``, ``s = ln(z) / T``, over the modes that
            last more than :data:`LASTING_TICKS` ticks (1 if none; negative if unstable).
        rate_hz: the rate [Hz] they were computed at.
    """

    margin: float
    time_constant: float
    damping_ratio: float
    rate_hz: float

    @property
    def settling_time(self) -> float:
        """``ln(100)`` slowest time constants [s]: when the slowest mode is down to 1 %."""
        return math.log(100.0) * self.time_constant

    def __str__(self) -> str:
        return (f"spectral radius {self.margin:.6g} at {self.rate_hz:g} Hz, slowest time "
                f"constant {self.time_constant:.3g} s (1 % in {self.settling_time:.3g} s), "
                f"smallest damping ratio {self.damping_ratio:.3g}")


def figures_of(eigenvalues: Sequence[np.ndarray], rate_hz: float) -> LoopFigures:
    """:class:`LoopFigures` from the loop's eigenvalues at each state."""
    T = 1.0 / rate_hz
    z = np.concatenate([np.asarray(e, complex) for e in eigenvalues])
    r = float(np.abs(z).max())
    tau = -T / math.log(r) if r < 1.0 else math.inf
    last = z[np.abs(z) > math.exp(-1.0 / LASTING_TICKS)]
    if last.size == 0:
        return LoopFigures(r, tau, 1.0, rate_hz)
    s = np.log(last) / T
    return LoopFigures(r, tau, float(np.min(-s.real / np.abs(s))), rate_hz)
