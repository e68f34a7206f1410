"""A tendon arm in the closed loop: controller (17)'s segment moments allocated to motor
angles every tick (``TendonPlant.apply``), the motors' limits kept."""

from __future__ import annotations

import numpy as np

from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.controller import PccController
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.model.presets import load_arm
from pcc_pin.model.tendons import TendonLayout, Transmission
from pcc_pin.sim.tendon_plant import TendonPlant


def test_controller_drives_a_tendon_arm_to_a_target() -> None:
    arm = load_arm("katzschmann2019", coordinates="theta_xy")
    layout, pairs = TendonLayout.antagonistic(3, 0.02, 30.0 * np.arange(3)[:, None] + [0.0, 90.0])
    tr = Transmission(layout, pairs, 0.02, 1000.0, pretension=60.0, limits=np.pi)
    plant = TendonPlant(arm, tr, max_step=1e-3)
    q_star = np.array([0.3, 0.2, -0.2, 0.3, 0.4, -0.1])
    ctrl = PccController(arm, kp=np.full(6, 0.5), kd=np.full(6, 0.02), rate_hz=200.0)
    pipe = ControlPipeline(arm, lambda t: (q_star, np.zeros(6), np.zeros(6)), controller=ctrl)
    log = run_closed_loop(plant, arm, None, duration=3.0, rate_hz=200.0, pipeline=pipe,
                          progress=False)
    assert np.linalg.norm(log.tip[-1] - arm.frames(q_star)[-1][:3, 3]) < 1e-4
    assert np.abs(log.q[-1] - q_star).max() < 1e-4
    assert np.all(np.abs(plant.motors) <= tr.limits)
    assert np.all(tr.tensions(plant.arm, plant.q, plant.motors) > 0)  # taut throughout
