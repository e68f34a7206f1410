"""A controller of your own, written in Python: tested in simulation, then run on the rig.

The law here is a PD on the curvature vectors around the model's gravity and stiffness,
``A(c) tau_a = G(c) + K c + k_p (c_d - c) - k_d dc`` (not the package's controller (17)), on
the package's estimator of the configuration from the motion-capture frames. Any object with
``arm`` and ``tick(t, frames, stamp=None) -> Tick`` runs the same way:
``run_closed_loop(plant, arm, None, T, rate, pipeline=law)`` in simulation and
``run_hardware(config, pipeline=law)`` on the rig, where its commands pass the rig's watchdog,
limits and chamber allocation and the log is the rig's. Here the rig is the dry run of
``examples/dry_run.toml`` (CSV valves, simulated frames); on a real arm, the configuration of
your valves and motion capture (``examples/modbus.toml``, ``examples/mocap.toml``).

    python examples/own_controller.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pcc_pin import PCCPlant, run_closed_loop
from pcc_pin.control.estimation import ConfigurationEstimator
from pcc_pin.control.pipeline import Tick
from pcc_pin.hardware.config import load_config
from pcc_pin.hardware.rig import run_hardware
from pcc_pin.model.arm import SoftArm

CONFIG = Path(__file__).resolve().parent / "dry_run.toml"


class CurvaturePD:
    """``tau_a = A(c)^-1 (G(c) + K c + kp (c_r - c) - kd dc)`` [N m] at the estimated curvature
    vectors ``c`` [rad] and rates ``dc`` [rad/s] (``theta_xy``), ``c_r`` going from straight
    to ``c_des`` over ``ramp`` [s] (a smooth step: a jump from rest would trip the rig's slew
    limit, 100 bar/s in ``examples/dry_run.toml``, at the first tick)."""

    def __init__(self, arm: SoftArm, c_des: np.ndarray, kp: float, kd: float,
                 ramp: float = 1.0) -> None:
        self.arm = arm  # the rig's arm (its coordinates are the log's)
        self.xy = arm.with_coordinates("theta_xy")
        self.estimator = ConfigurationEstimator.for_arm(arm)
        self.c_des, self.kp, self.kd, self.ramp = np.asarray(c_des, float), kp, kd, ramp
        self.t0: float | None = None

    def tick(self, t: float, frames: list[np.ndarray], stamp: float | None = None) -> Tick:
        e = self.estimator.estimate(t if stamp is None else stamp, frames)
        self.t0 = t if self.t0 is None else self.t0
        r = min(1.0, (t - self.t0) / self.ramp)
        c_r = r * r * (3.0 - 2.0 * r) * self.c_des
        s = self.xy.evaluate(e.c, e.dc)  # B, G, K, A, ... of the model at the estimate
        u = s.G + s.K @ e.c + self.kp * (c_r - e.c) - self.kd * e.dc
        q_r, zero = self.arm.chart.from_curvature(c_r), np.zeros(self.arm.nq)
        return Tick(e.q, e.dq, q_r, zero, zero, e.tip, self.arm.tip(q_r),
                    np.linalg.solve(s.A, u))


def main() -> None:
    cfg = load_config(CONFIG)
    arm, duration, rate = cfg.arm, 3.0, cfg.loop.rate_hz
    c_des = np.tile([0.3, -0.2], arm.n_segments)  # a posture [rad]
    k = float(arm.stiffnesses.max())

    def law() -> CurvaturePD:  # each run its own estimator
        return CurvaturePD(arm, c_des, kp=k, kd=0.002)

    sim = run_closed_loop(PCCPlant(arm), arm, None, duration, rate, pipeline=law(),
                          progress=False)
    rig = run_hardware(cfg, dry_run=True, duration=duration, realtime=False, pipeline=law())
    for name, log in (("simulation", sim), ("dry run", rig)):
        error = 1e3 * np.linalg.norm(log.tip[-1] - log.tip_des[-1])
        print(f"{name}: tip {error:.3f} mm from its target after {duration:g} s, peak "
              f"|tau_a| {np.abs(log.tau_a).max():.3f} N m")
    print(rig.summary())


if __name__ == "__main__":
    main()
