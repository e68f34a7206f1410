"""Plants: simulated arms behind the :class:`Plant` protocol."""

from .discretized import DiscretizedArm
from .pcc_plant import PCCPlant
from .plant import Plant

__all__ = ["DiscretizedArm", "PCCPlant", "Plant"]
