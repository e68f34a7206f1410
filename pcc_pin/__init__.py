"""pcc-pin: dynamic control of multi-segment soft robots (PCC matched with an augmented rigid
robot, after Katzschmann, Della Santina et al. 2019), on Pinocchio."""

from .arm import SoftArm
from .errors import PccPinError
from .presets import PRESETS, load_arm

__all__ = ["PRESETS", "PccPinError", "SoftArm", "load_arm"]
__version__ = "0.1.0"
