"""The ASL trunk's recordings (a committed excerpt, MIT licence, tests/data/trunk): the
column map, the calibration and the quasi-static tendon arm against the data-driven
baselines fitted on the same training part, predicting a held-out part open loop."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pcc_pin.errors import ParameterError
from pcc_pin.identification.baselines import (
    apply_linear_map,
    fit_arx,
    fit_linear_map,
    simulate_arx,
)
from pcc_pin.identification.quasi_static import chain_positions, fit_curvature_map
from pcc_pin.identification.recording_io import (
    calibrate_rest,
    chord_configurations,
    chord_lengths,
    interpolate_readbacks,
    load_recording,
)
from pcc_pin.identification.tendon_fit import rms_per_body
from pcc_pin.identification.viscoelastic import fit_viscoelastic_map

DATA = Path(__file__).parent / "data" / "trunk"
NOMINAL = np.array([0.105, 0.095, 0.11])  # segment ends ~0.105, 0.20, 0.31 m below the mount


def _all(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


def test_trunk_excerpt_prediction() -> None:
    rec = load_recording(DATA / "controlled_1.toml")
    assert rec.positions.shape == (3000, 3, 3) and rec.inputs.shape == (3000, 6)
    cal = calibrate_rest(rec.rest, NOMINAL)
    # the arm hangs: S_0's z axis points down the world's (z up after the y-up turn)
    assert cal.base[2, 2] < -0.99 and cal.spread < 1e-3
    assert np.abs(cal.offsets).max() < 0.01  # bodies within a centimetre of the disks
    tr, te = rec.part(0, 2000), rec.part(2000, 3000)
    lengths = chord_lengths(tr.positions, cal)
    assert np.all(np.abs(lengths - NOMINAL) < 0.005)  # within 5 mm of the nominal lengths
    # the PCC chain reproduces the measured bodies to a few mm (an inextensible projection)
    Q = chord_configurations(te.positions, cal)
    recon = rms_per_body(chain_positions(Q, lengths, cal), te.positions)
    assert np.all(recon < 4.0)
    fit = fit_curvature_map(tr, cal, lengths, max_delay=10)
    phys = rms_per_body(fit.predict(te), te.positions)
    lin = rms_per_body(apply_linear_map(fit_linear_map(tr.inputs, tr.positions), te.inputs,
                                        3), te.positions)
    arx = rms_per_body(simulate_arx(fit_arx(tr.inputs, tr.positions), te.inputs,
                                    te.positions), te.positions)
    motion = rms_per_body(te.positions.mean(0)[None], te.positions)
    # measured on this excerpt (20 s train, 10 s held out): 7.7 mm against 11.1 (linear)
    # and 18.2 (ARX) of 37 mm of motion; on the full run (100 s / 50 s) 6.6 against 11.2
    # and 20.8 (examples/trunk_identify.py)
    assert _all(phys) < 0.75 * min(_all(lin), _all(arx))
    assert _all(phys) < 0.25 * _all(motion)
    assert phys[2] < 0.7 * min(lin[2], arx[2])  # the tip, where the geometry matters most
    with pytest.raises(ParameterError, match="max_delay"):
        fit_curvature_map(tr, cal, lengths, max_delay=-1)
    # viscoelastic segments on the angles interpolated between read-backs: no worse, and
    # physical (a creeping share in [0, 1), retardation times within the searched range)
    smooth = replace(rec, inputs=interpolate_readbacks(rec.inputs))
    visco = fit_viscoelastic_map(smooth.part(0, 2000), cal, lengths, max_delay=3)
    err = rms_per_body(visco.predict(smooth.part(2000, 3000)), te.positions)
    # measured: 7.4 mm (0.67 of the linear map's)
    assert _all(err) < 0.75 * min(_all(lin), _all(arx)) and _all(err) < _all(phys) + 0.1
    assert np.all((visco.memory >= 0) & (visco.memory < 1))
    assert np.all((visco.retardation >= 2 * rec.dt) & (visco.retardation <= 5.0))


def test_the_full_tendon_model_says_why_it_does_not_fit_the_trunk() -> None:
    """The trunk's routing (per-disk anchors, pairs in quadrature, 30 deg per disk) in the
    equation-error fit: it refuses, naming what is not physical, instead of returning k = 0."""
    from pcc_pin.errors import IdentificationError
    from pcc_pin.identification.tendon_fit import identify_from_recording
    from pcc_pin.model.arm import SoftArm
    from pcc_pin.model.tendons import TendonLayout

    rec = load_recording(DATA / "controlled_1.toml")
    cal = calibrate_rest(rec.rest, NOMINAL)
    tr = rec.part(0, 2000)
    arm = SoftArm(3, chord_lengths(tr.positions, cal), 0.1, base=cal.base,
                  coordinates="theta_xy")
    disk = [1, 2, 0, 2, 0, 1]  # motors 1..6: middle, tip, base, tip, base, middle
    angles = [30.0 * disk[j] + 90.0 * (disk[:j].count(disk[j])) for j in range(6)]
    layout = TendonLayout(3, np.repeat(disk, 2), 0.03,
                          np.column_stack([angles, np.add(angles, 180.0)]).ravel())
    pairs = [(2 * j, 2 * j + 1) for j in range(6)]
    with pytest.raises(IdentificationError) as info:
        identify_from_recording(arm, layout, pairs, tr, cal, max_delay=4)
    fit = info.value.fit
    assert fit.residual > 0.3 and fit.problems  # measured 0.83 on this excerpt (k, beta, c: 0)
    assert "unexplained" in str(info.value) and "not positive" in str(info.value)


def test_cli_identify_and_predict(tmp_path, capsys) -> None:
    from pcc_pin.cli import main

    arm = tmp_path / "arm.toml"
    cfg = str(DATA / "controlled_1.toml")
    assert main(["identify", "--recording", cfg, "--train", "2000", "--output", str(arm)]) == 0
    assert "delay" in capsys.readouterr().out and arm.is_file()
    assert main(["predict", "--arm", str(arm), "--recording", cfg, "--output",
                 str(tmp_path / "plots")]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("body")]
    rms = [float(ln.split()[2]) for ln in lines]
    assert len(rms) == 3 and max(rms) < 15.0  # the whole excerpt, 2/3 of it trained on
    assert (tmp_path / "plots" / "paths.png").stat().st_size > 10_000
    assert main(["identify"]) == 2  # neither a rig configuration nor a recording
    assert main(["predict", "--arm", str(tmp_path / "none.toml"), "--recording", cfg]) == 2
    err = capsys.readouterr().err
    assert "--recording" in err and "none.toml" in err


def test_select_arx_finds_the_orders_of_a_true_arx_model(monkeypatch) -> None:
    """Outputs of a stable ARX(2, 3) process (noise-free): orders below it cannot predict
    the validation part exactly, so the chosen ones contain it and predict held-out data
    exactly; with noise the validation score is the RMS of the predicted rows only (not the
    measured start the simulation copies); an unstable candidate (a hand-made pole at 10,
    which overflows) scores inf without a warning or an error and is not chosen."""
    import warnings

    from pcc_pin.errors import InputError
    from pcc_pin.identification import baselines
    from pcc_pin.identification.baselines import select_arx

    rng = np.random.default_rng(24)
    n_out, m = 3, 2
    A1, A2 = 1.2 * np.eye(n_out), -0.5 * np.eye(n_out)  # poles at 0.6 +- 0.37i
    A1 += 0.05 * rng.normal(size=(n_out, n_out))
    B = 0.1 * rng.normal(size=(3, n_out, m))
    U = np.cumsum(rng.normal(size=(1600, m)), axis=0) * 0.05  # a random walk
    Y = np.zeros((1600, n_out))
    for k in range(2, 1600):
        Y[k] = A1 @ Y[k - 1] + A2 @ Y[k - 2] + sum(B[b] @ U[k - b] for b in range(3)) + 0.01
    P = Y.reshape(-1, 1, 3)
    theta, na, nb, cv = select_arx(U[:1200], P[:1200], [(1, 1), (1, 2), (2, 2), (2, 3),
                                                        (3, 5)])
    assert na >= 2 and nb >= 3 and cv < 1e-6
    held = simulate_arx(theta, U[1200:], P[1200:], na, nb)
    assert np.abs(held - P[1200:]).max() < 1e-9
    # the score, recomputed here on the validation part's predicted rows alone
    Pn = P + 1e-3 * rng.normal(size=P.shape)
    cut = 800
    for na, nb in ((2, 3), (3, 10)):
        _, _, _, cv = select_arx(U[:1200], Pn[:1200], [(na, nb)])
        start = max(na, nb - 1)
        pred = simulate_arx(fit_arx(U[:cut], Pn[:cut], na, nb), U[cut:1200], Pn[cut:1200],
                            na, nb)
        d = (pred - Pn[cut:1200])[start:]
        assert cv == pytest.approx(np.sqrt((d ** 2).sum(-1).mean()) * 1e3, rel=1e-12)
    fit = baselines.fit_arx

    def unstable_11(inputs, positions, na=2, nb=2):  # ARX(1, 1) made unstable: y_k = 10 y_k-1
        theta = fit(inputs, positions, na, nb)
        if (na, nb) == (1, 1):
            theta = theta.copy()
            theta[:, :n_out] = 10 * np.eye(n_out)
        return theta

    monkeypatch.setattr(baselines, "fit_arx", unstable_11)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert select_arx(U[:1200], P[:1200], [(1, 1)])[3] == np.inf
        _, na, nb, cv = select_arx(U[:1200], P[:1200], [(1, 1), (2, 3)])
    assert (na, nb) == (2, 3) and cv < 1e-6
    with pytest.raises(ParameterError, match="orders"):
        select_arx(U, P, [])
    with pytest.raises(ParameterError, match="split"):
        select_arx(U, P, split=1.0)
    with pytest.raises(InputError, match="rows"):
        select_arx(U[:100], P[:100], [(3, 5)])
