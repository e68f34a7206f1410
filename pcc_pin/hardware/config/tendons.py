"""The ``[tendons]`` section: a tendon arm's routing and transmission, instead of
``[chambers]``; and the ``dynamixel`` backend's keys.

    [tendons]   anchors (per tendon, the 0-based segment at whose tip disk it ends),
                radius [m] (one number, one per tendon, or per tendon and segment),
                angles_deg (per tendon, around the backbone [deg]; or per tendon and
                segment), pairs ([[plus, minus], ...] per motor, -1: a single tendon;
                default consecutive pairs), pulley_radius [m], stiffness [N/m],
                pretension [N], limits_deg (the largest motor angle, per motor [deg])

The loop's ``max_pressure`` and ``max_slew_bar_per_s`` then bound the motor angles [rad] and
their rate [rad/s] (the valves' names; the log's ``pressures`` hold the angles).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ...errors import ConfigError, PccPinError
from ...model.arm import SoftArm
from ...model.tendons import TendonLayout, Transmission
from ..motors.drive import TendonDrive
from .keys import Key, boolean, integer, number, numbers, section_table, string, take

__all__ = ["DYNAMIXEL_KEYS", "parse_tendons"]


def _int_list(lo: int, hi: int, what: str) -> Key:
    def conv(v: Any) -> list[int]:
        if not (isinstance(v, list) and v and all(
                isinstance(x, int) and not isinstance(x, bool) and lo <= x <= hi for x in v)):
            raise ValueError
        return [int(x) for x in v]

    return Key(f"a list of {what} in [{lo}, {hi}]", conv)


def _pairs(v: Any) -> list[tuple[int, int | None]]:
    if not (isinstance(v, list) and v and all(
            isinstance(p, list) and len(p) == 2 and all(
                isinstance(x, int) and not isinstance(x, bool) and x >= -1 for x in p)
            and p[0] >= 0 for p in v)):
        raise ValueError
    return [(int(a), None if b == -1 else int(b)) for a, b in v]


DYNAMIXEL_KEYS: dict[str, Key] = {  # see hardware.motors.dynamixel
    "device": string(),
    "ids": _int_list(1, 252, "bus ids"),
    "baudrate": integer(9600, 4_500_000, default=57600),
    "zero_ticks": numbers(0, scalar=True, default=2048.0),
    "signs": numbers(scalar=True, default=1.0),
    "read_back_every": integer(0, 1_000_000, default=10),
    "timeout": number(0, 10, lo_open=True, default=0.034),
    "guardian": boolean(default=True),
}


def parse_tendons(raw: Mapping[str, Any], arm: SoftArm) -> TendonDrive:
    """The :class:`~pcc_pin.hardware.motors.TendonDrive` of ``[tendons]`` (module
    docstring)."""
    if "chambers" in raw:
        raise ConfigError("tendons: a configuration has [chambers] or [tendons], not both")
    v = take(section_table(raw, "tendons", required=True), "tendons", {
        "anchors": _int_list(0, arm.n_segments - 1, "segment indices"),
        "radius": numbers(0, lo_open=True, scalar=True, nested=True),
        "angles_deg": numbers(nested=True),
        "pairs": Key("a list of [plus, minus] tendon indices (-1: none)", _pairs,
                     default=None),
        "pulley_radius": numbers(0, lo_open=True, scalar=True),
        "stiffness": numbers(0, lo_open=True, scalar=True),
        "pretension": numbers(0, scalar=True, default=0.0),
        "limits_deg": numbers(0, lo_open=True, scalar=True, default=90.0),
    })
    m = len(v["anchors"])
    pairs = v["pairs"] or [(j, j + 1 if j + 1 < m else None) for j in range(0, m, 2)]
    limits = v["limits_deg"]
    try:
        layout = TendonLayout(arm.n_segments, v["anchors"], v["radius"], v["angles_deg"])
        tr = Transmission(layout, pairs, v["pulley_radius"], v["stiffness"], v["pretension"],
                          [math.radians(x) for x in limits] if isinstance(limits, list)
                          else math.radians(limits))
        return TendonDrive(arm, tr)
    except PccPinError as exc:
        raise ConfigError(f"tendons: {str(exc).splitlines()[0]}") from None
