"""External loads on the arm: wrenches at the frames ``S_i`` and the tip payload.

A wrench ``w_i = (f_i, m_i)``, force [N] and moment [N m] with world axes, applied at the
origin of ``S_i`` (``i = 1 .. n``; ``S_0`` is the fixed base) and fixed in the world while the
arm moves (a weight, a pushing tool), enters (16) as the generalised force

    Q(q) = sum_i J_i(q)^T w_i,       J_i = [v; omega] of S_i's origin (6, nq), world axes,

so ``inverse_dynamics(..., tip_force=f) = ID - J^T f`` (``J`` the tip Jacobian ``arm.J``) and
``forward_dynamics(..., tip_force=f)`` solves ``B qdd + C qd + G + K q + D qd = A tau_a + Q``.
``Q`` and ``dQ/dq`` are exact (:mod:`pcc_pin.model.kernels.forces`). A payload [kg] is not a
wrench but a point mass at ``S_n`` (``SoftArm(..., payload=m)``): it has inertia too.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import ParameterError, ShapeError
from ..validation import as_vector

#: A wrench argument: ``{i: (fx, fy, fz, mx, my, mz)}`` for frames ``S_i``, ``i = 1 .. n``.
Wrenches = Mapping[int, object]


def wrench_vector(n_segments: int, tip_force: object = None, wrenches: Wrenches | None = None
                  ) -> np.ndarray | None:
    """The kernels' ``[(f, m) at S_0 | ... | at S_n]`` (6 (n + 1),) of ``tip_force`` (3,) [N]
    at ``S_n`` and ``wrenches`` (module docstring), or None if both are None.

    Raises:
        ShapeError: a force not of 3 numbers, a wrench not of 6, ``wrenches`` not a mapping.
        ParameterError: a frame index outside ``1 .. n``.
    """
    if tip_force is None and wrenches is None:
        return None
    n = n_segments
    out = np.zeros(6 * (n + 1))
    if tip_force is not None:
        out[6 * n: 6 * n + 3] = as_vector(tip_force, 3, "tip_force (world force at S_n [N])")
    if wrenches is None:
        return out
    if not isinstance(wrenches, Mapping):
        raise ShapeError("wrenches must be a mapping {i: (fx, fy, fz, mx, my, mz)} of frames "
                         f"S_i (i = 1 .. {n}) to world wrenches [N, N m], got {wrenches!r}")
    for key, w in wrenches.items():
        if isinstance(key, bool) or not isinstance(key, (int, np.integer)) or not 1 <= key <= n:
            raise ParameterError(f"wrenches: frame index {key!r} is not one of S_1 .. S_{n} "
                                 "(S_0 is the fixed base: a wrench there does no work)")
        out[6 * key: 6 * key + 6] += as_vector(
            w, 6, f"wrenches[{key}] (force [N], moment [N m] at S_{key}, world axes)")
    return out
