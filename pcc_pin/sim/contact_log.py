"""A record of a plant's contacts over time: :class:`ContactRecord` (saved as ``.npz``).

Rows are contacts, each with the time [s] of the state it was found at: the contact point
[m], the unit normal, the normal force [N], the friction force [N] (world axes), the
penetration [m], the obstacle's index and where on the arm (segment, fraction).
``pcc_pin.plots.contact_forces`` draws one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from .contact import Contacts

FIELDS = ("time", "point", "normal", "normal_force", "friction_force", "penetration",
          "obstacle", "segment", "fraction")


class ContactRecord:
    """Contacts appended state by state (:meth:`add`), as flat arrays (:meth:`arrays`)."""

    def __init__(self) -> None:
        self._rows: list[tuple[float, Contacts]] = []
        self.times: list[float] = []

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

    def save(self, path: str | Path) -> Path:
        """Write :meth:`arrays` to ``path`` (``.npz``)."""
        p = Path(path)
        np.savez_compressed(p, **self.arrays())
        return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")

    @staticmethod
    def beside(log: str | Path) -> Path:
        """Where the contact record of the log ``log`` is kept: ``run.npz`` (closed loop) or
        ``run.log`` (hardware, a dry run) -> ``run.contacts.npz``."""
        p = Path(log)
        return p.with_name(p.with_suffix("").name + ".contacts.npz")

    @staticmethod
    def load(path: str | Path) -> dict[str, np.ndarray]:
        """The arrays saved by :meth:`save`."""
        try:
            with np.load(Path(path)) as z:
                return {k: z[k] for k in (*FIELDS, "ticks")}
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"{str(path)!r} is not a contact record: {exc}") from None
