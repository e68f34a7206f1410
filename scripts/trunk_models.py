"""Why the ASL trunk's held-out prediction stops near 6.3 mm: model classes side by side.

Every model maps the measured motor angles to the configuration ``q`` (``theta_xy``) and
places the bodies with the calibrated PCC chain (``identification.quasi_static``), fitted by
linear least squares on the training part; the held-out part is predicted from its inputs
alone. Rows:

* floor: the chain at the held-out part's own estimated ``q`` (what no input model beats);
* the baselines, fitted on the same training part straight to the positions: the static
  linear map, ARX(2, 2) and the ARX of the orders chosen by validation inside the training
  part (:func:`~pcc_pin.identification.baselines.select_arx`), each on the measured angles
  as recorded and interpolated; the chosen map's held-out error against each baseline's
  best (the issue's "at least a third lower");
* linear ``q = M u + b`` (the package's quasi-static arm);
* static nonlinearities of each motor (slack: ramps at 0 and at +-0.1, +-0.3 rad; a deadband
  of the tendons), quadratic interactions of the motors;
* linear dynamics of the inputs (first-order lags of 0.05-1.6 s; resonances at 4-14 rad/s,
  the hanging arm's swing; raw lags of 2-64 samples);
* hysteresis (play operators of widths 0.02-0.1 rad: friction in the holes);
* the measured angles interpolated between their read-backs (the servos report every ~5
  samples and hold in between);
* random Fourier features (4000) of the inputs and their 0.1 s lag: a flexible nonlinear map
  (ridge-regularised), whether the training part holds structure a richer model could use;
* viscoelastic segments (:mod:`pcc_pin.identification.viscoelastic`, one standard linear
  solid per segment) against the memoryless map on the interpolated angles, the structure
  chosen by validation inside the training part (fitted on its first two thirds, judged on
  the last third); then where the chosen map's held-out error sits in frequency, beside the
  held-out motion, the linear map's error and the chain's floor per band.

Then the recording's repeatability (:func:`repeatability`): at samples whose inputs recur
more than 3 s later, how far apart the arm's positions are beyond what the linear map gives
for the inputs' small difference: the least error any map of those inputs makes there.

Run: ``python scripts/trunk_models.py [DATA_DIR]`` (default ``../shared/data/trunk``, the
full run: 100 s trained, 50 s held out; ``tests/data/trunk`` is the 30 s excerpt).
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.signal import butter, cont2discrete, lfilter, sosfiltfilt
from scipy.spatial import cKDTree

from pcc_pin.identification.baselines import (
    apply_linear_map,
    fit_arx,
    fit_linear_map,
    select_arx,
    simulate_arx,
)
from pcc_pin.identification.quasi_static import chain_positions, fit_curvature_map
from pcc_pin.identification.recording_io import (
    calibrate_rest,
    chord_configurations,
    chord_shapes,
    interpolate_readbacks,
    load_recording,
)
from pcc_pin.identification.tendon_fit import rms_per_body
from pcc_pin.identification.viscoelastic import fit_viscoelastic_map
from pcc_pin.recordings import nominal_lengths

ROOT = Path(__file__).resolve().parents[1]
#: The trunk's column map (positions, inputs, units, the nominal lengths), on any copy of it.
COLUMN_MAP = ROOT / "tests" / "data" / "trunk" / "controlled_1.toml"


def lagged(U: np.ndarray, lag: int) -> np.ndarray:
    return np.vstack([np.repeat(U[:1], lag, 0), U[:-lag]]) if lag else U


def first_order(U: np.ndarray, tau: float, dt: float) -> np.ndarray:
    a = np.exp(-dt / tau)
    return lfilter([1 - a], [1, -a], U - U[0], axis=0) + U[0]


def resonance(U: np.ndarray, w: float, dt: float, zeta: float = 0.1) -> np.ndarray:
    b, a, _ = cont2discrete(([w * w], [1, 2 * zeta * w, w * w]), dt, method="zoh")
    return lfilter(b.ravel(), a, U - U[0], axis=0) + U[0]


def play(U: np.ndarray, width: float) -> np.ndarray:
    """The play (backlash) operator of ``width`` [rad] on each input."""
    out, y = np.empty_like(U), U[0].copy()
    for k, u in enumerate(U):
        y = np.minimum(np.maximum(y, u - width), u + width)
        out[k] = y
    return out


def random_features(U: np.ndarray, n_train: int, seed: int = 0) -> np.ndarray:
    X = np.hstack([lagged(U, lag) for lag in (0, 10)])
    X = (X - X[:n_train].mean(0)) / X[:n_train].std(0)
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(X.shape[1], 4000)) * 0.3 / np.sqrt(X.shape[1])
    return np.hstack([np.cos(X @ W + rng.uniform(0, 2 * np.pi, 4000)), X])


def repeatability(U: np.ndarray, P: np.ndarray, P_lin: np.ndarray, tol: float,
                  lags: tuple[int, ...] = (0,), gap: int = 300, stride: int = 5
                  ) -> tuple[int, float, float, float]:
    """How far the arm repeats itself: every ``stride``-th sample with a partner more than
    ``gap`` samples away whose inputs at each of ``lags`` agree within ``tol`` [rad] (the
    nearest such). ``d = (P_i - P_j) - (P_lin_i - P_lin_j)`` is what the two positions differ
    by beyond the linear map's account of their small input difference; with the two
    samples' errors independent, ``RMS(d) / sqrt(2)`` is the least error a map of those
    inputs makes on average at such samples. Returns (samples, that floor, the linear map's
    error there, the motion there) [mm, RMS over the bodies]."""
    X = np.hstack([lagged(U, lag) for lag in lags])
    tree, first = cKDTree(X), max(lags)
    pairs = []
    for i in range(first, len(U), stride):
        near = [j for j in tree.query_ball_point(X[i], tol, p=np.inf)
                if abs(j - i) > gap and j >= first]
        if near:
            pairs.append((i, min(near, key=lambda j: np.abs(X[j] - X[i]).max())))
    i, j = np.array(pairs).T

    def mm(D: np.ndarray) -> float:
        return float(np.sqrt((D ** 2).sum(-1).mean()) * 1e3)

    d = (P[i] - P[j]) - (P_lin[i] - P_lin[j])
    return len(i), mm(d) / np.sqrt(2), mm(P_lin[i] - P[i]), mm(P[i] - P.mean(0))


def band_rms(E: np.ndarray, lo: float, hi: float | None, rate: float) -> float:
    """RMS over the bodies [mm] of position errors (N, n, 3) [m] filtered (zero phase,
    4th-order Butterworth) to ``[lo, hi)`` Hz (``lo = 0``: low pass; ``hi`` None: high)."""
    X = E.reshape(len(E), -1)
    if lo == 0:
        sos = butter(4, hi, fs=rate, btype="low", output="sos")
    elif hi is None:
        sos = butter(4, lo, fs=rate, btype="high", output="sos")
    else:
        sos = butter(4, [lo, hi], fs=rate, btype="band", output="sos")
    Y = sosfiltfilt(sos, X, axis=0)
    return float(np.sqrt((Y ** 2).sum(1).mean() / E.shape[1]) * 1e3)


def baseline_rows(rec, n_tr: int, n_te: int) -> list:
    """The data-driven baselines fitted on the training part (positions straight from the
    inputs, no chain): the static linear map, ARX(2, 2) and the ARX of the orders chosen by
    validation inside the training part (:func:`select_arx`), each on the measured angles
    as recorded and interpolated between read-backs; ARX simulated open loop from each
    part's first samples."""
    rows = []
    for name, r in (("", rec), (", interp. angles",
                                replace(rec, inputs=interpolate_readbacks(rec.inputs)))):
        tr, te = r.part(0, n_tr), r.part(n_tr, n_tr + n_te)

        def err(pred: np.ndarray, part) -> float:
            return float(np.sqrt(np.mean(rms_per_body(pred, part.positions) ** 2)))

        lin, arx = fit_linear_map(tr.inputs, tr.positions), fit_arx(tr.inputs, tr.positions)
        theta, na, nb, cv = select_arx(tr.inputs, tr.positions)
        preds = {"static linear map of positions (baseline)":
                 [apply_linear_map(lin, p.inputs, 3) for p in (tr, te)],
                 "ARX(2, 2) of positions, open loop":
                 [simulate_arx(arx, p.inputs, p.positions) for p in (tr, te)],
                 f"ARX({na}, {nb}) chosen inside training (CV {cv:.2f})":
                 [simulate_arx(theta, p.inputs, p.positions, na, nb) for p in (tr, te)]}
        for label, (p_tr, p_te) in preds.items():
            rows.append((label + name, {"train": err(p_tr, tr), "held out": err(p_te, te)}))
    return rows


def memory_rows(rec, cal, n_tr: int, n_te: int) -> tuple[list, object]:
    """The viscoelastic map (a standard linear solid per segment) against the memoryless one
    on the interpolated angles, the structure chosen by validation inside the training part
    (fitted on its first two thirds, judged on the last third); returns the table's rows and
    the chosen fit (refitted on the whole training part)."""
    rec = replace(rec, inputs=interpolate_readbacks(rec.inputs))
    tr, te = rec.part(0, n_tr), rec.part(n_tr, n_tr + n_te)
    cut = 2 * n_tr // 3
    fit_a, fit_b = rec.part(0, cut), rec.part(cut, n_tr)

    def err(fit, part) -> float:
        return float(np.sqrt(np.mean(rms_per_body(fit.predict(part), part.positions) ** 2)))

    # memory acts as a lag: with it the delay is no longer than the memoryless fit's (0)
    kinds = {"memoryless": lambda r: fit_curvature_map(r, cal, max_delay=10),
             "viscoelastic": lambda r: fit_viscoelastic_map(r, cal, max_delay=3)}
    cv = {k: err(f(fit_a), fit_b) for k, f in kinds.items()}
    chosen = min(cv, key=cv.get)
    rows, fits = [], {}
    for k, f in kinds.items():
        fits[k] = f(tr)
        rows.append((f"{k} map, interpolated angles (CV {cv[k]:.2f})",
                     {"train": err(fits[k], tr), "held out": err(fits[k], te)}))
    return rows, (chosen, fits[chosen], fits["viscoelastic"])


def main(data: Path) -> None:
    rec = load_recording(COLUMN_MAP, data)
    N = rec.positions.shape[0]
    n_tr = 10000 if N >= 15000 else 2 * N // 3
    n_te = min(5000, N - n_tr)
    cal = calibrate_rest(rec.rest, nominal_lengths(COLUMN_MAP, rec.positions.shape[1]))
    tr, te = rec.part(0, n_tr), rec.part(n_tr, n_tr + n_te)
    Q, L = chord_shapes(tr.positions, cal)
    Q = np.vstack([Q, chord_configurations(te.positions, cal)])
    U = np.vstack([tr.inputs, te.inputs])
    P = {"train": tr.positions, "held out": te.positions}
    dt = rec.dt

    def rms(parts: dict) -> dict:
        return {k: float(np.sqrt(np.mean(rms_per_body(chain_positions(v, L, cal), P[k]) ** 2)))
                for k, v in parts.items()}

    def fitted(F: np.ndarray, lam: float = 0.0) -> dict:
        F = np.hstack([F, np.ones((len(F), 1))])
        if lam == 0.0:  # a ramp the inputs never reach is a zero column: lstsq
            sol = np.linalg.lstsq(F[:n_tr], Q[:n_tr], rcond=None)[0]
        else:
            A = F[:n_tr].T @ F[:n_tr] + lam * np.eye(F.shape[1])
            sol = np.linalg.solve(A, F[:n_tr].T @ Q[:n_tr])
        return rms({"train": F[:n_tr] @ sol, "held out": F[n_tr:] @ sol})

    rows = [("floor: the chain at the measured q", rms({"train": Q[:n_tr],
                                                          "held out": Q[n_tr:]}))]
    lin = fit_linear_map(tr.inputs, tr.positions)
    baselines = baseline_rows(rec, n_tr, n_te)
    rows += baselines
    rows.append(("linear q = M u + b (quasi_static)", fitted(U)))
    ramps = [np.maximum(s * U - w, 0) for w in (0.0, 0.1, 0.3) for s in (1, -1)]
    rows.append(("+ slack / deadband ramps per motor", fitted(np.hstack([U] + ramps))))
    iu = np.triu_indices(U.shape[1])
    rows.append(("+ quadratic interactions", fitted(np.hstack(
        [U, (U[:, :, None] * U[:, None, :])[:, iu[0], iu[1]]]))))
    rows.append(("+ first-order lags 0.05-1.6 s", fitted(np.hstack(
        [U] + [first_order(U, t, dt) for t in (0.05, 0.1, 0.2, 0.4, 0.8, 1.6)]))))
    rows.append(("+ resonances 4-14 rad/s (swing)", fitted(np.hstack(
        [U] + [resonance(U, w, dt) for w in (4, 6, 8, 10, 14)]))))
    rows.append(("+ raw lags 2-64 samples", fitted(np.hstack(
        [U] + [lagged(U, lag) for lag in (2, 4, 8, 16, 32, 64)]))))
    rows.append(("+ play operators 0.02-0.1 rad (friction)", fitted(np.hstack(
        [U] + [play(U, w) for w in (0.02, 0.05, 0.1)]))))
    rows.append(("+ angles interpolated between read-backs", fitted(interpolate_readbacks(U))))
    RF = random_features(U, n_tr)
    rows.append(("random features of u(t), u(t-0.1 s)", fitted(RF, lam=0.1)))
    mem_rows, (chosen, best, visco) = memory_rows(rec, cal, n_tr, n_te)
    rows += mem_rows
    ours = dict(mem_rows)[next(k for k, _ in mem_rows if k.startswith(chosen))]["held out"]
    motion = float(np.sqrt(np.mean(rms_per_body(te.positions.mean(0)[None], te.positions)
                                   ** 2)))
    base = rows[1][1]["held out"]
    print(f"ASL trunk, {n_tr / 100:g} s trained, {n_te / 100:g} s held out; held-out motion "
          f"{motion:.1f} mm RMS; a third of the linear map: {base / 3:.1f} mm")
    print(f"{'model (bodies placed by the calibrated PCC chain)':60} {'train':>7} "
          f"{'held out':>9} [mm RMS, all bodies]")
    for name, r in rows:
        print(f"{name:60} {r['train']:7.2f} {r['held out']:9.2f}")
    print(f"\nthe chosen map ({chosen}) held out {ours:.2f} mm against each baseline at its "
          "best held-out figure (raw or interpolated angles; 'at least a third lower': "
          "ratio <= 2/3):")
    for kind in ("static linear map", "ARX"):
        b = min(r["held out"] for k, r in baselines if k.startswith(kind))
        print(f"  {kind:18} {b:6.2f} mm: ratio {ours / b:.3f}, at least a third lower: "
              f"{'yes' if ours <= 2 * b / 3 else 'NO'}")
    print(f"\nstructure chosen inside training: {chosen}; the viscoelastic fit: creep share "
          f"delta {np.round(visco.memory, 3).tolist()}, retardation tau_c "
          f"{np.round(visco.retardation, 3).tolist()} s, k_0/k_inf "
          f"{np.round(visco.instantaneous_ratio(), 2).tolist()}, delay {visco.delay}")
    # where the held-out error sits in frequency (the inputs' power above 1 Hz: say it)
    te_i = replace(rec, inputs=interpolate_readbacks(rec.inputs)).part(n_tr, n_tr + n_te)
    E_best = best.predict(te_i) - te.positions
    E_floor = chain_positions(Q[n_tr:], L, cal) - te.positions
    E_lin = apply_linear_map(lin, te.inputs, 3) - te.positions
    M_te = te.positions - te.positions.mean(0)
    spec = np.abs(np.fft.rfft(U - U.mean(0), axis=0)) ** 2
    f = np.fft.rfftfreq(len(U), dt)
    print(f"\nheld out by frequency band [mm RMS, all bodies]; the inputs' power above 1 / 1.5 "
          f"Hz: {100 * spec[f >= 1].sum() / spec.sum():.2f} / "
          f"{100 * spec[f >= 1.5].sum() / spec.sum():.2f} %")
    print(f"{'band [Hz]':12} {'motion':>8} {'chosen map':>11} {'linear map':>11} "
          f"{'floor':>7}")
    for lo, hi in ((0, 0.2), (0.2, 0.5), (0.5, 1.0), (1.0, 1.5), (1.5, 3.0), (3.0, None),
                   (1.5, None)):
        name = f"{lo:g}-{hi:g}" if hi is not None else f">= {lo:g}"
        print(f"{name:12} " + " ".join(f"{band_rms(E, lo, hi, 1 / dt):{w}.2f}" for E, w in (
            (M_te, 8), (E_best, 11), (E_lin, 11), (E_floor, 7))))
    # the recording itself (both parts; the linear map is the training part's)
    Ui = interpolate_readbacks(U)
    F = np.column_stack([Ui, np.ones(len(Ui))])
    P_all = np.concatenate([tr.positions, te.positions])
    P_lin = chain_positions(F @ np.linalg.lstsq(F[:n_tr], Q[:n_tr], rcond=None)[0], L, cal)
    print("\nrepeatability: samples > 3 s apart whose interpolated angles agree within 5 deg "
          "[mm RMS, all bodies]")
    print(f"{'inputs matched':28} {'samples':>8} {'floor':>7} {'linear map':>11} {'motion':>7}")
    for name, lags in (("u(t)", (0,)), ("u(t), u(t - 0.1 s)", (0, 10)),
                       ("u(t), u(t - 0.25 s)", (0, 25)), ("u(t), u(t - 1 s)", (0, 100))):
        k, fl, lin_err, mot = repeatability(Ui, P_all, P_lin, np.deg2rad(5.0), lags)
        print(f"{name:28} {k:8d} {fl:7.2f} {lin_err:11.2f} {mot:7.1f}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT.parent / "shared" / "data" / "trunk")
