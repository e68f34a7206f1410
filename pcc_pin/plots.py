"""PNG plots of a closed-loop log, like the paper's Figs. 4-6."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .control.closed_loop import Log
from .model.charts import PhiThetaChart, get_chart


def phi_theta_history(q: np.ndarray, coordinates: str) -> np.ndarray:
    """A (T, 2n) history in ``(phi, theta)``, continuous in time (nearest names)."""
    c = get_chart(coordinates).to_curvature(np.asarray(q, dtype=float))
    out = np.empty_like(c)
    chart, prev = PhiThetaChart(), None
    for k, row in enumerate(c):
        prev = out[k] = chart.from_curvature(row, previous=prev)
    return out


def _figure(*size: float):  # noqa: ANN202 - (Figure, Axes)
    """A figure drawn off-screen (no pyplot: the process's backend is left alone)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    return fig, fig.subplots()


def plot_log(log: Log, out_dir: str | Path, prefix: str = "") -> list[Path]:
    """Write ``phi.png``, ``theta.png`` (estimated vs desired, per segment; Figs. 4-5), ``tip.png``
    (tip vs target in the y-z plane) and ``error.png`` (tip error [mm]); return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    q, q_des = phi_theta_history(log.q, log.coordinates), phi_theta_history(log.q_des,
                                                                              log.coordinates)
    for k, name in enumerate(("phi", "theta")):
        fig, ax = _figure(7, 3.5)
        for i in range(log.n_segments):
            line, = ax.plot(log.t, q[:, 2 * i + k], label=f"segment {i + 1}")
            ax.plot(log.t, q_des[:, 2 * i + k], "--", color=line.get_color(), lw=0.8)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{name} [rad]")
        ax.set_title(f"{name}: estimated (solid) and desired (dashed)")
        ax.legend(fontsize=7, ncol=log.n_segments)
        fig.tight_layout()
        paths.append(out / f"{prefix}{name}.png")
        fig.savefig(paths[-1], dpi=110)
    fig, ax = _figure(5, 4)
    ax.plot(log.tip_des[:, 1], log.tip_des[:, 2], "k--", lw=1, label="target")
    ax.plot(log.tip[:, 1], log.tip[:, 2], lw=1, label="tip")
    ax.set_xlabel("y [m]")
    ax.set_ylabel("z [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    fig.tight_layout()
    paths.append(out / f"{prefix}tip.png")
    fig.savefig(paths[-1], dpi=110)
    fig, ax = _figure(7, 3)
    ax.semilogy(log.t, np.maximum(log.tip_error * 1e3, 1e-4))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tip error [mm]")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    paths.append(out / f"{prefix}error.png")
    fig.savefig(paths[-1], dpi=110)
    return paths
