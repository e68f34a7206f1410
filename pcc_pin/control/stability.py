"""Stability of the sampled closed loop (16) + (17), linearised about equilibria.

The loop the package runs is, per tick ``k`` of period ``T = 1 / rate``
(``run_closed_loop``: ``ConfigurationEstimator``, ``PccController``, any plant)::

    estimate   c_k (the curvature vectors, exact on a PCC plant),
               cd_k = (c_k - c_{k-1}) / T              (backward difference; optionally
                                                        low-passed, ``cutoff_hz``)
    control    tau_k = A(c_k)^-1 ( G(c_k) + K c_d + Kp (c_d - c_k) - Kd cd_k )
               (a constant reference c_d = c0: the feed-forward B cdd_d, C cd_d, D cd_d vanish)
    plant      B(c) cdd + C(c, cd) cd + G(c) + K c + D cd = A(c) tau_k,   t in [t_k, t_{k+1})
               (zero-order hold: tau_k is held over the period)

Every ``c0`` is an equilibrium, held by ``tau0 = A(c0)^-1 (G(c0) + K c0)``. With
``x = c - c0``, ``G' = dG/dc (c0)`` (gravity stiffness) and ``A' = d(A(c) tau0)/dc (c0)`` (the
actuation's dependence on ``c`` under the equilibrium moment), the velocity terms being
quadratic::

    plant       B0 xdd + D xd + S x = w_k,           S = K + G' - A'
    controller  w_k = A0 (tau_k - tau0) = F_q x_k + F_d x_{k-1},
                F_q = G' - A' - Kp - Kd / T,   F_d = Kd / T

(the feed-forward cancels ``G' - A'`` at the sampling instants only; between them the plant
feels its own ``S``). The plant is discretised exactly over one period (zero-order hold),
``expm(T [[Ac, Bc], [0, 0]]) = [[Phi, Gam], [0, I]]``, and the loop is the linear map of
``z_k = (x_k, xd_k, x_{k-1})``::

    z_{k+1} = [[Phi + Gam [F_q, 0], Gam F_d], [[I, 0], 0]] z_k.

Its spectral radius, worst over a set of straight and bent states, is the margin: below 1
stable. ``B0`` has eigenvalues down to ~1e-7 (point masses), so ``Ac`` is formed in
mass-normalised coordinates ``y = L^T x`` (``B0 = L L^T``, Cholesky; no ``B^-1``):
``Ac = [[0, I], [-L^-1 S L^-T, -L^-1 D L^-T]]``, ``Bc = [[0], [L^-1]]`` (similar to the map in
``x``: the same spectrum). The fast modes (time constants ``B / beta ~ 1e-6`` s) are then
discretised exactly and decay within a period: what remains of them is their quasi-static
response, which decides the bound (:mod:`pcc_pin.control.gains`).

Everything is linearised in ``theta_xy`` (the plant's chart); gains of another chart enter as
the curvature-vector gains the controller uses (``chart.curvature_gains``). The model's
derivatives (analytic) enter in one place, :func:`_equilibrium_stiffness`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.linalg import block_diag

from ..errors import InputError
from ..model.arm import SoftArm
from ..sim.pcc_plant import MAX_STEP as PCC_MAX_STEP
from ..validation import as_vector
from .settling import LoopFigures, figures_of

#: ``"exact"``: the continuous plant under a zero-order hold (the physical question);
#: ``"pccplant"``: :class:`~pcc_pin.sim.PCCPlant`'s step linearised (the simulator; its
#: L-stable step has the continuous arm's bound to ~1e-4 on the lightly damped arm).
PlantModel = Literal["exact", "pccplant"]

#: A loop whose spectral radius is above ``1 - MARGINAL`` counts as unstable (an undamped
#: mode is not "stable"; the slowest legitimate modes of a soft arm sit at 1 - 1e-6).
MARGINAL = 1e-9


@dataclass(frozen=True)
class Linearisation:
    """The arm's linear terms at ``c0`` (``theta_xy``), SI units.

    Attributes:
        c0: the configuration (2n,) [rad].
        B: mass matrix ``B(c0)`` [kg m^2]; K, D: stiffness [N m/rad], damping [N m s/rad].
        A: actuation matrix ``A(c0)``; tau0: equilibrium moment ``A^-1 (G + K c0)`` [N m].
        dG: ``dG/dc (c0)`` [N m/rad]; dA: ``d(A(c) tau0)/dc (c0)`` [N m/rad].
    """

    c0: np.ndarray
    B: np.ndarray
    K: np.ndarray
    D: np.ndarray
    A: np.ndarray
    tau0: np.ndarray
    dG: np.ndarray
    dA: np.ndarray


def _equilibrium_stiffness(arm: SoftArm, c0: np.ndarray, tau0: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray]:
    """``(dG/dc, d(A(c) tau0)/dc)`` at ``c0`` for a ``theta_xy`` arm [N m/rad], (nq, nq):
    the model's analytic derivatives (``dG/dc`` is the inverse dynamics' ``q``-derivative at
    zero rate and acceleration)."""
    zero = np.zeros(c0.size)
    dG = np.array(arm.inverse_dynamics_derivatives(c0, zero, zero)[0])
    return dG, np.array(arm.actuation_derivative(c0, tau0))


def linearisation(arm: SoftArm, c0: np.ndarray) -> Linearisation:
    """Everything the linear loop needs at the curvature vectors ``c0`` (2n,) (``arm`` in any
    chart; pass a ``theta_xy`` one to spare building it)."""
    xy = arm.with_coordinates("theta_xy")
    c0 = np.asarray(c0, dtype=float)
    B, K = xy.mass_matrix(c0), xy.stiffness_matrix()
    D, A = xy.damping_matrix(c0), xy.actuation_matrix(c0)
    tau0 = np.linalg.solve(A, xy.gravity(c0) + K @ c0)
    dG, dA = _equilibrium_stiffness(xy, c0, tau0)
    return Linearisation(c0, B, K, D, A, tau0, dG, dA)


#: Pade-13 coefficients and the norm below which it is accurate to double precision (Higham
#: 2005, "The scaling and squaring method for the matrix exponential revisited").
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


def expm(A: np.ndarray) -> np.ndarray:
    """The matrix exponential by scaling and squaring with the [13/13] Pade approximant
    (Higham 2005; the algorithm of ``scipy.linalg.expm`` without its norm estimates): numpy
    only, since scipy's threaded kernels cost ~100x more at these sizes on a loaded machine."""
    norm = float(np.abs(A).sum(axis=0).max())
    s = max(0, math.ceil(math.log2(norm / _THETA13))) if norm > _THETA13 else 0
    A = A / 2.0 ** s
    b = _PADE13
    eye = np.eye(A.shape[0])
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2
             + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    R = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        R = R @ R
    return R


@dataclass(frozen=True)
class SampledPlant:
    """One period of the linear plant, ``[x; xd]+ = Phi [x; xd] + Gam w``, with ``x = Tx y``
    (``y``: the internal coordinates), and the terms it came from."""

    Phi: np.ndarray
    Gam: np.ndarray
    Tx: np.ndarray
    lin: Linearisation
    period: float


def sample_plant(lin: Linearisation, rate_hz: float, plant: PlantModel = "exact",
                 max_step: float = PCC_MAX_STEP) -> SampledPlant:
    """Discretise ``B0 xdd + D xd + S x = w`` over ``T = 1 / rate_hz`` (module docstring).

    ``plant="pccplant"``: ``ceil(T / max_step)`` steps of PCCPlant's four-stage
    Rosenbrock-W scheme (RA34PW2, ``kernels.plant``, with ``W`` the linear plant's matrix),
    linearised.
    """
    T = 1.0 / rate_hz
    nq = lin.B.shape[0]
    S = lin.K + lin.dG - lin.dA
    if plant == "exact":
        L = np.linalg.cholesky(lin.B)
        Li = np.linalg.inv(L)  # lower triangular (scipy's solve_triangular costs ~1 ms here)
        M = np.zeros((3 * nq, 3 * nq))
        M[:nq, nq:2 * nq] = np.eye(nq)
        M[nq:2 * nq, :nq] = -Li @ S @ Li.T
        M[nq:2 * nq, nq:2 * nq] = -Li @ lin.D @ Li.T
        M[nq:2 * nq, 2 * nq:] = Li
        E = expm(M * T)
        return SampledPlant(E[:2 * nq, :2 * nq], E[:2 * nq, 2 * nq:], Li.T, lin, T)
    if plant == "pccplant":  # ceil(T / max_step) RA34PW2 steps, linearised (W = Ah)
        from ..model.kernels.plant import RA34PW2_ALPHA, RA34PW2_B, RA34PW2_GAMMAS

        n = max(1, math.ceil(T / max_step - 1e-9))
        h = T / n
        L = np.linalg.cholesky(lin.B)
        Li = np.linalg.inv(L)
        Ah = np.zeros((2 * nq, 2 * nq))
        Ah[:nq, nq:] = np.eye(nq)
        Ah[nq:, :nq] = -Li @ S @ Li.T
        Ah[nq:, nq:] = -Li @ lin.D @ Li.T
        bh = np.zeros((2 * nq, nq))
        bh[nq:] = Li
        M = np.linalg.inv(np.eye(2 * nq) - h * RA34PW2_GAMMAS[0, 0] * Ah)
        Ky: list[np.ndarray] = []  # k_i = Ky_i y + Kw_i w (Hairer and Wanner's form)
        Kw: list[np.ndarray] = []
        for i in range(4):
            Yy = np.eye(2 * nq) + sum(RA34PW2_ALPHA[i, j] * Ky[j] for j in range(i))
            Yw = sum((RA34PW2_ALPHA[i, j] * Kw[j] for j in range(i)), np.zeros_like(bh))
            Gy = sum((RA34PW2_GAMMAS[i, j] * Ky[j] for j in range(i)), np.zeros_like(Ah))
            Gw = sum((RA34PW2_GAMMAS[i, j] * Kw[j] for j in range(i)), np.zeros_like(bh))
            Ky.append(h * M @ Ah @ (Yy + Gy))
            Kw.append(h * M @ (Ah @ (Yw + Gw) + bh))
        Py = np.eye(2 * nq) + sum(b * k for b, k in zip(RA34PW2_B, Ky))
        Pw = sum(b * k for b, k in zip(RA34PW2_B, Kw))
        Phi, Gam = np.eye(2 * nq), np.zeros((2 * nq, nq))
        for _ in range(n):
            Phi, Gam = Py @ Phi, Py @ Gam + Pw
        return SampledPlant(Phi, Gam, Li.T, lin, T)
    raise InputError(f"plant must be 'exact' or 'pccplant', got {plant!r}")


def loop_matrix(sp: SampledPlant, Kp: np.ndarray, Kd: np.ndarray,
                cutoff_hz: float | None = None, Ki: np.ndarray | None = None) -> np.ndarray:
    """The closed-loop map for curvature-vector gain matrices ``Kp, Kd`` (2n, 2n).

    State ``(y_k, yd_k, y_{k-1})``; with the estimator's first-order filter ``cutoff_hz``
    (``f_k = f_{k-1} + a ((c_k - c_{k-1}) / T - f_{k-1})``, ``a = T / (T + 1/(2 pi fc))``),
    also ``f_{k-1}``; with an integral gain ``Ki`` (2n, 2n) [N m/(rad s)], the integral
    force ``d_{k-1}`` too (``d_k = d_{k-1} - T Ki x_k`` added to ``w_k``:
    :class:`~pcc_pin.control.feedback.IntegralAction`).
    """
    Z = _pd_loop_matrix(sp, Kp, Kd, cutoff_hz)
    if Ki is None:
        return Z
    nq, m, T = Kp.shape[0], Z.shape[0], sp.period
    Za = np.zeros((m + nq, m + nq))
    Za[:m, :m] = Z
    KiT = T * Ki @ sp.Tx
    Za[:2 * nq, :nq] -= sp.Gam @ KiT
    Za[:2 * nq, m:] = sp.Gam
    Za[m:, :nq] = -KiT
    Za[m:, m:] = np.eye(nq)
    return Za


def _pd_loop_matrix(sp: SampledPlant, Kp: np.ndarray, Kd: np.ndarray,
                    cutoff_hz: float | None) -> np.ndarray:
    """:func:`loop_matrix` without the integral."""
    lin, T = sp.lin, sp.period
    nq = lin.B.shape[0]
    G0 = (lin.dG - lin.dA - Kp) @ sp.Tx
    if cutoff_hz is None:
        Z = np.zeros((3 * nq, 3 * nq))
        Z[:2 * nq, :2 * nq] = sp.Phi
        Z[:2 * nq, :nq] += sp.Gam @ (G0 - (Kd / T) @ sp.Tx)
        Z[:2 * nq, 2 * nq:] = sp.Gam @ ((Kd / T) @ sp.Tx)
        Z[2 * nq:, :nq] = np.eye(nq)
        return Z
    a = T / (T + 1.0 / (2 * math.pi * cutoff_hz))
    fy, ff = (a / T) * sp.Tx, (1 - a) * np.eye(nq)
    Z = np.zeros((4 * nq, 4 * nq))
    Z[:2 * nq, :2 * nq] = sp.Phi
    Z[:2 * nq, :nq] += sp.Gam @ (G0 - Kd @ fy)
    Z[:2 * nq, 2 * nq:3 * nq] = sp.Gam @ Kd @ fy
    Z[:2 * nq, 3 * nq:] = -sp.Gam @ Kd @ ff
    Z[2 * nq:3 * nq, :nq] = np.eye(nq)
    Z[3 * nq:, :nq] = fy
    Z[3 * nq:, 2 * nq:3 * nq] = -fy
    Z[3 * nq:, 3 * nq:] = ff
    return Z


def default_configurations(arm: SoftArm, bends: Sequence[float] = (0.5, 1.0)
                           ) -> list[np.ndarray]:
    """Curvature vectors at which the margin is checked (the arm's own base decides hanging
    or upright): straight; every segment bent by each of ``bends`` [rad] in one plane (a C)
    and with alternating signs (an S); the largest bend with consecutive segments turned by
    90 deg. Straight is also taken as a bend of 1e-3 rad in three directions: where the
    chart's gains depend on the direction (``phi_theta``), that is the frozen-direction limit.
    """
    n = arm.n_segments
    pairs = [np.zeros((n, 2))]  # each segment's curvature vector; delta_L = 0 (extensible)
    for phi in (0.0, math.pi / 4, math.pi / 2):
        pairs.append(np.tile([1e-3 * math.cos(phi), 1e-3 * math.sin(phi)], (n, 1)))
    for b in bends:
        pairs.append(np.column_stack([np.full(n, b), np.zeros(n)]))
        pairs.append(np.column_stack([b * (-1.0) ** np.arange(n), np.zeros(n)]))
    if bends:
        ang = np.arange(n) * math.pi / 2
        pairs.append(max(bends) * np.column_stack([np.cos(ang), np.sin(ang)]))
    return [arm.layout.join(c.ravel()) for c in pairs]


#: Feedback added to (17)'s gains at one state: ``(B, K, D, Kp, Kd) -> (Kw, Dw)``, all
#: (nq, nq), the added stiffness and damping matrices (e.g.
#: :class:`~pcc_pin.control.feedback.ModalLaw`).
ExtraFeedback = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                         tuple[np.ndarray, np.ndarray]]

class LoopModel:
    """The sampled plants of ``arm`` at a set of states, for repeated margin queries (the
    matrix exponentials do not depend on the gains).

    Args:
        arm: the controller's model (any chart: its gains are read in that chart).
        rate_hz: control rate [Hz].
        configurations: curvature vectors (2n,) to check; default
            :func:`default_configurations`.
        plant: ``"exact"`` (default) or ``"pccplant"`` (see :data:`PlantModel`).
        cutoff_hz: the estimator's velocity low-pass [Hz] (None: raw differences).
        extra: feedback the controller adds to (17)'s gains (:data:`ExtraFeedback`; None:
            (17) alone).
        integral_time: ``tau_I`` [s] of the integral action ``Ki = (K + Kp + Kw) / tau_I``
            (None: none).
    """

    def __init__(self, arm: SoftArm, rate_hz: float,
                 configurations: Sequence[np.ndarray] | None = None,
                 plant: PlantModel = "exact", cutoff_hz: float | None = None,
                 extra: ExtraFeedback | None = None,
                 integral_time: float | None = None) -> None:
        if not 0.0 < rate_hz < math.inf:
            raise InputError(f"rate_hz must be finite and > 0 [Hz], got {rate_hz}")
        if cutoff_hz is not None and not 0.0 < cutoff_hz < math.inf:
            raise InputError(f"cutoff_hz must be None or finite and > 0 [Hz], got {cutoff_hz}")
        self.arm = arm
        self.rate_hz = float(rate_hz)
        self.cutoff_hz = cutoff_hz
        self.extra = extra
        self.integral_time = integral_time
        confs = default_configurations(arm) if configurations is None else configurations
        xy = arm.with_coordinates("theta_xy")
        self.plants = [sample_plant(linearisation(xy, as_vector(c, arm.nq, "configuration")),
                                    rate_hz, plant) for c in confs]

    def with_extra(self, extra: ExtraFeedback | None,
                   integral_time: float | None = None) -> LoopModel:
        """The same sampled plants with another :attr:`extra` and :attr:`integral_time`
        (nothing recomputed)."""
        out = copy.copy(self)
        out.extra, out.integral_time = extra, integral_time
        return out

    def gain_matrices(self, kp: np.ndarray, kd: np.ndarray
                      ) -> list[tuple[np.ndarray, np.ndarray]]:
        """The loop's curvature-vector gain matrices ``(Kp, Kd)`` (nq, nq) at each state, for
        gains ``kp, kd`` (2n,) in the arm's chart (with :attr:`extra`'s terms added)."""
        arm, out = self.arm, []
        for sp in self.plants:
            Kp, Kd = arm.chart.curvature_gains(kp, kd, arm.stiffnesses, sp.lin.c0)
            Kp, Kd = block_diag(*Kp), block_diag(*Kd)
            if self.extra is not None:
                Kw, Dw = self.extra(sp.lin.B, sp.lin.K, sp.lin.D, Kp, Kd)
                Kp, Kd = Kp + Kw, Kd + Dw
            out.append((Kp, Kd))
        return out

    def eigenvalues(self, kp: np.ndarray, kd: np.ndarray) -> list[np.ndarray]:
        """The loop map's eigenvalues at each state, gains ``kp, kd`` (2n,) in the arm's
        chart."""
        ti = self.integral_time
        return [np.linalg.eigvals(loop_matrix(
                    sp, Kp, Kd, self.cutoff_hz, None if ti is None else (sp.lin.K + Kp) / ti))
                for sp, (Kp, Kd) in zip(self.plants, self.gain_matrices(kp, kd))]

    def radii(self, kp: np.ndarray, kd: np.ndarray) -> list[float]:
        """Spectral radius of the loop at each state, gains ``kp, kd`` (2n,) in the arm's
        chart."""
        return [float(np.max(np.abs(z))) for z in self.eigenvalues(kp, kd)]

    def figures(self, kp: np.ndarray, kd: np.ndarray) -> LoopFigures:
        """Margin, slowest time constant and smallest damping ratio (:class:`LoopFigures`)."""
        return figures_of(self.eigenvalues(kp, kd), self.rate_hz)

    def margin(self, kp: np.ndarray, kd: np.ndarray) -> float:
        """The worst spectral radius (below 1: stable)."""
        return max(self.radii(kp, kd))

    def stable(self, kp: np.ndarray, kd: np.ndarray) -> bool:
        """Margin below ``1 - MARGINAL``."""
        return self.margin(kp, kd) < 1.0 - MARGINAL

    def stable_scale(self, kp: np.ndarray, kd: np.ndarray, hi: float = 1e3,
                     tol: float = 1e-3, lo: float = 1e-3) -> float:
        """The stable bound of the gain scale along ``(kp, kd)``.

        Gains stable: the largest ``s >= 1`` with ``(a kp, a kd)`` stable for every ``a`` in
        ``[1, s]`` (their gain margin; a doubling scan, then bisection to ``tol``), ``inf``
        if stable up to ``hi``. Gains unstable: the largest stable scale below 1, 0 if none
        down to ``lo`` (no scale of these gains is stable at this rate).
        """
        kp, kd = np.asarray(kp, float), np.asarray(kd, float)

        def ok(s: float) -> bool:
            return self.stable(s * kp, s * kd)

        def bisect(a: float, b: float) -> float:  # stable at a, unstable at b
            while max(a, b) / min(a, b) > 1 + tol:
                m = math.sqrt(a * b)
                a, b = (m, b) if ok(m) else (a, m)
            return a

        if ok(1.0):
            s = 1.0
            while s < hi:
                if not ok(2.0 * s):
                    return bisect(s, 2.0 * s)
                s *= 2.0
            return math.inf
        s = 0.5
        while s >= lo:
            if ok(s):
                return bisect(s, 2.0 * s)
            s *= 0.5
        return 0.0


def stability_margin(arm: SoftArm, kp: Sequence[float], kd: Sequence[float], rate_hz: float,
                     configurations: Sequence[np.ndarray] | None = None,
                     plant: PlantModel = "exact", cutoff_hz: float | None = None) -> float:
    """Spectral radius of the linearised sampled loop (module docstring): model (16) about
    straight and bent equilibria, controller (17) with its one-tick hold, the estimator's
    backward-difference velocity (low-passed at ``cutoff_hz`` if given); worst over
    ``configurations`` (default :func:`default_configurations`). Below 1: stable.

    ``kp, kd`` (2n,) [N m/rad], [N m s/rad] are in the arm's coordinates, as
    :class:`~pcc_pin.control.PccController` takes them. The slow inertial modes of a soft arm
    put the radius near 1 at any rate (``exp(-T (beta + k_D) / (2 m))`` for a mode of inertia
    ``m``): it tells stable from unstable; the robustness figure is the gain margin
    (:func:`gain_margin`).

    Raises:
        InputError: a rate or cutoff not finite and > 0; ShapeError: gains not (2n,).
    """
    kp, kd = as_vector(kp, arm.nq, "kp"), as_vector(kd, arm.nq, "kd")
    return LoopModel(arm, rate_hz, configurations, plant, cutoff_hz).margin(kp, kd)


def gain_margin(arm: SoftArm, kp: Sequence[float], kd: Sequence[float], rate_hz: float,
                configurations: Sequence[np.ndarray] | None = None,
                plant: PlantModel = "exact", cutoff_hz: float | None = None) -> float:
    """The factor by which ``(kp, kd)`` may grow before the loop goes unstable (equivalently,
    by which the arm's real damping may fall below the model's); below 1 for unstable gains,
    0 if no scale of them is stable (:meth:`LoopModel.stable_scale`)."""
    kp, kd = as_vector(kp, arm.nq, "kp"), as_vector(kd, arm.nq, "kd")
    return LoopModel(arm, rate_hz, configurations, plant, cutoff_hz).stable_scale(kp, kd)
