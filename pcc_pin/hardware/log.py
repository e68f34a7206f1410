"""The hardware loop's log: rows recorded in chunks, statistics in bounded memory.

* :class:`HardwareLog`: the closed loop's :class:`~pcc_pin.control.closed_loop.Log` plus the
  loop's timing and the pressures sent, per tick; its summary (timing table, tracking RMS).
* :class:`RunStats`: the summary's statistics, accumulated chunk by chunk in constant memory
  (percentiles from a histogram with log-spaced bins, 0.12 % wide).
* :class:`TickRecorder`: what the loop writes into, one row per tick, in chunks of about one
  second: the statistics always; the rows kept in memory (``keep``), streamed to a file
  (``path``, a :class:`~pcc_pin.control.closed_loop.LogStream` written by a background thread
  so a slow disk does not stall the loop), both or neither. Streamed, a run of any length
  uses constant memory and a crash loses at most the chunk being filled (and the one being
  written, within the few milliseconds that takes).
"""

from __future__ import annotations

import math
import queue
import signal
import threading
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..control.closed_loop import Log, LogStream
from ..control.pipeline import Tick
from ..errors import PccPinError
from ..model.arm import SoftArm
from ..model.charts import get_chart
from .signals import STOP_SIGNALS

__all__ = ["HardwareLog", "LogWriteError", "RunStats", "TickRecorder", "row_bytes"]

_EXTRA = ("wall", "period", "compute", "missed", "pressures", "saturated")
_TICK = ("q", "dq", "q_des", "dq_des", "tip", "tip_des", "tau_a")
_PER_DECADE, _LO_DECADE, _DECADES = 2000, -7, 10  # the time histograms' bins: 1e-7 .. 1e3 s
_EDGES = np.logspace(_LO_DECADE, _LO_DECADE + _DECADES, _DECADES * _PER_DECADE + 1)  # [s]


def _time_counts(seconds: np.ndarray) -> np.ndarray:
    """Counts of ``seconds`` (finite, > 0) in the bins of :data:`_EDGES` (O(n): log-spaced;
    np.histogram on 20000 edges would cost the loop ~0.4 ms per chunk)."""
    k = np.floor((np.log10(np.maximum(seconds, 1e-300)) - _LO_DECADE) * _PER_DECADE)
    k = np.clip(k, 0, _EDGES.size - 2).astype(np.intp)
    return np.bincount(k, minlength=_EDGES.size - 1)


def _row_dtype(nq: int, n_chambers: int, n_segments: int) -> np.dtype:
    cols: list[tuple] = [("t", "<f8")]
    cols += [(name, "<f8", (3 if "tip" in name else nq,)) for name in _TICK]
    cols += [("wall", "<f8"), ("period", "<f8"), ("compute", "<f8"), ("missed", "?"),
             ("pressures", "<f8", (n_chambers,)), ("saturated", "?", (n_segments,))]
    return np.dtype(cols)


def row_bytes(nq: int, n_chambers: int, n_segments: int) -> int:
    """Bytes of one tick's row (a 3-segment, 12-chamber arm: 420)."""
    return _row_dtype(nq, n_chambers, n_segments).itemsize


class RunStats:
    """Timing, tracking and pressure statistics of a run, accumulated chunk by chunk.

    Memory is constant: counts and sums, plus two histograms (period, compute time) whose
    log-spaced bins give the percentiles to 0.12 % (within the exact minimum and maximum);
    maxima are exact.
    """

    def __init__(self) -> None:
        self.ticks = self.misses = self.saturated_ticks = 0
        self.period_hist = np.zeros(_EDGES.size - 1, np.int64)
        self.compute_hist = np.zeros(_EDGES.size - 1, np.int64)
        self.period_max = self.compute_max = self.peak_pressure = -math.inf
        self.period_min = self.compute_min = math.inf
        self.period_n, self.period_sum, self.period_sq = 0, 0.0, 0.0
        self.tip_sq = self.q_sq = 0.0

    def add(self, log: HardwareLog) -> None:
        """Accumulate a chunk (a log of some ticks)."""
        n = int(log.t.size)
        if n == 0:
            return
        per = log.period[np.isfinite(log.period)]
        comp = log.compute[np.isfinite(log.compute)]  # NaN: the send never returned
        self.ticks += n
        self.misses += int(log.missed.sum())
        self.period_hist += _time_counts(per)
        self.compute_hist += _time_counts(comp)
        if per.size:
            self.period_max = max(self.period_max, float(per.max()))
            self.period_min = min(self.period_min, float(per.min()))
            self.period_n += per.size
            self.period_sum += float(per.sum())
            self.period_sq += float(per @ per)
        if comp.size:
            self.compute_max = max(self.compute_max, float(comp.max()))
            self.compute_min = min(self.compute_min, float(comp.min()))
        rms = log.tracking_rms()
        self.tip_sq += rms["tip"] ** 2 * n
        self.q_sq += rms["q"] ** 2 * n
        if log.pressures.size:
            self.peak_pressure = max(self.peak_pressure, float(log.pressures.max()))
        self.saturated_ticks += int(log.saturated.any(axis=1).sum()) if log.saturated.size else 0

    @classmethod
    def of(cls, log: HardwareLog) -> RunStats:
        """The statistics of a whole log."""
        s = cls()
        s.add(log)
        return s

    @staticmethod
    def _quantile(hist: np.ndarray, p: float, lo: float, hi: float) -> float:
        total = int(hist.sum())
        if total == 0:
            return math.nan
        k = int(np.searchsorted(np.cumsum(hist), p / 100 * total, side="left"))
        centre = float(np.sqrt(_EDGES[k] * _EDGES[k + 1]))  # the bin's geometric centre
        return min(max(centre, lo), hi)

    def timing(self) -> dict[str, float]:
        """Median/p99/max of the period and the compute time [s], jitter (std of the
        period) [s], deadline misses and ticks (counts)."""
        mean = self.period_sum / self.period_n if self.period_n else math.nan
        var = self.period_sq / self.period_n - mean ** 2 if self.period_n else math.nan
        nan_max = (lambda x: x if x > -math.inf else math.nan)  # noqa: E731
        per = (self.period_hist, self.period_min, self.period_max)
        comp = (self.compute_hist, self.compute_min, self.compute_max)
        return {"period_median": self._quantile(per[0], 50, *per[1:]),
                "period_p99": self._quantile(per[0], 99, *per[1:]),
                "period_max": nan_max(self.period_max),
                "jitter": math.sqrt(max(var, 0.0)) if self.period_n else math.nan,
                "compute_median": self._quantile(comp[0], 50, *comp[1:]),
                "compute_p99": self._quantile(comp[0], 99, *comp[1:]),
                "compute_max": nan_max(self.compute_max),
                "misses": self.misses, "ticks": self.ticks}

    def tracking_rms(self) -> dict[str, float]:
        """RMS tip error [m] and configuration error [rad] (see
        :meth:`HardwareLog.tracking_rms`)."""
        if not self.ticks:
            return {"tip": math.nan, "q": math.nan}
        return {"tip": math.sqrt(self.tip_sq / self.ticks), "q": math.sqrt(self.q_sq / self.ticks)}


@dataclass
class HardwareLog(Log):
    """:class:`~pcc_pin.control.closed_loop.Log` plus, per tick: ``wall`` start [s] since the
    loop's start, ``period`` [s] since the previous tick's start (NaN for the first),
    ``compute`` [s] from the tick's start to the send returning (NaN: it never returned),
    ``missed`` (the work ended after the next deadline), ``pressures`` (T, m) [bar] sent (or,
    with a NaN compute time, being sent when the loop stopped), ``saturated`` (T, n).

    A log streamed to a file during the run comes back from the run with empty arrays (read
    them with :meth:`load`) and its :attr:`stats`; the summary uses those.
    """

    wall: np.ndarray = field(default_factory=lambda: np.zeros(0))
    period: np.ndarray = field(default_factory=lambda: np.zeros(0))
    compute: np.ndarray = field(default_factory=lambda: np.zeros(0))
    missed: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    pressures: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    saturated: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    rate_hz: float = 0.0
    realtime: bool = True
    stop_reason: str = ""
    skipped: int = 0  # deadlines skipped after misses (real time): ticks + skipped = grid
    stats: RunStats | None = field(default=None, repr=False, compare=False)

    ARRAY_FIELDS: ClassVar[tuple[str, ...]] = Log.ARRAY_FIELDS + _EXTRA
    META_FIELDS: ClassVar[dict[str, Any]] = {**Log.META_FIELDS, "rate_hz": float,
                                             "realtime": bool, "stop_reason": str,
                                             "skipped": int}

    def run_stats(self) -> RunStats:
        """:attr:`stats` if the run left them, else computed from the arrays."""
        return self.stats if self.stats is not None else RunStats.of(self)

    # -------------------------------------------------------------------- statistics
    def timing(self) -> dict[str, float]:
        """Loop timing [s]: median/p99/max period and compute time, jitter (std of the
        period), misses and skipped deadlines (counts), ticks."""
        return {**self.run_stats().timing(), "skipped": int(self.skipped)}

    def tracking_rms(self) -> dict[str, float]:
        """RMS tip error [m] and RMS configuration error [rad] over the log (in
        ``phi_theta`` on the curvature vectors ``theta (cos phi, sin phi)``, where phi is
        meaningless when straight)."""
        if not self.t.size:
            return {"tip": math.nan, "q": math.nan}
        chart = get_chart(self.coordinates)
        q, qd = chart.to_curvature(self.q), chart.to_curvature(self.q_des)
        return {"tip": float(np.sqrt(np.mean(self.tip_error ** 2))),
                "q": float(np.sqrt(np.mean((q - qd) ** 2)))}

    def timing_table(self) -> str:
        s = self.timing()
        nominal = 1e3 / self.rate_hz if self.rate_hz else math.nan
        mode = "real time" if self.realtime else "as fast as possible (not real time)"
        miss = s["misses"] / s["ticks"] * 100 if s["ticks"] else 0.0
        return "\n".join([
            f"loop timing: {self.rate_hz:g} Hz ({nominal:.3f} ms), {s['ticks']} ticks, {mode}",
            "  [ms]          median      p99    worst",
            f"  period      {1e3 * s['period_median']:8.3f} {1e3 * s['period_p99']:8.3f} "
            f"{1e3 * s['period_max']:8.3f}",
            f"  compute     {1e3 * s['compute_median']:8.3f} {1e3 * s['compute_p99']:8.3f} "
            f"{1e3 * s['compute_max']:8.3f}",
            f"  jitter (std) {1e3 * s['jitter']:.3f} ms; deadline misses {s['misses']} "
            f"({miss:.2f} %), worst period {1e3 * s['period_max']:.3f} ms, periods skipped "
            f"{s['skipped']}"])

    def summary(self) -> str:
        """Timing table, tracking RMS, pressures, and the stop reason if any."""
        st = self.run_stats()
        r = st.tracking_rms()
        peak = st.peak_pressure if st.peak_pressure > -math.inf else math.nan
        sat = 100 * st.saturated_ticks / st.ticks if st.ticks else 0.0
        lines = [self.timing_table(),
                 f"tracking RMS: tip {1e3 * r['tip']:.2f} mm, q {r['q']:.4f} rad; "
                 f"peak pressure {peak:.3f} bar; saturated {sat:.1f} % of ticks"]
        if self.stop_reason:
            lines.append(f"stopped: {self.stop_reason}")
        if self.meta.get("incomplete"):
            lines.append("log incomplete: the process ended without closing it (rows up to "
                         "its last complete chunk)")
        return "\n".join(lines)


class LogWriteError(PccPinError):
    """The log could not be written (disk full, a stuck writer); the message says why."""


class _Writer:
    """Writes chunks to a :class:`LogStream` from a thread (blocks the stop signals, so they
    reach the loop's thread); the queue is bounded (``depth`` chunks)."""

    def __init__(self, stream: LogStream, depth: int = 4) -> None:
        self.stream = stream
        self.error: BaseException | None = None
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue(depth)
        self._thread = threading.Thread(target=self._run, name="pcc-pin log writer",
                                        daemon=True)
        self._thread.start()

    def _run(self) -> None:
        signal.pthread_sigmask(signal.SIG_BLOCK, {*STOP_SIGNALS, signal.SIGALRM})
        while (rows := self._queue.get()) is not None:
            if self.error is None:
                try:
                    self.stream.write(rows)
                except BaseException as exc:  # noqa: BLE001 - reported by the loop
                    self.error = exc

    def put(self, rows: np.ndarray) -> bool:
        """Queue a chunk; False if the queue is full (the disk is not keeping up)."""
        try:
            self._queue.put_nowait(rows)
            return True
        except queue.Full:
            return False

    def close(self, fields: dict, meta: dict, timeout: float = 10.0) -> None:
        """Write what is queued and the trailer; raise the first write error. Bounded: a
        writer stuck for ``timeout`` [s] is abandoned (the file then ends without a trailer)."""
        try:
            self._queue.put(None, timeout=timeout)
        except queue.Full:
            pass
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise LogWriteError(f"the log writer is stuck (no progress for {timeout:g} s)")
        if self.error is None:
            try:
                self.stream.close(fields, meta)
            except BaseException as exc:  # noqa: BLE001
                self.error = exc
        else:
            self.stream.close(fields, meta | {"write_error": str(self.error)})
        if self.error is not None:
            raise self.error


class TickRecorder:
    """One row per tick, in chunks of ``chunk_s`` seconds of the loop (``rate_hz * chunk_s``
    rows), in real time also handed over after ``chunk_s`` of wall time at the latest (a loop
    skipping deadlines fills a chunk more slowly): see the module docstring.

    Args:
        arm: the controller's arm (segments, coordinates, lengths, base for the log).
        n_chambers: number of valves.
        rate_hz: the loop's rate; realtime: the loop's mode (both recorded).
        path: stream the rows to this file (created now: an unwritable path fails here).
        keep: keep the rows in memory too (the returned log has them).
        meta: recorded in the log's ``meta``.
    """

    def __init__(self, arm: SoftArm, n_chambers: int, rate_hz: float, *, realtime: bool = True,
                 path: str | Path | None = None, keep: bool = True, chunk_s: float = 1.0,
                 meta: dict | None = None) -> None:
        self.dtype = _row_dtype(arm.nq, n_chambers, arm.n_segments)
        self.chunk_rows = max(1, math.ceil(rate_hz * chunk_s))
        self.keep, self.path = keep, None if path is None else Path(path)
        self.realtime, self.chunk_s = realtime, float(chunk_s)
        self._t_flush = time.monotonic()
        self.stats = RunStats()
        self._kept: list[np.ndarray] = []
        self._head = HardwareLog(**{k: np.zeros((0,) + self.dtype[k].shape, self.dtype[k].base)
                                    for k in HardwareLog.ARRAY_FIELDS},
                                 n_segments=arm.n_segments, coordinates=arm.coordinates,
                                 lengths=arm.lengths.copy(), base=arm.base.copy(),
                                 rate_hz=float(rate_hz), realtime=realtime, meta=dict(meta or {}))
        self._writer = None if self.path is None else _Writer(
            LogStream(self.path, self.dtype, self._head))
        self._new_chunk()

    def _new_chunk(self) -> None:
        self._buf = np.empty(self.chunk_rows, self.dtype)  # pages touched as rows arrive
        self._col = {name: self._buf[name] for name in self.dtype.names}
        self._k = 0

    def add(self, t: float, tick: Tick, *, wall: float, period: float, compute: float,
            pressures: np.ndarray, saturated: np.ndarray) -> None:
        """Record one tick (``missed`` is set afterwards by :meth:`set_missed`)."""
        k, c = self._k, self._col
        c["t"][k] = t
        for name in _TICK:
            c[name][k] = getattr(tick, name)
        c["wall"][k], c["period"][k], c["compute"][k] = wall, period, compute
        c["missed"][k] = False
        c["pressures"][k] = pressures
        c["saturated"][k] = saturated
        self._k = k + 1

    def set_compute(self, seconds: float) -> None:
        """The last tick's compute time [s] (tick start to the send returning)."""
        self._col["compute"][self._k - 1] = seconds

    def set_missed(self, missed: bool) -> None:
        """Mark the last tick as a deadline miss; hand a full chunk over."""
        self._col["missed"][self._k - 1] = missed
        if self._k == self.chunk_rows or (
                self.realtime and time.monotonic() - self._t_flush >= self.chunk_s):
            self._flush()

    def check(self) -> None:
        """Raise :class:`LogWriteError` if streaming failed (disk full, ...)."""
        if self._writer is not None and self._writer.error is not None:
            err = self._writer.error
            raise LogWriteError(f"cannot write the log {self.path}: {err}")

    def _chunk_log(self, rows: np.ndarray) -> HardwareLog:
        return _with_rows(self._head, rows)

    def _flush(self) -> None:
        self._t_flush = time.monotonic()
        rows = self._buf[:self._k]
        if rows.size:
            self.stats.add(self._chunk_log(rows))
            if self.keep:
                self._kept.append(rows)
            if self._writer is not None and not self._writer.put(rows):
                self._writer.error = LogWriteError("the disk is not keeping up (writer queue "
                                                   "full)")
        self._new_chunk()

    def discard(self) -> None:
        """Close and delete the stream of a run that never started (idempotent)."""
        if self._writer is not None:
            try:
                self._writer.close({}, {"discarded": True})
            except Exception:  # noqa: BLE001, S110 - the file is deleted anyway
                pass
            self._writer = None
            if self.path is not None:
                self.path.unlink(missing_ok=True)

    def finish(self, *, wall_time: float, stop_reason: str = "", skipped: int = 0,
               meta: dict | None = None) -> HardwareLog:
        """Flush, close the stream (trailer, sync) and return the log: the kept rows (or
        none), :attr:`HardwareLog.stats`, the given end values.

        Raises:
            LogWriteError: the stream could not be written (the log is still returned, on
                the exception's ``log``).
        """
        self._flush()
        kept = np.concatenate(self._kept) if self._kept else np.zeros(0, self.dtype)
        log = _with_rows(self._head, kept)
        log.wall_time, log.stop_reason, log.skipped = float(wall_time), stop_reason, int(skipped)
        log.meta.update(meta or {})
        log.stats = self.stats
        if self.path is not None:
            log.meta["log_path"] = str(self.path)
        if self._writer is not None:
            try:
                self._writer.close({k: getattr(log, k) for k in HardwareLog.META_FIELDS},
                                   log.meta)
            except BaseException as exc:  # noqa: BLE001 - reported with the log attached
                err = LogWriteError(f"cannot write the log {self.path}: {exc}")
                err.log = log  # type: ignore[attr-defined]
                raise err from exc
        return log


def _with_rows(head: HardwareLog, rows: np.ndarray) -> HardwareLog:
    """``head``'s scalars with the arrays of ``rows`` (views)."""
    values = {f.name: getattr(head, f.name) for f in fields(HardwareLog) if f.name != "stats"}
    values.update({k: rows[k] for k in HardwareLog.ARRAY_FIELDS})
    values["meta"] = dict(head.meta)
    return HardwareLog(**values)
