"""Rigid robots to carry a soft arm: the UR5 and the Panda of example-robot-data.

The URDFs and meshes are installed with ``example-robot-data`` (``pip install
'pcc-pin[robots]'``; no network): loaded through ``example_robot_data.load`` when that Python
module exists, else built with Pinocchio from the shared data directory (example-robot-data
>= 6 ships the data only). :func:`load_rigid_robot` returns the ``pin.RobotWrapper`` (model,
visual and collision models), with the joints that do not move the flange (the Panda's
fingers) locked at their default values unless asked otherwise.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InputError


@dataclass(frozen=True)
class RigidSpec:
    """Where a rigid robot's URDF lives (relative to ``example-robot-data/robots``), its default
    flange frame, a default pose of all its joints (flange pointing down, so a soft arm hangs
    below it) and the joints :func:`load_rigid_robot` locks by default (held at that pose)."""

    urdf: str
    flange: str
    q_default: tuple[float, ...]
    locked: tuple[str, ...] = ()


RIGID_ROBOTS: dict[str, RigidSpec] = {
    "ur5": RigidSpec(
        "ur_description/urdf/ur5_robot.urdf", "tool0", (0.0, -1.57, 1.57, -1.57, -1.57, 0.0)
    ),
    "panda": RigidSpec(
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        (0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398, 0.04, 0.04),
        ("panda_finger_joint1", "panda_finger_joint2"),
    ),
}


def robot_data_share() -> Path:
    """The ``share`` directory holding ``example-robot-data/robots`` (cmeel wheel or ROS)."""
    candidates = [Path(p) / "cmeel.prefix" / "share" for p in sys.path if p]
    candidates.append(Path(sys.prefix) / "share")
    for env in ("AMENT_PREFIX_PATH", "ROS_PACKAGE_PATH", "CMAKE_PREFIX_PATH"):
        candidates += [Path(p) / "share" for p in os.environ.get(env, "").split(os.pathsep) if p]
    for c in candidates:
        if (c / "example-robot-data" / "robots").is_dir():
            return c
    raise InputError(
        "the UR5 and Panda come from example-robot-data, which is not installed: "
        "pip install 'pcc-pin[robots]' (or example-robot-data)"
    )


def _load(robot_name: str) -> pin.RobotWrapper:
    try:
        import example_robot_data  # type: ignore[import-not-found]

        return example_robot_data.load(robot_name)
    except ImportError:
        pass  # example-robot-data >= 6 ships the data only
    share = robot_data_share()
    urdf = share / "example-robot-data" / "robots" / RIGID_ROBOTS[robot_name].urdf
    return pin.RobotWrapper.BuildFromURDF(str(urdf), package_dirs=[str(share)])


def load_rigid_robot(robot_name: str, lock: bool = False) -> pin.RobotWrapper:
    """The rigid robot ``robot_name`` (``"ur5"`` or ``"panda"``) with its visual meshes; with
    ``lock``, its :attr:`RigidSpec.locked` joints are removed (held at ``q_default``:
    ``pin.buildReducedModel``, geometry models included) and ``q_default`` of the rest is
    the wrapper's ``q0``."""
    if robot_name not in RIGID_ROBOTS:
        raise InputError(f"robot_name must be one of {sorted(RIGID_ROBOTS)}, got {robot_name!r}")
    robot = _load(robot_name)
    spec = RIGID_ROBOTS[robot_name]
    q_full = np.array(spec.q_default)
    if not lock or not spec.locked:
        robot.q0 = q_full
        return robot
    model = robot.model
    ids = [model.getJointId(name) for name in spec.locked]
    reduced, geoms = pin.buildReducedModel(model, [robot.visual_model, robot.collision_model],
                                           ids, q_full)
    out = pin.RobotWrapper(reduced, geoms[1], geoms[0])
    keep = [model.joints[j].idx_q for j in range(1, model.njoints) if j not in ids]
    out.q0 = q_full[keep]
    return out
