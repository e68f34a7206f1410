"""Control that holds on any arm: random arms on their own PCC plant, default gains, a table.

Draws arms in issue 10's ranges (n = 1..6 segments, L_i 5-40 cm, mu_i 20-500 g, k_i 0.2-10
N m/rad and beta_i / k_i 0.02-0.3 log-uniform, upright or hanging) and runs each, in both
coordinate sets, on its own exact ``PCCPlant`` at the control rate with the package's
defaults (``PccController(arm, rate_hz=rate)``, ``TipIK``), through ``run_closed_loop``:

- a configuration reference: from straight to a random bend (0.2-0.5 rad per segment, random
  directions; quintic over 1.5 s) plus a 0.1 rad bend oscillation of period 2 s, 4 s; the
  shape error is the largest distance between the segment ends ``S_1..S_n`` and their desired
  places over [3, 4] s, in % of the arm's length (target <= 1 %);
- a tip circle of radius 5 % of the length, period 3 s, about the tip of a 0.3 rad bend, in
  the plane of the tip Jacobian's two largest singular directions there, blended in over 2 s,
  8 s; tip RMS over [6, 8] s in % of the length (target <= 0.5 %).

Issue 20's settling section (``--section settle``), one chart per arm, alternating: a posture
step from straight to a random bend (0.2-0.5 rad, random directions) held without a blend,
a push of up to 2 rad/s per coordinate at 4 s (a velocity kick on the plant's state); the
settling time after each (shape within 1 % of the length for good; targets 2 s at 1 kHz, 3 s
below); the unblended moving configuration reference (phi_i sweeping +-0.8 rad at 1.5 rad/s,
theta_i 0.3-0.6 +-0.15 rad at 2 rad/s, from straight), shape error over [3, 5] s (<= 1 %);
the same posture step with the controller's model off by up to 20 % in k, beta and mass per
segment, shape error after 5 s (<= 0.3 %); the controller's bandwidth, slowest time
constant, smallest damping ratio and static tip stiffness (the arm's own beside it; what a
force meets below the integral's ``tau_I``), and the largest tip force the integral absorbs
at rest (``PccController.integral_tip_force``).

Two more sections (``--section light|discretized``; default all four):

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
import functools
import math
import time

import numpy as np

from pcc_pin import SoftArm, load_arm
from pcc_pin.control import gain_margin
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.controller import PccController
from pcc_pin.control.estimation import ConfigurationEstimator
from pcc_pin.control.gains import STIFFNESS_FLOOR, TIME_CONSTANT_TARGET
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import Reference, lemniscate, posture_reference
from pcc_pin.errors import DivergenceError, InputError
from pcc_pin.identification import identify_from_steps
from pcc_pin.model.charts import convert
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import DiscretizedArm, PCCPlant
from pcc_pin.sim.pcc_plant import MAX_STEP
from pcc_pin.studies.references import bend_reference

SHAPE_TARGET = 1.0  # [% of the length], after 3 s
#: PCCPlant's largest step [s] in the settling section's moving reference: the plant's
#: default (1 ms). With the error estimate on ``q`` alone (ROS2) the plant's own error showed
#: there on long arms (seed 50321, arm 35: 4.3 % of L, arm 24: 1.28 %, against 0.27 % and
#: 0.047 % with 0.1 ms steps); its RA34PW2 step with the velocities in the estimate gives
#: 0.0557 % and 0.047 % at 1 ms, and arms 0-11 of that seed within 0.0775 % (0.076 % for
#: arms 0-12 with 0.1 ms ROS2 steps).
SETTLE_STEP = 1e-3
CIRCLE_TARGET = 0.5  # [% of the length], RMS after 6 s
MISMATCH_TARGET = 0.3  # [% of the length], after 5 s, the model off by up to 20 %


#: the lemniscate sections' columns after the arm and its coordinates
TRACKING_COLUMNS = ("tip RMS [mm]", "max [mm]", "peak moment [N m]", "max twist [deg]",
                    "wall [s]")


def header(*columns: str) -> None:
    """Print a Markdown table's header row and rule."""
    print("| " + " | ".join(columns) + " |\n|" + "---|" * len(columns))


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


def _shape_errors(arm: SoftArm, pipe: ControlPipeline, plant: PCCPlant, rate_hz: float,
                  duration: float, kicks: dict[int, np.ndarray] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Run ``pipe`` on ``plant`` (``kicks``: tick -> velocity added to the plant's theta_xy
    rates before that tick, a push); times [s] and shape errors [% of the length]."""
    xy, length = arm.with_coordinates("theta_xy"), float(arm.lengths.sum())
    n, dt = round(duration * rate_hz), 1.0 / rate_hz
    t, err = np.arange(n) * dt, np.empty(n)
    for k in range(n):
        if kicks and k in kicks:
            plant.v = plant.v + kicks[k]
        tick = pipe.tick(t[k], plant.frames())
        c_des = arm.chart.to_curvature(tick.q_des)
        err[k] = 100.0 * shape_error(xy, plant.q, c_des) / length
        plant.apply(tick.tau_a)
        plant.step(dt)
        if not np.all(np.isfinite(plant.q)) or np.abs(plant.q).max() > 2 * math.pi:
            err[k:] = math.inf
            break
    return t, err


def settled_after(t: np.ndarray, err: np.ndarray, start: float, end: float,
                  tol: float = SHAPE_TARGET) -> float:
    """Time [s] after ``start`` from which ``err`` stays within ``tol`` up to ``end``."""
    m = (t >= start) & (t < end)
    bad = np.nonzero(~(err[m] <= tol))[0]
    return 0.0 if bad.size == 0 else float(t[m][bad[-1]] - start + (t[1] - t[0]))


def step_push_run(arm: SoftArm, target: np.ndarray, kick: np.ndarray, rate_hz: float = 1000.0,
                  push_at: float = 4.0, duration: float = 8.0,
                  controller: PccController | None = None, max_step: float = MAX_STEP
                  ) -> tuple[float, float]:
    """Posture step from straight to the curvature vectors ``target`` (held, no blend), then a
    push (``kick`` [rad/s] added to the theta_xy rates at ``push_at`` [s]) on the arm's own
    PCCPlant; the settling times [s] (shape within 1 % of the length for good) after each."""
    q_t = arm.chart.from_curvature(target)
    z = np.zeros(arm.nq)
    pipe = ControlPipeline(arm, lambda t: (q_t, z, z), rate_hz=rate_hz, controller=controller)
    t, err = _shape_errors(arm, pipe, PCCPlant(arm, max_step), rate_hz, duration,
                           {round(push_at * rate_hz): np.asarray(kick, float)})
    return settled_after(t, err, 0.0, push_at), settled_after(t, err, push_at, duration)


def moving_reference(arm: SoftArm, theta0: np.ndarray, phi0: np.ndarray) -> Reference:
    """Issue 20's unblended moving configuration reference: per segment ``phi_i = phi0_i +
    0.8 sin(1.5 t)``, ``theta_i = theta0_i + 0.15 sin(2 t)`` [rad], in the arm's chart."""
    n = arm.n_segments

    def ref(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s1, c1, s2, c2 = math.sin(1.5 * t), math.cos(1.5 * t), math.sin(2 * t), math.cos(2 * t)
        q = np.column_stack([phi0 + 0.8 * s1, theta0 + 0.15 * s2]).ravel()
        dq = np.tile([1.2 * c1, 0.3 * c2], n)
        ddq = np.tile([-1.8 * s1, -0.6 * s2], n)
        return convert(q, dq, ddq, "phi_theta", arm.coordinates)

    return ref


def moving_run(arm: SoftArm, theta0: np.ndarray, phi0: np.ndarray, rate_hz: float = 1000.0,
               duration: float = 5.0, after: float = 3.0,
               controller: PccController | None = None, max_step: float = MAX_STEP) -> float:
    """Largest shape error over ``[after, duration]`` [% of the length] on the unblended
    :func:`moving_reference` from straight, the arm's own PCCPlant."""
    ref = moving_reference(arm, theta0, phi0)
    pipe = ControlPipeline(arm, ref, rate_hz=rate_hz, controller=controller)
    t, err = _shape_errors(arm, pipe, PCCPlant(arm, max_step), rate_hz, duration)
    return float(err[t >= after].max())


def mismatch_run(arm: SoftArm, target: np.ndarray, rng: np.random.Generator,
                 rate_hz: float = 1000.0, duration: float = 5.5, after: float = 5.0,
                 integral: bool | None = None, max_step: float = MAX_STEP,
                 time_constant: float | None = TIME_CONSTANT_TARGET,
                 stiffness_floor: float = STIFFNESS_FLOOR) -> float:
    """The controller's model ``arm``, the plant a PCCPlant of ``arm`` with k, beta and mass
    each off by a factor drawn in [0.8, 1.2] per segment; a posture step to ``target``
    (curvature vectors, held): the largest shape error over ``[after, duration]`` [% L]."""
    n = arm.n_segments
    truth = arm.replace(stiffness=arm.stiffnesses * rng.uniform(0.8, 1.2, n),
                        damping=arm.dampings * rng.uniform(0.8, 1.2, n),
                        mass=arm.masses * rng.uniform(0.8, 1.2, n))
    q_t = arm.chart.from_curvature(target)
    z = np.zeros(arm.nq)
    ctl = PccController(arm, rate_hz=rate_hz, integral=integral, time_constant=time_constant,
                        stiffness_floor=stiffness_floor)
    pipe = ControlPipeline(arm, lambda t: (q_t, z, z), controller=ctl, rate_hz=rate_hz)
    t, err = _shape_errors(truth, pipe, PCCPlant(truth, max_step), rate_hz, duration)
    return float(err[t >= after].max())


def section_settle(arms: int, seed: int, rate: float, max_step: float = SETTLE_STEP,
                   only: set[int] | None = None,
                   time_constant: float | None = TIME_CONSTANT_TARGET,
                   stiffness_floor: float = STIFFNESS_FLOOR) -> None:
    """Issue 20's posture step and push and unblended moving reference, per arm and chart
    (``only``: run just these arms of the draw; the others are drawn and skipped)."""
    rng = np.random.default_rng([seed, 20])
    limit = 2.0 if rate >= 1000.0 else 3.0
    print(f"## Settling: random arms, own PCCPlant, default controller at {rate:g} Hz\n\n"
          f"targets: within {SHAPE_TARGET:g} % L within {limit:g} s of the step and of the "
          f"push (2 rad/s at most per coordinate, at 4 s); moving reference <= "
          f"{SHAPE_TARGET:g} % L over [3, 5] s; the model off by 20 %: <= {MISMATCH_TARGET:g} "
          f"% L after 5 s; PCCPlant step 1 ms ({1e3 * max_step:g} ms on the moving "
          f"reference)\n")
    header("#", "n", "base", "L [m]", "coords", "w [rad/s]", "tau [s]", "zeta",
           "tip k [N/m] (own)", "integral's bound [N]", "step [s]", "push [s]", "moving [% L]",
           "20 % model error [% L]", "result")
    good = total = 0
    start = time.perf_counter()
    for i in range(arms):
        arm0 = random_arm(rng)
        n = arm0.n_segments
        target = random_targets(rng, n)[0]
        kick = rng.uniform(-2.0, 2.0, arm0.nq)
        theta0, phi0 = rng.uniform(0.3, 0.6, n), rng.uniform(-math.pi, math.pi, n)
        coordinates = ("theta_xy", "phi_theta")[i % 2]
        if only is not None and i not in only:
            rng.uniform(0.8, 1.2, (3, n))  # mismatch_run's draw: the next arms stay the same
            continue
        arm = arm0.with_coordinates(coordinates)
        law = {"time_constant": time_constant, "stiffness_floor": stiffness_floor}
        ctl = PccController(arm, rate_hz=rate, **law)
        f = ctl.figures()
        k_cl, k_own = ctl.tip_stiffness()
        step, push = step_push_run(arm, target, kick, rate, controller=ctl)
        moving = moving_run(arm, theta0, phi0, rate, controller=PccController(
                                arm, rate_hz=rate, **law),
                            max_step=max_step)
        mismatch = mismatch_run(arm, target, rng, rate, **law)
        ok = (step <= limit and push <= limit and moving <= SHAPE_TARGET
              and mismatch <= MISMATCH_TARGET)
        good += ok
        total += 1
        print(f"| {i} | {n} | {'hang' if arm.base[2, 2] < 0 else 'up'} | "
              f"{arm.lengths.sum():.3g} | {coordinates} | {ctl.bandwidth:.3g} | "
              f"{f.time_constant:.3g} | {f.damping_ratio:.3g} | {k_cl:.3g} ({k_own:.3g}) | "
              f"{ctl.integral_tip_force():.3g} | "
              f"{step:.2f} | {push:.2f} | {moving:.3g} | {mismatch:.3g} | "
              f"{'ok' if ok else 'MISSED'} |",
              flush=True)
    print(f"\n{good} of {total} arms within every target ({time.perf_counter() - start:.0f} s)\n")


def section_random(arms: int, seed: int, rate: float) -> None:
    rng = np.random.default_rng(seed)
    print(f"## Random arms, own PCCPlant, default gains at {rate:g} Hz\n\ntargets: shape error "
          f"<= {SHAPE_TARGET:g} % L after 3 s, circle RMS <= {CIRCLE_TARGET:g} % L after 6 s\n")
    header("#", "n", "base", "L [m]", "coords", "min beta/k", "gain margin", "shape err [% L]",
           "circle RMS [% L]", "result")
    good = total = 0
    start = time.perf_counter()
    for i in range(arms):
        arm0 = random_arm(rng)
        target, centre = random_targets(rng, arm0.n_segments)
        hanging = arm0.base[2, 2] < 0
        for coordinates in ("theta_xy", "phi_theta"):
            arm = arm0.with_coordinates(coordinates)
            ctl = PccController(arm, rate_hz=rate)  # the runs' own controller's gains
            g = gain_margin(arm, ctl.kp, ctl.kd, rate)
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


def watch_twist(pipe: ControlPipeline) -> np.ndarray:
    """The largest twist per segment [rad] the estimator of ``pipe`` sees, kept up to date
    by a wrapper around its tick (also ``twist_loop.py``'s)."""
    twist = np.zeros(pipe.estimator.n_segments)
    tick = pipe.tick

    def watched(t: float, frames: list[np.ndarray], stamp: float | None = None):
        out = tick(t, frames, stamp)
        np.maximum(twist, np.abs(pipe.estimator.twist), out=twist)
        return out

    pipe.tick = watched  # type: ignore[method-assign]
    return twist


def _lemniscate_row(name: str, plant: object, arm: SoftArm, duration: float = 60.0,
                    settle: float = 10.0) -> None:
    """One table row: tip RMS and max over [settle, end], peak moment, largest twist."""
    pipe = ControlPipeline(arm, lemniscate)
    twist = watch_twist(pipe)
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
    header("arm", "coords", *TRACKING_COLUMNS)
    for coordinates in ("theta_xy", "phi_theta"):
        arm = SoftArm(4, 0.25, 0.25, 2.0, 0.1, base=hanging_base(), coordinates=coordinates)
        _lemniscate_row("light", PCCPlant(arm), arm)
    print()


def section_discretized() -> None:
    print("## DiscretizedArm (links per segment, twist stiffness per joint), model identified "
          "from its steps, lemniscate (22), 60 s\n\ntargets: tip RMS over [10, 60] s <= 0.5 "
          "mm; with 8 links no moment above 10 N m; twisting: no divergence, <= 5 mm\n")
    header("plant", "coords", *TRACKING_COLUMNS)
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


def section_posture() -> None:
    """Issue 20's model mismatch: ``DiscretizedArm`` holding the posture reference (24) with the
    model identified from its steps, the bends read from the segment ends (the estimator's
    default) and from the end rotations (``positions=False``)."""
    print("## DiscretizedArm, posture reference (24), model identified from its steps, 7 s at "
          "1 kHz\n\ntarget: tip error over [5, 7] s <= 1 mm\n")
    header("plant", "coords", "tip RMS [mm]", "max [mm]", "end rotations: RMS [mm]", "max [mm]")
    for preset, links, k, beta in (("katzschmann2019", 6, None, None),
                                   ("katzschmann2019-sim", 6, 12.0, 3.0)):
        for coordinates in ("theta_xy", "phi_theta"):
            nominal = load_arm(preset, coordinates=coordinates)
            plant = DiscretizedArm(
                n_segments=nominal.n_segments, length=nominal.lengths, mass=nominal.masses,
                links_per_segment=links, base=nominal.base, gravity=nominal.gravity_vector,
                stiffness=links * nominal.stiffnesses if k is None else k,
                damping=links * nominal.dampings if beta is None else beta)
            arm = identify_from_steps(plant, nominal, gain=1.0).arm
            cells = []
            for positions in (True, False):
                plant.reset()
                ref = functools.partial(posture_reference, n_segments=arm.n_segments,
                                        coordinates=coordinates)
                pipe = ControlPipeline(arm, ref, estimator=ConfigurationEstimator.for_arm(
                    arm, positions=positions))
                log = run_closed_loop(plant, arm, ref, 7.0, pipeline=pipe, progress=False)
                e = log.tip_error[log.window(5.0)]
                cells += [f"{1e3 * np.sqrt(np.mean(e ** 2)):.3f}", f"{1e3 * e.max():.3f}"]
            print(f"| {preset}, {links} links | {coordinates} | {' | '.join(cells)} |", flush=True)
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--section", choices=("random", "settle", "light", "discretized",
                                              "posture", "all"),
                        default="all")
    parser.add_argument("--arms", type=int, default=16, help="number of arms (default 16)")
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz]")
    parser.add_argument("--plant-step", type=float, default=SETTLE_STEP,
                        help="PCCPlant's largest step [s] on --section settle's moving "
                        "reference (default the plant's 1 ms, SETTLE_STEP)")
    parser.add_argument("--time-constant", type=float, default=TIME_CONSTANT_TARGET,
                        metavar="S", help="settle: the controllers' compliance parameter [s] "
                        "(PccController(time_constant=); default theirs, "
                        f"{TIME_CONSTANT_TARGET:g}; 0: the stiff rule K_P = 2.5 k)")
    parser.add_argument("--stiffness-floor", type=float, default=STIFFNESS_FLOOR, metavar="C",
                        help="settle: the floor on K_P / k with --time-constant "
                        f"(PccController(stiffness_floor=); default {STIFFNESS_FLOOR:g})")
    parser.add_argument("--only", type=int, nargs="+", default=None, metavar="I",
                        help="--section settle: run only these arms of the draw (the table's #)")
    args = parser.parse_args()
    if args.section in ("random", "all"):
        section_random(args.arms, args.seed, args.rate)
    if args.section in ("settle", "all"):
        section_settle(args.arms, args.seed, args.rate, args.plant_step,
                       None if args.only is None else set(args.only),
                       args.time_constant or None, args.stiffness_floor)
    if args.section in ("light", "all"):
        section_light()
    if args.section in ("discretized", "all"):
        section_discretized()
    if args.section in ("posture", "all"):
        section_posture()


if __name__ == "__main__":
    main()
