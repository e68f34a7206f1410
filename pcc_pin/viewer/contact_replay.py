"""Contacts in a replay: a contact record's points and force arrows as meshcat animation tracks.

meshcat animates transforms, not the number of objects, so every place a contact can be (one
*slot* per obstacle and ball of the arm's surface the record ever shows in contact: its
``(obstacle, segment, fraction)``) gets the objects of :func:`~.obstacles.draw_arrow` once,
under ``replay/contacts/c{k}``, and four tracks: the node's position and quaternion (the
contact point ``p`` and ``R``, taking ``y`` to ``f / |f|``, :func:`~.obstacles.arrow_frames`),
the scale of its ``stick`` or ``slide`` child (``(1, scale |f|, 1)``, the other
:data:`~.obstacles.HIDDEN`) and of its ``dot`` (1, or hidden). A slot absent at a keyframe
keeps the pose it had last (or takes its first) and shrinks, so the viewer's interpolation
grows and shrinks arrows in place rather than flying them across the scene.

A keyframe at the log's time ``t`` shows the record's contacts at its tick nearest ``t``,
none if that tick is more than half a tick spacing away (the log's first instant, before the
plant's first step). ``scale`` [m/N]: the largest force in the record drawn ``arrow`` [m] long.
"""

from __future__ import annotations

import numpy as np
from meshcat.animation import AnimationClip, AnimationTrack

from ..sim.contact_log import sticking
from .obstacles import HIDDEN, arrow_frames, draw_arrow
from .replay import _clip as pose_clip

#: Encoded bytes of one slot's four tracks per keyframe (position, quaternion, 3 scales).
SLOT_KEY_BYTES = 43 + 52 + 3 * 43


def slot_keys(record: dict[str, np.ndarray]) -> list[tuple[int, int, float]]:
    """The record's slots (module docstring), sorted."""
    keys = zip(record["obstacle"].tolist(), record["segment"].tolist(),
               record["fraction"].tolist())
    return sorted(set(keys))


def rows_at(record: dict[str, np.ndarray], times: np.ndarray) -> list[np.ndarray]:
    """Per time in ``times`` [s], the record's rows shown there (module docstring)."""
    ticks = np.asarray(record["ticks"], dtype=float)
    if not len(ticks):
        return [np.zeros(0, int) for _ in times]
    half = 0.5 * (float(np.median(np.diff(ticks))) if len(ticks) > 1 else np.inf)
    j = np.clip(np.searchsorted(ticks, times), 0, len(ticks) - 1)
    before = np.maximum(j - 1, 0)
    j = np.where(np.abs(ticks[before] - times) <= np.abs(ticks[j] - times), before, j)
    out = []
    for tk, near in zip(ticks[j], np.abs(ticks[j] - times) <= half):
        out.append(np.flatnonzero(record["time"] == tk) if near else np.zeros(0, int))
    return out


def send_slots(viewer_root: object, record: dict[str, np.ndarray], dot: float
               ) -> list[tuple[int, int, float]]:
    """Send the objects of the record's slots under ``viewer_root["replay/contacts"]``
    (dots of radius ``dot`` [m]); return their keys (:func:`slot_keys`)."""
    keys = slot_keys(record)
    for k in range(len(keys)):
        draw_arrow(viewer_root["replay/contacts"][f"c{k}"], dot)  # type: ignore[index]
    return keys


def contact_clips(viewer_root: object, record: dict[str, np.ndarray],
                  keys: list[tuple[int, int, float]], times: np.ndarray, frames: list[int],
                  fps: float, arrow: float) -> dict[object, AnimationClip]:
    """The clips of the slots ``keys`` (:func:`send_slots`) at the keyframes ``frames`` (the
    log's ``times`` [s]) by node path, their nodes set to the first keyframe's pose."""
    slot = {k: i for i, k in enumerate(keys)}
    S, F = len(keys), len(times)
    force = record["normal_force"][:, None] * record["normal"] + record["friction_force"]
    big = float(np.linalg.norm(force, axis=1).max(initial=0.0))
    scale = arrow / big if big > 0 else 0.0
    mu = record.get("friction")
    stuck = np.zeros(len(force), bool) if mu is None else sticking(
        record["friction_force"], record["normal_force"], float(mu))
    group = np.tile(np.eye(4), (S, F, 1, 1))
    stretch = np.full((S, F, 2, 3), HIDDEN)  # [stick, slide] scales
    dots = np.full((S, F, 3), HIDDEN)
    present = np.zeros((S, F), bool)
    for f_i, rows in enumerate(rows_at(record, times)):
        for r, (T, D) in zip(rows, arrow_frames(record["point"][rows], force[rows], scale)):
            k = slot[(int(record["obstacle"][r]), int(record["segment"][r]),
                      float(record["fraction"][r]))]
            group[k, f_i], present[k, f_i] = T, True
            stretch[k, f_i, 0 if stuck[r] else 1] = np.diag(D)[:3]
            dots[k, f_i] = 1.0
    clips = {}
    root = viewer_root["replay/contacts"]  # type: ignore[index]
    for k in range(S):
        seen = np.flatnonzero(present[k])
        # absent keyframes keep the last pose shown (before the first: the first)
        pose = group[k] if not len(seen) else group[k, seen[np.clip(
            np.searchsorted(seen, np.arange(F), side="right") - 1, 0, None)]]
        node = root[f"c{k}"]
        node.set_transform(pose[0])
        clips[node.path] = pose_clip(frames, fps, pose)
        for c, name in enumerate(("stick", "slide")):
            node[name].set_transform(np.diag([*stretch[k, 0, c], 1.0]))
            clips[node[name].path] = _clip({"scale": ("vector3", stretch[k, :, c])},
                                                   frames, fps)
        node["dot"].set_transform(np.diag([*dots[k, 0], 1.0]))
        clips[node["dot"].path] = _clip({"scale": ("vector3", dots[k])}, frames, fps)
    return clips


def _clip(tracks: dict[str, tuple[str, np.ndarray]], frames: list[int], fps: float
          ) -> AnimationClip:
    return AnimationClip(tracks={name: AnimationTrack(name, kind, frames, np.asarray(v).tolist())
                                 for name, (kind, v) in tracks.items()}, fps=fps)
