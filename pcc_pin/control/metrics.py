"""Figures of merit of a closed-loop log."""

from __future__ import annotations

import math

import numpy as np

from .log import Log


def default_settle(log: Log) -> float:
    """Start [s] of the window figures of merit are taken over by default: 10 s after the
    log's start (the paper's lemniscate blends in over 5 s and settles within a few more),
    or half the log if it is shorter than 20 s."""
    if not log.t.size:
        return 0.0
    span = float(log.t[-1] - log.t[0])
    return float(log.t[0]) + (10.0 if span >= 20.0 else 0.5 * span)


def settling_time(log: Log, threshold: float) -> float:
    """The first time [s] after which the tip error stays below ``threshold`` [m]; NaN if
    the error ends above it (printed "never" by :func:`format_table`)."""
    above = np.nonzero(log.tip_error > threshold)[0]
    if above.size == 0:
        return float(log.t[0])
    return float(log.t[above[-1] + 1]) if above[-1] + 1 < log.t.size else math.nan


def tracking_table(log: Log, settle: float | None = None) -> dict[str, float]:
    """Tip RMS and max error over ``[settle, end]`` [mm] (default :func:`default_settle`),
    the times after which the error stays below 1 cm and 1 mm [s], the peak moment and the
    real-time factor. The error is against the reference the loop was given (a tip target is
    blended in from the start)."""
    err = log.tip_error
    settle = default_settle(log) if settle is None else settle
    m = log.window(settle)
    return {
        "tip RMS error [mm]": float(np.sqrt(np.mean(err[m] ** 2)) * 1e3) if m.any() else math.nan,
        "max error [mm]": float(err[m].max() * 1e3) if m.any() else math.nan,
        "time to 1 cm [s]": settling_time(log, 0.01),
        "time to 1 mm [s]": settling_time(log, 0.001),
        "peak moment [N m]": float(np.abs(log.tau_a).max()),
        "real-time factor": log.real_time_factor,
    }


def segment_rms(log: Log, after: float = 2.0) -> np.ndarray:
    """Per-coordinate RMS of ``q - q_des`` for ``t >= after`` [rad; m for an extensible
    segment's ``delta_L``], shape (nq,), ``q`` under the names of ``q_des`` (``chart.align``:
    one shape, one name); NaN (no warning) if the log ends before ``after``."""
    m = log.window(after)
    if not m.any():
        return np.full(log.q.shape[1], math.nan)
    q = log.chart.align(log.q[m], log.dq[m], log.q_des[m])[0]
    e = log.chart.difference(q, log.q_des[m])
    return np.sqrt(np.mean(e ** 2, axis=0))


def format_table(rows: dict[str, dict[str, float]]) -> str:
    """A plain-text table: one column per run, one row per figure; a settling time never
    reached reads "never", a figure with no data "-"."""
    names = list(rows)
    keys = list(next(iter(rows.values())))
    w = max(len(k) for k in keys)

    def cell(key: str, value: float) -> str:
        if math.isnan(value):
            return f"{'never' if key.startswith('time to') else '-':>16}"
        return f"{value:>16.4g}"

    lines = [" " * w + "  " + "  ".join(f"{n:>16}" for n in names)]
    for k in keys:
        lines.append(f"{k:<{w}}  " + "  ".join(cell(k, rows[n][k]) for n in names))
    return "\n".join(lines)
