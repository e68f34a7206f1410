"""A controller of the user's own on the rig: ``run_hardware(config, pipeline=...)`` runs the
object ``run_closed_loop(..., pipeline=...)`` ran in simulation, through the same watchdog,
limits, chamber allocation and log.

References: the simulated closed loop with the same law on an identical plant (the dry run's
frames and pressures, with chambers wide enough that nothing saturates: their moments are the
commands), a law written out here with numpy from the model's ``G``, ``K``, ``A`` (not the
package's controller), and the CSV valves' own file (what reached the valves).
"""

from __future__ import annotations

import copy
import math
import runpy
import sys
from pathlib import Path

import numpy as np
import pytest

from pcc_pin import PCCPlant, SoftArm, run_closed_loop
from pcc_pin.control.estimation import ConfigurationEstimator
from pcc_pin.control.pipeline import Tick
from pcc_pin.errors import InputError, SafetyStop
from pcc_pin.hardware.config import parse_config
from pcc_pin.hardware.rig import run_hardware
from pcc_pin.hardware.valves.backends import read_csv_pressures

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RNG = np.random.default_rng(20261225)


class CurvaturePD:
    """``A(c) tau = G(c) + K c + kp (c_d - c) - kd dc`` on the curvature vectors from the
    package's estimator (a user's law: not controller (17)); after ``bad_after`` [s] it
    commands ``bad`` instead (a user's bug)."""

    def __init__(self, arm, c_des: np.ndarray, kp: float, kd: float,  # noqa: ANN001
                 bad_after: float = math.inf, bad: float = math.nan) -> None:
        self.arm, self.c_des, self.kp, self.kd = arm, c_des, kp, kd
        self.xy = arm.with_coordinates("theta_xy")
        self.estimator = ConfigurationEstimator.for_arm(arm)
        self.bad_after, self.bad = bad_after, bad
        self.q_des = arm.chart.from_curvature(c_des)

    def tick(self, t: float, frames, stamp: float | None = None) -> Tick:  # noqa: ANN001
        e = self.estimator.estimate(t if stamp is None else stamp, frames)
        s = self.xy.evaluate(e.c, e.dc)
        u = s.G + s.K @ e.c + self.kp * (self.c_des - e.c) - self.kd * e.dc
        tau = np.linalg.solve(s.A, u)
        if t >= self.bad_after:
            tau = np.full_like(tau, self.bad)
        zero = np.zeros(self.arm.nq)
        return Tick(e.q, e.dq, self.q_des, zero, zero, e.tip, self.arm.tip(self.q_des), tau)


def _config(tmp_path: Path, **loop: object):  # noqa: ANN202 - a Config
    raw = copy.deepcopy(tomllib.loads((EXAMPLES / "dry_run.toml").read_text()))
    raw["arm"]["coordinates"] = "theta_xy"
    raw["arm"]["length"] = float(RNG.uniform(0.08, 0.16))
    raw["arm"]["damping"] = float(RNG.uniform(0.02, 0.06))
    raw["controller"] = {}
    raw["chambers"].update(alpha=5.0, p_max=10.0)  # wide: nothing saturates
    raw["loop"].update(rate_hz=500, duration=2.0, realtime=False, max_pressure=10.0,
                       max_slew_bar_per_s=1e5, **loop)
    raw["frames"]["max_step"] = 1e-3
    raw["backend"]["path"] = str(tmp_path / "valves.csv")
    return parse_config(raw, base_dir=tmp_path)


def _law(arm, **bad: float) -> CurvaturePD:  # noqa: ANN001
    c_des = RNG.uniform(-0.3, 0.3, arm.nq)
    # the stiffness doubled, a little damping added to the arm's own (the point-mass arm's
    # light modes leave a sampled derivative gain little room: the paper's 0.002 N m s/rad)
    return CurvaturePD(arm, c_des, kp=float(arm.stiffnesses.max()), kd=0.002, **bad)


def test_the_rig_runs_the_pipeline_simulation_ran(tmp_path: Path) -> None:
    cfg = _config(tmp_path)
    arm = cfg.arm
    law = _law(arm)
    twin = CurvaturePD(arm, law.c_des, law.kp, law.kd)  # the same law, its own estimator
    sim = run_closed_loop(PCCPlant(arm, max_step=1e-3), arm, None, 2.0, 500.0, pipeline=twin,
                          progress=False)
    rig = run_hardware(cfg, dry_run=True, csv_path=tmp_path / "valves.csv", pipeline=law)
    assert rig.meta["pipeline"].endswith("test_own_pipeline.CurvaturePD")
    assert not rig.saturated.any() and rig.t.size == sim.t.size == 1000
    for name in ("q", "dq", "tip", "tau_a"):
        np.testing.assert_allclose(getattr(rig, name), getattr(sim, name), rtol=0, atol=1e-9,
                                   err_msg=name)
    # the law takes the arm to its posture (not a vacuous match): the tip's error shrinks
    error = np.linalg.norm(rig.tip - rig.tip_des, axis=1)
    assert error[-1] < 0.1 * error[0]
    t, p = read_csv_pressures(tmp_path / "valves.csv")
    achieved = np.array([cfg.layout.moments(row) for row in p[: rig.t.size]])
    np.testing.assert_allclose(achieved, rig.tau_a, rtol=0, atol=1e-9)


@pytest.mark.parametrize("bad", [math.nan, 50.0])
def test_the_watchdog_holds_the_pipeline_as_its_own(bad: float, tmp_path: Path) -> None:
    """A user's law that commands NaN or 50 N m (max_moment 10) at 0.2 s: stopped, nothing of
    it reaches the valves, which end vented."""
    cfg = _config(tmp_path)
    with pytest.raises(SafetyStop, match="non-finite|max_moment") as info:
        run_hardware(cfg, dry_run=True, csv_path=tmp_path / "valves.csv",
                     pipeline=_law(cfg.arm, bad_after=0.2, bad=bad))
    assert info.value.log.t.size == 100  # the ticks before the bad one
    t, p = read_csv_pressures(tmp_path / "valves.csv")
    assert np.isfinite(p).all() and p.max() <= 10.0
    assert (p[-1] == 0.0).all() and p.shape[0] == 101  # 100 commands, then the vent


def test_a_pipeline_for_another_arm_is_refused_before_anything_opens(tmp_path: Path) -> None:
    cfg = _config(tmp_path)
    two = _law(SoftArm(2, 0.1, 0.1, 0.6, 0.03, base=cfg.arm.base, coordinates="theta_xy"))
    with pytest.raises(InputError, match=r"^pipeline.arm: 2 segments in theta_xy \(2 "
                       r"coordinates each\), the configured arm 3 segments"):
        run_hardware(cfg, dry_run=True, csv_path=tmp_path / "valves.csv",
                     log_path=tmp_path / "r.log", pipeline=two)
    with pytest.raises(InputError, match=r"^pipeline: expected an object with arm"):
        run_hardware(cfg, dry_run=True, csv_path=tmp_path / "valves.csv", pipeline=object())
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no valves file, no log


def test_the_example_runs_its_law_the_same_in_simulation_and_on_the_dry_run(capsys) -> None:
    runpy.run_path(str(EXAMPLES / "own_controller.py"), run_name="__main__")
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("simulation: tip ") and lines[1].startswith("dry run: tip ")
    assert lines[0].split(": ", 1)[1] == lines[1].split(": ", 1)[1]  # tip and peak as printed
    assert "deadline misses" in "\n".join(lines[2:])  # the rig's own summary follows
