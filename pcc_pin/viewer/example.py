"""The example scene of the README picture: the paper's 3-segment arm bent, with its matched
augmented rigid robot (Fig. 3) showing through translucent tubes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .arm_viewer import ArmViewer
from .logs import ArmLike

#: ``q = [phi_1, theta_1, ..., phi_3, theta_3]`` [rad]: an S-bend (segment 2 bends the other
#: way), so each segment's rigid chain (S_{i-1} -> point mass -> S_i) shows inside its arc.
EXAMPLE_Q = np.array([0.0, 1.0, np.pi, 1.4, 0.0, 1.4])


def example_viewer(arm: ArmLike, q: np.ndarray = EXAMPLE_Q, **options: object) -> ArmViewer:
    """A viewer showing ``arm`` at ``q`` with the augmented robot, a target just past the tip,
    and a camera that frames it all."""
    options.setdefault("show_augmented", True)
    viewer = ArmViewer(arm, **options)  # type: ignore[arg-type]
    viewer.display(q)
    tip = np.asarray(arm.frames(q)[-1], dtype=float)
    viewer.display_target(tip[:3, 3] + 0.015 * tip[:3, 2])
    viewer.frame_camera(azimuth=-70.0, elevation=15.0)
    return viewer


def write_example(
    arm: ArmLike, html_path: str | Path, q: np.ndarray = EXAMPLE_Q, **options: object
) -> Path:
    """Write the example scene's offline page to ``html_path`` (the server is stopped after)."""
    viewer = example_viewer(arm, q, **options)
    try:
        return viewer.save_html(html_path)
    finally:
        viewer.close()
