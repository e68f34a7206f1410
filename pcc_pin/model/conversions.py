r"""The paper's ``(phi, theta)`` to and from the curvature vector ``(theta_x, theta_y)``.

Per segment ``c = (theta_x, theta_y) = theta e_r`` with ``e_r = (cos phi, sin phi)`` and
``e_t = (-sin phi, cos phi)``; its rates are

.. math::

    \dot c &= \dot\theta \, e_r + \theta \dot\phi \, e_t, \\
    \ddot c &= (\ddot\theta - \theta \dot\phi^2) \, e_r
              + (\theta \ddot\phi + 2 \dot\theta \dot\phi) \, e_t.

The inverse is many-valued: ``(phi + 2 pi k, theta)`` and ``(phi + pi + 2 pi k, -theta)`` name
the same shape, and at ``theta = 0`` phi is undefined. One rule picks the name everywhere in
the package (:func:`rename`; ``kernels.curvature.nearest_name``): the name nearest a
reference ``(phi_r, theta_r)`` in the distance ``(theta - theta_r)^2 + w (phi - phi_r)^2``
with ``w = max(|theta|, |theta_r|)^2``, which weighs phi by how much it means (nothing when
straight). Arrays have shape ``(2 n,)`` or ``(..., 2 n)``: every segment of every row at
once. The maths runs in the compiled kernels
(:mod:`pcc_pin.model.kernels.curvature`, the one implementation the control ticks use too),
loaded on first use.
"""

from __future__ import annotations

import numpy as np

from ..errors import NonFiniteError, ShapeError
from ..validation import float_vector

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


def _kernels():  # noqa: ANN202 - the compiled kernels module, loaded on first use
    from . import kernels

    return kernels


def _flat(arrays: list[np.ndarray]) -> list[np.ndarray]:
    """Checked arrays as the kernels take them: flat, contiguous, writable (every row's pairs
    one after another; the conversions act pair by pair)."""
    return [np.ascontiguousarray(a).reshape(-1) for a in arrays]


def rename(q: object, dq: object, reference: object) -> tuple[np.ndarray, np.ndarray]:
    """``(q, dq)`` in ``(phi, theta)`` under the names nearest ``reference`` (same shape): of
    ``(phi + 2 pi k, theta)`` and ``(phi + pi + 2 pi k, -theta)``, the nearest in the module
    docstring's distance (a flipped name's theta rate changes sign); segments straighter than
    :data:`STRAIGHT_BELOW` take the reference's phi (``kernels.k_rename``)."""
    if type(q) is np.ndarray and q.ndim == 1 and q.size % 2 == 0:
        m = q.size  # one arm (the per-tick call): finiteness is the kernel's check
        qa, dqa, ref = (float_vector(x, m, k) for x, k in
                        zip((q, dq, reference), ("q", "dq", "reference")))
        shape = q.shape
    else:
        qa = _check(q, "q")
        dqa = _check(dq, "dq", qa.shape)
        ref = _check(reference, "reference", qa.shape)
        shape = qa.shape
        qa, dqa, ref = _flat([qa, dqa, ref])
    out_q, out_dq = np.empty(qa.size), np.empty(qa.size)
    code = _kernels().k_rename(qa, dqa, ref, STRAIGHT_BELOW, out_q, out_dq)
    if code:
        raise NonFiniteError(f"{('q', 'dq', '', 'reference')[code // 4]} must be finite")
    return out_q.reshape(shape), out_dq.reshape(shape)


def phi_theta_to_theta_xy(q: object, dq: object | None = None, ddq: object | None = None
                          ) -> np.ndarray | tuple[np.ndarray, ...]:
    """``(phi_i, theta_i)`` -> ``(theta_x, theta_y)_i``; with ``dq`` (and ``ddq``) their rates
    (module docstring; ``kernels.k_pt_to_xy``).

    Args:
        q: ``[phi_1, theta_1, ..., phi_n, theta_n]`` [rad], shape ``(2 n,)`` or ``(..., 2 n)``.
        dq, ddq: rates [rad/s], [rad/s^2], same shape, or None.

    Returns:
        ``c`` if ``dq`` is None, else ``(c, dc)``, or ``(c, dc, ddc)`` with ``ddq``.

    Raises:
        ShapeError, NonFiniteError: naming the offending argument.
    """
    qa = _check(q, "q")
    rates = () if dq is None else ((dq, "dq"),) if ddq is None else ((dq, "dq"), (ddq, "ddq"))
    given = [qa] + [_check(x, k, qa.shape) for x, k in rates]
    order = len(given) - 1
    flat = _flat(given)
    flat += [flat[0]] * (3 - len(flat))
    out = [np.empty(qa.size) for _ in range(3)]
    _kernels().k_pt_to_xy(*flat, order, 2, *out)
    res = tuple(o.reshape(qa.shape) for o in out[: order + 1])
    return res[0] if order == 0 else res


def theta_xy_to_phi_theta(c: object, dc: object | None = None, ddc: object | None = None,
                          previous: object | None = None, eps: float = 0.0
                          ) -> np.ndarray | tuple[np.ndarray, ...]:
    """``(theta_x, theta_y)_i`` -> ``(phi_i, theta_i)``; with ``dc`` (and ``ddc``) the rates
    (``kernels.k_xy_to_pt``).

    Without ``previous``: ``phi = atan2(theta_y, theta_x)`` in ``(-pi, pi]``, ``theta >= 0``
    (``phi = 0`` when straight). With ``previous`` (``(phi, theta)`` of the same shape, e.g.
    the last estimate), each segment gets the name nearest it (:func:`rename`'s rule), so phi
    neither wraps nor jumps by pi as the segment passes through straight.

    Rates of the chosen name: ``theta' = e_r . c'``, ``phi' = theta e_t . c' / (theta^2 +
    eps^2)`` (``eps = 0``: exact, and ``phi' = 0`` where straight; online callers pass
    :data:`PHI_RATE_EPS`), ``theta'' = e_r . c'' + theta phi'^2``, ``phi'' = theta (e_t . c''
    - 2 theta' phi') / (theta^2 + eps^2)``.

    Raises:
        ShapeError, NonFiniteError: naming the offending argument.
    """
    ca = _check(c, "c")
    rates = () if dc is None else ((dc, "dc"),) if ddc is None else ((dc, "dc"), (ddc, "ddc"))
    given = [ca] + [_check(x, k, ca.shape) for x, k in rates]
    order = len(given) - 1
    prev = None if previous is None else _check(previous, "previous", ca.shape)
    flat = _flat(given)
    flat += [flat[0]] * (3 - len(flat))
    prev_flat = flat[0] if prev is None else _flat([prev])[0]
    out = [np.empty(ca.size) for _ in range(3)]
    _kernels().k_xy_to_pt(*flat, order, 2, prev_flat, int(prev is not None), float(eps),
                          STRAIGHT_BELOW, *out)
    res = tuple(o.reshape(ca.shape) for o in out[: order + 1])
    return res[0] if order == 0 else res
