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
from .charts import get_chart

#: The kernels' id of ``theta_xy`` (where the control layer's maths runs).
THETA_XY = get_chart("theta_xy").kernel_id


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
        # the hot path's objects, bound once (the engine's model, Data, kernels)
        self._model, self._model0, self._data = e.model, e.model0, e.data
        self._k_control_inputs = e.kernels.k_control_inputs
        self._k_pullback_difference = e.kernels.k_pullback_difference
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
                    names: Sequence[str] = ("q", "dq", "q_des", "dq_des", "ddq_des")
                    ) -> tuple[np.ndarray, np.ndarray]:
        """``(C, ff)`` from a measured and a desired state in the chart of kernel id
        ``chart`` (contiguous float64 vectors, :meth:`vector`): ``C = [c | dc | c_d | dc_d |
        ddc_d]`` in ``theta_xy`` (``kernels.k_control_inputs``) and the feed-forward
        ``ff = B(c) cdd_d + C(c, cd) cd_d + G(c)`` [N m] by the two polarised RNEAs of
        :meth:`SoftArm.feedforward` (``kernels.k_pullback_difference``). Both are this
        workspace's buffers, rewritten by the next call."""
        C, W = self._C, self._W
        code = self._k_control_inputs(chart, q, dq, q_des, dq_des, ddq_des, W, self._W2, C)
        if code:  # the kernel's slots: 0 q/q_des, 1 the rates, 2 ddq_des
            self._e.check(code, (names[0], names[1], names[4]))
        xi, v, a = self._views
        _, v2, a2 = self._views2
        f = pin.rnea(self._model, self._data, xi, v, a)
        f2 = pin.rnea(self._model0, self._data, xi, v2, a2)
        self._e.touch()
        self._k_pullback_difference(q if chart == THETA_XY else C[: q.size], f, f2, W,
                                    self._ff)
        return C, self._ff

    def tip_terms(self, c: np.ndarray, dc: np.ndarray, names: Sequence[str] = ("c", "dc")
                  ) -> tuple[np.ndarray, np.ndarray]:
        """``(J, dJ/dt dc)`` of the tip at ``(c, dc)`` (theta_xy; contiguous float64
        vectors): the linear Jacobian flat (3 nq, row-major) [m] and the classical bias
        acceleration [m/s^2], from ``forwardKinematics`` with rates and
        ``computeJointJacobians`` (``kernels.e_tip``). Fresh arrays."""
        e = self._e
        code = e.k_inputs(e.chart_id, c, dc, self._zero, self._W)
        if code:
            e.check(code, names)
        xi, v, a = self._views
        e.touch()
        pin.forwardKinematics(e.model, e.data, xi, v, a)
        pin.computeJointJacobians(e.model, e.data)  # from the placements just computed
        bias = pin.getFrameClassicalAcceleration(e.model, e.data, e.tip_frame,
                                                 pin.LOCAL_WORLD_ALIGNED).linear
        pj = np.empty(3 + 3 * e.m)
        e.kernels.e_tip(e.chart_id, c, e.J1, self._W, pj)
        return pj[3:], bias
