"""The loops' recorder: one row per tick, in chunks, kept in memory, streamed, or both.

:class:`TickRecorder` is what both loops write into (:func:`~pcc_pin.control.loop.run_ticks`):
the simulated closed loop's rows (a :class:`~pcc_pin.control.log.Log`) or the hardware
loop's, with its timing and pressures (a :class:`~pcc_pin.control.log.HardwareLog`, its
summary's :class:`~pcc_pin.control.runstats.RunStats` accumulated chunk by chunk in constant
memory). Rows go in chunks of about one second of the loop: kept in memory (``keep``),
streamed to a file (``path``, a :class:`~pcc_pin.control.log.LogStream` written by a
background thread so a slow disk does not stall the loop), both or neither. Streamed, a run
of any length uses constant memory and a crash loses at most the chunk being filled (and the
one being written, within the few milliseconds that takes).
"""

from __future__ import annotations

import math
import queue
import signal
import threading
import time
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..errors import PccPinError
from ..model.arm import SoftArm
from .log import HardwareLog, Log, LogStream
from .pipeline import Tick
from .runstats import RunStats

__all__ = ["LogWriteError", "TickRecorder", "row_bytes"]

_TICK = ("q", "dq", "q_des", "dq_des", "tip", "tip_des", "tau_a")

#: The force column of a tick without an observer.
_NO_FORCE = np.full(3, math.nan)
_NO_FORCE.flags.writeable = False


def _row_dtype(nq: int, n_chambers: int | None, n_segments: int) -> np.dtype:
    """A row: the time and the tick; with ``n_chambers``, the hardware loop's timing and
    pressures too."""
    cols: list[tuple] = [("t", "<f8")]
    cols += [(name, "<f8", (3 if "tip" in name else nq,)) for name in _TICK]
    cols += [("force", "<f8", (3,))]
    if n_chambers is not None:
        cols += [("wall", "<f8"), ("period", "<f8"), ("compute", "<f8"), ("missed", "?"),
                 ("pressures", "<f8", (n_chambers,)), ("saturated", "?", (n_segments,))]
    return np.dtype(cols)


def row_bytes(nq: int, n_chambers: int, n_segments: int) -> int:
    """Bytes of one tick's row (a 3-segment, 12-chamber arm: 444)."""
    return _row_dtype(nq, n_chambers, n_segments).itemsize


class LogWriteError(PccPinError):
    """The log could not be written (disk full, a stuck writer); the message says why."""


class _Writer:
    """Writes chunks to a :class:`LogStream` from a thread (blocks every signal, so the stop
    signals and the deadline timer reach the loop's thread); the queue is bounded (``depth``
    chunks)."""

    def __init__(self, stream: LogStream, depth: int = 4) -> None:
        self.stream = stream
        self.error: BaseException | None = None
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue(depth)
        self._thread = threading.Thread(target=self._run, name="pcc-pin log writer",
                                        daemon=True)
        self._thread.start()

    def _run(self) -> None:
        signal.pthread_sigmask(signal.SIG_BLOCK, signal.valid_signals())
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
        n_chambers: number of valves: a :class:`HardwareLog` (timing, pressures, its
            :class:`RunStats`); None: the simulated closed loop's :class:`Log`.
        rate_hz: the loop's rate; realtime: the loop's mode (both recorded).
        path: stream the rows to this file (created now: an unwritable path fails here).
        keep: keep the rows in memory too (the returned log has them).
        meta: recorded in the log's ``meta``; ``meta["rms_window"] = [t0, why]``: the
            summary's RMS window starts at ``t0`` [s] (:class:`RunStats`), for ``why``.
    """

    def __init__(self, arm: SoftArm, n_chambers: int | None, rate_hz: float, *,
                 realtime: bool = True, path: str | Path | None = None, keep: bool = True,
                 chunk_s: float = 1.0, meta: dict | None = None) -> None:
        self.dtype = _row_dtype(arm.nq, n_chambers, arm.n_segments)
        self.chunk_rows = max(1, math.ceil(rate_hz * chunk_s))
        self.keep, self.path = keep, None if path is None else Path(path)
        self.realtime, self.chunk_s = realtime, float(chunk_s)
        self._t_flush = time.monotonic()
        window = (meta or {}).get("rms_window")
        hardware = n_chambers is not None
        self.cls: type[Log] = HardwareLog if hardware else Log
        self.stats = RunStats(rms_from=float(window[0]) if window else 0.0) if hardware \
            else None
        self._kept: list[np.ndarray] = []
        extra = {"rate_hz": float(rate_hz), "realtime": realtime} if hardware else {}
        self._head = self.cls(**{k: np.zeros((0,) + self.dtype[k].shape, self.dtype[k].base)
                                 for k in self.cls.ARRAY_FIELDS},
                              n_segments=arm.n_segments, coordinates=arm.coordinates,
                              lengths=arm.lengths.copy(), base=arm.base.copy(),
                              meta=dict(meta or {}) | ({"twist": True} if arm.twist else {}),
                              **extra)
        self._writer = None if self.path is None else _Writer(
            LogStream(self.path, self.dtype, self._head))
        self._hardware = hardware
        self._width = (self.dtype.fields["force"][1] + 24) // 8  # t, the _TICK fields, force
        self._t = np.empty(1)
        self._new_chunk()

    def _new_chunk(self) -> None:
        self._buf = np.empty(self.chunk_rows, self.dtype)  # pages touched as rows arrive
        self._col = {name: self._buf[name] for name in self.dtype.names}
        # the tick's part of each row (t, the _TICK fields, force: float64, first in the
        # dtype) as a (rows, width) view, written in one copy a row
        self._rows = np.ndarray((self.chunk_rows, self._width), np.float64, self._buf,
                                strides=(self.dtype.itemsize, 8))
        self._k = 0

    def add(self, t: float, tick: Tick, **columns: object) -> None:
        """Record one tick at ``t`` [s]: its fields, and the hardware loop's ``columns``
        (``wall``, ``period``, ``compute``, ``pressures``, ``saturated``; ``missed`` is set
        afterwards by :meth:`set_missed`)."""
        if self._k == self.chunk_rows:  # a full chunk not handed over yet (no set_missed)
            self._flush()
        k = self._k
        self._t[0] = t
        np.concatenate((self._t, tick.q, tick.dq, tick.q_des, tick.dq_des, tick.tip,
                        tick.tip_des, tick.tau_a, _NO_FORCE if tick.force is None
                        else tick.force), out=self._rows[k])
        if columns:
            c = self._col
            for name, value in columns.items():
                c[name][k] = value
        if self._hardware:
            self._col["missed"][k] = False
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

    def _flush(self) -> None:
        self._t_flush = time.monotonic()
        rows = self._buf[:self._k]
        if rows.size:
            if self.stats is not None:
                self.stats.add(_with_rows(self._head, rows))  # type: ignore[arg-type]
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
               meta: dict | None = None) -> Log:
        """Flush, close the stream (trailer, sync) and return the log: the kept rows (or
        none), the given end values (a :class:`HardwareLog`'s also its ``stop_reason``,
        ``skipped`` and :attr:`HardwareLog.stats`); the rows of a :class:`Log` contiguous.

        Raises:
            LogWriteError: the stream could not be written (the log is still returned, on
                the exception's ``log``).
        """
        self._flush()
        kept = np.concatenate(self._kept) if self._kept else np.zeros(0, self.dtype)
        log = _with_rows(self._head, kept, contiguous=self.stats is None)
        log.wall_time = float(wall_time)
        log.meta.update(meta or {})
        if isinstance(log, HardwareLog):
            log.stop_reason, log.skipped, log.stats = stop_reason, int(skipped), self.stats
        if self.path is not None:
            log.meta["log_path"] = str(self.path)
        if self._writer is not None:
            try:
                self._writer.close({k: getattr(log, k) for k in self.cls.META_FIELDS},
                                   log.meta)
            except BaseException as exc:  # noqa: BLE001 - reported with the log attached
                err = LogWriteError(f"cannot write the log {self.path}: {exc}")
                err.log = log  # type: ignore[attr-defined]
                raise err from exc
        return log


def _with_rows(head: Log, rows: np.ndarray, contiguous: bool = False) -> Log:
    """``head``'s scalars with the arrays of ``rows`` (views, or ``contiguous`` copies)."""
    cls = type(head)
    values = {f.name: getattr(head, f.name) for f in fields(cls) if f.name != "stats"}
    values.update({k: np.ascontiguousarray(rows[k]) if contiguous else rows[k]
                   for k in cls.ARRAY_FIELDS})
    values["meta"] = dict(head.meta)
    return cls(**values)
