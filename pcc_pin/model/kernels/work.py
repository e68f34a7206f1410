"""The plant's work array (``PCCPlant``'s step, :mod:`.plant`): its layout, and the views the
kernels take of it."""

from __future__ import annotations

import math

import numpy as np

from .common import inline, jit, offsets
from .dynamics import stiffness_diagonal
from .entries import forward_work
from .views import unowned

#: RA34PW2's stages, the most of any method of :mod:`.plant`: the buffer's room for ``z_i``.
_STAGES = 4
#: Offset of the stage's point ``Y`` in the plant's buffer (:func:`buffer_size`) of ``m``
#: coordinates: ``PLANT_Y * m * m``.
PLANT_Y = 3


def buffer_size(m: int) -> int:
    """Length of the plant's step buffer for ``m`` coordinates (``mm = m^2``): ``[LU of S | M
    | Q | Y (the stage's point: q, v) | z_1 .. z_4 (q, v each) | dID/dq | dID/dqd | D |
    k_min]`` (``D`` the damping at the step's start, ``k_min`` of :func:`plant_work`)."""
    return _buffer_size(m)


@jit
def _buffer_size(m):
    return _derivatives(m) + 3 * m * m + 1


#: The parts of a plant's work array, in order (:func:`plant_work`): the work arrays of the
#: step's start (at ``(q, v, 0)``) and of its stages' points, the arm's parameters ``P``, the
#: step's buffer (:func:`buffer_size`), the state ``q``, ``v`` and moments ``tau`` of the step,
#: the LU's pivots (as floats), ``m`` zeros, the kernels' scratch.
START, POINT, PARAMS, BUFFER, STATE_Q, STATE_V, TAU, PIVOTS, ZERO, SCRATCH = range(10)
#: Where the parts start: the array's first ``HEADER`` entries hold the offsets of the parts
#: and of the array's end.
HEADER = SCRATCH + 2


def work_offsets(chart: int, n: int, d: int) -> list[int]:
    """Offsets of the parts of a plant's work array (:func:`plant_work`) for an ``n``-segment
    arm of ``d`` coordinates per segment (``m = d n``), and its length (the last)."""
    m = d * n
    size_w = offsets(chart, n)[5]
    sizes = [size_w, size_w, 6 * n + m + 2, buffer_size(m), m, m, m, m, m,
             forward_work(chart, n, d) + m * (m + 3) + 8 * m + 2 * m * m]
    out = [HEADER]
    for k in sizes:
        out.append(out[-1] + k)
    return out


def carry_size(m: int) -> int:
    """Length of a plant's carry for ``m`` coordinates: ``[tau (m) | dID/dq | dID/dqd (m^2
    each, row-major)]``, what a step hands on to the next (the moments of its period, the
    inertial derivatives a later step may reuse). The rest of the work array
    (:func:`plant_work`) is written within each step before it is read, so the plants of one
    engine share one (``PlantStepper``): the arms of a vector environment then keep ~0.6 kB
    each instead of ~10.5 kB in the caches (``scripts/bench_envs.py``)."""
    return m + 2 * m * m


@inline
def part(PW, k):
    """Part ``k`` of a plant's work array (:data:`START`, ...), a view holding no reference
    (:func:`~.views.unowned`: ``PW`` is the entry point's argument; no part is returned)."""
    return unowned(PW[int(PW[k]): int(PW[k + 1])])


def plant_work(chart: int, W: np.ndarray, P: np.ndarray, n: int, d: int) -> np.ndarray:
    """A plant's work array, all a step's kernels take but the Pinocchio results (one
    argument: each array argument costs ~0.06 us at the call): ``[offsets | W (the step's
    start) | W1 (the stages' points) | P | buffer | q | v | tau | pivots | zero | scratch]``
    (:data:`START`, ...), the two work arrays copies of the arm's template ``W``, ``P`` its
    parameters (both fixed per arm); the buffer's last entry ``k_min``, the smallest positive
    diagonal entry of ``K`` (inf if none; of ``plant.velocity_error``), set once here; the
    kernels write the rest (``plant.k_plant_start``: ``W``, ``q``, ``v``, and ``tau`` and
    the derivatives from the plant's carry, :func:`carry_size`; ``zero`` stays zero; the
    scratch, written and read within a call, spares the kernels' allocations, ~0.05 us
    each)."""
    o = work_offsets(chart, n, d)
    PW = np.zeros(o[-1])
    PW[:HEADER] = o
    PW[o[START]: o[POINT]] = W
    PW[o[POINT]: o[PARAMS]] = W
    PW[o[PARAMS]: o[BUFFER]] = P
    k = stiffness_diagonal(chart, P, d * n)
    PW[o[STATE_Q] - 1] = k[k > 0.0].min() if (k > 0.0).any() else math.inf
    return PW


@inline
def _stage(m, j):
    """Offset of ``z_(j+1)`` (0-based ``j``) in the plant's buffer (:func:`buffer_size`)."""
    return PLANT_Y * m * m + 2 * m * (j + 1)


@inline
def _derivatives(m):
    """Offset of ``dID/dq`` in the plant's buffer (:func:`buffer_size`; then ``dID/dqd`` and
    ``D``, ``m^2`` each, and ``k_min``)."""
    return _stage(m, _STAGES)
