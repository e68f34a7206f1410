"""The modal feedback law (control/feedback.py) and the sampled loop's settling figures
(issue 20): the law's closed-form properties against scipy's generalised eigenproblem, the
controller's torque against the law assembled from scipy's block_diag, the predicted slowest
time constant against the decay measured after a small push, and step + push on random arms
(drawn on fixed seeds, not picked) at 1 kHz and 200 Hz."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from pcc_pin import load_arm
from pcc_pin.control.controller import PccController
from pcc_pin.control.feedback import ModalLaw, modal_gains
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.errors import InputError
from pcc_pin.sim import PCCPlant

_spec = importlib.util.spec_from_file_location(
    "robustness", Path(__file__).resolve().parents[1] / "scripts" / "robustness.py")
robustness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(robustness)  # type: ignore[union-attr]


def _spd(rng: np.random.Generator, n: int, lo: float, hi: float) -> np.ndarray:
    Q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    return (Q * np.exp(rng.uniform(math.log(lo), math.log(hi), n))) @ Q.T


def test_modal_gains_raise_every_mode_to_the_bandwidth_and_its_damping() -> None:
    rng = np.random.default_rng(3)
    w, zeta = 6.0, 0.7
    for _ in range(5):
        B, S0, D0 = _spd(rng, 8, 1e-7, 1.0), _spd(rng, 8, 0.1, 10.0), _spd(rng, 8, 1e-3, 0.5)
        Kw, Dw = modal_gains(B, S0, D0, w, zeta)
        for M in (Kw, Dw):
            np.testing.assert_allclose(M, M.T, atol=1e-12 * np.abs(M).max())
            assert np.linalg.eigvalsh(M).min() >= -1e-9 * np.abs(M).max()
        lam0, Phi = sla.eigh(S0, B)  # the open loop's modes, Phi^T B Phi = I
        om2 = np.maximum(lam0, w * w)
        np.testing.assert_allclose(Phi.T @ (S0 + Kw) @ Phi, np.diag(om2),
                                   atol=1e-7 * om2.max())
        d = np.diag(Phi.T @ (D0 + Dw) @ Phi)
        assert np.all(d >= 2 * zeta * np.sqrt(om2) * (1 - 1e-7))
        assert np.all(sla.eigh(S0 + Kw, B, eigvals_only=True) >= w * w * (1 - 1e-7))
    with pytest.raises(InputError, match="bandwidth"):
        ModalLaw(-1.0)
    with pytest.raises(InputError, match="feedback"):
        PccController(robustness.random_arm(rng), feedback="stiff")  # type: ignore[arg-type]


def _law_reference(B: np.ndarray, S0: np.ndarray, D0: np.ndarray, w: float,
                   zeta: float = 0.7) -> tuple[np.ndarray, np.ndarray]:
    """The law of control/feedback.py's docstring from scipy's generalised eigenproblem."""
    lam, Phi = sla.eigh(S0, B)  # Phi^T B Phi = I, Phi^T S0 Phi = diag(lam)
    lam = np.maximum(lam, 0.0)
    om2 = np.maximum(lam, w * w)
    d = np.maximum(2 * zeta * np.sqrt(om2) - np.diag(Phi.T @ D0 @ Phi), 0.0)
    BP = B @ Phi
    return (BP * (om2 - lam)) @ BP.T, (BP * d) @ BP.T


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_controller_adds_the_law_and_the_integral_to_17(coordinates: str) -> None:
    """The compiled step (17) + modal law + integral tick against (17) alone plus the law
    from scipy and the integral's rule written here, over ticks with a steady error."""
    from pcc_pin.control.feedback import ERROR_CLIP, INTEGRAL_SHARE
    rng = np.random.default_rng(5)
    arm = robustness.random_arm(rng, coordinates)
    modal = PccController(arm, bandwidth=4.0, integral=True, integral_time=0.05, check=False)
    paper = PccController(arm, modal.kp, modal.kd, feedback="paper")
    xy = arm.with_coordinates("theta_xy")
    K = xy.stiffness_matrix()
    T, ti = 1.0 / modal.rate_hz, 0.05
    c, cd = (rng.uniform(-0.6, 0.6, arm.nq) for _ in range(2))
    dc, dcd, ddc = np.zeros(arm.nq), rng.uniform(-0.5, 0.5, arm.nq), np.zeros(arm.nq)
    d = np.zeros(arm.nq)
    for tick in range(3):
        cd = cd + T * dcd  # a moving reference, no jump
        dc = dcd + 1e-4 * rng.normal(size=arm.nq)  # |de| tau_I < |e|: integrates
        from_chart = tick == 1 and coordinates == "phi_theta"  # the step from (phi, theta)
        if from_chart:
            q, dq = arm.chart.from_curvature(c, dc)
            qd, dqd, ddqd = arm.chart.from_curvature(cd, dcd, ddc)
            (c, dc), (cd, dcd, ddc) = (arm.chart.to_curvature(q, dq),
                                       arm.chart.to_curvature(qd, dqd, ddqd))
        Kp, Kd = arm.chart.curvature_gains(modal.kp, modal.kd, arm.stiffnesses, c)
        Kp, Kd = sla.block_diag(*Kp), sla.block_diag(*Kd)
        Kw, Dw = _law_reference(xy.mass_matrix(c), K + Kp, xy.damping_matrix(c) + Kd, 4.0)
        limit = INTEGRAL_SHARE * (np.abs(K @ cd) + np.abs(xy.gravity(c)) + 0.1 * np.diag(K))
        e = np.clip(cd - c, -ERROR_CLIP, ERROR_CLIP)
        d = np.clip(d + T / ti * np.clip((K + Kp + Kw) @ e, -limit, limit), -limit, limit)
        want = paper.torque_curvature(c, dc, cd, dcd, ddc) + paper.solve_actuation(
            c, Kw @ (cd - c) + Dw @ (dcd - dc) + d)
        got = (modal.torque(q, dq, qd, dqd, ddqd) if from_chart
               else modal.torque_curvature(c, dc, cd, dcd, ddc))
        np.testing.assert_allclose(got, want, atol=1e-8 * np.abs(want).max())
    assert np.abs(d).max() > 0
    np.testing.assert_allclose(modal.modal_feedback(c, dc, cd, dcd),
                               Kw @ (cd - c) + Dw @ (dcd - dc), atol=1e-9 * np.abs(Kw).max())


def test_the_compiled_controller_holds_its_integral_through_a_transient() -> None:
    """The compiled step's integral (``e_modal_control``, its ``tau_L`` slot): a rate error
    of 1 rad/s seen on one tick holds ``d`` at 0 while ``tau_I exp(-k T / tau_L) > |e|``,
    i.e. for ``ceil(tau_L / T ln(tau_I / |e|))`` ticks, then it integrates."""
    rng = np.random.default_rng(11)
    arm = robustness.random_arm(rng, "theta_xy")
    ctl = PccController(arm, bandwidth=4.0, integral=True, integral_time=0.05, check=False)
    T, ti, tl = 1.0 / ctl.rate_hz, ctl.integral.integral_time, ctl.integral.transient_time
    c, z = rng.uniform(-0.5, 0.5, arm.nq), np.zeros(arm.nq)
    e = np.full(arm.nq, 1e-3)  # below ERROR_CLIP
    u = rng.normal(size=arm.nq)
    ctl.torque_curvature(c, -u / np.linalg.norm(u), c + e, z, z)  # |dc_d - dc| = 1 rad/s
    ticks = 0
    while not np.any(ctl.integral.d) and ticks < 100_000:
        ctl.torque_curvature(c, z, c + e, z, z)
        ticks += 1
    assert ticks == math.ceil(tl / T * math.log(ti / np.linalg.norm(e)))


def _decay_time_constant(arm, ctl, rate_hz: float, duration: float) -> float:
    """Hold a bent posture, push by 0.02 rad/s, fit the envelope's decay of ``|c - c0|``."""
    c0 = np.tile([0.3, 0.1], arm.n_segments)
    q0 = arm.chart.from_curvature(c0)
    z = np.zeros(arm.nq)
    plant = PCCPlant(arm)
    plant.set_state(c0, np.full(arm.nq, 0.02))
    pipe = ControlPipeline(arm, lambda t: (q0, z, z), controller=ctl, rate_hz=rate_hz)
    n, dt = round(duration * rate_hz), 1.0 / rate_hz
    e = np.empty(n)
    for k in range(n):
        tick = pipe.tick(k * dt, plant.frames())
        e[k] = np.linalg.norm(plant.q - c0)
        plant.apply(tick.tau_a)
        plant.step(dt)
    # envelope: maxima over windows of a tenth of the run, fitted on the last 70 %
    m = n // 10
    env = e[: 10 * m].reshape(10, m).max(axis=1)
    t = (np.arange(10) + 0.5) * m * dt
    slope = np.polyfit(t[3:], np.log(env[3:]), 1)[0]
    return -1.0 / slope


@pytest.mark.parametrize("feedback", ["modal", "paper"])
def test_predicted_time_constant_matches_the_decay_after_a_push(feedback: str) -> None:
    """The push's decay against the sampled loop's slowest time constant; with the modal
    law's integral, the PD loop's (the integral holds through a transient: its rate's
    envelope stays above the error), not the integrator's pole ``figures()`` includes."""
    arm = robustness.random_arm(np.random.default_rng(11))
    ctl = PccController(arm, rate_hz=200.0, feedback=feedback)
    tau = (ctl.figures() if ctl.integral is None else
           ctl.loop_model().with_extra(ctl.law, None).figures(ctl.kp, ctl.kd)).time_constant
    measured = _decay_time_constant(arm, ctl, 200.0, min(6 * tau, 12.0))
    assert tau / 1.5 <= measured <= 1.5 * tau, (tau, measured)


@pytest.mark.parametrize(("seed", "rate"), [(21, 1000.0), (22, 200.0), (23, 200.0)])
def test_step_and_push_settle_on_random_arms(seed: int, rate: float) -> None:
    rng = np.random.default_rng(seed)
    arm = robustness.random_arm(rng, ("theta_xy", "phi_theta")[seed % 2])
    target = robustness.random_targets(rng, arm.n_segments)[0]
    kick = rng.uniform(-2.0, 2.0, arm.nq)
    limit = 2.0 if rate >= 1000.0 else 3.0
    step, push = robustness.step_push_run(arm, target, kick, rate, push_at=3.0,
                                          duration=3.0 + limit + 0.5)
    assert step <= limit and push <= limit, (step, push)


def test_figures_of_a_single_mode_in_closed_form() -> None:
    """One mode z = exp(s T), s = -zeta wn + i wn sqrt(1 - zeta^2): tau = 1/(zeta wn)."""
    from pcc_pin.control.settling import figures_of
    T, wn, zeta = 1e-3, 5.0, 0.3
    s = complex(-zeta * wn, wn * math.sqrt(1 - zeta * zeta))
    z = np.r_[np.exp(np.array([s, s.conjugate()]) * T), -0.5]
    f = figures_of([z, np.array([0.2])], 1.0 / T)
    assert f.time_constant == pytest.approx(1.0 / (zeta * wn), rel=1e-9)
    assert f.damping_ratio == pytest.approx(zeta, rel=1e-9)  # -0.5 lasts < 10 ticks: ignored
    assert f.settling_time == pytest.approx(math.log(100) / (zeta * wn), rel=1e-9)


def test_integral_action_integrates_clips_and_resets_on_jumps() -> None:
    from pcc_pin.control.feedback import ERROR_CLIP, JUMP, IntegralAction
    ia = IntegralAction(0.5, 1e-3)
    S, e = np.diag([2.0, 4.0]), np.array([3 * ERROR_CLIP, -0.01])
    limit = np.array([0.1, 1e-4])
    c, z = np.zeros(2), np.zeros(2)
    g = 1e-3 / 0.5
    for _ in range(3):
        d = ia.update(S, e, c, z, limit)
    # the error clipped to ERROR_CLIP, S e = (2 ERROR_CLIP, -0.04) to the bound
    np.testing.assert_allclose(d, [3 * g * min(2 * ERROR_CLIP, 0.1), -3 * g * 1e-4],
                               rtol=1e-12)
    for _ in range(600):
        d = ia.update(S, e, c, z, limit)
    np.testing.assert_allclose(d, [0.1, -1e-4], rtol=1e-12)  # at the bound
    # held while the error's rate says it is a transient (|de| tau_I > |e|)
    np.testing.assert_array_equal(ia.update(S, e, c, z, limit, de=np.array([0.3, 0.0])), d)
    # a ramp moving at its own rate is no jump; a step beyond it is
    d = ia.update(S, e, c + 0.5e-3, np.full(2, 0.5), limit)
    np.testing.assert_allclose(d, [0.1, -1e-4], rtol=1e-12)  # kept
    d = ia.update(S, e, c + 1e-3 + 1.01 * JUMP, np.full(2, 0.5), limit)
    np.testing.assert_allclose(d, [g * 0.1, -g * 1e-4], rtol=1e-12)  # from 0 again
    ia.reset()
    assert ia.d is None


def test_integral_action_holds_until_the_rates_envelope_has_decayed() -> None:
    """A rate seen once holds the integral while its envelope ``|de| tau_I exp(-t/tau_L)``
    exceeds ``|e|``, i.e. for ``tau_L ln(|de| tau_I / |e|)`` (391.2 ticks here), although
    the rate is 0 from the second tick on (a ringing mode's turning point)."""
    from pcc_pin.control.feedback import IntegralAction
    T, ti, tl = 1e-3, 0.5, 0.1
    ia = IntegralAction(ti, T, transient_time=tl)
    S, e, limit, z = np.eye(2), np.array([0.01, 0.0]), np.ones(2), np.zeros(2)
    d = ia.update(S, e, z, z, limit, de=np.array([1.0, 0.0]))
    for _ in range(391):
        d = ia.update(S, e, z, z, limit, de=z)
    np.testing.assert_array_equal(d, 0.0)  # 0.5 exp(-0.391 / 0.1) = 0.01002 > 0.01: held
    d = ia.update(S, e, z, z, limit, de=z)
    np.testing.assert_allclose(d, [T / ti * 0.01, 0.0], rtol=1e-12)


def test_an_explicit_integral_time_needs_no_stable_unfiltered_loop() -> None:
    """The rig's path (gains checked with the velocity filter, then ``check=False`` with an
    explicit ``tau_I``): where the unfiltered PD model is unstable (its slowest time
    constant inf), the envelope's ``tau_L`` falls back to ``tau_I / INTEGRAL_FACTOR``
    instead of refusing an argument the user never passed."""
    from pcc_pin.control.feedback import INTEGRAL_FACTOR
    arm = load_arm("katzschmann2019", coordinates="theta_xy")
    base = PccController(arm)
    ctl = PccController(arm, base.kp, 5.0 * base.kd, check=False, bandwidth=base.bandwidth,
                        integral=True, integral_time=1.0)
    assert math.isinf(ctl.loop_model().figures(ctl.kp, ctl.kd).time_constant)
    assert ctl.integral.transient_time == pytest.approx(1.0 / INTEGRAL_FACTOR, rel=1e-15)


@pytest.mark.parametrize("seed", [31])
def test_a_model_off_by_20_percent_holds_a_posture(seed: int) -> None:
    """The controller's model off by up to 20 % in k, beta and mass per segment: within
    0.3 % of the length after 5 s (200 Hz); without the integral the error is larger."""
    rng = np.random.default_rng(seed)
    arm = robustness.random_arm(rng, ("theta_xy", "phi_theta")[seed % 2])
    target = robustness.random_targets(rng, arm.n_segments)[0]
    errors = [robustness.mismatch_run(arm, target, np.random.default_rng([seed, 1]), 200.0,
                                      integral=integral) for integral in (True, False)]
    assert errors[0] <= 0.3 and errors[0] < errors[1], errors


def test_summary_prints_the_settling_figures(capsys: pytest.CaptureFixture[str]) -> None:
    from pcc_pin.cli import main
    assert main(["summary", "--preset", "katzschmann2019-sim", "--rate", "200"]) == 0
    out = capsys.readouterr().out
    want = PccController(load_arm("katzschmann2019-sim"), rate_hz=200.0).figures()
    assert f"slowest time constant {want.time_constant:.3g} s" in out
    assert "static tip stiffness" in out and "at 200 Hz" in out
    assert main(["summary", "--rate", "-1"]) != 0


def _settle_draw(seed: int, index: int):  # noqa: ANN202
    """Arm ``index`` of ``scripts/robustness.py --section settle --seed seed`` (its draws, in
    order) with its moving reference's ``theta0, phi0``."""
    rng = np.random.default_rng([seed, 20])
    for _ in range(index + 1):
        arm = robustness.random_arm(rng)
        n = arm.n_segments
        robustness.random_targets(rng, n)
        rng.uniform(-2.0, 2.0, arm.nq)
        theta0, phi0 = rng.uniform(0.3, 0.6, n), rng.uniform(-math.pi, math.pi, n)
        rng.uniform(0.8, 1.2, (3, n))  # the 20 % model error's factors
    return arm.with_coordinates(("theta_xy", "phi_theta")[index % 2]), theta0, phi0


@pytest.mark.parametrize(("seed", "index"), [(2024, 14), (47, 0), (48, 1)])
def test_unblended_moving_reference_within_1_percent_at_200_hz(seed: int, index: int) -> None:
    """Issue 20's unblended moving reference from straight, default controller and plant at
    200 Hz: the shape within 1 % of the length over [3, 5] s. (2024, 14) is the study's worst
    arm (5 segments, k 0.22-9.8 N m/rad) while the plant accepted 1e-5 rad per step: 3.9 %
    (0.27 % with 20 us steps); the others are fresh draws."""
    arm, theta0, phi0 = _settle_draw(seed, index)
    assert robustness.moving_run(arm, theta0, phi0, 200.0) <= 1.0
