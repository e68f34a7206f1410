"""Study builders: lists of specs around a base spec, and random arms (the ready studies'
grids; each is a plain list, so studies compose: ``gain_grid(...) + monte_carlo_specs(...)``).

Seeds: run ``i`` of a random study seeded ``seed`` gets ``SeedSequence([seed, i])``'s first
word, so the study is reproducible, its runs independent of each other and of the backend,
and its first ``m`` runs the same for any ``n >= m``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..model.charts import DEFAULT_COORDINATES
from .spec import IDENTITY, ArmSpec, RunSpec

#: ``S_0`` turned by pi about world x: the arm hangs down along -z (row by row).
HANGING = (1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def run_seed(seed: int, i: int) -> int:
    """The seed of run ``i`` of a study seeded ``seed`` (module docstring)."""
    return int(np.random.SeedSequence([int(seed), int(i)]).generate_state(1)[0])


def gain_grid(base: RunSpec, kp_scales: Sequence[float], kd_scales: Sequence[float]
              ) -> list[RunSpec]:
    """``base`` with its gains scaled by every ``(kp_scale, kd_scale)`` pair, row-major (kp
    outer, kd inner): run ``i`` is ``kp_scales[i // len(kd_scales)]``,
    ``kd_scales[i % len(kd_scales)]``."""
    if not len(kp_scales) or not len(kd_scales):
        raise InputError("kp_scales and kd_scales must not be empty")
    return [base.replace(kp_scale=float(a), kd_scale=float(b),
                         label=f"kp x{float(a):.4g}, kd x{float(b):.4g}")
            for a in kp_scales for b in kd_scales]


def monte_carlo_specs(base: RunSpec, n: int, spread: float, seed: int = 0) -> list[RunSpec]:
    """``n`` copies of ``base`` whose controller's model has k, beta and alpha off by
    independent factors uniform in ``[1 - spread, 1 + spread]`` (drawn in the task from the
    run's seed, :func:`run_seed`)."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"n must be an integer >= 1, got {n!r}")
    pert = base.perturbation.replace(spread=float(spread))
    return [base.replace(perturbation=pert, seed=run_seed(seed, i), label=f"draw {i}")
            for i in range(n)]


@dataclass(frozen=True)
class ArmRanges:
    """Where random arms are drawn (issue 10's ranges by default), per segment independently.

    ``segments``: n uniform in ``[lo, hi]`` (integers); ``length`` [m] and ``mass`` [kg]
    uniform; ``stiffness`` [N m/rad] and ``damping_ratio`` (``beta / k`` [s])
    log-uniform; ``hanging``: the probability that the arm hangs (``S_0`` turned by pi about
    x), else it stands upright; ``coordinates`` of the controller.
    """

    segments: tuple[int, int] = (1, 6)
    length: tuple[float, float] = (0.05, 0.4)
    mass: tuple[float, float] = (0.02, 0.5)
    stiffness: tuple[float, float] = (0.2, 10.0)
    damping_ratio: tuple[float, float] = (0.02, 0.3)
    hanging: float = 0.5
    coordinates: str = DEFAULT_COORDINATES

    def __post_init__(self) -> None:
        lo, hi = self.segments
        if not (isinstance(lo, int) and isinstance(hi, int) and 1 <= lo <= hi):
            raise InputError(f"segments must be integers 1 <= lo <= hi, got {self.segments}")
        for name in ("length", "mass", "stiffness", "damping_ratio"):
            a, b = (float(x) for x in getattr(self, name))
            if not (0.0 < a <= b < math.inf):
                raise InputError(f"{name} range must be 0 < lo <= hi, got {getattr(self, name)}")
        if not 0.0 <= self.hanging <= 1.0:
            raise InputError(f"hanging must be a probability in [0, 1], got {self.hanging}")


def _log_uniform(rng: np.random.Generator, lo: float, hi: float, n: int) -> np.ndarray:
    return np.exp(rng.uniform(math.log(lo), math.log(hi), n))


def random_arm(rng: np.random.Generator, ranges: ArmRanges = ArmRanges()) -> ArmSpec:
    """An arm drawn from ``ranges`` (draws in the order n, L, mu, k, beta/k, base)."""
    n = int(rng.integers(ranges.segments[0], ranges.segments[1] + 1))
    length = rng.uniform(*ranges.length, n)
    mass = rng.uniform(*ranges.mass, n)
    k = _log_uniform(rng, *ranges.stiffness, n)
    beta = k * _log_uniform(rng, *ranges.damping_ratio, n)
    base = HANGING if rng.uniform() < ranges.hanging else IDENTITY
    return ArmSpec(n_segments=n, length=length, mass=mass, stiffness=k, damping=beta,
                   base=base, coordinates=ranges.coordinates)


def robustness_specs(base: RunSpec, ranges: ArmRanges, n: int, seed: int = 0
                     ) -> list[RunSpec]:
    """``n`` copies of ``base`` on random arms of ``ranges`` (arm ``i`` drawn here from
    :func:`run_seed`, so the spec holds it; the run's own draws, such as the "bend"
    reference's targets, use the same seed in the task)."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"n must be an integer >= 1, got {n!r}")
    out = []
    for i in range(n):
        s = run_seed(seed, i)
        arm = random_arm(np.random.default_rng([s, 1]), ranges)
        out.append(base.replace(arm=arm, seed=s, label=f"arm {i}"))
    return out
