"""The arm of an episode (a fixed preset or a draw from the studies' ranges), its plant, and
the actuation limits derived from it.

Actuation limits: a segment's moment bound is what holds it at the IK's curvature limit
``theta_max`` against its own stiffness, plus the largest gravity moment of the arm beyond it
(all of it straight out sideways)::

    tau_max,i = k_i theta_max + |g| (sum_{j >= i} mu_j) (sum_{j >= i} L_j)      [N m]

and the default chamber layout (four chambers at 0/90/180/270 deg, 0-2 bar) gets the gain
``alpha_i = tau_max,i / (p_max - p_min)`` [N m / bar], so one chamber at full pressure makes
that moment: the two action modes have the same authority.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from ..control.controller import PccController
from ..control.ik import THETA_MAX
from ..errors import InputError
from ..hardware.valves import ChamberLayout
from ..model.arm import SoftArm
from ..model.presets import PRESETS, load_arm
from ..sim.pcc_plant import METHODS, PCCPlant
from ..sim.plant import Plant
from ..studies.grids import ArmRanges, random_arm
from ..studies.run import build_plant
from ..studies.spec import RunSpec

#: The plants an environment can run on (``"pcc"``: :class:`~pcc_pin.sim.PCCPlant`,
#: ``"discretized"``: :class:`~pcc_pin.sim.DiscretizedArm`).
PLANTS = ("pcc", "discretized")


#: The residual mode's controllers, one per arm and rate (:func:`paper_controller`).
_PAPER: weakref.WeakValueDictionary = weakref.WeakValueDictionary()


def paper_controller(arm: SoftArm, rate_hz: float) -> PccController:
    """Eq. (17) alone (``feedback="paper"``: no integral, no modal law, so no state between
    ticks) for ``arm`` at ``rate_hz`` [Hz], one for all environments of that arm object: the
    arms of a vector environment share it (and its constants stay in the caches). Kept while
    an environment holds it (it holds the arm, so the key's ``id`` is not reused meanwhile)."""
    key = (id(arm), float(rate_hz))
    controller = _PAPER.get(key)
    if controller is None or controller.arm is not arm:
        controller = _PAPER[key] = PccController(arm, rate_hz=rate_hz, feedback="paper")
    return controller


def moment_bound(arm: SoftArm) -> np.ndarray:
    """``tau_max,i`` per segment [N m] (module docstring), shape ``(n,)``."""
    g = float(np.linalg.norm(arm.gravity_vector))
    mass_beyond = np.cumsum(arm.masses[::-1])[::-1]
    length_beyond = np.cumsum(arm.lengths[::-1])[::-1]
    return arm.stiffnesses * THETA_MAX + g * mass_beyond * length_beyond


def ranges_bound(ranges: ArmRanges, gravity: float = 9.81) -> np.ndarray:
    """The largest ``tau_max,i`` over ``ranges`` [N m] (every parameter at its top)."""
    n = ranges.segments[1]
    arm = SoftArm(n_segments=n, length=ranges.length[1], mass=ranges.mass[1],
                  stiffness=ranges.stiffness[1], damping=ranges.damping_ratio[1],
                  gravity=(0.0, 0.0, -gravity))
    return moment_bound(arm)


def default_layout(arm: SoftArm, p_min: float = 0.0, p_max: float = 2.0) -> ChamberLayout:
    """Four chambers per segment at 0/90/180/270 deg with ``alpha_i = tau_max,i /
    (p_max - p_min)`` [N m / bar] (module docstring)."""
    return ChamberLayout(arm.n_segments, alpha=moment_bound(arm) / (p_max - p_min),
                         p_min=p_min, p_max=p_max)


@dataclass(frozen=True)
class ArmSource:
    """Where an environment's arms come from: a fixed arm, or a new draw from ``ranges``
    each episode (the studies' :class:`~pcc_pin.studies.grids.ArmRanges`, with a fixed
    segment count so that the spaces stay fixed).

    Args:
        arm: a preset name (:data:`~pcc_pin.model.presets.PRESETS`), a :class:`SoftArm`, or
            an :class:`ArmRanges` with ``segments = (n, n)``.
        plant: one of :data:`PLANTS`.
        links_per_segment: links per segment of the discretized plant.
        plant_method: the step of the ``"pcc"`` plant, one of
            :data:`~pcc_pin.sim.pcc_plant.METHODS` (``PCCPlant``'s ``method``).
        fixed_step, reuse_derivatives: ``PCCPlant``'s (a period in equal steps of at most
            ``max_step`` without error control; steps reusing an earlier one's inertial
            derivatives); ``"pcc"`` only.

    Raises:
        InputError: a field out of its set or range, or ``fixed_step`` /
            ``reuse_derivatives`` with a plant other than ``"pcc"`` (they would be ignored).
    """

    arm: str | SoftArm | ArmRanges = "katzschmann2019"
    plant: str = "pcc"
    links_per_segment: int = 6
    plant_method: str = "ra34pw2"
    fixed_step: bool = False
    reuse_derivatives: bool = False

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise InputError(f"plant must be one of {PLANTS}, got {self.plant!r}")
        if self.plant_method not in METHODS:
            raise InputError(f"plant_method must be one of {METHODS}, got "
                             f"{self.plant_method!r}")
        if isinstance(self.arm, str) and self.arm not in PRESETS:
            raise InputError(f"arm preset {self.arm!r} is unknown; valid names: "
                             f"{sorted(PRESETS)}")
        if isinstance(self.arm, ArmRanges):
            lo, hi = self.arm.segments
            if lo != hi:
                raise InputError(f"arm ranges must fix the segment count (the spaces depend "
                                 f"on it): segments = ({lo}, {hi}); pass e.g. "
                                 f"ArmRanges(segments=({hi}, {hi}))")
        elif not isinstance(self.arm, (str, SoftArm)):
            raise InputError(f"arm must be a preset name, a SoftArm or an ArmRanges, got "
                             f"{type(self.arm).__name__}")
        for name, on in (("fixed_step", self.fixed_step),
                         ("reuse_derivatives", self.reuse_derivatives)):
            if on and self.plant != "pcc":  # PCCPlant's options: the other plant has none
                raise InputError(f"{name} (SoftArmEnv's plant_{name}) is the \"pcc\" plant's "
                                 f"(PCCPlant's), got it with plant={self.plant!r}")
        if not isinstance(self.links_per_segment, int) or self.links_per_segment < 1:
            raise InputError(f"links_per_segment must be an integer >= 1, got "
                             f"{self.links_per_segment!r}")

    @property
    def randomised(self) -> bool:
        """True when each episode draws a new arm."""
        return isinstance(self.arm, ArmRanges)

    def nominal(self) -> SoftArm:
        """The fixed arm, or the first draw of the ranges (seed 0): what sizes the spaces."""
        return self.draw(np.random.default_rng(0))

    def draw(self, rng: np.random.Generator) -> SoftArm:
        """The episode's arm, in ``theta_xy`` coordinates (the controller's curvature
        vectors; a fixed arm is returned as given otherwise)."""
        if isinstance(self.arm, ArmRanges):
            return random_arm(rng, self.arm).build().with_coordinates("theta_xy")
        arm = load_arm(self.arm) if isinstance(self.arm, str) else self.arm
        return arm.with_coordinates("theta_xy")

    def plant_for(self, arm: SoftArm, max_step: float) -> Plant:
        """The plant of ``arm``: a :class:`PCCPlant` stepping by ``plant_method`` (and
        ``fixed_step``, ``reuse_derivatives``), or the
        discretized arm (its joints ``links_per_segment`` times the PCC stiffness and damping,
        as the studies build it)."""
        if self.plant == "pcc":
            return PCCPlant(arm, max_step, method=self.plant_method,
                            fixed_step=self.fixed_step,
                            reuse_derivatives=self.reuse_derivatives)
        spec = RunSpec(plant=self.plant, max_step=max_step,
                       links_per_segment=self.links_per_segment)
        return build_plant(spec, arm, np.ones(arm.n_segments), np.random.default_rng(0))
