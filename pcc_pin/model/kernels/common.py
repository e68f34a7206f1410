"""What every kernel module shares: the jit decorators, the charts' sizes, the work array's
offsets and the input checks (status codes, see the package docstring)."""

from __future__ import annotations

import math

import numba as nb

_JIT = dict(cache=True, nogil=True, error_model="numpy")
jit = nb.njit(**_JIT)
#: A small function inlined into its compiled callers (numba's IR: their reference counts
#: of the arrays passed are then pruned, ~0.01-0.05 us a call on the plant's path).
inline = nb.njit(inline="always", **_JIT)


#: numba's names of the entry points' argument types: a contiguous vector, an integer, a
#: float, a contiguous 3-d array.
_V, _I, _F, _T = "float64[::1]", "int64", "float64", "float64[:, :, ::1]"


def _sig(*args: str) -> str:
    """An entry point's signature from its argument types."""
    return "(" + ", ".join(args) + ")"


def entry(sig: str):  # noqa: ANN201 - a decorator
    """An entry point with an explicit signature (compiled or loaded at import)."""
    return nb.njit(sig, **_JIT)


PHI_THETA, THETA_XY = 0, 1
NS = (8, 26)            # per-segment scalars in W
ROWS = (10, 11)         # velocity rows (Pinocchio nv) per segment
NQX = (10, 14)          # configuration entries (Pinocchio nq) per segment
MASS_ROWS = (5, 7)      # velocity rows of a segment that move its mass point


#: Entries after the RNEA inputs: ``L0`` (n), the polar inertias ``J_i`` (n) of twisting
#: segments' end cross-sections [kg m^2], then :data:`TAIL` scalars: where ``psi`` sits in a
#: segment (-1: no twist), the tip payload [kg], the coordinates per segment ``d`` and ``n``.
TAIL = 4


@jit
def offsets(chart, n):
    """``(o_s, o_xi, o_v, o_a, o_l, size)`` of the work array of an ``n``-segment arm
    (``o_l``: the rest lengths ``L0``)."""
    o_s = 2 * n + 3
    o_x = o_s + NS[chart] * n
    o_v = o_x + NQX[chart] * n
    o_a = o_v + ROWS[chart] * n
    o_l = o_a + ROWS[chart] * n
    return o_s, o_x, o_v, o_a, o_l, o_l + 2 * n + TAIL


@inline
def segments(W):
    """``n``, the number of segments, from the work array."""
    return int(W[W.size - 1])


@inline
def dofs(W):
    """``d``, coordinates per segment (the bending pair, then ``delta_L`` and/or ``psi``),
    from ``W``."""
    return int(W[W.size - 2])


@inline
def twist_slot(W):
    """Where ``psi`` sits in a segment's coordinates (the last of them; -1: no twist)."""
    return int(W[W.size - 4])


@inline
def has_axial(W):
    """Whether the segments carry ``delta_L`` (always right after the bending pair)."""
    return dofs(W) - (1 if twist_slot(W) >= 0 else 0) == 3


@inline
def payload(W):
    """The tip payload [kg] (a point mass at ``S_n``'s origin), from ``W``."""
    return W[W.size - 3]


# ----------------------------------------------------------------------------- input checks
#: What an entry point returns about its inputs: 0, or ``4 slot + kind`` with ``slot`` the
#: argument (0 q, 1 dq, 2 ddq/qdd, 3 tau/u/3-vectors) and ``kind`` one of these (decoded by
#: :func:`pcc_pin.model.engine.status_error`).
SIZE, NONFINITE, LENGTH = 1, 2, 3


@inline
def status(slot, kind):
    """The status code of argument ``slot`` failing with ``kind`` (0 if ``kind`` is 0)."""
    return 4 * slot + kind if kind else 0


@inline
def _status(x, m):
    """0 if ``x`` has ``m`` finite entries, :data:`SIZE` if the size differs,
    :data:`NONFINITE` if an entry is NaN or inf (each tested: a sum would overflow)."""
    if x.size != m:
        return SIZE
    for k in range(x.size):
        if not math.isfinite(x[k]):
            return NONFINITE
    return 0


@inline
def _check(x, m, slot):
    """The status code of argument ``slot`` (``x``, ``m`` finite entries expected)."""
    return status(slot, _status(x, m))


@inline
def _check2(x, sx, y, sy, m):
    """The status of the first of ``x`` (slot ``sx``) and ``y`` (slot ``sy``) that fails
    (``m`` finite entries expected), 0 if neither does."""
    st = _check(x, m, sx)
    return st if st else _check(y, m, sy)


@inline
def _check3(x, sx, y, sy, z, sz, m):
    """:func:`_check2` of three arguments (a loop over a tuple of them cost ~0.06 us a
    call)."""
    st = _check2(x, sx, y, sy, m)
    return st if st else _check(z, m, sz)


@jit
def axial_slot(d):
    """Where ``delta_L`` sits in a segment of ``d`` coordinates (-1: none) of an arm without
    twist: the one place the control kernels read the layout of
    :class:`pcc_pin.model.layout.Layout` beyond the bending pair (entries after the pair are
    chart-independent and pass through the conversions; the model's kernels read
    :func:`has_axial` and :func:`twist_slot` off ``W``)."""
    return 2 if d == 3 else -1


@inline
def set_lengths(q, W, chart):
    """The current lengths ``L0 + delta_L`` into ``W[:n]`` when ``q`` carries ``delta_L``;
    the status (``LENGTH`` of slot 0 unless all are > 0)."""
    n, d = segments(W), dofs(W)
    if not has_axial(W):
        return 0
    k = 2
    o_l = offsets(chart, n)[4]
    for i in range(n):
        L = W[o_l + i] + q[d * i + k]
        if not L > 0.0:
            return status(0, LENGTH)
        W[i] = L
    return 0
