"""The parameters of twisting segments (``SoftArm(..., twist=True)``), checked.

A twisting segment's end cross-section turns by ``psi`` [rad] about its own axis relative to
its base, spread uniformly along the arc (``docs/model.md``, "Twist"): torsional stiffness
``kt`` [N m/rad] (energy ``kt psi^2 / 2``), damping ``bt`` [N m s/rad], and the polar inertia
``J`` [kg m^2] of its cross-sections about the axis, lumped on ``S_i`` (default
``mu r^2 / 2``: a solid cylinder of the segment's mass ``mu`` and radius ``r``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from ..validation import per_segment

if TYPE_CHECKING:
    from .arm import SoftArm

Values = float | Sequence[float]


def torsion_parameters(twist: bool, n: int, stiffness: Values, damping: Values,
                       polar: Values | None, masses: np.ndarray, radii: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """``(kt, bt, J as given, J)`` per segment (``J`` None without twist).

    Raises:
        ParameterError: a value out of range, or torsion given for an arm without twist.
    """
    kt = per_segment(stiffness, n, "torsional_stiffness [N m/rad]", positive=False)
    bt = per_segment(damping, n, "torsional_damping [N m s/rad]", positive=False)
    given = None if polar is None else per_segment(polar, n, "polar_inertia [kg m^2]",
                                                   positive=True)
    if not twist:
        if kt.any() or bt.any() or given is not None:
            raise ParameterError("torsional_stiffness, torsional_damping and polar_inertia "
                                 "need twist=True")
        return kt, bt, None, None
    return kt, bt, given, 0.5 * masses * radii ** 2 if given is None else given


def torsion_arguments(arm: SoftArm, polar: np.ndarray | None, changes: Mapping[str, object]
                      ) -> dict[str, object]:
    """``arm``'s twist arguments for ``SoftArm.replace(**changes)`` (``polar``: the polar
    inertias as given); ``twist=False`` among the changes drops the torsion too."""
    if changes.get("twist") is False:
        return dict(twist=False, torsional_stiffness=0.0, torsional_damping=0.0,
                    polar_inertia=None)
    return dict(twist=arm.twist, torsional_stiffness=arm.torsional_stiffnesses,
                torsional_damping=arm.torsional_dampings, polar_inertia=polar)
