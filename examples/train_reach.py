"""Learn ``pcc_pin/Reach-v0`` with the cross-entropy method (numpy only): a linear residual
policy on top of the default controller (eq. 17 with the tip IK).

Setting: the paper's 3-segment arm (``katzschmann2019``) on the PCC plant, 100 Hz control,
1 ms plant steps, 1.5 s episodes, moments mode, ``residual=True``: the plant holds
``tau_17 + a``; ``--latency N`` delays the frames by N control ticks (at 2, 20 ms, the
default controller alone is unstable). The policy is linear in the observation's features,

    a = clip(tau_max * W phi, -tau_max, tau_max),   phi = [c, dc / (10 rad/s), (tip - target) / L]

(``c`` [rad] and ``dc`` [rad/s] the estimated curvature vectors and rates, ``L`` the arm's
length; ``W``: 6 x 15 = 90 parameters, starting at 0: the default controller). The
cross-entropy method samples ``W`` from a diagonal Gaussian, scores each sample by its mean
return over the same few episodes (common random numbers: the episode seeds change each
generation), and refits the Gaussian to the best fifth. The curve is each generation's return
less that of the default controller (``W = 0``) on the same episodes.

Evaluation: 100 episodes on seeds ``EVAL_SEED + i`` (targets the training never saw); the
figure is the mean tip error at the episode's end [m] (a diverged episode counts as its
envelope, twice the arm's length). Prints the default controller's own figure first, then the
learning curve; writes the policy (``--output``, ``.npz`` of
``pcc_pin.control.policy.LinearResidual``: ``examples/policy_dry_run.toml`` runs it on the rig's
dry run) and the curve (``--plot``; its numbers beside the policy, ``.curve.npz``).

Usage: ``python examples/train_reach.py [--minutes 10] [--workers 2]``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import time
from pathlib import Path

import numpy as np

from pcc_pin.control.policy import LinearResidual, policy_features

ENV_KW = dict(task="reach", arm="katzschmann2019", residual=True, duration=1.5)
EVAL_SEED = 10_000  # the evaluation targets: seeds 10000 .. 10099
TRAIN_SEED = 0

_ENV = None


def _start(latency: int) -> None:
    """A worker's environment (one per process)."""
    global _ENV
    from pcc_pin.envs import SoftArmEnv

    _ENV = SoftArmEnv(**ENV_KW, latency=latency)


def features(obs: np.ndarray, scale: float) -> np.ndarray:
    """``phi = [c, dc / 10, (tip - target) / L]`` (15,) of an observation (module docstring;
    ``control.policy.policy_features``, which the rig's ``kind = "policy"`` computes too)."""
    return policy_features(obs[:6], obs[6:12], obs[12:15], obs[15:18], scale)


def episode(args: tuple[np.ndarray, int]) -> tuple[float, float]:
    """``(return, final tip error [m])`` of policy ``W`` (6, 15) on the episode of ``seed``."""
    W, seed = args
    env = _ENV
    obs, _ = env.reset(seed=int(seed))
    scale = float(env.arm.lengths.sum())
    policy = LinearResidual(W, env.action_space.high)
    total = 0.0
    while True:
        a = policy.action(features(obs, scale))
        obs, r, term, trunc, info = env.step(a)
        total += r
        if term:
            return total, 2.0 * scale
        if trunc:
            return total, info["tip_error"]


def evaluate(pool, W: np.ndarray, seeds: list[int]) -> np.ndarray:  # noqa: ANN001
    """``(len(seeds), 2)``: return and final error of each episode."""
    return np.array(pool.map(episode, [(W, s) for s in seeds]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="wall-clock budget, "
                        "evaluations included")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--population", type=int, default=16)
    parser.add_argument("--episodes", type=int, default=2, help="per sample and generation")
    parser.add_argument("--sigma", type=float, default=0.05, help="initial spread of W")
    parser.add_argument("--latency", type=int, default=0, help="frames late by N ticks")
    parser.add_argument("--output", default="reach_policy.npz")
    parser.add_argument("--plot", default="docs/train_reach.png")
    args = parser.parse_args()
    start = time.perf_counter()
    budget = 60.0 * args.minutes
    rng = np.random.default_rng(TRAIN_SEED)
    mean, std = np.zeros((6, 15)), np.full((6, 15), args.sigma)
    n_elite = max(2, args.population // 5)
    eval_seeds = [EVAL_SEED + i for i in range(100)]
    # (time [s], mean and best return minus the default controller's on the same episodes)
    curve: list[tuple[float, float, float]] = []
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(args.workers, initializer=_start, initargs=(args.latency,)) as pool:
        base = evaluate(pool, mean, eval_seeds)
        print(f"default controller alone (W = 0): mean final tip error "
              f"{base[:, 1].mean() * 1e3:.2f} mm on 100 targets (seeds {EVAL_SEED}..."
              f"{EVAL_SEED + 99}), {int((base[:, 1] >= 0.5).sum())} diverged "
              f"[{time.perf_counter() - start:.0f} s]", flush=True)
        eval_time = time.perf_counter() - start
        generation = 0
        while time.perf_counter() - start + 1.5 * eval_time < budget:
            seeds = [int(s) for s in rng.integers(0, 2**31, args.episodes)]
            samples = mean + std * rng.standard_normal((args.population, 6, 15))
            jobs = [(W, s) for W in [np.zeros((6, 15)), *samples] for s in seeds]
            out = np.array(pool.map(episode, jobs)).reshape(args.population + 1,
                                                            args.episodes, 2)
            zero, out = out[0, :, 0].mean(), out[1:]  # W = 0 on the same episodes
            score = out[:, :, 0].mean(axis=1)
            elite = samples[np.argsort(score)[-n_elite:]]
            mean, std = elite.mean(axis=0), elite.std(axis=0) + 1e-3 * args.sigma
            generation += 1
            t = time.perf_counter() - start
            curve.append((t, float(score.mean() - zero), float(score.max() - zero)))
            print(f"generation {generation}: mean return {score.mean():.3f}, best "
                  f"{score.max():.3f}, default {zero:.3f}, elite final error "
                  f"{out[np.argsort(score)[-n_elite:], :, 1].mean() * 1e3:.2f} mm [{t:.0f} s]",
                  flush=True)
        final = evaluate(pool, mean, eval_seeds)
    wall = time.perf_counter() - start
    err = final[:, 1]
    print(f"learned residual: mean final tip error {err.mean() * 1e3:.2f} mm on 100 targets "
          f"(seeds {EVAL_SEED}...{EVAL_SEED + 99}; median {np.median(err) * 1e3:.2f}, max "
          f"{err.max() * 1e3:.2f} mm, {int((err >= 0.5).sum())} diverged), "
          f"{generation} generations, {wall / 60:.1f} min in all")
    from pcc_pin.envs import SoftArmEnv

    tau_max = SoftArmEnv(**ENV_KW).action_space.high
    LinearResidual(mean, tau_max).save(args.output)  # [controller] kind = "policy" reads it
    np.savez(Path(args.output).with_suffix(".curve.npz"), curve=np.array(curve),
             final_error=err, default_error=base[:, 1])
    if args.plot and curve:  # (no generation fitted in a very short budget: no curve)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        c = np.array(curve)
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(c[:, 0] / 60, c[:, 1], label="population mean")
        ax.plot(c[:, 0] / 60, c[:, 2], label="best sample")
        ax.set_xlabel("wall time [min]")
        ax.axhline(0.0, color="k", lw=0.8, label="default controller (W = 0)")
        ax.set_ylabel("return - default's, same episodes [m]")
        ax.set_title(f"CEM, linear residual on eq. (17), latency {args.latency} ticks\n"
                     f"mean final tip error on 100 targets: {err.mean() * 1e3:.2f} mm "
                     f"(default alone {base[:, 1].mean() * 1e3:.2f} mm)", fontsize=9)
        ax.legend()
        fig.tight_layout()
        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.plot, dpi=120)
        print(f"wrote {args.plot} and {args.output}")


if __name__ == "__main__":
    main()
