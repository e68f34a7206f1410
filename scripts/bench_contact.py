"""Contact in PCCPlant: speed against free space, and passivity over many impacts.

    python scripts/bench_contact.py [--seconds 2] [--accuracy]        # speed
    python scripts/bench_contact.py --passivity [--impacts 1000] [--fixed-step]

Speed: a 4-segment arm (4 x 0.2 m, 0.1 kg, k = 1 N m/rad, beta = 0.05 N m s/rad) hanging over a
table (a plane) with a box, a sphere and a cylinder around it, driven by sinusoidal segment
moments so that it sweeps into them, at 1 ms steps; the same run without the scene gives the
free-space figure. Both under the plant's error control (the default: steps of at most 1 ms)
and with ``fixed_step=True`` (steps of exactly 1 ms). Prints simulated seconds per CPU second
(x real time) of each, the number of steps taken (smaller ones included) and how many of them
had contacts; with ``--accuracy``, the largest tip deviation of each run with the scene from
a tight reference (error control at a 100th of the tolerance, steps of at most 0.1 ms).

Passivity: 2-segment arms drawn at random, released from a random bend, no actuation, contact
dissipation and friction as given (default 0 and 0), arm damping drawn or given
(``--damping 0``: undamped, which shows the step's own energy error), swinging among random
balls and boxes within their reach until the number of impacts (a segment starting to touch
an obstacle) is reached; prints the largest change of the energy (kinetic + gravity + elastic
+ the contacts' elastic energy) over one 1 ms step relative to the run's initial energy, its
change across each contact episode (from the last state without contact to the first after
the separation: what passivity promises), and the total change per run.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import pinocchio as pin

from pcc_pin.model.arm import SoftArm
from pcc_pin.sim import pcc_plant
from pcc_pin.sim import scene as sc
from pcc_pin.sim.contact import ContactModel
from pcc_pin.sim.pcc_plant import PCCPlant

TARGET = 10.0  # x real time with the scene (issue 22)


def sweep_setup(seconds: float) -> tuple[SoftArm, sc.Scene, np.ndarray]:
    """The speed run's 4 x 0.2 m arm hanging 0.9 m above a table, its scene (the table, a
    box, a ball, a cylinder) and the sweeping moments (ticks, 8) at 1 kHz for ``seconds``
    (also ``bench_step_control.py``'s)."""
    base = np.diag([1.0, -1.0, -1.0, 1.0])
    base[2, 3] = 0.9
    arm = SoftArm(4, 0.2, 0.1, 1.0, 0.05, base=base, radius=0.02)
    scene = sc.Scene([sc.plane(point=(0, 0, 0.0)), sc.box((0.2, 0.2, 0.2), (0.35, 0, 0.1)),
                      sc.sphere(0.08, (-0.3, 0.2, 0.15)),
                      sc.cylinder(0.04, 0.5, (0, -0.3, 0.2), rpy=(1.5708, 0, 0))])
    t = 1e-3 * np.arange(round(seconds * 1000))
    return arm, scene, 0.6 * np.sin(3 * t[:, None] + np.arange(8))


def tips(plant: PCCPlant, moments: np.ndarray) -> np.ndarray:
    """The tip [m] after every 1 ms period of the sweep from rest."""
    plant.reset()
    out = []
    for tau in moments:
        plant.apply(tau)
        plant.step(1e-3)
        out.append(plant.frames()[-1][:3, 3])
    return np.array(out)


def reference_tips(arm: SoftArm, scene: sc.Scene, moments: np.ndarray) -> np.ndarray:
    """:func:`tips` of the tight reference: error control at a 100th of the tolerance, steps
    of at most 0.1 ms."""
    tol = pcc_plant.STEP_TOLERANCE
    pcc_plant.STEP_TOLERANCE = tol / 100
    try:
        return tips(PCCPlant(arm, 1e-4, scene=scene), moments)
    finally:
        pcc_plant.STEP_TOLERANCE = tol


def speed(seconds: float, reuse: bool = False, method: str = "ra34pw2",
          accuracy: bool = False) -> None:
    arm, scene, moments = sweep_setup(seconds)
    ticks = len(moments)
    kw = dict(reuse_derivatives=reuse, method=method)
    plants = {f"{where}, {how}": PCCPlant(arm, scene=s, fixed_step=fixed, **kw)
              for how, fixed in (("error control", False), ("fixed 1 ms steps", True))
              for where, s in (("free space", None), ("plane + 3 obstacles", scene))}
    cpu = dict.fromkeys(plants, 0.0)
    touching = dict.fromkeys(plants, 0)
    e = next(iter(plants.values())).arm._engine
    z = (np.zeros(e.model.nq), np.zeros(e.model.nv), np.zeros(e.model.nv))
    bare = 0.0
    # load the compiled kernels before timing, those of the contact stages too (from numba's
    # cache at their first call: ~0.05 s measured, a tenth of the timed run, which the sweep
    # reaches at 1.4 s): 20 ms pressed on a table raised into the hanging arm's tip
    warm = PCCPlant(arm, scene=sc.Scene([sc.plane(point=(0, 0, 0.11))]))
    for p in (*plants.values(), warm):
        for k in range(20):
            p.apply(moments[k])
            p.step(1e-3)
        p.reset()
    for k0 in range(0, ticks, 100):  # interleaved blocks: both see the same machine load
        for label, plant in plants.items():
            c0 = time.process_time()
            for k in range(k0, min(k0 + 100, ticks)):
                plant.apply(moments[k])
                plant.step(1e-3)
            cpu[label] += time.process_time() - c0
            if plant.contact is not None:
                touching[label] += len(plant.contacts()) > 0
        c0 = time.process_time()
        for _ in range(20):
            pin.computeRNEADerivatives(e.model, e.data, *z)
            pin.rnea(e.model, e.data, *z)
            pin.computeJointJacobians(e.model, e.data, z[0])
        bare += (time.process_time() - c0) / 20
    bare /= len(range(0, ticks, 100))
    print(f"4 x 0.2 m arm, 1 ms periods, {method}{', reuse_derivatives' if reuse else ''}, "
          f"{seconds:g} simulated s, CPU time of this process (load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"bare Pinocchio of one step (computeRNEADerivatives + rnea + computeJointJacobians):"
          f" {bare * 1e6:.1f} us")
    for label, plant in plants.items():
        per = cpu[label] / plant.steps
        ms = cpu[label] / seconds * 1e3
        print(f"{label:40s}: {seconds / cpu[label]:6.2f}x real time ({ms:.0f} ms per "
              f"simulated s), {plant.steps} steps, {per * 1e6:.1f} us per step = "
              f"{per / bare:.2f}x its bare Pinocchio"
              + (f"; contacts at {touching[label] / len(range(0, ticks, 100)):.0%} of the "
                 "block ends" if plant.contact is not None else ""))
    for how in ("error control", "fixed 1 ms steps"):
        x = seconds / cpu[f"plane + 3 obstacles, {how}"]
        print(f"with the scene, {how}: {x:.2f}x real time (target >= {TARGET:g}x): "
              f"{'met' if x >= TARGET else 'MISSED'}")
    if accuracy:
        ref = reference_tips(arm, scene, moments)
        for label, plant in plants.items():
            if plant.contact is not None:
                dev = np.linalg.norm(tips(plant, moments) - ref, axis=1)
                print(f"{label}: the tip at most {1e3 * dev.max():.2f} mm (RMS "
                      f"{1e3 * np.sqrt(np.mean(dev ** 2)):.2f} mm) from the tight reference "
                      f"(a 100th of the tolerance, steps of at most 0.1 ms)")


def _among_obstacles(rng: np.random.Generator, arm: SoftArm, q0: np.ndarray,
                     contact: ContactModel) -> PCCPlant:
    """The arm at ``q0`` among three balls and a box placed within its reach (centres
    0.04-0.1 m off its axis), drawn again while one is within 5 mm of the arm."""
    reach = float(arm.lengths.sum())

    def where() -> np.ndarray:
        a, rho = rng.uniform(0, 2 * np.pi), rng.uniform(0.04, 0.1)
        return np.array([rho * np.cos(a), rho * np.sin(a), rng.uniform(0.3, 0.9) * reach])

    while True:
        obs = [sc.sphere(rng.uniform(0.02, 0.05), where()) for _ in range(3)]
        obs.append(sc.box(rng.uniform(0.03, 0.06, 3), where(), rpy=rng.uniform(-1, 1, 3)))
        plant = PCCPlant(arm, scene=sc.Scene(obs), contact=contact)
        plant.set_state(q0, np.zeros(arm.nq))
        if not plant.contact.within(q0, 0.005).any():
            return plant


def passivity(impacts: int, dissipation: float, friction: float, damping: float,
              seed: int, steps: int, fixed_step: bool = False) -> None:
    rng = np.random.default_rng(seed)
    total, worst, runs, n_steps = 0, -np.inf, 0, 0
    drift, across = [], []
    t0 = time.perf_counter()
    while total < impacts:
        n = 2
        k = rng.uniform(0.2, 2.0, n)
        ratio = rng.uniform(0.01, 0.05) if damping < 0 else damping
        arm = SoftArm(n, rng.uniform(0.1, 0.25, n), rng.uniform(0.05, 0.3, n), k, ratio * k,
                      coordinates="theta_xy", radius=0.02)
        plant = _among_obstacles(rng, arm, rng.normal(0.0, 0.8 / np.sqrt(2), 2 * n),
                                 ContactModel.for_arm(arm, dissipation=dissipation,
                                                      friction=friction))
        plant.fixed_step = fixed_step
        E0 = E = plant.energy()
        touching: set[tuple[int, int]] = set()
        start = None  # the energy before the current contact episode
        for _ in range(steps):
            plant.step(1e-3)
            n_steps += 1
            E1 = plant.energy()
            worst = max(worst, (E1 - E) / E0)
            c = plant.contacts()
            now = {(int(o), int(s)) for o, s in zip(c.obstacle, c.segment)}
            total += len(now - touching)
            if now and start is None:
                start = E
            elif not now and start is not None:
                across.append((E1 - start) / E0)
                start = None
            touching, E = now, E1
        drift.append((E - E0) / E0)
        runs += 1
        _report(total, runs, n_steps, time.perf_counter() - t0, worst, across, drift,
                dissipation, friction, damping, fixed_step)


def _report(total: int, runs: int, n_steps: int, wall: float, worst: float,
            across: list[float], drift: list[float], dissipation: float, friction: float,
            damping: float, fixed_step: bool) -> None:
    """One line of the passivity figures so far (printed after every arm: a long run cut
    short still says what it saw)."""
    print(f"{total} impacts over {runs} arms ({n_steps} periods of 1 ms, "
          f"{'fixed steps' if fixed_step else 'error control'}, {wall:.0f} s wall): "
          f"largest energy change over one step {worst:+.2e} of the initial energy; across "
          f"one contact episode (last state before the touch to the first after the "
          f"separation; {len(across)} episodes) {max(across, default=np.nan):+.2e} at most, "
          f"{np.median(across) if across else np.nan:+.2e} median; per run "
          f"{min(drift):+.2e} .. {max(drift):+.2e} (contact dissipation {dissipation} s/m, "
          f"friction {friction}, arm damping "
          f"{'beta/k in 0.01-0.05' if damping < 0 else f'beta/k = {damping}'})", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--passivity", action="store_true")
    ap.add_argument("--reuse", action="store_true",
                    help="PCCPlant(reuse_derivatives=True): a period's later steps reuse the "
                         "first one's inertial derivatives")
    ap.add_argument("--method", default="ra34pw2", choices=pcc_plant.METHODS)
    ap.add_argument("--accuracy", action="store_true",
                    help="the tip's deviation from a tight reference, with the scene")
    ap.add_argument("--fixed-step", action="store_true",
                    help="passivity: PCCPlant(fixed_step=True), steps of exactly 1 ms")
    ap.add_argument("--impacts", type=int, default=1000)
    ap.add_argument("--dissipation", type=float, default=0.0)
    ap.add_argument("--friction", type=float, default=0.0)
    ap.add_argument("--damping", type=float, default=-1.0,
                    help="the arms' beta/k (default: drawn in 0.01-0.05; 0: undamped)")
    ap.add_argument("--seed", type=int, default=22)
    ap.add_argument("--steps", type=int, default=1000, help="1 ms steps per arm")
    a = ap.parse_args()
    if a.passivity:
        passivity(a.impacts, a.dissipation, a.friction, a.damping, a.seed, a.steps,
                  a.fixed_step)
    else:
        speed(a.seconds, a.reuse, a.method, a.accuracy)


if __name__ == "__main__":
    main()
