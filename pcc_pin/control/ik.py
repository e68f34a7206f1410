"""Second-order closed-loop inverse kinematics of the tip (eq. 21), online.

    qdd_d = J^+ (pdd_d + K_D (pd_d - J qd_d) + K_P (p_d - p) - dJ/dt qd_d)
            - (I - J^+ J) k_null qd_d

with ``J`` the tip Jacobian of the PCC model at ``q_d``, ``p`` the MEASURED tip (so the loop
also corrects the model's mismatch with the real arm), and the damped pseudo-inverse
``J^+ = J^T (J J^T + lambda^2 I)^-1``. The redundant motion is damped in the null space.
``q_d, qd_d`` are integrated by semi-implicit Euler at the control period.

The integration runs in the curvature vector (``theta_xy``) whatever the arm's coordinates:
in ``(phi, theta)`` a target path that takes a segment past straight asks for an unbounded
phi rate, which the damped inverse then refuses (the loop on the discretized arm lost the
lemniscate after 44 s that way). For a ``phi_theta`` arm the result is handed out in
``(phi, theta)``, in the representative nearest the previous output, with the rates and
accelerations of that representative.
"""

from __future__ import annotations

import numpy as np

from ..model.arm import SoftArm


class TipIK:
    """Online CLIK producing ``(q_d, qd_d, qdd_d)`` from a tip target.

    Args:
        arm: the model.
        kp: position gain [1/s^2] (the paper's lambda); kd: velocity gain [1/s].
        pinv_damping: lambda of the damped pseudo-inverse [m].
        null_damping: k_null [1/s].
    """

    def __init__(self, arm: SoftArm, kp: float = 100.0, kd: float = 20.0,
                 pinv_damping: float = 0.02, null_damping: float = 5.0) -> None:
        self.arm = arm
        self._xy_arm = arm.with_coordinates("theta_xy")  # where the integration runs
        self.kp, self.kd = float(kp), float(kd)
        self.pinv_damping, self.null_damping = float(pinv_damping), float(null_damping)
        self.reset(np.zeros(arm.nq))

    def reset(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        """Start from configuration ``q`` (arm's coordinates, e.g. the first estimate)."""
        q = np.array(q, dtype=float)
        dq = np.zeros(self.arm.nq) if dq is None else np.array(dq, dtype=float)
        self.q, self.dq = q, dq
        self.c, self.dc = self.arm.chart.to_curvature(q, dq)

    def update(self, dt: float, tip: np.ndarray, p_d: np.ndarray, dp_d: np.ndarray,
               ddp_d: np.ndarray, tip_velocity: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One control period ``dt`` [s] with the measured ``tip`` [m] (and, if given, its
        measured velocity [m/s], used in place of the model's ``J qd_d``); returns the new
        ``(q_d, qd_d, qdd_d)``."""
        c, dc = self.c, self.dc
        J, bias = self._xy_arm.tip_kinematics(c, dc)
        Jdc = J @ dc
        v = Jdc if tip_velocity is None else tip_velocity
        a = ddp_d + self.kd * (dp_d - v) + self.kp * (p_d - tip) - bias
        Jp = J.T @ _inverse_spd3(J @ J.T, self.pinv_damping ** 2)
        ddc = Jp @ a - self.null_damping * (dc - Jp @ Jdc)
        self.dc = dc + dt * ddc
        self.c = c + dt * self.dc
        self.q, self.dq, ddq = self.arm.chart.from_curvature(self.c, self.dc, ddc,
                                                              previous=self.q)
        return self.q.copy(), self.dq.copy(), ddq


def _inverse_spd3(A: np.ndarray, reg: float) -> np.ndarray:
    """``(A + reg I)^-1`` of a symmetric 3x3 by its adjugate (numpy's solve costs ~20x more
    at this size, and ``A + reg I`` is positive definite for ``reg > 0``)."""
    (a, b, c), (_, d, e), (_, _, f) = A.tolist()
    a, d, f = a + reg, d + reg, f + reg
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    return np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]]) / det
