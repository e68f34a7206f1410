"""Gymnasium environments on the package's plants (extra ``[rl]``: ``pip install
'pcc-pin[rl]'``).

``import pcc_pin.envs`` registers, with gymnasium:

* ``"pcc_pin/Reach-v0"``: :class:`SoftArmEnv` with ``task="reach"`` (a fixed random target);
* ``"pcc_pin/Track-v0"``: ``task="track"`` (a moving target).

Keyword arguments of ``gymnasium.make`` go to :class:`SoftArmEnv` (``action="pressures"``,
``residual=True``, ``arm=ArmRanges(segments=(3, 3))``, ``plant="discretized"``, ...).
:class:`SoftArmVectorEnv` steps many arms in one call.
"""

from __future__ import annotations

from ..control.mpc import MissingDependencyError

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - the extra is missing
    raise MissingDependencyError("pcc_pin.envs needs gymnasium: pip install 'pcc-pin[rl]'"
                                 ) from exc

from .arms import ArmSource, default_layout, moment_bound
from .soft_arm import SoftArmEnv
from .tasks import Reach, Track
from .vector import SoftArmVectorEnv

__all__ = ["ENV_IDS", "ArmSource", "Reach", "SoftArmEnv", "SoftArmVectorEnv", "Track",
           "default_layout", "moment_bound"]

#: The registered ids and their task.
ENV_IDS = {"pcc_pin/Reach-v0": "reach", "pcc_pin/Track-v0": "track"}

for _id, _task in ENV_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(_id, entry_point="pcc_pin.envs.soft_arm:SoftArmEnv",
                           kwargs={"task": _task},
                           vector_entry_point="pcc_pin.envs.vector:SoftArmVectorEnv")
