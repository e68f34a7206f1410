"""The paper's coordinates ``q_i = (phi_i, theta_i)``: Table I's RRPRRRRPRR augmented robot.

Each segment ``(phi, theta)`` is matched by ten DH joints (Table I, :mod:`pcc_pin.model.urdf`):

    xi_i = [phi, theta/2 - eta, b, eta, -phi, phi, eta, b, theta/2 - eta, -phi]

with ``eta(theta)``, ``b(theta)`` of :mod:`pcc_pin.model.shapes` (evaluated, with ``Jm`` and
its derivatives, by :mod:`pcc_pin.model.kernels`). ``K_i = diag(0, k_i)``,
``D_i = beta_i diag(theta_i^2, 1)`` (eq. 14). At ``theta_i = 0`` phi_i is undefined and ``B``
and ``A_i`` lose rank: the regularisations this chart applies are listed in ``docs/model.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..conversions import PHI_RATE_EPS, phi_theta_to_theta_xy, rename, theta_xy_to_phi_theta
from ..urdf import augmented_urdf
from .base import Chart

#: Added to ``B``'s phi_i diagonal, times ``mu_i L_i^2``, in the forward dynamics: ``B`` loses
#: rank in phi_i at theta_i = 0 (the phi inertia of a segment bent by about 6e-8 rad), where
#: phi_i's equation reads 0 = 0. Small enough to leave energy conserved to ~1e-12 (a floor of
#: 1e-12 showed up as a 3e-6 relative energy swing in the tests).
PHI_INERTIA_FLOOR = 1e-16


class PhiThetaChart(Chart):
    """The paper's coordinates ``q_i = (phi_i, theta_i)`` (module docstring)."""

    name = "phi_theta"
    constant_damping = False
    kernel_id = 0
    dofs_per_segment = 10
    joints_per_segment = 10
    coordinate_names = ("phi_{i}", "theta_{i}")

    def from_phi_theta_gains(self, kp: np.ndarray, kd: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """The gains themselves."""
        return np.array(kp, float), np.array(kd, float)

    def build_model(self, lengths: Sequence[float], masses: Sequence[float],
                    base: np.ndarray, payload: float = 0.0,
                    polar: Sequence[float] | None = None) -> pin.Model:
        return pin.buildModelFromXML(augmented_urdf(lengths, masses, base, payload=payload,
                                                    polar=polar))

    def stiffness_blocks(self, k: list[float]) -> np.ndarray:
        """``K_i = diag(0, k_i)`` [N m / rad]: bending energy ``k theta^2 / 2``."""
        return np.array([[[0.0, 0.0], [0.0, ki]] for ki in k])

    def inertia_floor(self, masses: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """``PHI_INERTIA_FLOOR mu_i L_i^2`` on the phi_i, 0 on theta_i [kg m^2]: finite forward
        dynamics at theta_i = 0. ``D_i = beta_i diag(theta_i^2, 1)`` (eq. 14) and
        ``A_i = [[-cos(phi) sin(theta), -sin(phi) sin(theta)], [-sin(phi), cos(phi)]]``
        (eq. 15 as printed is its transpose; ``det A_i = -sin(theta_i)``) are in
        ``kernels.impedance``."""
        out = np.zeros(2 * len(masses))
        out[0::2] = PHI_INERTIA_FLOOR * np.asarray(masses) * np.asarray(lengths) ** 2
        return out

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
