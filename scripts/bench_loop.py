"""The control layer's rows of issue 12: the controller step (17) and the closed loop.

1. Controller step (17) at n = 3 (the paper's arm; target <= 30 us), in both coordinates:
   ``PccController.torque`` from a state in the arm's coordinates, against its floor, the two
   bare ``pinocchio.rnea`` calls of the feed-forward on the theta_xy augmented robot.
2. Each stage of one tick of the Sec. VI loop (48-joint discretized arm, 1 kHz, lemniscate),
   at a bent state, each against the bare Pinocchio calls it makes in the same run (the plant:
   ``aba`` + ``forwardKinematics`` + ``computeJointJacobians`` on the link chain; the IK:
   ``forwardKinematics`` with rates + ``computeJointJacobians`` + the tip's classical
   acceleration; the controller: two ``rnea``).
3. ``pipeline.tick`` of an extensible 3-segment arm (``examples/extensible_dry_run.toml``'s)
   and of the same arm bending only.
4. The 60 s lemniscate loop (target >= 10x real time), ``--repeat`` times: each run's
   real-time factor (wall clock, ``Log.real_time_factor``) and the same from the process's
   CPU time (what the other sessions' load does not take: on this shared 2-core machine a
   process waiting for a core loses wall time), the medians, the time per tick against the
   sum of the bare Pinocchio calls of a tick, and the load average.

Times of single calls: minimum over 60 rounds of the mean of a short batch (~0.2-1 ms: on a
loaded machine some fall between the other processes' time slices).

Usage: ``python scripts/bench_loop.py [--duration 60] [--repeat 3] [--coordinates theta_xy]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import timeit
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from pcc_pin import load_arm
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.controller import PccController
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import DiscretizedArm


def us(fn: Callable[[], object], number: int = 50, repeat: int = 60) -> float:
    """Per-call time [us]: minimum over ``repeat`` rounds of the mean of ``number`` calls."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def load() -> str:
    """The 1-minute load average (other sessions share the 2 cores)."""
    return f"{os.getloadavg()[0]:.2f}"


def rnea_floor(ctl: PccController) -> Callable[[], object]:
    """The feed-forward's two bare RNEAs on the controller's theta_xy augmented robot (the
    second without gravity), on a Pinocchio ``Data`` of this script's own."""
    xy = ctl.arm.with_coordinates("theta_xy")
    model, model0 = xy.model, xy.model.copy()
    model0.gravity.linear = np.zeros(3)
    data = pin.Data(model)
    s = xy.evaluate(np.full(ctl.arm.nq, 0.3), np.full(ctl.arm.nq, 0.2))
    xi, v, a = (np.array(x) for x in (s.xi, s.xi_velocity, s.xi_drift))

    def two() -> None:
        pin.rnea(model, data, xi, v, a)
        pin.rnea(model0, data, xi, v, a)

    return two


def controller_step(coordinates: str, feedback: str = "paper") -> tuple[float, float]:
    """(``torque`` [us], two bare ``rnea`` [us]) at n = 3 in ``coordinates``: (17) alone
    (``feedback="paper"``), or with the default modal law (``"modal"``)."""
    arm = load_arm("katzschmann2019").with_coordinates(coordinates)
    ctl = PccController(arm, feedback=feedback)
    rng = np.random.default_rng(0)
    q, dq, qd, dqd, ddqd = (rng.uniform(-1, 1, arm.nq) for _ in range(5))
    floor = rnea_floor(ctl)
    return us(lambda: ctl.torque(q, dq, qd, dqd, ddqd), 100), us(floor, 100)


def stages(arm: SoftArm) -> list[tuple[str, float, float | None]]:
    """``(stage, us per call, us of its bare Pinocchio calls or None)`` at a bent state of
    the lemniscate loop."""
    plant = DiscretizedArm()
    run_closed_loop(plant, arm, lemniscate, duration=2.0, progress=False)
    frames = plant.frames()
    pipe = ControlPipeline(arm, lemniscate, controller=PccController(arm, feedback="paper"))
    pipe.tick(0.0, frames)
    clock = [1e-3]

    def tick() -> None:
        clock[0] += 1e-3
        pipe.tick(clock[0], frames)

    est, ik, ctl = pipe.estimator, pipe.ik, pipe.controller
    est.update(clock[0], frames)
    tip = est.tip
    c, dc, cd, dcd, ddcd = est.c, est.dc, ik.c, ik.dc, ik.ddc
    q, v = plant.state()
    mi, di = plant._int_model, plant._int_data
    m, d = plant.model, plant.data

    def plant_floor() -> None:
        pin.forwardKinematics(m, d, q)
        pin.computeJointJacobians(m, d)
        pin.aba(mi, di, q, v, v, pin.Convention.WORLD)

    xy = arm.with_coordinates("theta_xy")
    s = xy.evaluate(ik.c, ik.dc)
    xi, xv, xa = (np.array(x) for x in (s.xi, s.xi_velocity, s.xi_drift))
    xm, xd = xy.model, pin.Data(xy.model)
    tip_frame = xm.getFrameId(f"S{arm.n_segments}")

    def ik_floor() -> None:
        pin.forwardKinematics(xm, xd, xi, xv, xa)
        pin.computeJointJacobians(xm, xd)
        pin.getFrameClassicalAcceleration(xm, xd, tip_frame, pin.LOCAL_WORLD_ALIGNED)

    p = lemniscate(1.0)
    return [
        ("plant.step(1 ms) (DiscretizedArm)", us(lambda: plant.step(1e-3), 20),
         us(plant_floor, 20)),
        ("plant.frames()", us(plant.frames), None),
        ("estimator.update", us(lambda: est.update(clock[0], frames)), None),
        ("ik.update", us(lambda: ik.update(1e-3, tip, *p)), us(ik_floor)),
        ("controller.torque_curvature", us(lambda: ctl.torque_curvature(c, dc, cd, dcd, ddcd)),
         us(rnea_floor(ctl))),
        ("pipeline.tick (all but the plant)", us(tick), None),
    ]


def extensible_tick() -> tuple[float, float]:
    """``pipeline.tick`` [us] (estimator, reference, controller) of the extensible 3-segment
    arm of ``examples/extensible_dry_run.toml`` holding its configuration, and of the same
    arm bending only (one code path: the same kernels, ``d`` = 3 or 2 coordinates each)."""
    out = []
    for extensible in (True, False):
        kw = {"axial_stiffness": 400.0, "axial_damping": 4.0} if extensible else {}
        arm = SoftArm(3, 0.11, 0.15, 0.626, 0.029, base=hanging_base(), extensible=extensible,
                      **kw)
        q = arm.layout.join(np.tile([0.3, 0.2], 3), np.full(3, 0.015))
        zero = np.zeros(arm.nq)
        pipe = ControlPipeline(arm, lambda t, q=q, z=zero: (q, z, z), rate_hz=500.0)
        frames = arm.frames(q)
        clock = [0.0]

        def tick(pipe: ControlPipeline = pipe, frames: list = frames, clock: list = clock
                 ) -> None:
            clock[0] += 2e-3
            pipe.tick(clock[0], frames)

        tick()
        out.append(us(tick))
    return out[0], out[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="loop length [s]")
    parser.add_argument("--repeat", type=int, default=3, help="closed-loop runs")
    parser.add_argument("--coordinates", default="theta_xy", choices=("phi_theta", "theta_xy"))
    args = parser.parse_args()
    print(f"load average at the start: {load()}\n")
    print("| controller step (17), n = 3 | time | bare 2 x rnea (floor) | ratio | target |")
    print("|---|---|---|---|---|")
    for c in ("phi_theta", "theta_xy"):
        t, floor = controller_step(c)
        print(f"| {c} | {t:.1f} us | {floor:.1f} us | {t / floor:.2f}x | <= 30 us |", flush=True)
    for c in ("phi_theta", "theta_xy"):  # the default controller: (17) with the modal law
        t, floor = controller_step(c, "modal")
        print(f"| {c}, modal feedback (the default) | {t:.1f} us | {floor:.1f} us | "
              f"{t / floor:.2f}x | |", flush=True)
    ext, bend = extensible_tick()
    print(f"\npipeline.tick, paper's arm holding a configuration: extensible (3 coordinates per "
          f"segment) {ext:.1f} us, bending only {bend:.1f} us")
    arm = load_arm("katzschmann2019-sim", coordinates=args.coordinates)
    print(f"\nstages of one tick ({args.coordinates}, the Sec. VI setup; load {load()}):")
    floor_tick = 0.0
    for name, t, floor in stages(arm):
        ratio = "" if floor is None else f"   bare Pinocchio {floor:6.1f} us, {t / floor:.2f}x"
        floor_tick += floor or 0.0
        print(f"  {name:<36} {t:7.1f} us{ratio}", flush=True)
    print(f"\n| {args.duration:g} s lemniscate loop, 48-joint arm, 1 kHz | real-time factor "
          f"(wall / CPU time) | per tick (wall) / its bare Pinocchio calls | tip RMS "
          f"[10 s, end] | load | target |\n|---|---|---|---|---|---|")
    run_closed_loop(DiscretizedArm(), arm, lemniscate, duration=0.5, progress=False)  # warm
    walls, cpus = [], []
    for k in range(args.repeat):
        pipe = ControlPipeline(arm, lemniscate,  # Sec. VI's loop, as the demo runs it
                               controller=PccController(arm, feedback="paper"))
        pipe.check_reference(args.duration)  # what run_closed_loop does first, untimed
        pipe.check_reference = lambda duration: None  # type: ignore[method-assign]
        cpu = time.process_time()
        log = run_closed_loop(DiscretizedArm(), arm, lemniscate, duration=args.duration,
                              pipeline=pipe, progress=False)
        cpu = time.process_time() - cpu
        per_tick = log.wall_time / len(log.t) * 1e6
        m = log.window(min(10.0, args.duration / 2))
        rms = 1e3 * float(np.sqrt(np.mean(log.tip_error[m] ** 2)))
        walls.append(log.real_time_factor)
        cpus.append(args.duration / cpu)
        print(f"| run {k + 1} | {walls[-1]:.1f}x / {cpus[-1]:.1f}x ({log.wall_time:.1f} s "
              f"wall) | {per_tick:.0f} us / {floor_tick:.0f} us = {per_tick / floor_tick:.1f}x "
              f"| {rms:.2f} mm | {load()} | >= 10x |", flush=True)
    print(f"| median of {args.repeat} | {statistics.median(walls):.1f}x / "
          f"{statistics.median(cpus):.1f}x | | | | >= 10x |")

if __name__ == "__main__":
    main()
