"""The kernels' front end: work arrays, views of Pinocchio's ``Data``, argument checks.

One :class:`Engine` per :class:`~pcc_pin.model.arm.SoftArm`. It owns the Pinocchio
``Data`` of the augmented robot (created with ``pin.Data(model)``, which does not copy; see
:func:`data_bytes`), flat views of the ``Data`` members the kernels read (``J``, ``tau``,
``M``, ``dtau_dq``, ``dtau_dv``, ``C``: Pinocchio writes them in place, so views made once stay
valid), a template of the work array ``W`` (:mod:`pcc_pin.model.kernels`) and a scratch one
for the arm's one-shot methods. Arguments go to the kernels as they are given: numba's
dispatcher matches their types in C, and converts those that do not match
(:mod:`~pcc_pin.model.boundary`: no Python-level check on the hot path); the kernels check
sizes and finiteness and return a status, which :func:`status_error` turns into the
:class:`~pcc_pin.errors.PccPinError` subclass naming the argument, before any work. Results
are fresh arrays, never views of ``Data``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import NonFiniteError, ParameterError, PccPinError, ShapeError
from ..validation import as_vector, float_vector

#: Fraction of the memory available when an arm is built that its Pinocchio ``Data`` may
#: take: the constructor allocates and zeroes all of it at once, and the process needs room
#: for the rest (a second arm, the plant's, the IK's); half leaves that room.
MEMORY_FRACTION = 0.5


def data_bytes(nv: int, njoints: int) -> int:
    """Estimated resident size of ``pin.Data(model)`` (Pinocchio 4.1) [bytes].

    Four ``nv^3`` tensors (``d2tau_dqdq``, ``d2tau_dvdv``, ``d2tau_dqdv``, ``d2tau_dadq`` of
    the second-order RNEA derivatives, allocated and zeroed in the constructor whether used
    or not) dominate: ``32 nv^3``. The ``O(nv^2)`` members (``M``, ``Minv``, ``C``, ``U``,
    ``dtau_dq``, ``dtau_dv``, ``ddq_dq``, ``ddq_dv``, ``ddq_dtau``, ``kinematic_hessians``
    (6 nv^2), ``Fcrb``, ``jointTorqueRegressor``, ...) add ``8 (17 nv^2 + 16 nv njoints)``;
    2 MiB covers the rest. Measured (``scripts/bench_memory.py``): within 1 % from nv = 160.
    ``model.createData()`` peaks at twice this (it builds a Data and copies it).
    """
    return 32 * nv ** 3 + 8 * (17 * nv * nv + 16 * nv * njoints) + 2 * 2 ** 20


def available_memory() -> int:
    """``MemAvailable`` of ``/proc/meminfo`` [bytes], else the physical memory."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):  # pragma: no cover - not POSIX
        return 2 ** 62


def status_error(code: int, names: Sequence[str], m: int, d: int = 2,
                 values: Sequence[object] = ()) -> Exception:
    """The PccPinError of a kernel's status ``code`` (``4 slot + kind``, see
    :mod:`pcc_pin.model.kernels`) with ``names[slot]`` the argument's name, ``m`` its
    expected size (3 for the slots of 3-vectors, ``names`` of ``"3:..."``). With
    ``values[slot]``, the value passed, a size or finiteness error is
    :func:`~pcc_pin.validation.as_vector`'s (which says the shape or the entries given)."""
    from .kernels import LENGTH, SIZE

    slot, kind = divmod(int(code), 4)
    name = names[slot]
    size = m
    if name.startswith("3:"):
        name, size = name[2:], 3
    layout = f"{d} coordinates per segment" if d != 2 and size == m else ""
    if kind != LENGTH and slot < len(values):
        try:
            as_vector(values[slot], size, name, layout)
        except PccPinError as exc:
            return exc
    if kind == SIZE:
        return ShapeError(f"{name} must have shape ({size},)" + (f" ({layout})" if layout
                                                                  else ""))
    if kind == LENGTH:
        return ParameterError(f"{name}'s elongations delta_L_i [m] must keep every "
                              "segment's length L_i + delta_L_i > 0")
    return NonFiniteError(f"{name} must be finite")


def _flat(a: np.ndarray) -> np.ndarray:
    """A C-contiguous flat view of ``a`` or of ``a.T`` (Pinocchio's matrices are row- or
    column-major); raises if neither is a view (it would silently go stale)."""
    for b in (a, a.T):
        if b.flags.c_contiguous:
            flat = b.reshape(-1)
            if np.shares_memory(flat, a):
                return flat
    raise RuntimeError("a Pinocchio Data member is not viewable as a flat array")


class Engine:
    """The compiled reduced dynamics of one arm (see the module docstring).

    Args:
        chart_id: the kernels' chart number (``Chart.kernel_id``).
        model: the augmented robot (point masses only: checked).
        per_segment: coordinates per segment (2, or 3 with ``delta_L``).
        lengths, masses, gravity: the arm's parameters (SI units).
        impedance: ``(n, 4)``: ``k_i, beta_i, ka_i, ba_i`` (bending and axial stiffness and
            damping; the axial pair unused without ``delta_L``), or ``(n, 6)`` with the
            torsional ``kt_i, bt_i`` after them.
        floor: per-coordinate inertia floor added to ``B`` in the forward dynamics (m,).
        payload: the tip payload [kg], a point mass at ``S_n``'s origin (in ``model`` too).
        tip_frame: id of the tip frame ``S_n``.
        polar: twisting segments' polar inertias ``J_i`` [kg m^2] (n,), on the last joint of
            each segment in ``model`` (checked); None: no twist. ``psi`` is then the last of
            ``per_segment`` coordinates.
    """

    def __init__(self, chart_id: int, model: pin.Model, per_segment: int, lengths: np.ndarray,
                 masses: np.ndarray, gravity: np.ndarray, impedance: np.ndarray,
                 floor: np.ndarray, payload: float, tip_frame: int,
                 polar: np.ndarray | None = None) -> None:
        from . import kernels as K
        from .backbone import load_compiled

        load_compiled()

        self.kernels = K
        self.chart_id = int(chart_id)
        n = lengths.size
        self.n, self.d, self.m = n, int(per_segment), int(per_segment) * n
        self.model = model
        self.payload = float(payload)
        self.polar = None if polar is None else np.asarray(polar, dtype=float)
        self._check_point_masses()
        self.data = pin.Data(model)
        self.model0 = model.copy()  # zero gravity: the feed-forward's second RNEA
        self.model0.gravity.linear = np.zeros(3)
        self.tip_frame = tip_frame
        o_s, o_x, o_v, o_a, o_l, size = K.offsets(self.chart_id, n)
        self.slices = (slice(o_x, o_v), slice(o_v, o_a), slice(o_a, o_l))
        W = np.zeros(size)
        W[:n], W[n: 2 * n], W[2 * n: 2 * n + 3] = lengths, masses, gravity
        W[o_l: o_l + n], W[-3], W[-2], W[-1] = lengths, self.payload, self.d, n
        #: where psi sits in a segment (-1: no twist), as the kernels take it
        self.twist_slot = twist = -1 if self.polar is None else self.d - 1
        W[-4] = twist
        if self.polar is not None:
            W[o_l + n: o_l + 2 * n] = self.polar
        self.template = W
        imp = np.zeros((n, 6))
        imp[:, : np.shape(impedance)[1]] = impedance
        self.P = np.concatenate([imp.reshape(n * 6), floor, [twist, n]])
        self.zero = np.zeros(self.m)
        self.shape = (self.m,)
        #: what the entries are, for the errors of vectors of the wrong shape
        self.layout = f"{self.d} coordinates per segment" if self.d != 2 else ""
        self.none = np.zeros(0)  # "no wrench derivative" for the kernels
        d = self.data
        self.J1, self.tau = _flat(d.J), d.tau
        self.MT1, self.Rq1, self.Rv1, self.C1 = _flat(d.M), _flat(d.dtau_dq), _flat(d.dtau_dv), \
            _flat(d.C)
        # the hot path's callables, bound once
        self.k_inputs, self.k_pullback, self.e_forward = K.k_inputs, K.k_pullback, K.e_forward
        self.pin_rnea = pin.rnea
        #: Counts the Pinocchio passes on :attr:`data`: a state whose ``computeJointJacobians``
        #: carries the current stamp may still read ``data.J`` and the joint placements.
        self.stamp = 0
        self.W = self.new_work()
        self.xi, self.v, self.a = self.views(self.W)
        #: The one-shot steps' ``PlantStepper`` (``ArmState.step``), made at the first.
        self.stepper = None
        #: The work array its ``PlantStepper``s share (``kernels.plant_work``), made at the
        #: first, and their stages bound to it, one per method (``stepper._bind``).
        self.plant_work = None
        self.plant_stages = {}
        #: The work arrays its ``ControlWorkspace``s share, made at the first.
        self.control_work = None
        self.W2 = self.new_work()
        _, self.v2, self.a2 = self.views(self.W2)

    def _check_point_masses(self) -> None:
        """The point-mass mass matrix is exact only for point masses at the origin of joint
        5 (phi_theta) or ``s2`` (theta_xy) of each segment, as the charts build them, and the
        payload at the origin of the last joint (where ``S_n`` is)."""
        R, first, last = self.kernels.ROWS[self.chart_id], 4, self.model.njoints - 1
        ends = {} if self.polar is None else {
            j: self.polar[(self.model.joints[j].idx_v + self.model.joints[j].nv) // R - 1]
            for j in range(1, self.model.njoints)
            if (self.model.joints[j].idx_v + self.model.joints[j].nv) % R == 0}
        for j in range(1, self.model.njoints):
            inertia = self.model.inertias[j]
            if j in ends:  # a twisting segment's end: its polar inertia about z
                I0 = np.zeros((3, 3))
                I0[2, 2] = ends[j]
                if np.abs(inertia.inertia - I0).max() > 1e-12 * max(1.0, ends[j]):
                    raise RuntimeError("the augmented model must carry the polar inertias "
                                       "at the segments' last joints")
                inertia = pin.Inertia(inertia.mass, inertia.lever, np.zeros((3, 3)))
            if inertia.mass == 0.0 and (j != last or self.payload == 0.0):
                continue
            where = (self.model.joints[j].idx_v % R == first if j != last
                     else abs(inertia.mass - self.payload) <= 1e-12 * max(1.0, self.payload))
            if np.abs(inertia.lever).max() > 0 or np.abs(inertia.inertia).max() > 0 or not where:
                raise RuntimeError("the augmented model must carry point masses at the "
                                   "expected joints only")

    def new_work(self) -> np.ndarray:
        """A fresh work array with the arm's constants."""
        return self.template.copy()

    def views(self, W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(xi, v, a)``: views of ``W`` that Pinocchio reads without a copy."""
        sx, sv, sa = self.slices
        return W[sx], W[sv], W[sa]

    # -- argument handling --------------------------------------------------------------------
    def check(self, code: int, names: Sequence[str], values: Sequence[object] = ()) -> None:
        """Raise the PccPinError of a kernel's status ``code`` (nothing if 0; ``values``
        the arguments of the slots, :func:`status_error`)."""
        if code:
            raise status_error(code, names, self.m, self.d, values)

    def vector(self, x: object, name: str) -> np.ndarray:
        """``x`` as a contiguous float64 ``(m,)`` array, for Python-side use: a float64 vector
        of the right size passes as it is (its finiteness is the kernel's check), anything
        else is converted (and checked) by :func:`~pcc_pin.validation.as_vector`."""
        return float_vector(x, self.m, name, self.layout)

    def inputs(self, W: np.ndarray, q: object, dq: object, ddq: object,
               names: Sequence[str] = ("q", "dq", "ddq"), given: Sequence[object] = ()
               ) -> tuple:
        """Fill ``W`` at ``(q, dq, ddq)``: scalars, ``xi = m(q)``, ``v = Jm dq``,
        ``a = Jm ddq + dJm/dt dq`` (the three checked, and converted if need be, by
        ``kernels.k_inputs``); returns them as given (later kernels of the same call take
        them as they are). ``given``: what the caller was passed, if the three are its copies
        (for the errors)."""
        code = self.k_inputs(self.chart_id, q, dq, ddq, W)
        if code:
            raise status_error(code, names, self.m, self.d, given or (q, dq, ddq))
        return q, dq, ddq

    # -- operations (the work array W must hold the map at q, dq, or what is said) ------------
    def joint_jacobians(self, xi: np.ndarray) -> int:
        """``computeJointJacobians`` at ``xi`` (with the joint placements); returns the new
        :attr:`stamp`."""
        pin.computeJointJacobians(self.model, self.data, xi)
        self.stamp += 1
        return self.stamp

    def mass(self, q: np.ndarray, W: np.ndarray, xi: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(B, G, stamp)`` from the joint Jacobians at ``xi`` (W at ``q``)."""
        stamp = self.joint_jacobians(xi)
        B, G = self.kernels.e_mass(self.chart_id, q, self.J1, W)
        return B, G, stamp

    def forward(self, q: np.ndarray, dq: np.ndarray, tau: object, h: float, W: np.ndarray,
                views: tuple[np.ndarray, ...], w: np.ndarray | None = None,
                order: int = 0) -> tuple:
        """``(qdd, B, G, C dq + G, stamp, dQ/dq)`` of (16) with implicit step ``h`` and the
        world wrenches ``w`` (:mod:`~pcc_pin.model.loads`; ``dQ/dq`` flat if ``order``, else
        empty) (W at ``(q, dq, 0)``; ``kernels.e_forward``); views of fresh buffers."""
        xi, v, a = views
        f = pin.rnea(self.model, self.data, xi, v, a)
        stamp = self.joint_jacobians(xi)  # after the RNEA: data.J stays valid
        ext, dQ = (self.zero, self.none) if w is None else self.loads(q, W, w, order)
        m = self.m
        out = np.empty(m * (m + 3))
        self.check(self.e_forward(self.chart_id, q, dq, tau, f, self.J1, W, self.P, float(h),
                                  ext, out), ("q", "dq", "", "tau_a"), (q, dq, None, tau))
        return (out[:m], out[m: m + m * m].reshape(m, m), out[m + m * m: 2 * m + m * m],
                out[2 * m + m * m:], stamp, dQ)

    def loads(self, q: np.ndarray, W: np.ndarray, w: np.ndarray, order: int
              ) -> tuple[np.ndarray, np.ndarray]:
        """``(Q, dQ/dq flat or empty)`` of the world wrenches ``w`` from the joint Jacobians of
        the last :meth:`joint_jacobians` (at ``W``'s ``xi``; ``kernels.e_wrenches``)."""
        m = self.m
        out = np.empty(m + (m * m if order else 0))
        self.kernels.e_wrenches(self.chart_id, q, self.J1, W, w, int(order), out)
        return out[:m], out[m:]

    def id_derivatives(self, q: object, dq: object, ddq: object, w: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(dID/dq, dID/dqd, B)`` at ``(q, dq, ddq)`` (scratch W), of ``ID - Q`` with the
        world wrenches ``w``."""
        self.inputs(self.W, q, dq, ddq)
        pin.computeRNEADerivatives(self.model, self.data, self.xi, self.v, self.a)
        self.stamp += 1
        Dq, Dv, B = self.kernels.e_id_derivatives(self.chart_id, q, dq, ddq, self.W, self.tau,
                                            self.Rq1, self.Rv1, self.MT1)
        if w is not None:
            self.joint_jacobians(self.xi)
            Dq -= self.loads(q, self.W, w, 1)[1].reshape(self.m, self.m)
        return Dq, Dv, B

    def fd_derivatives(self, q: np.ndarray, dq: np.ndarray, qdd: np.ndarray, tau: np.ndarray,
                       h: float, dQ: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(d qdd/dq, d qdd/dqd, d qdd/dtau)`` of :meth:`forward` at its result ``qdd``
        (``dQ``: the wrenches' ``dQ/dq``, flat, from :meth:`forward` with ``order = 1``)."""
        self.inputs(self.W, q, dq, qdd)
        pin.computeRNEADerivatives(self.model, self.data, self.xi, self.v, self.a)
        self.stamp += 1
        out = self.kernels.e_forward_derivatives(self.chart_id, q, dq, qdd, tau, self.W, self.tau,
                                           self.Rq1, self.Rv1, self.MT1, self.P, float(h),
                                           self.none if dQ is None else dQ)
        m = self.m
        return out[:, :m], out[:, m: 2 * m], out[:, 2 * m:]

    def feedforward(self, q: np.ndarray, dq: np.ndarray, dq_des: object, ddq_des: object
                    ) -> np.ndarray:
        """``B qdd_d + C(q, dq) qd_d + G`` by polarisation (``SoftArm.feedforward``)."""
        names = ("q", "dq_des", "ddq_des")
        self.check(self.kernels.k_feedforward_inputs(self.chart_id, q, dq, dq_des, ddq_des,
                                                     self.W, self.W2), names,
                   (q, dq_des, ddq_des))
        f = pin.rnea(self.model, self.data, self.xi, self.v, self.a)
        f -= pin.rnea(self.model0, self.data, self.xi, self.v2, self.a2)
        self.stamp += 1
        return self.pullback(q, f, self.W)

    def impedance(self, q: object, w: object, tau: object,
                  names: Sequence[str] = ("q", "dq", "tau_a")) -> tuple[np.ndarray, ...]:
        """``(A, D, d(A tau)/dq, d(D w)/dq, A tau - K q - D w)`` (``kernels.impedance``):
        views of one fresh buffer."""
        m = self.m
        out = np.empty(4 * m * m + m)
        self.check(self.kernels.e_impedance(self.chart_id, q, w, tau, self.P, out),
                   (names[0], names[1], "", names[2]), (q, w, None, tau))
        M = out[: 4 * m * m].reshape(4, m, m)
        return M[0], M[1], M[2], M[3], out[4 * m * m:]

    def rnea(self, xi: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``pin.rnea`` on :attr:`data` (a fresh array)."""
        self.stamp += 1
        return pin.rnea(self.model, self.data, xi, v, a)

    def pullback(self, q: np.ndarray, f: np.ndarray, W: np.ndarray) -> np.ndarray:
        """``Jm^T f`` (m,) with the scalars of ``W`` (at ``q``)."""
        out = np.empty(self.m)
        self.k_pullback(self.chart_id, q, f, W, out)
        return out

    def touch(self) -> None:
        """Note a Pinocchio pass on :attr:`data` made elsewhere (it invalidates ``data.J``)."""
        self.stamp += 1

    def tip_jacobian(self, q: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(p, J)``: tip position [m] and its (3, m) linear Jacobian from the last
        :meth:`joint_jacobians` (the caller checks the stamp; ``W`` at ``q``)."""
        m = self.m
        out = np.empty(3 + 3 * m)
        self.kernels.e_tip(self.chart_id, q, self.J1, W, out)
        return out[:3], out[3:].reshape(3, m)
