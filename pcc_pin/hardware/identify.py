"""Identification on the rig (Sec. VII.B.1): pressure steps through the configured valves,
the arm seen by the configured frames, ``k``, ``beta`` and ``alpha`` fitted per segment.

The experiment (the paper's): for each side of the arm (chamber ``j`` of every segment: with
four chambers, four experiments), the side's chambers step to ``0.2, 0.4, 0.6`` bar above the
floor ``p_min + bias``, ``level_time`` seconds each, then back to the floor (the release);
the other chambers stay at the floor. ``segments = "all"`` steps every segment's chamber
``j`` together (the paper); ``"each"`` one segment at a time (n times longer, better
conditioned). The run goes through the hardware loop (:func:`~pcc_pin.hardware.rig.
run_configured`, :func:`~pcc_pin.hardware.loop.run_loop`): the same watchdog (frames
stale or implausible, moments, slew, deadlines), signals, terminal lock, vent at every exit
and log as ``pcc-pin run``. The steps are ramped at half of ``loop.max_slew_bar_per_s``
(a 0.6 bar step takes 12 ms at the default 100 bar/s): the watchdog's limit holds on its own
clock however late a tick starts.

The fit (:func:`~pcc_pin.identification.recordings.fit_recordings`, the same as
:func:`~pcc_pin.identification.identify_from_steps`): the configuration of every frame sample
(eqs. 19-20, in ``theta_xy``) and the pressures sent, on the loop's grid ``t_k = k / rate``
(frame samples interpolated linearly at the grid times from their own timestamps: a motion
capture slower than the loop is used as sampled, not repeated), and ``T = M_1 p``, the
moments of the pressures through unit chamber gains, so the fitted gain ``alpha_i`` is the
chambers' N m/bar. The arm's lengths and masses are the configured ones; its stiffness,
damping and the chambers' ``alpha`` are what is identified.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control.estimation import ConfigurationEstimator
from ..control.log import HardwareLog
from ..control.pipeline import Tick
from ..errors import ConfigError, InputError
from ..identification.recordings import fit_recordings
from ..identification.report import IdentificationResult
from ..model.arm import SoftArm
from .config import Config
from .motors.drive import TendonDrive
from .signals import StopRequest
from .valves.chambers import Allocation, ChamberLayout

__all__ = ["LEVELS", "RigIdentification", "StepPlan", "StepProgram", "identify_rig"]

LEVELS = (0.2, 0.4, 0.6)  #: the paper's pressure steps [bar] above the floor
SLEW_SHARE = 0.5  #: the steps' ramp, as a share of loop.max_slew_bar_per_s


@dataclass(frozen=True)
class StepPlan:
    """The experiments: ``levels`` [bar] above the floor, ``level_time`` [s] each plus the
    release, per side of the arm, for ``segments`` ``"all"`` at once or ``"each"`` in turn."""

    levels: tuple[float, ...] = LEVELS
    level_time: float = 1.0
    segments: str = "all"

    def check(self, layout: ChamberLayout, max_pressure: float, rate_hz: float) -> int:
        """The intervals per level (``level_time * rate``), after checking the plan.

        Raises:
            ConfigError: levels not positive, above ``chambers.p_max`` from the floor, a level
                shorter than 4 periods, or ``segments`` unknown.
        """
        if not self.levels or not all(isinstance(v, (int, float)) and math.isfinite(v)
                                      and v > 0 for v in self.levels):
            raise ConfigError(f"levels (--levels): expected pressures > 0 [bar], got "
                              f"{list(self.levels)}")
        top = layout.p_lo + max(self.levels)
        ceiling = min(layout.p_max, max_pressure)
        if top > ceiling:
            raise ConfigError(f"levels (--levels): {max(self.levels):g} bar above the floor "
                              f"{layout.p_lo:g} bar is {top:g} bar, above chambers.p_max / "
                              f"loop.max_pressure ({ceiling:g} bar)")
        if self.segments not in ("all", "each"):
            raise ConfigError(f"segments (--segments): expected 'all' or 'each', got "
                              f"{self.segments!r}")
        lt = self.level_time
        ok = isinstance(lt, (int, float)) and math.isfinite(lt) and 0 < lt <= 600
        steps = int(round(lt * rate_hz)) if ok else 0
        if steps < 4:
            raise ConfigError(f"level_time (--level-time): expected at least 4 periods "
                              f"({4 / rate_hz:g} s) and at most 600 s, got {self.level_time!r}")
        return steps

    def experiments(self, layout: ChamberLayout) -> list[tuple[str, np.ndarray]]:
        """``(label, targets)`` per experiment, ``targets`` (levels + 1, n_chambers) [bar]."""
        n = layout.n_segments
        counts = [layout.chambers_of(i).stop - layout.chambers_of(i).start for i in range(n)]
        groups = [list(range(n))] if self.segments == "all" else [[i] for i in range(n)]
        out = []
        for group in groups:
            for j in range(max(counts[i] for i in group)):
                rows = np.full((len(self.levels) + 1, layout.n_chambers), layout.p_lo)
                for i in group:
                    if j < counts[i]:
                        rows[:-1, layout.chambers_of(i).start + j] += np.asarray(self.levels)
                who = "all segments" if self.segments == "all" else f"segment {group[0] + 1}"
                out.append((f"{who}, chamber {j}", rows))
        return out


class StepProgram:
    """The loop's "pipeline" for the identification: estimates ``q`` from the frames (and
    records their timestamps), and, as the loop's ``command``, the ramped step pressures.

    Args:
        arm: the arm in ``theta_xy``; layout: the chambers; targets: (levels, m) [bar] held
            for ``steps`` periods each; rate_hz: the loop's rate; max_slew: [bar/s] of the
            watchdog (the ramp is :data:`SLEW_SHARE` of it); cutoff_hz: the estimator's.
    """

    def __init__(self, arm: SoftArm, layout: ChamberLayout, targets: np.ndarray, steps: int,
                 rate_hz: float, max_slew: float, cutoff_hz: float | None = None) -> None:
        self.arm, self.layout, self.targets, self.steps = arm, layout, targets, steps
        self.period = 1.0 / rate_hz
        self.slew = SLEW_SHARE * max_slew
        # the end rotations' reading, as identify_from_steps' (a fit to chord-read bends
        # of a link chain scattered k by +-40 % per segment)
        self.estimator = ConfigurationEstimator(arm.n_segments, "theta_xy", cutoff_hz=cutoff_hz,
                                                positions=False)
        self.stamps: list[float] = []
        self._t0: float | None = None
        self._target = targets[0]
        self._p = np.zeros(layout.n_chambers)  # the valves start vented
        self._now: float | None = None

    def tick(self, t: float, frames: Sequence[np.ndarray], stamp: float | None = None) -> Tick:
        s = t if stamp is None else float(stamp)
        q, dq = self.estimator.update(s, frames)
        if self._t0 is None:
            self.arm.check_base(frames[0], "the frames")
            self._t0 = t
        k = int(round((t - self._t0) / self.period))
        self._target = self.targets[min(k // self.steps, len(self.targets) - 1)]
        self.stamps.append(s)
        tip = self.estimator.tip
        zero = np.zeros(self.arm.nq)
        return Tick(q, dq, q.copy(), dq.copy(), zero, tip, tip.copy(), zero.copy())

    def command(self, now: float, tick: Tick) -> Allocation:
        """The pressures of this tick: toward the level, at most ``slew`` [bar/s] since the
        last command on the watchdog's clock ``now``."""
        dt = self.period if self._now is None else max(now - self._now, 0.0)
        step = self.slew * dt
        p = self._p + np.clip(self._target - self._p, -step, step)
        self._p, self._now = p, now
        achieved = self.layout.moments(p)
        n = self.layout.n_segments
        return Allocation(p.copy(), np.zeros(n, bool), achieved, np.zeros_like(achieved))


def resample(log: HardwareLog, stamps: Sequence[float], period: float, n_intervals: int
             ) -> tuple[np.ndarray, np.ndarray]:
    """``Q`` (N+1, 2n) and the pressures ``P`` (N, m) on the grid ``t_0 + k period``.

    Frame samples are placed at their timestamps, moved to the loop's clock by the smallest
    tick-minus-stamp difference (the freshest sample's age; 0 for a simulated arm), and
    interpolated linearly; the pressure over an interval is the last one sent at its start.
    """
    t = np.asarray(log.t, dtype=float)
    s = np.asarray(stamps, dtype=float)[: t.size]
    new = np.concatenate([[True], np.diff(s) > 0])
    ts = s[new] + float(np.min(t - s))
    grid = t[0] + period * np.arange(n_intervals + 1)
    Q = np.column_stack([np.interp(grid, ts, log.q[new, j]) for j in range(log.q.shape[1])])
    idx = np.clip(np.searchsorted(t, grid[:-1] + 0.5 * period, side="right") - 1, 0, t.size - 1)
    return Q, np.asarray(log.pressures, dtype=float)[idx]


@dataclass(frozen=True)
class RigIdentification:
    """What :func:`identify_rig` found: the fit, the run's log, the experiments."""

    result: IdentificationResult
    log: HardwareLog
    plan: StepPlan
    labels: tuple[str, ...]
    alpha_unit: str = "N m/bar"

    @property
    def k(self) -> np.ndarray:
        return self.result.report.k

    @property
    def beta(self) -> np.ndarray:
        return self.result.report.beta

    @property
    def alpha(self) -> np.ndarray:
        return self.result.report.alpha

    def report(self) -> str:
        """The fit's table and residuals, and what the experiments were."""
        r = self.result.report
        lines = str(r).splitlines()[:-1]
        lines[0] = "PCC identification on the rig (Sec. VII.B.1); alpha [N m/bar] per chamber"
        p = self.plan
        who = "all segments at once" if p.segments == "all" else "one segment at a time"
        lines.append(f"{r.n_experiments} experiments ({who}; steps of "
                     f"{', '.join(f'{v:g}' for v in p.levels)} bar on each side + release, "
                     f"{p.level_time:g} s each), {r.n_samples} samples at dt = {r.dt:g} s, "
                     f"windows of {r.window:g} s; fit in {r.wall_time:.1f} s")
        return "\n".join(lines)

    def toml(self, source: str) -> str:
        """The identified parameters as the run configuration's keys (``[arm] stiffness``,
        ``damping``; ``[chambers] alpha``), the report as comments."""
        from .tomltext import dumps

        r = self.result.report

        def ci(x: np.ndarray) -> str:
            half = 0.5 * (x[:, 1] - x[:, 0])
            return ", ".join(f"+-{h:.2g}" for h in half)

        header = [f"pcc-pin identify {source}, {time.strftime('%Y-%m-%d %H:%M:%S')}",
                  "k [N m/rad], beta [N m s/rad] per segment; alpha [N m/bar] per segment's "
                  "chambers: copy these keys into the run configuration", "",
                  *self.report().splitlines()]
        comments = {"arm.stiffness": f"{100 * r.confidence:g} %: {ci(r.k_ci)}",
                    "arm.damping": f"{100 * r.confidence:g} %: {ci(r.beta_ci)}",
                    "chambers.alpha": f"{100 * r.confidence:g} %: {ci(r.alpha_ci)}"}
        return dumps({"arm": {"stiffness": [float(v) for v in np.maximum(r.k, 0.0)],
                              "damping": [float(v) for v in np.maximum(r.beta, 0.0)]},
                      "chambers": {"alpha": [float(v) for v in r.alpha]}}, header, comments)


def identify_rig(config: Config | str | Path, *, dry_run: bool = False,
                 plan: StepPlan | None = None, realtime: bool | str | None = None,
                 csv_path: str | Path | None = None, log_path: str | Path | None = None,
                 window: float = 0.1, confidence: float = 0.95,
                 on_start: Callable[[Config, float], Any] | None = None,
                 stop: StopRequest | None = None) -> RigIdentification:
    """Run the step experiments on the configured rig and fit them (module docstring).

    Args:
        config: a :class:`Config` or a TOML path (its reference and controller are unused).
        dry_run: CSV valves and a simulated arm (as ``pcc-pin run --dry-run``).
        plan: the experiments (default :class:`StepPlan` (): the paper's).
        realtime, csv_path, log_path: as for :func:`~pcc_pin.hardware.rig.run_hardware`.
        window, confidence: of the fit (:func:`~pcc_pin.identification.fit_recordings`).
        on_start: called with the configuration and the duration [s] before anything opens.
        stop: the caller's stop signals (default: the run's own scope).

    Raises:
        ConfigError, InputError, HardwareError, SafetyStop: as ``run_hardware`` (nothing
            fitted after a stop: the partial log is on the exception).
    """
    from .rig import prepare, run_configured

    plan = plan or StepPlan()
    cfg, _, rt = prepare(config, dry_run=dry_run, realtime=realtime, csv_path=csv_path)
    if isinstance(cfg.layout, TendonDrive):
        raise InputError("identify on the rig steps chamber pressures; for a tendon arm record "
                         "a run (pcc-pin run --log) and fit it: pcc-pin identify --recording")
    if cfg.arm.extensible:
        raise InputError("identify on the rig fits bending (k, beta, alpha) of arms that bend "
                         "only; for an extensible arm fit the axial terms with "
                         "pcc_pin.identification.identify_axial")
    cfg = dataclasses.replace(cfg, arm=cfg.arm.with_coordinates("theta_xy"))
    rate = cfg.loop.rate_hz
    steps = plan.check(cfg.layout, cfg.loop.max_pressure, rate)
    if not (isinstance(window, (int, float)) and 4 / rate <= window <= plan.level_time):
        raise InputError(f"window must be a number in [4 periods, level_time] = "
                         f"[{4 / rate:g}, {plan.level_time:g}] s, got {window!r}")
    experiments = plan.experiments(cfg.layout)
    targets = np.concatenate([rows for _, rows in experiments])
    n_intervals = targets.shape[0] * steps
    duration = (n_intervals + 1) / rate
    program = StepProgram(cfg.arm, cfg.layout, targets, steps, rate,
                          cfg.loop.max_slew_bar_per_s, cfg.controller.velocity_cutoff_hz)
    if on_start is not None:
        on_start(cfg, duration)
    meta = {"config": cfg.source, "dry_run": dry_run, "backend": cfg.backend.kind,
            "frames": cfg.frames.kind, "identification": True}
    log = run_configured(cfg, program, duration, realtime=rt, log_path=log_path, keep=True,
                         meta=meta, command=program.command, stop=stop)
    Q, P = resample(log, program.stamps, 1.0 / rate, n_intervals)
    unit = ChamberLayout(cfg.layout.n_segments, cfg.layout.angles_deg, 1.0, cfg.layout.p_min,
                         cfg.layout.p_max, cfg.layout.bias)
    T = P @ unit.moment_matrix.T
    per = (len(plan.levels) + 1) * steps
    recordings = [(Q[e * per: (e + 1) * per + 1], T[e * per: (e + 1) * per])
                  for e in range(len(experiments))]
    result = fit_recordings(cfg.arm, recordings, 1.0 / rate, steps, window=window,
                            confidence=confidence, segments=plan.segments,
                            amplitudes=np.tile(np.asarray(plan.levels), (cfg.arm.n_segments, 1)))
    return RigIdentification(result, log, plan, tuple(label for label, _ in experiments))
