"""Singularity-free coordinates: the curvature vector and its spherical augmented robot.

Per segment ``q_i = (theta_x, theta_y) = theta (cos phi, sin phi)``. The segment's rotation
``Rz(phi) Ry(theta) Rz(-phi)`` is ``exp([w])`` with ``w = (-theta_y, theta_x, 0)``,
``|w| = theta``, and the RRPRRRRPRR block of Table I is replaced by five joints

    seg{i}_s1  spherical   exp(f1 w)        f1 = 1/2 - eta/theta    (1/3 at 0)
    seg{i}_p1  prismatic z b
    seg{i}_s2  spherical   exp(f2 w)        f2 = 2 eta/theta = 1 - 2 f1   <- mass mu_i
    seg{i}_p2  prismatic z b
    seg{i}_s3  spherical   exp(f1 w)

(eta, b as in :mod:`pcc_pin.model.augmented`). The rotations add up to ``exp(w)``, the segment's end
lands on the arc's end and the origin of ``seg{i}_s2`` on its centre of mass (eq. 5), exactly
and for every ``theta`` including 0, where nothing here is singular: ``B`` stays full rank.

Velocities. A spherical joint's Pinocchio velocity is its local angular velocity; for
``R = exp(f(theta) w)``:

    omega = s1 w' + s2 (w . w') w - s3 (w x w'),
    s1 = sin(f theta)/theta,  s2 = (f' theta + f - sin(f theta)/theta)/theta^2,
    s3 = (1 - cos(f theta))/theta^2,

and ``b' = L c (w . w')`` with ``c = (b/L)'/theta``. The drift (``Jm' qd``) needs
``d_k = s_k'/theta`` and ``e = c'/theta``. All of these are even and analytic in theta.
They are evaluated as follows (``alpha = f theta``, ``x^2 = alpha^2``):

    A = sin(x)/x = 1 - x^2 C,  B = (1 - cos x)/x^2 = 1/2 - x^2 K,
    C = (x - sin x)/x^3 = 1/6 + x^2 M,
    K = (cos x - 1 + x^2/2)/x^4,  M = (x - sin x - x^3/6)/x^5   (series below x^2 < 2.25),
    D = -A'/x = B - C,  E = B'/x = 2K - C,  H = C'/x = -3M - K,
    s1 = f A,  s2 = g1 + f^3 C,  s3 = f^2 B,        g1 = f'/theta,  g2 = g1'/theta,
    d1 = g1 A - f^2 D alpha',  d2 = g2 + 3 f^2 g1 C + f^4 H alpha',  d3 = 2 f g1 B + f^3 E alpha',
    alpha' = f + g1 theta^2,

so no difference of nearly equal numbers is left but inside ``f1, g1, g2, b/L, c, e`` of
theta (the middle joint's ``f2 = 1 - 2 f1`` has ``g1, g2`` scaled by -2): Taylor series in
``theta^2`` below ``|theta| < SERIES_BELOW`` (exact rational coefficients from
``scripts/derive_spherical_series.py``; tails below 2e-16 relative; they converge for
|theta| < ~8.3), closed forms through :func:`pcc_pin.model.shapes.shape_functions` above (whose
cancellation in ``g2`` is harmless only from about 2.5 on). Relative accuracy against 60-digit
arithmetic: ~2e-15 below 2.5, better than 1e-13 over [0, 3] (checked by the tests). Nothing is
differentiated numerically. As in the paper's chart, ``b`` degenerates at ``theta = 2 pi``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..kinematics import sinc, sine_gap_over_cube
from ..shapes import shape_functions
from .base import Chart

#: Below this |theta| [rad] the six series in theta^2 are used (closed forms above).
SERIES_BELOW = 2.5
_SERIES_BELOW2 = SERIES_BELOW * SERIES_BELOW

#: Order of :func:`segment_functions`'s output: ``_a`` for the outer joints ``s1``, ``s3``
#: (``f1``), ``_m`` for the middle joint ``s2`` (``f2``); ``qv``, ``qs`` are the quaternion's
#: ``sin(alpha/2)/theta`` and ``cos(alpha/2)``; ``beta = b/L``, ``c = beta'/theta``,
#: ``e = c'/theta``.
FUNCTION_NAMES = (
    "qv_a", "qs_a", "s1_a", "s2_a", "s3_a", "d1_a", "d2_a", "d3_a",
    "qv_m", "qs_m", "s1_m", "s2_m", "s3_m", "d1_m", "d2_m", "d3_m",
    "beta", "c", "e",
)

JOINT_SUFFIXES = ("s1", "p1", "s2", "p2", "s3")


def _theta_functions(t2: float) -> tuple[float, float, float, float, float, float]:
    """``(f1, g1, g2, b/L, c, e)`` at ``theta^2 = t2``: ``g1 = f1'/theta``, ``g2 = g1'/theta``,
    ``c = (b/L)'/theta``, ``e = c'/theta`` (all even in theta).

    Taylor series in ``t2`` (a short one below ``|theta| < 1``, the common case, a long one
    below ``SERIES_BELOW``); closed forms through ``shape_functions`` above.
    """
    if t2 < 1.0:
        s = t2
        return (
            0.3333333333333333 + s * (-0.0012345679012345679 + s * (-1.4697236919459142e-05 + s * (-1.633026324384349e-07 + s * (-1.4066753130920178e-09 + s * (-4.204366562021101e-12 + s * (1.6769911869139387e-13 + s * (4.988437025905286e-15 + s * 8.971973659633897e-17))))))),  # noqa: E501
            -0.0024691358024691358 + s * (-5.878894767783657e-05 + s * (-9.798157946306095e-07 + s * (-1.1253402504736143e-08 + s * (-4.204366562021101e-11 + s * (2.0123894242967266e-12 + s * (6.983811836267401e-14 + s * (1.4355157855414235e-15 + s * 2.147120996387989e-17))))))),  # noqa: E501
            -0.00011757789535567314 + s * (-3.919263178522438e-06 + s * (-6.752041502841685e-08 + s * (-3.3634932496168807e-10 + s * (2.0123894242967263e-11 + s * (8.380574203520881e-13 + s * (2.009722099757993e-14 + s * (3.4353935942207826e-16 + s * 3.807532299392777e-18))))))),  # noqa: E501
            0.5 + s * (-0.013888888888888888 + s * (0.00015432098765432098 + s * (-6.73623358808544e-07 + s * (3.4021381758007272e-09 + s * (4.172896752425135e-12 + s * (4.594592201011083e-14 + s * -7.386663641275429e-16)))))),  # noqa: E501
            -0.027777777777777776 + s * (0.0006172839506172839 + s * (-4.041740152851264e-06 + s * (2.7217105406405818e-08 + s * (4.172896752425134e-11 + s * (5.5135106412133e-13 + s * (-1.03413290977856e-14 + s * (-4.0052425579561747e-16 + s * -8.482153301286904e-18))))))),  # noqa: E501
            0.0012345679012345679 + s * (-1.6166960611405054e-05 + s * (1.633026324384349e-07 + s * (3.3383174019401074e-10 + s * (5.5135106412133e-12 + s * (-1.240959491734272e-13 + s * (-5.607339581138644e-15 + s * (-1.3571445282059046e-16 + s * -2.381273327257192e-18))))))),  # noqa: E501
        )
    if t2 < _SERIES_BELOW2:
        s = t2
        return (
            0.3333333333333333 + s * (-0.0012345679012345679 + s * (-1.4697236919459142e-05 + s * (-1.633026324384349e-07 + s * (-1.4066753130920178e-09 + s * (-4.204366562021101e-12 + s * (1.6769911869139387e-13 + s * (4.988437025905286e-15 + s * (8.971973659633897e-17 + s * (1.1928449979933273e-18 + s * (1.057647860942438e-20 + s * (1.5531113520592197e-24 + s * (-2.4241108200737365e-24 + s * (-6.427074541917809e-26 + s * -1.1238656298910104e-27))))))))))))),  # noqa: E501
            -0.0024691358024691358 + s * (-5.878894767783657e-05 + s * (-9.798157946306095e-07 + s * (-1.1253402504736143e-08 + s * (-4.204366562021101e-11 + s * (2.0123894242967266e-12 + s * (6.983811836267401e-14 + s * (1.4355157855414235e-15 + s * (2.147120996387989e-17 + s * (2.1152957218848758e-19 + s * (3.4168449745302836e-23 + s * (-5.817865968176967e-23 + s * (-1.6710393808986305e-24 + s * (-3.146823763694829e-26 + s * (-4.320806559791477e-28 + s * -3.5582972510667216e-30)))))))))))))),  # noqa: E501
            -0.00011757789535567314 + s * (-3.919263178522438e-06 + s * (-6.752041502841685e-08 + s * (-3.3634932496168807e-10 + s * (2.0123894242967263e-11 + s * (8.380574203520881e-13 + s * (2.009722099757993e-14 + s * (3.4353935942207826e-16 + s * (3.807532299392777e-18 + s * (6.833689949060567e-22 + s * (-1.2799305129989329e-21 + s * (-4.010494514156713e-23 + s * (-8.181741785606556e-25 + s * (-1.2098258367416135e-26 + s * (-1.0674891753200164e-28 + s * (6.02971542269481e-31 + s * (5.194695942033088e-32 + s * 1.3794290983635897e-33)))))))))))))))),  # noqa: E501
            0.5 + s * (-0.013888888888888888 + s * (0.00015432098765432098 + s * (-6.73623358808544e-07 + s * (3.4021381758007272e-09 + s * (4.172896752425135e-12 + s * (4.594592201011083e-14 + s * (-7.386663641275429e-16 + s * (-2.5032765987226092e-17 + s * (-4.712307389603836e-19 + s * (-6.614648131269978e-21 + s * (-6.750529649638482e-23 + s * (-2.938924251619613e-25 + s * 7.242687818746495e-27)))))))))))),  # noqa: E501
            -0.027777777777777776 + s * (0.0006172839506172839 + s * (-4.041740152851264e-06 + s * (2.7217105406405818e-08 + s * (4.172896752425134e-11 + s * (5.5135106412133e-13 + s * (-1.03413290977856e-14 + s * (-4.0052425579561747e-16 + s * (-8.482153301286904e-18 + s * (-1.3229296262539956e-19 + s * (-1.4851165229204661e-21 + s * (-7.053418203887071e-24 + s * (1.8830988328740887e-25 + s * (7.045993505464568e-27 + s * 1.4638738006623455e-28))))))))))))),  # noqa: E501
            0.0012345679012345679 + s * (-1.6166960611405054e-05 + s * (1.633026324384349e-07 + s * (3.3383174019401074e-10 + s * (5.5135106412133e-12 + s * (-1.240959491734272e-13 + s * (-5.607339581138644e-15 + s * (-1.3571445282059046e-16 + s * (-2.381273327257192e-18 + s * (-2.970233045840932e-20 + s * (-1.5517520048551558e-22 + s * (4.5194371988978124e-24 + s * (1.8319583114207875e-25 + s * (4.0988466418545676e-27 + s * (6.67029310943377e-29 + s * 7.496903253963068e-31)))))))))))))),  # noqa: E501
        )
    t = math.sqrt(t2)
    eta, de, dde, beta, dbeta, ddbeta = shape_functions(t)
    r = eta / t  # f1 = 1/2 - r, g1 = -r'/t, g2 = g1'/t
    g1 = (r - de) / t2
    g2 = ((de / t - eta / t2 - dde) / t2 - 2.0 * g1 / t) / t
    c = dbeta / t
    return 0.5 - r, g1, g2, beta, c, (ddbeta - c) / t2


def _joint(f: float, g1: float, g2: float, t2: float,
           trig: bool) -> tuple[float, float, float, float, float, float, float, float]:
    """``(qv, qs, s1, s2, s3, d1, d2, d3)`` of the joint ``exp(f(theta) w)``.

    ``K = (cos x - 1 + x^2/2)/x^4`` and ``M = (x - sin x - x^3/6)/x^5`` at ``x^2 = alpha^2 =
    a2`` from their series below ``a2 < 2.25`` (6 terms below 0.12), closed forms above.
    """
    a2 = f * f * t2
    if a2 < 0.12:
        K = 0.041666666666666664 + a2 * (-0.001388888888888889 + a2 * (2.48015873015873e-05 + a2 * (-2.755731922398589e-07 + a2 * (2.08767569878681e-09 + a2 * -1.1470745597729725e-11))))  # noqa: E501
        M = -0.008333333333333333 + a2 * (0.0001984126984126984 + a2 * (-2.7557319223985893e-06 + a2 * (2.505210838544172e-08 + a2 * (-1.6059043836821613e-10 + a2 * 7.647163731819816e-13))))  # noqa: E501
    elif a2 < 2.25:
        K = 0.041666666666666664 + a2 * (-0.001388888888888889 + a2 * (2.48015873015873e-05 + a2 * (-2.755731922398589e-07 + a2 * (2.08767569878681e-09 + a2 * (-1.1470745597729725e-11 + a2 * (4.779477332387385e-14 + a2 * (-1.5619206968586225e-16 + a2 * 4.110317623312165e-19)))))))  # noqa: E501
        M = -0.008333333333333333 + a2 * (0.0001984126984126984 + a2 * (-2.7557319223985893e-06 + a2 * (2.505210838544172e-08 + a2 * (-1.6059043836821613e-10 + a2 * (7.647163731819816e-13 + a2 * (-2.8114572543455206e-15 + a2 * (8.22063524662433e-18 + a2 * -1.9572941063391263e-20)))))))  # noqa: E501
    else:
        x = math.sqrt(a2)
        K = (math.cos(x) - 1.0 + 0.5 * a2) / (a2 * a2)
        M = (x - math.sin(x) - x * a2 / 6.0) / (a2 * a2 * x)
    C = 0.16666666666666666 + a2 * M
    B = 0.5 - a2 * K
    A = 1.0 - a2 * C
    if trig:  # large theta: alpha may exceed pi, keep the quaternion's sign
        t = math.sqrt(t2)
        qv, qs = math.sin(0.5 * f * t) / t, math.cos(0.5 * f * t)
    else:  # sin(alpha/2)/alpha = sqrt(B/2), cos(alpha/2)^2 = 1 - alpha^2 B/2
        qv, qs = f * math.sqrt(0.5 * B), math.sqrt(1.0 - 0.5 * a2 * B)
    f2 = f * f
    da = f + g1 * t2  # d alpha / d theta
    return (qv, qs, f * A, g1 + f2 * f * C, f2 * B,
            g1 * A - f2 * (B - C) * da,
            g2 + 3.0 * f2 * g1 * C - f2 * f2 * (3.0 * M + K) * da,
            2.0 * f * g1 * B + f2 * f * (2.0 * K - C) * da)


def _segment(t2: float) -> tuple[float, ...]:
    """All of :data:`FUNCTION_NAMES` at ``theta^2 = t2``, in that order."""
    f, g1, g2, beta, c, e = _theta_functions(t2)
    trig = t2 >= _SERIES_BELOW2
    return (_joint(f, g1, g2, t2, trig) + _joint(1.0 - 2.0 * f, -2.0 * g1, -2.0 * g2, t2, trig)
            + (beta, c, e))


def segment_functions(theta: float) -> tuple[float, ...]:
    """The per-segment scalars of :data:`FUNCTION_NAMES` at bending angle ``theta`` [rad].

    Even in theta; exact (series) at 0. ``qv, qs``: quaternion ``(qv w, qs)`` of the joint;
    ``s_k, d_k``: angular-velocity coefficients and their ``d/dtheta / theta``; ``beta = b/L``,
    ``c = beta'/theta``, ``e = c'/theta``.
    """
    return _segment(float(theta) * float(theta))


class ThetaXYPoint:
    """One evaluation of ``m`` at ``q = [theta_x1, theta_y1, ...]`` (mirrors ``PhiThetaPoint``).

    Per segment, ``xi_i`` holds three quaternions (Pinocchio's ``(x, y, z, w)`` order) and
    two ``b`` (14 numbers); velocities are the joints' local angular velocities and ``b'``
    (11 numbers). With ``w = (-ty, tx, 0)``, ``w . w' = tx tx' + ty ty'`` and
    ``(w x w')_z = tx ty' - ty tx'``, the rows of ``Jm_i`` for one spherical joint are
    ``[[-s2 tx ty, -s1 - s2 ty^2], [s1 + s2 tx^2, s2 tx ty], [s3 ty, -s3 tx]]`` and
    ``L c [tx, ty]`` for a prismatic joint; the drift of a spherical joint is
    ``(d1 + s2)(w . w') w' + (d2 (w . w')^2 + s2 |w'|^2) w - d3 (w . w') (w x w')``, of a
    prismatic one ``L (e (w . w')^2 + c |w'|^2)``. Plain floats throughout (numpy's per-call
    overhead dominates at these sizes), one array per result.
    """

    __slots__ = ("q", "lengths", "segs")

    def __init__(self, q: list[float], lengths: list[float]) -> None:
        self.q = q
        self.lengths = lengths
        # per segment: (tx, ty, L) + the 19 FUNCTION_NAMES
        self.segs = [(q[k], q[k + 1], lengths[k // 2])
                     + _segment(q[k] * q[k] + q[k + 1] * q[k + 1]) for k in range(0, len(q), 2)]

    def _xi(self) -> list[float]:
        out: list[float] = []
        for tx, ty, L, va, qa, _, _, _, _, _, _, vm, qm, _, _, _, _, _, _, beta, _, _ in \
                self.segs:
            b = L * beta
            ax, ay = -va * ty, va * tx
            out += (ax, ay, 0.0, qa, b, -vm * ty, vm * tx, 0.0, qm, b, ax, ay, 0.0, qa)
        return out

    def xi(self) -> np.ndarray:
        """Pinocchio configuration, shape ``(14 n,)``."""
        return np.array(self._xi())

    def _vel(self, dq: list[float]) -> list[float]:
        out: list[float] = []
        for i, (tx, ty, L, _, _, s1, s2, s3, _, _, _, _, _, r1, r2, r3, _, _, _, _, c, _) in \
                enumerate(self.segs):
            vx, vy = dq[2 * i], dq[2 * i + 1]
            dd, cr = tx * vx + ty * vy, tx * vy - ty * vx
            p, r = s2 * dd, r2 * dd
            vb = L * c * dd
            a = (-s1 * vy - p * ty, s1 * vx + p * tx, -s3 * cr)
            out += a
            out += (vb, -r1 * vy - r * ty, r1 * vx + r * tx, -r3 * cr, vb)
            out += a
        return out

    def velocity(self, dq: list[float]) -> np.ndarray:
        """``Jm qd``, shape ``(11 n,)``."""
        return np.array(self._vel(dq))

    def _acc(self, dq: list[float], ddq: list[float]) -> list[float]:
        out: list[float] = []
        for i, (tx, ty, L, _, _, s1, s2, s3, d1, d2, d3, _, _, r1, r2, r3, e1, e2, e3, _, c, e) \
                in enumerate(self.segs):
            vx, vy, ux, uy = dq[2 * i], dq[2 * i + 1], ddq[2 * i], ddq[2 * i + 1]
            dd, cr, v2 = tx * vx + ty * vy, tx * vy - ty * vx, vx * vx + vy * vy
            du, cu = tx * ux + ty * uy, tx * uy - ty * ux
            dd2, g = dd * dd, v2 + du  # g: |w'|^2 + w . w''
            Q, P = (d1 + s2) * dd, d2 * dd2 + s2 * g
            a = (-s1 * uy - Q * vy - P * ty, s1 * ux + Q * vx + P * tx, -s3 * cu - d3 * dd * cr)
            Q, P = (e1 + r2) * dd, e2 * dd2 + r2 * g
            ab = L * (c * g + e * dd2)
            out += a
            out += (ab, -r1 * uy - Q * vy - P * ty, r1 * ux + Q * vx + P * tx,
                    -r3 * cu - e3 * dd * cr, ab)
            out += a
        return out

    def acceleration(self, dq: list[float], ddq: list[float]) -> np.ndarray:
        """``Jm qdd + dJm/dt qd``, shape ``(11 n,)``."""
        return np.array(self._acc(dq, ddq))

    def rnea_inputs(
        self, dq: list[float], ddq: list[float]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(xi, Jm qd, Jm qdd + dJm/dt qd)`` in one pass (the formulas of ``_xi``, ``_vel``,
        ``_acc`` fused; one list-to-array conversion for all three)."""
        xs: list[float] = []
        vs: list[float] = []
        acc: list[float] = []
        for i, (tx, ty, L, va, qa, s1, s2, s3, d1, d2, d3, vm, qm, r1, r2, r3, e1, e2, e3, beta,
                c, e) in enumerate(self.segs):
            vx, vy, ux, uy = dq[2 * i], dq[2 * i + 1], ddq[2 * i], ddq[2 * i + 1]
            b, ax, ay = L * beta, -va * ty, va * tx
            xs += (ax, ay, 0.0, qa, b, -vm * ty, vm * tx, 0.0, qm, b, ax, ay, 0.0, qa)
            dd, cr, v2 = tx * vx + ty * vy, tx * vy - ty * vx, vx * vx + vy * vy
            p, r, lc = s2 * dd, r2 * dd, L * c
            vb = lc * dd
            a = (-s1 * vy - p * ty, s1 * vx + p * tx, -s3 * cr)
            vs += a
            vs += (vb, -r1 * vy - r * ty, r1 * vx + r * tx, -r3 * cr, vb)
            vs += a
            du, cu = tx * ux + ty * uy, tx * uy - ty * ux
            dd2, g = dd * dd, v2 + du
            Q, P = (d1 + s2) * dd, d2 * dd2 + s2 * g
            a = (-s1 * uy - Q * vy - P * ty, s1 * ux + Q * vx + P * tx, -s3 * cu - d3 * dd * cr)
            Q, P = (e1 + r2) * dd, e2 * dd2 + r2 * g
            ab = lc * g + L * e * dd2
            acc += a
            acc += (ab, -r1 * uy - Q * vy - P * ty, r1 * ux + Q * vx + P * tx,
                    -r3 * cu - e3 * dd * cr, ab)
            acc += a
        m, k = len(xs), len(xs) + len(vs)
        arr = np.array(xs + vs + acc)
        return arr[:m], arr[m:k], arr[k:]

    def pullback(self, f: np.ndarray) -> np.ndarray:
        """``Jm^T f`` for a generalised force ``f`` of the augmented robot, shape ``(2 n,)``."""
        f, out = f.tolist(), []
        for i, (tx, ty, L, _, _, s1, s2, s3, _, _, _, _, _, r1, r2, r3, _, _, _, _, c, _) in \
                enumerate(self.segs):
            fx, fy, fz, fb, mx, my, mz, fb2, gx, gy, gz = f[11 * i: 11 * i + 11]
            fx, fy, fz, fb = fx + gx, fy + gy, fz + gz, L * c * (fb + fb2)  # s1, s3 share f1
            p, r = s2 * (tx * fy - ty * fx), r2 * (tx * my - ty * mx)
            out.append(s1 * fy + p * tx + s3 * ty * fz + r1 * my + r * tx + r3 * ty * mz + fb * tx)
            out.append(-s1 * fx + p * ty - s3 * tx * fz - r1 * mx + r * ty - r3 * tx * mz
                       + fb * ty)
        return np.array(out)

    def _blocks(self, vals: list[float]) -> np.ndarray:
        """The block-diagonal ``(11 n, 2 n)`` matrix of the per-segment 11x2 blocks ``vals``."""
        n = len(self.segs)
        J = np.zeros(22 * n * n)
        J[_block_index(n)] = vals
        return J.reshape(11 * n, 2 * n)

    def jacobian(self) -> np.ndarray:
        """``Jm = dm/dq``, shape ``(11 n, 2 n)``, block-diagonal in segments."""
        return self._blocks(self._jacobian_values())

    def jacobian_blocks(self) -> np.ndarray:
        """``Jm``'s diagonal blocks, ``(n, 11, 2)`` (for block-sparse products)."""
        return np.array(self._jacobian_values()).reshape(-1, 11, 2)

    def jacobian_dot(self, dq: list[float]) -> np.ndarray:
        """``dJm/dt`` at velocity ``dq``, shape ``(11 n, 2 n)``."""
        return self._blocks(self._jacobian_dot_values(dq))

    def jacobian_dot_blocks(self, dq: list[float]) -> np.ndarray:
        """``dJm/dt``'s diagonal blocks at ``dq``, ``(n, 11, 2)``."""
        return np.array(self._jacobian_dot_values(dq)).reshape(-1, 11, 2)

    def _jacobian_values(self) -> list[float]:
        """The 11x2 blocks of ``Jm``, row-major, segment after segment."""
        vals: list[float] = []
        for tx, ty, L, _, _, s1, s2, s3, _, _, _, _, _, r1, r2, r3, _, _, _, _, c, _ in self.segs:
            xy, lc = tx * ty, L * c
            a = (-s2 * xy, -s1 - s2 * ty * ty, s1 + s2 * tx * tx, s2 * xy, s3 * ty, -s3 * tx)
            p = (lc * tx, lc * ty)
            vals += a
            vals += p
            vals += (-r2 * xy, -r1 - r2 * ty * ty, r1 + r2 * tx * tx, r2 * xy, r3 * ty, -r3 * tx)
            vals += p
            vals += a
        return vals

    def _jacobian_dot_values(self, dq: list[float]) -> list[float]:
        """The 11x2 blocks of ``dJm/dt`` at ``dq``, row-major, segment after segment."""
        vals: list[float] = []
        for i, (tx, ty, L, _, _, _, s2, s3, d1, d2, d3, _, _, _, r2, r3, e1, e2, e3, _, c, e) \
                in enumerate(self.segs):
            vx, vy = dq[2 * i], dq[2 * i + 1]
            dd, m = tx * vx + ty * vy, vx * ty + tx * vy
            ddx, ddy, ddxy = dd * tx, dd * ty, dd * tx * ty
            u = d2 * ddxy + s2 * m
            a = (-u, -d1 * dd - d2 * ddy * ty - 2.0 * s2 * ty * vy,
                 d1 * dd + d2 * ddx * tx + 2.0 * s2 * tx * vx, u,
                 d3 * ddy + s3 * vy, -d3 * ddx - s3 * vx)
            p = (L * (e * ddx + c * vx), L * (e * ddy + c * vy))
            u = e2 * ddxy + r2 * m
            vals += a
            vals += p
            vals += (-u, -e1 * dd - e2 * ddy * ty - 2.0 * r2 * ty * vy,
                     e1 * dd + e2 * ddx * tx + 2.0 * r2 * tx * vx, u,
                     e3 * ddy + r3 * vy, -e3 * ddx - r3 * vx)
            vals += p
            vals += a
        return vals


@functools.cache
def _block_index(n: int) -> np.ndarray:
    """Flat indices of the ``n`` diagonal 11x2 blocks of an ``(11 n, 2 n)`` matrix, row-major."""
    return np.array([(11 * i + r) * 2 * n + 2 * i + c
                     for i in range(n) for r in range(11) for c in range(2)])


class ThetaXYChart(Chart):
    """The curvature vector ``q_i = (theta_x, theta_y) = theta_i (cos phi_i, sin phi_i)``:
    one name per shape, no singularity below ``theta = pi`` (nothing to regularise)."""

    name = "theta_xy"
    constant_damping = True

    def build_model(self, lengths: Sequence[float], masses: Sequence[float],
                    base: np.ndarray) -> pin.Model:
        """Spherical-prismatic-spherical-prismatic-spherical per segment (see module doc).

        Segment 1 hangs off the universe at ``base``; segment ``i`` off ``seg{i-1}_s3`` with
        identity placement. Frames: ``S0`` (base, on the universe), ``S{i}`` (identity on
        ``seg{i}_s3``) and one frame per joint. The mass is a point mass at the origin of
        ``seg{i}_s2``'s body. Gravity is left at Pinocchio's default (SoftArm sets it).
        """
        model = pin.Model()
        model.name = "pcc_theta_xy"
        eye = pin.SE3.Identity()
        base_se3 = pin.SE3(np.asarray(base, dtype=float))
        model.addFrame(pin.Frame("S0", 0, 0, base_se3, pin.FrameType.OP_FRAME))
        big = np.finfo(float).max
        parent, placement = 0, base_se3
        for i, (length, mass) in enumerate(zip(lengths, masses), start=1):
            for name in JOINT_SUFFIXES:
                if name[0] == "s":
                    joint, lo, hi = pin.JointModelSpherical(), -np.ones(4), np.ones(4)
                    nv = 3
                else:  # b lies in (0, L/2]: the limits leave room and never clip
                    joint, lo, hi = pin.JointModelPZ(), np.zeros(1), np.full(1, float(length))
                    nv = 1
                parent = model.addJoint(parent, joint, placement, f"seg{i}_{name}",
                                        np.full(nv, big), np.full(nv, big), lo, hi)
                model.addJointFrame(parent)
                placement = eye
                if name == "s2":
                    model.appendBodyToJoint(
                        parent, pin.Inertia(float(mass), np.zeros(3), np.zeros((3, 3))), eye)
            model.addFrame(pin.Frame(f"S{i}", parent, model.getFrameId(f"seg{i}_s3"), eye,
                                     pin.FrameType.OP_FRAME))
        return model

    def point(self, q: list[float], lengths: list[float]) -> ThetaXYPoint:
        return ThetaXYPoint(q, lengths)

    def stiffness_blocks(self, k: list[float]) -> np.ndarray:
        """``K_i = k_i I`` [N m / rad]: elastic energy ``k (theta_x^2 + theta_y^2)/2``."""
        return np.array([[[ki, 0.0], [0.0, ki]] for ki in k])

    def damping_blocks(self, q: list[float], beta: list[float]) -> np.ndarray:
        """``D_i = beta_i I`` [N m s / rad]: the dissipation of ``beta diag(theta^2, 1)`` in
        ``(phi, theta)``, ``beta (theta^2 phi'^2 + theta'^2) = beta |(theta_x', theta_y')|^2``."""
        return np.array([[[b, 0.0], [0.0, b]] for b in beta])

    def actuation_blocks(self, q: list[float]) -> np.ndarray:
        """``A_i`` by virtual work: rows (theta_x, theta_y), columns (x, y) of the moment in
        ``S_{i-1}``.

        The relative angular velocity in ``S_{i-1}`` is ``J_l(w) w'`` (left Jacobian of SO(3)),
        ``w' = P q_i'`` with ``P = [[0, -1], [1, 0], [0, 0]]``, so ``A_i = ((J_l P)^T)[:, :2]``:

            A_i = [[-g tx ty, a + g tx^2], [-a - g ty^2, g tx ty]],
            a = sin(theta)/theta,  g = (theta - sin theta)/theta^3,

        ``det A_i = sin(theta)/theta``: ``[[0, 1], [-1, 0]]`` when straight, regular for
        ``theta < pi``. In ``(phi, theta)``: ``A_phitheta = (d(tx, ty)/d(phi, theta))^T A_i``.
        """
        out = []
        for i in range(len(q) // 2):
            tx, ty = q[2 * i], q[2 * i + 1]
            t = math.hypot(tx, ty)
            a, g = sinc(t), sine_gap_over_cube(t)
            m = g * tx * ty
            out.append([[-m, a + g * tx * tx], [-a - g * ty * ty, m]])
        return np.array(out)

    def to_curvature(self, q: np.ndarray, dq: np.ndarray | None = None,
                     ddq: np.ndarray | None = None) -> np.ndarray | tuple[np.ndarray, ...]:
        """The identity (copies)."""
        out = tuple(np.array(v, dtype=float) for v in (q, dq, ddq) if v is not None)
        return out[0] if len(out) == 1 else out

    def from_curvature(self, c: np.ndarray, dc: np.ndarray | None = None,
                       ddc: np.ndarray | None = None, previous: np.ndarray | None = None
                       ) -> np.ndarray | tuple[np.ndarray, ...]:
        """The identity (copies); ``previous`` is not needed."""
        return self.to_curvature(c, dc, ddc)

    def curvature_gains(self, kp: np.ndarray, kd: np.ndarray, stiffness: np.ndarray,
                        c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The gains themselves: ``diag(kp_x, kp_y)``, ``diag(kd_x, kd_y)`` per segment."""
        n = len(c) // 2
        Kp, Kd = np.zeros((n, 2, 2)), np.zeros((n, 2, 2))
        Kp[:, 0, 0], Kp[:, 1, 1] = kp[0::2], kp[1::2]
        Kd[:, 0, 0], Kd[:, 1, 1] = kd[0::2], kd[1::2]
        return Kp, Kd
