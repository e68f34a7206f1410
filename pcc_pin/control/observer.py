"""External forces from the model and the measured curvatures: a generalised-momentum observer.

The residual (De Luca and Mattone 2003) of (16) in the curvature vector ``c`` (``theta_xy``)
with the generalised momentum ``p = B(c) cd`` and ``dB/dt = C + C^T``::

    dp/dt = A(c) tau_a + C(c, cd)^T cd - G(c) - K c - D cd + tau_ext,
    r(t) = K_O ( p(t) - p(0) - int_0^t (A tau_a + C^T cd - G - K c - D cd + r) ds ),

so ``dr/dt = K_O (tau_ext - r)``: ``r`` is ``tau_ext`` through a first-order low-pass of
bandwidth ``K_O`` [1/s], with no acceleration measured. Sampled at the control period, from
the measured ``c_k`` alone (the observer takes its own differences, whatever the estimator's
filter), the momentum ``p_k = B((c_k + c_{k-1})/2) (c_k - c_{k-1}) / h_k`` belongs to the
middle of ``[t_{k-1}, t_k]``; the balance over the interval between two such middles (length
``H = (h_{k-1} + h_k) / 2``, centred on ``t_{k-1}``) is taken by the midpoint rule at
``c_{k-1}`` and the central difference ``cd = (c_k - c_{k-2}) / (2H)``, with the moments
``tau_a`` held over each period (zero-order hold) weighted by their share of the interval.
That impulse gives ``w_k``, the interval's mean ``tau_ext``, and ``r_k = r_{k-1} +
(1 - exp(-K_O H)) (w_k - r_{k-1})`` (the exact discrete low-pass): second order in the period,
so in free motion on the model itself ``r`` reads the plant's integration error only.

A force ``f`` [N] at the backbone point ``(segment, fraction)`` (the tip: ``S_n``'s origin) does
``tau_ext = J_p^T f`` (:mod:`pcc_pin.model.backbone`), so the force vector is the
least-squares ``f = argmin |J_p^T f - r|`` (exact for a single contact there when ``J_p`` has
rank 3: two or more segments). :class:`ContactDetector` turns its size into a contact flag
with hysteresis.

Default bandwidth (:func:`default_bandwidth`): ``K_O = 0.05 / T`` capped at 50 1/s:
50 1/s from 1 kHz up (a step settles to 10 % in ``ln 10 / K_O = 46 ms``), lower at slow
rates, where a sampled velocity's noise grows as ``K_O / T``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError
from ..model.arm import SoftArm
from ..model.backbone import backbone_points
from ..validation import as_vector
from .gains import DEFAULT_RATE_HZ

#: Largest default observer bandwidth [1/s].
MAX_BANDWIDTH = 50.0
#: Default ``K_O T`` at slow rates.
BANDWIDTH_PERIODS = 0.05


def default_bandwidth(rate_hz: float) -> float:
    """``K_O`` [1/s] at the control rate ``rate_hz`` (module docstring)."""
    return min(MAX_BANDWIDTH, BANDWIDTH_PERIODS * float(rate_hz))


class MomentumObserver:
    """The residual ``r`` (nq,) [N m] of the module docstring, on ``arm``'s model.

    Args:
        arm: the controller's model (any coordinates: the observer runs in ``theta_xy``).
        bandwidth: ``K_O`` [1/s] > 0 (default :func:`default_bandwidth` at ``rate_hz``).
        rate_hz: the control rate [Hz] (only for the default bandwidth).

    Attributes:
        residual: the latest ``r`` (nq,) [N m] (zeros until three measurements are in).
    """

    def __init__(self, arm: SoftArm, bandwidth: float | None = None,
                 rate_hz: float = DEFAULT_RATE_HZ) -> None:
        if not 0.0 < rate_hz < math.inf:
            raise InputError(f"rate_hz must be finite and > 0 [Hz], got {rate_hz}")
        ko = default_bandwidth(rate_hz) if bandwidth is None else bandwidth
        if not 0.0 < ko < math.inf:
            raise InputError(f"bandwidth must be finite and > 0 [1/s], got {bandwidth}")
        self.arm = arm.with_coordinates("theta_xy")
        self.bandwidth = float(ko)
        self.reset()

    def reset(self) -> None:
        """Forget the history (a new run)."""
        nq = self.arm.nq
        self._t: list[float] = []
        self._c: list[np.ndarray] = []
        self._tau: list[np.ndarray] = []
        self._p: np.ndarray | None = None
        self.residual = np.zeros(nq)

    def commanded(self, tau_a: object) -> None:
        """The moments ``tau_a`` (nq,) [N m] sent after the latest :meth:`update`, held until
        the next one."""
        self._tau = [*self._tau[-1:], as_vector(tau_a, self.arm.nq, "tau_a").copy()]

    def update(self, t: float, c: object) -> np.ndarray:
        """Take the curvature vectors ``c`` (nq,) measured at ``t`` [s]; returns ``r``."""
        c = as_vector(c, self.arm.nq, "c").copy()
        if self._t and not t > self._t[-1]:
            return self.residual  # a repeated frame: no new information
        self._t, self._c = [*self._t[-2:], float(t)], [*self._c[-2:], c]
        if len(self._t) < 2:
            return self.residual
        (t1, t2), (c1, c2) = self._t[-2:], self._c[-2:]
        h2 = t2 - t1
        p = self.arm.mass_matrix(0.5 * (c1 + c2)) @ ((c2 - c1) / h2)
        p_prev, self._p = self._p, p
        if p_prev is None or len(self._tau) < 2:
            return self.residual
        t0, c0 = self._t[0], self._c[0]
        h1 = t1 - t0
        H = 0.5 * (h1 + h2)
        v = (c2 - c0) / (2.0 * H)
        tau = (h1 * self._tau[0] + h2 * self._tau[1]) / (h1 + h2)
        s = self.arm.evaluate(c1, v)
        known = s.A @ tau + s.C.T @ v - s.G - s.K @ c1 - s.D @ v
        w = (p - p_prev) / H - known
        self.residual = self.residual + (1.0 - math.exp(-self.bandwidth * H)) * (
            w - self.residual)
        return self.residual

    def force(self, segment: int | None = None, fraction: float = 1.0) -> np.ndarray:
        """The force (3,) [N, world axes] on the arm at ``fraction`` of ``segment`` (default
        the tip) that explains the residual best: ``argmin |J_p^T f - r|`` at the latest
        ``c``."""
        if not self._c:
            return np.zeros(3)
        seg = self.arm.n_segments if segment is None else segment
        J = backbone_points(self.arm, self._c[-1], [seg], [fraction]).linear[0]
        return np.linalg.lstsq(J.T, self.residual, rcond=None)[0]


class ContactDetector:
    """A contact flag from a force's size with hysteresis: on above ``on`` [N], off again
    below ``off`` [N] (``0 <= off < on``)."""

    def __init__(self, on: float, off: float) -> None:
        if not 0.0 <= off < on < math.inf:
            raise InputError(f"need 0 <= off < on [N], got on={on}, off={off}")
        self.on, self.off = float(on), float(off)
        self.contact = False

    def update(self, force: float) -> bool:
        """The flag after a force of size ``force`` [N]."""
        self.contact = force > (self.off if self.contact else self.on)
        return self.contact


@dataclass(frozen=True)
class ObserverRecord:
    """The observer's readings, one row per tick: ``t`` [s], ``force`` (T, 3) [N, world] at
    the observed point, ``contact`` (T,) the detector's flag, ``residual`` (T, nq) [N m]."""

    t: np.ndarray
    force: np.ndarray
    contact: np.ndarray
    residual: np.ndarray

    def save(self, path: str) -> None:
        """Write the arrays to ``path`` (``.npz``)."""
        np.savez_compressed(path, **{k: getattr(self, k) for k in self.__dataclass_fields__})


class ObservedPipeline:
    """A :class:`~pcc_pin.control.pipeline.ControlPipeline` (any ``tick(t, frames) ->
    Tick`` with ``arm``) with a :class:`MomentumObserver` beside it: each
    tick feeds it the measured curvature vectors and the moments sent, and records the force
    at ``(segment, fraction)`` (default the tip) and the ``detector``'s flag
    (:meth:`record`); the tick returned carries that force (``Tick.force``: the loops log
    it, the hardware watchdog checks it). The commands are the pipeline's, unchanged.

    Args:
        pipeline: the loop's pipeline.
        observer: default :class:`MomentumObserver` of the pipeline's arm at its
            controller's rate (needed for a pipeline without one).
        detector: default :class:`ContactDetector` (0.05 N on, 0.02 N off).
        segment, fraction: where the force is estimated.
        keep: keep the rows for :meth:`record` (~0.35 kB a tick: on the rig, whose log has the
            force, False keeps a long run's memory constant).
    """

    def __init__(self, pipeline: object, observer: MomentumObserver | None = None,
                 detector: ContactDetector | None = None, segment: int | None = None,
                 fraction: float = 1.0, keep: bool = True) -> None:
        self.pipeline = pipeline
        self.arm: SoftArm = pipeline.arm  # type: ignore[attr-defined]
        self.controller = getattr(pipeline, "controller", None)  # a caller's may have none
        rate = getattr(self.controller, "rate_hz", None)
        if observer is None and rate is None:
            raise InputError("ObservedPipeline: a pipeline without a controller's rate_hz needs "
                             "observer= (a MomentumObserver at the loop's rate)")
        self.observer = observer or MomentumObserver(self.arm, rate_hz=rate)
        self.detector = detector or ContactDetector(0.05, 0.02)
        self.segment, self.fraction = segment, float(fraction)
        self._rows: list[tuple] | None = [] if keep else None

    def check_reference(self, duration: float) -> None:
        """The pipeline's check (if it has one)."""
        check = getattr(self.pipeline, "check_reference", None)
        if check is not None:
            check(duration)

    def tick(self, t: float, frames: object, stamp: float | None = None) -> object:
        """The pipeline's tick, observed."""
        tk = self.pipeline.tick(t, frames, stamp)  # type: ignore[attr-defined]
        c = self.arm.chart.to_curvature(tk.q)
        r = self.observer.update(t if stamp is None else stamp, c).copy()
        self.observer.commanded(tk.tau_a)
        f = self.observer.force(self.segment, self.fraction)
        contact = self.detector.update(float(np.linalg.norm(f)))
        if self._rows is not None:
            self._rows.append((t, f, contact, r))
        return replace(tk, force=f)

    def record(self) -> ObserverRecord:
        """The rows so far (:class:`ObserverRecord`).

        Raises:
            InputError: built with ``keep=False``.
        """
        if self._rows is None:
            raise InputError("ObservedPipeline: built with keep=False, it keeps no rows")
        if not self._rows:
            return ObserverRecord(np.zeros(0), np.zeros((0, 3)), np.zeros(0, bool),
                                  np.zeros((0, self.arm.nq)))
        return ObserverRecord(*(np.array(col) for col in zip(*self._rows)))
