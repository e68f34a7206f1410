"""bench_loop's rows in several checkouts, alternated: before / after side by side.

On a shared machine the load drifts by a factor of two within minutes, so two figures taken
minutes apart say little. This runs the same calls (those of ``scripts/bench_loop.py``: the
controller step (17), the estimator, the IK, the controller and the pipeline's tick at a bent
state of the Sec. VI loop, and a short Sec. VI loop by CPU time) in a fresh process per tree,
the trees one after the other, for ``--rounds`` rounds, and prints each row's median per tree.
The child imports only APIs every tree since the one-control-path change has (a tree whose
``PccController`` has no ``feedback`` argument runs (17) alone, as before it).

Usage: ``python scripts/bench_alternate.py TREE [TREE ...] [--rounds 5] [--duration 5]``,
e.g. ``git worktree add /tmp/before ac32fb1`` then
``python scripts/bench_alternate.py /tmp/before .``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROWS = {"step17_phi_theta": "controller step (17), phi_theta [us]",
        "step17_theta_xy": "controller step (17), theta_xy [us]",
        "estimator": "estimator.update [us]", "ik": "ik.update [us]",
        "controller": "controller.torque_curvature [us]",
        "tick": "pipeline.tick (all but the plant) [us]",
        "loop": "Sec. VI loop, x real time by CPU time"}


def child(duration: float) -> dict:
    """The rows in this process's ``pcc_pin`` (one JSON line)."""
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

    out = {"load": os.getloadavg()[0]}
    for co in ("phi_theta", "theta_xy"):
        arm = load_arm("katzschmann2019").with_coordinates(co)
        ctl = PccController(arm, **paper)
        x = [np.random.default_rng(0).uniform(-1, 1, arm.nq) for _ in range(5)]
        out[f"step17_{co}"] = us(lambda c=ctl, x=x: c.torque(*x), 100)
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
    out["estimator"] = us(lambda: est.update(clock[0], frames))
    out["ik"] = us(lambda: ik.update(1e-3, tip, *p))
    out["controller"] = us(lambda: ctl.torque_curvature(c, dc, cd, dcd, ddcd))
    out["tick"] = us(tick)
    pipe = ControlPipeline(arm, lemniscate, controller=PccController(arm, **paper))
    pipe.check_reference(duration)  # untimed, as in bench_loop
    pipe.check_reference = lambda duration: None  # type: ignore[method-assign]
    cpu = time.process_time()
    run_closed_loop(DiscretizedArm(), arm, lemniscate, duration=duration, pipeline=pipe,
                    progress=False)
    out["loop"] = duration / (time.process_time() - cpu)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*", help="checkouts to compare (their roots)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--duration", type=float, default=5.0, help="the loop's length [s]")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.duration)))
        return
    trees = [Path(t).resolve() for t in args.trees]
    rows: dict[Path, list[dict]] = {t: [] for t in trees}
    for r in range(args.rounds):
        for t in trees:
            env = os.environ | {"PYTHONPATH": str(t)}
            res = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child",
                                  "--duration", str(args.duration)], cwd=t, env=env,
                                 capture_output=True, text=True, check=True)
            rows[t].append(json.loads(res.stdout.splitlines()[-1]))
        print(f"round {r + 1}/{args.rounds}, load {os.getloadavg()[0]:.1f}", flush=True)
    print("\n| row | " + " | ".join(t.name for t in trees) + " |")
    print("|---|" + "---|" * len(trees))
    for key, name in ROWS.items():
        print(f"| {name} | " + " | ".join(
            f"{statistics.median(x[key] for x in rows[t]):.2f}" for t in trees) + " |")
    loads = [x["load"] for t in trees for x in rows[t]]
    print(f"\nmedians of {args.rounds} alternated rounds; load average {min(loads):.1f}-"
          f"{max(loads):.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
