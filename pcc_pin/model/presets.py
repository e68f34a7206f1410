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


#: The named bases: ``S_0`` of an arm standing up (the world frame) or hanging down.
BASES: dict[str, Callable[[], np.ndarray]] = {"upright": lambda: np.eye(4),
                                              "hanging": hanging_base}
#: What :func:`base_frame` takes, for messages and help texts.
BASE_SPELLING = ("'upright', 'hanging' or a 4x4 homogeneous transform (4 rows of 4, or 16 "
                 "numbers row by row)")


def base_frame(value: object, name: str = "base") -> np.ndarray:
    """``S_0`` [4x4, m] from one spelling shared by the CLI (``--base``) and TOML
    (``arm.base``): ``"upright"`` (the world frame: the arm stands along +z), ``"hanging"``
    (:func:`hanging_base`: along -z), or a homogeneous transform given as 4 rows of 4 or as
    16 numbers row by row (its rotation proper, its last row ``[0, 0, 0, 1]``).

    Raises:
        InputError: naming ``name`` and :data:`BASE_SPELLING`.
    """
    from ..validation import as_transform

    if isinstance(value, str):
        if value in BASES:
            return BASES[value]()
        raise InputError(f"{name}: expected {BASE_SPELLING}, got {value!r}")
    try:
        flat = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected {BASE_SPELLING}, got {value!r}") from None
    if flat.shape not in ((16,), (4, 4)):
        raise InputError(f"{name}: expected {BASE_SPELLING}, got shape {flat.shape}")
    return as_transform(flat.reshape(4, 4), name)


def _preset(n_segments: int, kw: dict[str, object], **defaults: object) -> SoftArm:
    """A ``n_segments`` arm of ``defaults`` (length, mass, ...) overridden by ``kw``."""
    if "n_segments" in kw:
        raise InputError(f"n_segments: not allowed with a preset (it has {n_segments} "
                         "segments); build a SoftArm for another count")
    return SoftArm(n_segments, **{**defaults, **kw})  # type: ignore[arg-type]


def _katzschmann2019(**kw: object) -> SoftArm:
    """Sec. VII's pneumatic arm: 3 x 0.11 m, 0.15 kg, k = 0.626 N m, beta = 0.029 N m s."""
    return _preset(3, kw, length=0.11, mass=0.15, stiffness=0.626, damping=0.029)


def _katzschmann2019_sim(**kw: object) -> SoftArm:
    """Sec. VI's simulated arm: 4 segments, 1 m and 1 kg in all, hanging down.

    Its PCC stiffness and damping are identified from the discretized arm; the defaults are
    what six 12 N m/rad joints (and six 3 N m s/rad dampers) in series give: 2 and 0.5.
    """
    return _preset(4, kw, length=0.25, mass=0.25, stiffness=2.0, damping=0.5,
                   base=hanging_base())


PRESETS: dict[str, Callable[..., SoftArm]] = {
    "katzschmann2019": _katzschmann2019,
    "katzschmann2019-sim": _katzschmann2019_sim,
}


def load_arm(name: str, **kwargs: object) -> SoftArm:
    """The preset arm ``name``; keyword arguments go to :class:`SoftArm` and override the
    preset's values (``length``, ``mass``, ``stiffness``, ``damping``, ``base``, ...), e.g.
    ``load_arm("katzschmann2019-sim", length=0.2, coordinates="theta_xy")``.

    Raises:
        InputError: unknown name (the message lists the known ones), or ``n_segments`` given
            (the preset fixes it).
    """
    try:
        factory = PRESETS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(PRESETS))
        raise InputError(f"unknown arm {name!r}; known arms: {known}") from None
    return factory(**kwargs)
