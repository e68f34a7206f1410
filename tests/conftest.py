"""Shared test helpers: an independent first-principles model of a PCC arm.

Nothing here imports the code under test's kinematics: arcs are written from the formula.
"""

from __future__ import annotations

import numpy as np


def cdiff(fn, x: np.ndarray, h: float = 1e-4) -> np.ndarray:
    """Jacobian of ``fn`` at ``x`` by fourth-order central differences (the tests'
    independent reference for the package's analytic derivatives)."""
    cols = []
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        cols.append((8.0 * (fn(x + e) - fn(x - e)) - (fn(x + 2 * e) - fn(x - 2 * e)))
                    / (12.0 * h))
    return np.column_stack(cols)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference relative to the reference's largest entry (floor 1e-12)."""
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-12))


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


def segment_names(q, coordinates: str = "phi_theta", extensible: bool = False):
    """``[(phi_i, theta_i, delta_L_i)]`` of ``q`` (``d = 2`` or ``3`` entries per segment, in
    ``coordinates``), written here: ``theta_xy`` by ``atan2``/``hypot`` (real ``q`` only)."""
    d = 3 if extensible else 2
    out = []
    for i in range(len(q) // d):
        a, b = q[d * i], q[d * i + 1]
        dl = q[d * i + 2] if extensible else 0.0
        if coordinates == "theta_xy":
            a, b = np.arctan2(b, a), np.hypot(a, b)
        out.append((a, b, dl))
    return out


class PointMassLagrangian:
    """T = 1/2 sum mu |dp/dt|^2, V = -sum mu g . p over the arcs' centres of mass (and a tip
    payload), everything by complex steps (phi_theta) or central differences.

    ``extensible``: a third coordinate ``delta_L_i`` per segment, the arc of length
    ``L_i + delta_L_i``; ``payload`` [kg]: a point mass at the end of the last arc;
    ``coordinates``: ``"theta_xy"`` reads each pair as the curvature vector.
    """

    def __init__(self, lengths, masses, base=None, gravity=(0, 0, -9.81), h=1e-6, *,
                 extensible=False, payload=0.0, coordinates="phi_theta"):
        self.lengths = list(lengths)
        self.masses = np.asarray(masses, float)
        self.base = np.eye(4) if base is None else base
        self.g = np.asarray(gravity, float)
        self.h = h
        self.extensible, self.payload, self.coordinates = extensible, payload, coordinates

    def points(self, q):
        """World positions (n or n + 1, 3) of the point masses."""
        segs = segment_names(q, self.coordinates, self.extensible)
        frames = [self.base]
        out = []
        for (phi, theta, dl), L in zip(segs, self.lengths):
            c = arc_com_exact(phi, theta, L + dl)
            out.append(frames[-1][:3, :3] @ c + frames[-1][:3, 3])
            frames.append(frames[-1] @ arc_transform(phi, theta, L + dl))
        if self.payload:
            out.append(frames[-1][:3, 3])
        return np.array(out)

    def point_masses(self):
        return np.append(self.masses, self.payload) if self.payload else self.masses

    def coms(self, q):
        return self.points(np.asarray(q))[: len(self.lengths)]

    def com_jacobians(self, q):
        """Jacobians (points, 3, nq) of :meth:`points`: complex steps (exact to rounding) in
        phi_theta, fourth-order central differences in theta_xy (no complex atan2)."""
        q = np.asarray(q, float)
        n = q.size
        J = np.zeros((len(self.point_masses()), 3, n))
        for k in range(n):
            if self.coordinates == "phi_theta":
                e = np.zeros(n, dtype=complex)
                e[k] = 1e-30j
                J[:, :, k] = self.points(q + e).imag / 1e-30
            else:
                e = np.zeros(n)
                e[k] = h = 1e-4
                J[:, :, k] = (8 * (self.points(q + e) - self.points(q - e))
                              - (self.points(q + 2 * e) - self.points(q - 2 * e))) / (12 * h)
        return J

    def B(self, q):
        J = self.com_jacobians(q)
        return sum(m * Ji.T @ Ji for m, Ji in zip(self.point_masses(), J))

    def V(self, q):
        return float(-(self.point_masses()[:, None] * self.points(np.asarray(q)) @ self.g).sum())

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


def one_joint_robot(joint: object):  # noqa: ANN201 - a pin.Model (pinocchio imported here)
    """A rigid robot of one joint (``joint``, e.g. ``pin.JointModelRX()``) carrying a 1 kg
    cylinder and a flange frame 0.1 m up."""
    import pinocchio as pin

    model = pin.Model()
    j1 = model.addJoint(0, joint, pin.SE3.Identity(), "j1")
    model.appendBodyToJoint(j1, pin.Inertia.FromCylinder(1.0, 0.03, 0.2), pin.SE3.Identity())
    model.addFrame(pin.Frame("flange", j1, 0, pin.SE3(np.eye(3), np.array([0, 0, 0.1])),
                             pin.FrameType.OP_FRAME))
    return model
