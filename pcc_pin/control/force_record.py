"""What :class:`~pcc_pin.control.interaction.HybridForceControl`'s force loop saw, tick by
tick (its :meth:`~pcc_pin.control.interaction.HybridForceControl.record`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class InteractionRecord:
    """What the force loop saw, one row per tick (arrays, SI units): ``t`` [s], the
    observer's tip ``force`` (T, 3) [N, world], ``contact`` (T,) its flag, ``force_mode`` (T,)
    whether the normal was force-controlled, ``force_des`` (T,) the task's force [N],
    ``force_cmd`` (T,) ``-phi`` [N], ``residual`` (T, nq) [N m]."""

    t: np.ndarray
    force: np.ndarray
    contact: np.ndarray
    force_mode: np.ndarray
    force_des: np.ndarray
    force_cmd: np.ndarray
    residual: np.ndarray

    def save(self, path: str) -> None:
        """Write the arrays to ``path`` (``.npz``)."""
        np.savez_compressed(path, **{k: getattr(self, k) for k in self.__dataclass_fields__})
