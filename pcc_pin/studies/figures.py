"""The ready studies' PNGs, drawn on :class:`matplotlib.figure.Figure` directly (no pyplot:
the process's matplotlib backend is left alone)."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .ready import ReadyStudy

DPI = 110
#: Colours of the statuses that are not a stable run.
MARKS = {"unstable": ("#d62728", "x"), "diverged": ("#d62728", "x"),
         "timeout": ("#7f7f7f", "s"), "error": ("#7f7f7f", "D"), "lost": ("#7f7f7f", "D")}


def _figure(width: float, height: float, cols: int = 1) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.subplots(1, cols)


def _plain(ax: Any, *axes: str) -> None:
    """Log axes labelled with plain numbers (no minor labels)."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    for name in axes:
        axis = getattr(ax, f"{name}axis")
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))
        axis.set_minor_formatter(NullFormatter())


def _counts(ax: Any) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))


def _title(fig: Any, text: str, width: int = 110) -> None:
    fig.suptitle("\n".join(textwrap.wrap(text, width)), fontsize=10)


def _edges(x: np.ndarray) -> np.ndarray:
    """Cell edges of log-spaced centres ``x`` (geometric midpoints)."""
    if x.size == 1:
        return np.array([x[0] / 1.2, x[0] * 1.2])
    mid = np.sqrt(x[1:] * x[:-1])
    return np.concatenate([[x[0] ** 2 / mid[0]], mid, [x[-1] ** 2 / mid[-1]]])


def _fmt(v: np.ndarray) -> str:
    v = sorted({float(f"{x:.3g}") for x in np.asarray(v, float)})
    return f"{v[0]:g}" if len(v) == 1 else f"{v[0]:g}-{v[-1]:g}"


def plot_gain_map(study: ReadyStudy, path: Path) -> Path:
    """Tip RMS per cell (log colour if it spans a decade), the cells not kept stable crossed,
    the line where the linearised sampled loop's spectral radius is 1, the default gains
    starred."""
    from matplotlib.colors import LogNorm
    from matplotlib.lines import Line2D

    d, rows = study.data, study.result.rows
    kp_s, kd_s = d["kp_scales"], d["kd_scales"]
    rms = np.full((kp_s.size, kd_s.size), np.nan)
    for r in rows:
        if r.stable:
            rms.flat[r.index] = r.tip_rms_mm
    fig, ax = _figure(7.6, 6.4)
    good = rms[np.isfinite(rms) & (rms > 0)]
    # log colours where the stable runs' RMS spans a decade or more, else linear
    wide = good.size and good.max() >= 10 * good.min()
    norm = LogNorm(good.min(), good.max()) if wide else None
    mesh = ax.pcolormesh(_edges(kd_s), _edges(kp_s), np.ma.masked_invalid(rms), norm=norm,
                         cmap="viridis", shading="flat")
    bar = fig.colorbar(mesh, ax=ax, label="tip RMS error of the stable runs [mm]")
    if wide:
        _plain(bar.ax, "y")
    off = np.ones(rms.shape)
    off[np.isfinite(rms)] = np.nan
    ax.pcolormesh(_edges(kd_s), _edges(kp_s), np.ma.masked_invalid(off), cmap="Greys",
                  vmin=0, vmax=4, shading="flat")
    ax.set_xscale("log")
    ax.set_yscale("log")
    _plain(ax, "x", "y")
    ax.set_xticks(kd_s)
    ax.set_yticks(kp_s)
    handles = []
    for status in ("unstable", "diverged", "timeout", "error", "lost"):
        pick = [r for r in rows if not r.stable and
                (r.status == status or (status == "unstable" and r.status == "ok"))]
        if pick:
            colour, marker = MARKS[status]
            x = [kd_s[r.index % kd_s.size] for r in pick]
            y = [kp_s[r.index // kd_s.size] for r in pick]
            ax.scatter(x, y, c=colour, marker=marker, s=60, zorder=3)
            name = ("simulated: ran, tip error above tolerance" if status == "unstable"
                    else f"simulated: {status}")
            handles.append(Line2D([], [], color=colour, marker=marker, ls="", label=name))
    ax.contour(d["margin_kd"], d["margin_kp"], d["margin"], levels=[1.0], colors="black",
               linewidths=1.8, zorder=4)
    handles.append(Line2D([], [], color="black", lw=1.8,
                          label="predicted boundary: stability_margin = 1"))
    ax.scatter([1.0], [1.0], marker="*", s=260, c="white", edgecolors="black", zorder=5)
    handles.append(Line2D([], [], color="white", marker="*", markeredgecolor="black", ms=14,
                          ls="", label=f"default_gains(arm, {d['rate_hz']:g})"))
    ax.set_xlim(d["margin_kd"][0], d["margin_kd"][-1])
    ax.set_ylim(d["margin_kp"][0], d["margin_kp"][-1])
    ax.set_xlabel(f"K_D / K_D,default   (K_D,default = {_fmt(d['kd0'])} N m s/rad)")
    ax.set_ylabel(f"K_P / K_P,default   (K_P,default = {_fmt(d['kp0'])} N m/rad)")
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8)
    _title(fig, study.title, 90)
    fig.savefig(path, dpi=DPI)
    return path


def _mean(v: tuple[float, ...]) -> float:
    return float(np.mean(v)) if v else math.nan


def plot_monte_carlo(study: ReadyStudy, path: Path) -> Path:
    """Histogram of the draws' tip RMS with the nominal run's; tip RMS against each
    segment-mean model factor (k, beta, alpha over the truth)."""
    rows = study.result.rows
    nominal, draws = rows[0], rows[1:]
    ok = [r for r in draws if r.stable]
    fig, (ax, bx) = _figure(11.0, 4.6, 2)
    if ok:
        v = np.array([r.tip_rms_mm for r in ok])
        lo, hi = max(v.min(), 1e-6), max(v.max(), v.min() * 1.01, 1e-6)
        bins = np.geomspace(lo / 1.05, hi * 1.05, max(8, min(40, len(v) // 3 + 1)))
        ax.hist(v, bins=bins, color="#1f77b4", alpha=0.8,
                label=f"{len(ok)} stable draws: median {np.median(v):.3g} mm, "
                      f"95th percentile {np.percentile(v, 95):.3g} mm")
        ax.set_xscale("log")
        _plain(ax, "x")
    _counts(ax)
    if nominal.stable:
        ax.axvline(nominal.tip_rms_mm, color="black", ls="--",
                   label=f"exact model: {nominal.tip_rms_mm:.3g} mm")
    bad = len(draws) - len(ok)
    if bad:
        ax.plot([], [], " ", label=f"{bad} draws not stable (diverged, failed or off)")
    ax.set_xlabel("tip RMS error [mm]")
    ax.set_ylabel("draws")
    ax.set_title("distribution of the tip RMS error")
    ax.legend(fontsize=8)
    for name, attr, colour in (("k", "k_factor", "#1f77b4"), ("beta", "beta_factor", "#ff7f0e"),
                               ("alpha", "alpha_factor", "#2ca02c")):
        bx.scatter([_mean(getattr(r, attr)) for r in ok], [r.tip_rms_mm for r in ok], s=14,
                   c=colour, alpha=0.7, label=f"{name} (model / true, mean over segments)")
        off = [r for r in draws if not r.stable and getattr(r, attr)]
        if off:
            bx.scatter([_mean(getattr(r, attr)) for r in off],
                       [max((r.tip_rms_mm for r in ok), default=1.0) * 2] * len(off),
                       marker="x", c=colour)
    if ok:
        bx.set_yscale("log")
        _plain(bx, "y")
    bx.set_xlabel("model parameter / true parameter")
    bx.set_ylabel("tip RMS error [mm] (x: not stable, drawn above)")
    bx.set_title("tip RMS error against the model's errors")
    bx.legend(fontsize=8)
    _title(fig, study.title, 130)
    fig.savefig(path, dpi=DPI)
    return path


def plot_robustness(study: ReadyStudy, path: Path) -> Path:
    """Tip RMS in % of the length against each arm's smallest beta/k, coloured by the number
    of segments; and its distribution."""
    rows, specs = study.result.rows, study.result.specs
    fig, (ax, bx) = _figure(11.0, 4.6, 2)
    ratio = [float(np.min(s.arm.per_segment("damping") / s.arm.per_segment("stiffness")))
             for s in specs]
    ok = [r for r in rows if r.stable]
    n_seg = [specs[r.index].arm.n_segments for r in ok]
    sc = ax.scatter([ratio[r.index] for r in ok], [r.tip_rms_pct for r in ok], c=n_seg,
                    cmap="viridis", vmin=1, vmax=max(6, max(n_seg, default=1)), s=30,
                    label=f"{len(ok)} stable")
    fig.colorbar(sc, ax=ax, label="segments")
    top = max((r.tip_rms_pct for r in ok), default=1.0) * 2
    for status in ("unstable", "diverged", "timeout", "error", "lost"):
        pick = [r for r in rows if not r.stable and
                (r.status == status or (status == "unstable" and r.status == "ok"))]
        if pick:
            colour, marker = MARKS[status]
            ax.scatter([ratio[r.index] for r in pick], [top] * len(pick), c=colour,
                       marker=marker, s=50, label=f"{len(pick)} {status} (drawn at the top)")
    ax.set_xscale("log")
    _plain(ax, "x")
    if ok:
        ax.set_yscale("log")
        _plain(ax, "y")
    ax.set_xlabel("smallest beta_i / k_i of the arm [s]")
    ax.set_ylabel("tip RMS error [% of the arm's length]")
    ax.set_title("tracking against damping")
    ax.legend(fontsize=8)
    if ok:
        v = np.array([r.tip_rms_pct for r in ok])
        bins = np.geomspace(max(v.min(), 1e-9) / 1.05, max(v.max(), 1e-9) * 1.05,
                            max(6, min(30, len(v) // 2 + 1)))
        bx.hist(v, bins=bins, color="#1f77b4", alpha=0.8,
                label=f"median {np.median(v):.3g} %, max {v.max():.3g} %")
        bx.set_xscale("log")
        _plain(bx, "x")
        bx.legend(fontsize=8)
    _counts(bx)
    bx.set_xlabel("tip RMS error [% of the arm's length]")
    bx.set_ylabel("arms")
    bx.set_title("distribution over the stable arms")
    _title(fig, study.title, 130)
    fig.savefig(path, dpi=DPI)
    return path


#: Each ready study's figure, by its name (``ReadyStudy.plot``).
PLOTS = {"gain_map": plot_gain_map, "monte_carlo": plot_monte_carlo,
         "robustness": plot_robustness}
