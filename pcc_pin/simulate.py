"""``pcc-pin simulate``: controller (17) with gains designed for the rate on a simulated plant,
the reference checked before the run; prints the figures, writes the log and plots.

``--plant hybrid`` (:func:`main_hybrid`): the arm on the Panda's hand (example-robot-data), one
coupled plant (:class:`~pcc_pin.sim.hybrid_plant.HybridPlant`), the Panda holding its default
pose (computed torque) while the tip follows the reference
(:class:`~pcc_pin.control.hybrid.HybridPipeline`: IK in the flange frame, (17) on the segments).

The reference is the fixed-base one carried onto the hand: a point ``p`` of the arm's own world
(where ``arm.base`` puts ``S_0``) is at ``W p``, ``W = F(q_0) M B^-1`` (``F`` the flange at the
default pose, ``M`` the mount, ``B`` the arm's base), and its rates turn by ``W``'s rotation.
The posture (24) becomes its tip's path: ``p = tip(q)``, ``dp = J qd``, ``ddp = J qdd + dJ/dt
qd`` (``SoftArm.tip_kinematics``). With a scene, the plant's contacts (the Panda's own links
among the obstacles, :mod:`~pcc_pin.sim.robot_contact`) are kept and written beside the log.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import PccPinError
from .model.arm import SoftArm

if TYPE_CHECKING:
    from .sim.contact_log import ContactRecord
    from .sim.scene import Scene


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
    from .plots import plot_log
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
    if args.output:
        print(f"wrote {log.save(args.output)}")
    if args.plots:
        print("wrote " + ", ".join(map(str, plot_log(log, args.plots))))
    report_contacts(getattr(plant, "contact_record", None), args.output, args.plots)
    return 0


def report_contacts(record: ContactRecord | None, output: str | None, plots: str | None
                    ) -> None:
    """Print ``record``'s summary (none: nothing); ``output``: save it beside that log (with
    its plant's scene and model); ``plots``: its figure ``contacts.png`` in that folder."""
    from .plots import contact_forces

    if record is None:
        return
    r = record.arrays()
    print(f"contacts in {len(np.unique(r['time']))} of {len(r['ticks'])} ticks; largest "
          f"normal force {r['normal_force'].max(initial=0.0):.4g} N, penetration "
          f"{1e3 * r['penetration'].max(initial=0.0):.4g} mm")
    if output:
        print(f"wrote {record.save(record.beside(output))}")
    if plots:
        Path(plots).mkdir(parents=True, exist_ok=True)
        print(f"wrote {contact_forces(r, Path(plots) / 'contacts.png')}")


def tip_path(arm: SoftArm, reference: str):  # noqa: ANN201 (a Reference)
    """The reference (``"posture"`` or ``"lemniscate"``) as a tip path in the arm's world."""
    from .control.trajectories import lemniscate_for, posture_reference

    if reference == "lemniscate":
        return lemniscate_for(arm)

    def posture(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, dq, ddq = posture_reference(t, arm.n_segments, arm.coordinates)
        J, bias = arm.tip_kinematics(q, dq)
        return arm.tip(q), J @ dq, J @ ddq + bias
    return posture


def main_hybrid(args: argparse.Namespace, arm: SoftArm, scene: Scene | None) -> int:
    """Run it (module docstring); print the tip's tracking and the contacts; ``--output``:
    the log's arrays (``t, q, q_des, tip, tip_des, tau, flange``) and the contact record
    beside them; ``--plots``: the contacts' figure."""
    from .control.hybrid import HybridPipeline, run_hybrid
    from .model.hybrid import HybridArm
    from .sim.hybrid_plant import HybridPlant

    hybrid = HybridArm.from_robot("panda", arm)
    q0 = hybrid.q_rigid_default
    plant = HybridPlant(hybrid, scene=scene, record_contacts=scene is not None)
    plant.reset(q0)
    W = hybrid.flange_placement(q0) @ hybrid.mount @ np.linalg.inv(arm.base)
    R, o = W[:3, :3], W[:3, 3]
    path = tip_path(arm, args.reference)

    def tip(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, dp, ddp = path(t)
        return R @ p + o, R @ dp, R @ ddp

    zero = np.zeros(hybrid.n_rigid)
    pipe = HybridPipeline(hybrid, lambda t: (q0, zero, zero), tip, rate_hz=args.rate)
    print(f"plant: hybrid (the arm on the Panda's hand, the Panda holding its pose); "
          f"reference: {args.reference}; {args.duration:g} s at {args.rate:g} Hz"
          + ("" if scene is None else f"; scene {args.scene}: {len(scene)} obstacles and "
             f"the Panda's {len(plant.contact.robot)} links"))  # type: ignore[union-attr,arg-type]
    log = run_hybrid(plant, pipe, args.duration, args.rate)
    after = log.t >= min(2.0, 0.5 * args.duration)
    e = log.tip_error[after] * 1e3
    print(f"tip error after {log.t[after][0]:g} s: RMS {np.sqrt(np.mean(e ** 2)):.4g} mm, max "
          f"{e.max():.4g} mm; flange moved {1e3 * np.ptp(log.flange, axis=0).max():.3g} mm")
    if args.output:
        out = Path(args.output)
        np.savez_compressed(out, **{f.name: getattr(log, f.name) for f in dataclasses.fields(log)})
        print(f"wrote {out}")
    report_contacts(plant.contact_record, args.output, args.plots)
    return 0
