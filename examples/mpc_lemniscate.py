"""Receding-horizon MPC (crocoddyl) against the paper's controller (17) on the PCC plant.

The Sec. VI arm (``katzschmann2019-sim``, theta_xy) tracks the lemniscate (22), blended in
from the straight start over 5 s, at 1 kHz, once under the package's pipeline (estimator, tip
IK (21), controller (17)) and once under :class:`pcc_pin.control.mpc.TipMPC`. Prints, as a
markdown table: tip RMS and max error over [10 s, T], peak moment, solve time per MPC step.

    pip install -e '.[ocp]'
    python examples/mpc_lemniscate.py [--duration 20] [--dt 0.02] [--horizon 0.5]
"""

from __future__ import annotations

import argparse

import numpy as np

from pcc_pin import load_arm, run_closed_loop
from pcc_pin.control.mpc import HORIZON, NODE_TIME, TipMPC
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.sim import PCCPlant


def row(name: str, log, window: float, solve: np.ndarray | None) -> str:  # noqa: ANN001
    w = log.window(window)
    e = log.tip_error[w] * 1e3
    cell = "- (closed form per tick)" if solve is None else (
        f"{np.median(solve):.1f} / {np.percentile(solve, 95):.1f} / {solve.max():.1f}")
    return (f"| {name} | {np.sqrt(np.mean(e ** 2)):.3f} | {e.max():.3f} | "
            f"{np.abs(log.tau_a).max():.2f} | {cell} | {log.real_time_factor:.1f}x |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="[s]")
    ap.add_argument("--dt", type=float, default=NODE_TIME, help="MPC node length [s]")
    ap.add_argument("--horizon", type=float, default=HORIZON, help="[s]")
    ap.add_argument("--iters", type=int, default=1, help="solver iterations per re-solve")
    ap.add_argument("--tau-max", type=float, default=8.0, help="moment bound [N m]")
    ap.add_argument("--no-feedback", action="store_true", help="hold us[0] between solves")
    args = ap.parse_args()
    window = min(10.0, 0.5 * args.duration)
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    print(f"lemniscate (22) on the PCC plant, {args.duration:g} s at 1 kHz; errors over "
          f"[{window:g}, {args.duration:g}] s\n")
    print("| controller | tip RMS (mm) | tip max (mm) | peak moment (N m) | "
          "solve per MPC step, median / p95 / max (ms) | real-time factor |")
    print("|---|---|---|---|---|---|")
    log = run_closed_loop(PCCPlant(arm), arm, lemniscate, args.duration, progress=False)
    print(row("(17) + IK (21), package defaults", log, window, None), flush=True)
    mpc = TipMPC(arm, lemniscate, dt=args.dt, horizon=args.horizon, iters=args.iters,
                 tau_max=args.tau_max, feedback=not args.no_feedback)
    log = run_closed_loop(PCCPlant(arm), arm, lemniscate, args.duration, pipeline=mpc,
                          progress=False)
    name = (f"TipMPC, {args.dt * 1e3:g} ms nodes / {args.horizon:g} s, {args.iters} "
            f"iteration{'s' if args.iters > 1 else ''}, "
            f"{'hold' if args.no_feedback else 'Riccati feedback'}")
    print(row(name, log, window, np.array(mpc.solve_times) * 1e3))


if __name__ == "__main__":
    main()
