"""Benchmark the discretized arm's hot path against the bare Pinocchio algorithms it builds on.

Prints the median wall time per call [us] of ``step(1e-3)``, ``step + frames``, ``frames()``
alone (kinematics already cached), ``apply()`` and a full closed-loop tick
``frames + apply + step`` for the default 48-joint arm (holding a nonzero moment), next to
``pinocchio.crba``, ``pinocchio.nonLinearEffects``, ``pinocchio.aba`` (plain, and as the arm
calls it: armature, WORLD convention) and ``pinocchio.forwardKinematics`` on the same model in
the same run, with ratios, and the real-time factor of the plant in a 1 kHz loop.

Usage: ``python scripts/bench_discretized.py [--repeat N]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

try:
    from pcc_pin.sim.discretized import DiscretizedArm
except ModuleNotFoundError:  # run from a checkout without installing: use the repo root
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pcc_pin.sim.discretized import DiscretizedArm


def median_us(fn: Callable[[], object], repeat: int, inner: int = 20) -> float:
    """Median over ``repeat`` batches of the mean time [us] of ``inner`` calls of ``fn``."""
    for _ in range(inner):  # warm caches and allocators
        fn()
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        samples.append((time.perf_counter() - t0) / inner * 1e6)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200, help="batches per measurement")
    args = parser.parse_args()

    arm = DiscretizedArm()
    rng = np.random.default_rng(0)
    tau_a = 0.05 * rng.standard_normal(2 * arm.n_segments)
    arm.apply(tau_a)
    for _ in range(200):  # leave the straight start: a generic, moving configuration
        arm.step(1e-3)
    q, v = arm.state()
    model, data = arm.model, arm.model.createData()
    zero = np.zeros(model.nv)

    def tick() -> None:
        arm.frames()
        arm.apply(tau_a)
        arm.step(1e-3)

    def step_frames() -> None:
        arm.step(1e-3)
        arm.frames()

    int_model = model.copy()
    int_model.armature = 1e-3 * arm.joint_damping + 1e-6 * arm.joint_stiffness
    int_data = int_model.createData()
    world = pin.Convention.WORLD

    rows = {
        "step(1e-3)": median_us(lambda: arm.step(1e-3), args.repeat),
        "step(1e-3) + frames()": median_us(step_frames, args.repeat),
        "frames() (cached FK)": median_us(arm.frames, args.repeat),
        "apply()": median_us(lambda: arm.apply(tau_a), args.repeat),
        "frames+apply+step": median_us(tick, args.repeat),
        "pin.crba": median_us(lambda: pin.crba(model, data, q), args.repeat),
        "pin.nonLinearEffects": median_us(
            lambda: pin.nonLinearEffects(model, data, q, v), args.repeat
        ),
        "pin.aba": median_us(lambda: pin.aba(model, data, q, v, zero), args.repeat),
        "pin.aba(armature,WORLD)": median_us(
            lambda: pin.aba(int_model, int_data, q, v, zero, world), args.repeat
        ),
        "pin.forwardKinematics": median_us(
            lambda: pin.forwardKinematics(model, data, q), args.repeat
        ),
    }
    crba = rows["pin.crba"]
    nle = rows["pin.nonLinearEffects"]
    links = arm.links_per_segment
    print(f"DiscretizedArm: {arm.n_segments} segments x {links} links, nv = {model.nv}")
    print(f"{'call':<26}{'median [us]':>12}{'/ crba':>9}{'/ nle':>9}")
    for name, t in rows.items():
        print(f"{name:<26}{t:>12.1f}{t / crba:>9.2f}{t / nle:>9.2f}")
    loop = rows["frames+apply+step"]
    print(f"1 kHz closed-loop plant cost: {loop:.1f} us/tick -> {1000.0 / loop:.1f}x real time "
          "(plant only, controller excluded)")


if __name__ == "__main__":
    main()
