"""identify_from_steps: known PCC parameters back, the Sec. VI arm's k ~ 2 and beta ~ 0.5,
an honest report, clear errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import Radau

from pcc_pin import SoftArm, load_arm
from pcc_pin.errors import DivergenceError, InputError, ParameterError, ShapeError
from pcc_pin.identification import IdentificationReport, identify_from_steps
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import DiscretizedArm, PCCPlant

SEC7 = dict(k=0.626, beta=0.029)
HANGING = dict(length=[0.12, 0.10, 0.08], mass=[0.2, 0.15, 0.1], k=[0.9, 0.6, 0.4],
               beta=[0.04, 0.025, 0.015])


def hanging_arm(**kw: object) -> SoftArm:
    return SoftArm(3, HANGING["length"], HANGING["mass"], HANGING["k"], HANGING["beta"],
                   base=hanging_base(), **kw)  # type: ignore[arg-type]


class ScaledActuator:
    """A plant whose actuator delivers ``gain`` times the commanded moment."""

    def __init__(self, plant: PCCPlant, gain: float) -> None:
        self.plant, self.gain, self.n_segments = plant, gain, plant.n_segments

    @property
    def time(self) -> float:
        return self.plant.time

    def reset(self) -> None:
        self.plant.reset()

    def frames(self) -> list[np.ndarray]:
        return self.plant.frames()

    def apply(self, tau_a: np.ndarray) -> None:
        self.plant.apply(self.gain * np.asarray(tau_a, dtype=float))

    def step(self, dt: float) -> None:
        self.plant.step(dt)


class ReferencePlant:
    """The PCC model integrated by Radau IIA (order 5, stiff) to rtol 1e-6.

    ``PCCPlant``'s semi-implicit Euler adds numerical damping (``+0.2-0.4 %`` of beta at its
    default 0.2 ms substep): fine for a 1 % check, too much to check a confidence interval
    whose half-width is ~0.03 %. This plant has none to speak of.
    """

    def __init__(self, arm: SoftArm) -> None:
        self.arm = arm.replace(coordinates="theta_xy")
        self.n_segments = arm.n_segments
        self.reset()

    def reset(self) -> None:
        self.time, self.tau = 0.0, np.zeros(self.arm.nq)
        self._restart(np.zeros(2 * self.arm.nq))

    def _restart(self, x: np.ndarray) -> None:
        n = self.arm.nq

        def f(t: float, x: np.ndarray) -> np.ndarray:
            return np.concatenate([x[n:], self.arm.forward_dynamics(x[:n], x[n:], self.tau)])

        self.x = x
        self.solver = Radau(f, self.time, x, np.inf, rtol=1e-6, atol=1e-9)

    def frames(self) -> list[np.ndarray]:
        return self.arm.frames(self.x[: self.arm.nq])

    def apply(self, tau_a: np.ndarray) -> None:
        self.tau = np.asarray(tau_a, dtype=float).copy()
        self._restart(self.x)  # the right-hand side changed: restart the stepper here

    def step(self, dt: float) -> None:
        target = self.time + dt
        while self.solver.t < target:
            self.solver.step()
        self.x, self.time = self.solver.dense_output()(target), target


def wrong(arm: SoftArm) -> SoftArm:
    """What the identification starts from: lengths and masses right, the rest wrong."""
    return arm.replace(stiffness=3.0, damping=0.3)


# --------------------------------------------------------------------------- PCC plants
@pytest.fixture(scope="module")
def sec7():
    true = SoftArm(3, 0.11, 0.15, SEC7["k"], SEC7["beta"])  # upright base, phi_theta
    return identify_from_steps(PCCPlant(true), wrong(true), duration=0.3)


@pytest.fixture(scope="module")
def hanging():
    return identify_from_steps(PCCPlant(hanging_arm()), wrong(hanging_arm()), duration=0.3)


@pytest.fixture(scope="module")
def scaled():
    plant = ScaledActuator(PCCPlant(hanging_arm()), 0.8)
    return identify_from_steps(plant, wrong(hanging_arm()), duration=0.3)


@pytest.fixture(scope="module")
def reference():
    true = SoftArm(3, 0.11, 0.15, SEC7["k"], SEC7["beta"])
    return identify_from_steps(ReferencePlant(true), wrong(true), duration=0.1)


@pytest.mark.parametrize("name, k, beta", [
    ("sec7", SEC7["k"], SEC7["beta"]), ("hanging", HANGING["k"], HANGING["beta"])])
def test_recovers_pcc_parameters(request, name, k, beta):
    out = request.getfixturevalue(name)
    r = out.report
    np.testing.assert_allclose(r.k, k, rtol=0.01)
    np.testing.assert_allclose(r.beta, beta, rtol=0.01)
    np.testing.assert_allclose(r.alpha, 1.0, rtol=0.01)
    # Measured: k, alpha within 0.15 %, beta within 0.5 % (the plant's explicit Coriolis
    # and gravity leave a first-order error in its own dynamics).
    np.testing.assert_allclose(r.k, k, rtol=3e-3)
    np.testing.assert_allclose(out.arm.stiffnesses, r.k)
    np.testing.assert_allclose(out.arm.dampings, r.beta)


def test_returned_arm_keeps_everything_else(sec7, hanging):
    assert sec7.arm.coordinates == "phi_theta"
    np.testing.assert_allclose(sec7.arm.lengths, 0.11)
    np.testing.assert_allclose(sec7.arm.masses, 0.15)
    np.testing.assert_allclose(hanging.arm.base, hanging_base())
    np.testing.assert_allclose(hanging.arm.lengths, HANGING["length"])


def test_scaled_actuator_gives_its_gain(scaled):
    r = scaled.report
    np.testing.assert_allclose(r.alpha, 0.8, rtol=0.01)
    np.testing.assert_allclose(r.k, HANGING["k"], rtol=0.01)
    np.testing.assert_allclose(r.beta, HANGING["beta"], rtol=0.01)


def test_report_on_pcc_plant(sec7):
    r = sec7.report
    assert isinstance(r, IdentificationReport)
    assert not r.gain_fixed and r.n_experiments == 3 and r.n_samples == 3 * 1201
    for f in r.fits:
        assert f.rms.shape == (3,) and f.r2.shape == (3,)
        assert np.all(f.r2 > 0.9999), f
    assert r.fit("integrated").n_rows > 100 and r.fit("level ends").n_rows == 8 * 3
    for ci, se, x in ((r.k_ci, r.k_se, r.k), (r.beta_ci, r.beta_se, r.beta),
                      (r.alpha_ci, r.alpha_se, r.alpha)):
        assert ci.shape == (3, 2) and np.all(se > 0)
        assert np.all(ci[:, 0] < x) and np.all(x < ci[:, 1])
        assert np.all(ci[:, 1] - ci[:, 0] < 0.01 * np.abs(x))  # tight: under 0.5 % each side
    np.testing.assert_allclose(r.covariance[:, 0, 0], r.k_se ** 2)
    text = str(r)
    for word in ("k [N m/rad]", "beta [N m s/rad]", "alpha", "+-95%", "integrated",
                 "level ends", "R^2"):
        assert word in text
    assert f"{r.k[0]:.4g}" in text
    with pytest.raises(InputError, match="static"):
        r.fit("static")


def test_confidence_intervals_contain_the_truth(reference):
    r = reference.report
    assert np.all((r.k_ci[:, 0] <= SEC7["k"]) & (SEC7["k"] <= r.k_ci[:, 1])), r.k_ci
    assert np.all((r.beta_ci[:, 0] <= SEC7["beta"]) & (SEC7["beta"] <= r.beta_ci[:, 1])), \
        r.beta_ci
    assert np.all((r.alpha_ci[:, 0] <= 1.0) & (1.0 <= r.alpha_ci[:, 1])), r.alpha_ci
    # ... and they are not vacuous: measured errors ~1e-4, half-widths ~2-3e-4 relative.
    assert np.all(r.k_ci[:, 1] - r.k_ci[:, 0] < 2e-3 * SEC7["k"])
    assert np.all(r.beta_ci[:, 1] - r.beta_ci[:, 0] < 2e-3 * SEC7["beta"])
    assert np.all(r.alpha_disc > 0)  # the 2 dt refit contributes


# --------------------------------------------------------------------------- Sec. VI arm
@pytest.fixture(scope="module")
def discretized_fixed_gain():
    return identify_from_steps(DiscretizedArm(), wrong(load_arm("katzschmann2019-sim")),
                               gain=1.0)


@pytest.fixture(scope="module")
def discretized():
    return identify_from_steps(DiscretizedArm(), wrong(load_arm("katzschmann2019-sim")))


def test_discretized_arm_with_known_gain(discretized_fixed_gain):
    """Six 12 N m/rad joints in series: 2; six 3 N m s/rad dampers: 0.5.

    Measured: k = 1.95, 2.02, 2.04, 2.02; beta = 0.536, 0.503, 0.500, 0.501.
    """
    r = discretized_fixed_gain.report
    np.testing.assert_allclose(r.k, 2.0, rtol=0.05)
    np.testing.assert_allclose(r.beta, 0.5, rtol=0.10)
    assert np.all(r.alpha == 1.0) and r.gain_fixed and np.all(r.alpha_se == 0)
    assert np.all(r.fit("integrated").r2 > 0.99)
    assert r.wall_time > 0  # its figure: scripts/identify_example.py prints it


def test_discretized_arm_with_fitted_gain(discretized):
    """alpha absorbs the PCC model's few-percent gravity mismatch; k/alpha does not move.

    Measured: alpha = 0.96, 0.94, 0.90, 0.78; k = 1.82, 1.88, 1.79, 1.56;
    k/alpha = 1.90, 1.99, 2.00, 2.01; beta/alpha = 0.535, 0.502, 0.500, 0.501.
    """
    r = discretized.report
    np.testing.assert_allclose(r.k / r.alpha, 2.0, rtol=0.06)
    np.testing.assert_allclose(r.beta / r.alpha, 0.5, rtol=0.10)
    assert np.all((0.7 < r.alpha) & (r.alpha < 1.02))
    np.testing.assert_allclose(r.k, 2.0, rtol=0.25)
    assert np.all(r.fit("integrated").r2 > 0.99) and np.all(r.fit("level ends").r2 > 0.99)


# --------------------------------------------------------------------------- small runs
@pytest.fixture()
def one_segment():
    return SoftArm(1, 0.1, 0.1, 0.5, 0.02)


def test_progress_callable_and_bar(one_segment):
    calls = []
    out = identify_from_steps(PCCPlant(one_segment), one_segment, duration=0.05, window=0.02,
                              progress=lambda done, total: calls.append((done, total)))
    assert calls and calls[-1][0] == calls[-1][1]
    assert all(b[0] >= a[0] for a, b in zip(calls, calls[1:]))
    # 50 ms experiments on a lightly damped segment: a rough fit, but the right one
    np.testing.assert_allclose(out.report.k, 0.5, rtol=0.1)

    class Bar:
        total, n = None, 0

        def update(self, k):
            self.n += k

    bar = Bar()
    identify_from_steps(PCCPlant(one_segment), one_segment, amplitudes=[0.05, 0.1],
                        axes=["x", (0.0, -2.0)], segments="all", duration=0.05, window=0.02,
                        gain=[1.0], progress=bar)
    assert bar.total is not None and bar.n == bar.total


def test_too_large_a_bend_is_refused(one_segment):
    # refused by the staircase's bend check, or before it by the plant, which stops at a
    # bend of 2 pi (where the PCC model degenerates)
    with pytest.raises(DivergenceError, match="amplitudes|moments held are too large"):
        identify_from_steps(PCCPlant(one_segment), one_segment, amplitudes=[20.0],
                            duration=0.5)


@pytest.mark.parametrize("kwargs, error, name", [
    (dict(dt=0.0), ParameterError, "dt"), (dict(dt=-1e-3), ParameterError, "dt"),
    (dict(dt=float("nan")), ParameterError, "dt"), (dict(dt="fast"), ParameterError, "dt"),
    (dict(duration=0.0), ParameterError, "duration"),
    (dict(duration=-1.0), ParameterError, "duration"),
    (dict(duration=float("inf")), ParameterError, "duration"),
    (dict(duration=2e-3), ParameterError, "duration"),
    (dict(window=0.0), ParameterError, "window"), (dict(window=1e-3), ParameterError, "window"),
    (dict(confidence=1.0), ParameterError, "confidence"),
    (dict(amplitudes=[0.0, 0.0]), ParameterError, "amplitudes"),
    (dict(amplitudes=[[0.1]]), ShapeError, "amplitudes"),
    (dict(amplitudes=[float("nan")]), ParameterError, "amplitudes"),
    (dict(axes="z"), InputError, "axes"), (dict(axes=[(0.0, 0.0)]), InputError, "axes"),
    (dict(axes=[]), InputError, "axes"),
    (dict(segments="some"), InputError, "segments"),
    (dict(gain=0.0), ParameterError, "gain"), (dict(gain=[1.0, 1.0]), ShapeError, "gain"),
    (dict(progress=3), InputError, "progress"),
])
def test_bad_arguments(one_segment, kwargs, error, name):
    with pytest.raises(error, match=name):
        identify_from_steps(PCCPlant(one_segment), one_segment, **kwargs)


def test_bad_plant_or_arm(one_segment):
    with pytest.raises(ShapeError, match="segments"):
        identify_from_steps(PCCPlant(SoftArm(2, 0.1, 0.1, 0.5, 0.02)), one_segment)
    with pytest.raises(ShapeError, match="segments"):
        identify_from_steps(DiscretizedArm(), load_arm("katzschmann2019"))
    with pytest.raises(InputError, match="plant"):
        identify_from_steps(object(), one_segment)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="arm"):
        identify_from_steps(PCCPlant(one_segment), "arm")  # type: ignore[arg-type]


def test_base_mismatch(one_segment):
    # The discretized arm hangs; the Sec. VI preset with the default base stands up.
    with pytest.raises(ParameterError, match="base"):
        identify_from_steps(DiscretizedArm(), load_arm("katzschmann2019-sim", base=np.eye(4)))
    moved = one_segment.replace(base=np.diag([1.0, 1.0, 1.0, 1.0]) + np.eye(4, k=3) * 0.1)
    with pytest.raises(ParameterError, match="base"):
        identify_from_steps(PCCPlant(one_segment), moved)
