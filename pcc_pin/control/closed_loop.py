"""The simulated closed loop: plant + estimator + IK + controller at a fixed rate, logged
(the log classes: :mod:`pcc_pin.control.log`)."""

from __future__ import annotations

import math
import time as _time

import numpy as np

from ..errors import DivergenceError, InputError, PccPinError
from ..model.arm import SoftArm
from ..sim.pcc_plant import PCCPlant
from ..sim.plant import Plant
from .controller import PccController
from .ik import TipIK
from .log import Log, LogStream
from .loop import Envelope, SimulatedClock, TickPipeline, check_pipeline, run_ticks
from .pipeline import ControlPipeline, Tick
from .recorder import TickRecorder
from .trajectories import Reference

__all__ = ["Log", "LogStream", "TorqueRig", "likely_cause", "run_closed_loop"]


class _Progress:
    """The closed loop's rows (a :class:`TickRecorder` in memory), with a progress bar."""

    def __init__(self, recorder: TickRecorder, n_ticks: int, progress: bool) -> None:
        self.recorder, self.n_ticks, self.k = recorder, n_ticks, 0
        self.bar = None
        if progress:
            from tqdm import tqdm

            self.bar = tqdm(total=n_ticks, unit="tick", desc="closed loop", mininterval=0.5,
                            leave=False)

    def add(self, t: float, tick: Tick, command: object = None) -> None:
        self.recorder.add(t, tick)
        if self.bar is not None and self.k % 100 == 0:
            self.bar.update(min(100, self.n_ticks - self.bar.n))
        self.k += 1

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class TorqueRig:
    """The simulated closed loop's rig: ``plant`` seen as frames and driven by the moments
    themselves (:class:`~pcc_pin.control.loop.Rig`).

    Args:
        plant: the simulated arm; arm: the controller's (its layout tells moments from forces).
        max_moment [N m], max_force [N]: the envelope (:class:`~pcc_pin.control.loop.Envelope`).
        reach: the farthest the tip may be from the base [m].
    """

    def __init__(self, plant: Plant, arm: SoftArm, max_moment: float, max_force: float,
                 reach: float) -> None:
        self.plant = plant
        self.t0 = plant.time
        self.envelope = Envelope(arm.layout.axial_index, max_moment, max_force,
                                 arm.base[:3, 3], reach)
        # tau_a in the plant's layout where only the twist differs (psi's entries are zero:
        # no actuator): a link chain takes the pairs, a twisting PCC plant a zero per psi
        own = plant.arm.layout if isinstance(plant, PCCPlant) else None
        self.pairs = arm.twist and (own is None or not own.twist)
        self.zeros = own if own is not None and own.twist and not arm.twist else None
        self.layout = arm.layout

    def read(self, now: float) -> tuple[float, None, list[np.ndarray]]:
        return self.t0 + now, None, self.plant.frames()

    def command(self, now: float, tick: Tick) -> tuple[Tick, np.ndarray]:
        why = self.envelope.problem(tick.tau_a, tick.tip)
        if why is not None:
            raise DivergenceError(f"closed loop diverged at t = {self.t0 + now:.3f} s: "
                                  f"{why}, tip {np.round(tick.tip, 3).tolist()}")
        return tick, tick.tau_a

    def send(self, now: float, tau_a: np.ndarray) -> None:
        if self.pairs:
            tau_a = self.layout.bending(tau_a)
        elif self.zeros is not None:
            tau_a = self.zeros.join(tau_a)
        self.plant.apply(tau_a)

    def step(self, dt: float) -> None:
        self.plant.step(dt)


def run_closed_loop(plant: Plant, arm: SoftArm, reference: Reference | None, duration: float,
                    rate_hz: float = 1000.0, *, pipeline: TickPipeline | None = None,
                    progress: bool = True, max_moment: float = 100.0,
                    max_tip_distance: float | None = None, max_force: float = 100.0) -> Log:
    """Run ``plant`` under the paper's controller for ``duration`` [s] at ``rate_hz`` (or
    under ``pipeline``, any object with ``tick(t, frames[, stamp]) -> Tick``; ``reference``
    is then unused and may be None).

    Each tick (:func:`~pcc_pin.control.loop.run_ticks`, the hardware loop's, on a
    :class:`TorqueRig` and a simulated clock): read ``plant.frames()``, estimate,
    reference/IK, control, check, ``plant.apply``, ``plant.step(1 / rate_hz)``. Any
    ``Plant`` works: nothing else of it is touched. The default pipeline's controller is
    ``PccController(arm, rate_hz=rate_hz)`` (``TwistController`` for a twisting arm), its
    default gains the compliant rule at :data:`~pcc_pin.control.gains.TIME_CONSTANT_TARGET`
    designed for ``rate_hz``; before the first tick the reference is checked
    (:meth:`ControlPipeline.check_reference`: a tip target within reach, a configuration
    within the curvature limit).

    Raises:
        DivergenceError: a non-finite or out-of-envelope value (moments above ``max_moment``
            N m, axial forces of an extensible arm above ``max_force`` N, tip farther than
            ``max_tip_distance`` from the base, default twice the arm's length); the message
            names the likely cause and what to change, the partial log is attached as
            ``exc.log``.
        InputError: bad arguments, a reference out of reach, a controller designed for
            another rate, or a plant whose S_0 differs from ``arm.base``.
        UnstableGainsError: the default controller's check (see :class:`PccController`).
    """
    if not (0 < duration < math.inf and 0 < rate_hz < math.inf):
        raise InputError(f"duration and rate_hz must be finite and > 0, got {duration}, "
                         f"{rate_hz}")
    if round(duration * rate_hz) < 1:
        raise InputError(f"duration {duration} s at {rate_hz} Hz is less than one tick")
    if getattr(plant, "n_segments", None) != arm.n_segments:
        raise InputError(f"plant has {getattr(plant, 'n_segments', None)} segments, "
                         f"arm has {arm.n_segments}")
    pipe = pipeline or ControlPipeline(arm, reference, rate_hz=rate_hz)
    check_pipeline(pipe, rate_hz, duration)  # any object with tick(t, frames) -> Tick runs
    n_ticks = int(round(duration * rate_hz))
    reach = 2.0 * float(arm.lengths.sum()) if max_tip_distance is None else max_tip_distance
    rig = TorqueRig(plant, arm, max_moment, max_force, reach)
    rec = TickRecorder(arm, None, rate_hz, realtime=False)
    rows = _Progress(rec, n_ticks, progress)
    start = _time.perf_counter()
    try:
        run_ticks(pipe, rig, SimulatedClock(rate_hz, n_ticks), rows)
    except DivergenceError as exc:
        err = DivergenceError(f"{str(exc).splitlines()[0]}; "
                              f"{likely_cause(pipe, plant, rate_hz)}")
        err.log = rec.finish(wall_time=_time.perf_counter() - start)  # type: ignore[attr-defined]
        raise err from exc
    except PccPinError as exc:
        exc.log = rec.finish(wall_time=_time.perf_counter() - start)  # type: ignore[attr-defined]
        raise
    finally:
        rows.close()
    return rec.finish(wall_time=_time.perf_counter() - start, meta={"rate_hz": rate_hz})


def _same_arm(a: SoftArm, b: SoftArm) -> bool:
    """The same physical arm (any coordinates)."""
    return (a.n_segments == b.n_segments and all(
        np.allclose(getattr(a, k), getattr(b, k), rtol=1e-9, atol=0.0)
        for k in ("lengths", "masses", "stiffnesses", "dampings", "base", "gravity_vector")))


def likely_cause(pipe: ControlPipeline, plant: Plant, rate_hz: float) -> str:
    """One clause on why a loop with ``pipe`` on ``plant`` at ``rate_hz`` diverged and what to
    change: gains beyond the stable bound at this rate, a target at the arm's limit, or the
    model far from the plant (checked in that order); for a pipeline without a
    :class:`PccController` and a :class:`TipIK`, only the last."""
    ctl = getattr(pipe, "controller", None)
    if not isinstance(ctl, PccController) or not isinstance(getattr(pipe, "ik", None), TipIK):
        return ("likely cause: the model far from the plant or the pipeline's own gains "
                "(not a PccController pipeline: no stability check here)")
    arm = ctl.arm
    lm = ctl.loop_model()
    rho = lm.margin(ctl.kp, ctl.kd)
    if not lm.stable(ctl.kp, ctl.kd):
        s = lm.stable_scale(ctl.kp, ctl.kd)
        bound = (f"stable below {s:.3g}x of them" if s > 0 else
                 "no scale of them is stable")
        return (f"likely cause: the gains are beyond the stable bound at {rate_hz:g} Hz "
                f"(spectral radius {rho:.4g}, {bound}); use PccController's default gains "
                "(kp, kd not given) or lower kp, kd, or raise the rate")
    ik = pipe.ik
    if pipe.kind == "tip":
        theta = np.hypot(ik.c[0::2], ik.c[1::2])
        on = np.nonzero(theta >= ik.theta_max * (1 - 1e-9))[0]
        if on.size:
            return (f"likely cause: a target out of reach (the IK holds segment(s) "
                    f"{(on + 1).tolist()} on the curvature limit theta_max = "
                    f"{ik.theta_max:.3g} rad): move or scale the reference")
    g = lm.stable_scale(ctl.kp, ctl.kd)
    # lower gains by the controller's own rule (the compliant one unless built stiff)
    lower = (f"default_gains(arm, {rate_hz:g}"
             + ("" if ctl.time_constant is None else f", time_constant={ctl.time_constant:g}")
             + ", gain_margin=4)")
    if isinstance(plant, PCCPlant) and _same_arm(plant.arm, arm):
        return (f"likely cause: a motion far from the linearised states or a reference too "
                f"fast (the model is the plant's and the gains have a gain margin of {g:.3g} "
                f"at {rate_hz:g} Hz): slow the reference or lower the gains ({lower})")
    return (f"likely cause: the model far from the plant (on the model the gains have a gain "
            f"margin of {g:.3g} at {rate_hz:g} Hz): identify the arm on this plant "
            f"(identify_from_steps) or lower the gains ({lower})")
