"""Press 0.5 N on a table, slide 5 cm at 1 cm/s, lift off: hybrid force control on PCCPlant.

    python examples/press_and_slide.py [--coordinates phi_theta] [--plant discretized]
                                       [--png docs/press_and_slide.png] [--touch-limit]

Sec. VI's arm (4 x 0.25 m, 1 kg, hanging) starts at rest with its tip 1 cm above a plane
(Hunt-Crossley contact, mu = 0.5, the contact issue's defaults), approaches it, presses 0.5 N
(:class:`~pcc_pin.control.interaction.HybridForceControl`: the settling controller with the
normal tip direction given to a force law on the momentum observer's estimate), slides 5 cm
along x at 1 cm/s and lifts off. It prints the normal force measured on the plant (its
contact record, not the controller's estimate) in each phase, and draws it beside the
estimate, the set point and the tip's path (``--png``). ``--touch-limit``: the approach
meets the plane at :func:`~pcc_pin.control.contact_mode.mode_touch_speed` of the IK's
posture at touch-down (an impact peaking at most at the set force) instead of its own
~17 mm/s; on this arm the touch-down peak is the force ramp's, not the impact's, and the
limit does not lower it.
``--plant discretized``: the same task on :class:`~pcc_pin.sim.discretized.DiscretizedArm`
(6 rigid links per segment, capsules touching the plane; model != plant), started at the PCC
posture split evenly over each segment's links; its normal force is the sum of its contacts'
after every plant step.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from pcc_pin import load_arm
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.contact_mode import planned_touch_speed
from pcc_pin.control.force_task import ForceTask, press_and_slide
from pcc_pin.control.ik import TipIK, nearest_reachable
from pcc_pin.control.interaction import IK_KD, IK_KP, HybridForceControl
from pcc_pin.sim import scene as sc
from pcc_pin.sim.discretized import DiscretizedArm
from pcc_pin.sim.pcc_plant import PCCPlant

FORCE, DISTANCE, SPEED = 0.5, 0.05, 0.01  # [N], [m], [m/s]


class _Recorded:
    """``DiscretizedArm`` with its total normal contact force [N] kept after every step."""

    def __init__(self, plant: DiscretizedArm) -> None:
        self.plant, self.t, self.F = plant, [], []

    def __getattr__(self, name: str) -> object:
        return getattr(self.plant, name)

    def step(self, dt: float) -> object:
        out = self.plant.step(dt)
        c = self.plant.contacts()
        self.t.append(self.plant.time)
        self.F.append(float(np.sum(c.normal_force)) if c is not None and len(c) else 0.0)
        return out


def _discretized(arm: object, scene: sc.Scene, c0: np.ndarray) -> _Recorded:
    """Sec. VI's DiscretizedArm touching ``scene``, at the curvature vectors ``c0`` split
    evenly over each segment's links (its x joints carry theta_y, its y joints theta_x)."""
    plant = DiscretizedArm(radius=float(arm.radii[-1]), scene=scene)
    q = np.zeros(plant.nv)
    for i in range(arm.n_segments):
        q[plant.x_joints[i]] = c0[2 * i + 1] / plant.links_per_segment
        q[plant.y_joints[i]] = c0[2 * i] / plant.links_per_segment
    plant.set_state(q, np.zeros(plant.nv))
    return _Recorded(plant)


def run(coordinates: str, plant_kind: str = "pcc", limit_touch: bool = False
        ) -> dict[str, np.ndarray | float]:
    """The run: ticks [s], the plant's total normal force [N], the observer's normal force,
    the set point, the tip [m] and the task's phase times."""
    arm = load_arm("katzschmann2019-sim", coordinates=coordinates)
    p0, height = np.array([0.3, 0.0, -0.8]), 0.01
    scene = sc.Scene([sc.plane((0.0, 0.0, p0[2] - height - arm.radii[-1]), name="table")])
    c0 = nearest_reachable(arm.with_coordinates("theta_xy"), p0)[0]
    if plant_kind == "discretized":
        plant = _discretized(arm, scene, c0)
    else:
        plant = PCCPlant(arm, scene=scene, record_contacts=True)
        plant.set_state(c0, np.zeros(arm.nq))
    n = np.array([0.0, 0.0, 1.0])

    def plan(v_t: float | None) -> ForceTask:
        return press_and_slide(p0, n, (1, 0, 0), FORCE, distance=DISTANCE, speed=SPEED,
                               touch_speed=v_t)

    task = plan(planned_touch_speed(arm, c0, n, FORCE, plan, TipIK(arm, kp=IK_KP, kd=IK_KD))
                if limit_touch else None)
    pipe = HybridForceControl(arm, task, start=arm.chart.from_curvature(c0, np.zeros(arm.nq))[0])
    start = time.perf_counter()
    log = run_closed_loop(plant, arm, task.path, task.duration, pipeline=pipe,
                          progress=False)
    wall = time.perf_counter() - start
    ir = pipe.record()
    if plant_kind == "discretized":  # one row per plant step (1 ms: the ticks)
        ticks, F = np.array(plant.t), np.array(plant.F)
        segments = fractions = np.zeros(0)
    else:
        rec = plant.contact_record.arrays()
        ticks = rec["ticks"]
        F = np.zeros(ticks.size)
        np.add.at(F, np.searchsorted(ticks, rec["time"]), rec["normal_force"])
        segments, fractions = np.unique(rec["segment"]), np.unique(rec["fraction"])
    # press_and_slide's defaults (approach 1.5 s, settle 1 s, ramps 0.5 s) from the task's end
    t_slide = task.duration - 1.5 - DISTANCE / SPEED - 2 * 0.5 - 1.0
    return {"t": ticks, "F": F, "F_hat": ir.force @ task.normal, "F_des": ir.force_des,
            "mode": ir.force_mode, "tip": log.tip, "t_slide": t_slide,
            "t_end": t_slide + DISTANCE / SPEED + 0.5, "wall": wall,
            "segments": segments, "fractions": fractions}


def report(r: dict) -> None:
    t, F = r["t"], r["F"]
    a, b = r["t_slide"], r["t_end"]
    slide = (t >= a) & (t <= b)
    cruise = (t >= a + 0.5) & (t <= b - 0.5)
    err = np.abs(F - FORCE) / FORCE
    x = r["tip"][:, 0]
    print(f"  touch-down: first contact at {t[np.argmax(F > 0)]:.3f} s, peak "
          f"{F[t < a].max():.4f} N ({F[t < a].max() / FORCE:.2f}x the set point)")
    print(f"  slide {a:.1f}-{b:.1f} s, tip x {x[int(a * 1000)]:.4f} -> {x[int(b * 1000)]:.4f} m:"
          f" normal force {F[slide].min():.4f}..{F[slide].max():.4f} N, worst "
          f"{100 * err[slide].max():.2f} % at {t[slide][err[slide].argmax()]:.3f} s, "
          f"{100 * (err[slide] > 0.05).mean():.1f} % of ticks outside 5 %")
    print(f"  cruise at 1 cm/s ({a + 0.5:.1f}-{b - 0.5:.1f} s): worst "
          f"{100 * err[cruise].max():.2f} %; observer vs plant: "
          f"{np.abs(r['F_hat'] - F)[cruise].max():.4f} N")
    print(f"  lift-off: peak after the slide {F[t > b].max():.4f} N, contact ends at "
          f"{t[np.nonzero(F > 0)[0][-1]]:.3f} s; contacts on segments "
          f"{r['segments'].tolist()} at fractions {r['fractions'].tolist()}")
    print(f"  wall {r['wall']:.1f} s for {t[-1]:.1f} s simulated")


def figure(r: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    t = r["t"]
    ax.plot(t, r["F"], label="normal force on the plant (contact record)")
    ax.plot(t, r["F_hat"], "--", label="momentum observer's estimate")
    ax.plot(t, np.where(r["mode"], r["F_des"], np.nan), ":", color="k",
            label="set point (in contact)")
    ax.axhspan(0.95 * FORCE, 1.05 * FORCE, color="0.9")
    ax.set_ylabel("normal force [N]")
    ax.legend(loc="center right", fontsize=8)
    bx.plot(t, 100 * (r["tip"][:, 0] - r["tip"][0, 0]), label="tip x (slide) [cm]")
    bx.plot(t, 100 * (r["tip"][:, 2] - r["tip"][0, 2]), label="tip z [cm]")
    bx.set_xlabel("t [s]")
    bx.set_ylabel("[cm]")
    bx.legend(loc="upper right", fontsize=8)
    fig.suptitle("Sec. VI arm on PCCPlant: press 0.5 N, slide 5 cm at 1 cm/s, lift off")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coordinates", default="theta_xy", choices=("theta_xy", "phi_theta"))
    ap.add_argument("--plant", default="pcc", choices=("pcc", "discretized"))
    ap.add_argument("--png", type=Path, default=None)
    ap.add_argument("--touch-limit", action="store_true",
                    help="meet the plane at mode_touch_speed (default: the approach's speed)")
    args = ap.parse_args()
    r = run(args.coordinates, args.plant, args.touch_limit)
    print(f"{args.coordinates} on {args.plant}:")
    report(r)
    if args.png is not None:
        print(f"wrote {figure(r, args.png)}")


if __name__ == "__main__":
    main()
