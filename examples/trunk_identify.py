"""Identify the ASL Trunk (3 tendon-driven segments) from its recordings, predict held-out motion.

Calibrates the base frame and the bodies' offsets from the rest recording and the segment
lengths from the training part's chords, fits the quasi-static tendon arm with viscoelastic
segments (PCC kinematics, ``q_e = M u(t - T) + b`` crept through one standard linear solid
per segment: :mod:`pcc_pin.identification.viscoelastic`) on the first part of
``controlled_1`` (positions only, the measured motor angles interpolated between the servos'
read-backs as inputs), predicts the held-out part from its inputs alone, and prints the RMS
per body next to a static linear map and an ARX model fitted on the same training part
(on the measured angles as recorded), and writes ``trunk_paths.png`` (measured and
predicted paths). Run: ``python examples/trunk_identify.py [DATA_DIR]``: a folder with the
trunk's CSVs (MIT licence), default the committed excerpt ``tests/data/trunk`` (20 s train,
10 s held out); the full run (``../shared/data/trunk``) trains on 100 s and holds out 50 s.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from pcc_pin.identification.baselines import apply_linear_map, fit_arx, fit_linear_map, simulate_arx
from pcc_pin.identification.recording_io import (
    calibrate_rest,
    interpolate_readbacks,
    load_recording,
)
from pcc_pin.identification.tendon_fit import rms_per_body
from pcc_pin.identification.viscoelastic import fit_viscoelastic_map
from pcc_pin.recordings import nominal_lengths, plot_paths

EXCERPT = Path(__file__).resolve().parents[1] / "tests" / "data" / "trunk"
#: The trunk's column map (and its ``[arm]`` nominal lengths, which place the base; the
#: lengths themselves are then calibrated from the training part's chords).
COLUMN_MAP = EXCERPT / "controlled_1.toml"


def main(data: Path, train: int = 10000, test: int = 5000) -> None:
    rec = load_recording(COLUMN_MAP, data)
    train = min(train, rec.positions.shape[0] * 2 // 3)
    test = min(test, rec.positions.shape[0] - train)
    nominal = nominal_lengths(COLUMN_MAP, rec.positions.shape[1])
    cal = calibrate_rest(rec.rest, nominal)
    tr, te = rec.part(0, train), rec.part(train, train + test)
    smooth = replace(rec, inputs=interpolate_readbacks(rec.inputs))
    tr_s, te_s = smooth.part(0, train), smooth.part(train, train + test)
    fit = fit_viscoelastic_map(tr_s, cal, max_delay=10)
    lengths = fit.lengths
    print(f"lengths {np.round(lengths, 4).tolist()} m (nominal {nominal.tolist()}), delay "
          f"{fit.delay} samples, q fit RMS {fit.residual:.3f} rad")
    print("relaxed actuation map M [rad of curvature per rad of motor], rows theta_x1, "
          "theta_y1, ...")
    print(np.array2string(fit.M, precision=3, suppress_small=True))
    print(f"creep share delta {np.round(fit.memory, 3).tolist()}, retardation tau_c "
          f"{np.round(fit.retardation, 3).tolist()} s (k_0/k_inf "
          f"{np.round(fit.instantaneous_ratio(), 2).tolist()})")
    phys_tr = rms_per_body(fit.predict(tr_s), tr.positions)
    phys = rms_per_body(fit.predict(te_s), te.positions)
    Mb = fit_linear_map(tr.inputs, tr.positions)
    lin = rms_per_body(apply_linear_map(Mb, te.inputs, 3), te.positions)
    th = fit_arx(tr.inputs, tr.positions)
    arx = rms_per_body(simulate_arx(th, te.inputs, te.positions), te.positions)
    motion = rms_per_body(te.positions.mean(0)[None], te.positions)
    print(f"\nheld-out RMS per body [mm] ({test} samples; training fit of the physical model: "
          f"{np.round(phys_tr, 1).tolist()})")
    print("physical: PCC chain + quasi-static actuation map + viscoelastic segments; "
          "linear: static map u -> positions; ARX(2, 2)")
    print(f"{'body':>6} {'motion':>8} {'physical':>9} {'linear':>8} {'ARX':>8}")
    for i in range(3):
        print(f"{i + 1:>6} {motion[i]:8.1f} {phys[i]:9.1f} {lin[i]:8.1f} {arx[i]:8.1f}")
    allrms = [float(np.sqrt(np.mean(x ** 2))) for x in (motion, phys, lin, arx)]
    print(f"{'all':>6} {allrms[0]:8.1f} {allrms[1]:9.1f} {allrms[2]:8.1f} {allrms[3]:8.1f}")
    plot_paths(te.positions, fit.predict(te_s), Path("trunk_paths.png"))
    print("wrote trunk_paths.png")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else EXCERPT)
