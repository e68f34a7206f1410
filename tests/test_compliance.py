"""Compliance of the default controller (issue 20): the static tip stiffness it reports against a
static tip force held on its own PCCPlant, the integral action's bound at rest, and the
quasi-static rule of the gains against the sampled loop (arms drawn on fixed seeds, not picked)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from pcc_pin import SoftArm
from pcc_pin.control.controller import PccController
from pcc_pin.control.feedback import softest_direction
from pcc_pin.control.gains import QS_SHARE, STIFFNESS_FLOOR, default_gains
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.stability import LoopModel
from pcc_pin.errors import InputError
from pcc_pin.sim import PCCPlant

_spec = importlib.util.spec_from_file_location(
    "robustness", Path(__file__).resolve().parents[1] / "scripts" / "robustness.py")
robustness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(robustness)  # type: ignore[union-attr]

RATE = 200.0


def _hold(arm: SoftArm, ctl: PccController, c0: np.ndarray, force: np.ndarray,
          duration: float) -> np.ndarray:
    """Hold the posture ``c0`` (curvature vectors) from rest there with a constant tip force
    ``force`` [N] on the arm's own PCCPlant; the tip's displacement [m] at the end."""
    q0 = arm.chart.from_curvature(c0)
    z = np.zeros(arm.nq)
    plant = PCCPlant(arm, tip_force=force)
    plant.set_state(c0, z)
    pipe = ControlPipeline(arm, lambda t: (q0, z, z), controller=ctl, rate_hz=RATE)
    dt = 1.0 / RATE
    for k in range(round(duration * RATE)):
        tick = pipe.tick(k * dt, plant.frames())
        plant.apply(tick.tau_a)
        plant.step(dt)
    return plant.frames()[-1][:3, 3] - arm.frames(q0)[-1][:3, 3]


@pytest.mark.parametrize("seed", [41, 42])
def test_reported_tip_stiffness_is_what_a_static_tip_force_meets(seed: int) -> None:
    """Without the integral the tip moves by ``F u / k`` under a force ``F`` along the
    reported softest direction ``u`` (``k`` the reported stiffness), in that direction, and
    a force across it meets a stiffness of at least ``k``."""
    rng = np.random.default_rng(seed)
    arm = robustness.random_arm(rng, ("theta_xy", "phi_theta")[seed % 2])
    c0 = np.column_stack([rng.uniform(0.1, 0.3, arm.n_segments),
                          rng.uniform(-0.1, 0.1, arm.n_segments)]).ravel()
    ctl = PccController(arm, rate_hz=RATE, integral=False)
    k, _ = ctl.tip_stiffness(c0)
    k_again, u = softest_direction(ctl.joint_stiffness(c0), arm.with_coordinates(
        "theta_xy").tip_jacobian(c0))
    assert k_again == k
    F = 2e-3 * float(arm.lengths.sum()) * k  # a deflection of 0.2 % of the length
    tau = ctl.figures().time_constant
    dp = _hold(arm, ctl, c0, F * u, 12 * tau)
    assert np.linalg.norm(dp) == pytest.approx(F / k, rel=0.02)
    assert abs(dp @ u) / np.linalg.norm(dp) > 0.999
    across = np.cross(u, rng.normal(size=3))
    across /= np.linalg.norm(across)
    dq = _hold(arm, ctl, c0, F * across, 12 * tau)
    assert np.linalg.norm(dq) < 1.02 * F / k


def test_integral_action_removes_a_lasting_tip_force_within_its_bound() -> None:
    """With the integral (the default) a tip force below :meth:`integral_tip_force` leaves no
    lasting deflection (static stiffness infinite), where the PD alone gives ``F / k``."""
    rng = np.random.default_rng(43)
    arm = robustness.random_arm(rng)
    ctl = PccController(arm, rate_hz=RATE)
    assert ctl.integral is not None
    c0 = np.zeros(arm.nq)
    k, _ = ctl.tip_stiffness()
    u = softest_direction(ctl.joint_stiffness(c0), arm.tip_jacobian(c0))[1]
    F = 0.5 * ctl.integral_tip_force()
    dp = _hold(arm, ctl, c0, F * u, 10 * ctl.integral.integral_time)
    assert np.linalg.norm(dp) < 0.02 * F / k
    assert f"at rest infinite up to {ctl.integral_tip_force():.3g} N" in ctl.report()


@pytest.mark.parametrize("beta_over_k", [0.3, 0.1])
def test_quasi_static_rule_places_the_mode_at_its_share_of_the_time_constant(
        beta_over_k: float) -> None:
    """A light segment (all its modes quasi-static between ticks, hanging: the feed-forward
    holds gravity) with (17) alone under the rule's gains for ``time_constant`` decays with
    ``QS_SHARE time_constant`` where its own ``beta (1 + 1/g) / k`` is slower, with that
    (``K_P = 0``) where it is faster: the sampled loop's exact spectrum against the closed
    form. The default floor ``STIFFNESS_FLOOR k`` raises the softer of the two only."""
    k, tc = 2.0, 0.3
    arm = SoftArm(1, 0.05, 0.02, k, beta_over_k * k, base=robustness.hanging_base())
    kp, kd = default_gains(arm, RATE, time_constant=tc, stiffness_floor=0.0)
    want = min(QS_SHARE * tc, 1.5 * beta_over_k)  # the rule's g = 2: beta (1 + 1/2) / k
    assert (kp.min() > 0) == (1.5 * beta_over_k > QS_SHARE * tc)
    got = LoopModel(arm, RATE).figures(kp, kd).time_constant
    assert got == pytest.approx(want, rel=0.03)
    floored = default_gains(arm, RATE, time_constant=tc)[0]
    # the radial gain is K_P (phi_theta: the tangential one carries k on top)
    np.testing.assert_allclose(floored[1::2], np.maximum(kp[1::2], STIFFNESS_FLOOR * k),
                               rtol=1e-12)
    np.testing.assert_allclose(floored[0::2] - floored[1::2], kp[0::2] - kp[1::2], rtol=1e-12)
    assert np.array_equal(PccController(arm, rate_hz=RATE).kp, floored)  # the default


def test_time_constant_out_of_range_is_refused() -> None:
    arm = SoftArm(2, 0.1, 0.05, 1.0, 0.05)
    with pytest.raises(InputError, match="time_constant"):
        PccController(arm, time_constant=0.0)
    with pytest.raises(InputError, match="time_constant"):
        default_gains(arm, 1000.0, time_constant=float("inf"))


def test_the_run_prints_the_tip_stiffness(tmp_path: Path) -> None:
    """``pcc-pin run --dry-run`` names the static tip stiffness and the integral's bound of
    the controller it runs, as ``PccController.report()`` does."""
    from pcc_pin.hardware.commands import main_run
    from pcc_pin.hardware.config import load_config

    lines: list[str] = []
    path = Path(__file__).resolve().parents[1] / "examples" / "dry_run.toml"
    assert main_run(path, dry_run=True, duration=0.05, csv_path=tmp_path / "p.csv",
                    out=lines.append) == 0
    ctl = load_config(path).make_controller()
    want = ctl.stiffness_report()
    assert want in lines and want in ctl.report()
    assert "N/m for times below tau_I; at rest infinite up to" in want
