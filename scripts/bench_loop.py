"""Where a closed-loop tick goes, and what ArmState allows the control code.

Two rows of issue 12's table depend on the control layer: the controller step (17) at
n = 3 (target <= 30 us) and the 60 s lemniscate loop on the 48-joint discretized arm
(target >= 10x real time). This script measures both with the control code as it is, and
with a prototype of eq. (17) written from ``ArmState`` calls alone (``prototype_torque``:
``arm.evaluate``, ``state.feedforward``, ``state.D``, ``state.solve_actuation``), checked
against ``PccController.torque`` (same moments to rounding) and then run in the same loop
through a ``PccController`` whose ``torque`` it replaces. Also times each stage of a tick
(plant, frames, estimator, IK, controller). Times: minimum over repeats of batch means.

Usage: ``python scripts/bench_loop.py [--duration 60] [--coordinates theta_xy]``.
"""

from __future__ import annotations

import argparse
import timeit
from collections.abc import Callable

import numpy as np

from pcc_pin import load_arm
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.controller import PccController
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.model.arm import SoftArm
from pcc_pin.sim import DiscretizedArm


def us(fn: Callable[[], object], number: int = 500, repeat: int = 7) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def prototype_torque(ctl: PccController, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray,
                     dq_des: np.ndarray, ddq_des: np.ndarray) -> np.ndarray:
    """Eq. (17) in the curvature vector from ArmState calls alone: ``A(c)^-1 (B cdd_d +
    C(c, cd) cd_d + G + K c_d + D cd_d + Kp (c_d - c) + Kd (cd_d - cd))``."""
    chart = ctl.arm.chart
    c, dc = chart.to_curvature(q, dq)
    cd, dcd, ddcd = chart.to_curvature(q_des, dq_des, ddq_des)
    s = ctl._xy.evaluate(c, dc)  # the controller's theta_xy model
    u = s.feedforward(dcd, ddcd) + s.K @ cd + s.D @ dcd
    Kp, Kd = chart.curvature_gains(ctl.kp, ctl.kd, ctl.arm.stiffnesses, c)
    n = ctl.arm.n_segments
    u += (Kp @ (cd - c).reshape(n, 2, 1) + Kd @ (dcd - dc).reshape(n, 2, 1)).reshape(2 * n)
    return s.solve_actuation(u, ctl.eps)


class PrototypeController(PccController):
    """``PccController`` with :func:`prototype_torque` (the benchmark's stand-in)."""

    def torque(self, q, dq, q_des, dq_des, ddq_des):  # noqa: ANN001, ANN201
        return prototype_torque(self, q, dq, q_des, dq_des, ddq_des)


def controller_step(coordinates: str) -> tuple[float, float, float]:
    """(control code's torque [us], prototype [us], largest difference [N m]) at n = 3."""
    arm = load_arm("katzschmann2019").with_coordinates(coordinates)
    ctl = PccController(arm)
    rng = np.random.default_rng(0)
    q, dq, qd, dqd, ddqd = (rng.uniform(-1, 1, arm.nq) for _ in range(5))
    diff = np.abs(ctl.torque(q, dq, qd, dqd, ddqd)
                  - prototype_torque(ctl, q, dq, qd, dqd, ddqd)).max()
    return (us(lambda: ctl.torque(q, dq, qd, dqd, ddqd), 2000),
            us(lambda: prototype_torque(ctl, q, dq, qd, dqd, ddqd), 2000), float(diff))


def stages(arm: SoftArm) -> dict[str, float]:
    """Per-call cost of each stage of a tick, at a bent state of the lemniscate loop."""
    plant = DiscretizedArm()
    run_closed_loop(plant, arm, lemniscate, duration=2.0, progress=False)
    frames = plant.frames()
    pipe = ControlPipeline(arm, lemniscate)
    pipe.tick(0.0, frames)
    clock = [1e-3]

    def tick() -> None:
        clock[0] += 1e-3
        pipe.tick(clock[0], frames)

    q, dq = pipe.estimator.update(clock[0], frames)
    ik, ctl = pipe.ik, pipe.controller
    args = (q, dq, ik.q, ik.dq, ik.dq)
    return {
        "plant.step(1 ms) (DiscretizedArm)": us(lambda: plant.step(1e-3), 200),
        "plant.frames()": us(plant.frames),
        "estimator.update": us(lambda: pipe.estimator.update(clock[0], frames)),
        "ik.update": us(lambda: ik.update(1e-3, frames[-1][:3, 3], *lemniscate(1.0))),
        "controller.torque": us(lambda: ctl.torque(*args)),
        "prototype_torque (ArmState)": us(lambda: prototype_torque(ctl, *args)),
        "pipeline.tick (all but the plant)": us(tick),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="loop length [s]")
    parser.add_argument("--coordinates", default="theta_xy", choices=("phi_theta", "theta_xy"))
    args = parser.parse_args()
    print("| controller step (17), n = 3 | control code | ArmState prototype | target |")
    print("|---|---|---|---|")
    for c in ("phi_theta", "theta_xy"):
        cur, proto, diff = controller_step(c)
        print(f"| {c} | {cur:.1f} us | {proto:.1f} us (same moments to {diff:.0e} N m) "
              f"| <= 30 us |", flush=True)
    arm = load_arm("katzschmann2019-sim", coordinates=args.coordinates)
    print(f"\nstages of one tick ({args.coordinates}, the Sec. VI setup):")
    for name, v in stages(arm).items():
        print(f"  {name:<40} {v:8.1f} us", flush=True)
    print(f"\n| {args.duration:g} s lemniscate loop, 48-joint arm, 1 kHz | real-time factor "
          f"| target |\n|---|---|---|")
    for name, controller in (("control code", None),
                             ("ArmState prototype controller", PrototypeController(arm))):
        pipe = ControlPipeline(arm, lemniscate, controller=controller)
        log = run_closed_loop(DiscretizedArm(), arm, lemniscate, duration=args.duration,
                              pipeline=pipe, progress=False)
        print(f"| {name} | {log.real_time_factor:.1f}x ({log.wall_time:.1f} s wall; tip RMS "
              f"[10 s, end] {1e3 * np.sqrt(np.mean(log.tip_error[log.window(10.0)] ** 2)):.2f}"
              f" mm) | >= 10x |", flush=True)


if __name__ == "__main__":
    main()
