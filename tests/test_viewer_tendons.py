"""Tendon lines in the viewer: drawn along their routing, their length the closed form's."""

from __future__ import annotations

import numpy as np
import pytest
from test_viewer import scene_commands

from pcc_pin.model.arm import SoftArm
from pcc_pin.model.tendons import TendonLayout
from pcc_pin.viewer import ArmViewer
from pcc_pin.viewer.scene import start_visualizer, stop_visualizer
from pcc_pin.viewer.tendons import tendon_paths


@pytest.fixture(scope="module")
def vis():
    v = start_visualizer()
    yield v
    stop_visualizer(v)


@pytest.mark.parametrize("seed", [4, 19])
def test_tendon_lines_follow_the_routing_and_have_the_closed_form_length(vis, seed: int
                                                                         ) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 4))
    L = rng.uniform(0.08, 0.2, n)
    arm = SoftArm(n, L, 0.1, coordinates="theta_xy")
    m = 2 * n
    layout = TendonLayout(n, rng.integers(0, n, m), rng.uniform(0.005, 0.02, m),
                          rng.uniform(-180, 180, m))
    q = rng.uniform(-1.0, 1.0, 2 * n)
    viewer = ArmViewer(arm, vis=vis, root=f"tendons{seed}", tendons=layout, tube_opacity=0.4)
    viewer.display(q)
    closed = layout.lengths(arm, q)
    errors = []
    for stations in (100, 200):
        paths = tendon_paths(viewer, layout, q, stations)
        lengths = np.array([np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in paths])
        errors.append(np.abs(lengths - closed).max())
    assert errors[1] < 1e-5 * closed.min()
    assert 3.5 < errors[0] / errors[1] < 4.5  # chords of arcs: second order
    frames = arm.frames(q)
    for j, path in enumerate(paths):  # from the base disk's hole to the anchor disk's
        g = np.deg2rad(layout.angles_deg[j, 0])
        hole = np.array([np.cos(g), np.sin(g), 0.0]) * layout.radii[j, 0]
        np.testing.assert_allclose(path[0], frames[0][:3, :3] @ hole + frames[0][:3, 3],
                                   atol=1e-12)
        a = int(layout.anchors[j])
        np.testing.assert_allclose(path[-1], frames[a + 1][:3, :3] @ hole + frames[a + 1][:3, 3],
                                   atol=1e-12)
    cmds = {c["path"]: c for c in scene_commands(viewer.static_html())
            if c["type"] == "set_object"
            and c["path"].startswith(f"/meshcat/tendons{seed}/arm/tendons/")}
    assert sorted(cmds) == sorted(f"/meshcat/tendons{seed}/arm/tendons/t{j + 1}"
                                  for j in range(m))
