"""Compliance against settling (issue 20): the controller's one compliance parameter, the
time constant aimed at (``PccController(arm, time_constant=...)``: the rule's ``K_P`` and
the modal law's bandwidth, each the softest meeting it; ``stiffness_floor=0``: the rule
alone), swept on the presets and a few random arms, beside the default (0.3 s with the floor
``K_P >= 2 k``, squares) and the stiff rule ``K_P = 2.5 k`` (crosses); each point the sampled
loop's predicted 1 % settling time
(``PccController.figures().settling_time``, the PD loop: ``integral=False``, whose stiffness
a tip force meets over times below the integral's ``tau_I``) against the closed loop's static
tip stiffness (``PccController.tip_stiffness()``, straight, softest direction) over the arm's
own.

Prints one table per arm (the settling target's 0.3 s marked, and the default) and writes
``docs/settling_vs_stiffness.png``. Usage: ``python scripts/settling_vs_stiffness.py
[--rate 1000] [--arms 4] [--seed 7] [--output docs/settling_vs_stiffness.png]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import time
from pathlib import Path

import numpy as np

from pcc_pin import load_arm
from pcc_pin.control.controller import PccController
from pcc_pin.control.gains import STIFFNESS_FLOOR, TIME_CONSTANT_TARGET

TIME_CONSTANTS = (0.08, 0.12, 0.2, 0.3, 0.45, 0.7, 1.0)  # [s]

_spec = importlib.util.spec_from_file_location(
    "robustness", Path(__file__).resolve().parent / "robustness.py")
robustness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(robustness)  # type: ignore[union-attr]


def sweep(arm, rate_hz: float) -> list[tuple[float, float, float, float]]:
    """``(time constant aimed at [s], w [rad/s], tip stiffness / own, settling time [s])``
    per time constant."""
    rows = []
    for tc in TIME_CONSTANTS:
        ctl = PccController(arm, rate_hz=rate_hz, time_constant=tc, stiffness_floor=0.0,
                            integral=False)
        k_cl, k_own = ctl.tip_stiffness()
        rows.append((tc, ctl.bandwidth, k_cl / k_own, ctl.figures().settling_time))
    return rows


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
        rows = sweep(arm, args.rate)
        print(f"## {name} ({'hanging' if arm.base[2, 2] < 0 else 'upright'}), {args.rate:g} "
              f"Hz, settling target {TIME_CONSTANT_TARGET:g} s\n\n| time constant aimed at [s] | "
              "w [rad/s] | tip stiffness / own | 1 % settling [s] |\n|---|---|---|---|")
        for tc, w, k, t in rows:
            print(f"| {tc:g}{' (target)' if tc == TIME_CONSTANT_TARGET else ''} | {w:.3g} | "
                  f"{k:.3g} | {t:.3g} |")
        marks = {}
        for what, kw in ((f"default (K_P >= {STIFFNESS_FLOOR:g} k)", {}),
                         ("stiff rule (K_P = 2.5 k)", {"time_constant": None})):
            ctl = PccController(arm, rate_hz=args.rate, integral=False, **kw)
            k_cl, k_own = ctl.tip_stiffness()
            marks[what] = k_cl / k_own, ctl.figures().settling_time
            print(f"| {what} | {ctl.bandwidth:.3g} | {marks[what][0]:.3g} | "
                  f"{marks[what][1]:.3g} |")
        print(flush=True)
        k, t = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
        line, = ax.plot(k, t, "o-", ms=3, label=name)
        i = TIME_CONSTANTS.index(TIME_CONSTANT_TARGET)
        ax.plot(k[i], t[i], "*", ms=12, color=line.get_color())
        for (k_m, t_m), mark in zip(marks.values(), "sx"):
            ax.plot(k_m, t_m, mark, ms=7, mfc="none", color=line.get_color())
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("static tip stiffness / arm's own (softest direction, straight)")
    ax.set_ylabel("predicted 1 % settling time [s]")
    ax.axhline(math.log(100.0) * TIME_CONSTANT_TARGET, color="0.6", lw=0.8, ls="--")
    ax.set_title(f"time constant {TIME_CONSTANTS[0]:g}-{TIME_CONSTANTS[-1]:g} s, {args.rate:g} Hz, "
                 f"PD loop, no floor;\nstars: {TIME_CONSTANT_TARGET:g} s; squares: default "
                 f"(K_P >= {STIFFNESS_FLOOR:g} k); crosses: K_P = 2.5 k",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.output, dpi=110)
    print(f"wrote {args.output} ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
