"""Modal feedback added to (17): every mode stiffened to a bandwidth ``w`` and damped to ``zeta``.

Why
---
The sampled loop bounds (17)'s diagonal ``K_D`` by ``beta`` in the quasi-static directions
(:mod:`pcc_pin.control.gains`, (QS)). Those are the directions of tiny inertia; the slow
inertial modes of a long arm (``b`` up to ~1 kg m^2) keep their open-loop damping
``(beta + k_D) / (2 b)`` and ring for tens of seconds. A gain that scales with the inertia
reaches the slow modes and vanishes where ``B`` does, so it leaves (QS) untouched.

The law
-------
At the measured curvature vectors ``c``, with ``B = B(c)``, the closed loop's static stiffness
``S0 = K + Kp(c)`` and damping ``D0 = D + Kd(c)`` of (17) (curvature-vector gains; the
feed-forward cancels gravity and ``A``'s dependence on ``c``), take the mass-normalised modes
``Phi`` of ``(S0, B)``: ``Phi^T B Phi = I``, ``Phi^T S0 Phi = diag(lambda_i)``
(``lambda_i = omega_i^2`` [1/s^2]). Per mode, raise the frequency to at least ``w`` and the
damping to at least ``2 zeta Omega_i``::

    Omega_i^2 = max(lambda_i, w^2),
    s_i = Omega_i^2 - lambda_i,          d_i = max(2 zeta Omega_i - (Phi^T D0 Phi)_ii, 0),
    Kw = B Phi diag(s) Phi^T B,          Dw = B Phi diag(d) Phi^T B,
    A(c) tau_a = (17)'s bracket + Kw (c_d - c) + Dw (cd_d - cd).

``Kw, Dw`` are symmetric positive semi-definite (congruent to non-negative diagonals). In
continuous time the closed loop is ``B xdd + (D0 + Dw) xd + (S0 + Kw) x = 0`` with both
matrices positive definite, so ``E = xd^T B xd / 2 + x^T (S0 + Kw) x / 2`` decreases
(``dE/dt = -xd^T (D0 + Dw) xd``): asymptotically stable for any ``w, zeta >= 0``. In the
modal basis ``Phi^T (S0 + Kw) Phi = diag(Omega^2)``, and the damping's diagonal is at least
``2 zeta Omega_i``: every mode is at least ``zeta``-damped up to the coupling of the
non-proportional ``D0`` (which only adds damping where it is large). In the quasi-static
directions ``(Phi^T D0 Phi)_ii ~ beta / b >> 2 zeta sqrt(k / b)``, so ``d_i = 0`` and
``s_i = 0``: (QS) keeps its budget. Sampled, the terms act on modes below ``w`` (``w T``
~ 0.05 at 200 Hz); the exact verdict is the sampled loop's spectrum with ``Kp + Kw`` and
``Kd + Dw`` (:mod:`pcc_pin.control.stability`, which takes this law as ``extra``), checked
by the controller, the same check as for (17). The law is the linearisation's exact gain:
``Kw, Dw`` depend on ``c`` but multiply the error, which vanishes at the equilibrium.

The static stiffness the loop shows to a tip force is that of ``S0 + Kw`` (the measured
state's ``G`` and ``A`` are in the feed-forward): :func:`tip_stiffness`.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ..errors import DivergenceError, InputError
from ..model.arm import SoftArm
from .gains import TIME_CONSTANT_TARGET
from .stability import LoopModel

#: ``"modal"``: (17) plus this module's law (the default); ``"paper"``: (17) alone.
Feedback = Literal["modal", "paper"]
FEEDBACKS: tuple[str, ...] = ("modal", "paper")

#: Default damping ratio of the modal law.
ZETA = 0.7
#: Largest bandwidth [rad/s] :func:`settling_bandwidth` tries.
MAX_BANDWIDTH = 100.0


def modal_gains(B: np.ndarray, S0: np.ndarray, D0: np.ndarray, bandwidth: float,
                zeta: float = ZETA) -> tuple[np.ndarray, np.ndarray]:
    """``(Kw, Dw)`` (nq, nq) [N m/rad], [N m s/rad] of the module docstring for the mass
    matrix ``B``, the loop's static stiffness ``S0`` and damping ``D0`` (all (nq, nq),
    symmetric, ``B`` positive definite), the bandwidth ``w`` [rad/s] and ``zeta``
    (``kernels.e_modal_gains``: what the controller's compiled step runs).

    Raises:
        DivergenceError: ``B`` is not numerically positive definite."""
    from ..model import kernels  # compiled (loaded with the arm)

    B, S0, D0 = (np.ascontiguousarray(x, dtype=float) for x in (B, S0, D0))
    Kw, Dw = np.empty_like(B), np.empty_like(B)
    if kernels.e_modal_gains(B, S0, D0, float(bandwidth), float(zeta), Kw, Dw):
        raise DivergenceError("the mass matrix B is not numerically positive definite")
    return Kw, Dw


class ModalLaw:
    """The law of the module docstring for the gain blocks a controller uses.

    Args:
        bandwidth: ``w`` [rad/s], >= 0 (0: damping only, the modes' own frequencies).
        zeta: damping ratio, >= 0.
        index: the coordinates it acts on (None: all); an extensible arm's controller gives
            the bending ones: the axial modes (``k_a / m``, hundreds of rad/s) keep (17)'s PD,
            where the law's damping ``2 zeta sqrt(k_a m)`` would meet a reference step with
            the actuators' axial limit.
    """

    def __init__(self, bandwidth: float, zeta: float = ZETA,
                 index: np.ndarray | None = None) -> None:
        if not 0.0 <= bandwidth < math.inf:
            raise InputError(f"bandwidth must be finite and >= 0 [rad/s], got {bandwidth}")
        if not 0.0 <= zeta < math.inf:
            raise InputError(f"zeta must be finite and >= 0, got {zeta}")
        self.bandwidth = float(bandwidth)
        self.zeta = float(zeta)
        self.index = None if index is None else np.asarray(index, dtype=int)

    def coordinates(self, nq: int) -> np.ndarray:
        """The indices of the coordinates it acts on, of ``nq`` (a fresh int64 vector: the
        kernels take writable contiguous arrays; an extensible arm's index is read-only)."""
        return np.arange(nq, dtype=np.int64) if self.index is None else \
            np.array(self.index, dtype=np.int64)

    def __call__(self, B: np.ndarray, K: np.ndarray, D: np.ndarray, Kp: np.ndarray,
                 Kd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(Kw, Dw)`` for ``B``, the arm's ``K, D`` and (17)'s curvature-vector gain
        matrices ``Kp, Kd`` (all (nq, nq)) at one state (zero outside :attr:`index`)."""
        if self.index is None:
            return modal_gains(B, K + Kp, D + Kd, self.bandwidth, self.zeta)
        ix = np.ix_(self.index, self.index)
        Kw, Dw = np.zeros_like(B), np.zeros_like(B)
        Kw[ix], Dw[ix] = modal_gains(B[ix], (K + Kp)[ix], (D + Kd)[ix], self.bandwidth,
                                     self.zeta)
        return Kw, Dw


def tip_stiffness(S: np.ndarray, J: np.ndarray) -> float:
    """The smallest static stiffness [N/m] a tip force meets through the joint stiffness
    ``S`` (nq, nq) and the tip's translational Jacobian ``J`` (3, nq):
    ``1 / lambda_max(J S^-1 J^T)`` (the softest direction's: :func:`softest_direction`)."""
    return softest_direction(S, J)[0]


def softest_direction(S: np.ndarray, J: np.ndarray) -> tuple[float, np.ndarray]:
    """``(k, u)``: the static tip stiffness ``k = 1 / lambda_max(C)`` [N/m] of
    :func:`tip_stiffness` and its direction ``u`` (3,), the unit eigenvector of the tip
    compliance ``C = J S^-1 J^T`` for ``lambda_max``: a tip force ``F u`` moves the tip by
    ``F u / k`` (to first order, at rest)."""
    C = J @ np.linalg.solve(S, J.T)
    lam, V = np.linalg.eigh(0.5 * (C + C.T))
    return float(1.0 / lam[-1]), V[:, -1]


def law_for(arm: SoftArm, bandwidth: float, zeta: float = ZETA) -> ModalLaw:
    """The law on ``arm``'s bending coordinates (all of them unless extensible)."""
    return ModalLaw(bandwidth, zeta, arm.layout.bend_index.ravel() if arm.extensible else None)


def settling_bandwidth(lm: LoopModel, kp: np.ndarray, kd: np.ndarray, zeta: float = ZETA,
                       target: float | None = None, tol: float = 0.05) -> float:
    """The smallest bandwidth ``w`` [rad/s] (the softest loop) whose sampled loop on ``lm``
    (its states and rate) with (17)'s gains ``kp, kd`` has its slowest time constant at most
    ``target`` [s] (None: :data:`~pcc_pin.control.gains.TIME_CONSTANT_TARGET`): 0 if
    damping alone does it or if the loop is unstable without stiffening (gains beyond
    (17)'s bound: no bandwidth is the fix), else bisected to ``tol``
    (relative) upwards of ``1 / (zeta target)`` (the decay rate ``zeta w`` of a mode raised
    to ``w``). If no bandwidth up to :data:`MAX_BANDWIDTH` does (a quasi-static mode's
    ``beta / s`` is slower: only ``K_P`` speeds it), the softest one within 5 % of the best
    time constant (the figures then say how slow)."""
    target = TIME_CONSTANT_TARGET if target is None else target

    def tau(w: float) -> float:
        return lm.with_extra(law_for(lm.arm, w, zeta)).figures(kp, kd).time_constant

    t0 = tau(0.0)
    if t0 <= target or math.isinf(t0):
        return 0.0
    lo, hi = 0.0, min(1.0 / (max(zeta, 1e-3) * target), MAX_BANDWIDTH)
    while tau(hi) > target:
        if hi >= MAX_BANDWIDTH:  # out of reach (a quasi-static mode beta / s, say): the
            # softest bandwidth within 5 % of the best time constant
            best = 1.05 * tau(MAX_BANDWIDTH)
            return MAX_BANDWIDTH if best <= target else settling_bandwidth(
                lm, kp, kd, zeta, best, tol)
        lo, hi = hi, min(1.5 * hi, MAX_BANDWIDTH)
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if tau(mid) <= target else (mid, hi)
    return hi


#: Default integral time over the PD loop's slowest time constant: the integrator's zero
#: sits a factor below the loop's slowest pole, so the loop keeps its shape.
INTEGRAL_FACTOR = 2.0
#: Share of the model's hold moment ``|K c_d| + |G(c_d)|`` (per coordinate) the integral may
#: supply (anti-windup): the identification's error, with room.
INTEGRAL_SHARE = 0.5
#: The error [rad] the integrand sees is clipped to this, per coordinate: a trade measured on
#: issue 20's random arms, not derived. A model off by 20 % leaves up to ~0.2 rad on a heavy
#: upright arm, which a clip of 0.02 rad integrated in 6 s (0.70 % of the length after 5 s);
#: without a clip a push's transient winds the integral up at the loop's turning points (1 %
#: reached 2.05 s after a push on one 6-segment arm, against 1.56 s with 0.02 rad). 0.05 rad:
#: 0.044 % and 1.76 s on those two arms.
ERROR_CLIP = 0.05
#: A reference step [rad] beyond what its rate accounts for in one tick resets the integral.
JUMP = 0.02


class IntegralAction:
    """A disturbance estimate: the integral of the stiffness-weighted error, per tick::

        d_k = clip(d_{k-1} + (T / tau_I) clip(S(c_k) clip(c_d - c_k, -e_max, e_max),
                                              -l_k, l_k),  -l_k, l_k),

    ``S = K + Kp + Kw`` (the loop's static stiffness at ``c_k``), ``e_max``
    :data:`ERROR_CLIP`, ``l_k`` :data:`INTEGRAL_SHARE` of the model's hold moment
    ``|K c_d| + |G(c_k)|`` (plus a tenth of ``diag K``; the controller's bound; anti-windup:
    the integral never asks more than the model's error could need). The integrand is
    clipped to the same bound: the estimate crosses its range in ``tau_I`` at the fastest,
    however large the error (a push's tens of % of the length do not wind it up in a few
    ticks). Conditional integration: the estimate holds while the error's rate envelope
    ``r_k = max(|de_k| tau_I, r_{k-1} exp(-T / tau_L))`` exceeds ``|e_k|``: an error changing
    by its own size within ``tau_I`` is a transient the loop removes itself. ``tau_L`` is the
    PD loop's slowest time constant (the default ``tau_I / INTEGRAL_FACTOR``): every mode of
    a transient decays at least as fast, so ``r`` bounds its rate from above between its
    peaks; the instantaneous ``|de| tau_I`` vanishes at each turning point of a ringing mode,
    where the integrand is largest, and a push wound the integral up there. Reset to 0 (and
    ``r``) where the reference jumps (moves by more than :data:`JUMP` beyond ``cd_d T`` in one
    tick). Its force ``d_k`` [N m] joins (17)'s bracket; linearised,
    ``d_k = d_{k-1} - T Ki x_k`` with ``Ki = S / tau_I``, which is what
    :class:`~pcc_pin.control.stability.LoopModel` (``integral_time``) checks. Removes a
    steady error: at rest ``d`` stops changing only where ``c = c_d``. The tick is compiled
    (``kernels.e_integral``; in the controller's step, ``kernels.e_modal_control``).

    Args:
        integral_time: ``tau_I`` [s], > 0.
        period: the control period ``T`` [s], > 0.
        size: the number of coordinates (None: the first :meth:`update`'s).
        transient_time: ``tau_L`` [s], > 0, the envelope's decay time (None:
            ``integral_time / INTEGRAL_FACTOR``, the loop's slowest time constant the default
            ``tau_I`` is built on).

    Attributes:
        state: ``[d | c_d of the last tick | started | r]`` (2 size + 2,), the kernels' state.
    """

    def __init__(self, integral_time: float, period: float, size: int | None = None,
                 transient_time: float | None = None) -> None:
        if not 0.0 < integral_time < math.inf:
            raise InputError(f"integral_time must be finite and > 0 [s], got {integral_time}")
        if not 0.0 < period < math.inf:
            raise InputError(f"period must be finite and > 0 [s], got {period}")
        tl = integral_time / INTEGRAL_FACTOR if transient_time is None else transient_time
        if not 0.0 < tl < math.inf:
            raise InputError(f"transient_time must be finite and > 0 [s], got {tl}")
        self.integral_time = float(integral_time)
        self.transient_time = float(tl)
        self.period = float(period)
        self.state = np.zeros(0 if size is None else 2 * size + 2)
        #: ``[T, tau_I, jump, e_max, tau_L]`` as the kernels take them
        self.params = np.array([self.period, self.integral_time, JUMP, ERROR_CLIP,
                                self.transient_time])

    @property
    def d(self) -> np.ndarray | None:
        """The estimate ``d_k`` [N m] (a copy; None before the first tick or after
        :meth:`reset`)."""
        m = self.state.size // 2 - 1
        return self.state[:m].copy() if self.state.size and self.state[2 * m] else None

    def reset(self) -> None:
        """Forget the estimate (a new run, a reference jump): in place (the controller's
        compiled step holds :attr:`state`)."""
        self.state[:] = 0.0

    def hold(self, d: np.ndarray) -> None:
        """Write the estimate ``d`` (size,) [N m] back in place, e.g. one :attr:`d` read
        before: written before each tick, the estimate stays at ``d`` but for that tick's
        increment (at most ``T / tau_I`` of its bound)."""
        m = self.state.size // 2 - 1
        self.state[:m] = d

    def update(self, S: np.ndarray, e: np.ndarray, c_des: np.ndarray, dc_des: np.ndarray,
               limit: np.ndarray, de: np.ndarray | None = None) -> np.ndarray:
        """One tick: the stiffness ``S`` (nq, nq) at the measured state, the error
        ``e = c_d - c`` and the reference ``c_d, cd_d`` (nq,), the per-coordinate bound
        ``limit`` [N m]; returns ``d_k`` [N m]. With the error's rate ``de`` (nq,), the
        integral holds while the rate's envelope ``r`` (class docstring) exceeds ``|e|``
        (conditional integration: only an error lasting longer than ``tau_I`` is integrated;
        the loop removes a transient itself)."""
        from ..model import kernels  # compiled (loaded with the arm)

        e, c_des, dc_des, limit = (np.ascontiguousarray(x, dtype=float)
                                   for x in (e, c_des, dc_des, limit))
        if self.state.size != 2 * e.size + 2:
            self.state = np.zeros(2 * e.size + 2)
        de = np.zeros(e.size) if de is None else np.ascontiguousarray(de, dtype=float)
        kernels.e_integral(self.state, np.ascontiguousarray(S, dtype=float), e, de, c_des,
                           dc_des, limit, self.params)
        return self.state[: e.size].copy()
