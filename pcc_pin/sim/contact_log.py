"""A record of a plant's contacts over time: :class:`ContactRecord` (saved as ``.npz``).

Rows are contacts, each with the time [s] of the state it was found at: the contact point
[m], the unit normal, the normal force [N], the friction force [N] (world axes), the
penetration [m], the obstacle's index and where on the arm (segment, fraction).
``pcc_pin.plots.contact_forces`` draws one, the viewer's replay its arrows.

A saved record may also hold the scene (``obstacle_kind``, ``obstacle_size`` (k, 3), NaN
past a kind's dimensions, ``obstacle_placement`` (k, 4, 4), ``obstacle_name``,
``obstacle_source``; :func:`recorded_obstacles` reads them back) and the contact model's
``friction`` ``mu`` and ``stiction_speed``, with which :func:`sticking` tells stick from
slip.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .contact import ContactModel, Contacts
from .scene import Scene

FIELDS = ("time", "point", "normal", "normal_force", "friction_force", "penetration",
          "obstacle", "segment", "fraction")
#: what :meth:`ContactRecord.save` adds with a scene / a model
SCENE_FIELDS = ("obstacle_kind", "obstacle_size", "obstacle_placement", "obstacle_name",
                "obstacle_source")
MODEL_FIELDS = ("friction", "stiction_speed")

#: A contact sticks while its friction is below ``(1 - STICK_MARGIN) mu F_n``: on the law's
#: slide branch ``|f_t| = mu F_n`` to round-off, on its stick branch ``mu(s) = mu (1 - (1 -
#: s)^2)``, so this counts creep above ``(1 - 1e-3) v_s`` as slip.
STICK_MARGIN = 1e-6


class ContactRecord:
    """Contacts appended state by state (:meth:`add`), as flat arrays (:meth:`arrays`).

    Args:
        scene, model: what :meth:`save` writes by default (a plant's record: its contact's
            scene and model).
    """

    def __init__(self, scene: Scene | None = None, model: ContactModel | None = None) -> None:
        self._rows: list[tuple[float, Contacts]] = []
        self.times: list[float] = []
        self.scene, self.model = scene, model

    @classmethod
    def of(cls, contact: object) -> ContactRecord:
        """The record of a plant whose contact (its ``scene`` and ``model``) is ``contact``
        (None: none)."""
        return cls(getattr(contact, "scene", None), getattr(contact, "model", None))

    def add(self, t: float, contacts: Contacts | None) -> None:
        """Record the contacts at time ``t`` [s] (none is a state without contact)."""
        self.times.append(float(t))
        if contacts is not None and len(contacts):
            self._rows.append((float(t), contacts))

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows as arrays (``FIELDS``), and ``ticks``: every recorded time."""
        out: dict[str, list[np.ndarray]] = {k: [] for k in FIELDS}
        for t, c in self._rows:
            out["time"].append(np.full(len(c), t))
            for k in FIELDS[1:]:
                out[k].append(np.asarray(getattr(c, k)))
        shapes = {"point": (0, 3), "normal": (0, 3), "friction_force": (0, 3)}
        res = {k: (np.concatenate(v) if v else np.zeros(shapes.get(k, (0,))))
               for k, v in out.items()}
        res["ticks"] = np.asarray(self.times)
        return res

    def save(self, path: str | Path, *, scene: Scene | None = None,
             model: ContactModel | None = None) -> Path:
        """Write :meth:`arrays` to ``path`` (``.npz``), with the ``scene``'s obstacles and the
        ``model``'s friction if given (default: the record's own; module docstring)."""
        p = Path(path)
        scene = self.scene if scene is None else scene
        model = self.model if model is None else model
        extra: dict[str, np.ndarray] = {}
        if scene is not None:
            obs = scene.obstacles
            size = np.full((len(obs), 3), np.nan)
            for k, o in enumerate(obs):
                size[k, :len(o.size)] = o.size
            extra = {"obstacle_kind": np.array([o.kind for o in obs], dtype=str),
                     "obstacle_size": size,
                     "obstacle_placement": np.array([o.placement for o in obs]).reshape(-1, 4, 4),
                     "obstacle_name": np.array([o.name for o in obs], dtype=str),
                     "obstacle_source": np.array([o.source or "" for o in obs], dtype=str)}
        if model is not None:
            extra["friction"] = np.array(model.friction)
            extra["stiction_speed"] = np.array(model.stiction_speed)
        np.savez_compressed(p, **self.arrays(), **extra)
        return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")

    @staticmethod
    def beside(log: str | Path) -> Path:
        """Where the contact record of the log ``log`` is kept: ``run.npz`` (closed loop) or
        ``run.log`` (hardware, a dry run) -> ``run.contacts.npz``."""
        p = Path(log)
        return p.with_name(p.with_suffix("").name + ".contacts.npz")

    @staticmethod
    def find(log: str | Path) -> Path | None:
        """The contact record ``log`` itself (a ``*.contacts.npz``) or the one kept beside the
        log ``log`` (:meth:`beside`); None if there is neither."""
        p = Path(log)
        if not p.name.endswith(".contacts.npz"):
            p = ContactRecord.beside(p)
            if not p.is_file():
                return None
        return p

    @staticmethod
    def load(path: str | Path) -> dict[str, np.ndarray]:
        """The arrays saved by :meth:`save` (the scene's and the model's if it kept them)."""
        try:
            with np.load(Path(path), allow_pickle=False) as z:
                out = {k: z[k] for k in (*FIELDS, "ticks")}
                out.update({k: z[k] for k in (*SCENE_FIELDS, *MODEL_FIELDS) if k in z.files})
                return out
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"{str(path)!r} is not a contact record: {exc}") from None


@dataclass(frozen=True)
class RecordedObstacle:
    """An obstacle as a record keeps it: what the viewer draws of an
    :class:`~.scene.Obstacle` (``kind``, ``size``, ``placement``, ``name``, ``source``)."""

    kind: str
    size: tuple[float, ...]
    placement: np.ndarray
    name: str
    source: str | None


def recorded_obstacles(record: dict[str, np.ndarray]) -> list[RecordedObstacle]:
    """The obstacles a record saved with its scene holds (none if it has no scene)."""
    if "obstacle_kind" not in record:
        return []
    out = []
    for k, kind in enumerate(record["obstacle_kind"]):
        size = record["obstacle_size"][k]
        out.append(RecordedObstacle(str(kind), tuple(float(x) for x in size[np.isfinite(size)]),
                                    np.array(record["obstacle_placement"][k]),
                                    str(record["obstacle_name"][k]),
                                    str(record["obstacle_source"][k]) or None))
    return out


def sticking(friction_force: np.ndarray, normal_force: np.ndarray, mu: float) -> np.ndarray:
    """Per contact, whether it sticks under the friction coefficient ``mu``: its friction
    ``f_t`` (k, 3) [N] inside the cone of ``F_n`` (k,) [N] by more than :data:`STICK_MARGIN`
    (a frictionless contact, ``mu = 0``, never sticks)."""
    ft = np.linalg.norm(np.asarray(friction_force).reshape(-1, 3), axis=1)
    return (mu > 0) & (ft < (1.0 - STICK_MARGIN) * mu * np.asarray(normal_force))
