"""How far the environments' plant steps leave the tip: ``SoftArmEnv(plant_method=...)`` at
100 Hz with 1 ms plant steps (``"ra34pw2"``, the default, and ``"ros2"``; under the plant's
error control, and with ``plant_fixed_step=True``: steps of exactly 1 ms, ROS2's also with
``plant_reuse_derivatives=True``) against a reference
run of the same episode by RA34PW2 under error control at steps of at most 0.1 ms, the same
actions.

Episodes of the paper arm (``katzschmann2019``) and of random 3-segment arms (the studies'
ranges), the ``track`` task: the residual mode's zero action (the default controller, eq. 17,
tracking the moving target) and the moments mode under random actions (a fresh policy's
exploration: 0.3 of the bound, redrawn each tick). Prints the largest tip deviation over each
episode [mm] and relative to the arm's length. Usage: ``python scripts/env_plant_accuracy.py
[--episodes 2] [--duration 3]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from pcc_pin.envs import SoftArmEnv
from pcc_pin.studies.grids import ArmRanges


def tips(env: SoftArmEnv, seed: int, residual: bool) -> np.ndarray:
    """The true tip [m] after every tick of one episode (fixed actions' seed)."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(env.n_ticks):
        a = np.zeros(env.action_space.shape) if residual else \
            0.3 * rng.uniform(env.action_space.low, env.action_space.high)
        _, _, term, trunc, _ = env.step(a)
        out.append(np.asarray(env.plant.frames()[-1])[:3, 3])
        if term or trunc:
            break
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--duration", type=float, default=3.0)
    args = parser.parse_args()
    steps = {"ra34pw2": ("ra34pw2", False, False), "ros2": ("ros2", False, False),
             "ra34pw2 fixed": ("ra34pw2", True, False), "ros2 fixed": ("ros2", True, False),
             "ros2 fixed reuse": ("ros2", True, True)}
    print("| arm | mode | seed | " + " | ".join(f"{m} [mm]" for m in steps)
          + " | arm's length [m] |\n|---|---|---|" + "---|" * (len(steps) + 1))
    for name, arm in (("paper", "katzschmann2019"), ("random", ArmRanges(segments=(3, 3)))):
        for residual in (True, False):
            kw = dict(task="track", arm=arm, residual=residual, duration=args.duration)
            ref_env = SoftArmEnv(**kw, plant_method="ra34pw2", plant_step=1e-4)
            envs = {m: SoftArmEnv(**kw, plant_method=method, plant_fixed_step=fixed,
                                  plant_reuse_derivatives=reuse)
                    for m, (method, fixed, reuse) in steps.items()}
            for seed in range(args.episodes):
                ref = tips(ref_env, seed, residual)
                dev = {}
                for m, env in envs.items():
                    t = tips(env, seed, residual)
                    n = min(len(t), len(ref))
                    # an episode ended at another tick than the reference's: marked
                    dev[m] = f"{1e3 * np.linalg.norm(t[:n] - ref[:n], axis=1).max():.3f}" + (
                        "" if len(t) == len(ref) else f" (ended at tick {len(t)}, "
                        f"the reference at {len(ref)})")
                print(f"| {name} | {'residual 0' if residual else 'random moments'} | {seed} | "
                      + " | ".join(dev.values())
                      + f" | {float(ref_env.arm.lengths.sum()):.3f} |", flush=True)


if __name__ == "__main__":
    main()
