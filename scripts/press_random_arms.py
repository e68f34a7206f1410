"""Random arms pressing 0.5 N on a plane and sliding 2 cm at 1 cm/s under HybridForceControl.

    python scripts/press_random_arms.py [--arms 3] [--seed 0] [--first 0] [--force-proportional K]
                                        [--force-bandwidth W] [--cutoff-hz F] [--no-mode-damping]
                                        [--no-touch-limit]

Arms of the settling issue's ranges (:class:`~pcc_pin.studies.grids.ArmRanges`, two segments or
more: the force law needs a tip Jacobian of rank 3), each bent at rest by a random posture
(0.3-0.7 rad per segment, random directions) held by the controller; the tip approaches the
plane (1 cm beyond its ball) at 45 degrees between its own axis and the direction in which the
arm is most compliant at the tip (the largest eigenvector of ``J K^-1 J^T``, made normal to
the axis): a posture that can press, touching with the tip ball first, at
:func:`~pcc_pin.control.contact_mode.mode_touch_speed` at the touch-down's posture (the
contact mode's inertia and the approach's drive through the arm's own damping: an impact
peaking at most at the set force; the posture :func:`~.contact_mode.approach_posture`'s, with
HybridForceControl's IK, on the approach planned at the rest posture's speed;
``--no-touch-limit``: at the approach's own ~17 mm/s).
The slide is along the plane. A posture is drawn again (from the same stream, up to
``POSTURE_TRIES``) where there is no press to test: the plane cuts the bent arm at rest, or the
task's path leaves the arm's reach (``check_reach``: a press 1 cm beyond a tip near the arm's
full reach, which no inextensible arm of that length gets to).
Plant steps of 0.5 ms: at 1 ms the plant's own integration error on heavy random arms reads
in the observer as up to ~0.07 N, above the contact detector's 0.05 N.
The force loop's gains are HybridForceControl's own (derived at touch-down from the observer's
bandwidth and the contact's stiffness and damping) unless given, as its estimator's velocity
cutoff (``interaction.velocity_cutoff``). ``draw`` and ``press`` are for per-draw diagnosis.

**Stable** (:func:`verdict`, on the plant's summed normal contact force ``F``, set point
``F_d`` = 0.5 N) is what a user pressing expects, all of:

* bounded: ``F < 3 F_d`` throughout (touch-down and lift-off included);
* settled after touch-down: ``|F - F_d| <= 10 %`` of ``F_d`` over the last 0.5 s of the
  press before the slide (the force ramp is 0.3 s);
* held while sliding: ``|F - F_d| <= 10 %`` at every control tick from the start of the slide's
  speed ramp to the end of its stop (so no lost contact and no oscillation above 10 %);
* lifted off: ``F = 0`` over the last 0.2 s.

The first criterion a run misses is printed in its place ("bounce/oscillation" where the
force touched 0 while sliding). The done-when's tighter figures are printed beside it: the
touch-down peak (the issue's 2x) and the slide's worst error (5 % on the Sec. VI arm).
Prints per arm the verdict or the divergence, "refused" where HybridForceControl's checks
before the run raise (the contact phase's plan loads the force law's normal row above what it
covers, or the arm is stiffer along the normal than the contact, or the plan's body comes
within the contact's depth of the plane: :func:`~pcc_pin.control.press_check.check_press`),
or that the draw is invalid (no posture drawn had a press to test), the
peak normal force and the touch-down's (measured on the plant), the worst deviation from
0.5 N after the touch-down's settling and while sliding, the wall time.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

import numpy as np

from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.contact_mode import planned_touch_speed
from pcc_pin.control.estimation import ConfigurationEstimator
from pcc_pin.control.force_task import ForceTask, press_and_slide
from pcc_pin.control.ik import TipIK, check_reach
from pcc_pin.control.interaction import IK_KD, IK_KP, HybridForceControl
from pcc_pin.errors import ContactError, InputError, PccPinError
from pcc_pin.model.arm import SoftArm
from pcc_pin.sim import scene as sc
from pcc_pin.sim.pcc_plant import PCCPlant
from pcc_pin.studies.grids import ArmRanges, random_arm

FORCE, DISTANCE = 0.5, 0.02  # [N], [m]
POSTURE_TRIES = 10  # postures drawn for an arm before its draw is reported invalid
BOUND, TOLERANCE, SETTLE = 3.0, 0.10, 0.5  # x F_d, of F_d, [s] before the slide: "stable"


@dataclass
class Draw:
    """Arm ``i`` of ``seed``: the arm, its rest posture ``c0``, the plant (None: no posture
    drawn had a press to test, the last one's reason in ``why``) and the task."""

    arm: SoftArm
    c0: np.ndarray
    plant: PCCPlant | None
    task: ForceTask
    why: str = ""
    tries: int = 1

    t_slide: float = 2.5

    @staticmethod
    def slide_start(task: ForceTask, keywords: dict) -> float:
        """The slide's start [s] of ``press_and_slide(..., **keywords)``'s ``task``: its
        approach, settle and ramp times and the slide counted back from the task's end."""
        k = {"approach_time": 1.5, "settle_time": 1.0, "ramp_time": 0.5, "distance": DISTANCE,
             "speed": 0.01, **keywords}
        return (task.duration - k["approach_time"] - k["distance"] / k["speed"]
                - 2 * k["ramp_time"] - k["settle_time"])


def draw(seed: int, i: int, limit_touch: bool = True, **keywords: float) -> Draw:
    """The draw of the module docstring (``keywords``: :func:`press_and_slide`'s); a
    posture with no press to test (the plane cuts the arm at rest, the task leaves its reach)
    is drawn again from the same stream, up to ``POSTURE_TRIES`` postures (a draw that had a
    press to test at its first posture is the one it always was); ``tries`` says how many were
    drawn. ``limit_touch``: the
    approach meets the plane at
    :func:`~pcc_pin.control.contact_mode.mode_touch_speed` (False: at its own ~17 mm/s)."""
    rng = np.random.default_rng([seed, i])
    arm = random_arm(rng, ArmRanges(segments=(2, 6))).build(coordinates="theta_xy")
    n = arm.n_segments
    for tries in range(1, POSTURE_TRIES + 1):
        th, ph = rng.uniform(0.3, 0.7, n), rng.uniform(-math.pi, math.pi, n)
        c0 = np.column_stack([th * np.cos(ph), th * np.sin(ph)]).ravel()
        T = arm.frames(c0)[-1]
        axis = T[:3, 2]
        J = arm.tip_jacobian(c0)
        u = np.linalg.eigh(J @ np.linalg.solve(arm.stiffness_matrix(), J.T))[1][:, -1]
        u = u - (u @ axis) * axis
        a = axis + u / np.linalg.norm(u)
        a /= np.linalg.norm(a)
        r, h = float(arm.radii[-1]), 0.01
        p0 = T[:3, 3]
        scene = sc.Scene([sc.plane(p0 + (h + r) * a, -a)])
        plant = PCCPlant(arm, 5e-4, scene=scene, record_contacts=True)
        plant.set_state(c0, np.zeros(arm.nq))

        normal, along = -a, np.cross(a, u)

        def plan(v_t: float | None, p0: np.ndarray = p0, normal: np.ndarray = normal,
                 along: np.ndarray = along) -> ForceTask:
            return press_and_slide(p0, normal, along, FORCE,
                                   **{"distance": DISTANCE, "touch_speed": v_t, **keywords})

        v_t = None
        try:
            if limit_touch:
                v_t = planned_touch_speed(arm, c0, normal, FORCE, plan,
                                          TipIK(arm, kp=IK_KP, kd=IK_KD))
        except ContactError:  # stiffer along the normal than the contact: check_press refuses
            v_t = None
        task = plan(v_t)
        touching = plant.contacts()
        if len(touching):
            why = f"the plane cuts segments {sorted(set(touching.segment.tolist()))} at rest"
            continue
        try:  # HybridForceControl's IK has check_reach's own limits
            check_reach(arm, task.path, task.duration)
        except InputError as exc:
            why = f"the task leaves the arm's reach ({str(exc)[:60]}...)"
            continue
        return Draw(arm, c0, plant, task, tries=tries, t_slide=Draw.slide_start(task, keywords))
    return Draw(arm, c0, None, task, why, tries)


def plant_force(plant: PCCPlant) -> tuple[np.ndarray, np.ndarray]:
    """The plant's ticks [s] and its total normal contact force [N] at each."""
    rec = plant.contact_record.arrays()
    ticks = rec["ticks"]
    F = np.zeros(ticks.size)
    np.add.at(F, np.searchsorted(ticks, rec["time"]), rec["normal_force"])
    return ticks, F


def verdict(ticks: np.ndarray, F: np.ndarray, distance: float = DISTANCE,
            t_slide: float = 2.5) -> tuple[str, float, float, float, float]:
    """``(verdict, peak, touch-down peak, settle worst, slide worst)`` of the module
    docstring's "stable" for the plant's ticks [s] and normal force ``F`` [N] (forces [N],
    worst errors [% of F_d]), the slide starting at ``t_slide`` [s]."""
    settle = (ticks >= t_slide - SETTLE) & (ticks < t_slide)
    slide = (ticks >= t_slide) & (ticks <= t_slide + distance / 0.01 + 0.5)
    err = 100.0 * np.abs(F - FORCE) / FORCE
    peak = float(F.max()) if F.size else math.nan
    touch = float(F[ticks < t_slide].max()) if (ticks < t_slide).any() else math.nan
    w_settle = float(err[settle].max()) if settle.any() else math.nan
    w_slide = float(err[slide].max()) if slide.any() else math.nan
    if not peak < BOUND * FORCE:
        why = f"unbounded (peak {peak / FORCE:.1f}x)"
    elif not w_settle <= 100 * TOLERANCE:
        why = "not settled after touch-down"
    elif not w_slide <= 100 * TOLERANCE:
        why = ("bounce/oscillation in the slide" if F[slide].min() <= 0.0
               else "off the set point in the slide")
    elif F[ticks >= ticks[-1] - 0.2].max() > 0.0:  # the last 0.2 s (one record a tick)
        why = "not lifted off"
    else:
        why = "stable"
    return why, peak, touch, w_settle, w_slide


def press(d: Draw, **gains: float | None) -> tuple[str, HybridForceControl, object]:
    """Run the draw's press (its plant must be set); the result's text ("ran" to the end,
    "refused: ..." or "failed: ..."), the pipeline and the loop's log (None where it refused
    before the first tick)."""
    cutoff = gains.pop("cutoff_hz", None)
    if cutoff is not None:
        gains["estimator"] = ConfigurationEstimator.for_arm(d.arm, cutoff_hz=cutoff)
    pipe = HybridForceControl(d.arm, d.task, start=d.c0, **gains)
    try:
        log = run_closed_loop(d.plant, d.arm, d.task.path, d.task.duration, pipeline=pipe,
                              progress=False)
        return "ran", pipe, log
    except PccPinError as exc:
        log = getattr(exc, "log", None)
        if log is None:  # refused before the first tick (check_reach, check_press)
            why = str(exc).splitlines()[0]
            return f"refused: {why[why.find(' m', 40) + 2:][:150].strip(',: ')}", pipe, None
        return f"failed: {str(exc).splitlines()[0][:80]}", pipe, log


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--first", type=int, default=0, help="the first arm drawn (default 0)")
    ap.add_argument("--force-proportional", type=float, default=None,
                    help="HybridForceControl's k_F (default its own, w_F / K_O)")
    ap.add_argument("--force-bandwidth", type=float, default=None,
                    help="HybridForceControl's w_F [1/s] (default its own)")
    ap.add_argument("--cutoff-hz", type=float, default=None,
                    help="the estimator's velocity low-pass [Hz] (default HybridForceControl's)")
    ap.add_argument("--no-touch-limit", action="store_true",
                    help="the approach at its own speed (no mode_touch_speed)")
    ap.add_argument("--no-mode-damping", action="store_true",
                    help="HybridForceControl(damp_mode=False): the settling damping alone")
    args = ap.parse_args()
    print("| arm | segments | length [m] | mass [kg] | result | peak [N] | touch-down peak [N] | "
          "settled worst [%] | slide worst [%] | wall [s] |\n"
          "|---|---|---|---|---|---|---|---|---|---|")
    for i in range(args.first, args.arms):
        d = draw(args.seed, i, not args.no_touch_limit)
        arm = d.arm
        head = (f"| {i}{'' if d.tries == 1 else f' (posture {d.tries})'} | {arm.n_segments} | "
                f"{arm.lengths.sum():.2f} | {arm.masses.sum():.2f} |")
        if d.plant is None:  # no posture drawn had a press to test
            print(f"{head} invalid draw, {d.tries} postures (the last: {d.why}) | - | - | 0 |",
                  flush=True)
            continue
        start = time.perf_counter()
        result, _, _ = press(d, force_proportional=args.force_proportional,
                          force_bandwidth=args.force_bandwidth, cutoff_hz=args.cutoff_hz,
                          damp_mode=not args.no_mode_damping)
        ticks, F = plant_force(d.plant)
        if result == "ran":  # to the end: judged on the plant's force
            result, peak, touch, w_settle, w_slide = verdict(ticks, F, t_slide=d.t_slide)
        else:
            peak = touch = w_settle = w_slide = math.nan
        print(f"{head} {result} | {peak:.3f} | {touch:.3f} | {w_settle:.2f} | {w_slide:.2f} | "
              f"{time.perf_counter() - start:.0f} |", flush=True)


if __name__ == "__main__":
    main()
