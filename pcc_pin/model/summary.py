"""A printable summary of an arm: its augmented robot and its dynamics at a sample q."""

from __future__ import annotations

import numpy as np

from .arm import SoftArm
from .presets import load_arm


def summary(arm: SoftArm | None = None, q: np.ndarray | None = None) -> str:
    """The augmented robot's size and ``B(q)``, ``G(q)`` at ``q`` (default: a gentle bend)."""
    arm = load_arm("katzschmann2019") if arm is None else arm
    if q is None:
        q = np.tile([0.5, 0.4], arm.n_segments)
    B, G = arm.mass_matrix(q), arm.gravity(q)
    lines = [
        repr(arm),
        f"augmented robot: {arm.model.njoints - 1} joints ({_pattern(arm)} per segment), "
        f"nq = {arm.model.nq}, total mass {arm.masses.sum():.4g} kg",
        f"tip at q = {np.round(q, 3).tolist()}: {np.round(arm.tip(q), 5).tolist()} m",
        "B(q) [kg m^2]:",
        np.array2string(B, precision=3, max_line_width=110),
        "G(q) [N m]: " + np.array2string(G, precision=4, max_line_width=110),
    ]
    return "\n".join(lines)


def _pattern(arm: SoftArm) -> str:
    """Segment 1's joint kinds, e.g. ``RRPRRRRPRR`` (Table I) or ``SPSPS`` (theta_xy)."""
    kinds = {"RZ": "R", "PZ": "P", "Spherical": "S"}
    names = [j.shortname().removeprefix("JointModel") for j, name
             in zip(arm.model.joints, arm.model.names) if name.startswith("seg1_")]
    return "".join(kinds.get(k, "?") for k in names)
