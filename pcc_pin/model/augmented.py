"""The augmented rigid robot of Table I and the map ``xi = m(q)`` (eqs. 6-10).

Each constant-curvature segment ``(phi, theta)`` is matched by ten DH joints (RRPRRRRPRR):

    xi_i = [phi, theta/2 - eta, b, eta, -phi, phi, eta, b, theta/2 - eta, -phi]

with the smooth, stable choices of MODEL.md (eqs. 7-8 as printed jump as theta crosses 0):

    eta(theta) = arctan(2/theta - cot(theta/2))        odd,  theta/6 + theta^3/810 + ...
    b(theta)   = L sin(theta/2) / (theta cos(eta))     even, L/2 - L theta^2/72 + ...

Below ``|theta| < 0.5`` both are evaluated from their Taylor series (the closed forms cancel
there); above, from the closed forms. Their first two derivatives are closed-form too, so the
Jacobian ``Jm = dm/dq`` and ``dJm/dt qdot`` are exact: nothing here differentiates numerically.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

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
JOINTS_PER_SEGMENT = len(TABLE_I)
MASS_JOINT = next(j for j, row in enumerate(TABLE_I) if row.has_mass)  # 0-based: joint 5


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


def segment_xi(phi: float, theta: float, length: float) -> list[float]:
    """The ten joint values of one segment (eq. 6 with eqs. 7-10 as fixed in MODEL.md)."""
    eta, _, _, beta, _, _ = shape_functions(theta)
    b = length * beta
    a = 0.5 * theta - eta
    return [phi, a, b, eta, -phi, phi, eta, b, a, -phi]


class PhiThetaPoint:
    """One evaluation of ``m`` at ``q`` in the paper's ``(phi, theta)`` coordinates.

    Holds the shape functions of every segment, so ``xi``, ``Jm qd``, ``Jm qdd + dJm/dt qd``,
    ``Jm^T f``, ``Jm`` and ``dJm/dt`` at the same ``q`` cost one pass of scalar arithmetic
    (plain floats: numpy's per-call overhead dominates at these sizes). Per segment:

        Jm_i = [[1, 0], [0, 1/2 - eta'], [0, b'], [0, eta'], [-1, 0],
                [1, 0], [0, eta'], [0, b'], [0, 1/2 - eta'], [-1, 0]]

    and ``dJm_i/dt`` is zero but for its theta column, ``theta_dot`` times the derivative
    of that column.
    """

    __slots__ = ("q", "lengths", "shapes")

    def __init__(self, q: list[float], lengths: list[float]) -> None:
        self.q = q
        self.lengths = lengths
        # shape_functions inlined: the call is a tenth of the cost at three segments
        self.shapes = [_series(t) if -SERIES_BELOW < t < SERIES_BELOW else _closed(t)
                       for t in q[1::2]]

    def xi(self) -> np.ndarray:
        """Augmented configuration ``xi = m(q)``, shape ``(10 n,)``."""
        q, out = self.q, []
        for i, (eta, _, _, beta, _, _) in enumerate(self.shapes):
            phi, b = q[2 * i], self.lengths[i] * beta
            a = 0.5 * q[2 * i + 1] - eta
            out += (phi, a, b, eta, -phi, phi, eta, b, a, -phi)
        return np.array(out)

    def velocity(self, dq: list[float]) -> np.ndarray:
        """``Jm qd``, shape ``(10 n,)``."""
        out = []
        for i, (_, de, _, _, dbeta, _) in enumerate(self.shapes):
            dphi, dth = dq[2 * i], dq[2 * i + 1]
            va, vb, ve = (0.5 - de) * dth, self.lengths[i] * dbeta * dth, de * dth
            out += (dphi, va, vb, ve, -dphi, dphi, ve, vb, va, -dphi)
        return np.array(out)

    def acceleration(self, dq: list[float], ddq: list[float]) -> np.ndarray:
        """``Jm qdd + dJm/dt qd``, shape ``(10 n,)``."""
        return self.rnea_inputs(dq, ddq)[2]

    def rnea_inputs(
        self, dq: list[float], ddq: list[float]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(xi, Jm qd, Jm qdd + dJm/dt qd)`` in one pass (one list-to-array conversion)."""
        q, xs, vs, acc = self.q, [], [], []
        for i, (eta, de, dde, beta, dbeta, ddbeta) in enumerate(self.shapes):
            L = self.lengths[i]
            phi, dphi, ddphi = q[2 * i], dq[2 * i], ddq[2 * i]
            dth, ddth = dq[2 * i + 1], ddq[2 * i + 1]
            b, a = L * beta, 0.5 * q[2 * i + 1] - eta
            va, vb, ve = (0.5 - de) * dth, L * dbeta * dth, de * dth
            w2 = dth * dth
            aa = (0.5 - de) * ddth - dde * w2
            ab = L * (dbeta * ddth + ddbeta * w2)
            ae = de * ddth + dde * w2
            xs += (phi, a, b, eta, -phi, phi, eta, b, a, -phi)
            vs += (dphi, va, vb, ve, -dphi, dphi, ve, vb, va, -dphi)
            acc += (ddphi, aa, ab, ae, -ddphi, ddphi, ae, ab, aa, -ddphi)
        m = len(xs)
        arr = np.array(xs + vs + acc)
        return arr[:m], arr[m: 2 * m], arr[2 * m:]

    def pullback(self, f: np.ndarray) -> np.ndarray:
        """``Jm^T f`` for a generalised force ``f`` of the augmented robot, shape ``(2 n,)``."""
        f, out = f.tolist(), []
        for i, (_, de, _, _, dbeta, _) in enumerate(self.shapes):
            g = f[10 * i: 10 * i + 10]
            out.append(g[0] - g[4] + g[5] - g[9])
            out.append((0.5 - de) * (g[1] + g[8]) + self.lengths[i] * dbeta * (g[2] + g[7])
                       + de * (g[3] + g[6]))
        return np.array(out)

    def jacobian_blocks(self) -> np.ndarray:
        """``Jm``'s diagonal blocks, ``(n, 10, 2)``."""
        rows = []
        for i, (_, de, _, _, dbeta, _) in enumerate(self.shapes):
            db = self.lengths[i] * dbeta
            rows += (1.0, 0.0, 0.0, 0.5 - de, 0.0, db, 0.0, de, -1.0, 0.0,
                     1.0, 0.0, 0.0, de, 0.0, db, 0.0, 0.5 - de, -1.0, 0.0)
        return np.array(rows).reshape(-1, 10, 2)

    def jacobian_dot_blocks(self, dq: list[float]) -> np.ndarray:
        """``dJm/dt``'s diagonal blocks at ``dq``, ``(n, 10, 2)``."""
        rows = []
        for i, (_, _, dde, _, _, ddbeta) in enumerate(self.shapes):
            dth = dq[2 * i + 1]
            e, b = dde * dth, self.lengths[i] * ddbeta * dth
            rows += (0.0, 0.0, 0.0, -e, 0.0, b, 0.0, e, 0.0, 0.0,
                     0.0, 0.0, 0.0, e, 0.0, b, 0.0, -e, 0.0, 0.0)
        return np.array(rows).reshape(-1, 10, 2)

    def jacobian(self) -> np.ndarray:
        """``Jm = dm/dq``, shape ``(10 n, 2 n)``, block-diagonal in segments."""
        template, index = _jm_template(len(self.shapes))
        J = template.copy()
        vals = []
        for L, (_, de, _, _, dbeta, _) in zip(self.lengths, self.shapes):
            db = L * dbeta
            vals += (0.5 - de, db, de, de, db, 0.5 - de)
        J.flat[index] = vals
        return J

    def jacobian_dot(self, dq: list[float]) -> np.ndarray:
        """``dJm/dt`` at velocity ``dq``, shape ``(10 n, 2 n)``."""
        return block_diagonal(self.jacobian_dot_blocks(dq))


#: ``xi_i = u_i @ PATTERN`` for ``u_i = (phi, theta/2 - eta, b, eta)``: Table I's joints are
#: these four values with signs; the velocity and acceleration share the pattern.
PATTERN = np.array([
    [1.0, 0, 0, 0, -1, 1, 0, 0, 0, -1],
    [0, 1, 0, 0, 0, 0, 0, 0, 1, 0],
    [0, 0, 1, 0, 0, 0, 0, 1, 0, 0],
    [0, 0, 0, 1, 0, 0, 1, 0, 0, 0],
])


class PhiThetaBatch:
    """:class:`PhiThetaPoint` for long arms: the same maths, vectorised over segments.

    Costs a fixed ~30 numpy calls instead of a Python pass per segment; it wins from about
    eight segments on. Also gives ``Jm``'s blocks ``(n, 10, 2)`` for block-sparse products.
    """

    def __init__(self, q: list[float], lengths: list[float]) -> None:
        q_arr = np.asarray(q, dtype=float)
        self.n = q_arr.size // 2
        self.phi, self.theta = q_arr[0::2], q_arr[1::2]
        self.L = np.asarray(lengths, dtype=float)
        self.eta, self.de, self.dde, beta, dbeta, ddbeta = shape_functions_array(self.theta)
        self.b, self.db, self.ddb = self.L * beta, self.L * dbeta, self.L * ddbeta

    def _expand(self, u: np.ndarray) -> np.ndarray:
        """``(..., n, 4)`` pattern values -> ``(..., 10 n)`` joint values."""
        out = u @ PATTERN
        return out.reshape(*out.shape[:-2], -1)

    def xi(self) -> np.ndarray:
        return self._expand(np.stack([self.phi, 0.5 * self.theta - self.eta, self.b, self.eta], -1))

    def _rates(self, dq: np.ndarray) -> np.ndarray:
        dth = dq[1::2]
        return np.stack([dq[0::2], (0.5 - self.de) * dth, self.db * dth, self.de * dth], -1)

    def velocity(self, dq: list[float]) -> np.ndarray:
        return self._expand(self._rates(np.asarray(dq, dtype=float)))

    def rnea_inputs(self, dq: list[float], ddq: list[float]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dq_a, ddq_a = np.asarray(dq, dtype=float), np.asarray(ddq, dtype=float)
        dth, ddth = dq_a[1::2], ddq_a[1::2]
        w2 = dth * dth
        acc = np.stack([ddq_a[0::2], (0.5 - self.de) * ddth - self.dde * w2,
                        self.db * ddth + self.ddb * w2, self.de * ddth + self.dde * w2], -1)
        pos = np.stack([self.phi, 0.5 * self.theta - self.eta, self.b, self.eta], -1)
        out = self._expand(np.stack([pos, self._rates(dq_a), acc]))
        return out[0], out[1], out[2]

    def acceleration(self, dq: list[float], ddq: list[float]) -> np.ndarray:
        return self.rnea_inputs(dq, ddq)[2]

    def pullback(self, f: np.ndarray) -> np.ndarray:
        F = f.reshape(self.n, 10) @ PATTERN.T
        out = np.empty(2 * self.n)
        out[0::2] = F[:, 0]
        out[1::2] = (0.5 - self.de) * F[:, 1] + self.db * F[:, 2] + self.de * F[:, 3]
        return out

    def jacobian_blocks(self) -> np.ndarray:
        """``Jm``'s diagonal blocks, ``(n, 10, 2)``."""
        J = np.empty((self.n, 10, 2))
        J[:, :, 0] = PATTERN[0]
        J[:, :, 1] = np.stack([0.5 - self.de, self.db, self.de], -1) @ PATTERN[1:]
        return J

    def jacobian_dot_blocks(self, dq: list[float]) -> np.ndarray:
        """``dJm/dt``'s diagonal blocks at ``dq``, ``(n, 10, 2)``."""
        dth = np.asarray(dq, dtype=float)[1::2]
        J = np.zeros((self.n, 10, 2))
        J[:, :, 1] = np.stack([-self.dde * dth, self.ddb * dth, self.dde * dth], -1) @ PATTERN[1:]
        return J

    def jacobian(self) -> np.ndarray:
        return block_diagonal(self.jacobian_blocks())

    def jacobian_dot(self, dq: list[float]) -> np.ndarray:
        return block_diagonal(self.jacobian_dot_blocks(dq))


@functools.cache
def _jm_template(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``Jm`` with its constant phi columns, and the flat indices of its theta columns'
    six varying entries per segment (rows 1, 2, 3, 6, 7, 8 of each block)."""
    J = np.zeros((10 * n, 2 * n))
    index = []
    for i in range(n):
        J[10 * i: 10 * i + 10, 2 * i] = PATTERN[0]
        index += [(10 * i + r) * 2 * n + 2 * i + 1 for r in (1, 2, 3, 6, 7, 8)]
    J.setflags(write=False)
    return J, np.array(index)


def block_diagonal(blocks: np.ndarray) -> np.ndarray:
    """``(n, r, c)`` blocks -> the ``(n r, n c)`` block-diagonal matrix."""
    n, r, c = blocks.shape
    out = np.zeros((n, r, n, c))
    idx = np.arange(n)
    out[idx, :, idx, :] = blocks
    return out.reshape(n * r, n * c)
