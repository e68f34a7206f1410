"""URDF text of the augmented rigid robot: ten DH joints per segment (Table I).

Link and joint layout, per segment ``i``::

    S{i-1} --seg{i}_j1--> seg{i}_l1 --seg{i}_j2--> ... --seg{i}_j10--> seg{i}_l10 --fixed--> S{i}

Joint ``j`` turns (or slides) about its own z axis; its placement in its parent is
``Rx(alpha_{j-1})`` (identity for ``j = 1``, whose parent is ``S_{i-1}``). The segment's mass is a
point mass at the origin of ``seg{i}_l5`` (joint 5's body). A fixed joint ``world -> S0`` carries
the base placement, so the model's frames are world frames. A tip payload is a point mass on the
link ``S{n}`` (at its origin, which Pinocchio merges into joint ``seg{n}_j10``'s body).

Extensible segments (``SoftArm(..., extensible=True)``) have the same chain: their elongation
``delta_L`` enters only through the prismatic joints, ``b = (L + delta_L) beta(theta)``, whose
upper limit is then :data:`EXTENSIBLE_LIMIT` ``L`` (elongations up to ``3 L``) instead of ``L``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np


@dataclass(frozen=True)
class JointRow:
    """One row of Table I: ``A_j = Rz(theta_j) Tz(d_j) Rx(alpha_j)``, one joint variable."""

    kind: str  # "revolute" (variable is theta_j) or "prismatic" (variable is d_j)
    variable: str  # what the joint carries, in words
    alpha: float  # [rad], rotation about x after the joint
    has_mass: bool  # the segment's mass sits at this joint's origin


#: Table I of the paper: the ten DH rows of one segment (RRPRRRRPRR).
TABLE_I: tuple[JointRow, ...] = (
    JointRow("revolute", "phi", -math.pi / 2, False),
    JointRow("revolute", "theta/2 - eta", math.pi / 2, False),
    JointRow("prismatic", "b", -math.pi / 2, False),
    JointRow("revolute", "eta", math.pi / 2, False),
    JointRow("revolute", "-phi", 0.0, True),
    JointRow("revolute", "phi", -math.pi / 2, False),
    JointRow("revolute", "eta", math.pi / 2, False),
    JointRow("prismatic", "b", -math.pi / 2, False),
    JointRow("revolute", "theta/2 - eta", math.pi / 2, False),
    JointRow("revolute", "-phi", 0.0, False),
)


#: Revolute limits [rad]: wide, since phi may wind; Pinocchio's dynamics never clip at them.
REVOLUTE_LIMIT = 1000.0

#: Upper limit of the prismatic joints of extensible segments, in units of ``L``: ``b`` stays
#: below ``(L + delta_L) / 2``, so this admits ``delta_L <= 3 L`` (the dynamics never clip).
EXTENSIBLE_LIMIT = 2.0


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (``R = Rz(y) Ry(p) Rx(r)``) of a rotation matrix."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.cos(pitch) > 1e-12:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    return roll, pitch, yaw


def _fmt(values: Sequence[float]) -> str:
    return " ".join(repr(round(float(v), 15) + 0.0) for v in values)


def _link(name: str, mass: float | None = None, izz: float = 0.0) -> str:
    if mass is None and not izz:
        return f"  <link name={quoteattr(name)}/>"
    mass = mass or 0.0
    return (
        f"  <link name={quoteattr(name)}>\n"
        f"    <inertial>\n"
        f'      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
        f'      <mass value="{mass!r}"/>\n'
        f'      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="{izz or 0}"/>\n'
        f"    </inertial>\n"
        f"  </link>"
    )


def _joint(name: str, kind: str, parent: str, child: str, rpy: Sequence[float],
           xyz: Sequence[float] = (0.0, 0.0, 0.0), limit: tuple[float, float] | None = None) -> str:
    lines = [
        f"  <joint name={quoteattr(name)} type={quoteattr(kind)}>",
        f"    <parent link={quoteattr(parent)}/>",
        f"    <child link={quoteattr(child)}/>",
        f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>',
    ]
    if kind != "fixed":
        lo, hi = limit if limit is not None else (-REVOLUTE_LIMIT, REVOLUTE_LIMIT)
        lines.append('    <axis xyz="0 0 1"/>')
        lines.append(f'    <limit lower="{lo!r}" upper="{hi!r}" effort="1000" velocity="1000"/>')
    lines.append("  </joint>")
    return "\n".join(lines)


def augmented_urdf(
    lengths: Sequence[float],
    masses: Sequence[float],
    base: np.ndarray | None = None,
    name: str = "pcc_augmented",
    *,
    payload: float = 0.0,
    extensible: bool = False,
    polar: Sequence[float] | None = None,
) -> str:
    """URDF of the augmented robot for segments of ``lengths`` [m] and ``masses`` [kg].

    ``base`` is the 4x4 world placement of ``S_0`` (identity by default); ``payload`` [kg] a
    point mass at ``S_n``; ``extensible`` widens the prismatic limits (module docstring);
    ``polar`` [kg m^2], given for twisting segments, the polar inertias of their end
    cross-sections (``izz`` of ``seg{i}_l10``, whose joint then turns by ``-phi + psi``).
    """
    base = np.eye(4) if base is None else np.asarray(base, dtype=float)
    parts = [f'<?xml version="1.0"?>\n<robot name={quoteattr(name)}>']
    if extensible:
        parts.append("  <!-- extensible segments: q_i = (bending pair, delta_L_i); the prismatic "
                     "joints carry b = (L_i + delta_L_i) beta(theta_i) -->")
    parts += [_link("world"), _link("S0")]
    parts.append(_joint("world_to_S0", "fixed", "world", "S0", _rpy(base[:3, :3]), base[:3, 3]))
    if polar is not None:
        parts.append("  <!-- twisting segments: q_i = (bending pair, psi_i); joint 10 turns by "
                     "-phi + psi, its link carries the cross-section's polar inertia -->")
    for i, (length, mass) in enumerate(zip(lengths, masses), start=1):
        parent, alpha_prev = f"S{i - 1}", 0.0
        for j, row in enumerate(TABLE_I, start=1):
            child = f"seg{i}_l{j}"
            izz = float(polar[i - 1]) if polar is not None and j == len(TABLE_I) else 0.0
            parts.append(_link(child, float(mass) if row.has_mass else None, izz))
            # b lies in (0, L/2]: the prismatic limits leave room and never clip.
            top = (EXTENSIBLE_LIMIT if extensible else 1.0) * float(length)
            limit = (0.0, top) if row.kind == "prismatic" else None
            parts.append(_joint(f"seg{i}_j{j}", row.kind, parent, child, (alpha_prev, 0.0, 0.0),
                                limit=limit))
            parent, alpha_prev = child, row.alpha
        tip = float(payload) if payload and i == len(lengths) else None
        parts.append(_link(f"S{i}", tip))
        parts.append(_joint(f"seg{i}_end", "fixed", parent, f"S{i}", (alpha_prev, 0.0, 0.0)))
    parts.append("</robot>\n")
    return "\n".join(parts)
