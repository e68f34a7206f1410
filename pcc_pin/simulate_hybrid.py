"""``pcc-pin simulate --plant hybrid``: the arm on the Panda's hand (example-robot-data), one
coupled plant (:class:`~pcc_pin.sim.hybrid_plant.HybridPlant`), the Panda holding its default
pose (computed torque) while the tip follows the reference (:class:`~pcc_pin.control.hybrid.
HybridPipeline`: IK in the flange frame, (17) on the segments).

The reference is the fixed-base one carried onto the hand: a point ``p`` of the arm's own world
(where ``arm.base`` puts ``S_0``) is at ``W p``, ``W = F(q_0) M B^-1`` (``F`` the flange at the
default pose, ``M`` the mount, ``B`` the arm's base), and its rates turn by ``W``'s rotation.
The posture (24) becomes its tip's path: ``p = tip(q)``, ``dp = J qd``, ``ddp = J qdd + dJ/dt
qd`` (``SoftArm.tip_kinematics``). With a scene, the plant's contacts (the Panda's own links
among the obstacles, :mod:`~pcc_pin.sim.robot_contact`) are kept and written beside the log.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .model.arm import SoftArm
from .sim.scene import Scene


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
    from .plots import contact_forces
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
    record = plant.contact_record
    if record is not None:
        r = record.arrays()
        print(f"contacts in {len(np.unique(r['time']))} of {len(r['ticks'])} ticks; largest "
              f"normal force {r['normal_force'].max(initial=0.0):.4g} N")
    if args.output:
        out = Path(args.output)
        np.savez_compressed(out, **{k: getattr(log, k) for k in ("t", "q", "q_des", "tip",
                                                                 "tip_des", "tau", "flange")})
        print(f"wrote {out}")
        if record is not None:
            kept = record.save(record.beside(out), scene=scene,
                               model=getattr(plant.contact, "model", None))
            print(f"wrote {kept}")
    if args.plots and record is not None:
        Path(args.plots).mkdir(parents=True, exist_ok=True)
        print(f"wrote {contact_forces(record.arrays(), Path(args.plots) / 'contacts.png')}")
    return 0
