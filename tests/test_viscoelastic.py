"""The viscoelastic quasi-static map: a simulated tendon arm whose segments are standard
linear solids (a spring in parallel with a spring-and-damper branch), recorded as the ASL
trunk is (positions only, 100 Hz, an input delay, calibrated from its own rest recording):
the fit recovers each segment's creeping share and retardation time within 2 %, the delay
exactly, and predicts held-out motion; without memory it finds none."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, filtfilt

from pcc_pin.errors import InputError, ParameterError, ShapeError
from pcc_pin.identification.quasi_static import chain_positions, fit_curvature_map
from pcc_pin.identification.recording_io import Recording, RestCalibration, calibrate_rest
from pcc_pin.identification.tendon_fit import rms_per_body
from pcc_pin.identification.viscoelastic import creep, fit_viscoelastic_map
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.tendons import TendonLayout, Transmission

RATE = 100.0


def _relaxed_map(rng: np.random.Generator) -> tuple[SoftArm, np.ndarray, np.ndarray]:
    """A trunk-like hanging arm (one antagonistic pair per motor, two per disk in quadrature,
    each disk's set turned ~30 deg), its relaxed stiffness ``k_inf`` per segment, and the
    relaxed map ``q_e = (K_inf + C)^-1 R u`` of the taut tendons, ``R`` and ``C`` the
    transmission's generalised force differentiated here by central differences (exact: it
    is linear while both tendons of a pair are taut)."""
    base = np.eye(4)
    base[:3, :3] = np.diag([1.0, -1.0, -1.0])
    base[:3, 3] = rng.uniform(-0.1, 0.1, 3)
    L = rng.uniform(0.08, 0.12, 3)
    k_inf = rng.uniform(0.05, 0.2, 3)
    arm = SoftArm(3, L, rng.uniform(0.05, 0.2, 3), k_inf, 0.01, base=base,
                  coordinates="theta_xy")
    first = 30.0 * np.arange(3)[:, None] + [0.0, 90.0] + rng.uniform(-15, 15, (3, 2))
    layout, pairs = TendonLayout.antagonistic(3, rng.uniform(0.015, 0.025), first)
    tr = Transmission(layout, pairs, rng.uniform(0.005, 0.01, 6), rng.uniform(100, 400),
                      pretension=300.0)
    h, z6 = 1e-4, np.zeros(6)
    R = np.column_stack([(tr.generalized_force(arm, z6, h * e) - tr.generalized_force(
        arm, z6, -h * e)) / (2 * h) for e in np.eye(6)])
    C = -np.column_stack([(tr.generalized_force(arm, h * e, z6) - tr.generalized_force(
        arm, -h * e, z6)) / (2 * h) for e in np.eye(6)])
    M = np.linalg.solve(np.diag(np.repeat(k_inf, 2)) + C, R)
    return arm, k_inf, M


def _creeping(Qe: np.ndarray, k_inf: np.ndarray, k_1: np.ndarray, eta: np.ndarray
              ) -> np.ndarray:
    """The mechanical standard linear solid per coordinate, ``k_inf q + k_1 (q - q_d) =
    k_inf q_e`` and ``eta dq_d/dt = k_1 (q - q_d)``, integrated by RK4 (10 steps per
    sample) with ``q_e`` row k held over [t_k, t_k+1); ``q`` at t_k just after row k acts;
    started relaxed."""
    ki, k1, e = (np.repeat(x, 2) for x in (k_inf, k_1, eta))
    qd, out, h = Qe[0].copy(), np.empty_like(Qe), 1.0 / RATE / 10

    def rate(qd: np.ndarray, qe: np.ndarray) -> np.ndarray:
        q = (ki * qe + k1 * qd) / (ki + k1)
        return k1 * (q - qd) / e

    for k, qe in enumerate(Qe):
        out[k] = (ki * qe + k1 * qd) / (ki + k1)
        for _ in range(10):
            a = rate(qd, qe)
            b = rate(qd + h / 2 * a, qe)
            c = rate(qd + h / 2 * b, qe)
            qd = qd + h / 6 * (a + 2 * b + 2 * c + rate(qd + h * c, qe))
    return out


def _recorded(seed: int, memory: bool) -> tuple:
    rng = np.random.default_rng(seed)
    arm, k_inf, M = _relaxed_map(rng)
    k_1 = rng.uniform(0.2, 1.0, 3) * k_inf * memory
    eta = rng.uniform(0.1, 2.0, 3) * k_1 + 1e-12  # retardation times of ~0.1-2.5 s
    offsets = np.zeros((3, 3))
    offsets[:, 2] = rng.uniform(-0.005, 0.005, 3)
    offsets[:, 2] -= offsets[:, 2].mean()
    truth = RestCalibration(arm.base, offsets, 0.0)
    delay = int(rng.integers(1, 6))
    b, a = butter(2, 1.0 / (RATE / 2))
    U = filtfilt(b, a, rng.normal(size=(3200, 6)), axis=0)[100:-100]
    U *= 1.0 / np.abs(U).max(axis=0)
    Qe = U[np.maximum(np.arange(len(U)) - delay, 0)] @ M.T
    Q = _creeping(Qe, k_inf, k_1, eta)
    P = chain_positions(Q, arm.lengths, truth)
    cal = calibrate_rest(chain_positions(np.zeros((5, 6)), arm.lengths, truth), arm.lengths)
    return Recording(P, U, RATE), cal, arm, k_inf, k_1, eta, delay, M


@pytest.mark.parametrize("seed", [11])
def test_fit_recovers_the_standard_linear_solid(seed: int) -> None:
    rec, cal, arm, k_inf, k_1, eta, delay, M = _recorded(seed, memory=True)
    tr, te = rec.part(0, 2000), rec.part(2000, 3000)
    fit = fit_viscoelastic_map(tr, cal, max_delay=8)
    assert fit.delay == delay
    np.testing.assert_allclose(fit.memory, k_1 / (k_inf + k_1), rtol=0.02)
    np.testing.assert_allclose(fit.retardation, eta * (k_inf + k_1) / (k_inf * k_1),
                               rtol=0.02)
    np.testing.assert_allclose(fit.instantaneous_ratio(), (k_inf + k_1) / k_inf, rtol=0.02)
    assert np.abs(fit.M - M).max() < 0.02 * np.abs(M).max()
    assert np.abs(fit.lengths - arm.lengths).max() < 1e-6
    # open loop from the inputs alone over the whole run (the held-out part starts in the
    # creep state the run gives it), compared on the held-out part, against the memoryless
    # map fitted on the same training part
    plain = fit_curvature_map(tr, cal, max_delay=8)
    motion = rms_per_body(te.positions.mean(0)[None], te.positions)
    err = rms_per_body(fit.predict(rec)[2000:], te.positions)
    err0 = rms_per_body(plain.predict(rec)[2000:], te.positions)
    assert np.all(err < 1e-3 * motion) and np.all(err < 0.01 * err0)


def test_no_memory_found_where_there_is_none() -> None:
    rec, cal, *_ = _recorded(12, memory=False)
    fit = fit_viscoelastic_map(rec.part(0, 2000), cal, max_delay=8)
    assert np.all(fit.memory < 1e-3) and fit.residual < 1e-6


def test_too_short_a_recording() -> None:
    rec, cal, *_ = _recorded(13, memory=True)
    with pytest.raises(InputError, match="viscoelastic map needs"):
        fit_viscoelastic_map(rec.part(0, 100), cal, max_delay=2)
    with pytest.raises(ParameterError, match="max_delay must be"):
        fit_viscoelastic_map(rec.part(0, 2000), cal, max_delay=-1)
    with pytest.raises(ShapeError, match="relaxed must be"):
        creep(np.zeros((5, 6)), np.zeros(2), np.ones(2), 0.01)
    with pytest.raises(ParameterError, match="memory must be"):
        creep(np.zeros((5, 6)), np.full(3, 1.0), np.ones(3), 0.01)
