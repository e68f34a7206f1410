"""How far the environments' plant steps leave the tip: ``SoftArmEnv(plant_method=...)`` at
100 Hz with 1 ms plant steps (``"ra34pw2"`` and ``"ros2"`` under the plant's error control,
RA34PW2's also with ``plant_reuse_derivatives=True``, the environments' default, and with
``plant_fixed_step=True``: steps of exactly 1 ms, ROS2's also with the reuse) against a
reference run of the same episode by RA34PW2 under error control (no reuse) at steps of at
most 0.1 ms, the same actions.

Episodes of the paper arm (``katzschmann2019``) and of random 3-segment arms (the studies'
ranges), the ``track`` task: the residual mode's zero action (the default controller, eq. 17,
tracking the moving target) and the moments mode under random actions (a fresh policy's
exploration: 0.3 of the bound, redrawn each tick). Prints the largest tip deviation over each
episode [mm] and relative to the arm's length. Usage: ``python scripts/env_plant_accuracy.py
[--episodes 2] [--first-seed 0] [--duration 3] [--steps "ra34pw2" "ra34pw2 reuse"]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from pcc_pin.envs import SoftArmEnv
from pcc_pin.studies.grids import ArmRanges

#: The plant steps compared: ``(plant_method, plant_fixed_step, plant_reuse_derivatives)``.
STEPS = {"ra34pw2": ("ra34pw2", False, False), "ra34pw2 reuse": ("ra34pw2", False, True),
         "ros2": ("ros2", False, False), "ra34pw2 fixed": ("ra34pw2", True, False),
         "ros2 fixed": ("ros2", True, False), "ros2 fixed reuse": ("ros2", True, True)}


def episode(env: SoftArmEnv, seed: int, residual: bool) -> tuple[np.ndarray, float, str]:
    """The true tip [m] after every tick of one episode (fixed actions' seed), the plant's
    steps per tick, and why it ended (``info["diverged"]``, or "" if it ran its length)."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out, steps, why = [], 0, ""
    for _ in range(env.n_ticks):
        a = np.zeros(env.action_space.shape) if residual else \
            0.3 * rng.uniform(env.action_space.low, env.action_space.high)
        s0 = env.plant.steps
        _, _, term, trunc, info = env.step(a)
        steps += env.plant.steps - s0
        out.append(np.asarray(env.plant.frames()[-1])[:3, 3])
        if term or trunc:
            why = str(info.get("diverged", ""))
            break
    return np.array(out), steps / len(out), why


def tips(env: SoftArmEnv, seed: int, residual: bool) -> np.ndarray:
    """The true tip [m] after every tick of one episode (:func:`episode`)."""
    return episode(env, seed, residual)[0]


def ends(steps: dict[str, tuple[str, bool, bool]], arms: int, duration: float) -> None:
    """How episodes of ``arms`` random 3-segment arms (seeds 0..arms-1) under random moments
    ended, per plant step: diverged in the step (``DivergenceError``), other ends (the env's
    limits), and the plant's steps per tick."""
    print("| plant step | DivergenceError | other ends | ran their length | steps per tick "
          "(range) |\n|---|---|---|---|---|")
    for m, (method, fixed, reuse) in steps.items():
        env = SoftArmEnv(task="track", arm=ArmRanges(segments=(3, 3)), duration=duration,
                         plant_method=method, plant_fixed_step=fixed,
                         plant_reuse_derivatives=reuse)
        runs = [episode(env, seed, False)[1:] for seed in range(arms)]
        why = [w for _, w in runs]
        blown = sum(w.startswith("PCCPlant") for w in why)  # the plant's DivergenceError
        rate = [r for r, _ in runs]
        print(f"| {m} | {blown} | {sum(bool(w) for w in why) - blown} | "
              f"{sum(not w for w in why)} | {np.mean(rate):.1f} ({min(rate):.1f}-"
              f"{max(rate):.1f}) |", flush=True)
        print("  ends:", sorted({w for w in why if w}), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--first-seed", type=int, default=0, help="the first episode's seed")
    parser.add_argument("--steps", nargs="+", choices=tuple(STEPS), default=tuple(STEPS),
                        help="the plant steps compared with the reference (default: all)")
    parser.add_argument("--ends", type=int, default=0, metavar="ARMS",
                        help="instead: how episodes of ARMS random arms under random moments "
                        "ended, and the steps per tick")
    args = parser.parse_args()
    steps = {m: STEPS[m] for m in args.steps}
    if args.ends:
        ends(steps, args.ends, args.duration)
        return
    print("| arm | mode | seed | " + " | ".join(f"{m} [mm]" for m in steps)
          + " | arm's length [m] |\n|---|---|---|" + "---|" * (len(steps) + 1))
    for name, arm in (("paper", "katzschmann2019"), ("random", ArmRanges(segments=(3, 3)))):
        for residual in (True, False):
            kw = dict(task="track", arm=arm, residual=residual, duration=args.duration)
            ref_env = SoftArmEnv(**kw, plant_method="ra34pw2", plant_step=1e-4,
                                 plant_reuse_derivatives=False)
            envs = {m: SoftArmEnv(**kw, plant_method=method, plant_fixed_step=fixed,
                                  plant_reuse_derivatives=reuse)
                    for m, (method, fixed, reuse) in steps.items()}
            for seed in range(args.first_seed, args.first_seed + args.episodes):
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
