"""The paper's coordinates ``q_i = (phi_i, theta_i)``: Table I's RRPRRRRPRR augmented robot.

Each segment ``(phi, theta)`` is matched by ten DH joints (Table I, :mod:`pcc_pin.model.urdf`):

    xi_i = [phi, theta/2 - eta, b, eta, -phi, phi, eta, b, theta/2 - eta, -phi]

with ``eta(theta)``, ``b(theta)`` of :mod:`pcc_pin.model.shapes`. ``K_i = diag(0, k_i)``,
``D_i = beta_i diag(theta_i^2, 1)`` (eq. 14). At ``theta_i = 0`` phi_i is undefined and ``B``
and ``A_i`` lose rank: the regularisations this chart applies are listed in ``docs/model.md``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..conversions import PHI_RATE_EPS, phi_theta_to_theta_xy, rename, theta_xy_to_phi_theta
from ..shapes import SERIES_BELOW, _closed, _series, shape_functions_array
from ..urdf import augmented_urdf
from .base import BATCH_FROM, Chart

#: Added to ``B``'s phi_i diagonal, times ``mu_i L_i^2``, in ``forward_dynamics``: ``B`` loses
#: rank in phi_i at theta_i = 0 (the phi inertia of a segment bent by about 6e-8 rad), where
#: phi_i's equation reads 0 = 0. Small enough to leave energy conserved to ~1e-12 (a floor of
#: 1e-12 showed up as a 3e-6 relative energy swing in the tests).
PHI_INERTIA_FLOOR = 1e-16


class PhiThetaChart(Chart):
    """The paper's coordinates ``q_i = (phi_i, theta_i)`` (module docstring)."""

    name = "phi_theta"
    constant_damping = False

    def build_model(self, lengths: Sequence[float], masses: Sequence[float],
                    base: np.ndarray) -> pin.Model:
        return pin.buildModelFromXML(augmented_urdf(lengths, masses, base))

    def point(self, q: list[float], lengths: list[float]) -> PhiThetaPoint | PhiThetaBatch:
        return PhiThetaPoint(q, lengths) if len(q) < 2 * BATCH_FROM else PhiThetaBatch(q, lengths)

    def stiffness_blocks(self, k: list[float]) -> np.ndarray:
        """``K_i = diag(0, k_i)`` [N m / rad]: bending energy ``k theta^2 / 2``."""
        return np.array([[[0.0, 0.0], [0.0, ki]] for ki in k])

    def damping_blocks(self, q: list[float], beta: list[float]) -> np.ndarray:
        """``D_i = beta_i diag(theta_i^2, 1)`` [N m s / rad] (eq. 14)."""
        return np.array([[[b * q[2 * i + 1] ** 2, 0.0], [0.0, b]] for i, b in enumerate(beta)])

    def actuation_blocks(self, q: list[float]) -> np.ndarray:
        """``A_i`` by virtual work: rows (phi, theta), columns (x, y) of the moment in S_{i-1}.

        ``A_i = [[-cos(phi) sin(theta), -sin(phi) sin(theta)], [-sin(phi), cos(phi)]]``;
        eq. (15) as printed is its transpose. ``det A_i = -sin(theta_i)``.
        """
        out = []
        for i in range(len(q) // 2):
            c, s, st = math.cos(q[2 * i]), math.sin(q[2 * i]), math.sin(q[2 * i + 1])
            out.append([[-c * st, -s * st], [-s, c]])
        return np.array(out)

    def regularize_mass_matrix(self, B: np.ndarray, masses: np.ndarray,
                               lengths: np.ndarray) -> None:
        """``B[phi_i, phi_i] += PHI_INERTIA_FLOOR mu_i L_i^2`` (finite at theta_i = 0)."""
        idx = np.arange(0, B.shape[0], 2)
        B[idx, idx] += PHI_INERTIA_FLOOR * masses * lengths ** 2

    def to_curvature(self, q: np.ndarray, dq: np.ndarray | None = None,
                     ddq: np.ndarray | None = None) -> np.ndarray | tuple[np.ndarray, ...]:
        return phi_theta_to_theta_xy(q, dq, ddq)

    def from_curvature(self, c: np.ndarray, dc: np.ndarray | None = None,
                       ddc: np.ndarray | None = None, previous: np.ndarray | None = None
                       ) -> np.ndarray | tuple[np.ndarray, ...]:
        """The names nearest ``previous``; phi rates regularised by ``PHI_RATE_EPS``."""
        return theta_xy_to_phi_theta(c, dc, ddc, previous, eps=PHI_RATE_EPS)

    def align(self, q: np.ndarray, dq: np.ndarray, reference: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """``(phi, theta)`` or ``(phi + pi, -theta)``, whichever is nearer ``reference``."""
        return rename(q, dq, reference)

    def curvature_gains(self, kp: np.ndarray, kd: np.ndarray, stiffness: np.ndarray,
                        c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(17)'s ``(phi, theta)`` PD in the curvature vector, per segment (``e_r, e_t``: the
        radial and tangential unit vectors of ``c_i``; any direction when straight)::

            Kp_i = (kp_phi - k_i) e_t e_t^T + kp_theta e_r e_r^T,
            Kd_i =  kd_phi e_t e_t^T        + kd_theta e_r e_r^T.

        With ``c = theta e_r`` and ``Jh = dc/d(phi, theta) = [theta e_t, e_r]`` this is
        ``Jh^-T diag(kp_phi theta^2, k + kp_theta) Jh^-1 - k I``: the phi gain acts as a
        tangential stiffness once weighed by ``theta^2`` (as phi's inertia and damping
        ``beta theta^2`` are), and (17)'s ``K q_d = (0, k theta_d)`` gives no tangential
        stiffness (turning a bent segment about its base axis costs no elastic energy), hence
        the ``- k_i`` against the curvature-vector ``K c_d``. Bounded at straight, and
        isotropic (direction-free) when ``kp_phi = k + kp_theta``, ``kd_phi = kd_theta``."""
        c = np.asarray(c, float)
        theta = np.hypot(c[0::2], c[1::2])
        bent = theta > 0.0
        safe = np.where(bent, theta, 1.0)
        cp, sp = np.where(bent, c[0::2] / safe, 1.0), np.where(bent, c[1::2] / safe, 0.0)
        out = []
        for t, r in ((np.asarray(kp)[0::2] - stiffness, np.asarray(kp)[1::2]),
                     (np.asarray(kd)[0::2], np.asarray(kd)[1::2])):
            K = np.empty((theta.size, 2, 2))
            K[:, 0, 0] = t * sp * sp + r * cp * cp
            K[:, 1, 1] = t * cp * cp + r * sp * sp
            K[:, 0, 1] = K[:, 1, 0] = (r - t) * cp * sp
            out.append(K)
        return out[0], out[1]

    def difference(self, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """``q - reference`` with phi wrapped into ``[-pi, pi)``."""
        e = np.asarray(q, float) - np.asarray(reference, float)
        e[..., 0::2] = (e[..., 0::2] + math.pi) % (2 * math.pi) - math.pi
        return e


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
    """:class:`PhiThetaPoint` for long arms (``BATCH_FROM`` segments on): the same maths,
    vectorised over segments, a fixed ~30 numpy calls instead of a Python pass per segment."""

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
