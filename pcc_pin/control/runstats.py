"""Statistics of a hardware run in bounded memory: timing percentiles from log-spaced
histograms, tracking RMS over the run and over its window, pressures (see
:class:`RunStats`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .log import HardwareLog

__all__ = ["RunStats"]

_PER_DECADE, _LO_DECADE, _DECADES = 2000, -7, 10  # the time histograms' bins: 1e-7 .. 1e3 s
_EDGES = np.logspace(_LO_DECADE, _LO_DECADE + _DECADES, _DECADES * _PER_DECADE + 1)  # [s]


def _time_counts(seconds: np.ndarray) -> np.ndarray:
    """Counts of ``seconds`` (finite, > 0) in the bins of :data:`_EDGES` (O(n): log-spaced;
    np.histogram on 20000 edges would cost the loop ~0.4 ms per chunk)."""
    k = np.floor((np.log10(np.maximum(seconds, 1e-300)) - _LO_DECADE) * _PER_DECADE)
    k = np.clip(k, 0, _EDGES.size - 2).astype(np.intp)
    return np.bincount(k, minlength=_EDGES.size - 1)


class RunStats:
    """Timing, tracking and pressure statistics of a run, accumulated chunk by chunk.

    Memory is constant: counts and sums, plus two histograms (period, compute time) whose
    log-spaced bins give the percentiles to 0.12 % (within the exact minimum and maximum);
    maxima are exact. The tracking RMS is kept over the whole run and over the ticks with
    ``t >= rms_from`` [s] (the window the summary reports: the start-up transient left out).
    """

    def __init__(self, rms_from: float = 0.0) -> None:
        self.rms_from = float(rms_from)
        self.t_last = -math.inf  # the latest tick's t [s]
        self.window_ticks = 0
        self.tip_sq_w = self.q_sq_w = 0.0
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
        tip2, q2 = log.squared_errors()
        self.tip_sq += float(tip2.sum())
        self.q_sq += float(q2.sum())
        self.t_last = max(self.t_last, float(log.t.max()))
        w = log.t >= self.rms_from
        self.window_ticks += int(w.sum())
        self.tip_sq_w += float(tip2[w].sum())
        self.q_sq_w += float(q2[w].sum())
        if log.pressures.size:
            self.peak_pressure = max(self.peak_pressure, float(np.abs(log.pressures).max()))
        self.saturated_ticks += int(log.saturated.any(axis=1).sum()) if log.saturated.size else 0

    @classmethod
    def of(cls, log: HardwareLog) -> RunStats:
        """The statistics of a whole log (the RMS window recorded in its ``meta``)."""
        s = cls(rms_from=log.rms_window()[0])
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

    def tracking_rms(self, window: bool = False) -> dict[str, float]:
        """RMS tip error [m] and configuration error [rad] (see
        :meth:`HardwareLog.tracking_rms`), over the run or (``window``) from ``rms_from``."""
        n, tip, q = ((self.window_ticks, self.tip_sq_w, self.q_sq_w) if window
                     else (self.ticks, self.tip_sq, self.q_sq))
        if not n:
            return {"tip": math.nan, "q": math.nan}
        return {"tip": math.sqrt(tip / n), "q": math.sqrt(q / n)}
