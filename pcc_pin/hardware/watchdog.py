"""The hardware loop's watchdog: the conditions that stop the loop, and venting that never
raises."""

from __future__ import annotations

import numpy as np

from .valves import ValveBackend

__all__ = ["Trip", "finite", "first_line", "vent_quietly"]


class Trip(Exception):
    """A watchdog condition: the loop stops, vents, and reports the message."""


def first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def vent_quietly(backend: ValveBackend) -> str | None:
    """Vent; return None, or why it failed (never raises)."""
    try:
        backend.vent()
        return None
    except Exception as exc:  # noqa: BLE001 - reported in the stop message
        return f"{type(exc).__name__}: {first_line(exc)}"


def finite(*arrays: np.ndarray) -> bool:
    return all(bool(np.all(np.isfinite(a))) for a in arrays)
