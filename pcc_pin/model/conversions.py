"""Conversions between the paper's ``(phi, theta)`` and the curvature vector ``(theta_x, theta_y)``.

Per segment ``(theta_x, theta_y) = theta (cos phi, sin phi)``, with rates

    theta_x' = theta' cos phi - theta sin phi phi',
    theta_y' = theta' sin phi + theta cos phi phi'.

The inverse is many-valued: ``(phi + 2 pi k, theta)`` and ``(phi + pi + 2 pi k, -theta)`` are the
same shape, and at ``theta = 0`` phi is undefined. Both functions work on ``q`` of shape
``(2 n,)`` (or ``(..., 2 n)``: every segment of every row at once).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import NonFiniteError, ShapeError

_TWO_PI = 2.0 * math.pi
TWO_PI = _TWO_PI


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


def phi_theta_to_theta_xy(
    q: object, dq: object | None = None
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """``(phi_i, theta_i)`` -> ``(theta_x, theta_y)_i``; with ``dq``, the rates too.

    Args:
        q: ``[phi_1, theta_1, ..., phi_n, theta_n]`` [rad], shape ``(2 n,)`` or ``(..., 2 n)``.
        dq: their rates [rad/s], same shape, or None.

    Returns:
        ``q_xy`` if ``dq`` is None, else ``(q_xy, dq_xy)``.

    Raises:
        ShapeError, NonFiniteError: naming the offending argument.
    """
    qa = _check(q, "q")
    phi, theta = qa[..., 0::2], qa[..., 1::2]
    c, s = np.cos(phi), np.sin(phi)
    out = np.empty_like(qa)
    out[..., 0::2], out[..., 1::2] = theta * c, theta * s
    if dq is None:
        return out
    dqa = _check(dq, "dq", qa.shape)
    dphi, dtheta = dqa[..., 0::2], dqa[..., 1::2]
    dout = np.empty_like(qa)
    dout[..., 0::2] = dtheta * c - theta * s * dphi
    dout[..., 1::2] = dtheta * s + theta * c * dphi
    return out, dout


def theta_xy_to_phi_theta(
    q: object, dq: object | None = None, previous: object | None = None
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """``(theta_x, theta_y)_i`` -> ``(phi_i, theta_i)``; with ``dq``, the rates too.

    Without ``previous``: ``phi = atan2(theta_y, theta_x)`` in ``(-pi, pi]``, ``theta >= 0``.
    With ``previous`` (a ``(phi, theta)`` vector of the same shape, e.g. the last estimate),
    each segment gets the representative among ``(phi + 2 pi k, theta)`` and
    ``(phi + pi + 2 pi k, -theta)`` nearest ``previous`` (Euclidean in ``(phi, theta)``), so
    phi neither wraps nor jumps by pi when the segment passes through straight.

    At ``theta = 0`` exactly phi is undefined: it is kept from ``previous`` (0 without), and
    ``phi' = 0``, ``theta' = theta_x' cos phi + theta_y' sin phi`` (finite; the rate of the
    bend along the kept plane). ``phi'`` is set to 0 as well where ``theta`` is so small that
    ``(cos phi theta_y' - sin phi theta_x') / theta`` overflows.

    Args:
        q: ``[theta_x1, theta_y1, ...]`` [rad], shape ``(2 n,)`` or ``(..., 2 n)``.
        dq: their rates [rad/s], same shape, or None.
        previous: ``(phi, theta)`` of the same shape, or None.

    Returns:
        ``q_pt`` if ``dq`` is None, else ``(q_pt, dq_pt)``.

    Raises:
        ShapeError, NonFiniteError: naming the offending argument.
    """
    qa = _check(q, "q")
    tx, ty = qa[..., 0::2], qa[..., 1::2]
    theta = np.hypot(tx, ty)
    phi = np.arctan2(ty, tx)  # 0 where theta = 0
    straight = theta == 0.0
    if previous is None:
        phi = np.where(straight, 0.0, phi)
    else:
        prev = _check(previous, "previous", qa.shape)
        p_phi, p_theta = prev[..., 0::2], prev[..., 1::2]
        # the nearest of (phi + 2 pi k, theta) and of (phi + pi + 2 pi k, -theta)
        a = phi + _TWO_PI * np.round((p_phi - phi) / _TWO_PI)
        b0 = phi + math.pi
        b = b0 + _TWO_PI * np.round((p_phi - b0) / _TWO_PI)
        da = (a - p_phi) ** 2 + (theta - p_theta) ** 2
        db = (b - p_phi) ** 2 + (theta + p_theta) ** 2
        flip = db < da
        phi = np.where(straight, p_phi, np.where(flip, b, a))
        theta = np.where(flip & ~straight, -theta, theta)
    out = np.empty_like(qa)
    out[..., 0::2], out[..., 1::2] = phi, theta
    if dq is None:
        return out
    dqa = _check(dq, "dq", qa.shape)
    dtx, dty = dqa[..., 0::2], dqa[..., 1::2]
    c, s = np.cos(phi), np.sin(phi)  # tx = theta c, ty = theta s for the chosen representative
    dout = np.empty_like(qa)
    dout[..., 1::2] = c * dtx + s * dty
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        dphi = (c * dty - s * dtx) / theta
    dout[..., 0::2] = np.where(np.isfinite(dphi), dphi, 0.0)
    return out, dout


# -- scalar forms for the control loop (numpy's per-call cost dominates at these sizes) ------

def nearest_representative(phi: float, theta: float, ref_phi: float, ref_theta: float
                           ) -> tuple[float, float]:
    """Of the shape's equal names ``(phi + 2 pi k, theta)`` and ``(phi + pi + 2 pi k, -theta)``,
    the one nearest ``(ref_phi, ref_theta)``, weighting the phi distance by theta^2 (phi means
    less the straighter the segment)."""
    p1 = phi + TWO_PI * math.floor((ref_phi - phi) / TWO_PI + 0.5)
    p2 = phi + math.pi
    p2 += TWO_PI * math.floor((ref_phi - p2) / TWO_PI + 0.5)
    w = max(abs(theta), abs(ref_theta)) ** 2
    d1 = (theta - ref_theta) ** 2 + w * (p1 - ref_phi) ** 2
    d2 = (theta + ref_theta) ** 2 + w * (p2 - ref_phi) ** 2
    return (p1, theta) if d1 <= d2 else (p2, -theta)


def xy_to_phi_theta(c: np.ndarray, previous: np.ndarray | None = None,
                    straight_below: float = 1e-9) -> np.ndarray:
    """``(phi, theta)`` of curvature vectors ``c``, continuous with ``previous`` if given.

    A segment straighter than ``straight_below`` [rad] keeps its previous phi (0 without one).
    """
    q = np.empty_like(c)
    for i in range(c.size // 2):
        tx, ty = c[2 * i], c[2 * i + 1]
        theta = math.hypot(tx, ty)
        prev_phi = 0.0 if previous is None else float(previous[2 * i])
        if theta < straight_below:
            q[2 * i], q[2 * i + 1] = prev_phi, 0.0
            continue
        phi = math.atan2(ty, tx)
        if previous is not None:
            phi, theta = nearest_representative(phi, theta, prev_phi, float(previous[2 * i + 1]))
        q[2 * i], q[2 * i + 1] = phi, theta
    return q


#: Regularisation [rad] of ``phi' = (...) / theta`` near straight in :func:`phi_theta_rates`.
PHI_RATE_EPS = 1e-3


def phi_theta_rates(q: np.ndarray, dc: np.ndarray) -> np.ndarray:
    """``(phi', theta')`` from curvature-vector rates ``dc`` at the representative ``q``."""
    out = np.empty_like(dc)
    for i in range(q.size // 2):
        phi, theta = q[2 * i], q[2 * i + 1]
        cp, sp = math.cos(phi), math.sin(phi)
        dx, dy = dc[2 * i], dc[2 * i + 1]
        out[2 * i] = theta * (cp * dy - sp * dx) / (theta * theta + PHI_RATE_EPS ** 2)
        out[2 * i + 1] = cp * dx + sp * dy
    return out


def phi_theta_accelerations(q: np.ndarray, dq: np.ndarray, ddc: np.ndarray) -> np.ndarray:
    """``(phi'', theta'')`` from curvature-vector accelerations ``ddc`` at ``(q, dq)``.

    With ``e_r = (cos phi, sin phi)``, ``e_t = (-sin phi, cos phi)``:
    ``c'' = (theta'' - theta phi'^2) e_r + (theta phi'' + 2 theta' phi') e_t``.
    """
    out = np.empty_like(ddc)
    for i in range(q.size // 2):
        phi, theta = q[2 * i], q[2 * i + 1]
        dphi, dtheta = dq[2 * i], dq[2 * i + 1]
        cp, sp = math.cos(phi), math.sin(phi)
        ax, ay = ddc[2 * i], ddc[2 * i + 1]
        out[2 * i + 1] = cp * ax + sp * ay + theta * dphi * dphi
        out[2 * i] = (theta * (cp * ay - sp * ax - 2 * dtheta * dphi)
                      / (theta * theta + PHI_RATE_EPS ** 2))
    return out
