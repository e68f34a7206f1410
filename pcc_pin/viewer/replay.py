"""Replay of a closed-loop log as a meshcat animation (play / pause / scrub in the page).

meshcat animates node *transforms* (and properties), never vertex positions, so a tube that
bends cannot be one mesh. Chosen trick: every segment is drawn as ``K`` short rigid pieces
(default 12), each a capsule (cylinder with hemispherical ends) of length ``L/K`` whose
transform is exact from the kinematics: piece ``j`` sits at the midpoint of the chord between
the backbone points at fractions ``j/K`` and ``(j+1)/K``, oriented by the sub-arc frame at
``(j + 1/2)/K`` (whose tangent is parallel to that chord, by symmetry of a circular arc). The
spheres at the joints fill the wedge gaps on the outside of a bend, so the chain reads as one
smooth tube; the centreline of a piece is off the arc by at most ``L theta / (8 K^2)``
(0.3 mm for L = 0.11 m, theta = pi, K = 12).

Why not one mesh per keyframe with its ``visible`` flag toggled: each keyframe then costs a
whole mesh (tens of kB), so a 60 s log would need a few keyframes per second to stay under
~20 MB, and visibility cannot be interpolated, so the motion would jump. A piece costs ~95
bytes per keyframe (position + quaternion; ~127 once base64-inlined) and three.js
interpolates between keyframes (lerp / slerp), so the keyframe rate can be lowered to fit the
size budget (``max_html_mb``, default 15: a 60 s log of the 3-segment arm gets ~1360
keyframes, ~23 per second) and playback stays smooth. The desired shape is drawn the same
way with open, translucent cylinders (no caps, so overlaps do not darken the ghost).

The augmented robot's joints and point masses are animated too; its links (whose lengths
change) are hidden during a replay. With a contact record (``contacts``), its obstacles are
drawn and its contacts animated (:mod:`.contact_replay`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from meshcat.animation import Animation, AnimationClip, AnimationTrack

from ..errors import InputError
from ..sim.contact_log import recorded_obstacles
from . import scene
from .logs import ReplayLog, as_replay_log
from .tube import capsule_mesh, cylinder_mesh, stripe_mesh

if TYPE_CHECKING:
    from .arm_viewer import ArmViewer

# Encoded size of one keyframe in a track, from msgpack: {"time": int, "value": [f64 x 3 or 4]}.
_POSITION_KEY_BYTES = 43
_QUATERNION_KEY_BYTES = 52
_BASE64 = 4.0 / 3.0


def quaternions_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) in three.js order ``(x, y, z, w)`` of rotations ``R`` (N, 3, 3).

    Shepperd's method (largest of the four candidates, so no cancellation); consecutive
    quaternions are sign-aligned so interpolation never takes the long way round.
    """
    R = np.asarray(R, dtype=float)
    tr = np.trace(R, axis1=1, axis2=2)
    d = np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    k = np.argmax(d, axis=1)
    q = np.empty((len(R), 4))
    for case in range(4):
        m = k == case
        if not np.any(m):
            continue
        r = R[m]
        if case == 0:
            s = 2.0 * np.sqrt(1.0 + tr[m])
            q[m] = np.stack(
                [
                    (r[:, 2, 1] - r[:, 1, 2]) / s,
                    (r[:, 0, 2] - r[:, 2, 0]) / s,
                    (r[:, 1, 0] - r[:, 0, 1]) / s,
                    0.25 * s,
                ],
                1,
            )
        elif case == 1:
            s = 2.0 * np.sqrt(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2])
            q[m] = np.stack(
                [
                    0.25 * s,
                    (r[:, 0, 1] + r[:, 1, 0]) / s,
                    (r[:, 0, 2] + r[:, 2, 0]) / s,
                    (r[:, 2, 1] - r[:, 1, 2]) / s,
                ],
                1,
            )
        elif case == 2:
            s = 2.0 * np.sqrt(1.0 - r[:, 0, 0] + r[:, 1, 1] - r[:, 2, 2])
            q[m] = np.stack(
                [
                    (r[:, 0, 1] + r[:, 1, 0]) / s,
                    0.25 * s,
                    (r[:, 1, 2] + r[:, 2, 1]) / s,
                    (r[:, 0, 2] - r[:, 2, 0]) / s,
                ],
                1,
            )
        else:
            s = 2.0 * np.sqrt(1.0 - r[:, 0, 0] - r[:, 1, 1] + r[:, 2, 2])
            q[m] = np.stack(
                [
                    (r[:, 0, 2] + r[:, 2, 0]) / s,
                    (r[:, 1, 2] + r[:, 2, 1]) / s,
                    0.25 * s,
                    (r[:, 1, 0] - r[:, 0, 1]) / s,
                ],
                1,
            )
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for i in range(1, len(q)):
        if np.dot(q[i], q[i - 1]) < 0:
            q[i] = -q[i]
    return q


def keyframe_indices(t: np.ndarray, fps: float, max_keyframes: int) -> np.ndarray:
    """Log sample indices nearest to evenly spaced keyframe times, at most ``fps`` per second
    and at most ``max_keyframes`` (>= 2) of them; one index if the log spans no time."""
    duration = float(t[-1] - t[0])
    if len(t) == 1 or duration <= 0.0:
        return np.array([0])
    count = int(min(len(t), math.floor(duration * fps) + 1, max(2, max_keyframes)))
    count = max(count, 2)
    times = t[0] + duration * np.arange(count) / (count - 1)
    idx = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    idx -= (times - t[idx - 1]) < (t[idx] - times)
    return idx


def _piece_transforms(viewer: ArmViewer, q: np.ndarray, pieces: int) -> list[np.ndarray]:
    """Per segment, the (K, 4, 4) transforms of its pieces (chord midpoints, mid-arc frames)."""
    fractions = np.arange(2 * pieces + 1) / (2 * pieces)
    out = []
    for F in viewer.segment_stations(q, fractions):
        T = F[1::2].copy()
        T[:, :3, 3] = 0.5 * (F[0:-1:2, :3, 3] + F[2::2, :3, 3])
        out.append(T)
    return out


def _clip(frames: list[int], fps: float, T: np.ndarray, rotate: bool = True) -> AnimationClip:
    """Animation clip of transforms ``T`` (N, 4, 4) at integer keyframes ``frames``."""
    tracks = {"position": AnimationTrack("position", "vector3", frames, T[:, :3, 3].tolist())}
    if rotate:
        tracks["quaternion"] = AnimationTrack(
            "quaternion", "quaternion", frames, quaternions_xyzw(T[:, :3, :3]).tolist()
        )
    return AnimationClip(tracks=tracks, fps=fps)


def _send_pieces(viewer: ArmViewer, node: str, ghost: bool, pieces: int) -> None:
    """One rigid piece object per (segment, piece) under ``replay/<node>``."""
    for i in range(viewer.n_segments):
        r, length = float(viewer.radii[i]), float(viewer.arm.lengths[i]) / pieces
        if ghost:
            mesh = cylinder_mesh(length, r, 16)
            mat = scene.material(viewer.colors[i], 0.3, flat=viewer.flat, depth_write=False)
        else:
            mesh = capsule_mesh(length, r, 16, 4)
            mat = scene.material(
                viewer.colors[i],
                viewer.tube_opacity,
                flat=viewer.flat,
                depth_write=viewer.tube_opacity == 1.0,
            )
        stripes = None
        if viewer.chamber_stripes and not ghost:
            ends = np.array([np.eye(4), np.eye(4)])
            ends[0, 2, 3], ends[1, 2, 3] = -0.5 * length, 0.5 * length
            stripes = scene.NormalMeshGeometry(stripe_mesh(ends, r))
        for j in range(pieces):
            piece = viewer.root[f"replay/{node}/seg{i + 1}/p{j}"]
            piece["tube"].set_object(scene.NormalMeshGeometry(mesh), mat)
            if stripes is not None:
                piece["stripes"].set_object(stripes, scene.material(scene.DARK, flat=True))


def build_replay(
    viewer: ArmViewer,
    log: object,
    *,
    fps: float = 30.0,
    speed: float = 1.0,
    pieces_per_segment: int = 12,
    max_html_mb: float = 15.0,
    loop: bool = False,
    show_desired: bool = True,
    contacts: dict[str, np.ndarray] | None = None,
) -> ReplayLog:
    """Draw ``log`` into ``viewer`` as an animation (see the module docstring); return the log.

    ``contacts``: a contact record (``ContactRecord.load``) of the same run, whose obstacles
    and contacts are drawn, its largest force as long as the shortest segment."""
    from . import contact_replay as cr  # local: it imports this module
    from .obstacles import draw_scene

    for name, value in (("fps", fps), ("speed", speed), ("max_html_mb", max_html_mb)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a finite number > 0, got {value!r}")
    if int(pieces_per_segment) < 1:
        raise InputError(f"pieces_per_segment must be >= 1, got {pieces_per_segment}")
    K = int(pieces_per_segment)
    rl = as_replay_log(log, viewer.arm)
    n = viewer.n_segments

    viewer.display(rl.q[0])  # static objects (triads, joints), first pose for the static nodes
    viewer.display_target(rl.tip_des[0])
    for node in ("arm/tube", "arm/stripes", "arm/augmented/links", "trail"):
        viewer.root[node].set_property("visible", False)
    viewer.root["replay"].delete()
    _send_pieces(viewer, "actual", ghost=False, pieces=K)
    if show_desired:
        _send_pieces(viewer, "desired", ghost=True, pieces=K)
    step = max(1, len(rl.t) // 5000)
    viewer.root["replay/tip_path"].set_object(scene.polyline(rl.tip[::step], scene.DARK))
    viewer.root["replay/tip_des_path"].set_object(
        scene.polyline(rl.tip_des[::step], scene.TARGET_COLOR)
    )
    slots: list[tuple[int, int, float]] = []
    if contacts is not None:
        draw_scene(viewer.root, recorded_obstacles(contacts), flat=viewer.flat)
        slots = cr.send_slots(viewer.root, contacts, 0.4 * float(np.min(viewer.radii)))

    # Keyframe budget: the page is the static scene (measured: bundle, meshes, anything else
    # in this visualizer) plus a fixed number of bytes per animated object and keyframe.
    static_bytes = len(viewer.vis.static_html())
    moving = n * K * (2 if show_desired else 1) + (n + 1 if viewer.show_frames else 0)
    moving += (viewer.arm.model.njoints - 1) if viewer.show_augmented else 0
    still = 1 + (len(viewer.mass_bodies()) if viewer.show_augmented else 0)  # position only
    per_key = _BASE64 * (
        moving * (_POSITION_KEY_BYTES + _QUATERNION_KEY_BYTES) + still * _POSITION_KEY_BYTES
        + len(slots) * cr.SLOT_KEY_BYTES
    )
    budget = max_html_mb * 1e6 - static_bytes
    if budget < 2 * per_key:
        raise InputError(
            f"max_html_mb = {max_html_mb} leaves no room for an animation: the static scene "
            f"alone is {static_bytes / 1e6:.1f} MB"
        )
    idx = keyframe_indices(rl.t, float(fps), int(budget // per_key))
    duration = float(rl.t[idx[-1]] - rl.t[idx[0]])
    clip_fps = (len(idx) - 1) / duration * speed if len(idx) > 1 else 1.0

    tracks: dict[str, list[np.ndarray]] = {}

    def add(path: str, T: np.ndarray) -> None:
        tracks.setdefault(path, []).append(T)

    names = viewer.arm.model.names if viewer.show_augmented else []
    for k in idx:
        q = rl.q[k]
        for i, Ts in enumerate(_piece_transforms(viewer, q, K)):
            for j, T in enumerate(Ts):
                add(f"replay/actual/seg{i + 1}/p{j}", T)
        if show_desired:
            for i, Ts in enumerate(_piece_transforms(viewer, rl.q_des[k], K)):
                for j, T in enumerate(Ts):
                    add(f"replay/desired/seg{i + 1}/p{j}", T)
        if viewer.show_frames:
            for s, T in enumerate(viewer.arm.frames(q)):
                add(f"arm/frames/S{s}", np.asarray(T, dtype=float))
        if viewer.show_augmented:
            oMi = viewer.augmented_placements(q)
            for jid, T in enumerate(oMi, start=1):
                add(f"arm/augmented/joints/{names[jid]}", T)
            for m, T in enumerate(viewer.mass_placements(oMi)):
                add(f"arm/augmented/masses/m{m + 1}", T)
        T = np.eye(4)
        T[:3, 3] = rl.tip_des[k]
        add("target", T)

    anim = Animation()
    frames = list(range(len(idx)))
    for path, Ts in tracks.items():
        stack = np.array(Ts)
        node = viewer.root[path]
        node.set_transform(stack[0])  # the page's pose before the clip starts
        rotate = path != "target" and "/masses/" not in path
        anim.clips[node.path] = _clip(frames, clip_fps, stack, rotate)
    if contacts is not None:
        anim.clips.update(cr.contact_clips(viewer.root, contacts, slots, rl.t[idx], frames,
                                           clip_fps, float(np.min(viewer.arm.lengths))))
    viewer.vis.set_animation(anim, play=True, repetitions=math.inf if loop else 1)
    viewer.last_animation_bytes = int(per_key * len(idx))
    viewer.last_keyframes = len(idx)
    return rl
