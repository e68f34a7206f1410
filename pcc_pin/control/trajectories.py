"""References of the paper: the tip lemniscate (22) and the posture trajectory (24).

A reference is any callable ``t -> (x, dx, ddx)``: a tip target (each of shape (3,), world,
[m], [m/s], [m/s^2]) or a configuration target (each of shape (2n,)).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..errors import InputError
from ..model.arm import SoftArm
from ..model.charts import Coordinates, convert

Reference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


def lemniscate(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Eq. (22), Gerono's lemniscate [m], and its rates:
    :math:`p_d(t) = \big(-0.25,\ \tfrac13 \cos\tfrac{\pi t}{5},\
    -0.5 + \tfrac16 \sin\tfrac{2 \pi t}{5}\big)`."""
    w1, w2 = math.pi / 5, 2 * math.pi / 5
    p = np.array([-0.25, math.cos(w1 * t) / 3, -0.5 + math.sin(w2 * t) / 6])
    dp = np.array([0.0, -w1 * math.sin(w1 * t) / 3, w2 * math.cos(w2 * t) / 6])
    ddp = np.array([0.0, -w1 * w1 * math.cos(w1 * t) / 3, -w2 * w2 * math.sin(w2 * t) / 6])
    return p, dp, ddp


#: The arm eq. (22) is sized for: Sec. VI's 1 m arm hanging from the world origin
#: (``S_0`` turned by pi about x, :func:`~pcc_pin.model.presets.hanging_base`).
LEMNISCATE_ARM_LENGTH = 1.0
_LEMNISCATE_BASE = np.diag([1.0, -1.0, -1.0])
#: The centre of eq. (22)'s figure eight [m] (the mean of ``p_22`` over a period).
LEMNISCATE_CENTRE = np.array([-0.25, 0.0, -0.5])


def lemniscate_for(arm: SoftArm) -> Reference:
    r"""Eq. (22) carried over to ``arm``: the same path relative to ``S_0`` (its position and
    orientation), scaled by the arm's length over the 1 m it was written for; the same period:

    .. math:: p(t) = p_0 + \frac{L}{1\,\mathrm{m}} R_0 R_\mathrm{paper}^T p_{22}(t)

    with :math:`(p_0, R_0)` the arm's base, :math:`L` its length and :math:`R_\mathrm{paper}`
    the paper's hanging base; for ``katzschmann2019-sim`` this is eq. (22) itself.

    Raises:
        InputError: an arm that cannot follow the path at any such scale, naming why: a
            1-segment inextensible arm's tip reaches only a surface (two coordinates for
            three of position); an arm whose tip cannot reach the path's centre
            (:data:`LEMNISCATE_CENTRE`, scaled; a 2-segment arm reaches a point that near
            ``S_0`` only bent far off its axis).
    """
    if arm.n_segments == 1 and not arm.extensible:
        raise InputError("lemniscate: a 1-segment inextensible arm's tip reaches only a "
                         "surface (2 coordinates, phi and theta, for 3 of position): it cannot "
                         "follow a 3-D tip path; use the posture reference, or 3+ segments")
    R = arm.base[:3, :3] @ _LEMNISCATE_BASE.T * (float(arm.lengths.sum()) / LEMNISCATE_ARM_LENGTH)
    p0 = arm.base[:3, 3].copy()
    _check_centre(arm, p0 + R @ LEMNISCATE_CENTRE)

    def scaled(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, dp, ddp = lemniscate(t)
        return p0 + R @ p, R @ dp, R @ ddp

    return scaled


def _check_centre(arm: SoftArm, centre: np.ndarray) -> None:
    """Raise :class:`InputError` unless the tip reaches the scaled lemniscate's ``centre``."""
    from .ik import REACH_TOLERANCE, THETA_MAX, nearest_reachable  # ik imports the charts

    _, err = nearest_reachable(arm, centre)  # err: the nearest tip found (a local search)
    length = float(arm.lengths.sum())
    if err > REACH_TOLERANCE * length:
        r = float(np.linalg.norm(centre - arm.base[:3, 3]))
        raise InputError(
            f"lemniscate: its centre scaled to this {arm.n_segments}-segment arm, "
            f"{np.round(centre, 4).tolist()} m, {r:.3g} m from S_0 ({r / length:.2f} of the "
            f"length), is out of reach: no tip with |theta_i| <= {THETA_MAX:.3g} rad comes "
            f"within {REACH_TOLERANCE * length:.3g} m of it (eq. 22 is laid out for Sec. VI's "
            "4-segment arm): use the posture reference, 3+ segments, or a tip reference of "
            "your own")


def posture_reference(t: float, n_segments: int = 3, coordinates: Coordinates = "phi_theta"
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Eq. (24): :math:`\phi_i = \pi + \cos(2 t + (i-1) \pi/3)`,
    :math:`\theta_i = 0.2 - 0.2 \cos(\pi t)` for :math:`t \le 1` s and 0.4 after,
    ``q = [phi_1, theta_1, ...]`` [rad]; converted to ``coordinates`` (the same shapes, rates
    and accelerations)."""
    q, dq, ddq = (np.zeros(2 * n_segments) for _ in range(3))
    for i in range(n_segments):
        a = 2 * t + i * math.pi / 3
        q[2 * i], dq[2 * i], ddq[2 * i] = math.pi + math.cos(a), -2 * math.sin(a), -4 * math.cos(a)
        if t <= 1.0:
            c, s = math.cos(math.pi * t), math.sin(math.pi * t)
            q[2 * i + 1] = 0.2 - 0.2 * c
            dq[2 * i + 1] = 0.2 * math.pi * s
            ddq[2 * i + 1] = 0.2 * math.pi ** 2 * c
        else:
            q[2 * i + 1] = 0.4
    return convert(q, dq, ddq, "phi_theta", coordinates)


def smooth_step(u: float) -> tuple[float, float, float]:
    """``(s, ds/du, d^2s/du^2)`` of the minimum-jerk step ``s = 10 u^3 - 15 u^4 + 6 u^5`` at
    ``u`` (clipped to [0, 1])."""
    u = min(max(u, 0.0), 1.0)
    return (u ** 3 * (10 - 15 * u + 6 * u * u), 30 * u * u * (1 - u) ** 2,
            60 * u * (1 - u) * (1 - 2 * u))


def blend(reference: Reference, start: np.ndarray, duration: float) -> Reference:
    """``reference`` reached from a fixed ``start`` point over ``duration`` [s].

    ``x(t) = start + s(t) (r(t) - start)`` with the quintic ``s = 10 u^3 - 15 u^4 + 6 u^5``,
    ``u = t / duration``: position, velocity and acceleration stay continuous.
    """
    p0 = np.asarray(start, dtype=float).ravel().tolist()

    def blended(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r, dr, ddr = reference(t)
        if t >= duration:
            return r, dr, ddr
        s, ds, dds = smooth_step(max(t, 0.0) / duration)
        ds, dds = ds / duration, dds / duration ** 2
        # per entry in Python floats: the same operations in the same order as on numpy
        # vectors (the same bits), without 11 numpy calls of ~0.4 us each (once a tick)
        x, v, a = [], [], []
        for p, ri, dri, ddri in zip(p0, *(np.asarray(y, dtype=float).tolist()
                                          for y in (r, dr, ddr))):
            e = ri - p
            x.append(p + s * e)
            v.append(s * dri + ds * e)
            a.append(s * ddri + 2 * ds * dri + dds * e)
        return np.array(x), np.array(v), np.array(a)

    return blended
