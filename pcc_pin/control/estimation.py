"""State estimation from motion capture (eqs. 19-20 in a robust form, ``docs/model.md``).

From the world frames ``T_0 .. T_n`` of ``S_0 .. S_n``: ``T^i_{i-1} = T_{i-1}^-1 T_i`` (19).
Its rotation ``R`` is split into a swing and a twist about the segment's axis,
``R = R_swing(w) Rz(psi)`` with ``w = (-theta_y, theta_x, 0)`` (the swing takes ``z`` to the
end tangent ``d = R z`` by the shortest rotation; ``psi`` turns about ``z`` first). The
curvature vector is read from the swing alone, ``theta = atan2(|(d_x, d_y)|, d_z)`` and
``(theta_x, theta_y) = theta (d_x, d_y) / |(d_x, d_y)|``, exact for theta in ``[0, pi)``; a PCC
segment has no twist, so this equals ``log3(R)`` there, while on a body that twists (silicone,
a rod) it stays unbiased where ``log3`` mixes the twist into the bend. The twist ``psi``
(from the quaternion of ``R``, ``2 atan2(q_z, q_w)``) is reported. Then
``phi = atan2(theta_y, theta_x)`` (eq. 20 as printed uses arcsin and arctan, which lose range
and quadrant). The translation is not used, except by extensible segments (``lengths``
given): an arc of length ``L`` bent by ``theta`` has the chord ``|t| = L sinc(theta/2)``, so
``delta_L = |t| / sinc(theta/2) - L_i`` (exact for PCC, ``theta < 2 pi``). Twisting arms
(``twist=True``: ``SoftArm(..., twist=True)``'s layout) keep the twist as their last
coordinate ``psi_i`` per segment, unwrapped against the previous estimate (continuous through
any amount of twist; the first estimate in ``[-pi, pi)``), and difference it like the rest.

Positions (``positions=True``, the default for arms that do not twist): a body that is not
PCC (a link chain, silicone under gravity) bends unevenly along a segment, so arcs given its
end rotations put the segment ends off the body's (12.9 mm at the tip of the Sec. VII arm on
its 48-joint plant). The bends are then read from the measured segment ends instead: each
arc's chord parallel to the body's, seen from the arc chain's own frame
(``kernels.estimate._chord_bend``, whose docstring has the maths; in the same compiled pass
as the reading above, the twist still the measured rotations').
On a PCC body both readings agree (to rounding).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import ModuleType
from typing import NamedTuple

import numpy as np

from ..errors import NonFiniteError, ParameterError, ShapeError
from ..model.charts import Coordinates, chart_for
from ..model.conversions import PHI_RATE_EPS, STRAIGHT_BELOW
from ..model.layout import Layout
from ..validation import float_vector


def _check_frames(frames: Sequence[np.ndarray], n_segments: int | None) -> np.ndarray:
    try:
        F = np.asarray(frames, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError("frames must be a sequence of 4x4 transforms") from exc
    if F.ndim != 3 or F.shape[1:] != (4, 4) or F.shape[0] < 2:
        raise ShapeError(f"frames must have shape (n+1, 4, 4) with n >= 1, got {F.shape}")
    if n_segments is not None and F.shape[0] != n_segments + 1:
        raise ShapeError(f"frames must hold {n_segments + 1} transforms (S_0..S_{n_segments}), "
                         f"got {F.shape[0]}")
    if not np.all(np.isfinite(F)):
        raise NonFiniteError("frames hold NaN or inf (lost markers?)")
    return F


def curvature_from_frames(frames: Sequence[np.ndarray], n_segments: int | None = None
                          ) -> np.ndarray:
    """``[theta_x1, theta_y1, ...]`` from the ``n+1`` world frames (the swing of each
    segment's relative rotation; module docstring)."""
    return _swing_twist(_check_frames(frames, n_segments))[0]


def twist_from_frames(frames: Sequence[np.ndarray], n_segments: int | None = None
                      ) -> np.ndarray:
    """Each segment's twist about its own axis ``psi_i`` [rad] in ``(-pi, pi]``, shape (n,)."""
    return _swing_twist(_check_frames(frames, n_segments))[1]


def _swing_twist(F: np.ndarray, lengths: np.ndarray | None = None, twist: bool = False
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates (theta_xy: the curvature vectors, 2n; with ``lengths``, ``delta_L`` after
    each pair; with ``twist``, ``psi`` last) and twists (n,) of frames already checked,
    ``(n+1, 4, 4)`` (``kernels.e_read_frames``)."""
    from ..model import kernels  # compiled: loaded on first use

    n = F.shape[0] - 1
    layout = Layout(n, lengths is not None, twist)
    c, psi = np.empty(layout.nq), np.empty(n)
    L0 = np.zeros(0) if lengths is None else float_vector(lengths, n, "lengths")
    kernels.e_read_frames(np.require(F, requirements=("C", "W")), L0, layout.per_segment,
                          _twist_slot(layout), c, psi)
    return c, psi


def _twist_slot(layout: Layout) -> int:
    """Where ``psi`` sits in a segment (-1: no twist), as the kernels take it."""
    return layout.per_segment - 1 if layout.twist else -1


def estimate_configuration(frames: Sequence[np.ndarray], coordinates: Coordinates = "phi_theta",
                           previous: np.ndarray | None = None,
                           lengths: Sequence[float] | None = None,
                           twist: bool = False) -> np.ndarray:
    """``q`` (2n,) from the ``n+1`` world frames ``S_0..S_n``; with the rest ``lengths`` [m]
    of extensible segments, ``q`` (3n,) with each ``delta_L_i`` from the chord; with
    ``twist``, ``psi_i`` last in each segment (in ``[-pi, pi)``: one frame has no history).

    Where the chart has several names for a shape (``phi_theta``), the one nearest
    ``previous`` is returned (no jumps of pi or 2 pi in phi as theta passes 0); without it,
    theta is in [0, pi) and phi in (-pi, pi].
    """
    F = _check_frames(frames, None if lengths is None else len(lengths))
    L = None if lengths is None else np.asarray(lengths, dtype=float)
    chart = chart_for(coordinates, F.shape[0] - 1, L is not None, twist)
    return chart.from_curvature(_swing_twist(F, L, twist)[0], previous=previous)


#: A named tuple built from its fields in order, without ``NamedTuple.__new__``'s keyword
#: handling (half its ~0.5 us: once a tick).
_new = tuple.__new__


class Estimate(NamedTuple):
    """One estimator update (:meth:`ConfigurationEstimator.estimate`): the estimate in the
    chart's coordinates ``q, dq``, in ``theta_xy`` ``c, dc`` (what the controller takes),
    each segment's ``twist`` [rad], the ``tip`` [m] and its velocity [m/s]."""

    q: np.ndarray
    dq: np.ndarray
    c: np.ndarray
    dc: np.ndarray
    twist: np.ndarray
    tip: np.ndarray
    tip_velocity: np.ndarray


class ConfigurationEstimator:
    """``q`` and ``qd`` from successive motion-capture frames.

    Velocity: finite differences of the curvature vectors of successive frames (smooth through
    straight, unlike phi; the tip's too, as :attr:`tip_velocity`), optionally through a
    first-order low-pass filter (``cutoff_hz``; None or 0: raw differences, right for noise-free
    simulation; set one for real motion capture). A plain filter rather than a Kalman filter:
    the differences of motion capture at 100 Hz-1 kHz are already good, and it has one obvious
    knob. The curvature vectors and their rates are handed to the chart
    (``chart.from_curvature``): in ``phi_theta`` under the name nearest the last estimate, with
    regularised phi rates (differencing phi itself would spike each time the estimate renames
    the shape near straight). With ``lengths`` (the rest lengths [m] of extensible segments)
    each segment's elongation ``delta_L_i`` is estimated too, from the chord (module
    docstring), and differenced like the curvature. :meth:`update` and :meth:`estimate` set
    the attributes (views of the last update's buffer).

    Attributes:
        q, dq: the estimate in the chart's coordinates.
        c, dc: the ``theta_xy`` coordinates (curvature vectors [rad], and ``delta_L`` [m] per
            segment when extensible) and their rates (what the controller takes).
        twist: each segment's twist about its own axis [rad], removed before reading ``c``
            (and, with ``twist``, kept in ``q`` and ``c`` as ``psi``, unwrapped).
        tip, tip_velocity: ``S_n``'s origin [m] and its velocity [m/s].
    """

    def __init__(self, n_segments: int, coordinates: Coordinates = "phi_theta",
                 cutoff_hz: float | None = None, *,
                 lengths: Sequence[float] | None = None, twist: bool = False,
                 positions: bool | None = None) -> None:
        self.n_segments = n_segments
        if positions and twist:
            raise ParameterError("positions=True reads bends from the segment ends, which "
                                 "hold no twist: a twisting arm's estimator takes "
                                 "positions=False")
        #: bends read from the segment ends (module docstring); default: unless it twists
        self.positions = not twist if positions is None else bool(positions)
        self.lengths = None if lengths is None else np.array(lengths, dtype=float)
        if self.lengths is not None and self.lengths.shape != (n_segments,):
            raise ShapeError(f"lengths must hold the {n_segments} rest lengths [m], got "
                             f"{self.lengths.tolist()}")
        self.layout = Layout(n_segments, self.lengths is not None, bool(twist))
        self.chart = chart_for(coordinates, n_segments, self.layout.extensible, self.layout.twist)
        self._kt = _twist_slot(self.layout)
        self.coordinates = self.chart.name
        if cutoff_hz is not None and not (isinstance(cutoff_hz, (int, float))
                                          and cutoff_hz >= 0.0):
            raise ParameterError(f"cutoff_hz must be a number >= 0 [Hz] (0 or None: raw "
                                 f"differences), got {cutoff_hz!r}")
        self.cutoff_hz = cutoff_hz or None  # 0: raw differences, as the TOML's 0
        # the compiled update's constants, packed once (kernels.e_estimate's E): the chart,
        # the twist's slot, the chart's naming constants, the reading, the rest lengths
        self._E = np.concatenate([(float(self.chart.kernel_id), float(self._kt), PHI_RATE_EPS,
                                   STRAIGHT_BELOW, float(self.positions)),
                                  np.zeros(0) if self.lengths is None else self.lengths])
        self.reset()

    @classmethod
    def for_arm(cls, arm: object, cutoff_hz: float | None = None,
                positions: bool | None = None) -> ConfigurationEstimator:
        """The estimator of ``arm``'s coordinates (with its rest lengths if extensible, the
        twist if it twists; ``positions`` as the constructor's)."""
        return cls(arm.n_segments, arm.coordinates, cutoff_hz,  # type: ignore[attr-defined]
                   lengths=arm.lengths if arm.extensible else None,  # type: ignore[attr-defined]
                   twist=arm.twist, positions=positions)  # type: ignore[attr-defined]

    def reset(self) -> None:
        nq = self.layout.nq
        self.q: np.ndarray | None = None
        self.dq = np.zeros(nq)
        self.c = np.zeros(nq)  # theta_xy coordinates (curvature vectors [rad]), as last seen
        self.dc = np.zeros(nq)  # and their rates [rad/s]
        self.twist = np.zeros(self.n_segments)  # twist of each segment about its axis [rad]
        self.tip = np.zeros(3)
        self.tip_velocity = np.zeros(3)  # of S_n's origin [m/s], same filter and clock
        # [x | dx | scratch]: x = [c | tip] as last seen, dx its (filtered) rate, the reading's
        # two rotations (kernels.estimate.SCRATCH: nothing allocated in the kernel)
        self._X = np.zeros(2 * (nq + 3) + 18)
        self._kernels: ModuleType | None = None  # pcc_pin.model.kernels, once needed
        self.t: float | None = None

    def update(self, t: float, frames: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Take the frames seen at time ``t`` [s]; return ``(q, qd)`` (fresh arrays, not the
        attributes)."""
        out = self._advance(t, frames)
        m = self.layout.nq
        return out[4 * m: 5 * m], out[5 * m: 6 * m]  # the kernel's copies of q, dq

    def estimate(self, t: float, frames: Sequence[np.ndarray]) -> Estimate:
        """Take the frames seen at time ``t`` [s]; return the :class:`Estimate`: ``q, dq`` as
        :meth:`update` hands them out (not the arrays the estimator keeps to name the next
        estimate), the rest the attributes' arrays (a fresh buffer per update: nothing here
        writes them again)."""
        out = self._advance(t, frames)
        m = self.layout.nq
        return _new(Estimate, (out[4 * m: 5 * m], out[5 * m: 6 * m], self.c, self.dc,
                               self.twist, self.tip, self.tip_velocity))

    def _advance(self, t: float, frames: Sequence[np.ndarray]) -> np.ndarray:
        """The update's buffer ``[c | dc | q | dq | q | dq | psi | tip | tip velocity]``, the
        attributes set to views of it. Frames that repeat a time (a motion capture slower
        than the loop) change no rate. One compiled call (``kernels.e_estimate``) does the
        reading, the differences, the filter and the chart's names."""
        F = _frames_array(frames, self.n_segments)
        dt = t - self.t if self.t is not None and t > self.t else 0.0
        if self.cutoff_hz is None or dt <= 0.0:
            a = -1.0
        else:
            a = dt / (dt + 1.0 / (2 * math.pi * self.cutoff_hz))
        m, n = self.layout.nq, self.n_segments
        out = np.empty(6 * m + n + 6)
        prev = _NONE if self.q is None else self.q
        if self._kernels is None:
            from ..model import kernels  # compiled: loaded with the first update

            self._kernels = kernels
        if self._kernels.e_estimate(F, dt, a, prev, self._E, self._X, out):
            raise NonFiniteError("frames hold NaN or inf (lost markers?)")
        self.t = t
        o = 6 * m
        self.c, self.dc, self.q, self.dq = out[:m], out[m: 2 * m], out[2 * m: 3 * m], \
            out[3 * m: 4 * m]
        self.twist, self.tip, self.tip_velocity = out[o: o + n], out[o + n: o + n + 3], \
            out[o + n + 3:]
        return out


#: No previous estimate (``kernels.e_estimate``'s empty ``prev``).
_NONE = np.zeros(0)
_F64 = np.dtype(np.float64)


def _frames_array(frames: Sequence[np.ndarray], n_segments: int) -> np.ndarray:
    """The frames as a C-contiguous ``(n+1, 4, 4)`` float64 array (shape checked as
    :func:`_check_frames`; finiteness is the kernel's)."""
    if type(frames) is np.ndarray and frames.dtype is _F64 \
            and (flags := frames.flags).c_contiguous and flags.writeable:
        F = frames  # (``is``: a float64 of another byte order takes the copy below)
    else:
        try:
            F = np.array(frames, dtype=float, order="C")  # a writable copy
        except (TypeError, ValueError) as exc:
            raise ShapeError("frames must be a sequence of 4x4 transforms") from exc
    if F.shape != (n_segments + 1, 4, 4):
        _check_frames(F, n_segments)  # raises the ShapeError
    return F
