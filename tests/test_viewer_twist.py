"""The viewer shows the twist: chamber stripes (and tube rings) on the material frames, which
turn by ``u psi_i`` along segment ``i``. The frames are written here from Table I's arc
(conftest.arc_transform) and ``Rz``: ``S_i = S_{i-1} T_arc(phi_i, theta_i, L_i) Rz(psi_i)``,
the station at fraction ``u`` ``S_{i-1} T_arc(phi_i, u theta_i, u L_i) Rz(u psi_i)``."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import arc_transform, rz
from test_viewer import scene_commands, sent_vertices

from pcc_pin.model.arm import SoftArm
from pcc_pin.viewer import ArmViewer
from pcc_pin.viewer.scene import start_visualizer, stop_visualizer
from pcc_pin.viewer.tube import CHAMBER_ANGLES

RNG = np.random.default_rng(2126)
HALF_WIDTH, LIFT = 0.09, 1.02  # stripe_mesh's defaults


@pytest.fixture(scope="module")
def vis():
    v = start_visualizer()
    yield v
    stop_visualizer(v)


def stations(arm: SoftArm, q: np.ndarray, u: np.ndarray) -> list[np.ndarray]:
    """Per segment, the frames (N, 4, 4) at fractions ``u``, from the formula (docstring)."""
    d = arm.layout.per_segment
    T, out = np.asarray(arm.base, float), []
    for i in range(arm.n_segments):
        s = q[d * i: d * i + d]
        if arm.coordinates == "phi_theta":
            phi, theta = s[0], s[1]
        else:
            phi, theta = np.arctan2(s[1], s[0]), np.hypot(s[0], s[1])
        L = arm.lengths[i] + (s[2] if arm.extensible else 0.0)
        Rz = [np.eye(4) for _ in range(u.size)]
        for k, f in enumerate(u):
            Rz[k][:3, :3] = rz(f * s[-1])
        out.append(np.array([T @ arc_transform(phi, f * theta, f * L) @ Rz[k]
                             for k, f in enumerate(u)]))
        T = out[-1][-1]
    return out


def stripe_points(F: np.ndarray, radius: float) -> np.ndarray:
    """The stripes' vertices (stripe_mesh's order: per angle, per station, its two edges)."""
    pts = []
    for a in CHAMBER_ANGLES:
        for Fj in F:
            for b in (a - HALF_WIDTH, a + HALF_WIDTH):
                pts.append(Fj[:3, 3] + LIFT * radius * (np.cos(b) * Fj[:3, 0]
                                                        + np.sin(b) * Fj[:3, 1]))
    return np.array(pts)


def sent_stripes(viewer: ArmViewer, root: str, i: int) -> np.ndarray:
    """Segment ``i``'s (1-based) stripe vertices as last sent to the browser."""
    path = f"/meshcat/{root}/arm/stripes/seg{i}"
    cmds = [c for c in scene_commands(viewer.static_html())
            if c["type"] == "set_object" and c["path"] == path]
    return sent_vertices(cmds[-1])


@pytest.mark.parametrize(("coordinates", "extensible"),
                         [("theta_xy", False), ("phi_theta", True)])
def test_stripes_follow_the_twisting_material_frames(vis, coordinates: str, extensible: bool
                                                     ) -> None:
    n = int(RNG.integers(2, 5))
    arm = SoftArm(n, RNG.uniform(0.08, 0.3, n), 0.1, coordinates=coordinates, twist=True,
                  torsional_stiffness=1.0, extensible=extensible,
                  axial_stiffness=30.0 if extensible else 0.0,
                  base=np.diag([1.0, -1.0, -1.0, 1.0]) if RNG.random() < 0.5 else None)
    d = arm.layout.per_segment
    q = np.zeros(arm.nq)
    for i in range(n):
        th, ph = RNG.uniform(0.0, 2.5), RNG.uniform(-np.pi, np.pi)
        q[d * i: d * i + 2] = ((ph, th) if coordinates == "phi_theta"
                               else (th * np.cos(ph), th * np.sin(ph)))
        if extensible:
            q[d * i + 2] = RNG.uniform(-0.2, 0.3) * arm.lengths[i]
        q[d * i + d - 1] = RNG.uniform(-3.0, 3.0)
    radius, m = 0.012, 9
    u = np.linspace(0.0, 1.0, m)
    root = f"twist_{coordinates}"
    viewer = ArmViewer(arm, radius=radius, vis=vis, root=root, chamber_stripes=True,
                       n_stations=m)
    viewer.display(q)
    want = stations(arm, q, u)
    for got, ref in zip(viewer.segment_stations(q, u), want):
        np.testing.assert_allclose(got, ref, atol=1e-12)
    for i in range(n):  # what the browser gets (float32 on the wire)
        np.testing.assert_allclose(sent_stripes(viewer, root, i + 1),
                                   stripe_points(want[i], radius), atol=1e-6)

    # twisting segment j by dpsi turns its stripes by u dpsi about the tangent, and the
    # segments beyond it as a whole by dpsi; the segments before it stay put
    j, dpsi = int(RNG.integers(0, n)), RNG.uniform(0.5, 1.5) * RNG.choice([-1.0, 1.0])
    q2 = q.copy()
    q2[d * j + d - 1] += dpsi
    viewer.display(q2)
    for i in range(n):
        got = sent_stripes(viewer, root, i + 1).reshape(len(CHAMBER_ANGLES), m, 2, 3)
        F = want[i]  # the frames before the change
        r = got - F[None, :, None, :3, 3]
        angle = np.arctan2(np.einsum("amek,mk->ame", r, F[:, :3, 1]),
                           np.einsum("amek,mk->ame", r, F[:, :3, 0]))
        base = np.array([[a - HALF_WIDTH, a + HALF_WIDTH] for a in CHAMBER_ANGLES])
        turn = u * dpsi if i == j else np.zeros(m)
        if i > j:  # beyond: rigidly about S_j's z axis, M = S_j Rz(dpsi) S_j^-1
            Sj, Z = want[j][-1], np.eye(4)
            Z[:3, :3] = rz(dpsi)
            M = Sj @ Z @ np.linalg.inv(Sj)
            old = stripe_points(F, radius)
            np.testing.assert_allclose(got.reshape(-1, 3), old @ M[:3, :3].T + M[:3, 3],
                                       atol=1e-6)
            continue
        delta = np.angle(np.exp(1j * (angle - base[:, None, :] - turn[None, :, None])))
        assert np.abs(delta).max() < 1e-5, (i, j)
