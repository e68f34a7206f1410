"""The closed loop in both coordinate sets: lemniscate (22) and posture (24), both plants.

For each of ``phi_theta`` and ``theta_xy``: the lemniscate on the PCC plant (exact
parameters) and on the discretized arm (parameters identified from its step responses),
tip RMS error over [10, end] s, max error, peak moment; the posture trajectory (24) on the
3-segment arm, per-coordinate RMS after 2 s (compared in phi, theta). Usage:
``python scripts/compare_coordinates.py [--duration 60]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from pcc_pin import load_arm
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.metrics import format_table, tracking_table
from pcc_pin.control.trajectories import lemniscate, posture_reference
from pcc_pin.identification import identify_from_steps
from pcc_pin.plots import phi_theta_history
from pcc_pin.sim import DiscretizedArm, PCCPlant


def posture_rms(coordinates: str, plant_kind: str, duration: float) -> np.ndarray:
    arm = load_arm("katzschmann2019", coordinates=coordinates)
    plant = PCCPlant(arm) if plant_kind == "pcc" else DiscretizedArm(
        n_segments=3, length=0.11, mass=0.15, stiffness=6 * 0.626, damping=6 * 0.029,
        base=arm.base)

    def reference(t: float):
        return posture_reference(t, 3, coordinates)  # (24), converted to the arm's chart

    log = run_closed_loop(plant, arm, reference, duration=duration, progress=False)
    m = log.window(2.0)
    qd = phi_theta_history(log.q_des[m], log.coordinates)
    q = phi_theta_history(log.q[m], log.coordinates, reference=qd)  # the desired's names
    e = q - qd
    e[:, 0::2] = (e[:, 0::2] + np.pi) % (2 * np.pi) - np.pi
    return np.sqrt(np.mean(e ** 2, axis=0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="lemniscate time [s]")
    parser.add_argument("--posture-only", action="store_true")
    args = parser.parse_args()
    rows = {}
    for coordinates in (() if args.posture_only else ("phi_theta", "theta_xy")):
        nominal = load_arm("katzschmann2019-sim", coordinates=coordinates)
        log = run_closed_loop(PCCPlant(nominal), nominal, lemniscate, args.duration,
                              progress=False)
        rows[f"PCC {coordinates}"] = tracking_table(log)
        plant = DiscretizedArm()
        arm = identify_from_steps(plant, nominal, gain=1.0).arm
        plant.reset()
        log = run_closed_loop(plant, arm, lemniscate, args.duration, progress=False)
        rows[f"discr. {coordinates}"] = tracking_table(log)
    if rows:
        print(f"lemniscate (22), {args.duration:g} s at 1 kHz")
        print(format_table(rows))
    print("\nposture (24), gains (23) (in theta_xy on both components), 10 s; "
          "RMS after 2 s [rad]")
    print(f"{'':>22}" + "".join(f"{f'{c}_{i}':>10}" for i in (1, 2, 3) for c in ("phi", "theta")))
    for coordinates in ("phi_theta", "theta_xy"):
        for kind in ("pcc", "discretized"):
            rms = posture_rms(coordinates, kind, 10.0)
            print(f"{kind + ' ' + coordinates:>22}" + "".join(f"{v:10.4f}" for v in rms))


if __name__ == "__main__":
    main()
