"""The main job: Sec. VI reproduced on the discretized "real" arm.

Build the 24-link arm, identify its PCC stiffness and damping from step responses, track the
lemniscate (22) for 60 s at 1 kHz with IK (21) and controller (17), then print the figures,
write Figs. 4-6-like PNGs, the log and a browser replay.
"""

from __future__ import annotations

import time
from pathlib import Path

from .control.closed_loop import run_closed_loop
from .control.controller import PccController
from .control.log import Log
from .control.metrics import format_table, tracking_table
from .control.pipeline import ControlPipeline
from .control.trajectories import lemniscate
from .identification import identify_from_steps
from .model.charts import DEFAULT_COORDINATES
from .model.presets import load_arm
from .plots import plot_log
from .sim import DiscretizedArm


def run_demo(out_dir: str | Path = "demo-out", duration: float = 60.0, rate_hz: float = 1000.0,
             coordinates: str = DEFAULT_COORDINATES, html: bool = True
             ) -> tuple[Log, dict[str, float]]:
    """Run the Sec. VI reproduction; write its outputs into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plant = DiscretizedArm()
    nominal = load_arm("katzschmann2019-sim", coordinates=coordinates)
    t0 = time.perf_counter()
    print("identifying PCC stiffness and damping from step responses of the discretized arm ...")
    # The discretized arm takes segment moments exactly: its actuator gain is 1 by
    # construction, and fitting it would let it absorb the links' gravity offset (see notes).
    result = identify_from_steps(plant, nominal, gain=1.0)
    arm = result.arm
    print(result.report)
    print(f"(identification took {time.perf_counter() - t0:.1f} s)")
    plant.reset()
    # Sec. VI's loop: (17) with its own PD (feedback="paper"), not the default modal law
    pipe = ControlPipeline(arm, lemniscate, rate_hz=rate_hz,
                           controller=PccController(arm, rate_hz=rate_hz, feedback="paper"))
    log = run_closed_loop(plant, arm, lemniscate, duration=duration, rate_hz=rate_hz,
                          pipeline=pipe)
    table = tracking_table(log)
    print(f"\nlemniscate (22) on the discretized arm, {duration:g} s at {rate_hz:g} Hz:")
    print(format_table({"discretized": table}))
    log_path = log.save(out / "demo.npz")
    paths = plot_log(log, out)
    print("\nwrote " + ", ".join(str(p) for p in [log_path, *paths]))
    if html:
        from .viewer import view_log

        page = out / "demo.html"
        view_log(log, arm, out_html=page, block=False)
        print(f"replay: {page.resolve()} (open it in a browser; no server needed)")
    return log, table
