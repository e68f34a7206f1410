"""The pipeline a run on the rig runs: the configuration's own (:func:`make_pipeline`: the
``[controller]`` and ``[reference]`` sections), or one of the caller's, checked against the rig
(:func:`own_pipeline`: a controller written in Python, run in simulation by
:func:`~pcc_pin.control.closed_loop.run_closed_loop` and on the rig by
:func:`~pcc_pin.hardware.rig.run_hardware` through the same watchdog, chamber allocation and
log).
"""

from __future__ import annotations

import math

import numpy as np

from ..control.estimation import ConfigurationEstimator
from ..control.interaction import HybridForceControl
from ..control.observer import MomentumObserver, ObservedPipeline
from ..control.pipeline import ControlPipeline
from ..control.policy import LinearResidual, ResidualPipeline
from ..errors import ConfigError, InputError
from ..model.arm import SoftArm
from .config import Config
from .config.sections import resolve_path
from .loop import Pipeline

__all__ = ["make_pipeline", "own_pipeline"]


def make_pipeline(config: Config
                  ) -> ControlPipeline | ResidualPipeline | HybridForceControl | ObservedPipeline:
    """The pipeline of ``config``: its estimator differentiates on frame timestamps, through
    a low-pass of ``controller.velocity_cutoff_hz`` (default 200 Hz: raw differences spike
    when a segment passes through straight, where phi jumps, and the spike reaches the
    valves; with a force reference at most :func:`~pcc_pin.control.interaction.velocity_cutoff`).
    ``reference.kind = "force"``: :class:`~pcc_pin.control.interaction.HybridForceControl`
    with the configured controller; else with a finite ``loop.max_tip_force``, the pipeline
    observed (:class:`~pcc_pin.control.observer.ObservedPipeline`): both put the
    observer's tip force in the log and before the watchdog."""
    arm, ref = config.arm, config.reference
    if ref.kind == "force":  # its own observer: the force law's and the watchdog's estimate
        if config.controller.policy is not None:
            raise ConfigError("controller.policy: not used with reference.kind = 'force'")
        rate = config.loop.rate_hz
        # the force law's cutoff where it is lower (interaction.velocity_cutoff: the
        # contact's per-tick make-and-break; the dry run at 200 Hz held 21 %, at 100 Hz 4.7 %)
        est = HybridForceControl.default_estimator(arm, rate,
                                                   config.controller.velocity_cutoff_hz)
        return HybridForceControl(arm, ref.force.task, controller=config.make_controller(),
                                  estimator=est, blend_time=max(ref.blend_time, 1.0 / rate),
                                  rate_hz=rate)
    est = ConfigurationEstimator.for_arm(arm, cutoff_hz=config.controller.velocity_cutoff_hz)
    pipe = ControlPipeline(arm, config.make_reference(), controller=config.make_controller(),
                           estimator=est, blend_time=ref.blend_time)
    if config.controller.policy is not None:
        path = resolve_path(config.controller.policy, config.base_dir)
        try:  # before anything opens (run_hardware builds the pipeline first)
            pipe = ResidualPipeline(pipe, LinearResidual.load(path, arm))
        except InputError as exc:
            raise ConfigError(f"controller.policy: {str(exc).splitlines()[0]}") from None
    return _observed(config, pipe)


def own_pipeline(config: Config, pipeline: Pipeline) -> Pipeline:
    """``pipeline``, the caller's (any object with ``arm``, a
    :class:`~pcc_pin.model.arm.SoftArm`, and ``tick(t, frames, stamp=None) ->``
    :class:`~pcc_pin.control.pipeline.Tick`), checked against ``config``'s rig and run in place
    of its ``[controller]`` and ``[reference]``: its arm has the configured arm's segments,
    coordinates, elongation and twist (the frames, the chambers, the watchdog's limits and the
    log are the rig's), base and gravity (its model's ``G``; its lengths, masses and impedance
    are the pipeline's own model). With a finite ``loop.max_tip_force`` it is observed as the
    configuration's own. Its rate and reference are checked with any pipeline's, by
    :func:`~pcc_pin.control.loop.check_pipeline` (:func:`~pcc_pin.hardware.rig.run_hardware`).

    Raises:
        InputError: ``pipeline`` without ``arm`` or ``tick``, or for another arm (before
            anything opens).
    """
    arm, own = config.arm, getattr(pipeline, "arm", None)
    if not isinstance(own, SoftArm) or not callable(getattr(pipeline, "tick", None)):
        raise InputError(f"pipeline: expected an object with arm (a SoftArm) and tick(t, "
                         f"frames, stamp=None) -> Tick, got {type(pipeline).__name__}")
    same = {"segments": own.n_segments == arm.n_segments,
            "coordinates": own.coordinates == arm.coordinates,
            "extensible": own.extensible == arm.extensible, "twist": own.twist == arm.twist,
            "base": np.allclose(own.base, arm.base, rtol=0.0, atol=1e-9),
            "gravity": np.allclose(own.gravity_vector, arm.gravity_vector, rtol=0.0, atol=1e-9)}
    differ = [name for name, ok in same.items() if not ok]
    if differ:
        raise InputError(f"pipeline.arm: its {', '.join(differ)} differ from the configured "
                         f"arm's ({own.n_segments} segments in {own.coordinates} against "
                         f"{arm.n_segments} in {arm.coordinates}; [arm] of {config.source})")
    return _observed(config, pipeline)


def _observed(config: Config, pipe: Pipeline) -> Pipeline:
    """``pipe``, observed where ``loop.max_tip_force`` is finite (the limit needs the estimate:
    :class:`~pcc_pin.control.observer.ObservedPipeline`, the observer at the loop's rate)."""
    if math.isinf(config.loop.max_tip_force):
        return pipe
    return ObservedPipeline(pipe, MomentumObserver(pipe.arm, rate_hz=config.loop.rate_hz),
                            keep=False)  # the log has the force: memory constant in a long run
