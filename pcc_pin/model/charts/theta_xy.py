"""Singularity-free coordinates: the curvature vector and its spherical augmented robot.

Per segment ``q_i = (theta_x, theta_y) = theta (cos phi, sin phi)``. The segment's rotation
``Rz(phi) Ry(theta) Rz(-phi)`` is ``exp([w])`` with ``w = (-theta_y, theta_x, 0)``,
``|w| = theta``, and the RRPRRRRPRR block of Table I is replaced by five joints

    seg{i}_s1  spherical   exp(f1 w)        f1 = 1/2 - eta/theta    (1/3 at 0)
    seg{i}_p1  prismatic z b
    seg{i}_s2  spherical   exp(f2 w)        f2 = 2 eta/theta = 1 - 2 f1   <- mass mu_i
    seg{i}_p2  prismatic z b
    seg{i}_s3  spherical   exp(f1 w)

(eta, b as in :mod:`pcc_pin.model.shapes`). The rotations add up to ``exp(w)``, the segment's
end lands on the arc's end and the origin of ``seg{i}_s2`` on its centre of mass (eq. 5),
exactly and for every ``theta`` including 0, where nothing here is singular: ``B`` stays full
rank.

Velocities. A spherical joint's Pinocchio velocity is its local angular velocity; for
``R = exp(f(theta) w)``:

    omega = s1 w' + s2 (w . w') w - s3 (w x w'),
    s1 = sin(f theta)/theta,  s2 = (f' theta + f - sin(f theta)/theta)/theta^2,
    s3 = (1 - cos(f theta))/theta^2,

and ``b' = L c (w . w')`` with ``c = (b/L)'/theta``. The drift (``Jm' qd``) needs
``d_k = s_k'/theta`` and ``e = c'/theta``, the derivatives of the dynamics one order more
(``dd_k = d_k'/theta``, ``h = e'/theta``). All are even and analytic in theta; the compiled
kernels (:mod:`pcc_pin.model.kernels`, whose docstring has the formulas) evaluate them without
forming a difference of nearly equal numbers: Taylor series in ``theta^2`` below
``|theta| < 3`` (exact rational coefficients, ``scripts/derive_spherical_series.py``), closed
forms above. Relative accuracy against 60-digit arithmetic: better than 1e-13 over [0, 3.5]
(``tests/test_theta_xy.py``). As in the paper's chart, ``b`` degenerates at ``theta = 2 pi``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .base import Chart

#: Order of :func:`segment_functions`'s output: ``_a`` for the outer joints ``s1``, ``s3``
#: (``f1``), ``_m`` for the middle joint ``s2`` (``f2``); ``qv``, ``qs`` are the quaternion's
#: ``sin(alpha/2)/theta`` and ``cos(alpha/2)``; ``beta = b/L``, ``c = beta'/theta``,
#: ``e = c'/theta``, ``h = e'/theta``.
FUNCTION_NAMES = tuple(
    [f"{k}_{j}" for j in ("a", "m")
     for k in ("qv", "qs", "s1", "s2", "s3", "d1", "d2", "d3", "dd1", "dd2", "dd3")]
    + ["beta", "c", "e", "h"])

JOINT_SUFFIXES = ("s1", "p1", "s2", "p2", "s3")


def segment_functions(theta: float) -> tuple[float, ...]:
    """The per-segment scalars of :data:`FUNCTION_NAMES` at bending angle ``theta`` [rad].

    Even in theta; exact (series) at 0. ``qv, qs``: quaternion ``(qv w, qs)`` of the joint;
    ``s_k``: angular-velocity coefficients, ``d_k = s_k'/theta``, ``dd_k = d_k'/theta``;
    ``beta = b/L``, ``c = beta'/theta``, ``e = c'/theta``, ``h = e'/theta``.
    """
    from .. import kernels

    return tuple(kernels.e_shapes(kernels.THETA_XY, float(theta)).tolist())


class ThetaXYChart(Chart):
    """The curvature vector ``q_i = (theta_x, theta_y) = theta_i (cos phi_i, sin phi_i)``:
    one name per shape, no singularity below ``theta = pi`` (nothing to regularise)."""

    name = "theta_xy"
    constant_damping = True
    kernel_id = 1
    dofs_per_segment = 11
    joints_per_segment = 5
    coordinate_names = ("theta_x{i}", "theta_y{i}")

    def from_phi_theta_gains(self, kp: np.ndarray, kd: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """The phi gains on both components (``K_phi theta^2`` in ``(phi, theta)`` is a
        tangential stiffness ``K_phi`` in the curvature vector; the theta gains are not used)."""
        return np.repeat(np.asarray(kp, float)[0::2], 2), np.repeat(np.asarray(kd, float)[0::2], 2)

    def build_model(self, lengths: Sequence[float], masses: Sequence[float],
                    base: np.ndarray, payload: float = 0.0,
                    polar: Sequence[float] | None = None) -> pin.Model:
        """Spherical-prismatic-spherical-prismatic-spherical per segment (see module doc).

        Segment 1 hangs off the universe at ``base``; segment ``i`` off ``seg{i-1}_s3`` with
        identity placement. Frames: ``S0`` (base, on the universe), ``S{i}`` (identity on
        ``seg{i}_s3``) and one frame per joint. The mass is a point mass at the origin of
        ``seg{i}_s2``'s body, the payload one at the origin of the last ``s3`` (``S_n``);
        with ``polar`` (twist), ``seg{i}_s3`` is ``exp(f1 w) Rz(psi)`` and its body carries
        ``diag(0, 0, J_i)``. Gravity is left at Pinocchio's default (SoftArm sets it).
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
                if name == "s3" and polar is not None:
                    model.appendBodyToJoint(parent, pin.Inertia(
                        0.0, np.zeros(3), np.diag([0.0, 0.0, float(polar[i - 1])])), eye)
            model.addFrame(pin.Frame(f"S{i}", parent, model.getFrameId(f"seg{i}_s3"), eye,
                                     pin.FrameType.OP_FRAME))
        if payload:
            model.appendBodyToJoint(
                parent, pin.Inertia(float(payload), np.zeros(3), np.zeros((3, 3))), eye)
        return model

    def stiffness_blocks(self, k: list[float]) -> np.ndarray:
        """``K_i = k_i I`` [N m / rad]: elastic energy ``k (theta_x^2 + theta_y^2)/2``."""
        return np.array([[[ki, 0.0], [0.0, ki]] for ki in k])

    # D_i = beta_i I: the dissipation of beta diag(theta^2, 1) in (phi, theta),
    # beta (theta^2 phi'^2 + theta'^2) = beta |(theta_x', theta_y')|^2. A_i by virtual work:
    # the relative angular velocity in S_{i-1} is J_l(w) w' (left Jacobian of SO(3)),
    # w' = P q_i' with P = [[0, -1], [1, 0], [0, 0]], so A_i = ((J_l P)^T)[:, :2]
    #     = [[-g tx ty, a + g tx^2], [-a - g ty^2, g tx ty]],  a = sin(t)/t,
    # g = (t - sin t)/t^3, det A_i = sin(t)/t ([[0, 1], [-1, 0]] when straight); in
    # (phi, theta): A_phitheta = (d(tx, ty)/d(phi, theta))^T A_i (kernels.impedance).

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
