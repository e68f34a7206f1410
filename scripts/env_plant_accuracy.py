"""How far the environments' plant steps leave the tip: ``SoftArmEnv(plant_method=...)`` at
100 Hz with 1 ms plant steps (``"ros2"``, the default, and ``"ra34pw2"``) against a reference
run of the same episode by RA34PW2 at 0.1 ms steps, the same actions.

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
    print("| arm | mode | seed | ros2 [mm] | ra34pw2 [mm] | ros2 / length |\n"
          "|---|---|---|---|---|---|")
    for name, arm in (("paper", "katzschmann2019"), ("random", ArmRanges(segments=(3, 3)))):
        for residual in (True, False):
            kw = dict(task="track", arm=arm, residual=residual, duration=args.duration)
            ref_env = SoftArmEnv(**kw, plant_method="ra34pw2", plant_step=1e-4)
            envs = {m: SoftArmEnv(**kw, plant_method=m) for m in ("ros2", "ra34pw2")}
            for seed in range(args.episodes):
                ref = tips(ref_env, seed, residual)
                dev = {}
                for m, env in envs.items():
                    t = tips(env, seed, residual)
                    n = min(len(t), len(ref))
                    dev[m] = float(np.linalg.norm(t[:n] - ref[:n], axis=1).max())
                length = float(ref_env.arm.lengths.sum())
                print(f"| {name} | {'residual 0' if residual else 'random moments'} | {seed} | "
                      f"{1e3 * dev['ros2']:.3f} | {1e3 * dev['ra34pw2']:.3f} | "
                      f"{dev['ros2'] / length:.2e} |", flush=True)


if __name__ == "__main__":
    main()
