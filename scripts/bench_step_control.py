"""PCCPlant's step-size control: cost and accuracy of the steps, against a reference run.

    python scripts/bench_step_control.py [--seconds 1]

The 4-segment arm of ``bench_contact.py`` (4 x 0.2 m, 0.1 kg, k = 1 N m/rad, beta = 0.05
N m s/rad, hanging), driven by its sinusoidal moments at 1 kHz, in free space and over its
table with three obstacles; and a stiff, heavily damped 3-segment arm (k = 8 N m/rad,
beta = 2 N m s/rad, 0.05 kg) given a new random moment every 5 ms (an unblended reference's
excitation). For each: simulated seconds per CPU second, the steps taken and redone
(``PCCPlant.rejected``, where the plant counts them), and the largest deviation of ``q``
over the run from the same plant run with a tolerance 1000x tighter and 0.1 ms steps (its
local errors 1/1000 of the run's, its global error ~1/30 to 1/1000). Runs whatever
``pcc_pin`` is on the path: a run with another checkout's gives its figures in the same
minute (the machine is shared: the load average is printed).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from bench_contact import sweep_setup  # the same arm, scene and sweep (scripts/ on the path)

from pcc_pin.model.arm import SoftArm
from pcc_pin.sim import pcc_plant
from pcc_pin.sim.pcc_plant import PCCPlant


def scenarios(seconds: float) -> dict[str, tuple]:
    """``{name: (plant factory, moments (ticks, nq) at 1 kHz)}``."""
    arm, scene, sweep = sweep_setup(seconds)
    ticks = len(sweep)
    stiff = SoftArm(3, 0.15, 0.05, 8.0, 2.0)
    rng = np.random.default_rng(7)
    jumps = np.repeat(rng.normal(0.0, 2.0, (ticks // 5 + 1, 6)), 5, axis=0)[:ticks]
    return {"free space": (lambda: PCCPlant(arm), sweep),
            "plane + 3 obstacles": (lambda: PCCPlant(arm, scene=scene), sweep),
            "stiff, damped, 5 ms jumps": (lambda: PCCPlant(stiff), jumps)}


def run(make, moments: np.ndarray) -> tuple[np.ndarray, float, PCCPlant]:  # noqa: ANN001
    """``(q after each tick, CPU s, plant)``."""
    plant = make()
    plant.step(1e-3)
    plant.reset()
    out = np.empty((len(moments), plant.arm.nq))
    c0 = time.process_time()
    for k, tau in enumerate(moments):
        plant.apply(tau)
        plant.step(1e-3)
        out[k] = plant.q
    return out, time.process_time() - c0, plant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0)
    args = parser.parse_args()
    print(f"pcc_pin from {os.path.dirname(pcc_plant.__file__)}, tolerance "
          f"{pcc_plant.STEP_TOLERANCE:g} rad, {args.seconds:g} simulated s, load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for name, (make, moments) in scenarios(args.seconds).items():
        q, cpu, plant = run(make, moments)
        tol = pcc_plant.STEP_TOLERANCE
        pcc_plant.STEP_TOLERANCE = tol / 1000
        ref_make = make

        def fine(make=ref_make) -> PCCPlant:  # noqa: ANN001
            p = make()
            p.max_step = 1e-4
            return p
        qr, _, _ = run(fine, moments)
        pcc_plant.STEP_TOLERANCE = tol
        err = np.abs(q - qr).max()
        rejected = getattr(plant, "rejected", "-")
        print(f"{name:26s}: {args.seconds / cpu:6.2f}x real time, {plant.steps} steps, "
              f"{rejected} redone, {cpu / plant.steps * 1e6:.1f} us per step; largest "
              f"deviation from the reference {err:.2e} rad", flush=True)


if __name__ == "__main__":
    main()
