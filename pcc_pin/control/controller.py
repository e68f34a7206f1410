"""The paper's controller (17): model feed-forward plus a low-gain PD in configuration space.

    tau_a = A(q)^-1 ( B qdd_d + C(q, qd) qd_d + G + K q_d + D(q) qd_d
                      + K_P (q_d - q) + K_D (qd_d - qd) )                    (17)

What depends on the coordinates comes from the arm's chart (``docs/model.md``): in
``phi_theta`` the measured ``q`` is compared under the name ``(phi, theta)`` or
``(phi + pi, -theta)`` nearest the desired one, the phi gains scale with ``theta^2`` (as phi's
inertia and ``D`` do), and ``A^-1`` is damped near straight; in ``theta_xy`` none of that is
needed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..model.arm import SoftArm
from ..validation import as_vector

#: Eq. (23): the paper's gains for its 3-segment arm, on phi only [N m/rad], [N m s/rad].
PAPER_KP = (1.2, 0.0, 1.1, 0.0, 1.0, 0.0)
PAPER_KD = (0.002, 0.0, 0.002, 0.0, 0.002, 0.0)


def default_gains(arm: SoftArm) -> tuple[np.ndarray, np.ndarray]:
    """(K_P, K_D) diagonals.

    For a 3-segment arm, eq. (23); in ``theta_xy`` its phi gains act on both components of
    the curvature vector (``K_phi theta^2`` in ``(phi, theta)`` is a tangential stiffness
    ``K_phi`` in ``theta_xy``). Otherwise the moderate gains that tracked the lemniscate well
    on the Sec. VI arm, scaled by the segment's stiffness relative to that arm's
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
        eps: regularisation of a singular ``A`` (``phi_theta``'s ``1/sin(theta)``) [-].
    """

    def __init__(self, arm: SoftArm, kp: Sequence[float] | None = None,
                 kd: Sequence[float] | None = None, eps: float = 0.05) -> None:
        self.arm = arm
        dkp, dkd = default_gains(arm)
        self.kp = dkp if kp is None else as_vector(kp, arm.nq, "kp")
        self.kd = dkd if kd is None else as_vector(kd, arm.nq, "kd")
        self.eps = float(eps)
        self._K = arm.stiffness_matrix()
        self._D = arm.damping_matrix(np.zeros(arm.nq)) if arm.chart.constant_damping else None

    def align(self, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qd)`` under the name of their shape nearest ``q_des`` (the chart's rule)."""
        return self.arm.chart.align(q, dq, q_des)

    def generalized_force(self, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray,
                          dq_des: np.ndarray, ddq_des: np.ndarray) -> np.ndarray:
        """The bracket of (17): what ``A tau_a`` should be [N m]."""
        arm = self.arm
        u = arm.feedforward(q, dq, dq_des, ddq_des) + self._K @ q_des
        u += (arm.damping_matrix(q) if self._D is None else self._D) @ dq_des
        kp, kd = self.kp, self.kd
        scale = arm.chart.gain_scale(q)
        if scale is not None:
            kp, kd = kp * scale, kd * scale
        return u + kp * (q_des - q) + kd * (dq_des - dq)

    def solve_actuation(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``tau_a`` with ``A(q) tau_a = u`` (regularised by ``eps`` where ``A`` is singular)."""
        return self.arm.chart.solve_actuation(q, u, self.eps)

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
