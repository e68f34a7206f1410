"""Receding-horizon MPC (crocoddyl) on the twisting model for issue 21's sweep: the
lemniscate (22) at 1 kHz with the twist as the underactuated state it is.

``TipMPC`` on the twisting arm (``SoftArm(..., twist=True)``): the state ``(c, c')`` holds
the bends and the twists, the input the bending pairs only (psi is passive), the plan's
dynamics the twisting model's backward-Euler step with its analytic derivatives; re-solved
every ``--dt`` (warm start, ``--iters`` FDDP iterations, ``--horizon``) and its Riccati
feedback ``u = us[0] - K[0] (x - x_plan)`` applied at 1 kHz between solves on the
estimator's state (with its twist).

``--plant model``: the twisting PCC model itself as plant (``PCCPlant``, kt = stiffness / 6
per segment as ``twist_diagnose.py --variant model``; bend rates as measured). ``--plant
chain``: ``DiscretizedArm(twist_stiffness=...)`` with the model of ``twist_loop.py``
(bending identified from steps, torsion from the six twist joints in series; the bend rates
as measured). Tip RMS and max over [10, end] s (``[T/2, T]`` if shorter), where it diverged,
the solve time per re-solve and per node.

    PYTHONPATH=$PWD python scripts/twist_mpc.py --plant model --stiffness 5 10 --duration 20
    PYTHONPATH=$PWD python scripts/twist_mpc.py --plant chain --stiffness 30 20 10 5 \
        --duration 60 --dt 0.01 --horizon 0.4 [--coordinates phi_theta]

Measured (loaded machine; README, "Arms that twist", has the table): on the chain, 60 s,
10 ms nodes, 0.4 s horizon, both charts alike: 30 / 20 / 10 / 5 N m/rad at 0.347 / 0.358 /
0.426 / 0.622 mm RMS (max 1.59 mm at 5), no divergence; at 20 ms nodes and 0.5 s 0.617 /
0.645 / 0.762 / 1.174 mm. Without the offset-free references 10 N m/rad is bounded at 33 mm;
with ``TwistController``'s material bend rate (an earlier version of this script) 3.6 mm at
10 and the twist wound up at 5.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from twist_loop import plant_and_models  # scripts/ on the path

from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.mpc import MpcWeights, TipMPC
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.errors import DivergenceError
from pcc_pin.sim import PCCPlant


def run(stiffness: float, plant_kind: str, coordinates: str, args: argparse.Namespace) -> str:
    """One run's table cells."""
    chain, _, arm = plant_and_models(stiffness, coordinates)
    plant = PCCPlant(arm) if plant_kind == "model" else chain
    changes = {} if args.position_scale is None else {
        "position": 1.0 / (args.position_scale * float(arm.lengths.sum())) ** 2}
    if args.moment_scale is not None:
        changes["moment"] = 1.0 / args.moment_scale ** 2
    weights = MpcWeights.for_arm(arm.with_coordinates("theta_xy"), **changes)
    mpc = TipMPC(arm, lemniscate, dt=args.dt, horizon=args.horizon, iters=args.iters,
                 tau_max=args.tau_max, weights=weights, feedback=not args.no_feedback,
                 offset_free=not args.no_offset)
    start = time.perf_counter()
    try:
        log = run_closed_loop(plant, arm, lemniscate, args.duration, pipeline=mpc,
                              progress=False)
        w = log.window(min(10.0, 0.5 * args.duration))
        e = 1e3 * log.tip_error[w]
        twist = np.degrees(np.abs(log.q[:, arm.layout.twist_index]).max())
        cells = (f"{np.sqrt(np.mean(e ** 2)):.3f} | {e.max():.2f} | "
                 f"{np.abs(log.tau_a).max():.3g} | {twist:.1f}")
    except DivergenceError as exc:
        at = str(exc).split("t = ")[1].split(" s")[0] if "t = " in str(exc) else "?"
        cells = f"DIVERGED at {at} s | - | - | -"
    wall = time.perf_counter() - start
    st = 1e3 * np.array(mpc.solve_times)
    nodes = mpc.nodes * args.iters
    return (f"{cells} | {np.median(st):.1f} / {np.percentile(st, 95):.1f} | "
            f"{np.median(st) / nodes:.2f} | {wall:.0f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", choices=("model", "chain"), default="model")
    parser.add_argument("--stiffness", type=float, nargs="+", default=[5.0, 10.0, 20.0, 30.0])
    parser.add_argument("--coordinates", nargs="+", default=["theta_xy"])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--dt", type=float, default=0.02, help="node length [s]")
    parser.add_argument("--horizon", type=float, default=0.5, help="[s]")
    parser.add_argument("--iters", type=int, default=1)
    parser.add_argument("--tau-max", type=float, default=20.0, help="moment bound [N m]")
    parser.add_argument("--position-scale", type=float, default=None,
                        help="tip cost scale as a fraction of the arm's length (default 0.01)")
    parser.add_argument("--moment-scale", type=float, default=None,
                        help="moment cost scale [N m] (default 2 tau_g)")
    parser.add_argument("--no-feedback", action="store_true")
    parser.add_argument("--no-offset", action="store_true",
                        help="no offset-free tip references (TipMPC(offset_free=False))")
    args = parser.parse_args()
    print(f"TipMPC on the twisting model, plant {args.plant}, lemniscate (22), 1 kHz, "
          f"{args.duration:g} s; nodes {1e3 * args.dt:g} ms, horizon {args.horizon:g} s, "
          f"{args.iters} iteration(s), tau_max {args.tau_max:g} N m, position scale "
          f"{args.position_scale}, moment scale {args.moment_scale}, offset-free "
          f"{not args.no_offset}\n")
    print("| twist stiffness [N m/rad] | coords | tip RMS [mm] | max [mm] | peak moment [N m] "
          "| max twist [deg] | solve median / p95 [ms] | per node [ms] | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for kt in args.stiffness:
        for coordinates in args.coordinates:
            print(f"| {kt:g} | {coordinates} | {run(kt, args.plant, coordinates, args)} |",
                  flush=True)


if __name__ == "__main__":
    main()
