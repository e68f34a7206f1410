"""The hardware loop's watchdog: every condition that stops the loop, checked each tick.

A condition raises :class:`Trip` with a one-line reason; the loop then vents and stops.

* Frames (:meth:`Watchdog.check_frames`): shape, finite (a lost marker is NaN), fresh (a
  timestamp newer than the last within ``stale_timeout`` [s]) and plausible
  (:class:`FrameCheck`): every rotation orthonormal and right-handed, every segment's chord
  (the distance ``|p_i - p_{i-1}|`` between its end frames) no longer than its arc ``L_i``
  (``(1 + chord_tolerance) L_i``) and not shorter than ``L_i / 20`` (a PCC arc's chord is
  ``L sin(theta/2) / (theta/2)``, 0.64 L at theta = pi), and ``S_0`` within
  ``base_tolerance`` [m] / ``base_tolerance_deg`` of ``arm.base``. Millimetres read as metres
  make every chord 1000 times too long: the message says so. A base within tolerance is
  then taken as the configured one: all frames are re-anchored, ``F_i <- base F_0^-1 F_i``,
  which leaves every segment's configuration (their relative transforms) as measured.
* Command (:meth:`Watchdog.check_command`, :meth:`Watchdog.check_pressures`): finite,
  ``|tau_a| <= max_moment`` [N m] (an extensible segment's axial force: ``<= max_force``
  [N]), no chamber faster than ``max_slew`` [bar/s] (on the loop's
  clock, before sending); where the pipeline runs a momentum observer (``Tick.force``,
  :mod:`~pcc_pin.control.observer`), its estimated tip force ``|f| <= max_tip_force`` [N]
  (pressing harder than asked, or an unexpected collision: vent before the arm or the
  surface suffers).
* Timing (real time only; :class:`Limits`): a period (tick start to tick start) above
  ``max_period`` [s], ``max_misses`` consecutive deadline misses, a frame read or a valve write
  taking longer than ``max_call_time`` [s]; and :class:`DeadlineTimer`, a ``SIGALRM`` armed
  for ``max_period`` at each tick's start, interrupts a call that does not return at all.

Defaults derived from the rate ``f`` [Hz] (:meth:`Limits.resolved`): ``max_period = max(10/f,
0.05 s)``, a few valve time constants and a quarter of the paper arm's ~5 Hz natural period,
the longest a set-point stays unsupervised; ``max_misses = max(10, 0.1 s * f)``, 0.1 s of a loop
unable to hold its rate; ``max_call_time = max_period`` (the timer's bound; set it lower to
stop on a single slow call sooner: a loaded desktop answers a localhost request in 60 ms now
and then, which is why the default is not tighter).
"""

from __future__ import annotations

import math
import signal
import threading
from dataclasses import dataclass, replace
from types import FrameType, TracebackType

import numpy as np

from ..control.loop import Envelope
from ..control.pipeline import Tick
from .valves.backends import ValveBackend

__all__ = ["DeadlineTimer", "FrameCheck", "Limits", "Trip", "Watchdog", "finite", "first_line",
           "vent_quietly"]

ROTATION_TOL = 1e-3  # max |R^T R - I|: vendor SDKs (single precision) are at 1e-6
_SHORT_CHORD = 0.05  # a chord below this fraction of its arc is implausible (units?)
_I3 = np.eye(3)
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


class Trip(Exception):
    """A watchdog condition: the loop stops, vents, and reports the message."""


def first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def vent_quietly(backend: ValveBackend) -> str | None:
    """Vent (one attempt); return None, or why it failed (never raises an Exception)."""
    try:
        backend.vent()
        return None
    except Exception as exc:  # noqa: BLE001 - reported in the stop message
        return f"{type(exc).__name__}: {first_line(exc)}"


def finite(*arrays: np.ndarray) -> bool:
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


# --------------------------------------------------------------------------- limits
@dataclass(frozen=True)
class Limits:
    """The watchdog's limits; None: derived from the rate (module docstring)."""

    stale_timeout: float = 0.1  # [s]
    max_slew: float = 100.0  # [bar/s]
    max_moment: float = 100.0  # [N m]
    max_force: float = 100.0  # [N] axial entries of tau_a (extensible segments)
    max_tip_force: float = math.inf  # [N] the observer's estimated tip force (Tick.force)
    max_period: float | None = None  # [s]
    max_misses: int | None = None  # consecutive deadline misses
    max_call_time: float | None = None  # [s] one frames.read() or valves.send()

    @staticmethod
    def default_max_period(rate_hz: float) -> float:
        return max(10.0 / rate_hz, 0.05)

    def resolved(self, rate_hz: float) -> Limits:
        """These limits with the defaults filled in for ``rate_hz``."""
        mp = self.default_max_period(rate_hz) if self.max_period is None else self.max_period
        mm = max(10, math.ceil(0.1 * rate_hz)) if self.max_misses is None else self.max_misses
        mc = mp if self.max_call_time is None else self.max_call_time
        return replace(self, max_period=mp, max_misses=mm, max_call_time=mc)


# ----------------------------------------------------------------------- plausibility
@dataclass(frozen=True)
class FrameCheck:
    """Plausibility of measured frames against the arm (module docstring).

    Args:
        base: the configured ``S_0`` (4, 4); lengths: the arcs ``L_i`` [m] (n,).
        base_tolerance [m], base_tolerance_deg [deg]: accepted offset of the measured S_0.
        chord_tolerance: accepted relative excess of a chord over its arc.
        units_key, units_fix: the configuration key to name when the units look wrong, and
            its value for millimetres.
    """

    base: np.ndarray
    lengths: np.ndarray
    base_tolerance: float = 0.01
    base_tolerance_deg: float = 5.0
    chord_tolerance: float = 0.05
    units_key: str = "frames.units"
    units_fix: str = "'mm'"  # the value of units_key that reads millimetres

    def problem(self, F: np.ndarray) -> str | None:
        """Why the stack ``F`` (n+1, 4, 4) is implausible, or None (about 30 us when
        plausible: a few vectorised operations; the message is worked out only on failure)."""
        R, p = F[:, :3, :3], F[:, :3, 3]
        err = np.abs(np.matmul(R.transpose(0, 2, 1), R) - _I3).max(axis=(1, 2))
        det = np.linalg.det(R)
        d = p[1:] - p[:-1]
        chords = np.sqrt(np.einsum("ij,ij->i", d, d))
        L = self.lengths
        dp = p[0] - self.base[:3, 3]
        off = math.sqrt(float(dp @ dp))
        cos = (float(np.einsum("ij,ij->", self.base[:3, :3], R[0])) - 1.0) / 2.0
        angle = math.degrees(math.acos(min(1.0, max(-1.0, cos))))
        if (err.max() <= ROTATION_TOL and det.min() > 0
                and np.abs(F[:, 3, :] - _LAST_ROW).max() <= ROTATION_TOL
                and (chords <= (1 + self.chord_tolerance) * L).all()
                and (chords >= _SHORT_CHORD * L).all()
                and off <= self.base_tolerance and angle <= self.base_tolerance_deg):
            return None
        if np.abs(F[:, 3, :] - _LAST_ROW).max() > ROTATION_TOL:
            return "a frame's last row is not (0, 0, 0, 1)"
        bad = np.flatnonzero((err > ROTATION_TOL) | (det <= 0))
        if bad.size:
            k = int(bad[0])
            return (f"S_{k}'s rotation is not a rotation (|R^T R - I| = {err[k]:.3g}, "
                    f"det {det[k]:.3g}; tolerance {ROTATION_TOL:g})")
        huge = np.flatnonzero(chords > 100 * L)
        if huge.size:
            i = int(huge[0])
            return (f"segment {i + 1}'s chord {chords[i]:.4g} m is {chords[i] / L[i]:.0f} times "
                    f"its arc {L[i]:.4g} m: millimetres? (set {self.units_key} = {self.units_fix})")
        if off > self.base_tolerance or angle > self.base_tolerance_deg:
            return (f"S_0 is {off:.4g} m and {angle:.3g} deg from arm.base (tolerance "
                    f"{self.base_tolerance:g} m, {self.base_tolerance_deg:g} deg)")
        long = np.flatnonzero(chords > (1 + self.chord_tolerance) * L)
        if long.size:
            i = int(long[0])
            return (f"segment {i + 1}'s chord {chords[i]:.4g} m is longer than its arc "
                    f"{L[i]:.4g} m (+{100 * self.chord_tolerance:g} %)")
        i = int(np.flatnonzero(chords < _SHORT_CHORD * L)[0])
        return (f"segment {i + 1}'s chord {chords[i]:.4g} m is shorter than 1/20 of its "
                f"arc {L[i]:.4g} m: wrong units ({self.units_key}) or lost markers?")

    def anchor(self, F: np.ndarray) -> np.ndarray:
        """``F`` re-anchored on the configured base: ``base F_0^-1 F_i`` (as is if exact)."""
        if np.array_equal(F[0], self.base):
            return F
        inv = np.eye(4)
        inv[:3, :3] = F[0, :3, :3].T
        inv[:3, 3] = -F[0, :3, :3].T @ F[0, :3, 3]
        out = np.matmul(self.base @ inv, F)
        out[0] = self.base
        return out


# --------------------------------------------------------------------------- the checks
class Watchdog:
    """The per-tick checks of one run (module docstring); each raises :class:`Trip`.

    Args:
        limits: resolved :class:`Limits`; rate_hz: the loop's rate [Hz];
        n_frames: frames per sample (``n + 1``); plausible: the :class:`FrameCheck`, or None;
        last_sent: the valves' state at the start [bar] (the slew check starts from it).
    """

    def __init__(self, limits: Limits, rate_hz: float, n_frames: int,
                 plausible: FrameCheck | None, last_sent: np.ndarray,
                 axial: np.ndarray | None = None) -> None:
        self.limits = limits.resolved(rate_hz)
        # which entries of tau_a are axial forces [N] (extensible segments), checked against
        # max_force; the others are moments [N m], against max_moment
        self.axial = np.zeros(0, int) if axial is None else np.asarray(axial, int)
        self.envelope = Envelope(self.axial, self.limits.max_moment, self.limits.max_force)
        self.period = 1.0 / rate_hz
        self.n_frames = n_frames
        self.plausible = plausible
        self.last_p = np.array(last_sent, dtype=float)
        self.t_cmd: float | None = None
        self.last_stamp = -math.inf
        self.t_fresh: float | None = None
        self.misses = 0
        self.commanded = False

    def check_frames(self, now: float, stamp: float, frames: object) -> np.ndarray:
        """The checked (and re-anchored) stack of one sample read at ``now`` [s]."""
        F = np.asarray(frames, dtype=float)
        if F.shape != (self.n_frames, 4, 4):
            raise Trip(f"frames: expected {self.n_frames} 4x4 transforms, got shape {F.shape}")
        if not (finite(F) and math.isfinite(stamp)):
            raise Trip(f"non-finite frames (lost markers?) at stamp {stamp}")
        if stamp > self.last_stamp:
            self.last_stamp, self.t_fresh = stamp, now
        elif self.t_fresh is not None and now - self.t_fresh > self.limits.stale_timeout:
            raise Trip(f"stale frames: no timestamp newer than {self.last_stamp:.4f} for "
                       f"{now - self.t_fresh:.3f} s (stale_timeout {self.limits.stale_timeout:g}"
                       " s)")
        if self.plausible is None:
            return F
        why = self.plausible.problem(F)
        if why is not None:
            when = "at the start (nothing commanded)" if not self.commanded else "mid-run"
            raise Trip(f"implausible frames {when}: {why}")
        return self.plausible.anchor(F)

    def check_command(self, tick: Tick) -> None:
        """Finite, and within the envelope (:class:`~pcc_pin.control.loop.Envelope`, the
        simulated closed loop's too; one compiled test, the message only on failure)."""
        why = (f"non-finite controller output: tau_a = {np.asarray(tick.tau_a).tolist()}"
               if not finite(tick.q, tick.dq, tick.q_des) else
               self.envelope.problem(tick.tau_a))
        if why is not None:
            raise Trip(why)
        f = None if tick.force is None else float(np.linalg.norm(tick.force))
        if f is not None and not f <= self.limits.max_tip_force:  # NaN trips too
            raise Trip(f"estimated tip force {f:.4g} N above loop.max_tip_force "
                       f"({self.limits.max_tip_force:g} N)")

    def check_pressures(self, now: float, p: np.ndarray) -> None:
        """Finite, and within the slew limit of the last command (sent at ``t_cmd``)."""
        if not finite(p):
            raise Trip(f"non-finite pressures {p.tolist()}")
        dt = self.period if self.t_cmd is None else now - self.t_cmd
        jump = np.abs(p - self.last_p)
        if jump.max() > self.limits.max_slew * dt + 1e-9:
            j = int(np.argmax(jump))
            raise Trip(f"slew limit {self.limits.max_slew:g} bar/s: chamber {j} would jump "
                       f"{self.last_p[j]:.4g} -> {p[j]:.4g} bar in {dt:.4g} s")

    def sent(self, now: float, p: np.ndarray) -> None:
        self.last_p, self.t_cmd, self.commanded = p, now, True

    # ------------------------------------------------------------------ timing (real time)
    def check_call(self, what: str, seconds: float) -> None:
        if seconds > self.limits.max_call_time:
            raise Trip(f"deadline: {what} took {1e3 * seconds:.1f} ms (max_call_time "
                       f"{1e3 * self.limits.max_call_time:g} ms)")

    def check_period(self, seconds: float) -> None:
        if seconds > self.limits.max_period:
            raise Trip(f"deadline: {1e3 * seconds:.1f} ms since the last tick (max_period "
                       f"{1e3 * self.limits.max_period:g} ms): process frozen or overloaded")

    def check_miss(self, missed: bool) -> None:
        self.misses = self.misses + 1 if missed else 0
        if self.misses >= self.limits.max_misses:
            raise Trip(f"deadline: {self.misses} consecutive deadline misses (max_misses "
                       f"{self.limits.max_misses}): the loop cannot hold "
                       f"{1 / self.period:g} Hz")


class DeadlineTimer:
    """A one-shot ``SIGALRM`` that raises :class:`Trip` in whatever call runs when it fires.

    Use as a context manager around the loop (it installs and restores the handler); then
    :meth:`arm` at each tick's start and :meth:`disarm` at its end. :attr:`stage` names what
    is running (for the message). Outside the main thread it does nothing.
    """

    def __init__(self, budget: float) -> None:
        self.budget = float(budget)
        self.stage = ""
        self._armed = False
        self._enabled = False
        self._previous: object = None

    def __enter__(self) -> DeadlineTimer:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGALRM, self._fire)
            self._enabled = True
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.disarm()
        if self._enabled:
            signal.signal(signal.SIGALRM, self._previous or signal.SIG_DFL)  # type: ignore[arg-type]
            self._enabled = False

    def _fire(self, signum: int, frame: FrameType | None) -> None:
        if self._armed:
            self._armed = False  # one shot: never raises twice (the cleanup is not cut)
            raise Trip(f"deadline: {self.stage or 'the tick'} did not return within max_period "
                       f"{1e3 * self.budget:g} ms")

    def arm(self) -> None:
        if self._enabled:
            self._armed = True
            signal.setitimer(signal.ITIMER_REAL, self.budget)

    def disarm(self) -> None:
        self._armed = False
        if self._enabled:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
