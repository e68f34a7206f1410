"""One loop for simulation and hardware (control.loop.run_ticks), and one envelope check.

References: the simulated closed loop against the hardware loop on an identical plant behind
ideal valves (no lag, no saturation: the pressures reproduce the moments), and envelopes
written out by hand; moments [N m] and axial forces [N] are never held to each other's limit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pcc_pin import SoftArm, run_closed_loop
from pcc_pin.control.loop import Envelope, envelope_problem
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import posture_reference
from pcc_pin.errors import DivergenceError
from pcc_pin.hardware.frames import PlantFrames
from pcc_pin.hardware.loop import run_loop
from pcc_pin.hardware.valves import ChamberLayout, SimulatedValves
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import PCCPlant

RNG = np.random.default_rng(20261224)


def test_the_closed_loop_is_the_hardware_loop_on_ideal_valves() -> None:
    """A random arm: run_closed_loop (moments applied as they are) and run_loop (allocated
    to 4 chambers per segment, sent to ideal valves on an identical plant, the plant stepped
    as the loop's world) see the same frames, compute the same moments, log the same rows."""
    n = int(RNG.integers(2, 4))
    L, m = RNG.uniform(0.08, 0.2), RNG.uniform(0.05, 0.3)
    k, b = RNG.uniform(0.3, 2.0), RNG.uniform(0.01, 0.08)

    def arm() -> SoftArm:
        return SoftArm(n, L, m, k, b, base=hanging_base())

    ref = lambda t: posture_reference(t, n)  # noqa: E731
    rate, duration = 500.0, 0.6
    torque = run_closed_loop(PCCPlant(arm(), max_step=1e-3), arm(), ref, duration, rate,
                             progress=False)
    plant = PCCPlant(arm(), max_step=1e-3)
    layout = ChamberLayout(n, alpha=5.0, p_max=50.0)  # wide: nothing saturates
    valves = SimulatedValves(plant, layout)
    hw = run_loop(ControlPipeline(arm(), ref, rate_hz=rate), layout, valves, PlantFrames(plant),
                  world=valves, rate_hz=rate, duration=duration, realtime=False)
    assert not hw.saturated.any() and hw.t.size == torque.t.size == 300
    # k / rate, and the plant's own clock (the frames' stamp) summed step by step
    np.testing.assert_allclose(hw.t, torque.t, rtol=0, atol=1e-13)
    # the only difference: the pressures' moments equal tau_a to the allocation's round-off
    achieved = np.array([layout.moments(p) for p in hw.pressures])
    np.testing.assert_allclose(achieved, hw.tau_a, rtol=0, atol=1e-12)
    for name in ("q", "dq", "tip", "tau_a"):
        np.testing.assert_allclose(getattr(hw, name), getattr(torque, name), rtol=0,
                                   atol=1e-9, err_msg=name)


def test_the_envelope_keeps_moments_and_forces_apart() -> None:
    axial = np.array([2, 5])
    tau = np.array([0.5, -0.2, 30.0, 0.1, 0.9, -40.0])  # 0.9 N m, 40 N
    assert envelope_problem(tau, axial, max_moment=1.0, max_force=50.0) is None
    assert envelope_problem(tau, axial, 0.8, 50.0) == ("|tau_a| = 0.9 N m above max_moment "
                                                      "0.8 N m")
    assert envelope_problem(tau, axial, 1.0, 39.0) == ("|axial force| = 40 N above max_force "
                                                      "39 N")
    assert envelope_problem(tau, np.zeros(0, int), 1.0, 1e9) == ("|tau_a| = 40 N m above "
                                                                "max_moment 1 N m")
    assert "non-finite" in envelope_problem(np.r_[tau[:5], np.nan], axial, 1e9, 1e9)


def test_the_closed_loop_holds_axial_forces_to_max_force_not_max_moment() -> None:
    """An extensible arm holding its elongations: its peak axial force is above its peak
    moment; a max_moment between the two is no divergence, a max_force below the force is."""
    arm = SoftArm(2, 0.12, 0.1, 0.8, 0.05, base=hanging_base(), extensible=True,
                  axial_stiffness=60.0, axial_damping=1.0)
    q_des = np.array([0.3, 0.2, 0.02, -0.2, 0.4, -0.01])
    zero = np.zeros(6)

    def ref(t: float):
        return q_des, zero, zero

    free = run_closed_loop(PCCPlant(arm), arm, ref, 0.4, 1000.0, progress=False)
    ax = arm.layout.axial_index
    force = np.abs(free.tau_a[:, ax]).max()
    moment = np.abs(np.delete(free.tau_a, ax, axis=1)).max()
    assert force > 1.5 * moment  # the case the envelope must keep apart
    limit = (force + moment) / 2
    log = run_closed_loop(PCCPlant(arm), arm, ref, 0.4, 1000.0, progress=False,
                          max_moment=limit)
    np.testing.assert_array_equal(log.tau_a, free.tau_a)
    with pytest.raises(DivergenceError, match=r"^closed loop diverged at t = .*: \|axial "
                       r"force\| = .* N above max_force"):
        run_closed_loop(PCCPlant(arm), arm, ref, 0.4, 1000.0, progress=False,
                        max_force=0.9 * force)


def test_the_compiled_envelope_test_is_the_envelopes_judgement() -> None:
    """``kernels.e_envelope`` (the simulated loop's test a tick) passes exactly the commands
    that ``envelope_problem`` and the tip's distance (numpy, ``math.hypot``) pass: random
    commands around the limits, NaN and inf, forces above ``max_moment``, tips near the
    reach, sizes it does not hold."""
    from pcc_pin.model import kernels

    rng = np.random.default_rng(11)
    for trial in range(400):
        m = int(rng.integers(2, 10))
        axial = np.sort(rng.choice(m, int(rng.integers(0, m // 2 + 1)), replace=False))
        max_moment, max_force, reach = rng.uniform(0.5, 5.0), rng.uniform(5.0, 80.0), 1.0
        tau = rng.uniform(-1.2, 1.2, m) * max_moment
        tau[axial] = rng.uniform(-1.2, 1.2, axial.size) * max_force
        if trial % 7 == 0:
            tau[rng.integers(m)] = rng.choice([np.nan, np.inf, -np.inf])
        base = rng.uniform(-1.0, 1.0, 3)
        tip = base + rng.normal(size=3) / math.sqrt(3) * rng.uniform(0.8, 1.2)
        mask = np.zeros(m)
        mask[axial] = 1.0
        E = np.concatenate([(max_moment, max_force, reach), base, mask])
        inside = (envelope_problem(tau, axial, max_moment, max_force) is None
                  and math.hypot(*(tip - base).tolist()) <= reach)
        assert (kernels.e_envelope(tau, tip, E) == 0) == inside, trial
        # the loops' Envelope: the same judgement, a reason whenever it is outside; without
        # a reach (the watchdog) only the command counts
        assert (Envelope(axial, max_moment, max_force, base, reach).problem(tau, tip)
                is None) == inside, trial
        assert ((Envelope(axial, max_moment, max_force).problem(tau, tip) is None)
                == (envelope_problem(tau, axial, max_moment, max_force) is None)), trial
    env = Envelope(np.array([2]), 1.0, 10.0, np.zeros(3), 1.0)
    assert "farther than 1 m" in env.problem(np.zeros(3), np.array([np.nan, 0.0, 0.0]))
    assert "3-vector" in env.problem(np.zeros(3), np.zeros(2))
    assert "do not fit" in env.problem(np.zeros(2), np.zeros(3))
    assert env.problem(np.zeros(4), np.zeros(3)) is None  # the mask resized
    assert kernels.e_envelope(np.zeros(3), np.zeros(3), np.zeros(6 + 4)) == 1  # sizes
    assert kernels.e_envelope(np.zeros(3), np.zeros(2), np.r_[1.0, 1.0, 1.0, np.zeros(6)]) == 1
