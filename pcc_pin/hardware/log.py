"""The hardware loop's log: :class:`HardwareLog` (the closed loop's log plus timing and
pressures per tick) and its statistics (timing table, tracking RMS, summary)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..control.closed_loop import Log

__all__ = ["HardwareLog"]

_EXTRA = ("wall", "period", "compute", "missed", "pressures", "saturated")


@dataclass
class HardwareLog(Log):
    """:class:`~pcc_pin.control.closed_loop.Log` plus, per tick: ``wall`` start [s] since the
    loop's start, ``period`` [s] since the previous tick's start (NaN for the first),
    ``compute`` [s] from the tick's start to the send returning, ``missed`` (the work ended
    after the next deadline), ``pressures`` (T, m) [bar] sent, ``saturated`` (T, n)."""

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

    ARRAY_FIELDS: ClassVar[tuple[str, ...]] = Log.ARRAY_FIELDS + _EXTRA
    META_FIELDS: ClassVar[dict[str, Any]] = {**Log.META_FIELDS, "rate_hz": float,
                                             "realtime": bool, "stop_reason": str,
                                             "skipped": int}

    # -------------------------------------------------------------------- statistics
    def timing(self) -> dict[str, float]:
        """Loop timing [s]: median/p99/max period and compute time, jitter (std of the
        period), misses (count)."""
        per = self.period[np.isfinite(self.period)]
        comp = self.compute

        def q(a: np.ndarray, p: float) -> float:
            return float(np.percentile(a, p)) if a.size else math.nan

        return {"period_median": q(per, 50), "period_p99": q(per, 99),
                "period_max": float(per.max()) if per.size else math.nan,
                "jitter": float(per.std()) if per.size else math.nan,
                "compute_median": q(comp, 50), "compute_p99": q(comp, 99),
                "compute_max": float(comp.max()) if comp.size else math.nan,
                "misses": int(self.missed.sum()), "skipped": int(self.skipped),
                "ticks": int(self.t.size)}

    def tracking_rms(self) -> dict[str, float]:
        """RMS tip error [m] and RMS configuration error [rad] over the log (in
        ``phi_theta`` on the curvature vectors ``theta (cos phi, sin phi)``, where phi is
        meaningless when straight)."""
        if not self.t.size:
            return {"tip": math.nan, "q": math.nan}
        q, qd = self.q, self.q_des
        if self.coordinates == "phi_theta":
            def xy(a: np.ndarray) -> np.ndarray:
                return np.concatenate([a[:, 1::2] * np.cos(a[:, 0::2]),
                                       a[:, 1::2] * np.sin(a[:, 0::2])], axis=1)
            q, qd = xy(q), xy(qd)
        return {"tip": float(np.sqrt(np.mean(self.tip_error ** 2))),
                "q": float(np.sqrt(np.mean((q - qd) ** 2)))}

    def timing_table(self) -> str:
        s = self.timing()
        nominal = 1e3 / self.rate_hz if self.rate_hz else math.nan
        mode = "real time" if self.realtime else "as fast as possible (not real time)"
        miss = s["misses"] / s["ticks"] * 100 if s["ticks"] else 0.0
        return "\n".join([
            f"loop timing: {self.rate_hz:g} Hz ({nominal:.3f} ms), {s['ticks']} ticks, {mode}",
            "  [ms]          median      p99      max",
            f"  period      {1e3 * s['period_median']:8.3f} {1e3 * s['period_p99']:8.3f} "
            f"{1e3 * s['period_max']:8.3f}",
            f"  compute     {1e3 * s['compute_median']:8.3f} {1e3 * s['compute_p99']:8.3f} "
            f"{1e3 * s['compute_max']:8.3f}",
            f"  jitter (std) {1e3 * s['jitter']:.3f} ms; deadline misses {s['misses']} "
            f"({miss:.2f} %), periods skipped {s['skipped']}"])

    def summary(self) -> str:
        """Timing table, tracking RMS, pressures, and the stop reason if any."""
        r = self.tracking_rms()
        peak = float(self.pressures.max()) if self.pressures.size else math.nan
        sat = 100 * float(self.saturated.any(axis=1).mean()) if self.saturated.size else 0.0
        lines = [self.timing_table(),
                 f"tracking RMS: tip {1e3 * r['tip']:.2f} mm, q {r['q']:.4f} rad; "
                 f"peak pressure {peak:.3f} bar; saturated {sat:.1f} % of ticks"]
        if self.stop_reason:
            lines.append(f"stopped: {self.stop_reason}")
        return "\n".join(lines)
