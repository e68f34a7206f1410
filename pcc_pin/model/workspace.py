"""What the control layer's per-tick maths needs from the model, as values: the feed-forward
of eq. (17) and the tip's Jacobian and bias acceleration for the CLIK step (21).

A :class:`ControlWorkspace` holds work arrays of its own on one arm in ``theta_xy`` (where the
controller and the IK run, whatever the arm's coordinates) and runs the Pinocchio passes on
the arm's ``Data`` itself, noting each pass (the arm's :class:`ArmState` objects stay valid):
the control layer never touches the arm's engine, its ``Data`` or its stamps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .arm import SoftArm


class ControlWorkspace:
    """Per-tick model terms of ``arm`` in ``theta_xy`` (module docstring).

    Args:
        arm: the model, in any coordinates (its ``theta_xy`` twin is used).

    Attributes:
        arm: the ``theta_xy`` arm.
    """

    def __init__(self, arm: SoftArm) -> None:
        self.arm = arm.with_coordinates("theta_xy")
        e = self.arm._engine
        self._e = e
        self._W, self._W2 = e.new_work(), e.new_work()
        self._views, self._views2 = e.views(self._W), e.views(self._W2)
        m = e.m
        self._C = np.empty(5 * m)
        self._ff = np.empty(m)
        self._zero = np.zeros(m)

    def vector(self, x: object, name: str) -> np.ndarray:
        """``x`` as the kernels take it: a contiguous float64 ``(nq,)`` array (converted and
        checked if it is not one already; :meth:`Engine.vector`)."""
        return self._e.vector(x, name)

    def check(self, code: int, names: Sequence[str]) -> None:
        """Raise the PccPinError of a kernel's status ``code`` naming ``names[slot]``
        (nothing if 0; :func:`~pcc_pin.model.engine.status_error`)."""
        self._e.check(code, names)

    def feedforward(self, chart: int, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray,
                    dq_des: np.ndarray, ddq_des: np.ndarray,
                    names: Sequence[str] = ("q", "dq", "ddq_des")
                    ) -> tuple[np.ndarray, np.ndarray]:
        """``(C, ff)`` from a measured and a desired state in the chart of kernel id
        ``chart`` (contiguous float64 vectors, :meth:`vector`): ``C = [c | dc | c_d | dc_d |
        ddc_d]`` in ``theta_xy`` (``kernels.k_control_inputs``) and the feed-forward
        ``ff = B(c) cdd_d + C(c, cd) cd_d + G(c)`` [N m] by the two polarised RNEAs of
        :meth:`SoftArm.feedforward` (``kernels.k_pullback_difference``). Both are this
        workspace's buffers, rewritten by the next call."""
        e, C = self._e, self._C
        e.check(e.kernels.k_control_inputs(chart, q, dq, q_des, dq_des, ddq_des, self._W,
                                           self._W2, C), names)
        xi, v, a = self._views
        _, v2, a2 = self._views2
        f = e.pin_rnea(e.model, e.data, xi, v, a)
        f2 = e.pin_rnea(e.model0, e.data, xi, v2, a2)
        e.touch()
        e.kernels.k_pullback_difference(C[: e.m], f, f2, self._W, self._ff)
        return C, self._ff

    def tip_terms(self, c: np.ndarray, dc: np.ndarray, names: Sequence[str] = ("c", "dc")
                  ) -> tuple[np.ndarray, np.ndarray]:
        """``(J, dJ/dt dc)`` of the tip at ``(c, dc)`` (theta_xy; contiguous float64
        vectors): the linear Jacobian flat (3 nq, row-major) [m] and the classical bias
        acceleration [m/s^2], from ``forwardKinematics`` with rates and
        ``computeJointJacobians`` (``kernels.e_tip``). Fresh arrays."""
        e = self._e
        e.check(e.kernels.k_inputs(e.chart_id, c, dc, self._zero, self._W), names)
        xi, v, a = self._views
        e.touch()
        pin.forwardKinematics(e.model, e.data, xi, v, a)
        pin.computeJointJacobians(e.model, e.data)  # from the placements just computed
        bias = pin.getFrameClassicalAcceleration(e.model, e.data, e.tip_frame,
                                                 pin.LOCAL_WORLD_ALIGNED).linear
        pj = np.empty(3 + 3 * e.m)
        e.kernels.e_tip(e.chart_id, c, e.J1, self._W, pj)
        return pj[3:], bias
