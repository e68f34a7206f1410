"""Self-contact in PCCPlant: the energy across many self-impacts.

    python scripts/self_contact_passivity.py [--impacts 100] [--friction 0.5] [--damping 0]

Random 3-segment arms (lengths 0.13-0.17 m, masses 0.03-0.08 kg, k 0.3-1 N m/rad, tube
radius 15 mm, no gravity, no actuation, no contact dissipation) curled to a fraction ``s``
of a state where their first and third segments' tubes overlap (``s`` 0.85, less while they
touch there) and thrown further into the curl (1.5x the speed that just reaches it against
the springs, plus a random kick), 60 steps of 1 ms each: most hit themselves and bounce.
Prints the number of impacts (a self-contact starting), the largest change of the energy
(kinetic + elastic + the self-contacts' elastic energy) over one step relative to the
run's initial energy, and its largest change across a contact episode (last state before the
touch to the first after the separation). ``--damping``: the arms' beta/k (default drawn in
0.01-0.05; 0: undamped, which shows the step's own energy error).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from pcc_pin.model.arm import SoftArm
from pcc_pin.sim.contact import ContactModel
from pcc_pin.sim.pcc_plant import PCCPlant


def thrown(rng: np.random.Generator, friction: float, damping: float) -> PCCPlant:
    """One arm of the module docstring, set to its start."""
    n, r = 3, 0.015
    k = rng.uniform(0.3, 1.0, n)
    ratio = rng.uniform(0.01, 0.05) if damping < 0 else damping
    arm = SoftArm(n, rng.uniform(0.13, 0.17, n), rng.uniform(0.03, 0.08, n), k, ratio * k,
                  coordinates="theta_xy", radius=r, gravity=(0, 0, 0))
    q = np.zeros(2 * n)
    q[1::2] = rng.uniform(2.3, 2.5, n)
    q[0::2] = rng.normal(0, 0.05, n)
    plant = PCCPlant(arm, self_contact=True,
                     contact=ContactModel.for_arm(arm, dissipation=0.0, friction=friction))
    s = 0.85
    while len(plant.contact.evaluate(s * q, np.zeros(2 * n))):
        s -= 0.05
    barrier = 0.5 * (1 - s ** 2) * q @ arm.stiffness_matrix() @ q
    w = 1.5 * math.sqrt(2 * barrier / (q @ arm.mass_matrix(s * q) @ q))
    plant.set_state(s * q, w * q + rng.normal(0, 0.1, 2 * n))
    return plant


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--impacts", type=int, default=100)
    ap.add_argument("--friction", type=float, default=0.0)
    ap.add_argument("--damping", type=float, default=-1.0)
    ap.add_argument("--seed", type=int, default=23)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    impacts = arms = 0
    worst, across = -np.inf, []
    t0 = time.perf_counter()
    while impacts < a.impacts:
        arms += 1
        plant = thrown(rng, a.friction, a.damping)
        E0 = E = plant.energy()
        start, touching = None, False
        for _ in range(60):
            plant.step(1e-3)
            E1 = plant.energy()
            worst = max(worst, (E1 - E) / E0)
            now = len(plant.contacts()) > 0
            if now and not touching:
                impacts, start = impacts + 1, E
            elif touching and not now:
                across.append((E1 - start) / E0)
            touching, E = now, E1
    print(f"{impacts} self-impacts over {arms} arms ({time.perf_counter() - t0:.0f} s wall): "
          f"largest energy change over one 1 ms step {worst:+.2e} of the initial energy; "
          f"across one contact episode ({len(across)} over) {max(across):+.2e} at most, "
          f"{np.median(across):+.2e} median (friction {a.friction}, arm damping "
          f"{'beta/k in 0.01-0.05' if a.damping < 0 else f'beta/k = {a.damping}'})")


if __name__ == "__main__":
    main()
