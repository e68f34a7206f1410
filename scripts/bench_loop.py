"""Where a closed-loop tick goes: per-call cost of each stage on the Sec. VI setup.

Times, at a bent state of the discretized 48-joint arm, the plant step, the estimator, the
IK, the controller, and the whole loop over a short lemniscate run; prints the real-time
factor. Usage: ``python scripts/bench_loop.py [--duration 10] [--coordinates theta_xy]``.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np

from pcc_pin import load_arm
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.sim import DiscretizedArm


def us(fn, number: int = 500) -> float:
    return float(np.median(timeit.repeat(fn, number=number, repeat=5))) / number * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--coordinates", default="phi_theta", choices=("phi_theta", "theta_xy"))
    args = parser.parse_args()
    arm = load_arm("katzschmann2019-sim", coordinates=args.coordinates)
    plant = DiscretizedArm()
    log = run_closed_loop(plant, arm, lemniscate, duration=args.duration, progress=False)
    frames = plant.frames()
    pipe = ControlPipeline(arm, lemniscate)
    pipe.tick(0.0, frames)
    state = [1e-3]

    def tick() -> None:
        state[0] += 1e-3
        pipe.tick(state[0], frames)

    q, dq = pipe.estimator.update(state[0], frames)
    ik = pipe.ik
    rows = {
        "plant.step(1 ms)": us(lambda: plant.step(1e-3)),
        "plant.frames()": us(plant.frames),
        "estimator.update": us(lambda: pipe.estimator.update(state[0], frames)),
        "ik.update": us(lambda: ik.update(1e-3, frames[-1][:3, 3], *lemniscate(1.0))),
        "controller.torque": us(lambda: pipe.controller.torque(q, dq, ik.q, ik.dq, ik.dq)),
        "pipeline.tick (all of the above but the plant)": us(tick),
    }
    for name, v in rows.items():
        print(f"{name:<48} {v:8.1f} us")
    print(f"{args.duration:g} s closed loop at 1 kHz: {log.wall_time:.2f} s wall, "
          f"real-time factor {log.real_time_factor:.1f}x")


if __name__ == "__main__":
    main()
