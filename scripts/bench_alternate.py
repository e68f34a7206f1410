"""The README's speed and demo figures in several checkouts, alternated: before / after side
by side.

On a shared machine the load drifts by a factor of two within minutes, so two figures taken
minutes apart say little. This runs the same calls in a fresh process per tree, the trees one
after the other, for ``--rounds`` rounds, and prints each row's median per tree with the
range over the rounds (the worst round is the range's end). The suites (``--suites``):

* ``loop``: the calls of ``scripts/bench_loop.py``: the controller step (17), the
  estimator, the IK, the controller and the pipeline's tick at a bent state of the Sec. VI
  loop, and a short Sec. VI loop (the paper's model on its ``DiscretizedArm``) by CPU time;
* ``dynamics``: ``scripts/bench_dynamics.py``'s ratios (its ``bench``, this tree's script
  on each tree's package), n = 3 and 32;
* ``plant``: ``scripts/bench_plant.py``'s scenarios (the moments of a closed loop replayed on
  a fresh ``PCCPlant``), CPU time per 1 ms period, the minimum over 2 replays, with ROS2
  (the README's 28x row) and the tree's default method, and the steps a period the replay
  took; ``--plant-tolerance TOL`` runs every tree's plant at one step tolerance
  (``pcc_plant.STEP_TOLERANCE`` set in the child: ``PCCPlant`` takes no tolerance
  argument; ac32fb1 had 1e-5, later trees 2e-6), so that the per-step code is compared at
  equal settings;
* ``demo``: ``pcc-pin demo``'s figures (``run_demo``: the tip RMS and max, bit for bit
  reproducible) and its CPU time.

The children import only APIs every tree since the one-control-path change has (a tree whose
``PccController`` has no ``feedback`` argument runs (17) alone, as before it; one whose
``PCCPlant`` has no ``method`` steps ROS2, its only method).

Usage: ``python scripts/bench_alternate.py TREE [TREE ...] [--rounds 5] [--duration 5]
[--suites loop,dynamics,plant,demo] [--plant-tolerance TOL]``, e.g. ``git worktree add
/tmp/before ac32fb1`` then ``python scripts/bench_alternate.py /tmp/before .``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path


def loop_rows(duration: float, tolerance: float | None = None) -> dict[str, float]:
    """``bench_loop``'s rows (module docstring); the loop ``duration`` [s] long
    (``tolerance`` unused)."""
    import inspect
    import time
    import timeit

    import numpy as np

    from pcc_pin import load_arm
    from pcc_pin.control.closed_loop import run_closed_loop
    from pcc_pin.control.controller import PccController
    from pcc_pin.control.pipeline import ControlPipeline
    from pcc_pin.control.trajectories import lemniscate
    from pcc_pin.sim import DiscretizedArm

    paper = ({"feedback": "paper"} if "feedback" in inspect.signature(PccController).parameters
             else {})

    def us(fn, number: int = 50) -> float:  # noqa: ANN001 - bench_loop's measure
        return min(timeit.repeat(fn, number=number, repeat=40)) / number * 1e6

    out: dict[str, float] = {}
    for co in ("phi_theta", "theta_xy"):
        arm = load_arm("katzschmann2019").with_coordinates(co)
        ctl = PccController(arm, **paper)
        x = [np.random.default_rng(0).uniform(-1, 1, arm.nq) for _ in range(5)]
        out[f"controller step (17), {co} [us]"] = us(lambda c=ctl, x=x: c.torque(*x), 100)
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    plant = DiscretizedArm()
    run_closed_loop(plant, arm, lemniscate, duration=2.0, progress=False)
    frames = plant.frames()
    pipe = ControlPipeline(arm, lemniscate, controller=PccController(arm, **paper))
    pipe.tick(0.0, frames)
    clock = [1e-3]

    def tick() -> None:
        clock[0] += 1e-3
        pipe.tick(clock[0], frames)

    est, ik, ctl = pipe.estimator, pipe.ik, pipe.controller
    est.update(clock[0], frames)
    c, dc, cd, dcd, ddcd, tip = est.c, est.dc, ik.c, ik.dc, ik.ddc, est.tip
    p = lemniscate(1.0)
    out["estimator.update [us]"] = us(lambda: est.update(clock[0], frames))
    out["ik.update [us]"] = us(lambda: ik.update(1e-3, tip, *p))
    out["controller.torque_curvature [us]"] = us(lambda: ctl.torque_curvature(c, dc, cd, dcd, ddcd))
    out["pipeline.tick (all but the plant) [us]"] = us(tick)
    pipe = ControlPipeline(arm, lemniscate, controller=PccController(arm, **paper))
    pipe.check_reference(duration)  # untimed, as in bench_loop
    pipe.check_reference = lambda duration: None  # type: ignore[method-assign]
    cpu = time.process_time()
    run_closed_loop(DiscretizedArm(), arm, lemniscate, duration=duration, pipeline=pipe,
                    progress=False)
    out["Sec. VI loop, x real time by CPU time"] = duration / (time.process_time() - cpu)
    return out


def dynamics_rows(duration: float, tolerance: float | None = None) -> dict[str, float]:
    """``bench_dynamics``'s ratios and times at n = 3 and 32 (``duration``, ``tolerance``
    unused)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_dynamics as bd

    out: dict[str, float] = {}
    for n in (3, 32):
        for co in ("phi_theta", "theta_xy"):
            r = bd.bench(n, co, quick=False)
            for label, num, den, _ in bd.ROWS:
                out[f"n = {n}, {co}: {label}"] = r[num] / sum(r[k] for k in den)
            out[f"n = {n}, {co}: bare rnea [us]"] = r["rnea"]
    return out


def plant_rows(duration: float, tolerance: float | None = None) -> dict[str, float]:
    """``bench_plant``'s scenarios for ``duration`` [s]: x real time by CPU time per 1 ms
    period (the minimum over 2 replays of the loop's moments on a fresh plant) and the steps
    a period; the plant's step tolerance [rad] set to ``tolerance`` if given (the loop's and
    the replays')."""
    import inspect
    import time

    from pcc_pin import load_arm, run_closed_loop
    from pcc_pin.control.trajectories import lemniscate, posture_reference
    from pcc_pin.sim import PCCPlant, pcc_plant

    if tolerance is not None:  # read at every step by both trees' step control
        pcc_plant.STEP_TOLERANCE = tolerance

    methods = {"ros2": {"method": "ros2"}, "default": {}} if "method" in \
        inspect.signature(PCCPlant).parameters else {"ros2": {}, "default": {}}
    out: dict[str, float] = {}
    for name, arm, reference in (
            ("3 segments, posture (24)", load_arm("katzschmann2019"), posture_reference),
            ("4 segments, lemniscate (22)",
             load_arm("katzschmann2019-sim", coordinates="theta_xy"), lemniscate)):
        for method, kw in methods.items():
            log = run_closed_loop(PCCPlant(arm, **kw), arm, reference, duration,
                                  progress=False)
            best = float("inf")
            for _ in range(2):
                plant = PCCPlant(arm, **kw)
                cpu = time.process_time()
                for tau in log.tau_a:
                    plant.apply(tau)
                    plant.step(1e-3)
                best = min(best, time.process_time() - cpu)
            out[f"PCCPlant {method}, {name}: x real time by CPU time"] = len(log.t) * 1e-3 / best
            out[f"PCCPlant {method}, {name}: steps a period"] = plant.steps / len(log.t)
            out[f"PCCPlant {method}, {name}: CPU time a step [us]"] = best / plant.steps * 1e6
    return out


def demo_rows(duration: float, tolerance: float | None = None) -> dict[str, float]:
    """``pcc-pin demo``'s figures (60 s, as ``make demo``; ``duration``, ``tolerance``
    unused) and its CPU time (identification, loop, figures; no HTML)."""
    import contextlib
    import io
    import tempfile
    import time

    from pcc_pin.demo import run_demo

    cpu = time.process_time()
    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
        _, table = run_demo(tmp, html=False)
    return {"demo: tip RMS error [mm]": table["tip RMS error [mm]"],
            "demo: max error [mm]": table["max error [mm]"],
            "demo: CPU time [s]": time.process_time() - cpu}


SUITES = {"loop": loop_rows, "dynamics": dynamics_rows, "plant": plant_rows, "demo": demo_rows}


def child(suite: str, duration: float, tolerance: float | None) -> dict[str, float]:
    """One suite's rows in this process's ``pcc_pin``, and the load average (one JSON line)."""
    return {"load": os.getloadavg()[0], **SUITES[suite](duration, tolerance)}


def cell(values: list[float]) -> str:
    """The median, and the range when the rounds differ."""
    lo, hi, mid = min(values), max(values), statistics.median(values)
    return f"{mid:.4g}" if lo == hi else f"{mid:.4g} ({lo:.4g}-{hi:.4g})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*", help="checkouts to compare (their roots)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--duration", type=float, default=5.0,
                        help="the loop's and the plant scenarios' length [s]")
    parser.add_argument("--suites", default="loop", help=f"comma-separated, of {list(SUITES)}")
    parser.add_argument("--plant-tolerance", type=float, default=None,
                        help="the plant suite's step tolerance [rad] in every tree "
                             "(default: each tree's own)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.duration, args.plant_tolerance)))
        return
    suites = args.suites.split(",")
    if unknown := set(suites) - set(SUITES):
        parser.error(f"unknown suites {sorted(unknown)}: pick from {list(SUITES)}")
    trees = [Path(t).resolve() for t in args.trees]
    rows: dict[tuple[str, Path], list[dict]] = {(s, t): [] for s in suites for t in trees}
    for r in range(args.rounds):
        for s in suites:
            for t in trees:
                env = os.environ | {"PYTHONPATH": str(t)}
                tol = ([] if args.plant_tolerance is None
                       else ["--plant-tolerance", repr(args.plant_tolerance)])
                res = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child",
                                      s, "--duration", str(args.duration), *tol], cwd=t,
                                     env=env, capture_output=True, text=True, check=True)
                rows[s, t].append(json.loads(res.stdout.splitlines()[-1]))
        print(f"round {r + 1}/{args.rounds}, load {os.getloadavg()[0]:.1f}", flush=True)
    print("\n| row | " + " | ".join(t.name for t in trees) + " |")
    print("|---|" + "---|" * len(trees))
    for s in suites:
        for key in rows[s, trees[0]][0]:
            if key != "load":
                print(f"| {key} | " + " | ".join(
                    cell([x[key] for x in rows[s, t]]) for t in trees) + " |")
    loads = [x["load"] for x in sum(rows.values(), [])]
    print(f"\nmedians (range) of {args.rounds} alternated rounds; load average "
          f"{min(loads):.1f}-{max(loads):.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
