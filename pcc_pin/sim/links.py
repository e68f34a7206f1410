"""The kinematic tree of :class:`~pcc_pin.sim.discretized.DiscretizedArm`: rigid cylinder
links on revolute joint pairs (x, y), optionally with a twist joint (z) each.

Twist (``twist_stiffness``): a PCC segment cannot twist, a silicone one can (``G = E/3``: its
torsional stiffness is about 2/3 of its bending stiffness). With ``twist_stiffness`` given,
each link gets a third joint, about its own axis (local z), after its x and y joints, with a
spring ``twist_stiffness`` and a damper (default: the bending damper scaled like the spring,
the same material time constant, :func:`twist_springs`). The segment moments then also load
the twist joints (``a_j . m_w``, for the z axes too), and the frames ``S_i`` the plant
reports turn with the twist: this is the package's own plant for what unmodelled twist does
to the loop.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import ParameterError
from ..validation import per_segment


def link_chain(link_lengths: Sequence[float], link_masses: Sequence[float], radius: float,
               links_per_segment: int, base: np.ndarray, gravity: np.ndarray, *,
               twist: bool = False) -> tuple[pin.Model, list[int]]:
    """The model: per link an RX then an RY joint (then an RZ joint with ``twist``), the
    link's cylinder (length ``l_i``, mass ``m_i``, radius ``radius`` [m, kg]) on the last of
    them, centre of mass at ``l_i / 2`` on z; the next link's joints at ``Tz(l_i)``.

    Returns:
        The model and the frame ids of ``S_0 .. S_n`` (``S_0`` at ``base``, ``S_i`` the
        distal end of segment ``i``'s last link).
    """
    model = pin.Model()
    model.name = "discretized_arm"
    model.gravity = pin.Motion(np.concatenate([np.asarray(gravity, float), np.zeros(3)]))
    frame_ids = [model.addFrame(pin.Frame("S_0", 0, 0, pin.SE3(base), pin.FrameType.OP_FRAME))]
    parent = 0
    placement = pin.SE3(base)  # of the very first x joint: S_0
    r2 = radius**2
    for i, (l, m) in enumerate(zip(link_lengths, link_masses)):
        l, m = float(l), float(m)
        inertia = pin.Inertia(m, np.array([0.0, 0.0, 0.5 * l]),
                              np.diag([m * (3 * r2 + l * l) / 12] * 2 + [m * r2 / 2]))
        tip = pin.SE3(np.eye(3), np.array([0.0, 0.0, l]))
        for k in range(links_per_segment):
            name = f"seg{i + 1}_link{k + 1}"
            j = model.addJoint(parent, pin.JointModelRX(), placement, f"{name}_rx")
            j = model.addJoint(j, pin.JointModelRY(), pin.SE3.Identity(), f"{name}_ry")
            if twist:
                j = model.addJoint(j, pin.JointModelRZ(), pin.SE3.Identity(), f"{name}_rz")
            model.appendBodyToJoint(j, inertia, pin.SE3.Identity())
            model.addFrame(pin.Frame(name, j, 0, pin.SE3.Identity(), pin.FrameType.BODY))
            parent, placement = j, tip
        frame_ids.append(
            model.addFrame(pin.Frame(f"S_{i + 1}", parent, 0, tip, pin.FrameType.OP_FRAME)))
    return model, frame_ids


def twist_springs(twist_stiffness: object, twist_damping: object, stiffness: np.ndarray,
                  damping: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The twist joints' springs and dampers per segment ``(k_t, c_t)`` [N m/rad, N m s/rad]
    (``(None, None)``: no twist joints); ``c_t`` by default ``damping k_t / stiffness`` (the
    bending's time constant; ``damping`` where ``stiffness`` is 0)."""
    n = len(stiffness)
    if twist_stiffness is None:
        if twist_damping is not None:
            raise ParameterError("twist_damping needs twist_stiffness (the links only twist "
                                 "with a twist joint)")
        return None, None
    kt = per_segment(twist_stiffness, n, "twist_stiffness", positive=False)
    if twist_damping is None:
        return kt, damping * np.divide(kt, stiffness, out=np.ones(n), where=stiffness > 0)
    return kt, per_segment(twist_damping, n, "twist_damping", positive=False)
