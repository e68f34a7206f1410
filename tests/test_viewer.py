"""The meshcat viewer without a browser: what the scene holds, checked against arcs written here.

The backbone of segment i is computed in this file from the closed form
``p(s) = (L/theta) [cos(phi)(1 - cos(s theta)), sin(phi)(1 - cos(s theta)), sin(s theta)]``
composed with the previous segments' transforms and the base, not from the viewer's code.
"""

from __future__ import annotations

import base64
import contextlib
import re
from pathlib import Path

import meshcat
import numpy as np
import pytest
import umsgpack

from pcc_pin import PccPinError, SoftArm, load_arm
from pcc_pin.errors import InputError, NonFiniteError, ShapeError
from pcc_pin.viewer import ArmViewer, HybridViewer, view_configuration, view_log
from pcc_pin.viewer.replay import quaternions_xyzw
from pcc_pin.viewer.scene import start_visualizer, stop_visualizer

RNG = np.random.default_rng(7)


# ---------------------------------------------------------------- independent arc geometry
def _rot(phi: float, theta: float) -> np.ndarray:
    """Rz(phi) Ry(theta) Rz(-phi)."""
    c, s = np.cos(phi), np.sin(phi)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    ct, st = np.cos(theta), np.sin(theta)
    ry = np.array([[ct, 0, st], [0, 1.0, 0], [-st, 0, ct]])
    return rz @ ry @ rz.T


def _arc_point(phi: float, theta: float, L: float, s: np.ndarray) -> np.ndarray:
    """Backbone points (len(s), 3) of one segment in its base frame, the closed form above."""
    s = np.asarray(s, dtype=float)
    if theta == 0.0:
        return np.stack([0 * s, 0 * s, L * s], axis=1)
    r = L / theta
    return r * np.stack(
        [
            np.cos(phi) * (1 - np.cos(s * theta)),
            np.sin(phi) * (1 - np.cos(s * theta)),
            np.sin(s * theta),
        ],
        axis=1,
    )


def _phi_theta(q: np.ndarray, coordinates: str) -> list[tuple[float, float]]:
    if coordinates == "phi_theta":
        return [(q[2 * i], q[2 * i + 1]) for i in range(len(q) // 2)]
    return [
        (np.arctan2(q[2 * i + 1], q[2 * i]), np.hypot(q[2 * i], q[2 * i + 1]))
        for i in range(len(q) // 2)
    ]


def backbones(
    q: np.ndarray, lengths, base: np.ndarray, coordinates: str, samples: int = 4001
) -> list[np.ndarray]:
    """World backbone points (samples, 3) of every segment."""
    s = np.linspace(0.0, 1.0, samples)
    T = np.asarray(base, dtype=float)
    out = []
    for (phi, theta), L in zip(_phi_theta(q, coordinates), lengths):
        out.append(_arc_point(phi, theta, L, s) @ T[:3, :3].T + T[:3, 3])
        A = np.eye(4)
        A[:3, :3] = _rot(phi, theta)
        A[:3, 3] = _arc_point(phi, theta, L, [1.0])[0]
        T = T @ A
    return out


def distance_to_curve(points: np.ndarray, curve: np.ndarray) -> np.ndarray:
    """Distance of each point to a densely sampled curve (error ~ spacing^2 / (8 r))."""
    d2 = ((points[:, None, :] - curve[None, :, :]) ** 2).sum(-1)
    return np.sqrt(d2.min(axis=1))


def random_q(n: int, coordinates: str = "phi_theta", theta_max: float = 2.5) -> np.ndarray:
    q = np.empty(2 * n)
    if coordinates == "phi_theta":
        q[0::2] = RNG.uniform(-np.pi, np.pi, n)
        q[1::2] = RNG.uniform(-theta_max, theta_max, n)
        q[1] = -abs(q[1])  # theta < 0
        q[-1] = 0.0  # exactly straight
    else:
        q[:] = RNG.uniform(-theta_max / 1.5, theta_max / 1.5, 2 * n)
        q[-2:] = 0.0
    return q


# ---------------------------------------------------------------- scene inspection
def scene_commands(html: str) -> list[dict]:
    """Every drawing command inlined in a static meshcat page, decoded from msgpack."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def sent_vertices(cmd: dict) -> np.ndarray:
    """Vertex array (V, 3) of a set_object command's mesh, as the browser receives it."""
    geom = cmd["object"]["geometries"][0]
    pos = geom["data"]["attributes"]["position"]
    return (
        np.frombuffer(pos["array"].data, dtype=np.float32)
        .reshape(-1, pos["itemSize"])
        .astype(float)
    )


@pytest.fixture(scope="module")
def vis():
    v = start_visualizer()
    yield v
    stop_visualizer(v)


def synthetic_log(arm, duration: float = 2.0, rate: float = 100.0, n_segments: int | None = None):
    """A closed-loop-like log object: smooth q, q_des slightly ahead, tips from the arm."""
    n = arm.n_segments if n_segments is None else n_segments
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    k = np.arange(1, n + 1)
    q = np.zeros((len(t), 2 * n))
    q[:, 0::2] = np.pi + np.cos(2 * t[:, None] + (k - 1) * np.pi / 3)
    q[:, 1::2] = 0.4 * (1 - np.cos(np.pi * t[:, None] / max(duration, 1e-9)))
    q_des = q + 0.05

    class Log:
        pass

    log = Log()
    log.t, log.q, log.q_des = t, q, q_des
    if n == arm.n_segments:
        log.tip = np.array([arm.frames(x)[-1][:3, 3] for x in q])
        log.tip_des = np.array([arm.frames(x)[-1][:3, 3] for x in q_des])
    else:
        log.tip = log.tip_des = np.zeros((len(t), 3))
    log.tau_a = np.zeros_like(q)
    log.n_segments, log.coordinates = n, arm.coordinates
    return log


# ---------------------------------------------------------------- tubes on the arc
ARMS = {
    "katzschmann2019": lambda: load_arm("katzschmann2019"),
    "katzschmann2019-sim": lambda: load_arm("katzschmann2019-sim"),
    "uneven": lambda: SoftArm(
        2,
        [0.08, 0.14],
        0.1,
        base=np.array([[0, -1, 0, 0.1], [1, 0, 0, 0.0], [0, 0, 1, 0.2], [0, 0, 0, 1.0]]),
    ),
}


@pytest.mark.parametrize("name", list(ARMS))
@pytest.mark.parametrize("trial", range(3))
def test_tube_vertices_lie_at_radius_from_the_arc(vis, name, trial):
    arm = ARMS[name]()
    radius = [0.008 + 0.002 * i for i in range(arm.n_segments)]
    viewer = ArmViewer(arm, radius=radius, vis=vis, root=f"t_{name}_{trial}")
    q = random_q(arm.n_segments)
    if trial == 2:
        q[:] = 0.0
    viewer.display(q)
    curves = backbones(q, arm.lengths, arm.base, arm.coordinates)
    for i, curve in enumerate(curves):
        v = viewer.tube_vertices(i)
        d = distance_to_curve(v, curve)
        assert np.abs(d / radius[i] - 1).max() < 1e-3, (name, i, q)
    with pytest.raises(InputError, match="segment index"):
        viewer.tube_vertices(arm.n_segments)


def test_theta_xy_coordinates(vis):
    arm = load_arm("katzschmann2019", coordinates="theta_xy")
    viewer = ArmViewer(arm, vis=vis, root="t_xy")
    q = random_q(3, "theta_xy")
    viewer.display(q)
    for i, curve in enumerate(backbones(q, arm.lengths, arm.base, "theta_xy")):
        assert np.abs(distance_to_curve(viewer.tube_vertices(i), curve) / 0.01 - 1).max() < 1e-3


def test_scene_holds_one_tube_per_segment_as_sent(vis):
    arm = load_arm("katzschmann2019")
    viewer = ArmViewer(arm, vis=vis, root="t_sent", show_augmented=True, chamber_stripes=True)
    q = random_q(3)
    viewer.display(q)
    viewer.display_target([0.05, 0.0, 0.3])
    cmds = [c for c in scene_commands(viewer.static_html()) if c["type"] == "set_object"]
    tubes = {c["path"]: c for c in cmds if c["path"].startswith("/meshcat/t_sent/arm/tube/")}
    assert sorted(tubes) == [f"/meshcat/t_sent/arm/tube/seg{i}" for i in (1, 2, 3)]
    curves = backbones(q, arm.lengths, arm.base, arm.coordinates)
    for i in range(3):
        got = sent_vertices(tubes[f"/meshcat/t_sent/arm/tube/seg{i + 1}"])
        np.testing.assert_allclose(got, viewer.tube_vertices(i), atol=1e-6)  # float32 on the wire
        assert np.abs(distance_to_curve(got, curves[i]) / 0.01 - 1).max() < 1e-3
    paths = {c["path"] for c in cmds}
    assert {f"/meshcat/t_sent/arm/frames/S{k}" for k in range(4)} <= paths
    assert {f"/meshcat/t_sent/arm/stripes/seg{k}" for k in (1, 2, 3)} <= paths
    assert "/meshcat/t_sent/target" in paths
    masses = [p for p in paths if p.startswith("/meshcat/t_sent/arm/augmented/masses/")]
    joints = [p for p in paths if p.startswith("/meshcat/t_sent/arm/augmented/joints/")]
    assert len(masses) == 3 and len(joints) == 30


def test_point_masses_sit_at_the_arc_centres_of_mass(vis):
    arm = load_arm("katzschmann2019-sim")
    viewer = ArmViewer(arm, vis=vis, root="t_mass", show_augmented=True)
    q = random_q(4)
    oMi = viewer.augmented_placements(q)
    masses = np.array([T[:3, 3] for T in viewer.mass_placements(oMi)])
    # centre of mass = mean of the backbone over arc length (trapezoid rule)
    w = np.ones(4001)
    w[[0, -1]] = 0.5
    coms = np.array([w @ c / w.sum() for c in backbones(q, arm.lengths, arm.base, arm.coordinates)])
    np.testing.assert_allclose(masses, coms, atol=1e-6)
    frames = arm.frames(q)
    np.testing.assert_allclose(oMi[-1], frames[-1], atol=1e-12)  # seg4_j10 is S_4


# ---------------------------------------------------------------- bad input
def test_bad_configurations_raise_clear_errors(vis):
    viewer = ArmViewer(load_arm("katzschmann2019"), vis=vis, root="t_bad")
    with pytest.raises(ShapeError, match="q"):
        viewer.display(np.zeros(5))
    with pytest.raises(ShapeError, match="q"):
        viewer.display(np.zeros((2, 6)))
    with pytest.raises(NonFiniteError, match="q"):
        viewer.display([0, 0.1, np.nan, 0, 0, 0])
    with pytest.raises(ShapeError, match="p"):
        viewer.display_target([0.0, 1.0])
    with pytest.raises(ShapeError, match="radius"):
        ArmViewer(load_arm("katzschmann2019"), radius=[0.01, 0.02], vis=vis)
    with pytest.raises(InputError, match="colors"):
        ArmViewer(load_arm("katzschmann2019"), colors=[(1, 0, 0)], vis=vis)


def test_log_of_another_arm_is_refused(vis):
    arm3, arm4 = load_arm("katzschmann2019"), load_arm("katzschmann2019-sim")
    viewer = ArmViewer(arm3, vis=vis, root="t_wrong")
    with pytest.raises(PccPinError, match="n_segments = 4 but the arm has 3 segments"):
        viewer.animate(synthetic_log(arm4))
    log = synthetic_log(arm4)
    del log.n_segments  # no metadata: the shape check still catches it
    with pytest.raises(ShapeError, match=r"q must have shape \(201, 6\)"):
        viewer.animate(log)
    log = synthetic_log(arm3)
    log.q_des = log.q_des.copy()
    log.q_des[3, 2] = np.inf
    with pytest.raises(NonFiniteError, match="q_des"):
        viewer.animate(log)
    log = synthetic_log(arm3)
    del log.tip_des
    with pytest.raises(InputError, match="tip_des"):
        viewer.animate(log)


def test_missing_log_file_is_a_clear_error(tmp_path):
    missing = tmp_path / "nope.npz"
    with pytest.raises(InputError, match="nope.npz.*does not exist"):
        view_log(missing, load_arm("katzschmann2019"), out_html=tmp_path / "x.html")
    bad = tmp_path / "bad.npz"
    bad.write_text("not a zip")
    with pytest.raises(InputError, match="bad.npz"):
        view_log(bad, load_arm("katzschmann2019"), out_html=tmp_path / "x.html")


# ---------------------------------------------------------------- replay
def test_replay_pieces_follow_the_arc(vis):
    arm = load_arm("katzschmann2019")
    viewer = ArmViewer(arm, vis=vis, root="t_replay", show_augmented=True)
    log = synthetic_log(arm, duration=2.0, rate=100.0)
    viewer.animate(log, fps=10.0)
    assert viewer.last_keyframes == 21  # 2 s at 10 keyframes/s, both ends included
    cmds = scene_commands(viewer.static_html())
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert anims, "no animation in the page"
    clips = {a["path"]: a["clip"] for a in anims[-1]["animations"]}
    K, L = 12, arm.lengths
    for k in (0, 7, 20):
        q = log.q[round(k * 10)]
        curves = backbones(q, L, arm.base, arm.coordinates)
        for i in range(3):
            for j in range(K):
                clip = clips[f"/meshcat/t_replay/replay/actual/seg{i + 1}/p{j}"]
                tracks = {tr["name"]: tr["keys"] for tr in clip["tracks"]}
                p = np.array(tracks[".position"][k]["value"])
                x, y, z, w = tracks[".quaternion"][k]["value"]
                axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
                ends = p + np.outer([-0.5, 0.5], axis) * L[i] / K
                # chord ends lie on the arc to within L theta / (8 K^2) plus the chord shortening
                assert distance_to_curve(ends, curves[i]).max() < 2e-4
    assert clips["/meshcat/t_replay/target"]["fps"] == pytest.approx(10.0)
    # the ghost follows q_des, the target sphere tip_des
    tracks = {tr["name"]: tr["keys"] for tr in clips["/meshcat/t_replay/target"]["tracks"]}
    np.testing.assert_allclose(tracks[".position"][20]["value"], log.tip_des[200], atol=1e-12)
    assert "/meshcat/t_replay/replay/desired/seg3/p11" in clips


def test_replay_speed_and_npz_log(vis, tmp_path):
    arm = load_arm("katzschmann2019")
    log = synthetic_log(arm, duration=1.0, rate=50.0)
    path = tmp_path / "run.npz"
    np.savez(
        path,
        t=log.t,
        q=log.q,
        q_des=log.q_des,
        tip=log.tip,
        tip_des=log.tip_des,
        tau_a=log.tau_a,
        n_segments=3,
        coordinates="phi_theta",
    )
    viewer = ArmViewer(arm, vis=vis, root="t_npz")
    viewer.animate(path, fps=30.0, speed=2.0)
    assert viewer.last_keyframes == 31
    anims = [c for c in scene_commands(viewer.static_html()) if c["type"] == "set_animation"]
    clip = next(a["clip"] for a in anims[-1]["animations"] if a["path"] == "/meshcat/t_npz/target")
    assert clip["fps"] == pytest.approx(60.0)  # 30 keyframes/s played twice as fast
    viewer.display(log.q[0])  # back to a static display: the animation is dropped
    anims = [c for c in scene_commands(viewer.static_html()) if c["type"] == "set_animation"]
    assert anims[-1]["animations"] == []


def test_sixty_second_log_fits_the_page_budget(tmp_path):
    arm = load_arm("katzschmann2019")
    log = synthetic_log(arm, duration=60.0, rate=30.0)
    page = view_log(log, arm, out_html=tmp_path / "replay.html", fps=30.0)
    assert isinstance(page, Path)
    size = page.stat().st_size
    assert 1e6 < size < 20e6, size


# ---------------------------------------------------------------- offline page
def test_static_page_has_no_network_references(vis, tmp_path):
    arm = load_arm("katzschmann2019")
    viewer = ArmViewer(arm, vis=vis, root="t_html")
    viewer.display(random_q(3))
    html = viewer.save_html(tmp_path / "page.html").read_text()
    assert "MeshCat.Viewer" in html and len(html) > 500_000  # the bundle is inlined
    scripts = re.findall(r"<script\b([^>]*)>(.*?)</script>", html, re.S | re.I)
    assert scripts and all("src" not in attrs for attrs, _ in scripts)  # every script inline
    markup = re.sub(r"<script\b[^>]*>.*?</script>", "", html, flags=re.S | re.I)
    attrs = re.findall(r"""\b(?:src|href)\s*=\s*["']?([^"'\s>]+)""", markup, re.I)
    assert [a for a in attrs if not a.startswith("data:")] == []
    urls = set(re.findall(r"""(?:https?|wss?)://[^\s"'`<>)]*""", html))
    # only the XHTML namespace identifier and the live viewer's same-origin websocket template
    assert urls <= {"http://www.w3.org/1999/xhtml", "ws://${location.host}"}, urls


# ---------------------------------------------------------------- entry points
def test_view_configuration_writes_page_or_blocks_until_ctrl_c(tmp_path, capsys, monkeypatch):
    arm = load_arm("katzschmann2019")
    q = random_q(3)
    page = view_configuration(arm, q, out_html=tmp_path / "c.html")
    assert page == tmp_path / "c.html" and page.stat().st_size > 500_000
    import pcc_pin.viewer.app as app

    def interrupt(_seconds: float) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(app.time, "sleep", interrupt)
    assert view_configuration(arm, q, block=True) is None
    out = capsys.readouterr().out
    assert re.search(r"viewer at http://127\.0\.0\.1:\d+/static/; press Ctrl-C to stop", out)
    viewer = view_configuration(arm, q, block=False)
    try:
        assert isinstance(viewer, ArmViewer) and viewer.url.startswith("http://")
    finally:
        viewer.close()
    with pytest.raises(ShapeError, match="q"):
        view_configuration(arm, np.zeros(4), out_html=tmp_path / "d.html")


# ---------------------------------------------------------------- hybrid
def test_soft_arm_mounted_on_ur5_follows_the_flange(vis):
    arm = load_arm("katzschmann2019")
    mount = np.eye(4)
    mount[2, 3] = 0.02
    hv = HybridViewer(arm, "ur5", flange_frame="tool0", mount=mount, vis=vis, root="t_ur5")
    q = random_q(3)
    hv.display(q)
    W = hv.soft_base_world()
    np.testing.assert_allclose(W, hv.flange_in_world() @ mount, atol=1e-12)
    # the first ring of segment 1 surrounds S_0's origin, in S_0's x-y plane
    ring = hv.soft.tube_vertices(0)[: hv.soft.n_sides]
    np.testing.assert_allclose(ring.mean(axis=0), W[:3, 3], atol=1e-9)
    np.testing.assert_allclose((ring - W[:3, 3]) @ W[:3, 2], 0.0, atol=1e-9)
    # and the whole tube is the arc carried by W (the arm's own base replaced)
    curves = backbones(q, arm.lengths, W, arm.coordinates)
    assert np.abs(distance_to_curve(hv.soft.tube_vertices(2), curves[2]) / 0.01 - 1).max() < 1e-3
    before = W.copy()
    hv.set_rigid(hv.q_rigid + 0.3)
    assert np.abs(hv.soft_base_world() - before).max() > 1e-2
    np.testing.assert_allclose(hv.soft.base_in_scene(), hv.soft_base_world(), atol=1e-12)
    with pytest.raises(ShapeError, match="q_rigid"):
        hv.set_rigid(np.zeros(3))
    with pytest.raises(InputError, match="robot_name"):
        HybridViewer(arm, "kuka", vis=vis)


def test_a_hybrid_arm_on_the_panda_is_drawn_with_its_elongated_segments(vis):
    """HybridViewer.of(HybridArm): the tube starts on the flange and each segment's last ring
    surrounds S_i of the hybrid's frames, the segments elongated by delta_L."""
    from pcc_pin import HybridArm, SoftArm

    arm = SoftArm(3, 0.11, 0.15, 0.6, 0.03, coordinates="theta_xy", extensible=True,
                  axial_stiffness=30.0)
    hy = HybridArm.from_robot("panda", arm)
    hv = HybridViewer.of(hy, vis=vis, root="t_panda")
    q = hy.configuration(q_soft=[0.5, 0.2, 0.03, -0.4, 0.3, 0.05, 0.2, 0.6, -0.02])
    q[:7] += 0.2
    hv.show(q)
    F = hy.frames(q)
    np.testing.assert_allclose(hv.soft_base_world(), F[0], atol=1e-12)
    for i in range(3):
        end = hv.soft.tube_vertices(i)[-hv.soft.n_sides:]
        np.testing.assert_allclose(end.mean(axis=0), F[i + 1][:3, 3], atol=1e-9)
    with pytest.raises(InputError, match="from_robot"):
        HybridViewer.of(HybridArm(hy.rigid_model, arm, hy.flange), vis=vis)


def test_quaternions_match_meshcat():
    from meshcat.animation import js_quaternion

    Rs = []
    for _ in range(50):
        A = RNG.normal(size=(3, 3))
        Q, _ = np.linalg.qr(A)
        Rs.append(Q * np.sign(np.linalg.det(Q)))
    Rs += [np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1]), np.eye(3)]
    got = quaternions_xyzw(np.array(Rs))
    for R, qq in zip(Rs, got):
        T = np.eye(4)
        T[:3, :3] = R
        ref = np.array(js_quaternion(T))
        assert min(np.abs(qq - ref).max(), np.abs(qq + ref).max()) < 1e-12


def test_meshcat_is_local():
    """The viewer's server serves its page from the installed package (no CDN)."""
    dist = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    assert dist.is_file()


def test_first_display_frames_the_arm():
    """From Python, display(q) alone puts the camera on the arm: the scene is shifted by the
    arm's centre and the camera sits at a distance of the arm's size, not meshcat's default
    (a viewer of its own: no other test's camera in its scene)."""
    arm = load_arm("katzschmann2019")  # 0.33 m arm: meshcat's default view is ~5 m away
    with ArmViewer(arm) as viewer:
        viewer.display(random_q(3))
        cmds = scene_commands(viewer.static_html())
    position = [c for c in cmds if c["type"] == "set_property"
                and c["path"].endswith("/Cameras/default/rotated/<object>")]
    assert position, "no camera position was sent"
    distance = np.linalg.norm(position[-1]["value"])
    assert 0.05 < distance < 3.0, distance  # meshcat starts ~5 m out
    shift = [c for c in cmds if c["type"] == "set_transform" and c["path"] == "/meshcat"]
    centre = -np.asarray(shift[-1]["matrix"], dtype=float).reshape(4, 4).T[:3, 3]
    tip = arm.base[:3, 3]
    assert np.linalg.norm(centre - tip) < 0.5  # near the arm


def test_html_into_a_missing_folder_is_refused_before_anything_starts(tmp_path):
    import subprocess
    import sys

    missing = tmp_path / "nope" / "x.html"
    r = subprocess.run([sys.executable, "-m", "pcc_pin.cli", "view", "--preset",
                        "katzschmann2019", "--html", str(missing)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode != 0 and not (tmp_path / "nope").exists()
    assert r.stderr.count("\n") == 1 and "does not exist" in r.stderr


def _children(pid: int) -> set[int]:
    """PIDs of ``pid``'s child processes (Linux /proc)."""
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            out |= {int(c) for c in (task / "children").read_text().split()}
    return out


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGHUP"])
def test_a_kill_stops_the_served_viewer_and_its_server(signame):
    """A signal to the command alone (``kill``, a closed terminal) must not leave the meshcat
    server it started running (it holds the port): the command stops it and exits 128 + sig."""
    import signal
    import subprocess
    import sys
    import time

    proc = subprocess.Popen([sys.executable, "-m", "pcc_pin.cli", "view", "--preset",
                             "katzschmann2019", "--q", "0.5,0.4,1,0.5,2,0.6"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()  # "viewer at ...": the server is up
        assert "viewer at" in line, line + proc.stderr.read()
        children = _children(proc.pid)
        assert children  # the meshcat server
        sig = getattr(signal, signame)
        proc.send_signal(sig)
        assert proc.wait(timeout=30) == 128 + sig
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(Path(f"/proc/{c}").exists() and
                                                  "zmqserver" in Path(f"/proc/{c}/cmdline")
                                                  .read_bytes().decode(errors="replace")
                                                  for c in children):
            time.sleep(0.1)
        left = [c for c in children if Path(f"/proc/{c}").exists()
                and b"zmqserver" in Path(f"/proc/{c}/cmdline").read_bytes()]
        assert not left
        assert "Traceback" not in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
