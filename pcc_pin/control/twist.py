"""Eq. (17) for a twisting arm (``SoftArm(..., twist=True)``): psi passive, the moments
computed in the twisted frames.

The chambers apply bending moments only (``A``'s psi column is zero), so the twist is left to
its own passive dynamics (``kt``, ``bt``) and only the bending pairs are controlled. What the
twist changes for them: the segment moments act in ``S_{i-1}``, which turns with the twists
upstream, and gravity and inertia are those of the twisted arm. So the command is the bending
arm's (17), with its gains, modal law, integral action and stability check
(:class:`~pcc_pin.control.controller.PccController` on ``arm.replace(twist=False)``: the
loop about ``psi = 0``), its feed-forward replaced by the twisting arm's at the measured
twist:

    tau_a = tau_bend + A(c)^-1 (FF_twist - FF_bend),
    FF = B qdd_d + C(q, qd) qd_d + G       (pair rows; psi_d = psi, psi_d' = psi', psi_d'' = 0)

(``A``'s pair block does not depend on psi; the ``K c_d + D cd_d`` and PD terms are the same
in both). Not commanding ``psi''`` is a choice: eliminating it with the twist's own row (the
collocated inverse dynamics of an underactuated arm, ``M = B_ps B_ss^-1``) feeds the
measured ``bt psi'`` back within a period, and the twist's overdamped fast mode (``bt / J``,
~1e4 /s) made that loop diverge in 0.6 s even on the exact model. ``tau_a``'s psi entries
are zero. The IK (:class:`~pcc_pin.control.ik.TipIK` on the twisting arm) does not move psi
and takes it from the estimate each period (:meth:`~pcc_pin.control.ik.TipIK.follow_twist`),
so its tip Jacobian is the twisted arm's.

The bend rate the command uses is the material one (:func:`material_bend_rate`). A real
segment's twist is spread along it and carries its curvature with the material: bent by
``kappa`` (in the material frame) and twisted uniformly by ``psi``, its measured bend (the
swing of ``T^i_{i-1}``, in ``S_{i-1}``) points along the material frame at mid-arc,
``theta ~ Rz(psi / 2) kappa``, so

    theta' = Rz(psi / 2) kappa' + (psi' / 2) P theta,     P = [[0, -1], [1, 0]]

(``DiscretizedArm``, twisted at fixed bending joints by 11.5 deg: the bend direction turns
by 4.9 to 6.1 deg at bends of 0.5 to 1.5 rad). The second term is the twist's own motion,
not a bending one: read as a bend-direction rate, the bending damping term answers it with a
moment along the bend direction, which is the direction that twists the segment (``A``'s psi
row ``(R_i e_z)_xy``), closing a loop through the bending gains around the soft twist (it
diverged after 3-7 s on the lemniscate with ``twist_stiffness`` <= 20). So the command takes
``theta' - (psi' / 2) P theta`` (``material_twist``, the default). The bend itself is left as
measured: at rest (under held moments the bending springs bring the curvature back to
``S_{i-1}``'s axes) the model's ``S_{i-1} T_arc Rz(psi)`` and the measured shapes agree. On the
lemniscate this delays the divergence (``twist_stiffness`` 20: 6.8 -> 11.9 s, 10: 5.2 -> 6.8 s,
5: 3.4 -> 5.8 s) but does not remove it (docs/model.md, "Twisting segments").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError
from ..model.arm import SoftArm
from ..model.layout import Layout
from .controller import PccController


def material_bend_rate(layout: Layout, c: np.ndarray, dc: np.ndarray) -> np.ndarray:
    """``dc`` (theta_xy, nq) with each segment's bend rate less the twist's share
    ``(psi' / 2) P theta`` (module docstring; ``P theta = (-theta_y, theta_x)``) [rad/s];
    psi's own rate unchanged. A new array."""
    out = np.array(dc, dtype=float)
    bend = layout.bend_index.reshape(-1, 2)
    half = 0.5 * out[layout.twist_index]
    out[bend[:, 0]] += half * c[bend[:, 1]]
    out[bend[:, 1]] -= half * c[bend[:, 0]]
    return out


class TwistController:
    """(17) for the twisting ``arm`` (module docstring); keyword arguments go to the bending
    arm's :class:`~pcc_pin.control.controller.PccController` (gains ``kp, kd`` for the pairs
    only, 2n), whose attributes (``kp``, ``kd``, ``margin``, ``law``, ``figures()``, ...) this
    controller shows. ``material_twist`` (default True): the bend rate taken as
    :func:`material_bend_rate` (for arms whose twist carries the curvature with the material,
    as real ones and ``DiscretizedArm``; False: the bend rate as measured, which is the
    model's own kinematics, a PCC plant that twists).

    Raises:
        InputError: ``arm`` does not twist, or is extensible too (not handled here yet).
    """

    def __init__(self, arm: SoftArm, material_twist: bool = True, **kwargs: Any) -> None:
        if not arm.twist or arm.extensible:
            raise InputError("TwistController needs an arm with twist=True and without "
                             "extensible=True (use PccController for the others)")
        self.arm = arm
        self.material_twist = bool(material_twist)
        bend = arm.replace(twist=False)
        self.inner = PccController(bend, **kwargs)
        self._twisted = arm.with_coordinates("theta_xy")
        self._bend = bend.with_coordinates("theta_xy")

    def __getattr__(self, name: str) -> Any:
        if name == "inner":  # not built yet
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self) -> None:
        """A new run (the bending controller's integral action starts from 0)."""
        self.inner.reset()

    def torque(self, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray, dq_des: np.ndarray,
               ddq_des: np.ndarray) -> np.ndarray:
        """``tau_a`` (nq,) from the measured and desired state in the arm's coordinates (the
        desired psi entries are not used)."""
        chart = self.arm.chart
        return self.torque_curvature(*chart.to_curvature(q, dq),
                                     *chart.to_curvature(q_des, dq_des, ddq_des))

    def torque_curvature(self, c: np.ndarray, dc: np.ndarray, c_des: np.ndarray,
                         dc_des: np.ndarray, ddc_des: np.ndarray) -> np.ndarray:
        """``tau_a`` (nq,) [N m] from the measured theta_xy coordinates ``c, dc`` (with psi;
        the bend rate taken as :func:`material_bend_rate` with ``material_twist``) and the
        desired ones (their psi entries are not used); psi's entries are 0."""
        lay = self.arm.layout
        b = lay.bending
        if self.material_twist:
            dc = material_bend_rate(lay, c, dc)
        cb, dcb, cdb, dcdb, ddcb = b(c, "c"), b(dc, "dc"), b(c_des, "c_des"), \
            b(dc_des, "dc_des"), b(ddc_des, "ddc_des")
        tau = self.inner.torque_curvature(cb, dcb, cdb, dcdb, ddcb)
        ff = b(self._twisted.feedforward(c, dc, lay.join(dcdb, twist=lay.twists(dc)),
                                         lay.join(ddcb)))
        ff -= self._bend.feedforward(cb, dcb, dcdb, ddcb)
        tau += self._bend.evaluate(cb).solve_actuation(ff, self.inner.eps)
        return lay.join(tau)
