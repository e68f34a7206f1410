"""What every kernel module shares: the jit decorators, the charts' sizes, the work array's
offsets and the input checks (``ValueError("<slot><s|f|l>")``, see the package docstring)."""

from __future__ import annotations

import math

import numba as nb

_JIT = dict(cache=True, nogil=True, error_model="numpy")
jit = nb.njit(**_JIT)


def entry(sig: str):  # noqa: ANN201 - a decorator
    """An entry point with an explicit signature (compiled or loaded at import)."""
    return nb.njit(sig, **_JIT)


PHI_THETA, THETA_XY = 0, 1
NS = (8, 26)            # per-segment scalars in W
ROWS = (10, 11)         # velocity rows (Pinocchio nv) per segment
NQX = (10, 14)          # configuration entries (Pinocchio nq) per segment
MASS_ROWS = (5, 7)      # velocity rows of a segment that move its mass point


#: Entries after the RNEA inputs: ``L0`` (n), then :data:`TAIL` scalars: the tip payload
#: [kg], the coordinates per segment ``d`` (2, or 3 with ``delta_L``) and ``n``.
TAIL = 3


@jit
def offsets(chart, n):
    """``(o_s, o_xi, o_v, o_a, o_l, size)`` of the work array of an ``n``-segment arm
    (``o_l``: the rest lengths ``L0``)."""
    o_s = 2 * n + 3
    o_x = o_s + NS[chart] * n
    o_v = o_x + NQX[chart] * n
    o_a = o_v + ROWS[chart] * n
    o_l = o_a + ROWS[chart] * n
    return o_s, o_x, o_v, o_a, o_l, o_l + n + TAIL


@jit
def segments(W):
    """``n``, the number of segments, from the work array."""
    return int(W[W.size - 1])


@jit
def dofs(W):
    """``d``, coordinates per segment (2: bending; 3: bending and ``delta_L``), from ``W``."""
    return int(W[W.size - 2])


@jit
def payload(W):
    """The tip payload [kg] (a point mass at ``S_n``'s origin), from ``W``."""
    return W[W.size - 3]


# ----------------------------------------------------------------------------- input checks
@jit
def _status(x, m):
    """0 if ``x`` has ``m`` finite entries, 2 if the size differs, 1 if NaN/inf."""
    if x.size != m:
        return 2
    acc = 0.0
    for k in range(x.size):
        acc += x[k]
    return 0 if math.isfinite(acc) else 1  # NaN and inf survive a sum


@jit
def _fail(slot, st):
    """Raise the ``ValueError`` of argument ``slot`` with status ``st`` (module doc)."""
    if slot == 0:
        if st == 2:
            raise ValueError("0s")
        if st == 3:  # an elongation with L_i + delta_L_i <= 0
            raise ValueError("0l")
        raise ValueError("0f")
    if slot == 1:
        if st == 2:
            raise ValueError("1s")
        raise ValueError("1f")
    if slot == 2:
        if st == 2:
            raise ValueError("2s")
        raise ValueError("2f")
    if st == 2:
        raise ValueError("3s")
    raise ValueError("3f")


@jit
def _check(x, m, slot):
    st = _status(x, m)
    if st:
        _fail(slot, st)
