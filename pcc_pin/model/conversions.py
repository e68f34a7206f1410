r"""The paper's ``(phi, theta)`` to and from the curvature vector ``(theta_x, theta_y)``.

Per segment ``c = (theta_x, theta_y) = theta e_r`` with ``e_r = (cos phi, sin phi)`` and
``e_t = (-sin phi, cos phi)``; its rates are

.. math::

    \dot c &= \dot\theta \, e_r + \theta \dot\phi \, e_t, \\
    \ddot c &= (\ddot\theta - \theta \dot\phi^2) \, e_r
              + (\theta \ddot\phi + 2 \dot\theta \dot\phi) \, e_t.

The inverse is many-valued: ``(phi + 2 pi k, theta)`` and ``(phi + pi + 2 pi k, -theta)`` name
the same shape, and at ``theta = 0`` phi is undefined. One rule picks the name everywhere in
the package (:func:`nearest_names`): the name nearest a reference ``(phi_r, theta_r)`` in the
distance ``(theta - theta_r)^2 + w (phi - phi_r)^2`` with ``w = max(|theta|, |theta_r|)^2``,
which weighs phi by how much it means (nothing when straight). Arrays have shape ``(2 n,)`` or
``(..., 2 n)``: every segment of every row at once.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import NonFiniteError, ShapeError

#: A segment straighter than this [rad] keeps the reference's phi (its own is noise).
STRAIGHT_BELOW = 1e-9

#: Regularisation [rad] of ``phi' = theta e_t . c' / (theta^2 + eps^2)`` for online use near
#: straight (the estimator, the IK's output): exact to ``(eps/theta)^2`` and bounded by
#: ``|c'| / (2 eps)``. Offline conversions use ``eps = 0`` (exact; ``phi' = 0`` when straight).
PHI_RATE_EPS = 1e-3


def _check(value: object, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``value`` as a finite float array of shape ``(..., 2 n)`` (or exactly ``shape``)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be an array of numbers, got {value!r}") from exc
    if shape is not None and arr.shape != shape:
        raise ShapeError(f"{name} must have shape {shape} (the shape of q), got {arr.shape}")
    if arr.ndim == 0 or arr.shape[-1] == 0 or arr.shape[-1] % 2:
        raise ShapeError(f"{name} must have shape (..., 2 n) with n >= 1 segments, got shape "
                         f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _pairs(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return q[..., 0::2], q[..., 1::2]


def _join(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(a.shape[:-1] + (2 * a.shape[-1],))
    out[..., 0::2], out[..., 1::2] = a, b
    return out


def nearest_names(phi: np.ndarray, theta: np.ndarray, ref_phi: np.ndarray,
                  ref_theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of the names ``(phi + 2 pi k, theta)``, ``(phi + pi + 2 pi k, -theta)`` of each shape,
    the one nearest ``(ref_phi, ref_theta)`` (module docstring); segments straighter than
    :data:`STRAIGHT_BELOW` take ``ref_phi``.

    Returns:
        ``(phi, theta, flipped)``: the names, and where the second form was taken (there a
        theta rate changes sign too).
    """
    two_pi = 2.0 * math.pi
    p1 = phi + two_pi * np.floor((ref_phi - phi) / two_pi + 0.5)
    p2 = phi + math.pi
    p2 = p2 + two_pi * np.floor((ref_phi - p2) / two_pi + 0.5)
    w = np.maximum(np.abs(theta), np.abs(ref_theta)) ** 2
    flip = (theta + ref_theta) ** 2 + w * (p2 - ref_phi) ** 2 < \
        (theta - ref_theta) ** 2 + w * (p1 - ref_phi) ** 2
    straight = np.abs(theta) < STRAIGHT_BELOW
    out_phi = np.where(straight, ref_phi, np.where(flip, p2, p1))
    return out_phi, np.where(flip, -theta, theta), flip & ~straight


def _nearest_name(phi: float, theta: float, ref_phi: float, ref_theta: float
                  ) -> tuple[float, float, bool]:
    """:func:`nearest_names` of one segment, in plain floats (the controller's per-tick
    call: numpy's per-call overhead made the vectorised rule ~30 us at three segments)."""
    two_pi = 2.0 * math.pi
    p1 = phi + two_pi * math.floor((ref_phi - phi) / two_pi + 0.5)
    p2 = phi + math.pi
    p2 = p2 + two_pi * math.floor((ref_phi - p2) / two_pi + 0.5)
    w = max(abs(theta), abs(ref_theta)) ** 2
    flip = (theta + ref_theta) ** 2 + w * (p2 - ref_phi) ** 2 < \
        (theta - ref_theta) ** 2 + w * (p1 - ref_phi) ** 2
    if abs(theta) < STRAIGHT_BELOW:
        return ref_phi, -theta if flip else theta, False
    return (p2, -theta, True) if flip else (p1, theta, False)


def rename(q: object, dq: object, reference: object) -> tuple[np.ndarray, np.ndarray]:
    """``(q, dq)`` in ``(phi, theta)`` under the names nearest ``reference`` (same shape)."""
    if type(q) is np.ndarray and q.ndim == 1 and type(dq) is np.ndarray and \
            type(reference) is np.ndarray and q.shape == dq.shape == reference.shape and \
            q.size % 2 == 0 and math.isfinite(float(q.sum() + dq.sum() + reference.sum())):
        ql, dql, rl = q.tolist(), dq.tolist(), reference.tolist()  # one arm: plain floats
        for i in range(0, len(ql), 2):
            ql[i], ql[i + 1], flip = _nearest_name(ql[i], ql[i + 1], rl[i], rl[i + 1])
            if flip:
                dql[i + 1] = -dql[i + 1]
        return np.array(ql), np.array(dql)
    qa = _check(q, "q")
    dqa = _check(dq, "dq", qa.shape)
    ref = _check(reference, "reference", qa.shape)
    phi, theta, flip = nearest_names(*_pairs(qa), *_pairs(ref))
    dphi, dtheta = _pairs(dqa)
    return _join(phi, theta), _join(dphi, np.where(flip, -dtheta, dtheta))


def phi_theta_to_theta_xy(q: object, dq: object | None = None, ddq: object | None = None
                          ) -> np.ndarray | tuple[np.ndarray, ...]:
    """``(phi_i, theta_i)`` -> ``(theta_x, theta_y)_i``; with ``dq`` (and ``ddq``) their rates.

    Args:
        q: ``[phi_1, theta_1, ..., phi_n, theta_n]`` [rad], shape ``(2 n,)`` or ``(..., 2 n)``.
        dq, ddq: rates [rad/s], [rad/s^2], same shape, or None.

    Returns:
        ``c`` if ``dq`` is None, else ``(c, dc)``, or ``(c, dc, ddc)`` with ``ddq``.

    Raises:
        ShapeError, NonFiniteError: naming the offending argument.
    """
    qa = _check(q, "q")
    phi, theta = _pairs(qa)
    cp, sp = np.cos(phi), np.sin(phi)
    c = _join(theta * cp, theta * sp)
    if dq is None:
        return c
    dphi, dtheta = _pairs(_check(dq, "dq", qa.shape))
    r, t = dtheta, theta * dphi  # radial, tangential components of c'
    dc = _join(r * cp - t * sp, r * sp + t * cp)
    if ddq is None:
        return c, dc
    ddphi, ddtheta = _pairs(_check(ddq, "ddq", qa.shape))
    r, t = ddtheta - theta * dphi * dphi, theta * ddphi + 2.0 * dtheta * dphi
    return c, dc, _join(r * cp - t * sp, r * sp + t * cp)


def theta_xy_to_phi_theta(c: object, dc: object | None = None, ddc: object | None = None,
                          previous: object | None = None, eps: float = 0.0
                          ) -> np.ndarray | tuple[np.ndarray, ...]:
    """``(theta_x, theta_y)_i`` -> ``(phi_i, theta_i)``; with ``dc`` (and ``ddc``) the rates.

    Without ``previous``: ``phi = atan2(theta_y, theta_x)`` in ``(-pi, pi]``, ``theta >= 0``
    (``phi = 0`` when straight). With ``previous`` (``(phi, theta)`` of the same shape, e.g.
    the last estimate), each segment gets the name nearest it (:func:`nearest_names`), so phi
    neither wraps nor jumps by pi as the segment passes through straight.

    Rates of the chosen name: ``theta' = e_r . c'``, ``phi' = theta e_t . c' / (theta^2 +
    eps^2)`` (``eps = 0``: exact, and ``phi' = 0`` where straight; online callers pass
    :data:`PHI_RATE_EPS`), ``theta'' = e_r . c'' + theta phi'^2``, ``phi'' = theta (e_t . c''
    - 2 theta' phi') / (theta^2 + eps^2)``.

    Raises:
        ShapeError, NonFiniteError: naming the offending argument.
    """
    ca = _check(c, "c")
    tx, ty = _pairs(ca)
    theta = np.hypot(tx, ty)
    phi = np.arctan2(ty, tx)
    if previous is None:
        phi = np.where(theta < STRAIGHT_BELOW, 0.0, phi)
    else:
        phi, theta, _ = nearest_names(phi, theta, *_pairs(_check(previous, "previous", ca.shape)))
    q = _join(phi, theta)
    if dc is None:
        return q
    cp, sp = np.cos(phi), np.sin(phi)
    den = theta * theta + eps * eps
    # ~ 1/theta; 0 where straight (the kept phi does not move)
    inv = np.divide(theta, den, out=np.zeros_like(theta), where=np.abs(theta) >= STRAIGHT_BELOW)
    dx, dy = _pairs(_check(dc, "dc", ca.shape))
    dtheta, dphi = cp * dx + sp * dy, inv * (cp * dy - sp * dx)
    dq = _join(dphi, dtheta)
    if ddc is None:
        return q, dq
    ax, ay = _pairs(_check(ddc, "ddc", ca.shape))
    ddtheta = cp * ax + sp * ay + theta * dphi * dphi
    ddphi = inv * (cp * ay - sp * ax - 2.0 * dtheta * dphi)
    return q, dq, _join(ddphi, ddtheta)
