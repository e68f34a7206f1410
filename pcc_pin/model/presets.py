"""Named arms, loadable by name (``load_arm``) from Python and the CLI."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..errors import InputError
from .arm import SoftArm


def hanging_base() -> np.ndarray:
    """``S_0`` turned by pi about world x: the arm hangs down along -z."""
    c, s = math.cos(math.pi), math.sin(math.pi)
    return np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _katzschmann2019(**kw: object) -> SoftArm:
    """Sec. VII's pneumatic arm: 3 x 0.11 m, 0.15 kg, k = 0.626 N m, beta = 0.029 N m s."""
    return SoftArm(3, 0.11, 0.15, 0.626, 0.029, **kw)  # type: ignore[arg-type]


def _katzschmann2019_sim(**kw: object) -> SoftArm:
    """Sec. VI's simulated arm: 4 segments, 1 m and 1 kg in all, hanging down.

    Its PCC stiffness and damping are identified from the discretized arm; the defaults are
    what six 12 N m/rad joints (and six 3 N m s/rad dampers) in series give: 2 and 0.5.
    """
    kw.setdefault("base", hanging_base())
    return SoftArm(4, 0.25, 0.25, 2.0, 0.5, **kw)  # type: ignore[arg-type]


PRESETS: dict[str, Callable[..., SoftArm]] = {
    "katzschmann2019": _katzschmann2019,
    "katzschmann2019-sim": _katzschmann2019_sim,
}


def load_arm(name: str, **kwargs: object) -> SoftArm:
    """The preset arm ``name`` (keyword arguments go to :class:`SoftArm`, e.g. coordinates).

    Raises:
        InputError: unknown name; the message lists the known ones.
    """
    try:
        factory = PRESETS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(PRESETS))
        raise InputError(f"unknown arm {name!r}; known arms: {known}") from None
    return factory(**kwargs)
