"""Extensible segments in the control layer: estimation (delta_L from the chord), the
controller (17) with its axial row, gains designed for the rate, the IK using elongation.

References: frames of arcs written in conftest, the PCC plant itself (checked against the
Lagrangian elsewhere), the arm's own tip.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import arc_transform

from pcc_pin import SoftArm, run_closed_loop
from pcc_pin.control import PccController, default_gains
from pcc_pin.control.estimation import ConfigurationEstimator, estimate_configuration
from pcc_pin.control.ik import TipIK
from pcc_pin.control.metrics import segment_rms
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.errors import InputError
from pcc_pin.model.presets import hanging_base
from pcc_pin.plots import plot_log
from pcc_pin.sim import PCCPlant

RNG = np.random.default_rng(1309)


def make_arm(coordinates: str = "theta_xy", n: int = 3) -> SoftArm:
    return SoftArm(n, 0.12, 0.1, 0.8, 0.05, base=hanging_base(), coordinates=coordinates,
                   extensible=True, axial_stiffness=60.0, axial_damping=1.0)


def arc_frames(phis, thetas, lengths):
    F = [hanging_base()]
    for phi, th, L in zip(phis, thetas, lengths):
        F.append(F[-1] @ arc_transform(phi, th, L))
    return F


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_the_estimate_reads_the_elongation_off_the_chord(coordinates):
    arm = make_arm(coordinates)
    phis, ths = RNG.uniform(-3, 3, 3), RNG.uniform(0.05, 2.5, 3)
    dls = np.array([0.02, -0.015, 0.03])
    F = arc_frames(phis, ths, arm.lengths + dls)
    q = estimate_configuration(F, coordinates, lengths=arm.lengths)
    assert q.shape == (9,)
    np.testing.assert_allclose(q[arm.layout.axial_index], dls, rtol=0, atol=1e-12)
    for T, R in zip(arm.frames(q), F):  # the estimate reproduces the frames
        np.testing.assert_allclose(T, R, rtol=0, atol=1e-12)
    est = ConfigurationEstimator.for_arm(arm)
    est.update(0.0, F)
    F2 = arc_frames(phis, ths, arm.lengths + dls + 1e-4)
    est.update(1e-3, F2)
    np.testing.assert_allclose(est.dc[arm.layout.axial_index], 0.1, rtol=1e-6)
    np.testing.assert_allclose(est.c, arm.chart.to_curvature(est.q), atol=1e-12)


def test_default_gains_of_an_extensible_arm_pass_their_check():
    arm = make_arm()
    kp, kd = default_gains(arm, 1000.0)
    assert kp.shape == kd.shape == (9,)
    ax = arm.layout.axial_index
    assert np.all(kp[ax] > 0) and np.all(kd[ax] > 0)
    ctl = PccController(arm, rate_hz=1000.0)  # checks the sampled loop: raises if unstable
    assert ctl.margin < 1.0
    with pytest.raises(InputError, match="no damping"):  # (17) alone cannot damp it
        PccController(arm.replace(axial_damping=0.0), rate_hz=1000.0, feedback="paper")


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_17_holds_a_configuration_with_elongations(coordinates, tmp_path):
    arm = make_arm(coordinates, n=2)
    q_des = (np.array([0.6, 0.3, 0.02, -0.4, 0.5, -0.01]) if coordinates == "phi_theta"
             else np.array([0.3, 0.2, 0.02, -0.2, 0.4, -0.01]))
    zero = np.zeros(6)

    def ref(t):
        return q_des, zero, zero

    log = run_closed_loop(PCCPlant(arm), arm, ref, duration=1.5, rate_hz=1000.0,
                          progress=False)
    err = log.q[-1] - q_des
    assert np.abs(err).max() < 1e-3, err
    assert abs(log.tau_a[-1][2] + 0.0) > 0.1  # an axial force holds the elongation
    # the log's figures read the elongation as its own coordinate [m], the bends as bends
    rms = segment_rms(log, after=1.0)
    m = log.t >= 1.0
    assert np.allclose(rms[2::3], np.sqrt(np.mean((log.q[m, 2::3] - q_des[2::3]) ** 2, axis=0)),
                       rtol=1e-12, atol=0)
    assert np.isfinite(rms).all() and rms.max() < 1e-3
    written = plot_log(log, tmp_path)
    assert {p.name for p in written} >= {"phi.png", "theta.png", "elongation.png"}


def test_the_ik_uses_the_elongation_to_reach_beyond_the_rest_length():
    """A straight hanging arm's tip target 10 % below its rest length: only elongation gets
    there; the IK stretches (within the limit) and the loop follows."""
    arm = make_arm(n=2)
    L = float(arm.lengths.sum())
    target = np.array([0.0, 0.0, -1.1 * L])
    zero = np.zeros(3)

    def ref(t):
        return target, zero, zero

    pipe = ControlPipeline(arm, ref, blend_time=1.0, rate_hz=1000.0)
    log = run_closed_loop(PCCPlant(arm), arm, ref, duration=3.0, rate_hz=1000.0,
                          pipeline=pipe, progress=False)
    assert np.linalg.norm(log.tip[-1] - target) < 2e-3 * L
    dl = log.q[-1][arm.layout.axial_index]
    assert dl.sum() == pytest.approx(0.1 * L, rel=0.05) and np.all(dl < 0.3 * arm.lengths)
    ik = TipIK(arm)
    assert ik.max_elongation == 0.3
    with pytest.raises(InputError, match="max_elongation"):
        TipIK(arm, max_elongation=1.5)
