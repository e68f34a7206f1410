"""Gains designed for the sampled loop: the rule, the stability check, and their agreement
with simulation.

Independent references: scipy's matrix exponential; one nonlinear ``PCCPlant.step`` from a
perturbed equilibrium (central differences of the simulator, not of the code under test);
the closed loop itself (gains the check calls unstable diverge, gains it calls stable decay).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from pcc_pin import PccPinError, SoftArm, load_arm
from pcc_pin.control import (
    PccController,
    check_gains,
    default_gains,
    gain_margin,
    stability_margin,
)
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.stability import LoopModel, expm, linearisation, sample_plant
from pcc_pin.errors import DivergenceError, InputError, UnstableGainsError
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import PCCPlant

#: Issue 10's lightly damped arm: the old defaults (kd = 0.2 > beta = 0.1) diverged at 0.05 s.
LIGHT = dict(n_segments=4, length=0.25, mass=0.25, stiffness=2.0, damping=0.1)


def light(coordinates: str = "theta_xy") -> SoftArm:
    return SoftArm(**LIGHT, base=hanging_base(), coordinates=coordinates)


def test_rule_in_closed_form() -> None:
    """k_P = min(2.5 k, beta/(2T)), k_D = beta/2 - k_P T/2; phi carries k in phi_theta."""
    arm = SoftArm(2, [0.1, 0.2], [0.1, 0.2], [1.0, 0.4], [0.05, 0.001], coordinates="theta_xy")
    for rate in (1000.0, 200.0):
        T = 1.0 / rate
        kp_s = np.minimum(2.5 * np.array([1.0, 0.4]), np.array([0.05, 0.001]) / (2 * T))
        kd_s = np.array([0.05, 0.001]) / 2 - kp_s * T / 2
        kp, kd = default_gains(arm, rate)
        np.testing.assert_allclose(kp, np.repeat(kp_s, 2), rtol=1e-12)
        np.testing.assert_allclose(kd, np.repeat(kd_s, 2), rtol=1e-12)
        kp, kd = default_gains(arm.replace(coordinates="phi_theta"), rate)
        np.testing.assert_allclose(kp, np.column_stack([kp_s + [1.0, 0.4], kp_s]).ravel())
        np.testing.assert_allclose(kd, np.repeat(kd_s, 2))
    # the cap binds at 200 Hz on the second segment (beta/k = 0.0025): k_D + k_P T/2 = beta/2
    kp, kd = default_gains(arm, 200.0)
    assert kd[2] + kp[2] / 400 == pytest.approx(0.0005)


def test_paper_gains_kept_where_they_pass() -> None:
    arm = load_arm("katzschmann2019")
    kp, kd = default_gains(arm, 1000.0)
    np.testing.assert_array_equal(kp, [1.2, 0, 1.1, 0, 1.0, 0])
    kp, kd = default_gains(arm, 20.0)  # k_D + k_P T/2 = 0.032 > beta/2: the rule instead
    assert kp[1] > 0 and kd[0] + (kp[0] - 0.626) / 40 == pytest.approx(0.029 / 2)


@pytest.mark.parametrize("coordinates", ["theta_xy", "phi_theta"])
def test_rule_has_its_design_gain_margin(coordinates: str) -> None:
    """The computed stable scale of the rule's gains is its design margin 2 (the quasi-static
    bound binds), on arms of both bases and very different damping."""
    arms = [light(coordinates),
            SoftArm(5, [0.3, 0.2, 0.1, 0.1, 0.05], [0.4, 0.2, 0.05, 0.05, 0.02],
                    [8.0, 2.0, 0.3, 0.3, 0.2], [0.3, 0.1, 0.02, 0.03, 0.01],
                    coordinates=coordinates)]
    for arm in arms:
        kp, kd = default_gains(arm, 1000.0)
        g = gain_margin(arm, kp, kd, 1000.0)
        assert 1.9 < g < 2.1, (arm, g)


def test_matrix_exponential_against_scipy() -> None:
    lin = linearisation(light(), np.r_[0.5, 0.1, -0.3, 0.2, 0.4, 0.0, 0.1, 0.6])
    nq = lin.B.shape[0]
    L = np.linalg.cholesky(lin.B)
    Li = np.linalg.inv(L)
    M = np.zeros((3 * nq, 3 * nq))
    M[:nq, nq:2 * nq] = np.eye(nq)
    M[nq:2 * nq, :nq] = -Li @ (lin.K + lin.dG - lin.dA) @ Li.T
    M[nq:2 * nq, nq:2 * nq] = -Li @ lin.D @ Li.T
    M[nq:2 * nq, 2 * nq:] = Li
    for T in (1e-4, 1e-3, 1e-2):
        want = scipy.linalg.expm(M * T)
        # scaling and squaring loses digits in proportion to |M T| (its squarings): the two
        # agree to round-off times the 1-norm (8e2-8e4 here)
        tol = 1e-14 * np.abs(M * T).sum(axis=0).max()
        assert np.abs(expm(M * T) - want).max() < tol * np.abs(want).max()


@pytest.mark.parametrize("base", ["hanging", "upright"])
def test_linearised_plant_matches_one_simulator_step(base: str) -> None:
    """The linear ``pccplant`` model of one period against ``PCCPlant.step`` itself, from an
    equilibrium held by its moment, perturbed (central differences of the simulator)."""
    arm = light().replace(base=hanging_base() if base == "hanging" else np.eye(4))
    c0 = np.r_[0.4, 0.1, -0.2, 0.3, 0.3, -0.1, 0.0, 0.2]
    sp = sample_plant(linearisation(arm, c0), 1000.0, "pccplant")
    lin = sp.lin
    rng = np.random.default_rng(4)
    for _ in range(3):
        dx = rng.standard_normal(16) * 1e-5
        dw = rng.standard_normal(8) * 1e-5

        def step(sign: float, dx: np.ndarray = dx, dw: np.ndarray = dw) -> np.ndarray:
            plant = PCCPlant(arm)
            plant.set_state(c0 + sign * dx[:8], sign * dx[8:])
            plant.apply(lin.tau0 + np.linalg.solve(lin.A, sign * dw))
            plant.step(1e-3)
            return np.r_[plant.q - c0, plant.v]

        want = (step(1.0) - step(-1.0)) / 2
        # the model's state is (y, y') with x = Tx y (mass-normalised)
        Tx, Ti = np.kron(np.eye(2), sp.Tx), np.kron(np.eye(2), np.linalg.inv(sp.Tx))
        got = Tx @ (sp.Phi @ (Ti @ dx) + sp.Gam @ dw)
        assert np.abs(got - want).max() < 1e-4 * np.abs(want).max()


def test_old_defaults_on_the_lightly_damped_arm_are_refused_with_the_bound() -> None:
    arm = light()
    with pytest.raises(UnstableGainsError) as info:
        PccController(arm, kp=np.full(8, 5.0), kd=np.full(8, 0.2))
    msg = str(info.value)
    assert "\n" not in msg and "1000 Hz" in msg and "kd <" in msg
    # the bound it names: along the gains, about half of them (exact continuous plant)
    s = float(msg.split("stable below ")[1].split("x")[0])
    assert 0.45 < s < 0.52
    assert isinstance(info.value, PccPinError) and isinstance(info.value, InputError)
    # the hint quotes the default controller's gains (the compliant rule), not the stiff rule's
    assert "default_gains(arm, 1000, time_constant=0.3)" in msg
    default = PccController(arm)  # what the hint must quote: this controller's own gains
    assert f"are kp {[float(f'{x:.4g}') for x in default.kp]}" in msg
    ctl = PccController(arm, kp=np.full(8, 5.0), kd=np.full(8, 0.2), check=False)
    assert ctl.margin is None
    kp, kd = default_gains(arm, 1000.0)
    assert check_gains(arm, kp, kd, 1000.0) < 1.0
    assert stability_margin(arm, np.full(8, 5.0), np.full(8, 0.2), 1000.0) > 1.5


def test_divergence_names_the_gains_when_they_are_beyond_the_bound() -> None:
    arm = light()
    ctl = PccController(arm, kp=np.full(8, 5.0), kd=np.full(8, 0.2), check=False)
    hold = np.r_[0.3, 0.0, 0.2, 0.1, 0.0, 0.2, 0.1, 0.0]

    def ref(t: float):
        return hold, np.zeros(8), np.zeros(8)

    pipe = ControlPipeline(arm, ref, controller=ctl)
    with pytest.raises(DivergenceError, match="beyond the stable bound at 1000 Hz") as info:
        run_closed_loop(PCCPlant(arm), arm, ref, 1.0, pipeline=pipe, progress=False)
    assert "\n" not in str(info.value) and info.value.log.t[-1] < 0.2


def test_the_loop_passes_its_rate_to_the_gains() -> None:
    arm = light()
    pipe = ControlPipeline(arm, lambda t: (np.zeros(8),) * 3, rate_hz=250.0)
    assert pipe.controller.rate_hz == 250.0
    np.testing.assert_allclose(pipe.controller.kd, default_gains(
        arm, 250.0, time_constant=pipe.controller.time_constant)[1])
    with pytest.raises(InputError, match="designed for 250 Hz but the loop runs at 1000 Hz"):
        run_closed_loop(PCCPlant(arm), arm, None, 0.01, 1000.0, pipeline=pipe, progress=False)
    with pytest.raises(InputError, match="rate_hz"):
        default_gains(arm, 0.0)
    with pytest.raises(InputError, match="gain_margin"):
        default_gains(arm, 1000.0, gain_margin=1.0)


def _regulate(arm: SoftArm, kp: np.ndarray, kd: np.ndarray, c0: np.ndarray,
              duration: float) -> tuple[float, float]:
    """Hold ``c0`` from a 1e-3 rad perturbation on the arm's own PCCPlant: (first, last)
    error norm, or (first, inf) if it diverged."""
    xy = arm.with_coordinates("theta_xy")
    q0 = arm.chart.from_curvature(c0)

    def ref(t: float):
        return q0, np.zeros(arm.nq), np.zeros(arm.nq)

    plant = PCCPlant(xy)
    plant.set_state(c0 + 1e-3 * np.cos(np.arange(arm.nq)), np.zeros(arm.nq))
    pipe = ControlPipeline(arm, ref, controller=PccController(arm, kp, kd, check=False))
    try:
        log = run_closed_loop(plant, arm, ref, duration, pipeline=pipe, progress=False,
                              max_moment=20.0)
    except DivergenceError:
        return 1e-3, math.inf
    c = arm.chart.to_curvature(log.q)
    err = np.linalg.norm(c - c0, axis=1)
    return float(err[0]), float(err[-100:].max())


@pytest.mark.parametrize("arm", [
    light(),
    SoftArm(2, [0.3, 0.15], [0.4, 0.1], [8.0, 0.5], [0.3, 0.03], coordinates="phi_theta"),
], ids=["light-hanging-xy", "upright-phi_theta"])
def test_stability_margin_agrees_with_simulation(arm: SoftArm) -> None:
    """Along the rule's gains, the stable scale s* of the sampled continuous arm: 0.9 s* holds
    the arm (the error decays), 1.1 s* diverges; the margin says which. (Not the ``pccplant``
    model of one RA34PW2 step per period: near the bound the plant's error control takes
    smaller steps and follows the ODE, where one 1 ms step would stay stable up to 12 %
    further on the upright arm: 5.36 against 4.78.)"""
    kp, kd = default_gains(arm, 1000.0)
    lm = LoopModel(arm, 1000.0, plant="exact",
                   configurations=[np.tile([0.4, 0.2], arm.n_segments)])
    s = lm.stable_scale(kp, kd, tol=1e-2)
    assert 1.5 < s < 20.0  # stable with margin (2-segment arms have fewer fast modes)
    c0 = np.tile([0.4, 0.2], arm.n_segments)
    assert lm.margin(0.9 * s * kp, 0.9 * s * kd) < 1.0 < lm.margin(1.1 * s * kp, 1.1 * s * kd)
    first, last = _regulate(arm, 0.9 * s * kp, 0.9 * s * kd, c0, 0.6)
    assert last < first
    first, last = _regulate(arm, 1.1 * s * kp, 1.1 * s * kd, c0, 0.6)
    assert last == math.inf or last > 10 * first


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_a_kp_too_large_for_any_kd_is_named_so(coordinates):
    """kp = 120 N m/rad on the paper's arm at 1 kHz (a TOML's ``kp = [120, ...]``): no kd is
    stable (the sampled loop's spectral radius stays >= 1 over a kd sweep), and the message
    says so, naming kp and its bound 2 beta / T, instead of a negative bound on kd."""
    arm = load_arm("katzschmann2019", coordinates=coordinates)
    kp = np.full(arm.nq, 120.0)
    for kd in np.linspace(0.0, 0.2, 9):
        assert stability_margin(arm, kp, np.full(arm.nq, kd), 1000.0) >= 1.0
    with pytest.raises(UnstableGainsError) as info:
        check_gains(arm, kp, np.full(arm.nq, 0.01), 1000.0)
    text = str(info.value)
    assert "no kd is stable with this kp" in text and "kp = 120 N m/rad" in text
    assert f"below about {2 * 0.029 / 1e-3:.4g} N m/rad" in text
    assert "below about -" not in text and len(text.splitlines()) == 1
