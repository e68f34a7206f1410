"""Contact in :class:`~.discretized.DiscretizedArm`'s substep: compliant or rigid.

Compliant (the default): the force ``Q(q, v)`` on the links' capsules
(:class:`~.contact_bodies.LinkContact`, with the capsules of non-adjacent segments against
each other under ``self_contact``) is linearised at the new state, ``Q + dQ/dq h v+ + dQ/dqd
h a``: the matrix gains ``-h dQ/dqd - h^2 dQ/dq`` (not diagonal: a dense solve with
``crba``), the right side ``Q + h dQ/dq v`` (:func:`compliant_acceleration`).

Rigid (``hard_contact=True``): the substep ``(M + A) (v+ - v) = h (rhs - n(q, v)) + J^T P``,
``A = h D + h^2 K`` its implicit armature, with the impulses ``P`` of the balls within one
radius of the scene solved by Pinocchio's PGS on the Delassus matrix ``J (M + A)^-1 J^T``
(:class:`~.hard_contact.RigidContact`, the solve of ``HardContactPlant``;
:func:`rigid_velocity`, :func:`rigid_acceleration`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .contact import Contacts
from .contact_bodies import LinkContact
from .hard_contact import RigidContact


def _mass(model: pin.Model, data: pin.Data, armature: np.ndarray, q: np.ndarray
          ) -> np.ndarray:
    """``M(q) + diag(armature)``, ``M`` of ``crba`` (its upper triangle, mirrored)."""
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T + np.diag(armature)


def compliant_acceleration(model: pin.Model, data: pin.Data, armature: np.ndarray,
                           q: np.ndarray, v: np.ndarray, rhs: np.ndarray, h: float,
                           c: Contacts) -> np.ndarray | None:
    """``a`` of the compliant substep (module docstring) with the contacts ``c`` at ``(q, v)``,
    None without any (the substep is the free one). ``armature`` is the implicit ``A``,
    ``rhs`` the substep's right side without ``n(q, v)``."""
    if not len(c):
        return None
    # (M + A - h dQ/dqd - h^2 dQ/dq) a = rhs + Q + h dQ/dq v - n(q, v): dense
    M = _mass(model, data, armature, q)
    return np.linalg.solve(M - h * c.dv - h * h * c.dq, rhs + c.generalised + h * (
        c.dq @ v) - pin.nonLinearEffects(model, data, q, v))


def rigid_acceleration(rigid: RigidContact, links: LinkContact, model: pin.Model,
                       data: pin.Data, armature: np.ndarray, q: np.ndarray, v: np.ndarray,
                       rhs: np.ndarray, h: float) -> tuple[np.ndarray | None, Contacts]:
    """``(a, contacts)`` of the rigid substep (:func:`rigid_velocity`'s), ``a`` None and no
    contacts without a ball within the margin (the substep is then the free one)."""
    hard = rigid_velocity(rigid, links, model, data, armature, q, v, rhs, h)
    return (None, Contacts.none(len(v))) if hard is None else ((hard[0] - v) / h, hard[1])


def rigid_velocity(rigid: RigidContact, links: LinkContact, model: pin.Model, data: pin.Data,
                   armature: np.ndarray, q: np.ndarray, v: np.ndarray, rhs: np.ndarray,
                   h: float) -> tuple[np.ndarray, Contacts] | None:
    """``(v+, contacts)`` of the rigid substep (module docstring), ``data`` holding the
    forward kinematics and joint Jacobians at ``q``; None without a ball within the margin
    (the substep is then the free one)."""
    balls = links.balls(model, data, rigid.margin)
    if balls is None:
        return None
    centre, Jp, radius, segment, fraction = balls
    prox = rigid.candidates(centre, radius)
    if prox is None:
        return None
    f = rhs - pin.nonLinearEffects(model, data, q, v)
    return rigid.step(_mass(model, data, armature, q), f, v, h, prox, centre, Jp, radius,
                      segment, fraction)
