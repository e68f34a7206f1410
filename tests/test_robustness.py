"""Control that holds on any arm (issue 10), short versions of ``scripts/robustness.py``:
random arms on their own PCC plant, the lightly damped arm, the discretized arm (8 links per
segment, and twisting), and phi_theta through straight without bursts."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from pcc_pin import SoftArm, load_arm
from pcc_pin.control import PccController
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.estimation import twist_from_frames
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import lemniscate, lemniscate_for
from pcc_pin.model.conversions import theta_xy_to_phi_theta
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import DiscretizedArm, PCCPlant

_spec = importlib.util.spec_from_file_location(
    "robustness", Path(__file__).resolve().parents[1] / "scripts" / "robustness.py")
robustness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(robustness)  # type: ignore[union-attr]


def _drawn(k: int) -> tuple[SoftArm, np.ndarray, np.ndarray]:
    """Arm ``k`` of the script's default draw (seed 2024), with its targets."""
    rng = np.random.default_rng(2024)
    for _ in range(k + 1):
        arm = robustness.random_arm(rng)
        target, centre = robustness.random_targets(rng, arm.n_segments)
    return arm, target, centre


@pytest.mark.parametrize("k, coordinates", [(0, "phi_theta"), (2, "theta_xy")],
                         ids=["2-segment-hanging-phi_theta", "5-segment-upright-theta_xy"])
def test_random_arms_track_with_default_gains(k: int, coordinates: str) -> None:
    """Shape error <= 1 % of the length after 3 s, tip circle (5 % of the length) <= 0.5 %
    RMS after 6 s, with the defaults only (the old defaults diverged on arm 2 within 2 s)."""
    arm, target, centre = _drawn(k)
    arm = arm.with_coordinates(coordinates)
    assert robustness.configuration_run(arm, target, duration=3.5) <= robustness.SHAPE_TARGET
    assert robustness.circle_run(arm, centre, duration=7.0) <= robustness.CIRCLE_TARGET


def test_lightly_damped_arm_tracks_the_lemniscate() -> None:
    """Issue 10's arm (beta = 0.1): the old defaults diverged at 0.05 s; the designed gains
    track (22) within 0.2 mm once blended in (the script's figure is over [10, 60] s)."""
    arm = SoftArm(4, 0.25, 0.25, 2.0, 0.1, base=hanging_base(), coordinates="phi_theta")
    log = run_closed_loop(PCCPlant(arm), arm, lemniscate, 7.0, progress=False)
    m = log.window(6.0)
    assert float(np.sqrt(np.mean(log.tip_error[m] ** 2))) < 0.2e-3


def test_discretized_arm_with_eight_links_needs_no_burst() -> None:
    """On the 64-joint arm the moments stay those of the motion (the issue saw 93 N m in
    phi_theta), and the lemniscate is tracked within 0.5 mm after the blend."""
    arm = load_arm("katzschmann2019-sim", coordinates="phi_theta")
    plant = DiscretizedArm(links_per_segment=8, stiffness=16.0, damping=4.0)
    log = run_closed_loop(plant, arm, lemniscate, 7.0, progress=False)
    assert np.abs(log.tau_a).max() < 10.0
    assert float(np.sqrt(np.mean(log.tip_error[log.window(6.0)] ** 2))) < 0.5e-3


def test_twisting_arm_is_held() -> None:
    """Links that twist (about 10-25 deg per segment on the lemniscate): the estimator reads
    the bend from the swing and reports the twist; the loop holds, within 5 mm."""
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    plant = DiscretizedArm(twist_stiffness=30.0)
    pipe = ControlPipeline(arm, lemniscate)
    twist = []
    tick = pipe.tick

    def watched(t: float, frames: list[np.ndarray], stamp: float | None = None):
        out = tick(t, frames, stamp)
        twist.append(pipe.estimator.twist.copy())
        np.testing.assert_allclose(pipe.estimator.twist, twist_from_frames(frames), atol=1e-12)
        return out

    pipe.tick = watched  # type: ignore[method-assign]
    log = run_closed_loop(plant, arm, lemniscate, 8.0, pipeline=pipe, progress=False)
    assert np.degrees(np.abs(twist)).max() > 8.0
    assert float(np.sqrt(np.mean(log.tip_error[log.window(6.0)] ** 2))) < 5e-3


def test_phi_theta_commands_what_theta_xy_commands_through_straight() -> None:
    """A desired path passing 1e-3 rad from straight at 1 rad/s, the measured state off it:
    the phi_theta controller's moments equal the theta_xy one's (default gains: the same
    isotropic loop); literal (17) in (phi, theta) would command O(theta v^2 / delta^2)."""
    pt = load_arm("katzschmann2019-sim", coordinates="phi_theta")
    xy = pt.with_coordinates("theta_xy")
    c_pt, c_xy = PccController(pt), PccController(xy)
    rng = np.random.default_rng(1)
    for _ in range(20):
        cd = np.tile([1e-3, 0.0], 4) + rng.uniform(-1e-3, 1e-3, 8)
        dcd, ddcd = np.tile([0.0, 1.0], 4), rng.uniform(-1, 1, 8)
        c = cd + rng.uniform(-0.02, 0.02, 8)
        dc = dcd + rng.uniform(-0.2, 0.2, 8)
        q, dq = theta_xy_to_phi_theta(c, dc)  # exact rates (eps = 0)
        qd, dqd, ddqd = theta_xy_to_phi_theta(cd, dcd, ddcd)
        want = c_xy.torque(c, dc, cd, dcd, ddcd)
        got = c_pt.torque(q, dq, qd, dqd, ddqd)
        np.testing.assert_allclose(got, want, atol=1e-9 * np.abs(want).max())
    # with (23)'s anisotropic gains the moments stay bounded and of the same size
    paper = load_arm("katzschmann2019")
    a, b = PccController(paper), PccController(paper.with_coordinates("theta_xy"))
    c, dc = np.tile([1e-3, 1e-3], 3), np.tile([0.5, -0.5], 3)
    q, dq = theta_xy_to_phi_theta(c, dc)
    qd, dqd, ddqd = theta_xy_to_phi_theta(-c, -dc, np.ones(6))
    ta = a.torque(q, dq, qd, dqd, ddqd)
    tb = b.torque(c, dc, -c, -dc, np.ones(6))
    assert np.abs(ta).max() < 3 * np.abs(tb).max() and math.isfinite(ta.sum())


def test_scaled_lemniscate_is_eq_22_on_the_paper_arm_and_follows_any_base() -> None:
    sim = load_arm("katzschmann2019-sim")
    for t in (0.0, 1.3, 7.7):
        for a, b in zip(lemniscate_for(sim)(t), lemniscate(t)):
            np.testing.assert_allclose(a, b, atol=1e-15)
    small = load_arm("katzschmann2019")  # 0.33 m, upright: the same path relative to S_0
    p, dp, _ = lemniscate_for(small)(1.3)
    p22, dp22, _ = lemniscate(1.3)
    local = np.diag([1.0, -1.0, -1.0]) @ p22  # (22) in the paper arm's S_0
    np.testing.assert_allclose(p, 0.33 * local, atol=1e-12)
    np.testing.assert_allclose(dp, 0.33 * np.diag([1.0, -1.0, -1.0]) @ dp22, atol=1e-12)


def test_identified_model_holds_the_posture_on_its_discretized_arm() -> None:
    """Issue 20's model mismatch, the reason for ``gains.STIFFNESS_FLOOR``: the Sec. VII arm's
    model identified from its 48-joint ``DiscretizedArm`` holds the posture reference (24)
    under the default controller within 1 mm of tip error over [5, 6] s (at the largest;
    0.88 mm over [5, 7] s), where the time constant's rule alone (``stiffness_floor=0``,
    ``K_P = 0`` on this arm) leaves several mm: the integral cannot follow a model error that
    turns with the reference."""
    import functools

    from pcc_pin.control.trajectories import posture_reference
    from pcc_pin.identification import identify_from_steps

    nominal = load_arm("katzschmann2019")
    plant = DiscretizedArm(n_segments=3, length=nominal.lengths, mass=nominal.masses,
                           links_per_segment=6, base=nominal.base,
                           gravity=nominal.gravity_vector, stiffness=6 * nominal.stiffnesses,
                           damping=6 * nominal.dampings)
    arm = identify_from_steps(plant, nominal, gain=1.0).arm
    ref = functools.partial(posture_reference, n_segments=3, coordinates=arm.coordinates)
    errors = []
    for floor in (None, 0.0):
        plant.reset()
        ctl = PccController(arm) if floor is None else PccController(arm, stiffness_floor=floor)
        log = run_closed_loop(plant, arm, ref, 6.0, pipeline=ControlPipeline(
            arm, ref, controller=ctl), progress=False)
        errors.append(float(log.tip_error[log.window(5.0)].max()))
    assert errors[0] < 1e-3 and errors[1] > 3 * errors[0], errors
