"""The paper's controller (17): model feed-forward plus a low-gain PD in configuration space.

    tau_a = A(q)^-1 ( B qdd_d + C(q, qd) qd_d + G + K q_d + D(q) qd_d
                      + K_P (q_d - q) + K_D (qd_d - qd) )                    (17)

In ``phi_theta`` three things keep it finite and stable near straight (MODEL.md, control
notes): the measured ``q`` is compared in the representative ``(phi, theta)`` or
``(phi + pi, -theta)`` nearest the desired one; the phi gains scale with ``theta^2`` (as phi's
inertia and ``D`` do); and ``A_i^-1 = Rot(phi) diag(-1/sin(theta), 1)`` uses the damped
``s / (s^2 + eps^2 exp(-s^2 / eps^2))`` for ``1/s``, ``s = sin(theta)``: exact to 1e-7 once
``|s| > 4 eps``, zero at straight, never above ``0.74 / eps``. (The plain damped inverse
``s / (s^2 + eps^2)`` biased the phi moment by 6 % at theta = 0.2, a steady phi offset.) In ``theta_xy`` none of that is needed: ``A`` is
invertible when straight and the gains are plain.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..model.arm import SoftArm
from ..model.conversions import nearest_representative
from ..validation import as_vector

#: Eq. (23): the paper's gains for its 3-segment arm, on phi only [N m/rad], [N m s/rad].
PAPER_KP = (1.2, 0.0, 1.1, 0.0, 1.0, 0.0)
PAPER_KD = (0.002, 0.0, 0.002, 0.0, 0.002, 0.0)


def default_gains(arm: SoftArm) -> tuple[np.ndarray, np.ndarray]:
    """(K_P, K_D) diagonals.

    For a 3-segment arm, eq. (23); in ``theta_xy`` its phi gains act on both components of
    the curvature vector (``K_phi theta^2`` in ``(phi, theta)`` is a tangential stiffness
    ``K_phi`` in ``theta_xy``). Otherwise the moderate gains that tracked the lemniscate well
    in MODEL.md's prototype, scaled by the segment's stiffness relative to that arm's
    (k = 2 N m/rad).
    """
    n = arm.n_segments
    if n == 3:
        kp, kd = np.array(PAPER_KP), np.array(PAPER_KD)
        if arm.coordinates == "theta_xy":
            kp, kd = np.repeat(kp[0::2], 2), np.repeat(kd[0::2], 2)
        return kp, kd
    scale = np.maximum(arm.stiffnesses, 1e-3) / 2.0
    if arm.coordinates == "phi_theta":
        kp = np.column_stack([1.0 * scale, 5.0 * scale]).ravel()
        kd = np.column_stack([0.1 * scale, 0.2 * scale]).ravel()
    else:
        kp = np.repeat(5.0 * scale, 2)
        kd = np.repeat(0.2 * scale, 2)
    return kp, kd


class PccController:
    """Eq. (17) for ``arm``.

    Args:
        arm: the controller's model.
        kp, kd: diagonal gains (2n,) [N m/rad], [N m s/rad]; default :func:`default_gains`.
        eps: regularisation of ``1/sin(theta)`` in ``phi_theta`` [-].
    """

    def __init__(self, arm: SoftArm, kp: Sequence[float] | None = None,
                 kd: Sequence[float] | None = None, eps: float = 0.05) -> None:
        self.arm = arm
        dkp, dkd = default_gains(arm)
        self.kp = dkp if kp is None else as_vector(kp, arm.nq, "kp")
        self.kd = dkd if kd is None else as_vector(kd, arm.nq, "kd")
        self.eps = float(eps)
        self._K = arm.stiffness_matrix()
        # constant in theta_xy (beta I per segment); configuration-dependent in phi_theta
        self._D = arm.damping_matrix(np.zeros(arm.nq)) if arm.coordinates == "theta_xy" else None

    def align(self, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qd)`` renamed to the representative nearest ``q_des`` (``phi_theta`` only).

        ``(phi, theta)`` and ``(phi + pi, -theta)`` are one shape; under the second name the
        theta rate changes sign too.
        """
        if self.arm.coordinates != "phi_theta":
            return q, dq
        q, dq = q.copy(), dq.copy()
        for i in range(self.arm.n_segments):
            p, t = nearest_representative(q[2 * i], q[2 * i + 1], q_des[2 * i], q_des[2 * i + 1])
            if t != q[2 * i + 1]:
                dq[2 * i + 1] = -dq[2 * i + 1]
            q[2 * i], q[2 * i + 1] = p, t
        return q, dq

    def generalized_force(self, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray,
                          dq_des: np.ndarray, ddq_des: np.ndarray) -> np.ndarray:
        """The bracket of (17): what ``A tau_a`` should be [N m]."""
        arm = self.arm
        u = arm.feedforward(q, dq, dq_des, ddq_des) + self._K @ q_des
        u += (arm.damping_matrix(q) if self._D is None else self._D) @ dq_des
        kp, kd = self.kp, self.kd
        if arm.coordinates == "phi_theta":
            scale = np.ones(arm.nq)
            scale[0::2] = q[1::2] ** 2
            kp, kd = kp * scale, kd * scale
        return u + kp * (q_des - q) + kd * (dq_des - dq)

    def solve_actuation(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``tau_a`` with ``A(q) tau_a = u``, damped near straight in ``phi_theta``."""
        out = np.empty_like(u)
        if self.arm.coordinates == "phi_theta":
            e2 = self.eps * self.eps
            for i in range(self.arm.n_segments):
                a, b = u[2 * i], u[2 * i + 1]
                phi, st = q[2 * i], math.sin(q[2 * i + 1])
                x = -a * st / (st * st + e2 * math.exp(-st * st / e2))
                c, s = math.cos(phi), math.sin(phi)
                out[2 * i], out[2 * i + 1] = c * x - s * b, s * x + c * b
            return out
        for i, ((a11, a12), (a21, a22)) in enumerate(self.arm.actuation_blocks(q).tolist()):
            det = a11 * a22 - a12 * a21  # sin(theta)/theta: 1 when straight
            x, y = u[2 * i], u[2 * i + 1]
            out[2 * i], out[2 * i + 1] = (a22 * x - a12 * y) / det, (a11 * y - a21 * x) / det
        return out

    def torque(self, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray, dq_des: np.ndarray,
               ddq_des: np.ndarray, aligned: bool = False) -> np.ndarray:
        """Segment moments ``tau_a`` (2n,) [N m], x/y in ``S_{i-1}``; ``aligned`` says
        ``(q, dq)`` already went through :meth:`align`."""
        if not aligned:
            q, dq = self.align(np.asarray(q, float), np.asarray(dq, float),
                               np.asarray(q_des, float))
        u = self.generalized_force(q, dq, np.asarray(q_des, float),
                                   np.asarray(dq_des, float), np.asarray(ddq_des, float))
        return self.solve_actuation(q, u)
