"""Obstacles and contact-force arrows in the viewer, live and replayed: what the browser gets.

Every check decodes the page's meshcat commands and compares them with geometry written here:
a hanging straight arm on a table (its contact point ``(0, 0, -L - r)``, its force
``k delta^e`` along +z), arrows whose tip must be ``p + scale f``, rows of a record built
here, a wall's plane.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_viewer import scene_commands, synthetic_log

from pcc_pin import SoftArm, load_arm
from pcc_pin.sim import PCCPlant
from pcc_pin.sim.contact import ContactModel, Contacts
from pcc_pin.sim.contact_log import ContactRecord
from pcc_pin.sim.scene import Scene, box, plane
from pcc_pin.viewer import ArmViewer, draw_contacts, draw_scene
from pcc_pin.viewer.scene import start_visualizer, stop_visualizer

Y = np.array([0.0, 1.0, 0.0])


@pytest.fixture(scope="module")
def vis():
    v = start_visualizer()
    yield v
    stop_visualizer(v)


def transforms(cmds: list[dict]) -> dict[str, np.ndarray]:
    """The last 4x4 set on each path."""
    return {c["path"]: np.asarray(c["matrix"], float).reshape(4, 4).T
            for c in cmds if c["type"] == "set_transform"}


def objects(cmds: list[dict]) -> dict[str, dict]:
    return {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}


def quat_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def test_live_arrow_of_a_hanging_arm_on_a_table(vis):
    """A straight arm hanging onto a table that overlaps its tip ball by ``delta``: one
    contact at ``(0, 0, -L - r)`` pushing up with ``k delta^e`` (at rest: no damping term,
    no friction, so it sticks); the slab's top face on the table."""
    rng = np.random.default_rng(2024)
    n = 3
    L = rng.uniform(0.05, 0.15, n)
    r = rng.uniform(0.006, 0.015)
    arm = SoftArm(n, L, rng.uniform(0.05, 0.2, n), rng.uniform(0.5, 3.0, n), 0.1, radius=r,
                  base=np.diag([1.0, -1.0, -1.0, 1.0]))
    delta = rng.uniform(0.02, 0.1) * r
    top = -L.sum() - r + delta
    scene = Scene([plane((0.0, 0.0, top), (0.0, 0.0, 1.0))])
    plant = PCCPlant(arm, scene=scene)
    c = plant.contacts()
    assert len(c) == 1
    model = plant.contact.model
    np.testing.assert_allclose(c.normal_force, model.stiffness * delta ** model.exponent,
                               rtol=1e-9)
    viewer = ArmViewer(arm, vis=vis, root="t_live", radius=r)
    viewer.display(np.zeros(arm.nq))
    draw_scene(viewer.root, scene)
    draw_contacts(viewer.root, c, mu=model.friction, arrow=0.07)
    cmds = scene_commands(viewer.static_html())
    T = transforms(cmds)
    node = "/meshcat/t_live/contacts/c0"
    np.testing.assert_allclose(T[node][:3, 3], [0.0, 0.0, -L.sum() - r], atol=1e-12)
    np.testing.assert_allclose(T[node][:3, :3] @ Y, [0.0, 0.0, 1.0], atol=1e-12)
    tip = T[node] @ T[node + "/stick"] @ np.array([0.0, 1.0, 0.0, 1.0])
    np.testing.assert_allclose(tip[:3], [0.0, 0.0, -L.sum() - r + 0.07], atol=1e-12)
    sent = objects(cmds)  # at rest: stuck, its slide arrow not sent at all
    assert node + "/stick/shaft" in sent and not any(k.startswith(node + "/slide") for k in sent)
    slab = T["/meshcat/t_live/obstacles/0_plane"]
    assert objects(cmds)["/meshcat/t_live/obstacles/0_plane"]["geometries"][0]["type"] == \
        "BoxGeometry"
    np.testing.assert_allclose(slab[:3, 3] + [0.0, 0.0, 0.005], [0.0, 0.0, top], atol=1e-12)


def _record(tmp_path, rng):
    """A record of 101 ticks (10 ms) of made-up contacts on three balls and two obstacles,
    saved with its scene and model; returns the path and the rows as built."""
    mu = 0.4
    keys = [(0, 1, 0.5), (0, 3, 1.0), (1, 2, 0.25)]
    scene = Scene([plane((0.0, 0.0, -0.35)), box((0.1, 0.2, 0.05), (0.1, 0.0, -0.3),
                                                rpy=(0.0, 0.0, 0.4))])
    rec = ContactRecord()
    rows = []
    for k in range(101):
        t = 0.01 * k
        here = [key for key in keys if rng.random() < 0.6]
        if not here:
            rec.add(t, None)
            continue
        m = len(here)
        nrm = rng.normal(size=(m, 3))
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        Fn = rng.uniform(0.1, 5.0, m)
        tang = rng.normal(size=(m, 3))
        tang -= np.sum(tang * nrm, axis=1, keepdims=True) * nrm
        tang /= np.linalg.norm(tang, axis=1, keepdims=True)
        stuck = rng.random(m) < 0.5
        ft = (np.where(stuck, rng.uniform(0.0, 0.9, m), 1.0) * mu * Fn)[:, None] * tang
        p = rng.uniform(-0.2, 0.2, (m, 3))
        z = np.zeros(0)
        rec.add(t, Contacts(p, nrm, Fn, ft, rng.uniform(1e-5, 1e-3, m),
                            np.array([h[0] for h in here]), np.array([h[1] for h in here]),
                            np.array([h[2] for h in here]), z, z, z, z))
        rows += [(t, h, p[j], Fn[j] * nrm[j] + ft[j], bool(stuck[j]))
                 for j, h in enumerate(here)]
    path = rec.save(tmp_path / "run.contacts.npz", scene=scene,
                    model=ContactModel(stiffness=1e4, friction=mu))
    return path, rows, keys, scene


def test_replay_animates_a_records_arrows_and_draws_its_obstacles(vis, tmp_path):
    """Keyframes every 0.1 s of a 1 s log: at each, the slot of each row of the record at
    that time sits at its point, points along its force, reaches ``p + scale f`` with the
    stick or slide colour the row was built with; slots without a row are shrunk; the
    obstacles kept in the record are drawn where the scene put them."""
    rng = np.random.default_rng(99)
    path, rows, keys, scene = _record(tmp_path, rng)
    arm = load_arm("katzschmann2019")
    log = synthetic_log(arm, duration=1.0, rate=100.0)
    viewer = ArmViewer(arm, vis=vis, root="t_rc")
    viewer.animate(log, fps=10.0, contacts=ContactRecord.load(path))
    assert viewer.last_keyframes == 11
    cmds = scene_commands(viewer.static_html())
    clips = {a["path"]: {tr["name"]: tr["keys"] for tr in a["clip"]["tracks"]}
             for a in [c for c in cmds if c["type"] == "set_animation"][-1]["animations"]}
    scale = float(np.min(arm.lengths)) / max(np.linalg.norm(f) for *_, f, _ in rows)
    base = "/meshcat/t_rc/replay/contacts/c"
    slot = {key: k for k, key in enumerate(sorted(keys))}
    checked = 0
    for frame in range(11):
        t = 0.1 * frame
        here = {h: (p, f, s) for tt, h, p, f, s in rows if abs(tt - t) < 1e-9}
        for key, k in slot.items():
            tr = {name: clips[base + str(k) + sub] for name, sub in
                  (("pose", ""), ("stick", "/stick"), ("slide", "/slide"), ("dot", "/dot"))}
            scales = {n: np.array(tr[n][".scale"][frame]["value"]) for n in ("stick", "slide",
                                                                             "dot")}
            if key not in here:
                assert all(np.all(v <= 1e-6) for v in scales.values())
                continue
            p, f, stuck = here[key]
            pos = np.array(tr["pose"][".position"][frame]["value"])
            R = quat_matrix(*tr["pose"][".quaternion"][frame]["value"])
            shown, hidden = ("stick", "slide") if stuck else ("slide", "stick")
            np.testing.assert_allclose(pos, p, atol=1e-12)
            tip = pos + R @ (scales[shown] * Y)
            np.testing.assert_allclose(tip, p + scale * f, atol=1e-9)
            np.testing.assert_allclose(scales[shown][[0, 2]], 1.0)
            assert np.all(scales[hidden] <= 1e-6) and np.all(scales["dot"] == 1.0)
            checked += 1
    assert checked >= 10
    T = transforms(cmds)
    placed = T["/meshcat/t_rc/obstacles/1_box"]
    np.testing.assert_allclose(placed, scene.obstacles[1].placement, atol=1e-12)
    assert objects(cmds)["/meshcat/t_rc/obstacles/1_box"]["geometries"][0]["type"] == \
        "BoxGeometry"


def test_simulate_discretized_against_a_wall_then_view_its_contacts(tmp_path, capsys):
    """``pcc-pin simulate --plant discretized --scene`` keeps the links' contacts beside the
    log, ``pcc-pin plot`` draws them and ``pcc-pin view --html`` replays them: the arrows'
    points lie ``delta`` inside the wall (the capsules' surface points), and push out of it
    within the friction cone."""
    from pcc_pin.cli import main

    (tmp_path / "wall.toml").write_text('[[obstacles]]\nkind = "plane"\n'
                                        'point = [-0.013, 0, 0]\nnormal = [1, 0, 0]\n')
    run = tmp_path / "run.npz"
    assert main(["simulate", "--preset", "katzschmann2019", "--plant", "discretized",
                 "--duration", "0.3", "--scene", str(tmp_path / "wall.toml"), "-o",
                 str(run)]) == 0
    rec = ContactRecord.load(tmp_path / "run.contacts.npz")
    assert len(rec["ticks"]) == 300 and rec["normal_force"].max() > 0.1
    assert str(rec["obstacle_kind"][0]) == "plane" and float(rec["friction"]) == 0.5
    np.testing.assert_allclose(rec["point"][:, 0], -0.013 - rec["penetration"], atol=1e-12)
    assert main(["plot", str(run), "-o", str(tmp_path / "p")]) == 0
    assert (tmp_path / "p" / "contacts.png").stat().st_size > 1000
    page = tmp_path / "run.html"
    assert main(["view", str(run), "--html", str(page)]) == 0
    cmds = scene_commands(page.read_text())
    anim = [c for c in cmds if c["type"] == "set_animation"][-1]["animations"]
    poses = [{tr["name"]: tr["keys"] for tr in a["clip"]["tracks"]} for a in anim
             if a["path"].rsplit("/", 1)[-1].startswith("c") and "/contacts/" in a["path"]]
    shown = 0
    for tracks in poses:
        for key in tracks[".position"]:
            x = key["value"][0]
            R = quat_matrix(*tracks[".quaternion"][key["time"]]["value"])
            if abs(x + 0.013) < 2e-3:  # a slot shown here (or held at its last point)
                shown += 1
                assert (R @ Y)[0] >= np.cos(np.arctan(0.5)) - 1e-9  # out of the wall, in the cone
    assert shown > 0
    wall = transforms(cmds)["/meshcat/soft_arm/obstacles/0_plane"]
    np.testing.assert_allclose(wall[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)
