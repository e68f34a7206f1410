"""Run specifications: everything one closed loop depends on, as frozen, picklable records.

A study is a list of :class:`RunSpec`. A spec holds only numbers, strings and tuples (no
Pinocchio model, no callable), so it pickles to any process or cluster node (about 1 kB),
hashes, and flattens into a CSV row; the arms, the plant and the reference are built *inside*
the task from it (:func:`pcc_pin.studies.run.run_one`). Everything random in a run is drawn
from ``numpy.random.default_rng(spec.seed)``, so a run is a pure function of its spec.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError

#: Simulated plants: ``"pcc"`` (:class:`~pcc_pin.sim.PCCPlant`, the PCC model of the true
#: arm), ``"discretized"`` (:class:`~pcc_pin.sim.DiscretizedArm`, rigid links) or
#: ``"tendon"`` (:class:`~pcc_pin.sim.tendon_plant.TendonPlant` of the true arm with
#: :func:`~pcc_pin.sim.tendon_plant.default_transmission`: the moments allocated to motor
#: angles each tick, the tendons' stiffness acting within it).
PLANTS = ("pcc", "discretized", "tendon")
#: References built into the run (see :func:`pcc_pin.studies.references.build_reference`).
BUILTIN_REFERENCES = ("posture", "lemniscate", "bend")

Floats = tuple[float, ...]
IDENTITY = tuple(np.eye(4).ravel().tolist())


def _floats(value: float | Sequence[float], name: str) -> Floats:
    """A number or a sequence of numbers as a tuple of floats (``InputError`` otherwise)."""
    try:
        if isinstance(value, (int, float, np.integer, np.floating)):
            return (float(value),)
        out = tuple(float(v) for v in np.asarray(value, dtype=float).ravel())
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a number or a sequence of numbers, got "
                         f"{value!r}") from exc
    if not out:
        raise InputError(f"{name} must not be empty")
    return out


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)  # frozen dataclass: normalised in __post_init__


def _number(value: object, name: str, low: float = 0.0, *, strict: bool = True,
            high: float = math.inf) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a number, got {value!r}") from exc
    ok = math.isfinite(x) and (x > low if strict else x >= low) and x < high
    if not ok:
        rng = f"{'>' if strict else '>='} {low:g}"
        rng += "" if high == math.inf else f" and < {high:g}"
        raise InputError(f"{name} must be finite and {rng}, got {value!r}")
    return x


def cell(v: object) -> object:
    """A CSV cell: tuples joined by ';' (one cell per field), floats as ``repr`` (they read
    back exactly), None as ''."""
    if v is None:
        return ""
    if isinstance(v, tuple):
        return ";".join(repr(x) if isinstance(x, float) else str(x) for x in v)
    return repr(v) if isinstance(v, float) else v


@dataclass(frozen=True)
class ArmSpec:
    """An arm (:class:`pcc_pin.SoftArm` arguments) as plain numbers.

    ``length``, ``mass``, ``stiffness``, ``damping``: one value or one per segment [m], [kg],
    [N m/rad], [N m s/rad]; ``base``: 16 numbers, the 4x4 ``S_0`` row by row (identity: z
    up); ``gravity`` [m/s^2]; ``coordinates``: ``"phi_theta"`` or ``"theta_xy"``. The values
    are checked by :class:`SoftArm` when it is built, in the task: a bad one is that run's
    error row, not a refused study.
    """

    n_segments: int = 2
    length: Floats = (0.25,)
    mass: Floats = (0.25,)
    stiffness: Floats = (2.0,)
    damping: Floats = (0.5,)
    base: Floats = IDENTITY
    gravity: Floats = (0.0, 0.0, -9.81)
    coordinates: str = "phi_theta"

    def __post_init__(self) -> None:
        if isinstance(self.n_segments, bool) or not isinstance(self.n_segments,
                                                               (int, np.integer)):
            raise InputError(f"n_segments must be an integer, got {self.n_segments!r}")
        _set(self, "n_segments", int(self.n_segments))
        for name in ("length", "mass", "stiffness", "damping", "base", "gravity"):
            _set(self, name, _floats(getattr(self, name), name))
        for name in ("length", "mass", "stiffness", "damping"):
            if len(getattr(self, name)) not in (1, self.n_segments):
                raise InputError(f"{name} must be 1 or n_segments = {self.n_segments} "
                                 f"numbers, got {len(getattr(self, name))}")
        if len(self.base) != 16:
            raise InputError(f"base must be 16 numbers (a 4x4 transform), got {len(self.base)}")
        if len(self.gravity) != 3:
            raise InputError(f"gravity must be 3 numbers, got {len(self.gravity)}")
        if not isinstance(self.coordinates, str):
            raise InputError(f"coordinates must be a string, got {self.coordinates!r}")

    @classmethod
    def from_arm(cls, arm: Any) -> ArmSpec:
        """The spec of a :class:`pcc_pin.SoftArm` (its per-segment values, base, gravity)."""
        return cls(n_segments=arm.n_segments, length=arm.lengths, mass=arm.masses,
                   stiffness=arm.stiffnesses, damping=arm.dampings,
                   base=np.asarray(arm.base).ravel(), gravity=arm.gravity_vector,
                   coordinates=arm.coordinates)

    def per_segment(self, name: str) -> np.ndarray:
        """``length``/``mass``/``stiffness``/``damping`` broadcast to ``(n_segments,)``."""
        v = np.asarray(getattr(self, name), dtype=float)
        return np.repeat(v, self.n_segments) if v.size == 1 else v

    def build(self, **changes: object) -> Any:
        """The :class:`pcc_pin.SoftArm` (``changes`` override constructor arguments)."""
        from ..model.arm import SoftArm

        kw: dict[str, object] = dict(
            n_segments=self.n_segments, length=self.per_segment("length"),
            mass=self.per_segment("mass"), stiffness=self.per_segment("stiffness"),
            damping=self.per_segment("damping"), base=np.reshape(self.base, (4, 4)),
            gravity=self.gravity, coordinates=self.coordinates)
        kw.update(changes)
        return SoftArm(**kw)  # type: ignore[arg-type]

    def replace(self, **changes: object) -> ArmSpec:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Perturbation:
    """How the controller's model differs from the true arm (an identification error).

    The simulated plant is the true arm (:attr:`RunSpec.arm`). The controller's model is that
    arm with its stiffness (k), damping (beta) and mass (mu) multiplied by per-segment factors
    ``stiffness``, ``damping``, ``mass``, and it believes the actuator gain alpha is ``gain``
    times the true one, so the plant receives ``tau_a / gain`` of each commanded moment
    ``tau_a``. Each is one number or one per segment. ``spread`` in [0, 1) further multiplies
    the model's k, beta and alpha by independent factors uniform in
    ``[1 - spread, 1 + spread]``, drawn from the run's generator. ``initial_std`` [rad] starts
    the plant from random curvature vectors ``theta_xy ~ N(0, initial_std^2)`` (straight and
    at rest when 0).
    """

    stiffness: Floats = (1.0,)
    damping: Floats = (1.0,)
    gain: Floats = (1.0,)
    mass: Floats = (1.0,)
    spread: float = 0.0
    initial_std: float = 0.0

    def __post_init__(self) -> None:
        for name in ("stiffness", "damping", "gain", "mass"):
            v = _floats(getattr(self, name), name)
            if any(not (math.isfinite(x) and x > 0) for x in v):
                raise InputError(f"perturbation factor {name} must be finite and > 0, got {v}")
            _set(self, name, v)
        _set(self, "spread", _number(self.spread, "perturbation spread", strict=False, high=1.0))
        _set(self, "initial_std", _number(self.initial_std, "perturbation initial_std [rad]",
                                          strict=False))

    def replace(self, **changes: object) -> Perturbation:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


@dataclass(frozen=True)
class RunSpec:
    """One closed loop of a study.

    Attributes:
        arm: the true arm: the plant is built from it; the controller's model is it times
            ``perturbation``.
        plant: ``"pcc"`` (:class:`PCCPlant` of the true arm), ``"discretized"``
            (:class:`DiscretizedArm`, ``links_per_segment`` links per segment whose joint
            springs and dampers are ``links_per_segment`` times the segment's, so that in
            series they give it) or ``"tendon"`` (:data:`PLANTS`).
        reference: ``"posture"`` (eq. 24 in the arm's coordinates), ``"lemniscate"`` (eq. 22
            carried over to the arm: ``lemniscate_for``), ``"bend"`` (from straight to random
            bends of 0.2-0.5 rad per segment in random directions drawn from the run's
            generator, quintic over 1.5 s, plus a 0.1 rad oscillation of period 2 s), or
            ``"package.module:function"``, an importable ``function(arm) -> reference`` (it
            must import on the workers too).
        duration [s], rate_hz [Hz]: as :func:`run_closed_loop`.
        kp, kd: gain diagonals (2n,) or one number for all [N m/rad], [N m s/rad]; None: the
            default gains of the controller's model at the rate (``default_gains``). Then
            multiplied by ``kp_scale``, ``kd_scale``.
        perturbation: the model's error, see :class:`Perturbation`.
        seed: the run's generator seed (its only source of randomness).
        settle: figures are taken over ``t >= settle`` [s]; None: the second half.
        stable_tol: the run counts as stable when it ran its duration and the tip error over
            its last 10 % stays below this [m]; None: 5 % of the arm's length.
        max_moment: divergence threshold of the loop [N m].
        max_step: plant substep [s]; None: the plant's default.
        links_per_segment: of the discretized plant.
        blend_time: a tip reference is blended in from the initial tip over this time [s].
        timeout: wall-clock budget of the run [s] (None: none). Past it the run stops with
            status ``"timeout"`` and its figures so far; a run stuck in compiled code for
            ``timeout + TIMEOUT_GRACE`` s in a worker process ends that process (then it is
            retried or reported ``"lost"`` as any lost worker's run); ``TIMEOUT_GRACE`` is 10 s
            or the budget, if shorter (:func:`pcc_pin.studies.budget.grace`).
        label: free text carried into the table.
    """

    arm: ArmSpec = field(default_factory=ArmSpec)
    plant: str = "pcc"
    reference: str = "posture"
    duration: float = 1.0
    rate_hz: float = 1000.0
    kp: Floats | None = None
    kd: Floats | None = None
    kp_scale: float = 1.0
    kd_scale: float = 1.0
    perturbation: Perturbation = field(default_factory=Perturbation)
    seed: int = 0
    settle: float | None = None
    stable_tol: float | None = None
    max_moment: float = 100.0
    max_step: float | None = None
    links_per_segment: int = 6
    blend_time: float = 5.0
    timeout: float | None = None
    label: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.arm, ArmSpec):
            raise InputError(f"arm must be an ArmSpec (ArmSpec.from_arm(arm)), got "
                             f"{type(self.arm).__name__}")
        if not isinstance(self.perturbation, Perturbation):
            raise InputError(f"perturbation must be a Perturbation, got "
                             f"{type(self.perturbation).__name__}")
        if self.plant not in PLANTS:
            raise InputError(f"plant must be one of {PLANTS}, got {self.plant!r}")
        if not isinstance(self.reference, str) or not (
                self.reference in BUILTIN_REFERENCES or ":" in self.reference):
            raise InputError(f"reference must be one of {BUILTIN_REFERENCES} or "
                             f"'package.module:function', got {self.reference!r}")
        for name in ("kp", "kd"):
            if getattr(self, name) is not None:
                _set(self, name, _floats(getattr(self, name), name))
        for name in ("duration", "rate_hz", "max_moment", "blend_time"):
            _set(self, name, _number(getattr(self, name), name,
                                     strict=name != "blend_time"))
        for name in ("kp_scale", "kd_scale"):
            _set(self, name, _number(getattr(self, name), name, strict=False))
        for name in ("settle", "stable_tol", "max_step", "timeout"):
            if getattr(self, name) is not None:
                _set(self, name, _number(getattr(self, name), name, strict=name != "settle"))
        for name, low in (("seed", 0), ("links_per_segment", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise InputError(f"{name} must be an integer >= {low}, got {v!r}")
            _set(self, name, int(v))
        if not isinstance(self.label, str):
            raise InputError(f"label must be a string, got {self.label!r}")

    def replace(self, **changes: object) -> RunSpec:
        """A copy with some fields changed (``dataclasses.replace``, checked again)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def columns(self) -> dict[str, object]:
        """The spec as flat CSV cells (the arm's and the perturbation's fields prefixed)."""
        out: dict[str, object] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (ArmSpec, Perturbation)):
                prefix = "arm" if isinstance(v, ArmSpec) else "model"
                for g in dataclasses.fields(v):
                    out[f"{prefix}_{g.name}"] = cell(getattr(v, g.name))
            else:
                out[f.name] = cell(v)
        return out
