"""pcc-pin: dynamic control of multi-segment soft robots (PCC matched with an augmented rigid
robot, after Katzschmann, Della Santina et al. 2019), on Pinocchio.

The public names are importable from here; those of the upper layers are imported on first
use (``import pcc_pin`` loads the model, not the simulators, the controller or meshcat).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .errors import PccPinError
from .model.arm import SoftArm
from .model.presets import PRESETS, load_arm

if TYPE_CHECKING:
    from .control.closed_loop import run_closed_loop
    from .control.controller import PccController
    from .identification import identify_from_steps
    from .model.hybrid import HybridArm
    from .sim import DiscretizedArm, PCCPlant
    from .viewer import ArmViewer

__all__ = ["PRESETS", "ArmViewer", "DiscretizedArm", "HybridArm", "PCCPlant", "PccController",
           "PccPinError", "SoftArm", "identify_from_steps", "load_arm", "run_closed_loop"]
__version__ = "0.1.0"

_LAZY = {"PCCPlant": ".sim", "DiscretizedArm": ".sim", "PccController": ".control.controller",
         "run_closed_loop": ".control.closed_loop", "identify_from_steps": ".identification",
         "ArmViewer": ".viewer", "HybridArm": ".model.hybrid"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pcc_pin' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
