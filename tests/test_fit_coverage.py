"""The bending fit's 95 % intervals contain random arms' true k, beta and gain.

The truth is the arm the plant simulates (independent of the fit); the intervals must hold
it and stay within a few percent of the value. Before the whole ``2 dt`` change, the
plant's refinement and the fourth-order ``qd``, 2 of 39 intervals on random arms missed, by
up to 1.98x (``scripts/fit_coverage.py``).
"""

from __future__ import annotations

import numpy as np

from pcc_pin import SoftArm
from pcc_pin.identification import identify_from_steps
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import PCCPlant

RNG = np.random.default_rng(2026_12_24_21)
CHARTS = ("phi_theta", "theta_xy")


def random_arm(draw: int) -> SoftArm:
    """1-3 segments over the studies' ranges (``ArmRanges``: 0.05-0.4 m, 0.02-0.5 kg,
    ``beta / k`` 0.02-0.3 s log-uniform), stiff enough to stand upright: ``k_i`` 1.5-4 times
    the gravity moment of everything beyond segment ``i``'s base (a weaker upright arm
    buckles under the default steps, which the fit refuses)."""
    n = int(RNG.integers(1, 4))
    L, mu = RNG.uniform(0.05, 0.4, n), RNG.uniform(0.02, 0.5, n)
    beyond = 9.81 * np.cumsum(mu[::-1])[::-1] * np.cumsum(L[::-1])[::-1]  # [N m]
    k = RNG.uniform(1.5, 4.0, n) * beyond
    beta = k * np.exp(RNG.uniform(np.log(0.02), np.log(0.3), n))
    return SoftArm(n, L, mu, k, beta, coordinates=CHARTS[draw % 2],
                   base=hanging_base() if RNG.random() < 0.5 else None)


def test_intervals_contain_random_arms_truth():
    for draw in range(2):
        truth = random_arm(draw)
        plant = PCCPlant(truth)
        r = identify_from_steps(plant, truth.replace(stiffness=1.0, damping=0.1),
                                duration=0.3).report
        assert plant.max_step == 1e-3  # restored after the refined run
        for name, ref in (("k", truth.stiffnesses), ("beta", truth.dampings),
                          ("alpha", np.ones(truth.n_segments))):
            est, ci = getattr(r, name), getattr(r, f"{name}_ci")
            half = 0.5 * (ci[:, 1] - ci[:, 0])
            assert np.all((ci[:, 0] <= ref) & (ref <= ci[:, 1])), (draw, name,
                                                                  np.abs(est - ref) / half)
            # with a margin: an error of clean order 2 is a third of the 2 dt change (all
            # 39 random-arm intervals <= 0.33 of the half-width); the old third-of-the-change
            # intervals sat at 0.9-1.0 on these draws and missed on others
            assert np.all(np.abs(est - ref) < 0.6 * half), (draw, name,
                                                            np.abs(est - ref) / half)
            assert np.all(half < 0.03 * ref), (draw, name, half / ref)  # not vacuous
            for term in ("disc", "plant"):  # both bias bounds are there
                assert np.all(getattr(r, f"{name}_{term}") > 0), (draw, name, term)
