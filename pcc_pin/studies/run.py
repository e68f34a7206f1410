"""One run of a study: spec in, figures out, never an exception.

:func:`run_one` is the task every backend executes. It builds the true arm, the controller's
model, the plant and the reference from the spec inside the worker (nothing but the spec
travels), seeds ``numpy.random.default_rng(spec.seed)`` for everything random, and returns a
:class:`RunResult`: the loop's figures, or the error line of whatever raised.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .budget import RunTimeout, wall_clock_budget
from .spec import ArmSpec, Floats, RunSpec

#: Figures that agree bit for bit between backends (the rest is bookkeeping). A timeout
#: depends on the machine, not on the spec: rows with that status are not comparable.
FIGURES = ("status", "stable", "t_end", "tip_rms_mm", "tip_rms_pct", "max_error_mm",
           "final_error_mm", "peak_moment", "stability_margin", "gain_margin",
           "true_gain_margin", "kp", "kd", "k_factor", "beta_factor", "alpha_factor", "error")

#: Statuses: ran its duration; left the envelope (DivergenceError); exceeded its budget;
#: raised anything else; never came back (its worker processes died).
STATUSES = ("ok", "diverged", "timeout", "error", "lost")

#: Default ``stable_tol`` as a fraction of the arm's length.
STABLE_FRACTION = 0.05


@dataclass(frozen=True)
class RunResult:
    """The figures of one run.

    Attributes:
        index: position of the spec in the study.
        status: one of :data:`STATUSES` (``"diverged"`` and ``"timeout"`` rows carry the
            figures of the part that ran; ``"error"`` and ``"lost"`` rows only ``error``).
        stable: ``"ok"`` and the tip error over the last 10 % of ticks below the spec's
            ``stable_tol``.
        t_end: simulated time reached [s].
        tip_rms_mm, max_error_mm: tip error over ``t >= settle`` [mm]; tip_rms_pct: the RMS
            in % of the arm's length.
        final_error_mm: tip error at the last tick [mm].
        peak_moment: ``max |tau_a|`` over the run [N m].
        stability_margin: spectral radius of the linearised sampled loop with these gains on
            the controller's model (below 1: stable); gain_margin: the factor the gains may
            grow by there before it reaches 1; true_gain_margin: the same on the true arm.
        kp, kd: gains used; k_factor, beta_factor, alpha_factor: the controller's model over
            the true arm, per segment (drawn ones included).
        error: ``"ExceptionType: first line"`` or "".
        lost_workers: worker deaths the run was caught in (it was rerun after each).
        wall_time, cpu_time [s] (the worker's CPU while it ran), pid: how long and where
            (bookkeeping, not figures).
    """

    index: int
    status: str
    stable: bool = False
    t_end: float = math.nan
    tip_rms_mm: float = math.nan
    tip_rms_pct: float = math.nan
    max_error_mm: float = math.nan
    final_error_mm: float = math.nan
    peak_moment: float = math.nan
    stability_margin: float = math.nan
    gain_margin: float = math.nan
    true_gain_margin: float = math.nan
    kp: Floats = ()
    kd: Floats = ()
    k_factor: Floats = ()
    beta_factor: Floats = ()
    alpha_factor: Floats = ()
    error: str = ""
    lost_workers: int = 0
    wall_time: float = math.nan
    cpu_time: float = math.nan
    pid: int = 0

    @property
    def ok(self) -> bool:
        """The run ran its duration (``status == "ok"``; stable or not)."""
        return self.status == "ok"

    def figures(self) -> tuple:
        """The backend-independent part (NaN made comparable), for equality checks."""
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else v
                     for v in (getattr(self, f) for f in FIGURES))

    def replace(self, **changes: object) -> RunResult:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


def error_line(exc: BaseException) -> str:
    """``"Type: first line of the message"`` (one CSV cell)."""
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0] if msg else ''}".rstrip(": ")


class GainPlant:
    """A plant that delivers ``gain_i`` times each commanded segment moment (the actuator
    gain the controller's model got wrong); everything else is the wrapped plant's."""

    def __init__(self, plant: Any, gain: np.ndarray) -> None:
        """``plant``: any :class:`~pcc_pin.sim.Plant`; ``gain``: (n,) per segment [-]."""
        self.plant = plant
        self.gain = np.repeat(np.asarray(gain, float), 2)
        self.n_segments = plant.n_segments

    @property
    def time(self) -> float:
        """The wrapped plant's time [s]."""
        return self.plant.time

    def reset(self) -> None:
        """Reset the wrapped plant."""
        self.plant.reset()

    def frames(self) -> list[np.ndarray] | np.ndarray:
        """The wrapped plant's frames S_0..S_n (world 4x4)."""
        return self.plant.frames()

    def apply(self, tau_a: np.ndarray) -> None:
        """Deliver ``gain * tau_a`` (2n,) [N m] to the wrapped plant."""
        self.plant.apply(self.gain * np.asarray(tau_a, float))

    def step(self, dt: float) -> None:
        """Advance the wrapped plant by ``dt`` [s]."""
        self.plant.step(dt)


def _factors(value: Floats, n: int, name: str) -> np.ndarray:
    v = np.asarray(value, float)
    if v.size not in (1, n):
        from ..errors import InputError

        raise InputError(f"perturbation {name} must be 1 or {n} numbers, got {v.size}")
    return np.broadcast_to(v, (n,)).copy()


def build_arms(spec: RunSpec, rng: np.random.Generator
               ) -> tuple[Any, Any, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``(truth, model, (k, beta, alpha factors))``: the true arm and the controller's model
    (the truth times the perturbation; ``spread`` draws ``3 n`` uniforms from ``rng``, in the
    order k, beta, alpha)."""
    truth = spec.arm.build()
    n, p = truth.n_segments, spec.perturbation
    fk, fb, fa, fm = (_factors(getattr(p, a), n, a)
                      for a in ("stiffness", "damping", "gain", "mass"))
    if p.spread > 0:
        u = rng.uniform(1 - p.spread, 1 + p.spread, size=(3, n))
        fk, fb, fa = fk * u[0], fb * u[1], fa * u[2]
    if np.all(fk == 1) and np.all(fb == 1) and np.all(fm == 1):
        model = truth
    else:
        model = truth.replace(stiffness=truth.stiffnesses * fk, damping=truth.dampings * fb,
                              mass=truth.masses * fm)
    return truth, model, (fk, fb, fa)


def build_plant(spec: RunSpec, truth: Any, alpha: np.ndarray, rng: np.random.Generator) -> Any:
    """The simulated true arm, from rest at straight or (``initial_std``) at random curvature
    vectors drawn from ``rng``; moments scaled by ``1 / alpha`` where the model's actuator gain
    is ``alpha`` times the true one."""
    from ..sim import DiscretizedArm, PCCPlant

    n, p = truth.n_segments, spec.perturbation
    q0 = rng.normal(0.0, p.initial_std, truth.nq) if p.initial_std > 0 else None  # theta_xy
    kw = {} if spec.max_step is None else {"max_step": spec.max_step}
    if spec.plant in ("pcc", "tendon"):
        if spec.plant == "pcc":
            plant = PCCPlant(truth, **kw)
        else:
            from ..sim.tendon_plant import TendonPlant, default_transmission

            plant = TendonPlant(truth, default_transmission(truth), **kw)
        if q0 is not None:
            plant.set_state(q0, np.zeros(truth.nq))
    else:
        links = spec.links_per_segment
        plant = DiscretizedArm(n_segments=n, length=truth.lengths, mass=truth.masses,
                               links_per_segment=links, stiffness=links * truth.stiffnesses,
                               damping=links * truth.dampings, base=truth.base,
                               gravity=truth.gravity_vector, **kw)
        if q0 is not None:  # each segment's curvature spread evenly over its links
            qj = np.repeat(q0.reshape(n, 1, 2) / links, links, axis=1).ravel()
            plant.set_state(qj, np.zeros_like(qj))
    return GainPlant(plant, 1.0 / alpha) if np.any(alpha != 1.0) else plant


def _tuple(a: np.ndarray) -> Floats:
    return tuple(float(x) for x in np.asarray(a).ravel())


#: (plant, coordinates) already run once in this process (see :func:`warm_up`).
_WARM: set[tuple[str, str]] = set()


def warm_up(plant: str, coordinates: str) -> None:
    """Run two ticks of a one-segment loop of this plant kind and chart, once per process:
    the first arm of a process loads the compiled kernels from numba's on-disk cache (~1 s;
    a cold cache compiles them, ~30 s), which a run's budget must not count."""
    if (plant, coordinates) in _WARM:
        return
    _WARM.add((plant, coordinates))
    try:
        spec = RunSpec(arm=ArmSpec(n_segments=1, length=0.1, mass=0.1, stiffness=1.0,
                                   damping=0.1, coordinates=coordinates),
                       plant=plant, duration=0.002, links_per_segment=2)
        _run(spec, 0, time.perf_counter(), os.getpid())
    except Exception:  # the run itself will say what is wrong
        pass


def run_one(spec: RunSpec, index: int = 0, *, worker: bool = False) -> RunResult:
    """Run ``spec``; every exception becomes the row's ``error`` (never raised).

    ``worker``: this process runs nothing else (a pool or one-thread Dask worker), so a run
    stuck past its budget may end it (:mod:`pcc_pin.studies.budget`). With a budget, the
    process is warmed up first (:func:`warm_up`, not counted)."""
    if spec.timeout is not None:
        warm_up(spec.plant, spec.arm.coordinates)
    start, cpu = time.perf_counter(), time.process_time()
    pid = os.getpid()
    try:
        with wall_clock_budget(spec.timeout, hard=worker):
            row = _run(spec, index, start, pid)
    except Exception as exc:  # a run that raises is a row, never a lost study
        row = RunResult(index=index, status="error", error=error_line(exc),
                        wall_time=time.perf_counter() - start, pid=pid)
        if isinstance(exc, RunTimeout):  # before the loop (or after it) ran
            row = row.replace(status="timeout", error=_timeout_line(spec, math.nan))
    return row.replace(cpu_time=time.process_time() - cpu)


def _timeout_line(spec: RunSpec, t_end: float) -> str:
    where = "" if math.isnan(t_end) else f" at t = {t_end:.3g} s of {spec.duration:g} s"
    return f"RunTimeout: wall-clock budget of {spec.timeout:g} s exceeded{where}"


def _run(spec: RunSpec, index: int, start: float, pid: int) -> RunResult:
    from ..control.closed_loop import run_closed_loop
    from ..control.controller import PccController
    from ..control.pipeline import ControlPipeline
    from ..errors import DivergenceError
    from .control_api import control_figures, gains
    from .references import build_reference

    rng = np.random.default_rng(spec.seed)
    truth, model, (fk, fb, fa) = build_arms(spec, rng)
    plant = build_plant(spec, truth, fa, rng)
    reference = build_reference(spec.reference, model, rng)
    kp, kd = gains(model, spec.rate_hz, spec.kp, spec.kd, spec.kp_scale, spec.kd_scale)
    cf = control_figures(model, truth, spec.rate_hz, kp, kd)
    # check=False: the study simulates unstable gains too (their margin says so); (17) alone,
    # the loop its margins (stability_margin, gain_margin) are computed for
    controller = PccController(model, kp, kd, rate_hz=spec.rate_hz, check=False,
                               feedback="paper")
    pipeline = ControlPipeline(model, reference, controller=controller,
                               blend_time=spec.blend_time, rate_hz=spec.rate_hz)
    status, error = "ok", ""
    try:
        log = run_closed_loop(plant, model, reference, spec.duration, spec.rate_hz,
                              pipeline=pipeline, progress=False, max_moment=spec.max_moment)
    except (DivergenceError, RunTimeout) as exc:
        log = getattr(exc, "log", None)
        if log is None:  # raised before the loop started
            raise
        t_end = float(log.t[-1]) if log.t.size else 0.0
        status, error = (("diverged", error_line(exc)) if isinstance(exc, DivergenceError)
                         else ("timeout", _timeout_line(spec, t_end)))
    err = log.tip_error
    length = float(truth.lengths.sum())
    settle = spec.duration / 2 if spec.settle is None else spec.settle
    window = log.window(settle) if err.size else np.zeros(0, bool)
    tol = STABLE_FRACTION * length if spec.stable_tol is None else spec.stable_tol
    tail = err[-max(1, err.size // 10):]
    stable = status == "ok" and bool(tail.size) and float(tail.max()) < tol
    nan = math.nan
    rms = float(np.sqrt(np.mean(err[window] ** 2))) if window.any() else nan
    return RunResult(
        index=index, status=status, stable=stable,
        t_end=float(log.t[-1]) if log.t.size else 0.0,
        tip_rms_mm=rms * 1e3, tip_rms_pct=100.0 * rms / length,
        max_error_mm=float(err[window].max() * 1e3) if window.any() else nan,
        final_error_mm=float(err[-1] * 1e3) if err.size else nan,
        peak_moment=float(np.abs(log.tau_a).max()) if log.tau_a.size else nan,
        stability_margin=cf.stability_margin, gain_margin=cf.gain_margin,
        true_gain_margin=cf.true_gain_margin, kp=_tuple(cf.kp), kd=_tuple(cf.kd),
        k_factor=_tuple(fk), beta_factor=_tuple(fb), alpha_factor=_tuple(fa), error=error,
        wall_time=time.perf_counter() - start, pid=pid)
