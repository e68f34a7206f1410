"""The ``[controller]`` section: (17)'s gains, the feedback (the modal law or (17) alone), the
integral action, a policy file; checked on the sampled loop at the loop's rate with the
estimator's filter."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...control.feedback import (
    FEEDBACKS,
    INTEGRAL_FACTOR,
    MAX_BANDWIDTH,
    law_for,
    settling_bandwidth,
)
from ...control.gains import STIFFNESS_FLOOR, TIME_CONSTANT_TARGET, check_gains, default_gains
from ...control.settling import LoopFigures
from ...control.stability import LoopModel
from ...errors import ConfigError, UnstableGainsError
from ...model.arm import SoftArm
from .keys import Key, boolean, choice, is_number, number, numbers, section_table, string, take


@dataclass(frozen=True)
class ControllerConfig:
    """Eq. (17)'s gains (2n,) [N m/rad], [N m s/rad] and ``1/sin`` regularisation; the
    feedback (``"modal"``: (17) plus :mod:`~pcc_pin.control.feedback`'s law of bandwidth
    ``bandwidth`` [rad/s]; ``"paper"``: (17) alone) and the checked loop's figures."""

    kp: np.ndarray
    kd: np.ndarray
    eps: float
    velocity_cutoff_hz: float | None = 200.0  # estimator's low-pass on qd; None: raw
    policy: str | None = None  # kind = "policy": a LinearResidual .npz (pipelines.make_pipeline)
    feedback: str = "modal"
    bandwidth: float | None = None
    figures: LoopFigures | None = None
    integral_time: float | None = None  # [s] the integral action's (None: off)
    # [s] the compliant rule's; None: the stiff rule K_P = 2.5 k ("stiff" in the TOML) with
    # "modal", and always with "paper"
    time_constant: float | None = None
    stiffness_floor: float = STIFFNESS_FLOOR  # the compliant rule's floor on K_P / k


def _time_constant(v: Any) -> float | str:
    """``time_constant``: a number in (0, 100] [s] or ``"stiff"`` (``PccController``'s
    ``time_constant=None``)."""
    if v == "stiff":
        return v
    if not is_number(v) or not 0.0 < v <= 100.0:
        raise ValueError
    return float(v)


def parse_controller(raw: Mapping[str, Any], arm: SoftArm, rate_hz: float) -> ControllerConfig:
    """The gains (default :func:`~pcc_pin.control.default_gains` at the loop's rate) and the
    feedback (default the modal law at the softest bandwidth meeting the settling target),
    refused when the sampled loop would be unstable at that rate (the message names the
    bound)."""
    n2 = arm.nq
    table = section_table(raw, "controller")
    v = take(table, "controller", {
        "kind": choice("pcc", "policy", default="pcc"),
        "policy": string(default=None),
        "kp": numbers(0, size=n2, default=None),
        "kd": numbers(0, size=n2, default=None),
        "eps": number(0, 1, lo_open=True, default=0.05),
        "velocity_cutoff_hz": number(0, 1e5, default=200.0),
        "feedback": choice(*FEEDBACKS, default=None),
        "bandwidth": number(0, MAX_BANDWIDTH, default=None),
        "integral": boolean(default=None),
        "time_constant": Key("a number in (0, 100] [s] or 'stiff'", _time_constant, None),
        "stiffness_floor": number(0, 100, default=None),
    })
    if (v["kind"] == "policy") != (v["policy"] is not None):
        raise ConfigError("controller.policy: kind = 'policy' and a policy file go together")
    # a policy was trained on (17) alone: its default feedback is "paper"
    v["feedback"] = v["feedback"] or ("paper" if v["kind"] == "policy" else "modal")
    modal = v["feedback"] == "modal"
    if not modal and v["bandwidth"] is not None:
        raise ConfigError("controller.bandwidth: only with controller.feedback = 'modal'")
    if not modal and v["time_constant"] is not None:
        raise ConfigError("controller.time_constant: only with controller.feedback = 'modal'")
    floor = v["stiffness_floor"]
    if floor is not None and (not modal or v["time_constant"] == "stiff"):
        raise ConfigError("controller.stiffness_floor: only with the compliant rule "
                          "(controller.feedback = 'modal', time_constant a number or omitted)")
    if floor is not None and v["kp"] is not None and v["kd"] is not None:
        raise ConfigError("controller.stiffness_floor: it sets the default gains, not with both "
                          "controller.kp and controller.kd")
    floor = STIFFNESS_FLOOR if floor is None else floor
    # the simulation's PccController: the compliant rule (at TIME_CONSTANT_TARGET unless given;
    # "stiff": its time_constant=None, the stiff rule)
    if modal and v["time_constant"] is None:
        v["time_constant"] = TIME_CONSTANT_TARGET
    elif v["time_constant"] == "stiff":
        v["time_constant"] = None
    kp0, kd0 = default_gains(arm, rate_hz, paper=not modal, time_constant=v["time_constant"],
                             stiffness_floor=floor)
    kp = np.array(v["kp"]) if v["kp"] is not None else kp0
    kd = np.array(v["kd"]) if v["kd"] is not None else kd0
    cutoff = v["velocity_cutoff_hz"] or None
    lm = LoopModel(arm, rate_hz, cutoff_hz=cutoff)
    w = None
    if modal:
        w = (settling_bandwidth(lm, kp, kd, target=v["time_constant"])
             if v["bandwidth"] is None else v["bandwidth"])
        lm = lm.with_extra(law_for(arm, w))
    ti = None
    if modal if v["integral"] is None else v["integral"]:  # on where the loop keeps stable
        ti = INTEGRAL_FACTOR * lm.figures(kp, kd).time_constant
        if v["integral"] or lm.with_extra(lm.extra, ti).stable(kp, kd):
            lm = lm.with_extra(lm.extra, ti)
        else:
            ti = None
    try:
        check_gains(arm, kp, kd, rate_hz, model=lm)
    except UnstableGainsError as exc:
        key = "/".join(k for k in ("kp", "kd", "bandwidth") if k in table) or "kp/kd"
        raise ConfigError(f"controller.{key}: {str(exc).splitlines()[0]}") from None
    return ControllerConfig(kp=kp, kd=kd, eps=v["eps"], velocity_cutoff_hz=cutoff,
                            policy=v["policy"], feedback=v["feedback"], bandwidth=w,
                            figures=lm.figures(kp, kd), integral_time=ti,
                            time_constant=v["time_constant"], stiffness_floor=floor)
