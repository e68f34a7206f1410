"""pcc-pin: dynamic control of multi-segment soft robots (PCC matched with an augmented rigid
robot, after Katzschmann, Della Santina et al. 2019), on Pinocchio."""

from .errors import PccPinError
from .model.arm import SoftArm
from .model.presets import PRESETS, load_arm

__all__ = ["PRESETS", "PccPinError", "SoftArm", "load_arm"]
__version__ = "0.1.0"
