"""control layer: estimation, the controller (17) with gains designed for the sampled loop,
the tip IK (21), references, the closed loop and its metrics.

The names most used are importable from here: :func:`default_gains`,
:func:`stability_margin`, :func:`gain_margin`, :func:`check_gains`, :class:`PccController`.
"""

from .controller import PccController
from .gains import check_gains, default_gains
from .stability import gain_margin, stability_margin

__all__ = ["PccController", "check_gains", "default_gains", "gain_margin", "stability_margin"]
