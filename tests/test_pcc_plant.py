"""PCCPlant: the four-stage Rosenbrock-W step, its order, energy behaviour and error control.

References are independent of the step: scipy's Radau on ``arm.forward_dynamics`` (checked
against a point-mass Lagrangian elsewhere), the energy of ``arm.kinetic_energy`` and
``arm.potential_energy``, and Richardson ratios of the plant against itself.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pcc_pin import SoftArm, load_arm, run_closed_loop
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.errors import DivergenceError, ParameterError
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import PCCPlant
from pcc_pin.sim.pcc_plant import MAX_STEP, STEP_TOLERANCE
from pcc_pin.sim.plant import Plant


def two_segments(damping: float) -> SoftArm:
    return SoftArm(2, [0.2, 0.15], [0.3, 0.2], [2.0, 1.5], damping, base=hanging_base(),
                   coordinates="theta_xy")


def energy(arm: SoftArm, q: np.ndarray, v: np.ndarray) -> float:
    return arm.kinetic_energy(q, v) + arm.potential_energy(q)


def fixed_steps(arm: SoftArm, q, v, tau, h: float, T: float):
    """The bare scheme (no error control): ``ArmState.step`` at a fixed step."""
    out = []
    for _ in range(int(round(T / h))):
        q, v, *_ = arm.evaluate(q, v).step(tau, h)
        out.append((q, v))
    return out


def test_the_step_is_third_order():
    arm = two_segments(0.05)
    q0, v0 = np.array([0.3, 0.8, -1.0, 0.6]), np.array([0.5, 0.0, 0.2, -1.0])
    tau = np.array([0.1, -0.2, 0.05, 0.1])
    T = 0.05

    def f(_, x):
        return np.concatenate([x[4:], arm.forward_dynamics(x[:4], x[4:], tau)])

    ref = solve_ivp(f, (0, T), np.concatenate([q0, v0]), method="Radau", rtol=1e-11,
                    atol=1e-13).y[:4, -1]
    err = [np.abs(fixed_steps(arm, q0, v0, tau, h, T)[-1][0] - ref).max()
           for h in (2.5e-4, 1.25e-4, 6.25e-5)]
    assert err[0] / err[1] > 6.5 and err[1] / err[2] > 6.5, err  # 8 for third order


def test_undamped_energy_error_shrinks_with_the_step_and_stays_bounded():
    """No damping, no input, released from a bend: the bare scheme's energy error shrinks
    faster than h^2; the plant (error control at its defaults) keeps it below 1e-3 of |E|,
    where the bare scheme at 1 ms is off by 6 %."""
    arm = two_segments(0.0)
    q0, v0, zero = np.array([0.4, -0.3, 0.4, -0.3]), np.zeros(4), np.zeros(4)
    E0 = energy(arm, q0, v0)
    worst = []
    for h in (1e-3, 5e-4, 2.5e-4):
        run = fixed_steps(arm, q0, v0, zero, h, 0.5)
        worst.append(max(abs(energy(arm, q, v) - E0) for q, v in run))
    assert worst[0] > 1e-2 * abs(E0)
    assert worst[0] / worst[1] > 4 and worst[1] / worst[2] > 4, worst
    plant = PCCPlant(arm)
    plant.set_state(q0, v0)
    errs = []
    for _ in range(500):
        plant.step(1e-3)
        errs.append(plant.energy() - E0)
    assert np.abs(errs).max() < 1e-3 * abs(E0)
    assert plant.steps > 500  # the error control took smaller steps here


def test_damping_only_dissipates():
    arm = two_segments(0.02)
    plant = PCCPlant(arm)
    plant.set_state(np.array([0.4, -0.3, 0.4, -0.3]), np.zeros(4))
    E = [plant.energy()]
    for _ in range(300):
        plant.step(1e-3)
        E.append(plant.energy())
    dE = np.diff(E)
    assert dE.max() < 1e-9 * abs(E[0]) and E[-1] < E[0] - 1e-3 * abs(E[0])


def test_one_step_per_period_and_accuracy_on_the_sec6_loop():
    """The lemniscate under controller (17) on the Sec. VI arm: one step per 1 ms period;
    replaying its moments open loop, the plant's tip converges at second order (Richardson
    ratio ~5 between steps of 1, 0.5 and 0.25 ms) and is within 0.25 mm at 1 ms."""
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    plant = PCCPlant(arm)
    log = run_closed_loop(plant, arm, lemniscate, duration=0.5, progress=False)
    assert plant.steps == 500
    tips = {}
    for h in (1e-3, 5e-4, 2.5e-4):
        p = PCCPlant(arm, max_step=h)
        run = []
        for tau in log.tau_a:
            p.apply(tau)
            p.step(1e-3)
            run.append(arm.tip(p.q))
        tips[h] = np.array(run)
    d1 = np.abs(tips[1e-3] - tips[2.5e-4]).max()
    d2 = np.abs(tips[5e-4] - tips[2.5e-4]).max()
    assert 3.5 < d1 / d2 < 7 and d1 < 2.5e-4, (d1, d2)


def test_max_step_semantics_and_protocol():
    arm = load_arm("katzschmann2019", coordinates="theta_xy")
    plant = PCCPlant(arm)
    assert isinstance(plant, Plant) and plant.max_step == MAX_STEP and STEP_TOLERANCE > 0
    plant.step(0.2)  # at rest, straight: settles under gravity
    n0, t0 = plant.steps, plant.time
    plant.step(5 * MAX_STEP)
    assert plant.steps - n0 == 5 and plant.time == pytest.approx(t0 + 5 * MAX_STEP)
    plant.reset()
    assert plant.time == 0.0 and plant.steps == 0 and not plant.q.any()
    with pytest.raises(ParameterError, match="max_step"):
        PCCPlant(arm, max_step=0.0)
    with pytest.raises(ParameterError, match="dt"):
        plant.step(-1.0)


def test_stiff_arm_stays_finite_when_straight():
    """Straight start (B full rank in theta_xy), the paper arm's stiff light segments, a
    moment step: nothing blows up, and the arm settles at the static solution."""
    arm = load_arm("katzschmann2019", coordinates="theta_xy")
    plant = PCCPlant(arm)
    tau = np.array([0.02, -0.01, 0.0, 0.01, -0.02, 0.0])
    plant.apply(tau)
    plant.step(9.0)  # the slowest mode decays as exp(-1.7 t)
    assert np.all(np.isfinite(plant.q)) and np.abs(plant.v).max() < 1e-5
    s = arm.evaluate(plant.q)
    static = s.G + s.K @ plant.q - s.A @ tau  # zero at rest
    assert np.abs(static).max() < 1e-6 and np.abs(tau).max() > 1e-2


def test_bends_past_a_full_circle_are_refused():
    arm = SoftArm(1, 0.1, 0.1, 0.5, 0.02, coordinates="theta_xy")
    plant = PCCPlant(arm)
    plant.apply(np.array([14.0, 14.0]))  # static bend ~40 rad
    with pytest.raises(DivergenceError, match="2 pi"):
        plant.step(0.1)


@pytest.mark.parametrize("method", ["ra34pw2", "ros2"])
def test_plants_of_one_arm_stepped_in_turn_run_as_each_alone(method: str):
    """Plants of one arm share its engine's work array (``PlantStepper``) and keep only their
    carry (moments, reused derivatives): three of them stepped in turn, under moments held
    8 periods and redrawn, give bit for bit the runs of the same plants each on an arm of
    its own (a separate engine: a work array of its own), the reuse taken and refused (one
    carry for all three fails it: each then reuses the others' derivatives)."""
    rng = np.random.default_rng(2512)

    def draw() -> SoftArm:
        return SoftArm(3, rng.uniform(0.1, 0.2, 3), rng.uniform(0.05, 0.2, 3),
                       rng.uniform(0.5, 2.0, 3), 0.02, base=hanging_base(),
                       coordinates="theta_xy")

    state = rng.bit_generator.state
    alone = []
    for _ in range(4):  # the same arm four times
        rng.bit_generator.state = state
        alone.append(draw())
    shared = alone.pop()
    assert len({id(a._engine) for a in alone + [shared]}) == 4
    together = [PCCPlant(shared, reuse_derivatives=True, method=method) for _ in range(3)]
    apart = [PCCPlant(a, reuse_derivatives=True, method=method) for a in alone]
    assert together[0]._stepper._PW is together[2]._stepper._PW  # the premise
    # held for 8 periods (the derivatives carried from period to period), then a jump
    moments = np.repeat(rng.normal(0.0, 0.05, (5, 3, 6)), 8, axis=0)
    for tick in moments:
        for p, tau in zip(together, tick):
            p.apply(tau)
            p.step(0.01)
    for k, (p, plant) in enumerate(zip(apart, together)):
        for tau in moments[:, k]:
            p.apply(tau)
            p.step(0.01)
        assert np.array_equal(p.q, plant.q) and np.array_equal(p.v, plant.v)
        assert (p.steps, p.rejected) == (plant.steps, plant.rejected)
    assert sum(p.steps for p in together) > 3 * 40 * 10 and any(p.rejected for p in together)
