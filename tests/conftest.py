"""Shared test helpers: an independent first-principles model of a PCC arm.

Nothing here imports the code under test's kinematics: arcs are written from the formula.
"""

from __future__ import annotations

import numpy as np


def rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def arc_transform(phi: float, theta: float, L: float) -> np.ndarray:
    """Table I's segment transform, straight from eqs. (1)-(4) in Table I's convention
    (docs/model.md)."""
    T = np.eye(4, dtype=np.result_type(phi, theta, L, float))  # complex for complex steps
    T[:3, :3] = rz(phi) @ ry(theta) @ rz(-phi)
    if theta == 0.0:
        T[:3, 3] = (0.0, 0.0, L)
    else:
        r = L / theta
        vers = 2 * np.sin(theta / 2) ** 2  # 1 - cos(theta) without cancellation
        T[:3, 3] = r * np.array([np.cos(phi) * vers, np.sin(phi) * vers, np.sin(theta)])
    return T


def arc_com(phi: float, theta: float, L: float) -> np.ndarray:
    """Centre of mass of the arc in its base frame, by quadrature of the arc's points."""
    s = np.linspace(0.0, 1.0, 2001)
    pts = np.array([arc_transform(phi, f * theta, f * L)[:3, 3] for f in s])
    w = np.full(s.size, 1.0)
    w[0] = w[-1] = 0.5  # trapezoid
    return (w[:, None] * pts).sum(0) / w.sum()


def arc_com_exact(phi: float, theta: float, L: float) -> np.ndarray:
    """Closed-form centre of mass (eq. 5): the integral of the arc's points."""
    t = theta
    if abs(t) < 1e-2:  # Taylor series: the closed form cancels here
        g = t / 6 - t**3 / 120 + t**5 / 5040
        return L * np.array([np.cos(phi) * g, np.sin(phi) * g, 0.5 - t**2 / 24 + t**4 / 720])
    return L * np.array([np.cos(phi) * (t - np.sin(t)) / t**2,
                         np.sin(phi) * (t - np.sin(t)) / t**2, (1 - np.cos(t)) / t**2])


def chain(q: np.ndarray, lengths, base: np.ndarray) -> list[np.ndarray]:
    frames = [base]
    for i, L in enumerate(lengths):
        frames.append(frames[-1] @ arc_transform(q[2 * i], q[2 * i + 1], L))
    return frames


def com_positions(q: np.ndarray, lengths, base: np.ndarray) -> np.ndarray:
    """World centres of mass of every segment, (n, 3)."""
    frames = chain(q, lengths, base)
    out = []
    for i, L in enumerate(lengths):
        c = arc_com_exact(q[2 * i], q[2 * i + 1], L)
        out.append(frames[i][:3, :3] @ c + frames[i][:3, 3])
    return np.array(out)


class PointMassLagrangian:
    """T = 1/2 sum mu |dp_c/dt|^2, V = -sum mu g . p_c, everything by central differences."""

    def __init__(self, lengths, masses, base=None, gravity=(0, 0, -9.81), h=1e-6):
        self.lengths = list(lengths)
        self.masses = np.asarray(masses, float)
        self.base = np.eye(4) if base is None else base
        self.g = np.asarray(gravity, float)
        self.h = h

    def coms(self, q):
        return com_positions(np.asarray(q), self.lengths, self.base)

    def com_jacobians(self, q):
        """Complex-step derivatives of the arc CoMs: exact to rounding, no cancellation."""
        q = np.asarray(q, float)
        n = q.size
        J = np.zeros((len(self.lengths), 3, n))
        for k in range(n):
            e = np.zeros(n, dtype=complex)
            e[k] = 1e-30j
            J[:, :, k] = self.coms(q + e).imag / 1e-30
        return J

    def B(self, q):
        J = self.com_jacobians(q)
        return sum(m * Ji.T @ Ji for m, Ji in zip(self.masses, J))

    def V(self, q):
        return float(-(self.masses[:, None] * self.coms(q) @ self.g).sum())

    def G(self, q):
        q = np.asarray(q, float)
        out = np.zeros(q.size)
        for k in range(q.size):
            e = np.zeros(q.size)
            e[k] = 1e-5
            out[k] = (self.V(q + e) - self.V(q - e)) / 2e-5
        return out

    def C_dq(self, q, dq, h=1e-5):
        """Coriolis/centrifugal forces ``dB/dt dq - 1/2 d(dq^T B dq)/dq``."""
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        dB = (self.B(q + h * dq) - self.B(q - h * dq)) / (2 * h)
        grad = np.zeros(q.size)
        for k in range(q.size):
            e = np.zeros(q.size)
            e[k] = h
            grad[k] = (dq @ self.B(q + e) @ dq - dq @ self.B(q - e) @ dq) / (2 * h)
        return dB @ dq - 0.5 * grad
