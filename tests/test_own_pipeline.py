"""A controller of the user's own on the rig: ``run_hardware(config, pipeline=...)`` runs the
object ``run_closed_loop(..., pipeline=...)`` ran in simulation, through the same watchdog,
limits, chamber allocation and log.

References: the simulated closed loop with the same law on an identical plant (the dry run's
frames and pressures, with chambers wide enough that nothing saturates: their moments are the
commands), the example's law (``examples/own_controller.py``: a PD on the curvature vectors,
not the package's controller), and the CSV valves' own file (what reached the valves).
"""

from __future__ import annotations

import copy
import math
import runpy
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pcc_pin import PCCPlant, SoftArm, run_closed_loop
from pcc_pin.control.observer import MomentumObserver, ObservedPipeline
from pcc_pin.control.pipeline import ControlPipeline, Tick
from pcc_pin.control.trajectories import posture_reference
from pcc_pin.errors import InputError, SafetyStop
from pcc_pin.hardware.config import parse_config
from pcc_pin.hardware.pipelines import own_pipeline
from pcc_pin.hardware.rig import run_hardware
from pcc_pin.hardware.valves.backends import read_csv_pressures

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RNG = np.random.default_rng(20261225)


#: The example's law (``examples/own_controller.py``): a PD on the curvature vectors around the
#: model's G and K (not controller (17)), its target ramped in over 1 s.
CurvaturePD = runpy.run_path(str(EXAMPLES / "own_controller.py"))["CurvaturePD"]


class Faulty:
    """A law that commands ``value`` [N m] in every entry from ``after`` [s] on (a user's
    bug)."""

    def __init__(self, law: object, after: float, value: float) -> None:
        self.law, self.arm, self.after, self.value = law, law.arm, after, value

    def tick(self, t: float, frames, stamp: float | None = None) -> Tick:  # noqa: ANN001
        tick = self.law.tick(t, frames, stamp)
        return replace(tick, tau_a=np.full_like(tick.tau_a, self.value)) if t >= self.after \
            else tick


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


def _law(arm) -> CurvaturePD:  # noqa: ANN001
    c_des = RNG.uniform(-0.3, 0.3, arm.nq)
    # the stiffness doubled, a little damping added to the arm's own (the point-mass arm's
    # light modes leave a sampled derivative gain little room: the paper's 0.002 N m s/rad)
    return CurvaturePD(arm, c_des, kp=float(arm.stiffnesses.max()), kd=0.002)


def test_the_rig_runs_the_pipeline_simulation_ran(tmp_path: Path) -> None:
    cfg = _config(tmp_path)
    arm = cfg.arm
    law = _law(arm)
    twin = CurvaturePD(arm, law.c_des, law.kp, law.kd)  # the same law, its own estimator
    sim = run_closed_loop(PCCPlant(arm, max_step=1e-3), arm, None, 2.0, 500.0, pipeline=twin,
                          progress=False)
    rig = run_hardware(cfg, dry_run=True, csv_path=tmp_path / "valves.csv", pipeline=law)
    assert rig.meta["pipeline"].endswith(".CurvaturePD")
    assert not rig.saturated.any() and rig.t.size == sim.t.size == 1000
    for name in ("q", "dq", "tip", "tau_a"):
        np.testing.assert_allclose(getattr(rig, name), getattr(sim, name), rtol=0, atol=1e-9,
                                   err_msg=name)
    # the law takes the arm to its posture (not a vacuous match): the tip follows its target
    moved = np.linalg.norm(rig.tip_des[-1] - rig.tip_des[0])
    assert np.linalg.norm(rig.tip[-1] - rig.tip_des[-1]) < 0.1 * moved
    t, p = read_csv_pressures(tmp_path / "valves.csv")
    achieved = np.array([cfg.layout.moments(row) for row in p[: rig.t.size]])
    np.testing.assert_allclose(achieved, rig.tau_a, rtol=0, atol=1e-9)


@pytest.mark.parametrize("bad, why", [(math.nan, "non-finite controller output"),
                                      (50.0, "above max_moment 10 N m")])
def test_the_watchdog_holds_the_pipeline_as_its_own(bad: float, why: str, tmp_path: Path
                                                     ) -> None:
    """A user's law that commands NaN or 50 N m (max_moment 10) at 0.2 s: stopped, nothing of
    it reaches the valves, which end vented."""
    cfg = _config(tmp_path)
    with pytest.raises(SafetyStop, match=why) as info:
        run_hardware(cfg, dry_run=True, csv_path=tmp_path / "valves.csv",
                     pipeline=Faulty(_law(cfg.arm), 0.2, bad))
    log = info.value.log
    assert log.t.size == 100  # the ticks before the bad one
    t, p = read_csv_pressures(tmp_path / "valves.csv")
    assert p.shape[0] == 101 and (p[-1] == 0.0).all()  # 100 commands, then the vent
    np.testing.assert_array_equal(p[:100], log.pressures)  # the sent ones are the good ticks'


def test_the_pipelines_tip_force_is_observed_and_limited(tmp_path: Path) -> None:
    """With a finite loop.max_tip_force the user's law is observed at the loop's rate, as the
    configuration's own: its tip force is logged, and a limit below its peak stops the run
    there (the same law on the same arm: the same estimates)."""
    cfg = _config(tmp_path, max_tip_force=5.0)
    law = _law(cfg.arm)
    free = run_hardware(cfg, dry_run=True, csv_path=tmp_path / "valves.csv", pipeline=law)
    force = np.linalg.norm(free.force, axis=1)
    # no contact: near 0 but for the start (the estimate's first differences)
    assert np.isfinite(force).all() and np.median(force) < 0.01 < force.max()
    limit = 0.5 * float(force.max())
    tight = replace(cfg, loop=replace(cfg.loop, max_tip_force=limit))
    with pytest.raises(SafetyStop, match=r"above loop.max_tip_force \(") as info:
        run_hardware(tight, dry_run=True, csv_path=tmp_path / "valves.csv",
                     pipeline=CurvaturePD(cfg.arm, law.c_des, law.kp, law.kd))
    assert info.value.log.t.size == int(np.argmax(force > limit))  # at the first tick above


def _refused(cfg, pipeline: object, tmp_path: Path, message: str) -> None:  # noqa: ANN001
    with pytest.raises(InputError, match=message):
        run_hardware(cfg, dry_run=True, csv_path=tmp_path / "valves.csv",
                     log_path=tmp_path / "r.log", pipeline=pipeline)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no valves file, no log


def test_a_pipeline_for_another_arm_or_rate_is_refused_before_anything_opens(tmp_path: Path
                                                                             ) -> None:
    cfg = _config(tmp_path)
    arm = cfg.arm
    two = SoftArm(2, 0.1, 0.1, 0.6, 0.03, base=arm.base, coordinates="theta_xy")
    _refused(cfg, _law(two), tmp_path, r"^pipeline.arm: its segments differ from the "
             r"configured arm's \(2 segments in theta_xy against 3 in theta_xy;")
    _refused(cfg, _law(arm.with_coordinates("phi_theta")), tmp_path,
             r"^pipeline.arm: its coordinates differ")
    _refused(cfg, _law(arm.replace(base=np.eye(4))), tmp_path,  # upright, the rig hangs
             r"^pipeline.arm: its base differ")
    _refused(cfg, ControlPipeline(arm, lambda t: posture_reference(t, 3)), tmp_path,
             r"^the controller was designed for 1000 Hz but the loop runs at 500 Hz")
    _refused(cfg, object(), tmp_path, r"^pipeline: expected an object with arm")


def test_the_example_runs_its_law_the_same_in_simulation_and_on_the_dry_run(capsys) -> None:
    runpy.run_path(str(EXAMPLES / "own_controller.py"), run_name="__main__")
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("simulation: tip ") and lines[1].startswith("dry run: tip ")
    assert lines[0].split(": ", 1)[1] == lines[1].split(": ", 1)[1]  # tip and peak as printed
    assert "deadline misses" in "\n".join(lines[2:])  # the rig's own summary follows


def test_the_rigs_observer_keeps_no_rows_and_observes_the_same(tmp_path: Path) -> None:
    """On the rig the observer's rows are not kept (the log has the force: a long run's memory
    stays constant); it observes what one that keeps them does."""
    cfg = _config(tmp_path, max_tip_force=5.0)
    law = _law(cfg.arm)
    rig_pipe = own_pipeline(cfg, law)
    kept = ObservedPipeline(CurvaturePD(cfg.arm, law.c_des, law.kp, law.kd),
                            MomentumObserver(cfg.arm, rate_hz=500.0))
    logs = [run_closed_loop(PCCPlant(cfg.arm, max_step=1e-3), cfg.arm, None, 0.4, 500.0,
                            pipeline=p, progress=False) for p in (rig_pipe, kept)]
    np.testing.assert_array_equal(logs[0].force, logs[1].force)
    assert np.isfinite(logs[0].force).all() and kept.record().t.size == 200
    with pytest.raises(InputError, match="keep=False"):
        rig_pipe.record()
