"""A learned linear residual on the rig: ``[controller] kind = "policy"`` through the hardware
loop's dry run (allocation, checks, watchdog), and the residual's own formula."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from pcc_pin import PCCPlant, load_arm
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.policy import LinearResidual, ResidualPipeline
from pcc_pin.errors import ConfigError, InputError
from pcc_pin.hardware.config import parse_config
from pcc_pin.hardware.pipelines import make_pipeline
from pcc_pin.hardware.rig import run_hardware
from pcc_pin.model.presets import hanging_base

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _raw(**controller: object) -> dict:
    raw = tomllib.loads((EXAMPLES / "policy_dry_run.toml").read_text())
    raw["controller"] = {k: v for k, v in raw["controller"].items()
                         if k not in ("kind", "policy")} | controller
    raw["loop"]["duration"] = 1.2
    raw["reference"]["path"] = str(EXAMPLES / "policy_target.csv")
    return raw


def test_a_zero_policy_is_the_default_controller_on_the_dry_run(tmp_path: Path) -> None:
    """Through the whole hardware loop: a zero residual sends the very pressures of
    ``kind = "pcc"``; the example's trained residual runs through the same watchdog and
    changes them."""
    LinearResidual(np.zeros((6, 15)), np.ones(6)).save(tmp_path / "zero.npz")
    logs = {}
    # a policy's default feedback is (17) alone: the same as kind = "pcc" with "paper"
    for name, ctl in (("pcc", {"feedback": "paper"}),
                      ("zero", {"kind": "policy", "policy": "zero.npz"}),
                      ("trained", {"kind": "policy",
                                   "policy": str(EXAMPLES / "reach_policy.npz")})):
        cfg = parse_config(_raw(**ctl), base_dir=tmp_path)
        logs[name] = run_hardware(cfg, dry_run=True)
    assert logs["zero"].pressures.tobytes() == logs["pcc"].pressures.tobytes()
    assert logs["trained"].pressures.shape == logs["pcc"].pressures.shape
    assert not np.array_equal(logs["trained"].pressures, logs["pcc"].pressures)
    assert np.abs(logs["trained"].tip - logs["trained"].tip_des)[-1].max() < 0.02  # tracks


def test_a_policy_under_a_tip_force_limit_is_observed(tmp_path: Path) -> None:
    """A finite loop.max_tip_force observes the residual's pipeline too (it has no controller
    of its own: that raised AttributeError, an internal error, before the first tick); the
    commands are those of the same policy unobserved."""
    raw = _raw(kind="policy", policy=str(EXAMPLES / "reach_policy.npz"))
    plain = run_hardware(parse_config(raw, base_dir=tmp_path), dry_run=True)
    raw["loop"]["max_tip_force"] = 5.0
    observed = run_hardware(parse_config(raw, base_dir=tmp_path), dry_run=True)
    assert observed.pressures.tobytes() == plain.pressures.tobytes()
    assert np.isnan(plain.force).all() and np.isfinite(observed.force).all()


def test_the_residual_is_its_formula() -> None:
    """``tau = tau_17 + clip(tau_max W phi)``, ``phi = [c, dc / 10, R0^T (tip - tip_d) / L]``,
    written here from the estimator's values, on a hanging arm (R0 not the identity) with a
    random policy whose clip binds on some entries."""
    arm = load_arm("katzschmann2019", base=hanging_base(), coordinates="theta_xy")
    rng = np.random.default_rng(3)
    policy = LinearResidual(rng.normal(0, 2.0, (6, 15)), rng.uniform(0.05, 0.2, 6))
    target = arm.tip(np.array([0.3, -0.2, 0.4, 0.1, -0.2, 0.3]))

    def ref(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return target, np.zeros(3), np.zeros(3)

    plain = ControlPipeline(arm, ref, rate_hz=100.0, blend_time=0.3)
    learned = ResidualPipeline(ControlPipeline(arm, ref, rate_hz=100.0, blend_time=0.3),
                               policy)
    plant = PCCPlant(arm)
    R0 = arm.base[:3, :3]
    clipped = 0
    for k in range(40):
        frames = plant.frames()
        a, b = plain.tick(0.01 * k, frames), learned.tick(0.01 * k, frames)
        est = plain.estimator
        phi = np.concatenate([est.c, est.dc / 10.0, R0.T @ (a.tip - a.tip_des) / 0.33])
        u = policy.tau_max * (policy.W @ phi)
        clipped += int((np.abs(u) > policy.tau_max).sum())
        np.testing.assert_allclose(b.tau_a - a.tau_a, np.clip(u, -policy.tau_max,
                                                               policy.tau_max), atol=1e-12)
        plant.apply(a.tau_a)
        plant.step(0.01)
    assert clipped > 0


def test_bad_policies_are_refused_before_anything_opens(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="controller.policy"):
        parse_config(_raw(kind="policy"), base_dir=tmp_path)
    with pytest.raises(ConfigError, match="controller.policy.*not a linear residual"):
        run_hardware(parse_config(_raw(kind="policy", policy="missing.npz"),
                                  base_dir=tmp_path), dry_run=True)
    LinearResidual(np.zeros((4, 11)), np.ones(4)).save(tmp_path / "two.npz")
    with pytest.raises(ConfigError, match="controller.policy.*2 segments"):
        make_pipeline(parse_config(_raw(kind="policy", policy="two.npz"), base_dir=tmp_path))
    with pytest.raises(InputError, match=r"W \(2n, 4n \+ 3\)"):
        LinearResidual(np.zeros((6, 14)), np.ones(6))
