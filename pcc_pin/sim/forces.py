"""External forces on a plant's arm: loads at backbone points, over time or from the state.

One mechanism serves every external force of the plants (contact, :mod:`.contact`; a push
or a payload's pull, :class:`PointLoad`): forces ``f_k`` [N] and moments ``m_k`` [N m] (world
axes) at material points of the backbone (segment ``i_k``, fraction ``u_k``,
:func:`~pcc_pin.model.backbone.backbone_points`) enter (16) as the generalised force

    Q = sum_k J_p,k^T f_k + J_w,k^T m_k,

and, where a force depends on the point's position and velocity with the derivatives
``F_p = df/dp``, ``F_v = df/dpdot`` (3x3 each), the plant's implicit step takes

    dQ/dq ~ sum_k J_p,k^T F_p,k J_p,k,     dQ/dqd = sum_k J_p,k^T F_v,k J_p,k

as its Jacobian (``dJ_p^T/dq f``, the loads' geometric stiffness, is left out: it is of the
order of the force times the curvature, not stiff, and ROS2 keeps its order for any
Jacobian, being a W-method; a stiff contact's ``F_p`` is what must be implicit).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..model.arm import SoftArm
from ..model.backbone import BackbonePoints, backbone_points
from ..validation import as_vector

#: A load's value: a constant (3,), or a function of time [s], or of time, the point's world
#: position [m] and velocity [m/s] (3,), returning (3,).
Value = object


def generalised_force(points: BackbonePoints, force: np.ndarray, moment: np.ndarray | None,
                      force_position: np.ndarray | None = None,
                      force_velocity: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """``(Q, dQ/dq, dQ/dqd)`` (module docstring) of ``force`` (k, 3) [N] and ``moment``
    (k, 3) [N m] at ``points``; the derivatives None where ``force_position`` /
    ``force_velocity`` (k, 3, 3) are."""
    Jp = points.linear
    Q = np.einsum("kam,ka->m", Jp, force)
    if moment is not None:
        Q += np.einsum("kam,ka->m", points.angular, moment)
    dq = None if force_position is None else np.einsum("kam,kab,kbn->mn", Jp, force_position, Jp)
    dv = None if force_velocity is None else np.einsum("kam,kab,kbn->mn", Jp, force_velocity, Jp)
    return Q, dq, dv


@dataclass(frozen=True)
class PointLoad:
    """A force and a moment (world axes) at the material point ``fraction`` of segment
    ``segment`` (default: the tip, ``S_n``'s origin), each a constant (3,), a function
    ``f(t)`` or a function ``f(t, p, pdot)`` of the time [s] and the point's world position
    [m] and velocity [m/s] (no derivative: such a load is explicit in the implicit step).

    Attributes:
        segment: ``1 .. n`` (0: the last).
        fraction: in [0, 1] (1: the segment's end ``S_i``).
        force: [N].
        moment: [N m].
    """

    force: Value = None
    moment: Value = None
    segment: int = 0
    fraction: float = 1.0
    #: ``{"force": ..., "moment": ...}``: whether each is a function of the point's state
    #: (read once here: ``inspect.signature`` is too slow for every step's stages)
    _of_state: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_of_state", {
            name: callable(v) and _arity(v) >= 3
            for name, v in (("force", self.force), ("moment", self.moment))})

    def value(self, which: Value, t: float, p: np.ndarray | None, pdot: np.ndarray | None,
              name: str) -> np.ndarray:
        """The force or moment ``which`` at time ``t`` [s] and the point's ``p``, ``pdot``
        (None: a plant that does not know them; a state-dependent load is refused)."""
        if which is None:
            return np.zeros(3)
        if callable(which):
            if self._of_state[name]:
                if p is None:
                    raise ParameterError(f"PointLoad.{name}: this plant takes loads of time "
                                         "only (f(t)), not of the point's state")
                out = which(t, p, pdot)
            else:
                out = which(t)
        else:
            out = which
        unit = "N" if name == "force" else "N m"
        return as_vector(out, 3, f"PointLoad.{name} (3 numbers [{unit}])")


def _arity(fn: Callable[..., object]) -> int:
    """Positional parameters of ``fn`` (3: ``f(t, p, pdot)``; else ``f(t)``)."""
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):  # a builtin without a signature: f(t)
        return 1
    return sum(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) for p in params)


def frame_wrenches(loads: list[PointLoad], n_segments: int, t: float
                   ) -> dict[int, np.ndarray] | None:
    """The model's ``wrenches`` ``{i: (f, m)}`` at ``S_i`` of ``loads`` at time ``t`` [s], for
    the plants whose loads act at the frames only (``DiscretizedArm``, ``HybridPlant``).

    Raises:
        ParameterError: a load not at a segment's end (``fraction`` 1).
    """
    if not loads:
        return None
    out: dict[int, np.ndarray] = {}
    for ld in loads:
        if ld.fraction != 1.0:
            raise ParameterError("this plant takes loads at the frames S_i only (fraction = 1), "
                                 f"got fraction {ld.fraction}")
        i = ld.segment or n_segments
        w = np.concatenate([ld.value(ld.force, t, None, None, "force"),
                            ld.value(ld.moment, t, None, None, "moment")])
        out[i] = out.get(i, 0.0) + w
    return out


def loads_of(n_segments: int, tip_force: Value = None,
             wrenches: Mapping[int, object] | None = None) -> list[PointLoad]:
    """:class:`PointLoad` s of the model's ``tip_force`` (3,) [N] at ``S_n`` and
    ``wrenches`` ``{i: (f, m)}`` at ``S_i`` (:mod:`pcc_pin.model.loads`; each also a
    function of time returning those)."""
    out = []
    if tip_force is not None:
        out.append(PointLoad(force=tip_force, segment=n_segments))
    for i, w in (wrenches or {}).items():
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 1 <= i <= n_segments:
            raise ParameterError(f"wrenches: frame index {i!r} is not one of S_1 .. "
                                 f"S_{n_segments}")
        if callable(w):
            out.append(PointLoad(force=_part(w, 0), moment=_part(w, 3), segment=int(i)))
        else:
            w6 = as_vector(w, 6, f"wrenches[{i}] (force [N], moment [N m] at S_{i})")
            out.append(PointLoad(force=w6[:3], moment=w6[3:], segment=int(i)))
    return out


def _part(w: Callable[..., object], start: int) -> Callable[[float], np.ndarray]:
    def part(t: float) -> np.ndarray:
        return as_vector(w(t), 6, "a wrench function's value (6 numbers)")[start: start + 3]
    return part


class Loads:
    """The :class:`PointLoad` s on a plant's arm: their generalised force at ``(t, q, qd)``
    (:func:`generalised_force`; no derivatives: see :class:`PointLoad`)."""

    def __init__(self, arm: SoftArm, loads: list[PointLoad]) -> None:
        n = arm.n_segments
        self.arm, self.loads = arm, list(loads)
        for ld in self.loads:
            if not isinstance(ld, PointLoad):
                raise ParameterError(f"loads must be PointLoad objects, got {ld!r}")
        self._segment = np.array([ld.segment or n for ld in self.loads], dtype=int)
        self._fraction = np.array([ld.fraction for ld in self.loads], dtype=float)
        if len(self.loads):  # checks the indices and fractions once
            backbone_points(arm, np.zeros(arm.nq), self._segment, self._fraction)

    def __bool__(self) -> bool:
        return bool(self.loads)

    def generalised(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``Q`` (nq,) at time ``t`` [s] and state ``(q, v)``."""
        pts = backbone_points(self.arm, q, self._segment, self._fraction)
        f = np.empty((len(self.loads), 3))
        m = np.empty((len(self.loads), 3))
        for k, ld in enumerate(self.loads):
            pd = pts.linear[k] @ v
            f[k] = ld.value(ld.force, t, pts.position[k], pd, "force")
            m[k] = ld.value(ld.moment, t, pts.position[k], pd, "moment")
        return generalised_force(pts, f, m)[0]
