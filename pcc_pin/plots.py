"""PNG figures of a closed-loop or hardware log (the paper's Figs. 4-6 and the rig's own).

:func:`plot_log` writes, for any :class:`~pcc_pin.control.log.Log`:

- ``phi.png``, ``theta.png``: the configuration in the paper's ``(phi, theta)`` (whatever the
  log's coordinates), estimated (solid) against desired (dashed, on top), per segment; the
  desired is drawn continuous in time and the estimate under the name nearest it
  (:func:`phi_theta_history`: one shape, one name), with gaps where a segment is straight (phi is
  undefined) or sweeps past straight (phi turns by up to pi within a sample) instead of
  vertical lines; ``elongation.png`` (``delta_L`` [mm]) when the log's arm is extensible;
- ``tip.png``: tip against target in three views (x-y, x-z, y-z) [m];
- ``error.png``: tip error [mm] on a log scale, with the RMS window shaded and its RMS, and
  each segment's shape error ``|c_i - c_d,i|`` [rad] (:func:`shape_error`);
- ``moments.png``: the segment moments ``tau_a`` [N m];

and, for a hardware log (one with ``pressures`` and ``period``), ``pressures.png`` (every
chamber [bar]) and ``timing.png`` (histogram of the loop period, deadline misses).

Figures are drawn on :class:`matplotlib.figure.Figure` directly: no pyplot, so the process's
matplotlib backend is left alone.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .control.log import Log
from .control.metrics import default_settle
from .model.charts import PhiThetaChart, convert, get_chart

__all__ = ["phi_theta_history", "plot_log", "shape_error"]

DPI = 110

#: phi jumps above this [rad] between two samples are drawn as gaps: a segment passing near
#: straight turns phi by up to pi within a sample (phi means nothing there).
PHI_BREAK = 0.25 * math.pi
#: Below this bend [rad] phi is not drawn (undefined when straight).
STRAIGHT = 1e-3


def phi_theta_history(q: np.ndarray, coordinates: str,
                      reference: np.ndarray | None = None) -> np.ndarray:
    """A (T, 2n) history ``q`` in ``(phi, theta)`` under the package's naming rule
    (:func:`~pcc_pin.model.conversions.rename`).

    Without ``reference``: continuous in time, each row named nearest the previous one (the
    first row keeps its own name when ``coordinates`` is ``phi_theta``, else ``theta >= 0``).
    With ``reference`` (a (T, 2n) history already in ``(phi, theta)``, e.g. the desired one):
    each row named nearest the reference's row, so a shape and its reference are drawn with
    the same name, never as ``(phi, theta)`` against ``(phi + pi, -theta)``.
    """
    q = np.asarray(q, dtype=float)
    c = get_chart(coordinates).to_curvature(q)
    chart = PhiThetaChart()
    if reference is not None:
        return chart.from_curvature(c, previous=np.asarray(reference, dtype=float))
    out = np.empty_like(c)
    # the first row in its own name when the log is in (phi, theta), else theta >= 0
    prev = convert(q[0], q[0], q[0], coordinates, "phi_theta")[0] if len(q) else None
    for k, row in enumerate(c):
        prev = out[k] = chart.from_curvature(row, previous=prev)
    return out


def shape_error(q: np.ndarray, q_des: np.ndarray, coordinates: str) -> np.ndarray:
    r"""Per segment the distance of the curvature vectors of ``q`` and ``q_des`` ((T, 2n)
    bending coordinates) [rad], the shape error, the same under any name of either shape:

    .. math:: e_i = |c_i - c_{d,i}| = \sqrt{\theta_i^2 + \theta_{d,i}^2
              - 2 \theta_i \theta_{d,i} \cos(\phi_i - \phi_{d,i})},
              \qquad c = \theta (\cos\phi, \sin\phi).

    Shape (T, n)."""
    chart = get_chart(coordinates)
    e = chart.to_curvature(np.asarray(q, float)) - chart.to_curvature(np.asarray(q_des, float))
    return np.hypot(e[:, 0::2], e[:, 1::2])


def _figure(width: float, height: float, rows: int = 1, cols: int = 1) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.subplots(rows, cols, squeeze=rows * cols == 1)


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def _broken(y: np.ndarray, jump: float) -> np.ndarray:
    """``y`` with NaN inserted where it jumps by more than ``jump`` (no vertical lines)."""
    y = np.array(y, dtype=float)
    y[1:][np.abs(np.diff(y)) > jump] = np.nan
    return y


def _per_segment(log: Log, curves: list[tuple[np.ndarray, np.ndarray]], ylabel: str,
                 what: str, path: Path) -> Path:
    """One figure of each segment's estimated (solid) and desired (dashed) ``curves``."""
    fig, ax = _figure(7.5, 3.6)
    for i, (a, d) in enumerate(curves):
        ax.plot(log.t, a, lw=1.2, label=f"segment {i + 1}")
        ax.plot(log.t, d, "--", color="k", lw=0.9, alpha=0.8, zorder=3,
                label="desired" if i == 0 else None)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(f"{what} per segment: estimated (solid) and desired (dashed)")
    ax.legend(fontsize=7, ncol=log.n_segments + 1, loc="best")
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def _configuration(log: Log, out: Path, prefix: str) -> list[Path]:
    lay = log.layout
    q_des = phi_theta_history(lay.bending(log.q_des), log.coordinates)
    q = phi_theta_history(lay.bending(log.q), log.coordinates, reference=q_des)
    paths = []
    for k, name in enumerate(("phi", "theta")):
        curves = []
        for i in range(log.n_segments):
            a, d = q[:, 2 * i + k], q_des[:, 2 * i + k]
            if k == 0:  # phi means nothing when straight, and sweeps fast near it
                a = _broken(np.where(np.abs(q[:, 2 * i + 1]) < STRAIGHT, np.nan, a), PHI_BREAK)
                d = _broken(np.where(np.abs(q_des[:, 2 * i + 1]) < STRAIGHT, np.nan, d),
                            PHI_BREAK)
            curves.append((a, d))
        paths.append(_per_segment(log, curves, f"{name} [rad]", name,
                                  out / f"{prefix}{name}.png"))
    if lay.extensible:
        e, e_des = 1e3 * lay.elongation(log.q), 1e3 * lay.elongation(log.q_des)
        paths.append(_per_segment(log, list(zip(e.T, e_des.T)), "delta_L [mm]", "elongation",
                                  out / f"{prefix}elongation.png"))
    return paths


def _tip(log: Log, out: Path, prefix: str) -> Path:
    fig, axes = _figure(11, 3.8, 1, 3)
    for ax, (a, b) in zip(axes[0], ((0, 1), (0, 2), (1, 2))):
        ax.plot(log.tip_des[:, a], log.tip_des[:, b], "k--", lw=1, zorder=3, label="target")
        ax.plot(log.tip[:, a], log.tip[:, b], lw=1, label="tip")
        ax.set_xlabel(f"{'xyz'[a]} [m]")
        ax.set_ylabel(f"{'xyz'[b]} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle("tip (solid) and target (dashed), world frame")
    return _save(fig, out / f"{prefix}tip.png")


def _error(log: Log, out: Path, prefix: str, settle: float) -> Path:
    """Tip error [mm] (top) and each segment's shape error (:func:`shape_error`, bottom), on
    log scales."""
    fig, axes = _figure(7.5, 5.6, 2, 1)
    ax = axes[0][0]
    err = log.tip_error * 1e3
    t = log.t
    shown = t > t[0]  # the first sample is the start: no error to speak of yet
    ax.semilogy(t[shown], np.maximum(err[shown], 1e-12), lw=1)
    m = log.window(settle)
    if m.any():
        rms = float(np.sqrt(np.mean(err[m] ** 2)))
        ax.axvspan(settle, float(t[-1]), color="tab:green", alpha=0.12,
                   label=f"RMS window [{settle:g}, {float(t[-1]):g}] s: {rms:.3g} mm")
        ax.axhline(rms, color="tab:green", lw=1, ls=":")
        positive = err[m][err[m] > 0]
        if positive.size:  # the axis spans what the window shows, not round-off near 0
            ax.set_ylim(bottom=0.5 * float(np.percentile(positive, 1)))
        ax.legend(fontsize=8, loc="upper right")
    ax.set_ylabel("tip error [mm]")
    ax.set_title("tip error |tip - target|")
    ax.grid(True, which="both", alpha=0.3)
    lay = log.layout
    shape = shape_error(lay.bending(log.q), lay.bending(log.q_des), log.coordinates)
    ax = axes[1][0]
    for i in range(log.n_segments):
        ax.semilogy(t[shown], np.maximum(shape[shown, i], 1e-12), lw=1,
                    label=f"segment {i + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("shape error [rad]")
    ax.set_title("shape error |c_i - c_d,i|, c = theta (cos phi, sin phi): the same under "
                 "any name", fontsize=9)
    ax.legend(fontsize=7, ncol=log.n_segments)
    ax.grid(True, which="both", alpha=0.3)
    return _save(fig, out / f"{prefix}error.png")


def _moments(log: Log, out: Path, prefix: str) -> Path:
    fig, ax = _figure(7.5, 3.2)
    for i in range(log.n_segments):
        line, = ax.plot(log.t, log.tau_a[:, 2 * i], lw=1, label=f"segment {i + 1}: x")
        ax.plot(log.t, log.tau_a[:, 2 * i + 1], ":", color=line.get_color(), lw=1,
                label=f"segment {i + 1}: y")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("moment [N m]")
    ax.set_title("segment moments tau_a (x, y in S_{i-1})")
    ax.legend(fontsize=7, ncol=min(4, 2 * log.n_segments))
    ax.grid(True, alpha=0.3)
    return _save(fig, out / f"{prefix}moments.png")


def _pressures(log: Log, pressures: np.ndarray, out: Path, prefix: str) -> Path:
    """One panel per segment when the chambers divide evenly (numbered segment by segment)."""
    m = pressures.shape[1]
    n = log.n_segments if m % max(log.n_segments, 1) == 0 else 1
    per = m // n
    fig, axes = _figure(7.5, 1.2 + 1.6 * n, n, 1)
    for i in range(n):
        ax = axes[i][0]
        for j in range(per):
            ax.plot(log.t, pressures[:, i * per + j], lw=1, label=f"chamber {i * per + j}")
        ax.set_ylabel("pressure [bar]")
        if n > 1:
            ax.set_title(f"segment {i + 1}", fontsize=9)
        ax.legend(fontsize=7, ncol=1 if n > 1 else min(6, per),
                  **({"loc": "center left", "bbox_to_anchor": (1.0, 0.5)} if n > 1 else {}))
        ax.grid(True, alpha=0.3)
    axes[-1][0].set_xlabel("t [s]")
    fig.suptitle("chamber pressures sent")
    return _save(fig, out / f"{prefix}pressures.png")


def _timing(period: np.ndarray, missed: np.ndarray, rate_hz: float, out: Path,
            prefix: str) -> Path:
    fig, ax = _figure(7.5, 3.2)
    ms = 1e3 * period[np.isfinite(period)]
    if ms.size:
        ax.hist(ms, bins=min(100, max(10, ms.size // 20)), log=True)
    if rate_hz > 0:
        ax.axvline(1e3 / rate_hz, color="k", ls="--", lw=1, label=f"nominal {1e3 / rate_hz:g} ms")
        ax.legend(fontsize=8)
    worst = f", worst {ms.max():.3g} ms" if ms.size else ""
    ax.set_title(f"loop period: {int(np.sum(missed))} deadline misses of {missed.size} ticks"
                 f"{worst}")
    ax.set_xlabel("period [ms]")
    ax.set_ylabel("ticks")
    ax.grid(True, alpha=0.3)
    return _save(fig, out / f"{prefix}timing.png")


def plot_log(log: Log, out_dir: str | Path, prefix: str = "",
             settle: float | None = None) -> list[Path]:
    """Write the figures of the module docstring into ``out_dir``; return their paths.

    Args:
        settle: start of the RMS window [s] (default :func:`~pcc_pin.control.metrics.
            default_settle` of the log).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    settle = default_settle(log) if settle is None else float(settle)
    paths = _configuration(log, out, prefix)
    paths += [_tip(log, out, prefix), _error(log, out, prefix, settle), _moments(log, out, prefix)]
    pressures = getattr(log, "pressures", None)
    if pressures is not None and np.size(pressures):
        paths.append(_pressures(log, np.asarray(pressures), out, prefix))
    period = getattr(log, "period", None)
    if period is not None and np.size(period):
        paths.append(_timing(np.asarray(period), np.asarray(log.missed),
                             float(getattr(log, "rate_hz", 0.0)), out, prefix))
    return paths


def contact_figures(log: str | Path, out_dir: str | Path, prefix: str = "") -> list[Path]:
    """``contacts.png`` (:func:`contact_forces`) in ``out_dir`` of the contact record
    ``log`` itself, or of the one kept beside the log ``log``
    (``ContactRecord.beside``); none if there is neither."""
    from .sim.contact_log import ContactRecord

    path = ContactRecord.find(log)
    if path is None:
        return []
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    return [contact_forces(ContactRecord.load(path), Path(out_dir) / f"{prefix}contacts.png")]


def contact_forces(record: dict[str, np.ndarray], path: str | Path) -> Path:
    """A figure of a contact record (``ContactRecord.arrays()`` or ``.load``): the total
    normal and friction force [N] per obstacle over time, and the largest penetration [mm]."""
    fig, axes = _figure(8, 5, rows=2)
    a, b = axes[:, 0]
    t, ticks = record["time"], record["ticks"]
    for j in np.unique(record["obstacle"]):
        rows = record["obstacle"] == j
        N = np.zeros(len(ticks))
        F = np.zeros(len(ticks))
        idx = np.searchsorted(ticks, t[rows])
        np.add.at(N, idx, record["normal_force"][rows])
        np.add.at(F, idx, np.linalg.norm(record["friction_force"][rows], axis=1))
        name = f"obstacle {j}" if j >= 0 else f"segment {-j}"  # self-contact: -segment
        a.plot(ticks, N, label=f"{name}: normal")
        a.plot(ticks, F, "--", label=f"{name}: friction")
    depth = np.zeros(len(ticks))
    np.maximum.at(depth, np.searchsorted(ticks, t), record["penetration"] * 1e3)
    b.plot(ticks, depth, color="k")
    a.set_ylabel("contact force [N]")
    b.set_ylabel("largest penetration [mm]")
    b.set_xlabel("t [s]")
    if len(t):
        a.legend(fontsize=7)
    return _save(fig, Path(path))
