"""Compliance against settling (issue 20): the modal law's bandwidth ``w`` swept on the presets
and a few random arms, each point the sampled loop's predicted 1 % settling time
(``PccController.figures().settling_time``) against the closed loop's static tip stiffness
(``PccController.tip_stiffness()``, straight, softest direction) over the arm's own.

Prints one table per arm (the default bandwidth marked) and writes
``docs/settling_vs_stiffness.png``. Usage: ``python scripts/settling_vs_stiffness.py
[--rate 1000] [--arms 4] [--seed 7] [--output docs/settling_vs_stiffness.png]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from pathlib import Path

import numpy as np

from pcc_pin import load_arm
from pcc_pin.control.controller import PccController

BANDWIDTHS = (0.0, 1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 30.0)  # [rad/s]

_spec = importlib.util.spec_from_file_location(
    "robustness", Path(__file__).resolve().parent / "robustness.py")
robustness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(robustness)  # type: ignore[union-attr]


def sweep(arm, rate_hz: float) -> tuple[list[tuple[float, float, float]], float]:
    """``(w, tip stiffness / own, settling time [s])`` per bandwidth, and the default ``w``."""
    rows = []
    for w in BANDWIDTHS:
        ctl = PccController(arm, rate_hz=rate_hz, bandwidth=w)
        k_cl, k_own = ctl.tip_stiffness()
        rows.append((w, k_cl / k_own, ctl.figures().settling_time))
    return rows, PccController(arm, rate_hz=rate_hz).bandwidth


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--arms", type=int, default=4)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--output", default="docs/settling_vs_stiffness.png")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    arms = {name: load_arm(name) for name in ("katzschmann2019", "katzschmann2019-sim")}
    for i in range(args.arms):
        arm = robustness.random_arm(rng)
        arms[f"random {i}: {arm.n_segments} x, {arm.lengths.sum():.2f} m"] = arm
    start = time.perf_counter()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, arm in arms.items():
        rows, w0 = sweep(arm, args.rate)
        print(f"## {name} ({'hanging' if arm.base[2, 2] < 0 else 'upright'}), default w = "
              f"{w0:.3g} rad/s, {args.rate:g} Hz\n\n| w [rad/s] | tip stiffness / own | "
              "1 % settling [s] |\n|---|---|---|")
        for w, k, t in rows:
            print(f"| {w:g} | {k:.3g} | {t:.3g} |")
        print()
        k, t = np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
        line, = ax.plot(k, t, "o-", ms=3, label=name)
        d = PccController(arm, rate_hz=args.rate)
        kd, _ = d.tip_stiffness()
        ax.plot(kd / d.tip_stiffness()[1], d.figures().settling_time, "*", ms=12,
                color=line.get_color())
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("static tip stiffness / arm's own (softest direction, straight)")
    ax.set_ylabel("predicted 1 % settling time [s]")
    ax.set_title(f"modal law, bandwidth {BANDWIDTHS[0]:g}-{BANDWIDTHS[-1]:g} rad/s, "
                 f"{args.rate:g} Hz (stars: defaults)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.output, dpi=110)
    print(f"wrote {args.output} ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
