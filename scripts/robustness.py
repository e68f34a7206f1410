"""Control that holds on any arm: random arms on their own PCC plant, default gains, a table.

Draws arms in issue 10's ranges (n = 1..6 segments, L_i 5-40 cm, mu_i 20-500 g, k_i 0.2-10
N m/rad and beta_i / k_i 0.02-0.3 log-uniform, upright or hanging) and runs each, in both
coordinate sets, on its own exact ``PCCPlant`` at the control rate with the package's
defaults (``default_gains(arm, rate)``, ``TipIK``), through ``run_closed_loop``:

- a configuration reference: from straight to a random bend (0.2-0.5 rad per segment, random
  directions; quintic over 1.5 s) plus a 0.1 rad bend oscillation of period 2 s, 4 s; the
  shape error is the largest distance between the segment ends ``S_1..S_n`` and their desired
  places over [3, 4] s, in % of the arm's length (target <= 1 %);
- a tip circle of radius 5 % of the length, period 3 s, about the tip of a 0.3 rad bend, in
  the plane of the tip Jacobian's two largest singular directions there, blended in over 2 s,
  8 s; tip RMS over [6, 8] s in % of the length (target <= 0.5 %).

Two more sections (``--section light|discretized``; default all three):

- the lightly damped arm ``SoftArm(4, 0.25, 0.25, 2, 0.1)`` hanging, on its own PCCPlant,
  lemniscate (22) for 60 s, tip RMS over [10, 60] s (target <= 0.2 mm), both coordinates;
- ``DiscretizedArm`` (the "real" arm) with the model identified from its steps
  (``identify_from_steps(plant, nominal, gain=1.0).arm``), lemniscate for 60 s, both
  coordinates: 6 links per segment (target <= 0.5 mm), 8 links (no moment above 10 N m), and
  links that twist (``twist_stiffness`` 30 and 24 N m/rad per joint: 10-25 deg of twist per
  segment; 60 s without divergence, tip RMS <= 5 mm).

Usage: ``python scripts/robustness.py [--section random] [--arms 16] [--seed 2024]
[--rate 1000]``. The functions are imported by ``tests/test_robustness.py`` (a few of these
runs, shorter, in the suite).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from pcc_pin import SoftArm, load_arm
from pcc_pin.control import default_gains, gain_margin
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import Reference, lemniscate
from pcc_pin.errors import DivergenceError, InputError
from pcc_pin.identification import identify_from_steps
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import DiscretizedArm, PCCPlant
from pcc_pin.studies.references import bend_reference

SHAPE_TARGET = 1.0  # [% of the length], after 3 s
CIRCLE_TARGET = 0.5  # [% of the length], RMS after 6 s


def random_arm(rng: np.random.Generator, coordinates: str = "theta_xy") -> SoftArm:
    """An arm of issue 10's ranges (module docstring)."""
    n = int(rng.integers(1, 7))
    L = rng.uniform(0.05, 0.4, n)
    mu = rng.uniform(0.02, 0.5, n)
    k = np.exp(rng.uniform(math.log(0.2), math.log(10.0), n))
    beta = k * np.exp(rng.uniform(math.log(0.02), math.log(0.3), n))
    base = hanging_base() if rng.integers(0, 2) else None
    return SoftArm(n, L, mu, k, beta, base=base, coordinates=coordinates)


def random_targets(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Curvature vectors of a configuration target (0.2-0.5 rad) and of the circle's centre
    (0.3 rad), random directions."""
    th, ph = rng.uniform(0.2, 0.5, n), rng.uniform(-math.pi, math.pi, n)
    target = np.column_stack([th * np.cos(ph), th * np.sin(ph)]).ravel()
    ph2 = rng.uniform(-math.pi, math.pi, n)
    centre = np.column_stack([0.3 * np.cos(ph2), 0.3 * np.sin(ph2)]).ravel()
    return target, centre


def circle_reference(arm: SoftArm, centre: np.ndarray, radius: float,
                     period: float = 3.0) -> Reference:
    """A tip circle of ``radius`` [m] about the tip of the curvature vectors ``centre``, in the
    plane of the tip Jacobian's two largest singular directions there."""
    xy = arm.with_coordinates("theta_xy")
    p0 = xy.tip(centre).copy()
    U = np.linalg.svd(xy.tip_jacobian(centre))[0]
    e1, e2 = U[:, 0].copy(), U[:, 1].copy()
    w = 2 * math.pi / period

    def ref(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c, s = math.cos(w * t), math.sin(w * t)
        return (p0 + radius * (c * e1 + s * e2), radius * w * (c * e2 - s * e1),
                -radius * w * w * (c * e1 + s * e2))

    return ref


def shape_error(arm: SoftArm, q: np.ndarray, q_des: np.ndarray) -> float:
    """Largest distance between the segment ends ``S_1..S_n`` of ``q`` and ``q_des`` [m]."""
    return max(float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
               for a, b in zip(arm.frames(q)[1:], arm.frames(q_des)[1:]))


def configuration_run(arm: SoftArm, target: np.ndarray, rate_hz: float = 1000.0,
                      duration: float = 4.0, after: float = 3.0) -> float:
    """Shape error over ``[after, duration]`` [% of the length]; raises DivergenceError."""
    ref = bend_reference(arm, target)
    log = run_closed_loop(PCCPlant(arm), arm, ref, duration, rate_hz, progress=False)
    idx = np.nonzero(log.t >= after)[0][::10]
    e = max(shape_error(arm, log.q[i], log.q_des[i]) for i in idx)
    return 100.0 * e / float(arm.lengths.sum())


def circle_run(arm: SoftArm, centre: np.ndarray, rate_hz: float = 1000.0,
               duration: float = 8.0, after: float = 6.0) -> float:
    """Tip RMS over ``[after, duration]`` [% of the length]; raises DivergenceError."""
    length = float(arm.lengths.sum())
    ref = circle_reference(arm, centre, 0.05 * length)
    pipe = ControlPipeline(arm, ref, blend_time=2.0, rate_hz=rate_hz)
    log = run_closed_loop(PCCPlant(arm), arm, ref, duration, rate_hz, pipeline=pipe,
                          progress=False)
    m = log.window(after)
    return 100.0 * float(np.sqrt(np.mean(log.tip_error[m] ** 2))) / length


def section_random(arms: int, seed: int, rate: float) -> None:
    rng = np.random.default_rng(seed)
    print(f"## Random arms, own PCCPlant, default gains at {rate:g} Hz\n\ntargets: shape error "
          f"<= {SHAPE_TARGET:g} % L after 3 s, circle RMS <= {CIRCLE_TARGET:g} % L after 6 s\n")
    print("| # | n | base | L [m] | coords | min beta/k | gain margin | shape err [% L] | "
          "circle RMS [% L] | result |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    good = total = 0
    start = time.perf_counter()
    for i in range(arms):
        arm0 = random_arm(rng)
        target, centre = random_targets(rng, arm0.n_segments)
        hanging = arm0.base[2, 2] < 0
        for coordinates in ("theta_xy", "phi_theta"):
            arm = arm0.with_coordinates(coordinates)
            kp, kd = default_gains(arm, rate)
            g = gain_margin(arm, kp, kd, rate)
            try:
                shape = configuration_run(arm, target, rate)
                circle = circle_run(arm, centre, rate)
                ok = shape <= SHAPE_TARGET and circle <= CIRCLE_TARGET
                result = "ok" if ok else "MISSED"
            except DivergenceError as exc:
                shape = circle = math.nan
                ok, result = False, f"DIVERGED ({str(exc)[:60]})"
            except InputError as exc:  # a reference refused before the run
                shape = circle = math.nan
                ok, result = False, f"REFUSED ({str(exc)[:60]})"
            good += ok
            total += 1
            print(f"| {i} | {arm.n_segments} | {'hang' if hanging else 'up'} | "
                  f"{arm.lengths.sum():.3g} | {coordinates} | "
                  f"{(arm.dampings / arm.stiffnesses).min():.3f} | {g:.3g} | {shape:.3g} | "
                  f"{circle:.3g} | {result} |", flush=True)
    print(f"\n{good} of {total} runs stable and within both targets "
          f"({time.perf_counter() - start:.0f} s)\n")


def _lemniscate_row(name: str, plant: object, arm: SoftArm, duration: float = 60.0,
                    settle: float = 10.0) -> None:
    """One table row: tip RMS and max over [settle, end], peak moment, largest twist."""
    pipe = ControlPipeline(arm, lemniscate)
    twist = np.zeros(arm.n_segments)
    tick = pipe.tick

    def watched(t: float, frames: list[np.ndarray], stamp: float | None = None):
        out = tick(t, frames, stamp)
        np.maximum(twist, np.abs(pipe.estimator.twist), out=twist)
        return out

    pipe.tick = watched  # type: ignore[method-assign]
    start = time.perf_counter()
    try:
        log = run_closed_loop(plant, arm, lemniscate, duration, pipeline=pipe, progress=False)
        e = log.tip_error[log.window(settle)]
        result = (f"{1e3 * np.sqrt(np.mean(e ** 2)):.3f} | {1e3 * e.max():.3f} | "
                  f"{np.abs(log.tau_a).max():.3g}")
    except DivergenceError as exc:
        result = f"DIVERGED: {str(exc)[:80]} | - | -"
    print(f"| {name} | {arm.coordinates} | {result} | "
          f"{np.degrees(twist).round(1).tolist()} | {time.perf_counter() - start:.0f} |",
          flush=True)


def section_light() -> None:
    print("## Lightly damped arm SoftArm(4, 0.25, 0.25, k = 2, beta = 0.1), hanging, own "
          "PCCPlant, lemniscate (22), 60 s\n\ntarget: tip RMS over [10, 60] s <= 0.2 mm\n")
    print("| arm | coords | tip RMS [mm] | max [mm] | peak moment [N m] | max twist [deg] | "
          "wall [s] |")
    print("|---|---|---|---|---|---|---|")
    for coordinates in ("theta_xy", "phi_theta"):
        arm = SoftArm(4, 0.25, 0.25, 2.0, 0.1, base=hanging_base(), coordinates=coordinates)
        _lemniscate_row("light", PCCPlant(arm), arm)
    print()


def section_discretized() -> None:
    print("## DiscretizedArm (links per segment, twist stiffness per joint), model identified "
          "from its steps, lemniscate (22), 60 s\n\ntargets: tip RMS over [10, 60] s <= 0.5 "
          "mm; with 8 links no moment above 10 N m; twisting: no divergence, <= 5 mm\n")
    print("| plant | coords | tip RMS [mm] | max [mm] | peak moment [N m] | max twist [deg] | "
          "wall [s] |")
    print("|---|---|---|---|---|---|---|")
    for links, kt in ((6, None), (8, None), (6, 30.0), (6, 24.0)):
        for coordinates in ("theta_xy", "phi_theta"):
            plant = DiscretizedArm(links_per_segment=links, stiffness=2.0 * links,
                                   damping=0.5 * links, twist_stiffness=kt)
            nominal = load_arm("katzschmann2019-sim", coordinates=coordinates)
            arm = identify_from_steps(plant, nominal, gain=1.0).arm
            plant.reset()
            name = f"{links} links" + ("" if kt is None else f", twist {kt:g} N m/rad")
            _lemniscate_row(name, plant, arm)
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--section", choices=("random", "light", "discretized", "all"),
                        default="all")
    parser.add_argument("--arms", type=int, default=16, help="number of arms (default 16)")
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz]")
    args = parser.parse_args()
    if args.section in ("random", "all"):
        section_random(args.arms, args.seed, args.rate)
    if args.section in ("light", "all"):
        section_light()
    if args.section in ("discretized", "all"):
        section_discretized()


if __name__ == "__main__":
    main()
