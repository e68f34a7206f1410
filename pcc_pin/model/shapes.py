"""The shape functions of a PCC segment's augmented joints: ``eta(theta)`` and ``b(theta)``.

Table I's joints carry ``theta/2 - eta``, ``b`` and ``eta``, with the smooth, stable choices
(eqs. 7-8 as printed jump as theta crosses 0, see ``docs/model.md``):

    eta(theta) = arctan(2/theta - cot(theta/2))        odd,  theta/6 + theta^3/810 + ...
    b(theta)   = L sin(theta/2) / (theta cos(eta))     even, L/2 - L theta^2/72 + ...

Below ``|theta| < 0.5`` both are evaluated from their Taylor series (the closed forms cancel
there); above, from the closed forms. Their first two derivatives are closed-form too, so the
Jacobian ``Jm = dm/dq`` and ``dJm/dt qdot`` are exact: nothing here differentiates numerically.
"""

from __future__ import annotations

import math

import numpy as np

#: Below this |theta| [rad] the series are used (the closed forms lose digits to cancellation).
SERIES_BELOW = 0.5

# Taylor series (from sympy) of eta = t (1/6 + t^2/810 + t^4/68040 + ...) and
# b/L = 1/2 - t^2/72 + t^4/6480 - ..., with their derivatives, unrolled in Horner form
# (plain float arithmetic: a loop over coefficients costs twice as much here). Eight terms
# (seven for the second derivatives) leave a truncation error below ~3e-15 relative for
# |t| < 0.5; just above, the closed form of eta'' keeps ~3e-12 (tests/test_map.py checks
# all six against 40-digit arithmetic).
EXPANSIONS = {
    "eta": (1 / 6, 1 / 810, 1 / 68040, 1 / 6123600, 307 / 218245104000, 167 / 39720608928000,
            -109 / 649973600640000, -5729723 / 1148600848370976000000),
    "b/L": (1 / 2, -1 / 72, 1 / 6480, -11 / 16329600, 1 / 293932800, 17 / 4073908608000,
            73 / 1588824357120000, -13 / 17599285186560000),
}


Shapes = tuple[float, float, float, float, float, float]


def _series(t):  # noqa: ANN001, ANN202 - floats or arrays alike
    """The Taylor branch of :func:`shape_functions` (plain arithmetic: floats or arrays)."""
    t2 = t * t
    return (
        t * (0.16666666666666666 + t2 * (0.0012345679012345679 + t2 * (1.4697236919459142e-05 + t2 * (1.633026324384349e-07 + t2 * (1.4066753130920178e-09 + t2 * (4.204366562021101e-12 + t2 * (-1.6769911869139387e-13 + t2 * (-4.988437025905286e-15)))))))),  # noqa: E501
        0.16666666666666666 + t2 * (0.003703703703703704 + t2 * (7.348618459729571e-05 + t2 * (1.1431184270690443e-06 + t2 * (1.2660077817828161e-08 + t2 * (4.6248032182232106e-11 + t2 * (-2.1800885429881202e-12 + t2 * (-7.482655538857929e-14))))))),  # noqa: E501
        t * (0.007407407407407408 + t2 * (0.00029394473838918284 + t2 * (6.858710562414266e-06 + t2 * (1.0128062254262529e-07 + t2 * (4.624803218223211e-10 + t2 * (-2.6161062515857443e-11 + t2 * (-1.0475717754401101e-12))))))),  # noqa: E501
        0.5 + t2 * (-0.013888888888888888 + t2 * (0.00015432098765432098 + t2 * (-6.73623358808544e-07 + t2 * (3.4021381758007272e-09 + t2 * (4.172896752425135e-12 + t2 * (4.594592201011083e-14 + t2 * (-7.386663641275429e-16))))))),  # noqa: E501
        t * (-0.027777777777777776 + t2 * (0.0006172839506172839 + t2 * (-4.041740152851264e-06 + t2 * (2.7217105406405818e-08 + t2 * (4.172896752425134e-11 + t2 * (5.5135106412133e-13 + t2 * (-1.03413290977856e-14))))))),  # noqa: E501
        -0.027777777777777776 + t2 * (0.001851851851851852 + t2 * (-2.020870076425632e-05 + t2 * (1.9051973784484073e-07 + t2 * (3.755607077182621e-10 + t2 * (6.06486170533463e-12 + t2 * (-1.344372782712128e-13)))))),  # noqa: E501
    )


def _closed(t, xp=math):  # noqa: ANN001, ANN202
    """The closed-form branch of :func:`shape_functions`; ``xp`` is ``math`` or ``numpy``."""
    sx, cx = xp.sin(0.5 * t), xp.cos(0.5 * t)
    it = 1.0 / t
    u = 2.0 * it - cx / sx
    du = -2.0 * it * it + 0.5 / (sx * sx)
    ddu = 4.0 * it * it * it - 0.5 * cx / (sx * sx * sx)
    w2 = 1.0 + u * u
    w = xp.sqrt(w2)
    s = sx * it
    ds = 0.5 * cx * it - sx * it * it
    dds = -0.25 * sx * it - cx * it * it + 2.0 * sx * it * it * it
    dw = u * du / w
    ddw = (du * du + u * ddu) / w - (u * du) ** 2 / (w * w2)
    return (
        xp.atan(u),
        du / w2,
        ddu / w2 - 2.0 * u * du * du / (w2 * w2),
        s * w,
        ds * w + s * dw,
        dds * w + 2.0 * ds * dw + s * ddw,
    )


def shape_functions(t: float) -> Shapes:
    """``(eta, eta', eta'', b/L, (b/L)', (b/L)'')`` at ``theta = t`` [rad]; exact at 0.

    Closed forms for ``|t| >= 0.5``, with ``u = 2/t - cot(t/2)``, ``eta = atan(u)``,
    ``b/L = s w``, ``s = sin(t/2)/t``, ``w = sqrt(1 + u^2) = 1/cos(eta)``; Taylor series below.
    """
    return _series(t) if abs(t) < SERIES_BELOW else _closed(t)


def _series_table() -> np.ndarray:
    """The coefficients of :func:`_series` as a matrix: powers of t^2 by the six functions
    (eta/t, eta', eta''/t, b/L, (b/L)'/t, (b/L)''), each divided by t where odd."""
    e, b = np.array(EXPANSIONS["eta"]), np.array(EXPANSIONS["b/L"])
    k = np.arange(e.size)
    return np.column_stack([
        e, (2 * k + 1) * e, np.r_[(2 * k[1:] + 1) * (2 * k[1:]) * e[1:], 0.0],
        b, np.r_[2 * k[1:] * b[1:], 0.0], np.r_[2 * k[1:] * (2 * k[1:] - 1) * b[1:], 0.0],
    ])


_SERIES_TABLE = _series_table()
_ODD = np.array([True, False, True, False, True, False])


def _series_array(t: np.ndarray) -> np.ndarray:
    """:func:`_series` for an array, as one Vandermonde product (Horner costs a numpy call
    per coefficient); shape ``(len(t), 6)``."""
    out = ((t * t)[:, None] ** np.arange(_SERIES_TABLE.shape[0])) @ _SERIES_TABLE
    out[:, _ODD] *= t[:, None]
    return out


def shape_functions_array(t: np.ndarray) -> tuple[np.ndarray, ...]:
    """:func:`shape_functions` of every entry of ``t`` at once (for long arms)."""
    small = np.abs(t) < SERIES_BELOW
    if small.all():  # one branch only (often: near straight, or all bent)
        return tuple(_series_array(t).T)
    if not small.any():
        return _closed(t, np)
    series = _series_array(np.where(small, t, 0.0)).T
    closed = _closed(np.where(small, 1.0, t), np)
    return tuple(np.where(small, a, b) for a, b in zip(series, closed))
