"""The model's side of the control layer's per-tick maths: eq. (17) around the feed-forward's
two RNEAs and the CLIK step (21) around the tip's Jacobian and bias acceleration.

A :class:`ControlWorkspace` works on one arm in ``theta_xy`` (where the controller and the
IK run, whatever the arm's coordinates) in work arrays that every workspace of the arm's
engine shares (each call writes them before it reads them, as it does the engine's ``Data``:
so the controllers and IKs of many arms of one model, a vector environment's, keep none of
their own in the caches), runs the Pinocchio passes on the
arm's ``Data`` itself, noting each pass (the arm's :class:`ArmState` objects stay valid), and
hands them, with the control layer's gains and targets, to the compiled step
(:mod:`pcc_pin.model.kernels.control`) in the same call: the control layer never touches the
arm's engine, its ``Data`` or its stamps, and a tick costs one compiled call per stage.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import DivergenceError
from ..validation import as_vector
from .arm import SoftArm
from .charts import get_chart

#: The kernels' id of ``theta_xy`` (where the control layer's maths runs).
THETA_XY = get_chart("theta_xy").kernel_id

# the Pinocchio calls of a tick, bound once (each global and attribute lookup is ~20 ns of a
# few-us stage)
_rnea, _forward_kinematics, _joint_jacobians = (pin.rnea, pin.forwardKinematics,
                                                pin.computeJointJacobians)
_classical_acceleration, _LWA = pin.getFrameClassicalAcceleration, pin.LOCAL_WORLD_ALIGNED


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
        m = e.m
        if e.control_work is None:
            W, W2 = e.new_work(), e.new_work()
            e.control_work = (W, W2, e.views(W), e.views(W2), np.empty(5 * m), np.zeros(m))
        self._W, self._W2, self._views, self._views2, self._C, self._zero = e.control_work
        # the hot path's objects, bound once (the engine's model, Data, kernels)
        self._model, self._model0, self._data = e.model, e.model0, e.data
        self._k_inputs = e.kernels.k_inputs
        self._k_control_inputs = e.kernels.k_control_inputs
        self._e_control, self._e_clik = e.kernels.e_control, e.kernels.e_clik
        self._e_modal = e.kernels.e_modal_control
        self._m, self._J1, self._tip_frame = m, e.J1, e.tip_frame

    def vector(self, x: object, name: str) -> np.ndarray:
        """``x`` as the kernels take it: a contiguous float64 ``(nq,)`` array (converted and
        checked if it is not one already; :meth:`Engine.vector`)."""
        return self._e.vector(x, name)

    def check(self, code: int, names: Sequence[str], values: Sequence[object] = ()) -> None:
        """Raise the PccPinError of a kernel's status ``code`` naming ``names[slot]``
        (nothing if 0; ``values`` the slots' arguments;
        :func:`~pcc_pin.model.engine.status_error`)."""
        self._e.check(code, names, values)

    def _state_error(self, code: int, state: Sequence[object], names: Sequence[str],
                     slots: Sequence[int]) -> None:
        """Raise the PccPinError of status ``code`` of a kernel whose slots hold several
        arguments (``slots[k]`` that of ``state[k]``, checked in this order): that of the
        first of the slot's arguments that :func:`~pcc_pin.validation.as_vector` rejects,
        else the status' own."""
        e = self._e
        slot, kind = divmod(code, 4)
        for x, name, s in zip(state, names, slots):
            if s == slot and kind != e.kernels.LENGTH:
                as_vector(x, e.m, name, e.layout)
        self.check(code, [names[slots.index(slot)]] * (slot + 1))

    def torque(self, chart: int, state: Sequence[np.ndarray], law: np.ndarray,
               names: Sequence[str], modal: tuple | None = None) -> np.ndarray:
        """Eq. (17)'s ``tau_a`` (nq,) from ``state = (q, dq, q_des, dq_des, ddq_des)`` in the
        chart of kernel id ``chart`` (contiguous float64 vectors, :meth:`vector`; ``names``
        theirs, for the errors) and the law packed once by :func:`law_constants`
        (``PccController``'s): the curvature vectors and the RNEA inputs
        (``kernels.k_control_inputs``), the two polarised RNEAs of
        :meth:`SoftArm.feedforward`, then the pullback, the PD and ``A(c)^-1``
        (``kernels.e_control``). With ``modal = (idx, P, I)`` (the modal law's coordinates,
        parameters and the integral's state, ``kernels.e_modal_control``), also the joint
        Jacobians at the same ``xi`` (the mass matrix) and the law and the integral's tick in
        the same compiled call.

        Raises:
            DivergenceError: the mass matrix at ``c`` is not numerically positive definite.
        """
        C, W = self._C, self._W
        code = self._k_control_inputs(chart, *state, W, self._W2, C)
        if code:  # the kernel's slots: 0 q/q_des, 1 the rates, 2 ddq_des
            self._state_error(code, state, names, (0, 1, 0, 1, 2))
        xi, v, a = self._views
        _, v2, a2 = self._views2
        f = _rnea(self._model, self._data, xi, v, a)
        f2 = _rnea(self._model0, self._data, xi, v2, a2)
        out = np.empty(self._m)
        if modal is None:
            self._e.touch()
            self._e_control(law, C, f, f2, W, out)
            return out
        _joint_jacobians(self._model, self._data, xi)
        self._e.touch()
        if self._e_modal(law, C, f, f2, W, self._J1, *modal, out):
            raise DivergenceError("the mass matrix B(c) is not numerically positive "
                                  f"definite at c = {C[: self._m]}")
        return out

    def clik(self, K: np.ndarray, dt: float, c: np.ndarray, dc: np.ndarray,
             p_d: np.ndarray, dp_d: np.ndarray, ddp_d: np.ndarray, tip: np.ndarray,
             vel: np.ndarray, prev: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """One CLIK step of ``dt`` [s] (``TipIK``'s) from the desired ``(c, dc)`` (theta_xy),
        the targets ``p_d, dp_d, ddp_d``, the measured ``tip`` and its velocity ``vel``
        (3-vectors; ``vel`` empty: none) and the IK's constants packed once by
        :func:`clik_constants` (``prev`` the names to stay near): ``forwardKinematics`` with
        rates, ``computeJointJacobians`` and the tip's classical bias acceleration at
        ``(c, dc)``, then the compiled step (``kernels.e_clik``). Returns its buffer ``[c |
        dc | ddc | q | dq | ddq | q | dq]`` (fresh); ``names`` for the errors (slots 0 ``c``,
        1 ``dc``, 3-7 the targets)."""
        W = self._W
        code = self._k_inputs(THETA_XY, c, dc, self._zero, W)
        if code:
            self.check(code, names, (c, dc))
        xi, v, a = self._views
        model, data = self._model, self._data
        _forward_kinematics(model, data, xi, v, a)
        _joint_jacobians(model, data)  # from the placements just computed
        self._e.touch()
        bias = _classical_acceleration(model, data, self._tip_frame, _LWA).linear
        out = np.empty(8 * self._m)
        code = self._e_clik(K, dt, c, dc, p_d, dp_d, ddp_d, tip, vel, self._J1, W, bias, prev,
                            out)
        if code:
            self.check(code, names, (c, dc, None, p_d, dp_d, ddp_d, tip, vel))
        return out


#: The scalars ahead of the vectors in the packed constants of ``kernels.e_control`` (the law)
#: and ``kernels.e_clik`` (the IK): ``kernels.control.LAW_HEAD``, ``CLIK_HEAD``.
LAW_HEAD, CLIK_HEAD = 3, 10


def law_constants(gains: int, d: int, eps: float, kp: np.ndarray, kd: np.ndarray,
                  k: np.ndarray, K: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Eq. (17)'s law packed for ``kernels.e_control`` (one argument, not eight: each array
    argument of a compiled call costs ~0.1 us): ``[gains, d, eps | kp | kd | k | K | D]``,
    the gains' chart (a kernel id), the coordinates per segment, the regularisation of
    ``A^-1``, the gains (nq,), the segments' stiffnesses (n,) and the theta_xy ``K``, ``D``
    (nq, nq) flattened."""
    return np.concatenate([(float(gains), float(d), float(eps)), kp, kd, k, np.ravel(K),
                           np.ravel(D)])


def law_views(L: np.ndarray, nq: int, n: int) -> tuple[np.ndarray, ...]:
    """``(kp, kd, k, K, D)``: views of a packed law :func:`law_constants` (``K``, ``D`` flat)."""
    o = LAW_HEAD
    kp, kd, k = L[o: o + nq], L[o + nq: o + 2 * nq], L[o + 2 * nq: o + 2 * nq + n]
    o += 2 * nq + n
    return kp, kd, k, L[o: o + nq * nq], L[o + nq * nq: o + 2 * nq * nq]


def clik_constants(chart: int, d: int, gains: Sequence[float], theta_max: float,
                   eps: float, straight: float, c_rest: np.ndarray, scale: np.ndarray,
                   elongation: np.ndarray) -> np.ndarray:
    """The CLIK step's constants packed for ``kernels.e_clik``: ``[kp, kd, lambda^2, k_null,
    k_rest (gains), theta_max, eps, straight, chart, d | c_rest | S | elong]``."""
    return np.concatenate([tuple(map(float, gains)),
                           (float(theta_max), float(eps), float(straight), float(chart),
                            float(d)), c_rest, scale, elongation])
