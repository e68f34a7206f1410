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
from ..model.workspace import ControlWorkspace, law_constants, law_views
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
    only, 2n), which designs and checks the loop and whose attributes (``kp``, ``kd``,
    ``margin``, ``law``, ``figures()``, ...) this controller shows. ``material_twist``
    (default True): the bend rate taken as :func:`material_bend_rate` (for arms whose twist
    carries the curvature with the material, as real ones and ``DiscretizedArm``; False: the
    bend rate as measured, which is the model's own kinematics, a PCC plant that twists).

    Each tick is one compiled step of (17) on the twisting arm's robot (``ControlWorkspace``,
    the same kernels as ``PccController``'s): the feed-forward's two polarised RNEAs at the
    measured twist, the bending gains with psi's set to 0, the modal law on the pairs (its
    mass matrix the twisting arm's pair block) and the integral action, ``A(c)^-1`` per pair;
    the psi entries of the result are zeroed (no actuator).

    The integral action is off unless asked for (``integral=True``): its default, "on where
    the sampled loop with it is stable", is checked on the bending loop, which has no twist,
    and on a twisting arm it integrates the bending error that the IK's tip feedback already
    integrates through the tip (the two disagree where the twist turns the measured bend).
    Measured (``scripts/twist_loop.py``, ``DiscretizedArm``, the lemniscate for 60 s): with it
    1.02 mm RMS at ``twist_stiffness`` 30 and a divergence at 20 (11.9 s); without it 0.51 mm
    and 2.2 mm, bounded. At a posture the linearised loop has the same unstable IK mode with
    or without it (``scripts/twist_linearise.py``): what it changes is the posture the loop
    reaches.

    Raises:
        InputError: ``arm`` does not twist, or is extensible too (not handled here yet).
    """

    def __init__(self, arm: SoftArm, material_twist: bool = True, **kwargs: Any) -> None:
        if not arm.twist or arm.extensible:
            raise InputError("TwistController needs an arm with twist=True and without "
                             "extensible=True (use PccController for the others)")
        self.arm = arm
        self.material_twist = bool(material_twist)
        integral = kwargs.pop("integral", False)  # class docstring
        # the bending controller's law and gains, without an integral action of its own (the
        # twisting layout's is built below, from the same rule)
        inner = PccController(arm.replace(twist=False), integral=False, **kwargs)
        self.inner = inner
        lay = arm.layout
        self._ws = ControlWorkspace(arm)  # the twisting arm's theta_xy robot
        xy = self._ws.arm
        self._chart = xy.chart.kernel_id
        # the pairs' gains in the twisting layout, psi's 0 (passive), packed for the kernels
        self._law = law_constants(
            inner._gains, lay.per_segment, inner.eps, lay.join(inner.kp), lay.join(inner.kd),
            arm.stiffnesses, xy.stiffness_matrix(), xy.damping_matrix(np.zeros(arm.nq)))
        #: the integral action on the twisting layout (the bending controller's rule)
        self.integral = inner._integral_action(integral, kwargs.get("integral_time"), arm.nq)
        self._modal = inner._modal_step(self.integral, lay.bend_index, arm.nq)
        self._kp, self._kd = law_views(self._law, arm.nq, arm.n_segments)[:2]

    # the gains: the bending pairs' of the packed law the compiled step takes; set: written
    # there and in the bending controller (its loop model, margin and law's figures stay
    # those of construction, as PccController's)
    kp = property(lambda self: self._kp[self.arm.layout.bend_index],
                  lambda self, v: self._set("kp", v),
                  doc="The bending pairs' gains K_P (2n,) [N m/rad] (psi's are 0).")
    kd = property(lambda self: self._kd[self.arm.layout.bend_index],
                  lambda self, v: self._set("kd", v),
                  doc="The bending pairs' gains K_D (2n,) [N m s/rad].")

    def _set(self, name: str, value: object) -> None:
        setattr(self.inner, name, value)  # checked there
        (self._kp if name == "kp" else self._kd)[:] = self.arm.layout.join(
            getattr(self.inner, name))

    def __getattr__(self, name: str) -> Any:
        if name == "inner":  # not built yet
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self) -> None:
        """A new run (the integral action starts from 0)."""
        if self.integral is not None:
            self.integral.reset()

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
        desired ones (their psi entries are replaced by the measured ``psi, psi'`` and
        ``psi_d'' = 0``); psi's entries are 0."""
        lay = self.arm.layout
        ws = self._ws
        c = ws.vector(c, "c")
        dc = material_bend_rate(lay, c, dc) if self.material_twist else ws.vector(dc, "dc")
        cd, dcd, ddcd = (np.array(ws.vector(x, k)) for x, k in
                         ((c_des, "c_des"), (dc_des, "dc_des"), (ddc_des, "ddc_des")))
        s = lay.twist_index
        cd[s], dcd[s], ddcd[s] = c[s], dc[s], 0.0
        tau = ws.torque(self._chart, (c, dc, cd, dcd, ddcd), self._law,
                        ("c", "dc", "c_des", "dc_des", "ddc_des"), self._modal)
        tau[s] = 0.0
        return tau



# ------------------------------------------------------------------------- the twist's load
def twist_statics(arm: SoftArm, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The torsional equilibrium of the twisting theta_xy ``arm`` at ``c`` (nq, with psi)
    under the moments that hold its bends: ``(F, S)``, ``F`` (n,) [N m] the twist rows'
    residual and ``S = dF/dc`` (n, nq) [N m/rad], closed form::

        A_bb tau = G_b + K_bb c_b                      (the hold: the pairs' static rows)
        F = K_ss psi + G_s - A_sb tau                  (psi's rows; 0 where the twist rests)
        S = (K + dG/dc - d(A tau)/dc)_s - A_sb A_bb^-1 ((dG/dc - d(A tau)/dc)_b + [K_bb 0])

    (``b`` the pairs, ``s`` the twists; the second line of ``S`` is ``tau``'s own derivative
    by the implicit function theorem on the hold; ``dG/dc`` is the inverse dynamics' at rest,
    ``d(A tau)/dc`` at fixed ``tau``: :meth:`~pcc_pin.model.arm.SoftArm.actuation_derivative`).
    So a bend command ``dc_b`` held long enough moves the twist's equilibrium by
    ``dpsi_eq = -S_ss^-1 S_sb dc_b``, and ``F - K_ss psi`` is minus the moment that twists the
    segments (its component along their bend directions)."""
    lay = arm.layout
    b, s = lay.bend_index, lay.twist_index
    A, K, G = arm.actuation_matrix(c), arm.stiffness_matrix(), arm.gravity(c)
    Abb = A[np.ix_(b, b)]
    tau = lay.join(np.linalg.solve(Abb, G[b] + K[np.ix_(b, b)] @ c[b]))
    zero = np.zeros(arm.nq)
    dS = np.array(arm.inverse_dynamics_derivatives(c, zero, zero)[0])
    dS -= arm.actuation_derivative(c, tau)
    hold = dS[b]
    hold[:, b] += K[np.ix_(b, b)]
    S = (K + dS)[s] - A[np.ix_(s, b)] @ np.linalg.solve(Abb, hold)
    F = K[np.ix_(s, s)] @ c[s] + G[s] - A[s] @ tau
    return F, S
