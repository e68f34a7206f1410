"""The coordinate charts of a PCC segment (:class:`Chart`), chosen by name.

- ``"phi_theta"``: the paper's ``(phi, theta)``; augmented robot = Table I's RRPRRRRPRR chain
  (:mod:`.phi_theta`). Singular when a segment is straight.
- ``"theta_xy"``: the curvature vector ``theta (cos phi, sin phi)``; augmented robot =
  spherical-prismatic-spherical-prismatic-spherical (:mod:`.theta_xy`). The same energy and
  dissipation, no singularity at ``theta = 0``.

Extensible arms (a third coordinate ``delta_L`` per segment) use an :class:`ExtensibleChart`
around either (:func:`chart_for`).
"""

from __future__ import annotations

from typing import get_args

from ...errors import ParameterError
from .base import Chart, Coordinates
from .extensible import ExtensibleChart
from .phi_theta import PhiThetaChart
from .theta_xy import ThetaXYChart

__all__ = ["COORDINATES", "COORDINATES_HELP", "DEFAULT_COORDINATES", "Chart", "Coordinates",
           "ExtensibleChart", "PhiThetaChart",
           "ThetaXYChart", "chart_for", "convert", "get_chart"]

COORDINATES: tuple[str, ...] = get_args(Coordinates)
#: The coordinates of the command line, the TOML configurations and the studies when none are
#: given: the singularity-free curvature vector (``SoftArm`` itself defaults to the paper's).
DEFAULT_COORDINATES: Coordinates = "theta_xy"
#: The ``--coordinates`` help of every command.
COORDINATES_HELP = (f"{' or '.join(COORDINATES)} (default {DEFAULT_COORDINATES}: the curvature "
                    "vector, no singularity when a segment is straight; phi_theta: the paper's)")
_CHARTS: dict[str, Chart] = {"phi_theta": PhiThetaChart(), "theta_xy": ThetaXYChart()}


def get_chart(coordinates: object) -> Chart:
    """The chart called ``coordinates`` (one of :data:`COORDINATES`).

    Raises:
        ParameterError: an unknown name.
    """
    try:
        return _CHARTS[coordinates]  # type: ignore[index]
    except (KeyError, TypeError):
        raise ParameterError(f"coordinates must be one of {COORDINATES}, "
                             f"got {coordinates!r}") from None


def chart_for(coordinates: object, n_segments: int, extensible: bool = False,
              twist: bool = False) -> Chart:
    """The chart of an arm's full ``q``: :func:`get_chart`'s, or an :class:`ExtensibleChart`
    around it for extensible or twisting segments."""
    base = get_chart(coordinates)
    if extensible or twist:
        return ExtensibleChart(base, n_segments, extensible, twist)
    return base


def convert(q: object, dq: object, ddq: object, source: str, target: str,
            previous: object | None = None) -> tuple:
    """A trajectory point ``(q, dq, ddq)`` from chart ``source`` to chart ``target`` (through
    the curvature vector; ``previous``: a ``q`` of ``target`` to stay continuous with)."""
    src, dst = get_chart(source), get_chart(target)
    if src is dst:
        return q, dq, ddq
    return dst.from_curvature(*src.to_curvature(q, dq, ddq), previous=previous)
