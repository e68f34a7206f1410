"""The link chain of :class:`~pcc_pin.sim.discretized.DiscretizedArm` (its module docstring has
the model): per link an RX then an RY joint (then an RZ joint with twist), a uniform solid
cylinder on the last of them.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def link_chain(n_segments: int, links_per_segment: int, link_lengths: np.ndarray,
               masses: np.ndarray, radius: float, base: np.ndarray, gravity: np.ndarray,
               twist: bool) -> tuple[pin.Model, list[int]]:
    """``(model, frame ids of S_0 .. S_n)``: segment ``i`` of ``links_per_segment`` links of
    length ``link_lengths[i]`` [m], mass ``masses[i] / links_per_segment`` [kg] each, radius
    ``radius`` [m]; ``S_0`` at ``base``, ``S_i`` at the distal end of segment ``i``'s last
    link."""
    model = pin.Model()
    model.name = "discretized_arm"
    model.gravity = pin.Motion(np.concatenate([gravity, np.zeros(3)]))
    frame_ids: list[int] = [
        model.addFrame(pin.Frame("S_0", 0, 0, pin.SE3(base), pin.FrameType.OP_FRAME))
    ]
    parent = 0
    placement = pin.SE3(base)  # of the very first x joint: S_0
    r2 = radius**2
    for i in range(n_segments):
        l = float(link_lengths[i])
        m = float(masses[i]) / links_per_segment
        inertia = pin.Inertia(
            m,
            np.array([0.0, 0.0, 0.5 * l]),
            np.diag([m * (3 * r2 + l * l) / 12] * 2 + [m * r2 / 2]),
        )
        tip = pin.SE3(np.eye(3), np.array([0.0, 0.0, l]))
        for k in range(links_per_segment):
            name = f"seg{i + 1}_link{k + 1}"
            jx = model.addJoint(parent, pin.JointModelRX(), placement, f"{name}_rx")
            jy = model.addJoint(jx, pin.JointModelRY(), pin.SE3.Identity(), f"{name}_ry")
            if twist:
                jy = model.addJoint(jy, pin.JointModelRZ(), pin.SE3.Identity(), f"{name}_rz")
            model.appendBodyToJoint(jy, inertia, pin.SE3.Identity())
            model.addFrame(pin.Frame(name, jy, 0, pin.SE3.Identity(), pin.FrameType.BODY))
            parent, placement = jy, tip
        frame_ids.append(
            model.addFrame(pin.Frame(f"S_{i + 1}", parent, 0, tip, pin.FrameType.OP_FRAME))
        )
    return model, frame_ids
