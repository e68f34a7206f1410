"""The lemniscate (22) at 1 kHz on ``DiscretizedArm``s that twist, with and without the twist
in the controller's model (issue 21's "done when" sweep); prints a Markdown table.

The plant: Sec. VI's arm (4 x 0.25 m, 6 links per segment, 12 N m/rad and 3 N m s/rad per
bending joint) with a twist joint per link of ``twist_stiffness`` [N m/rad] (damping scaled
like the spring, ``DiscretizedArm``'s default). The model: bending stiffness and damping
identified from the plant's steps (``identify_from_steps``); with ``--twist`` models, the
torsion of the six twist joints in series (``kt = twist_stiffness / 6``, ``bt = twist_damping
/ 6``) and the polar inertia of the links' cylinders (``mu r^2 / 2``): the torsion is not
identified (a bending moment does no work on a PCC segment's own twist, so bending steps hardly
excite it). Tip RMS and max over [10, end] s. ``--ik-gains KP KD``: the tip IK's gains (default
``TipIK``'s 100 /s^2, 20 /s; docs/model.md, "Twisting segments": the IK's tip feedback is the
loop that the passive twist destabilises).

    PYTHONPATH=$PWD python scripts/twist_loop.py [--duration 60] [--stiffness 5 10 20 30]
        [--ik-gains 25 10] [--feedback paper]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from robustness import watch_twist  # scripts/ on the path

from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.controller import PccController
from pcc_pin.control.ik import TipIK
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.control.twist import TwistController
from pcc_pin.errors import DivergenceError
from pcc_pin.identification import identify_from_steps
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.presets import load_arm
from pcc_pin.sim import DiscretizedArm


def plant_and_models(twist_stiffness: float, coordinates: str
                     ) -> tuple[DiscretizedArm, SoftArm, SoftArm]:
    """The twisting plant, its identified bending model, and that model with the twist."""
    plant = DiscretizedArm(twist_stiffness=twist_stiffness)
    nominal = load_arm("katzschmann2019-sim", coordinates=coordinates)
    arm = identify_from_steps(plant, nominal, gain=1.0).arm
    links = plant.links_per_segment
    kt, bt = plant.twist_stiffness / links, plant.twist_damping / links
    twisting = arm.replace(twist=True, torsional_stiffness=kt, torsional_damping=bt,
                           polar_inertia=0.5 * plant.masses * plant.radius ** 2)
    plant.reset()
    return plant, arm, twisting


def run(plant: DiscretizedArm, arm: SoftArm, duration: float, settle: float = 10.0,
        ik_gains: tuple[float, float] | None = None, feedback: str = "modal",
        ik_class: type[TipIK] = TipIK) -> tuple[str, float]:
    """``(table cells, largest twist [deg])`` of one 1 kHz run (``ik_gains``: the IK's
    ``kp, kd``, None: its defaults; ``feedback``: the controller's, ``"modal"`` the default
    law, ``"paper"`` (17) alone; ``ik_class``: the IK, ``TipIK`` or a prototype's)."""
    plant.reset()
    ik = ik_class(arm) if ik_gains is None else ik_class(arm, kp=ik_gains[0], kd=ik_gains[1])
    ctl = (TwistController if arm.twist else PccController)(arm, feedback=feedback)
    pipe = ControlPipeline(arm, lemniscate, controller=ctl, ik=ik)
    worst = watch_twist(pipe)
    try:
        log = run_closed_loop(plant, arm, lemniscate, duration, pipeline=pipe, progress=False)
        e = log.tip_error[log.window(min(settle, 0.5 * duration))]
        cells = (f"{1e3 * np.sqrt(np.mean(e ** 2)):.3f} | {1e3 * e.max():.3f} | "
                 f"{np.abs(log.tau_a).max():.3g}")
    except DivergenceError as exc:
        cells = f"DIVERGED at {str(exc).split('t = ')[1].split(' s')[0]} s | - | -"
    return cells, float(np.degrees(worst).max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--stiffness", type=float, nargs="+", default=[5.0, 10.0, 20.0, 30.0])
    parser.add_argument("--coordinates", nargs="+", default=["theta_xy", "phi_theta"])
    parser.add_argument("--models", nargs="+", choices=("twist", "none"), default=["twist"],
                        help="the controller's model: with the twist, and/or without it")
    parser.add_argument("--ik-gains", type=float, nargs=2, default=None, metavar=("KP", "KD"),
                        help="the tip IK's gains [1/s^2, 1/s] (default TipIK's)")
    parser.add_argument("--feedback", choices=("modal", "paper"), default="modal",
                        help="the controller's feedback: the default modal law, or (17) alone")
    args = parser.parse_args()
    gains = ("TipIK's default" if args.ik_gains is None
             else "kp {:g}, kd {:g}".format(*args.ik_gains))
    print(f"lemniscate (22), 1 kHz, {args.duration:g} s; tip error over [10, end] s; "
          f"IK gains {gains}; feedback {args.feedback!r}\n")
    print("| twist stiffness [N m/rad] | coords | model | tip RMS [mm] | max [mm] | "
          "peak moment [N m] | max twist [deg] | wall [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for kt in args.stiffness:
        for coordinates in args.coordinates:
            plant, arm, twisting = plant_and_models(kt, coordinates)
            for name, model in (("twist", twisting), ("none", arm)):
                if name not in args.models:
                    continue
                start = time.perf_counter()
                cells, worst = run(plant, model, args.duration, ik_gains=args.ik_gains,
                                   feedback=args.feedback)
                print(f"| {kt:g} | {coordinates} | {name} | {cells} | {worst:.1f} | "
                      f"{time.perf_counter() - start:.0f} |", flush=True)


if __name__ == "__main__":
    main()
