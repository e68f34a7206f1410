"""Identify the ASL Trunk (3 tendon-driven segments) from its recordings, predict held-out motion.

Calibrates the base frame and the bodies' offsets from the rest recording and the segment
lengths from the training part's chords, fits the quasi-static tendon arm with viscoelastic
segments (PCC kinematics, ``q_e = M u(t - T) + b`` crept through one standard linear solid
per segment: :mod:`pcc_pin.identification.viscoelastic`) on the first part of
``controlled_1`` (positions only, the measured motor angles interpolated between the servos'
read-backs as inputs), predicts the held-out part from its inputs alone, and prints the RMS
per body next to a static linear map and ARX models fitted on the same training part: on the
measured angles as recorded (ARX(2, 2)) and on the same interpolated angles as the physical
model (``*``; the ARX orders chosen by validation inside the training part,
:func:`~pcc_pin.identification.baselines.select_arx`), the held-out error's ratio to each
baseline's best, and writes ``trunk_paths.png`` (measured and predicted paths).
Run: ``python examples/trunk_identify.py [DATA_DIR]``: a folder with the trunk's CSVs (MIT
licence), default the committed excerpt ``tests/data/trunk`` (20 s train, 10 s held out);
the full run (``../shared/data/trunk``) trains on 100 s and holds out 50 s.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from pcc_pin.identification.baselines import (
    apply_linear_map,
    fit_arx,
    fit_linear_map,
    select_arx,
    simulate_arx,
)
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
#: The segment (0: base) whose end disk anchors each motor's pair (motors 1..6: middle, tip,
#: base, tip, base, middle).
DISK = (1, 2, 0, 2, 0, 1)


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
          f"{np.round(fit.instantaneous_ratio(), 2).tolist()}; the search's bounds "
          f"{2 * rec.dt:g} to {train * rec.dt / 4:g} s)")
    # each motor's bend of the segment its pair is anchored at: direction and size; the
    # trunk's pairs are in quadrature on each disk, each disk's set turned 30 deg
    print("each motor's pull on its own disk's segment (column of M): direction [deg], "
          "size [rad/rad]")
    for j, seg in enumerate(DISK):
        mx, my = fit.M[2 * seg:2 * seg + 2, j]
        print(f"  motor {j + 1} (segment {seg + 1}): {np.degrees(np.arctan2(my, mx)):7.1f}, "
              f"{np.hypot(mx, my):.3f}")
    phys_tr = rms_per_body(fit.predict(tr_s), tr.positions)
    phys = rms_per_body(fit.predict(te_s), te.positions)

    def linear(a, b) -> np.ndarray:
        return rms_per_body(apply_linear_map(fit_linear_map(a.inputs, a.positions), b.inputs,
                                             3), b.positions)

    th = fit_arx(tr.inputs, tr.positions)
    arx = rms_per_body(simulate_arx(th, te.inputs, te.positions), te.positions)
    th, na, nb, cv = select_arx(tr_s.inputs, tr_s.positions)
    arx_s = rms_per_body(simulate_arx(th, te_s.inputs, te_s.positions, na, nb), te.positions)
    motion = rms_per_body(te.positions.mean(0)[None], te.positions)
    print(f"\nheld-out RMS per body [mm] ({test} samples; training fit of the physical model: "
          f"{np.round(phys_tr, 1).tolist()})")
    print("physical: PCC chain + quasi-static actuation map + viscoelastic segments; "
          "linear: static map u -> positions; *: on the interpolated angles, ARX"
          f"({na}, {nb}) chosen inside training (validation {cv:.2f} mm)")
    cols = {"motion": motion, "physical": phys, "linear": linear(tr, te),
            "linear*": linear(tr_s, te_s), "ARX(2,2)": arx, f"ARX({na},{nb})*": arx_s}
    print(f"{'body':>6} " + " ".join(f"{k:>10}" for k in cols))
    for i in range(3):
        print(f"{i + 1:>6} " + " ".join(f"{v[i]:10.1f}" for v in cols.values()))
    total = {k: float(np.sqrt(np.mean(v ** 2))) for k, v in cols.items()}
    print(f"{'all':>6} " + " ".join(f"{v:10.1f}" for v in total.values()))
    for kind in ("linear", "ARX"):
        best = min(v for k, v in total.items() if k.startswith(kind))
        print(f"physical / best {kind}: {total['physical'] / best:.3f} (at least a third "
              f"lower: {'yes' if total['physical'] <= 2 * best / 3 else 'NO'})")
    plot_paths(te.positions, fit.predict(te_s), Path("trunk_paths.png"))
    print("wrote trunk_paths.png")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else EXCERPT)
