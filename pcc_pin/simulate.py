"""``pcc-pin simulate``: controller (17) with gains designed for the rate on a simulated plant,
the reference checked before the run; prints the figures, writes the log and plots."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .errors import PccPinError
from .model.arm import SoftArm


def describe(arm: SoftArm) -> str:
    """One line: the arm's segments, parameters and base."""
    def vals(v: np.ndarray) -> str:
        v = [float(f"{x:.4g}") for x in v]
        return f"{v[0]:g}" if len(set(v)) == 1 else str(v)

    up = arm.base[:3, 2] @ [0.0, 0.0, 1.0]
    base = "upright" if up > 0.5 else ("hanging" if up < -0.5 else "base tilted")
    return (f"{arm.n_segments} segments, L {vals(arm.lengths)} m, mu {vals(arm.masses)} kg, "
            f"k {vals(arm.stiffnesses)} N m/rad, beta {vals(arm.dampings)} N m s/rad, {base}, "
            f"{arm.coordinates}")


def main_simulate(args: argparse.Namespace, make_arm: Callable[[], SoftArm]) -> int:
    """``pcc-pin simulate``: the checks (before any work), the run, its table and files."""
    from .control.closed_loop import run_closed_loop
    from .control.controller import PccController
    from .control.metrics import format_table, segment_rms, tracking_table
    from .control.pipeline import ControlPipeline
    from .control.stability import gain_margin
    from .control.trajectories import lemniscate_for, posture_reference
    from .plots import contact_forces, plot_log
    from .sim import DiscretizedArm, PCCPlant
    from .sim.scene import scene_from_toml
    from .validation import output_file, writable_folder

    if not (0.0 < args.duration < float("inf") and 0.0 < args.rate < float("inf")):
        raise PccPinError(f"--duration and --rate must be finite and > 0, got {args.duration} "
                          f"and {args.rate}")
    if args.output:  # before the run: no run lost to a bad path
        output_file(args.output, "--output")
    if args.plots:
        writable_folder(args.plots, "--plots")
    scene = scene_from_toml(args.scene) if getattr(args, "scene", None) else None
    arm = make_arm()
    if args.plant == "hybrid":
        from .simulate_hybrid import main_hybrid

        return main_hybrid(args, arm, scene)
    if args.plant == "pcc":
        plant = PCCPlant(arm, scene=scene, record_contacts=scene is not None)
    else:  # six links per segment in series: 6 k and 6 beta per joint give the PCC k, beta
        extra = {} if scene is None else {"radius": float(arm.radii.max()),  # the arm's tube
                                          "record_contacts": True}
        plant = DiscretizedArm(n_segments=arm.n_segments, length=arm.lengths, mass=arm.masses,
                               stiffness=6 * arm.stiffnesses, damping=6 * arm.dampings,
                               base=arm.base, gravity=arm.gravity_vector, scene=scene, **extra)
    if args.reference == "lemniscate":  # eq. (22) carried over to this arm (itself on Sec. VI's)
        reference = lemniscate_for(arm)
        what = f"lemniscate (22) scaled to the arm (x{arm.lengths.sum():.3g})"
    else:
        def reference(t: float):
            return posture_reference(t, arm.n_segments, arm.coordinates)
        what = "posture (24)"
    controller = PccController(arm, rate_hz=args.rate)  # refuses gains unstable at the rate
    kp, kd = controller.kp, controller.kd
    g = gain_margin(arm, kp, kd, args.rate)
    print(f"arm: {describe(arm)}")
    print(f"plant: {args.plant}; reference: {what}; {args.duration:g} s at {args.rate:g} Hz"
          + ("" if scene is None else f"; scene {args.scene}: {len(scene)} obstacles"))
    print(f"gains (default_gains at {args.rate:g} Hz, gain margin {g:.3g}): kp "
          f"{np.round(kp, 4).tolist()} N m/rad, kd {np.round(kd, 4).tolist()} N m s/rad")
    print(controller.report())
    pipe = ControlPipeline(arm, reference, controller=controller)
    log = run_closed_loop(plant, arm, reference, duration=args.duration, rate_hz=args.rate,
                          pipeline=pipe)
    print(format_table({args.plant: tracking_table(log)}))
    if args.reference == "posture":
        after = min(2.0, 0.5 * args.duration)
        rms = segment_rms(log, after=after)
        cells = ["-" if np.isnan(v) else f"{v:.4g}" for v in rms]
        tip = tracking_table(log, settle=after)
        print(f"per-coordinate RMS after {after:g} s [rad]: [{', '.join(cells)}]; tip RMS "
              f"{tip['tip RMS error [mm]']:.4g} mm, max {tip['max error [mm]']:.4g} mm after "
              f"{after:g} s")
    record = getattr(plant, "contact_record", None)
    if record is not None:
        r = record.arrays()
        print(f"contacts in {len(np.unique(r['time']))} of {len(r['ticks'])} ticks; largest "
              f"normal force {r['normal_force'].max(initial=0.0):.4g} N, penetration "
              f"{1e3 * r['penetration'].max(initial=0.0):.4g} mm")
    if args.output:
        print(f"wrote {log.save(args.output)}")
        if record is not None:
            kept = record.save(record.beside(args.output), scene=scene,
                               model=getattr(plant.contact, "model", None))
            print(f"wrote {kept}")
    if args.plots:
        paths = plot_log(log, args.plots)
        if record is not None:
            paths.append(contact_forces(record.arrays(), Path(args.plots) / "contacts.png"))
        print("wrote " + ", ".join(map(str, paths)))
    return 0

