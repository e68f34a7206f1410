"""PCCPlant at its defaults against scipy's Radau (rtol 1e-10) on random arms.

Arms drawn from the studies' ranges (1-4 segments, 5-30 cm, 20-500 g, k 0.2-5 N m/rad,
beta / k 0.02-0.3, hanging or upright, theta_xy), released from a drawn bend and velocity
under moments that change every 1 ms period (a 1 kHz loop's piecewise-constant command: a
drawn sinusoid per coordinate); the reference integrates ``qdd = arm.forward_dynamics`` period
by period with the same moments. Prints per arm the largest deviation over the run of ``q``
[rad] and ``qd`` [rad/s], the tip [mm], and the steps taken per period. (DOP853, explicit,
fails on the point-mass arm's stiff modes.)

    python scripts/plant_accuracy.py [--arms 6] [--seed 7] [--duration 0.5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

from pcc_pin import SoftArm
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import PCCPlant


def draw(rng: np.random.Generator) -> SoftArm:
    n = int(rng.integers(1, 5))
    k = rng.uniform(0.2, 5.0, n)
    base = hanging_base() if rng.integers(2) else np.eye(4)
    return SoftArm(n, rng.uniform(0.05, 0.3, n), rng.uniform(0.02, 0.5, n), k,
                   rng.uniform(0.02, 0.3, n) * k, base=base, coordinates="theta_xy")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--arms", type=int, default=6)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--duration", type=float, default=0.5)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    ticks = int(round(args.duration / 1e-3))
    print("| arm | n | base | max dq [rad] | max dqd [rad/s] | max tip [mm] | steps/period |")
    print("|---|---|---|---|---|---|---|")
    worst = np.zeros(3)
    for i in range(args.arms):
        arm = draw(rng)
        m = arm.nq
        q0, v0 = rng.normal(0.0, 0.5, m), rng.normal(0.0, 1.0, m)
        amp, w = rng.uniform(0.0, 0.3, m) * arm.stiffnesses.repeat(2), rng.uniform(2, 20, m)
        plant = PCCPlant(arm)
        plant.set_state(q0, v0)
        y = np.concatenate([q0, v0])
        dq = dv = tip = 0.0
        for k in range(ticks):
            tau = amp * np.sin(w * k * 1e-3)
            plant.apply(tau)
            plant.step(1e-3)

            def f(_t: float, x: np.ndarray, tau: np.ndarray = tau, arm: SoftArm = arm,
                  m: int = m) -> np.ndarray:
                return np.concatenate([x[m:], arm.forward_dynamics(x[:m], x[m:], tau)])
            y = solve_ivp(f, (0.0, 1e-3), y, method="Radau", rtol=1e-10, atol=1e-12).y[:, -1]
            dq = max(dq, np.abs(plant.q - y[:m]).max())
            dv = max(dv, np.abs(plant.v - y[m:]).max())
            tip = max(tip, 1e3 * np.linalg.norm(arm.tip(plant.q) - arm.tip(y[:m])))
        worst = np.maximum(worst, [dq, dv, tip])
        base = "hang" if arm.base[2, 2] < 0 else "up"
        print(f"| {i} | {arm.n_segments} | {base} | {dq:.2e} | {dv:.2e} | {tip:.2e} | "
              f"{plant.steps / ticks:.2f} |")
    print(f"\nworst: q {worst[0]:.2e} rad, qd {worst[1]:.2e} rad/s, tip {worst[2]:.2e} mm "
          f"({args.arms} arms, seed {args.seed}, {args.duration:g} s; {time.strftime('%H:%M')})")


if __name__ == "__main__":
    main()
