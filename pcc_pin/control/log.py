"""The loops' logs, both formats in one place: :class:`Log` (one row per control tick) and
:class:`HardwareLog` (plus the wall clock's timing and the pressures sent), written as an
``.npz`` (:meth:`Log.save`) or streamed while they grow (:class:`LogStream`), read back by
:meth:`Log.load` or, as whichever class the file holds, :func:`load_log`.

:class:`~pcc_pin.hardware.log.TickRecorder` fills them during a hardware run;
:class:`~pcc_pin.control.runstats.RunStats` keeps a run's summary statistics in bounded memory.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.lib import format as npy

from ..errors import InputError
from ..model.charts import Chart, chart_for
from ..model.layout import Layout
from .runstats import RunStats

__all__ = ["HardwareLog", "Log", "LogStream", "load_log"]

_ARRAYS = ("t", "q", "dq", "q_des", "dq_des", "tip", "tip_des", "tau_a", "force")
_EXTRA = ("wall", "period", "compute", "missed", "pressures", "saturated")


@dataclass
class Log:
    """One row per control tick: time [s], configurations [rad], tips [m], moments [N m],
    the momentum observer's tip ``force`` (T, 3) [N, world] (NaN where none ran; logs
    written before it existed read back with NaN)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_des: np.ndarray
    dq_des: np.ndarray
    tip: np.ndarray
    tip_des: np.ndarray
    tau_a: np.ndarray
    n_segments: int
    coordinates: str
    lengths: np.ndarray
    base: np.ndarray
    wall_time: float = 0.0
    meta: dict = field(default_factory=dict)
    force: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def layout(self) -> Layout:
        """The layout of the logged ``q``: twisting if ``meta["twist"]`` (the recorder of a
        twisting arm sets it), extensible when a coordinate per segment is left over."""
        twist = bool(self.meta.get("twist", False))
        per = self.q.shape[1] // self.n_segments if self.q.ndim == 2 else 2
        return Layout(self.n_segments, per - twist == 3, twist)

    @property
    def chart(self) -> Chart:
        """The chart of the logged ``q`` (:attr:`layout`)."""
        lay = self.layout
        return chart_for(self.coordinates, self.n_segments, lay.extensible, lay.twist)

    @property
    def tip_error(self) -> np.ndarray:
        """``|tip - tip_des|`` per tick [m]."""
        return np.linalg.norm(self.tip - self.tip_des, axis=1)

    @property
    def real_time_factor(self) -> float:
        """Simulated time over wall time."""
        span = float(self.t[-1] - self.t[0]) if self.t.size > 1 else 0.0
        return span / self.wall_time if self.wall_time > 0 else math.inf

    def window(self, t0: float, t1: float = math.inf) -> np.ndarray:
        """Boolean mask of the ticks with ``t0 <= t <= t1``."""
        return (self.t >= t0) & (self.t <= t1)

    #: Per-tick arrays and scalar metadata (with their types) that :meth:`save` writes;
    #: subclasses with more fields extend these.
    ARRAY_FIELDS: ClassVar[tuple[str, ...]] = _ARRAYS
    META_FIELDS: ClassVar[dict[str, Any]] = {"n_segments": int, "coordinates": str,
                                             "wall_time": float}

    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` (loadable with :meth:`load`)."""
        path = Path(path)
        np.savez_compressed(path, **{k: getattr(self, k) for k in self.ARRAY_FIELDS},
                            **{k: getattr(self, k) for k in self.META_FIELDS},
                            lengths=self.lengths, base=self.base,
                            **({"twist": True} if self.meta.get("twist") else {}))
        return path

    @classmethod
    def load(cls, path: str | Path) -> Log:
        """Read a log written by :meth:`save` (``.npz``) or streamed by :class:`LogStream`
        (the format is recognised from the file's first bytes); a missing or foreign file is a
        clear error. A stream cut short (the process died) reads back to its last complete
        chunk, with ``meta["incomplete"] = True``."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"log file {str(path)!r} does not exist")
        try:
            with open(path, "rb") as f:
                if f.read(len(npy.MAGIC_PREFIX)) == npy.MAGIC_PREFIX:
                    f.seek(0)
                    return cls._from_stream(f)
            with np.load(path) as z:
                return cls(**{k: _column(z, k) for k in cls.ARRAY_FIELDS},
                           **{k: kind(z[k]) for k, kind in cls.META_FIELDS.items()},
                           lengths=z["lengths"], base=z["base"],
                           meta={"twist": True} if "twist" in z.files else {})
        except (KeyError, ValueError, OSError, TypeError) as exc:
            # numpy reads any other file as pickled data and says how to unpickle it: no
            reason = ("not a NumPy .npz or log stream" if "pickle" in str(exc)
                      else str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
            raise InputError(f"{str(path)!r} is not a {cls.__name__} file (a closed-loop "
                             f".npz or a hardware log): {reason}") from exc

    @classmethod
    def _from_stream(cls, f: Any) -> Log:
        """The log in an open :class:`LogStream` file (see its format)."""
        header = _read_json(f)
        if header.get("format") != LogStream.FORMAT:
            raise ValueError("no pcc-pin log stream header")
        descr = [tuple(d[:2]) + ((tuple(d[2]),) if len(d) > 2 else ()) for d in header["dtype"]]
        chunks, trailer = [np.zeros(0, npy.descr_to_dtype(descr))], None
        while True:
            try:
                a = npy.read_array(f, allow_pickle=False)
            except ValueError:  # end of file, or a chunk cut short: keep what is complete
                break
            if a.dtype == np.uint8:
                trailer = json.loads(a.tobytes().decode("utf-8"))
                break
            chunks.append(a)
        rows = np.concatenate(chunks)
        values = {**header["fields"], **(trailer or {}).get("fields", {})}
        meta = {**header.get("meta", {}), **(trailer or {}).get("meta", {})}
        if trailer is None:
            meta["incomplete"] = True
        return cls(**{k: np.ascontiguousarray(_column(rows, k)) for k in cls.ARRAY_FIELDS},
                   **{k: kind(values[k]) for k, kind in cls.META_FIELDS.items() if k in values},
                   lengths=np.array(header["lengths"], float),
                   base=np.array(header["base"], float), meta=meta)


def _column(source: Any, name: str) -> np.ndarray:
    """``source[name]`` (an ``.npz`` or a structured array); a ``force`` column absent from
    a log written before it existed: NaN rows (no observer ran)."""
    names = getattr(source, "files", None) or source.dtype.names
    if name == "force" and name not in names:
        return np.full((len(source["t"]), 3), math.nan)
    return source[name]


def _read_json(f: Any) -> dict:
    a = npy.read_array(f, allow_pickle=False)
    if a.dtype != np.uint8 or a.ndim != 1:
        raise ValueError("expected a JSON record (a uint8 array)")
    return json.loads(a.tobytes().decode("utf-8"))


def _json_array(record: dict) -> np.ndarray:
    return np.frombuffer(json.dumps(record, default=str).encode("utf-8"), dtype=np.uint8)


class LogStream:
    """A log written while it grows: crash-safe, in constant memory; :meth:`Log.load` reads it.

    Format: numpy's own ``.npy`` format (``numpy.lib.format``), several arrays one after
    the other in one file:

    1. a header, a ``uint8`` array holding UTF-8 JSON: ``{"format": "pcc-pin log stream",
       "version": 1, "class": ..., "dtype": [...], "fields": {scalars known at the start},
       "lengths": [...], "base": [[...]], "meta": {...}}``;
    2. chunks: structured arrays of ``dtype`` (one field per per-tick array, one row per
       tick), each appended and flushed to the operating system by :meth:`write`;
    3. at a clean end, a trailer: ``uint8`` JSON ``{"fields": {...}, "meta": {...}}`` with what
       is known only then (``wall_time``, a stop reason, ...).

    A process that dies loses only what it had not written: the file reads back to its last
    complete chunk. Everything but the trailer is flushed to the operating system at once;
    :meth:`close` also syncs it to the disk.

    Args:
        path: the file (created, or truncated).
        dtype: the rows' structured dtype.
        log: a log of the class and with the scalar fields to record (its arrays are ignored).
    """

    FORMAT = "pcc-pin log stream"

    def __init__(self, path: str | Path, dtype: np.dtype, log: Log) -> None:
        self.path = Path(path)
        self.dtype = np.dtype(dtype)
        self._f = open(self.path, "wb")  # noqa: SIM115 - closed by close()
        fields = {k: getattr(log, k) for k in type(log).META_FIELDS}
        self._write(_json_array({
            "format": self.FORMAT, "version": 1, "class": type(log).__name__,
            "dtype": npy.dtype_to_descr(self.dtype), "fields": fields,
            "lengths": np.asarray(log.lengths).tolist(), "base": np.asarray(log.base).tolist(),
            "meta": log.meta}))

    def _write(self, a: np.ndarray) -> None:
        npy.write_array(self._f, a, allow_pickle=False)
        self._f.flush()

    def write(self, rows: np.ndarray) -> None:
        """Append one chunk of rows (a structured array of :attr:`dtype`)."""
        if rows.dtype != self.dtype:
            raise InputError(f"rows must have the stream's dtype {self.dtype}, got {rows.dtype}")
        self._write(rows)

    def close(self, fields: dict | None = None, meta: dict | None = None) -> None:
        """Write the trailer (scalar ``fields`` known at the end, ``meta``), sync, close."""
        if self._f.closed:
            return
        try:
            self._write(_json_array({"fields": fields or {}, "meta": meta or {}}))
            os.fsync(self._f.fileno())
        finally:
            self._f.close()


@dataclass
class HardwareLog(Log):
    """:class:`Log` plus, per tick: ``wall`` start [s] since the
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

    def squared_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """Per tick: the squared tip error [m^2] and the mean squared configuration error
        [rad^2] (on the curvature vectors ``theta (cos phi, sin phi)``: in ``phi_theta``
        phi is meaningless when straight)."""
        if not self.t.size:
            return np.zeros(0), np.zeros(0)
        chart = self.chart
        q, qd = chart.to_curvature(self.q), chart.to_curvature(self.q_des)
        return self.tip_error ** 2, np.mean((q - qd) ** 2, axis=1)

    def tracking_rms(self, t0: float = -math.inf) -> dict[str, float]:
        """RMS tip error [m] and RMS configuration error [rad] over the ticks with
        ``t >= t0`` [s] (default: all; see :meth:`squared_errors`)."""
        tip2, q2 = self.squared_errors()
        m = self.t >= t0
        if not m.any():
            return {"tip": math.nan, "q": math.nan}
        return {"tip": float(np.sqrt(np.mean(tip2[m]))), "q": float(np.sqrt(np.mean(q2[m])))}

    def rms_window(self) -> tuple[float, str]:
        """Start of the summary's RMS window [s] and why there (``meta["rms_window"]``, set
        by the run; 0 and "the whole run" for a log without)."""
        w = self.meta.get("rms_window")
        if isinstance(w, (list, tuple)) and len(w) == 2:
            return float(w[0]), str(w[1])
        return 0.0, "the whole run"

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

    def _command_text(self, peak: float) -> str:
        """The peak command with its name and unit: pressure [bar], or what the loop's
        ``meta["command"]`` names (a tendon arm's motor angles [rad])."""
        name, _, unit = str(self.meta.get("command", "pressure [bar]")).partition(" [")
        return f"{name} {peak:.3f} {unit.rstrip(']')}"

    def summary(self, stop_reason: bool = True) -> str:
        """Timing table, tracking RMS (over the run's window, then the whole run), pressures,
        and the stop reason if any (``stop_reason=False``: not that line; the CLI prints the
        reason as its error line)."""
        st = self.run_stats()
        r, whole = st.tracking_rms(window=True), st.tracking_rms()
        t0, why = self.rms_window()
        peak = st.peak_pressure if st.peak_pressure > -math.inf else math.nan
        sat = 100 * st.saturated_ticks / st.ticks if st.ticks else 0.0
        end = f"{st.t_last:.4g}" if st.ticks else "end"
        window = (f"tracking RMS over [{t0:g}, {end}] s ({why}): tip {1e3 * r['tip']:.2f} mm, "
                  f"q {r['q']:.4f} rad; whole run: tip {1e3 * whole['tip']:.2f} mm"
                  if t0 > 0 else f"tracking RMS: tip {1e3 * whole['tip']:.2f} mm, "
                  f"q {whole['q']:.4f} rad")
        if t0 > 0 and not st.window_ticks:
            window = (f"tracking RMS: none from {t0:g} s ({why}): the run ended first; "
                      f"whole run: tip {1e3 * whole['tip']:.2f} mm")
        lines = [self.timing_table(),
                 f"{window}; peak {self._command_text(peak)}; saturated {sat:.1f} % of ticks"]
        if self.stop_reason and stop_reason:
            lines.append(f"stopped: {self.stop_reason}")
        if self.meta.get("incomplete"):
            lines.append("log incomplete: the process ended without closing it (rows up to "
                         "its last complete chunk)")
        return "\n".join(lines)


def load_log(path: str | Path) -> Log:
    """A log file of any kind, as its class: a :class:`HardwareLog` for a hardware log
    (streamed by the loop, or an ``.npz`` with its pressures and timing), else the closed
    loop's :class:`Log`.

    Raises:
        InputError: a missing or foreign file.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"log file {str(path)!r} does not exist")
    cls: type[Log] = Log
    try:
        with open(path, "rb") as f:
            if f.read(len(npy.MAGIC_PREFIX)) == npy.MAGIC_PREFIX:  # a stream: its header
                f.seek(0)
                if _read_json(f).get("class") == "HardwareLog":
                    cls = HardwareLog
            elif zipfile.is_zipfile(path):
                with np.load(path) as z:
                    if {"pressures", "period"} <= set(z.files):
                        cls = HardwareLog
    except (ValueError, OSError, UnicodeDecodeError, AttributeError):
        pass  # Log.load says what is wrong with it
    return cls.load(path)
