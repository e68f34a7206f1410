"""Identify the ASL Trunk (3 tendon-driven segments) from its recordings, predict held-out motion.

Calibrates the base frame and the bodies' offsets from the rest recording, fits stiffness,
damping, tendon gains and delay on the first part of ``controlled_1`` (positions only,
measured motor angles as inputs), simulates the identified arm open loop over the held-out
part, and prints the RMS per body next to a static linear map and an ARX model fitted on the
same training part. Run: ``python examples/trunk_identify.py [DATA_DIR]``; the data (MIT
licence) default to ``tests/data/trunk`` (an excerpt) or ``../shared/data/trunk``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pcc_pin.identification.baselines import apply_linear_map, fit_arx, fit_linear_map, simulate_arx
from pcc_pin.identification.recording_io import calibrate_rest, load_recording
from pcc_pin.identification.tendon_fit import identify_from_recording, predict, rms_per_body
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.tendons import TendonLayout

#: Segment lengths [m] (ends ~0.105, 0.20, 0.31 m below the mount), assumed masses [kg]
#: (a disk and its share of the backbone), the tendons' radius [m] (assumed: the gains scale
#: with it). Motors per disk (issue 24): tip 2, 4; middle 1, 6; base 3, 5 (1-based).
LENGTHS, MASSES, RADIUS = [0.105, 0.095, 0.11], [0.1, 0.1, 0.1], 0.02
MOTOR_SEGMENT = [1, 2, 0, 2, 0, 1]


def trunk_layout() -> tuple[TendonLayout, list[tuple[int, int]]]:
    """One antagonistic pair per motor at its disk (angles are fitted)."""
    anchors = np.repeat(MOTOR_SEGMENT, 2)
    angles = np.array([[a, a + 180.0] for a in 30.0 * np.arange(6)]).ravel()
    return TendonLayout(3, anchors, RADIUS, angles), [(2 * j, 2 * j + 1) for j in range(6)]


def main(data: Path, train: int = 6000, test: int = 3000) -> None:
    config = data / "controlled_1.toml"
    rec = load_recording(config)
    cal = calibrate_rest(rec.rest, np.array(LENGTHS))
    template = SoftArm(3, LENGTHS, MASSES, gravity=(0.0, 0.0, -9.81))
    layout, pairs = trunk_layout()
    tr, te = rec.part(0, train), rec.part(train, train + test)
    fit = identify_from_recording(template, layout, pairs, tr, cal, max_delay=10)
    print(fit.table())
    phys_tr = rms_per_body(predict(fit, tr), tr.positions)
    phys = rms_per_body(predict(fit, te), te.positions)
    Mb = fit_linear_map(tr.inputs, tr.positions)
    lin = rms_per_body(apply_linear_map(Mb, te.inputs, 3), te.positions)
    th = fit_arx(tr.inputs, tr.positions)
    arx = rms_per_body(simulate_arx(th, te.inputs, te.positions), te.positions)
    motion = rms_per_body(te.positions.mean(0)[None], te.positions)
    print(f"\nheld-out RMS per body [mm] ({test} samples; training fit of the physical model: "
          f"{np.round(phys_tr, 1).tolist()})")
    print(f"{'body':>6} {'motion':>8} {'physical':>9} {'linear':>8} {'ARX':>8}")
    for i in range(3):
        print(f"{i + 1:>6} {motion[i]:8.1f} {phys[i]:9.1f} {lin[i]:8.1f} {arx[i]:8.1f}")
    allrms = [float(np.sqrt(np.mean(x ** 2))) for x in (motion, phys, lin, arx)]
    print(f"{'all':>6} {allrms[0]:8.1f} {allrms[1]:9.1f} {allrms[2]:8.1f} {allrms[3]:8.1f}")


if __name__ == "__main__":
    here = Path(__file__).resolve().parents[1]
    default = here / "tests" / "data" / "trunk"
    if not (default / "controlled_1.toml").is_file():
        default = here.parent / "shared" / "data" / "trunk"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
