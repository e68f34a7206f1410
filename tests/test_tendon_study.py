"""Tendon arms in the studies: ``plant = "tendon"``, the true arm driven through the default
trunk-like transmission, tracks as the torque-driven PCC plant does."""

from __future__ import annotations

import numpy as np
import pytest

from pcc_pin.model.arm import SoftArm
from pcc_pin.sim.tendon_plant import default_transmission
from pcc_pin.studies.run import run_one
from pcc_pin.studies.spec import ArmSpec, RunSpec


def test_default_transmission_is_taut_to_its_limits_and_as_stiff_as_the_arm() -> None:
    rng = np.random.default_rng(12)
    n = 3
    arm = SoftArm(n, rng.uniform(0.08, 0.2, n), 0.1, rng.uniform(0.2, 1.0, n), 0.02,
                  coordinates="theta_xy")
    tr = default_transmission(arm)
    for _ in range(20):  # motors at their limits, bends of up to 1 rad per segment
        u = rng.choice([-1.0, 1.0], tr.n_motors) * tr.limits
        phi = rng.uniform(-np.pi, np.pi, n)
        q = np.column_stack([np.cos(phi), np.sin(phi)]).ravel() * np.repeat(
            rng.uniform(0, 1, n), 2)
        assert tr.tensions(arm, q, u).min() > 0
    # the tendons' stiffness at rest, by central differences of tau(q) (motors at 0): the
    # tip segment is crossed by its own two pairs only, 2 * 2 k_t r^2 / 2 per direction
    h = 1e-6
    K = np.column_stack([-(tr.generalized_force(arm, h * e, np.zeros(tr.n_motors))
                           - tr.generalized_force(arm, -h * e, np.zeros(tr.n_motors))) / (2 * h)
                         for e in np.eye(2 * n)])
    np.testing.assert_allclose(np.diag(K)[-2:], max(arm.stiffnesses.mean(), 0.1), rtol=1e-6)


@pytest.mark.parametrize("seed", [3, 8])
def test_a_study_run_on_the_tendon_plant_tracks_like_the_pcc_plant(seed: int) -> None:
    arm = ArmSpec(n_segments=3, length=0.1, mass=0.1, stiffness=0.5, damping=0.03,
                  coordinates="theta_xy")
    rows = {plant: run_one(RunSpec(arm=arm, plant=plant, reference="bend", duration=3.0,
                                   rate_hz=200.0, seed=seed)) for plant in ("pcc", "tendon")}
    pcc, tendon = rows["pcc"], rows["tendon"]
    assert tendon.status == "ok" and tendon.stable, tendon.error
    assert tendon.tip_rms_mm < 0.01 * 300  # within 1 % of the arm's length
    assert tendon.tip_rms_mm < 10 * pcc.tip_rms_mm + 0.5
    assert tendon.peak_moment == pytest.approx(pcc.peak_moment, rel=0.05)
