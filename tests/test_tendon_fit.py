"""Identification from a recording: a simulated tendon arm recorded as the ASL trunk is
(positions only, 100 Hz, an input delay), calibrated from its own rest recording, fitted, and
predicted open loop on held-out inputs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, filtfilt

from pcc_pin.errors import InputError, ParameterError
from pcc_pin.identification.baselines import (
    apply_linear_map,
    fit_arx,
    fit_linear_map,
    simulate_arx,
)
from pcc_pin.identification.recording_io import Recording, calibrate_rest
from pcc_pin.identification.tendon_fit import (
    TendonFit,
    identify_from_recording,
    predict,
    rms_per_body,
)
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.tendons import TendonLayout, Transmission
from pcc_pin.sim.tendon_plant import TendonPlant

RATE = 100.0


def _trunk_like(seed: int):
    """Three hanging segments, one antagonistic pair per motor (two per disk in quadrature,
    each disk's set turned ~30 deg), parameters drawn across a trunk-like range."""
    rng = np.random.default_rng(seed)
    base = np.eye(4)
    base[:3, :3] = np.diag([1.0, -1.0, -1.0])  # hanging down
    base[:3, 3] = rng.uniform(-0.1, 0.1, 3)
    L = rng.uniform(0.08, 0.12, 3)
    arm = SoftArm(3, L, rng.uniform(0.05, 0.2, 3), rng.uniform(0.1, 0.5, 3),
                  rng.uniform(0.01, 0.05, 3), base=base, coordinates="theta_xy")
    first = 30.0 * np.arange(3)[:, None] + [0.0, 90.0] + rng.uniform(-15, 15, (3, 2))
    layout, pairs = TendonLayout.antagonistic(3, rng.uniform(0.015, 0.025), first)
    kt = rng.uniform(100.0, 400.0)
    tr = Transmission(layout, pairs, rng.uniform(0.005, 0.01, 6), kt, pretension=300.0)
    offsets = np.zeros((3, 3))
    offsets[:, 2] = rng.uniform(-0.005, 0.005, 3)  # bodies a few mm along the axis
    offsets[:, 2] -= offsets[:, 2].mean()  # (their mean is the base's height: a convention)
    delay = int(rng.integers(1, 6))
    return arm, layout, pairs, tr, offsets, delay, rng


def _record(arm, tr, offsets, U: np.ndarray, delay: int) -> np.ndarray:
    """Bodies' positions at 100 Hz, motor row k - delay held over [t_k, t_k+1)."""
    plant = TendonPlant(arm, tr, max_step=2e-3)
    P = np.empty((len(U), 3, 3))
    for k in range(len(U)):
        F = plant.frames()
        P[k] = [F[i + 1][:3, 3] + F[i + 1][:3, :3] @ offsets[i] for i in range(3)]
        plant.apply_motors(U[max(0, k - delay)])
        plant.step(1.0 / RATE)
    return P


def _smooth_inputs(rng: np.random.Generator, n: int, peak: float) -> np.ndarray:
    """Smooth random motor angles [rad] (band-limited to ~1 Hz), the trunk's kind of run."""
    b, a = butter(2, 1.0 / (RATE / 2))
    U = filtfilt(b, a, rng.normal(size=(n + 200, 6)), axis=0)[100:-100]
    return U * peak / np.abs(U).max(axis=0)


@pytest.mark.parametrize("seed", [7])
def test_fit_recovers_a_simulated_tendon_arm(seed: int) -> None:
    arm, layout, pairs, tr, offsets, delay, rng = _trunk_like(seed)
    rest = _record(arm, tr, offsets, np.zeros((20, 6)), 0)
    cal = calibrate_rest(rest, arm.lengths)
    assert np.abs(cal.base - arm.base).max() < 1e-9
    U = _smooth_inputs(rng, 900, 0.5)
    P = _record(arm, tr, offsets, U, delay)
    train = Recording(P[:600], U[:600], RATE)
    held_out = Recording(P[600:], U[600:], RATE)
    # a layout whose angles are only nominal (0/90 + 30 deg per disk): the fit finds them
    nominal = TendonLayout(3, layout.anchors, layout.radii[:, 0],
                           np.array([[a, a + 180.0] for a in
                                     [0, 90, 30, 120, 60, 150]]).ravel())
    fit = identify_from_recording(arm, nominal, pairs, train, cal, max_delay=8)
    assert fit.delay == delay and fit.problems == () and fit.residual < 0.01
    assert np.allclose(fit.arm.stiffnesses, arm.stiffnesses, rtol=0.02)
    assert np.allclose(fit.arm.dampings, arm.dampings, rtol=0.02)
    true_g = 2 * tr.stiffness[0] * tr.pulley_radius
    assert np.allclose(fit.gains, true_g, rtol=0.02)
    assert fit.tendon_stiffness == pytest.approx(2 * tr.stiffness[0], rel=0.02)
    true_angles = layout.angles_deg[0::2, 0]
    assert np.abs(np.angle(np.exp(1j * np.deg2rad(fit.angles_deg - true_angles)))).max() \
        < np.deg2rad(0.5)
    # open loop from the inputs alone, simulated over the whole run (so that the held-out
    # part starts in the state and with the delayed inputs the run gives it), compared on
    # the held-out part; the data-driven baselines fitted on the same training part
    whole = Recording(P, U, RATE)
    ho = held_out.positions
    phys = rms_per_body(predict(fit, whole, max_step=2e-3)[600:], ho)
    lin = rms_per_body(apply_linear_map(fit_linear_map(train.inputs, train.positions),
                                        held_out.inputs, 3), ho)
    arx = rms_per_body(simulate_arx(fit_arx(train.inputs, train.positions), U, P)[600:], ho)
    motion = rms_per_body(ho.mean(0)[None], ho)
    assert np.all(phys < 0.02 * motion)
    assert np.all(phys < lin / 3) and np.all(phys < arx / 3)

def test_bad_arguments() -> None:
    arm, layout, pairs, tr, offsets, delay, rng = _trunk_like(1)
    cal = calibrate_rest(np.zeros((1, 3, 3)) + np.array([[0, 0, -0.1], [0, 0, -0.2],
                                                          [0, 0, -0.3]]), arm.lengths)
    rec = Recording(np.zeros((100, 3, 3)), np.zeros((100, 5)), RATE)
    with pytest.raises(InputError, match="inputs"):
        identify_from_recording(arm, layout, pairs, rec, cal)
    rec = Recording(np.zeros((100, 3, 3)), np.zeros((100, 6)), RATE)
    with pytest.raises(ParameterError, match="window"):
        identify_from_recording(arm, layout, pairs, rec, cal, window=8)
    with pytest.raises(ParameterError, match="max_delay"):
        identify_from_recording(arm, layout, pairs, rec, cal, max_delay=-1)
    with pytest.raises(InputError, match="samples"):
        identify_from_recording(arm, layout, pairs, rec.part(0, 20), cal, max_delay=2)
    # a fit without damping (negative estimates are clipped to 0) is refused by predict
    undamped = TendonFit(arm.replace(damping=[0.01, 0.0, 0.01]), tr, np.ones(6), 1.0,
                         np.zeros(6), 0, 0.01, {}, 0.95, offsets, np.zeros(1))
    with pytest.raises(ParameterError, match="damping"):
        predict(undamped, rec)
