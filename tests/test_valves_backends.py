"""Valve interface safety rules, the CSV dry-run backend and the simulated valves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pcc_pin.errors import (
    HardwareError,
    InputError,
    NonFiniteError,
    ParameterError,
    SafetyStop,
    ShapeError,
)
from pcc_pin.hardware.valves import (
    ChamberLayout,
    CsvValves,
    SimulatedValves,
    ValveBackend,
    read_csv_pressures,
)


class RecordingValves(ValveBackend):
    """Records what would reach the wire."""

    def __init__(self, n: int = 4, **kwargs: object) -> None:
        super().__init__(n, **kwargs)  # type: ignore[arg-type]
        self.wire: list[np.ndarray] = []
        self.released = 0
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def _write(self, pressures_bar: np.ndarray) -> None:
        self.wire.append(pressures_bar.copy())

    def _release(self) -> None:
        self.released += 1


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class FakePlant:
    """The Plant protocol's surface: records the held moment, steps time."""

    def __init__(self, n_segments: int) -> None:
        self.n_segments = n_segments
        self.time = 0.0
        self.tau = np.zeros(2 * n_segments)
        self.applied: list[np.ndarray] = []

    def reset(self) -> None:
        self.time = 0.0
        self.tau = np.zeros(2 * self.n_segments)

    def frames(self) -> list[np.ndarray]:
        return [np.eye(4) for _ in range(self.n_segments + 1)]

    def apply(self, tau_a: np.ndarray) -> None:
        self.tau = np.array(tau_a, dtype=float)
        self.applied.append(self.tau.copy())

    def step(self, dt: float) -> None:
        self.time += dt


# ----------------------------------------------------------------------- base class rules
@pytest.mark.parametrize("command, error, match", [
    ([0.1, 0.2, 0.3], ShapeError, r"pressures_bar must have shape \(4,\)"),
    ([[0.1, 0.2], [0.3, 0.4]], ShapeError, "shape"),
    ([0.1, np.nan, 0.3, 0.4], NonFiniteError, "finite"),
    ([0.1, np.inf, 0.3, 0.4], NonFiniteError, "finite"),
    ([0.1, 2.5, 0.3, 0.4], ParameterError, r"chambers \[1\]"),
    ([-0.01, 0.2, 0.3, 0.4], ParameterError, r"\[0.0, 2.0\] bar"),
    ("high", ShapeError, "pressures_bar"),
])
def test_bad_commands_never_reach_the_wire(command: object, error: type, match: str) -> None:
    v = RecordingValves()
    v.send([0.5, 0.5, 0.5, 0.5])
    with pytest.raises(error, match=match):
        v.send(command)
    assert len(v.wire) == 1
    np.testing.assert_array_equal(v.last_sent, [0.5] * 4)


def test_slew_limit_vents_and_stops() -> None:
    v = RecordingValves(max_slew=2.0)
    v.send([0.0, 0.1, 0.0, 0.0])  # first command: no time reference yet
    v.t = 0.1
    v.send([0.0, 0.3, 0.0, 0.0])  # 0.2 bar in 0.1 s = 2 bar/s: allowed
    v.t = 0.2
    with pytest.raises(SafetyStop, match="chamber 1"):
        v.send([0.0, 0.6, 0.0, 0.0])  # 3 bar/s
    np.testing.assert_array_equal(v.wire[-1], np.zeros(4))
    assert len(v.wire) == 3  # the bad command was not written, the vent was
    v.t = 0.2
    v.send([0.0, 0.0, 0.0, 0.0])  # repeating the current state within one tick is fine


def test_close_vents_is_idempotent_and_blocks_sends() -> None:
    v = RecordingValves()
    v.send([1.0, 0.0, 0.5, 0.0])
    v.close()
    v.close()
    assert v.closed and v.released == 1
    np.testing.assert_array_equal(v.wire[-1], np.zeros(4))
    assert len(v.wire) == 2
    with pytest.raises(HardwareError, match="closed"):
        v.send(np.zeros(4))
    v.vent()  # a no-op once closed
    assert len(v.wire) == 2


def test_context_manager_vents_on_exception() -> None:
    v = RecordingValves()
    with pytest.raises(RuntimeError, match="controller blew up"):
        with v:
            v.send([1.0, 1.0, 0.0, 0.0])
            raise RuntimeError("controller blew up")
    assert v.closed
    np.testing.assert_array_equal(v.wire[-1], np.zeros(4))


def test_backend_parameters_are_checked() -> None:
    with pytest.raises(ParameterError, match="n_chambers"):
        RecordingValves(0)
    with pytest.raises(ParameterError, match="p_min < p_max"):
        RecordingValves(4, p_min=1.0, p_max=0.5)
    with pytest.raises(ParameterError, match="max_slew"):
        RecordingValves(4, max_slew=-1.0)


# ------------------------------------------------------------------------------ CSV
def test_csv_dry_run_replays_to_the_same_pressures(tmp_path) -> None:
    path = tmp_path / "dry.csv"
    clock = FakeClock()
    rng = np.random.default_rng(0)
    sent = rng.uniform(0, 2, (20, 12))
    sent[3, 5] = 2.0
    sent[4] = 0.0
    with CsvValves(path, 12, clock=clock) as v:
        for k, p in enumerate(sent):
            clock.t = 100.0 + 0.001 * (k + 1)
            v.send(p)
        clock.t = 100.5
    t, P = read_csv_pressures(path)
    assert P.shape == (21, 12)
    np.testing.assert_array_equal(P[:20], sent)  # exact: 17 significant digits
    np.testing.assert_array_equal(P[20], np.zeros(12))  # close() vented
    np.testing.assert_allclose(t[:20], 0.001 * np.arange(1, 21), atol=1e-12)
    assert t[20] == pytest.approx(0.5)
    assert path.read_text().splitlines()[0] == "t," + ",".join(f"p_{j}" for j in range(1, 13))


def test_csv_rejects_bad_commands_without_a_row(tmp_path) -> None:
    path = tmp_path / "dry.csv"
    with CsvValves(path, 3) as v:
        v.send([0.1, 0.2, 0.3])
        for bad in ([0.1, np.nan, 0.3], [0.1, 3.0, 0.3], [0.1, 0.2]):
            with pytest.raises((NonFiniteError, ParameterError, ShapeError)):
                v.send(bad)
    _, P = read_csv_pressures(path)
    np.testing.assert_array_equal(P, [[0.1, 0.2, 0.3], [0, 0, 0]])


def test_read_csv_pressures_rejects_foreign_files(tmp_path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("time,a,b\n0,1,2\n")
    with pytest.raises(InputError, match="header"):
        read_csv_pressures(bad)
    ragged = tmp_path / "ragged.csv"
    ragged.write_text("t,p_1,p_2\n0,1,2\n0.1,1\n")
    with pytest.raises(ShapeError, match="row 3"):
        read_csv_pressures(ragged)
    empty = tmp_path / "empty.csv"
    empty.write_text("t,p_1\n")
    t, P = read_csv_pressures(empty)
    assert t.shape == (0,) and P.shape == (0, 1)


# ------------------------------------------------------------------------ simulated
def test_simulated_valves_apply_the_layout_moments() -> None:
    plant, lay = FakePlant(3), ChamberLayout(3, alpha=0.8)
    v = SimulatedValves(plant, lay)
    tau = np.array([0.1, -0.2, 0.3, 0.0, -0.05, 0.4])
    a = lay.allocate(tau)
    v.send(a.pressures)
    np.testing.assert_allclose(plant.tau, tau, atol=1e-12)
    np.testing.assert_array_equal(v.pressures, a.pressures)
    plant.step(0.01)
    v.close()  # vents: no moment left
    np.testing.assert_array_equal(plant.tau, np.zeros(6))


def test_simulated_dead_time_and_lag_in_plant_time() -> None:
    plant, lay = FakePlant(1), ChamberLayout(1)
    v = SimulatedValves(plant, lay, lag=0.1, dead_time=0.05)
    cmd = np.array([0.0, 0.0, 1.0, 0.0])  # +y moment of 1 N m when settled
    v.send(cmd)
    dt = 0.01
    ty = []
    for _ in range(30):
        plant.step(dt)
        v.update()
        ty.append(plant.tau[1])
    t = dt * np.arange(1, 31)
    expected = np.where(t < 0.05 - 1e-12, 0.0, 1.0 - np.exp(-(t - 0.05) / 0.1))
    np.testing.assert_allclose(ty, expected, atol=1e-12)
    # plant reset: time goes back, the valves restart vented
    plant.reset()
    v.update()
    np.testing.assert_array_equal(v.pressures, np.zeros(4))


def test_simulated_lag_only_is_exact_between_sends() -> None:
    plant, lay = FakePlant(1), ChamberLayout(1)
    v = SimulatedValves(plant, lay, lag=0.2)
    v.send([1.0, 0.0, 0.0, 0.0])
    assert plant.tau[1] == 0.0  # nothing has happened yet at t = 0
    plant.step(0.2)
    v.send([0.0, 0.0, 0.0, 0.0])  # the valve has reached 1 - e^-1 of the first command
    np.testing.assert_allclose(v.pressures[0], 1 - math.exp(-1), atol=1e-15)
    plant.step(0.2)
    v.update()
    np.testing.assert_allclose(v.pressures[0], (1 - math.exp(-1)) * math.exp(-1), atol=1e-15)


def test_simulated_valves_check_their_setup() -> None:
    with pytest.raises(ParameterError, match="segments"):
        SimulatedValves(FakePlant(2), ChamberLayout(3))
    with pytest.raises(ParameterError, match="lag"):
        SimulatedValves(FakePlant(3), ChamberLayout(3), lag=-1.0)
    with pytest.raises(ParameterError, match="dead_time"):
        SimulatedValves(FakePlant(3), ChamberLayout(3), dead_time=np.nan)
    v = SimulatedValves(FakePlant(3), ChamberLayout(3, p_max=1.5))
    with pytest.raises(ParameterError, match=r"\[0.0, 1.5\]"):
        v.send(np.full(12, 1.6))


def test_simulated_slew_uses_plant_time() -> None:
    plant = FakePlant(1)
    v = SimulatedValves(plant, ChamberLayout(1), max_slew=1.0)
    v.vent()  # gives the check its start time
    plant.step(0.1)
    v.send([0.1, 0, 0, 0])
    with pytest.raises(SafetyStop):
        v.send([0.2, 0, 0, 0])  # same plant time: any step is too fast
    np.testing.assert_array_equal(plant.tau, 0.0)
