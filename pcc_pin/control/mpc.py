"""Model-predictive control of the tip with crocoddyl (the optional extra ``[ocp]``).

The model (:func:`action_model`) is a discrete crocoddyl action of node length ``h``: from
``x = (q, v)`` under segment moments ``u`` (theta_xy coordinates),

    (B + h D + h^2 K) a = A(q) u - C(q, v) v - G(q) - K (q + h v) - D v
    v+ = v + h a,   q+ = q + h v+

i.e. backward Euler in the springs and the damping, explicit in Coriolis, gravity and the
actuation (``ArmState.forward_dynamics(u, h)``). Why not crocoddyl's own integrators of (16):
they are explicit, and the point-mass arm is stiff (its linearisation reaches -1e7 1/s on the
Sec. VI arm: explicit Euler would need h < 2e-7 s). Why not the plant's trapezoidal or
Rosenbrock step: as an MPC model at 20 ms nodes the trapezoid trusts the measured velocity of
modes that die out within a millisecond and the loop oscillated (research notes); backward
Euler is L-stable and only the momentum ``B v`` carries the old velocity. Its derivatives are
exact (``ArmState.forward_dynamics_derivatives(u, h)``: one ``computeRNEADerivatives``).

Cost of a running node (times ``h``, crocoddyl's convention; the terminal node unscaled)::

    l = 1/2 [w_p |p(q) - p_ref|^2 + w_q |q - q_rest|^2 + w_v |v|^2 + w_u |u|^2]

with the Gauss-Newton Hessian ``w_p J^T J`` of the tip term; with a ``scene``, each pair of a
tube ball and an obstacle closer than the ``margin`` adds ``w_o (margin - d_k)^2 / 2``
(``d_k`` and its Jacobian ``n_k^T J_p,k`` from :func:`~pcc_pin.control.clearance.clearances`,
Gauss-Newton Hessian ``w_o J_d^T J_d``): an exterior penalty, stiff enough that the plan
enters the margin by a fraction of a millimetre where the target asks for it (a band
beyond the margin would keep targets at the margin out of reach); moment bounds through
crocoddyl's
``u_lb``/``u_ub`` (``SolverBoxFDDP``). :class:`TipMPC` runs it receding-horizon behind the
interface of :class:`~pcc_pin.control.pipeline.ControlPipeline` (``tick(t, frames) -> Tick``),
so ``run_closed_loop(plant, arm, reference, T, pipeline=TipMPC(arm, reference))`` works.
crocoddyl is imported on first use (``pip install 'pcc-pin[ocp]'``).

A twisting arm (``SoftArm(..., twist=True)``): the state holds each segment's ``psi`` and its
rate, the input ``u`` only the bending pairs (:func:`actuated_index`; ``A``'s psi columns are
zero), so the plan moves the passive twist through the model's swing-twist coupling over the
horizon instead of leaving it to a static tip IK; its tip references are offset-free
(:class:`TipMPC`'s ``offset_free``: the model's "arc, then ``Rz(psi)``" misses a link chain's
tip at strong bends and twists). README, "Arms that twist", has the figures.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ParameterError, PccPinError
from ..model.arm import SoftArm
from .estimation import ConfigurationEstimator
from .pipeline import Tick, reference_kind
from .trajectories import Reference, blend

#: Node length = re-solve period [s]: the tracking error from discretising the plan grows as
#: dt^2 (0.11 mm RMS at 20 ms, 0.03 mm at 10 ms on the Sec. VI lemniscate), the solve time as
#: 1/dt; 20 ms keeps a one-iteration re-solve well inside its period.
NODE_TIME = 0.02
#: Prediction horizon [s]: tracking was the same from 0.3 to 0.5 s on the Sec. VI arm (its
#: slowest open-loop time constant is ~1.2 s, but the tip term drives the plan, not the decay).
HORIZON = 0.5


class MissingDependencyError(PccPinError, ImportError):
    """An optional dependency is not installed; the message says which extra to install."""


@functools.cache
def _crocoddyl():  # noqa: ANN202 - the module
    try:
        import crocoddyl
    except ImportError as exc:
        raise MissingDependencyError("model-predictive control needs crocoddyl: "
                                     "pip install 'pcc-pin[ocp]'") from exc
    return crocoddyl


@dataclass(frozen=True)
class MpcWeights:
    """Cost weights, each ``1/scale^2``: the deviation that costs as much as the others'.

    Attributes:
        position: tip [1/m^2]; default ``1/(0.01 L)^2`` (1 % of the arm's length ``L``).
        moment: ``u`` [1/(N m)^2]; default ``1/(2 tau_g)^2``, ``tau_g`` the gravity moment at
            the base of the arm held horizontal (``sum_i mu_i g (i - 1/2) L_i``).
        configuration, velocity: priors [1/rad^2], [s^2/rad^2] that pick the redundant motion
            and keep the Hessian positive definite: 1e-3 (scales of ~30 rad, rad/s, far from
            competing with the tip term).
        terminal_position: tip weight of the terminal node [1/m^2] (default ``position``).
        obstacle: the clearance penalty's ``w_o`` [1/m^2] (default 1e4 ``position``: a
            millimetre into the margin costs as much as 10 cm of tip error).
    """

    position: float
    moment: float
    configuration: float = 1e-3
    velocity: float = 1e-3
    terminal_position: float | None = None
    obstacle: float | None = None

    @classmethod
    def for_arm(cls, arm: SoftArm, **changes: float) -> MpcWeights:
        """The defaults above for ``arm``."""
        L = float(arm.lengths.sum())
        g = float(np.linalg.norm(arm.gravity_vector))
        lever = np.cumsum(arm.lengths) - 0.5 * arm.lengths
        tau_g = max(g * float(arm.masses @ lever), 1e-3)
        base = dict(position=1.0 / (0.01 * L) ** 2, moment=1.0 / (2.0 * tau_g) ** 2,
                    obstacle=1e4 / (0.01 * L) ** 2)
        base.update(changes)
        return cls(**base)  # type: ignore[arg-type]


def actuated_index(arm: SoftArm) -> np.ndarray:
    """The entries of ``tau_a`` the MPC's input ``u`` holds: all but a twisting arm's psi
    (its chambers do not twist: ``A``'s psi columns are zero), in ``q``'s order."""
    return np.setdiff1d(np.arange(arm.nq), arm.layout.twist_index)


def _moments(nq: int, act: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``tau_a`` (nq,) [N m] of the input ``u`` at the entries ``act``
    (:func:`actuated_index`), zero on the passive twists."""
    tau = np.zeros(nq)
    tau[act] = u
    return tau


@functools.cache
def _model_class() -> type:
    """The crocoddyl action model class (defined once crocoddyl is imported)."""
    croc = _crocoddyl()

    class SoftArmActionModel(croc.ActionModelAbstract):
        """One node of :func:`action_model` (module docstring)."""

        def __init__(self, arm: SoftArm, dt: float, weights: MpcWeights,
                     tau_max: float | None, terminal: bool) -> None:
            m, act = arm.nq, actuated_index(arm)
            croc.ActionModelAbstract.__init__(self, croc.StateVector(2 * m), act.size, 1)
            self.arm, self.m, self.h, self.w, self.terminal = arm, m, float(dt), weights, terminal
            self.act = act
            self.p_ref = np.zeros(3)
            self.q_rest = np.zeros(m)
            self.scene, self.margin = None, 0.0
            if tau_max is not None:
                nu = act.size
                self.u_lb, self.u_ub = np.full(nu, -float(tau_max)), np.full(nu, float(tau_max))

        def createData(self):  # noqa: ANN202, N802 - crocoddyl's name
            data = croc.ActionDataAbstract(self)
            data.key = data.state = data.obstacle = None
            return data

        def _state(self, data, x: np.ndarray, u: np.ndarray | None):  # noqa: ANN001, ANN202
            """The ArmState at ``x`` (kept in ``data`` for the calls at the same point)."""
            key = (x.tobytes(), None if u is None else u.tobytes(), self.p_ref.tobytes())
            if data.key != key:
                data.key, data.state = key, self.arm.evaluate(x[: self.m], x[self.m:])
                data.fresh = True
            return data.state

        def calc(self, data, x, u=None):  # noqa: ANN001, ANN201
            m, h, w = self.m, self.h, self.w
            x = np.asarray(x)
            terminal = self.terminal or u is None
            u = None if terminal else np.asarray(u)
            s = self._state(data, x, u)
            if not data.fresh:
                return  # FDDP recomputes the accepted point: xnext and cost are still set
            data.fresh = False
            q, v = x[:m], x[m:]
            if terminal:
                data.xnext = x
            else:
                vn = v + h * s.forward_dynamics(_moments(m, self.act, u), h)
                data.xnext = np.concatenate([q + h * vn, vn])
            e, dq = s.tip - self.p_ref, q - self.q_rest
            wp = w.position if not terminal or w.terminal_position is None \
                else w.terminal_position
            cost = 0.5 * (wp * e @ e + w.configuration * dq @ dq + w.velocity * v @ v)
            data.obstacle = None
            if self.scene is not None:
                from .clearance import clearances

                d, Jd = clearances(self.arm, self.scene, q, self.margin)
                on = d < self.margin
                data.obstacle = (self.margin - d[on], Jd[on])
                cost += 0.5 * w.obstacle * float(data.obstacle[0] @ data.obstacle[0])
            data.cost = cost if terminal else h * (cost + 0.5 * w.moment * u @ u)

        def calcDiff(self, data, x, u=None):  # noqa: ANN001, ANN201, N802
            m, h, w = self.m, self.h, self.w
            x = np.asarray(x)
            terminal = self.terminal or u is None
            u = None if terminal else np.asarray(u)
            s = self._state(data, x, u)
            if data.fresh:
                self.calc(data, x, u)
            q, v = x[:m], x[m:]
            wp = w.position if not terminal or w.terminal_position is None \
                else w.terminal_position
            scale = 1.0 if terminal else h
            J = s.J
            Lx = np.concatenate([wp * J.T @ (s.tip - self.p_ref)
                                 + w.configuration * (q - self.q_rest), w.velocity * v])
            Lxx = np.zeros((2 * m, 2 * m))
            Lxx[:m, :m] = wp * J.T @ J
            Lxx[np.arange(m), np.arange(m)] += w.configuration
            Lxx[np.arange(m, 2 * m), np.arange(m, 2 * m)] += w.velocity
            if data.obstacle is not None and data.obstacle[0].size:
                gap, Jd = data.obstacle
                Lx[:m] -= w.obstacle * Jd.T @ gap
                Lxx[:m, :m] += w.obstacle * Jd.T @ Jd
            data.Lx, data.Lxx = scale * Lx, scale * Lxx
            if terminal:
                return
            data.Lu, data.Luu = h * w.moment * u, h * w.moment * np.eye(u.size)
            # d a / d(q, v, tau_a)
            fq, fv, fu = s.forward_dynamics_derivatives(_moments(m, self.act, u), h)
            fu = fu[:, self.act]
            Fx = np.empty((2 * m, 2 * m))
            Fx[m:, :m], Fx[m:, m:] = h * fq, h * fv
            Fx[m:, m:] += np.eye(m)
            Fx[:m] = h * Fx[m:]
            Fx[:m, :m] += np.eye(m)
            Fu = np.concatenate([h * h * fu, h * fu])
            data.Fx, data.Fu = Fx, Fu

    return SoftArmActionModel


def action_model(arm: SoftArm, dt: float, weights: MpcWeights | None = None,
                 tau_max: float | None = None, terminal: bool = False):  # noqa: ANN201
    """A crocoddyl ``ActionModelAbstract`` of one node of length ``dt`` [s] (module doc).

    The state is ``(c, c')``, the curvature vectors and their rates, whatever ``arm``'s
    coordinates (the model is ``arm.with_coordinates("theta_xy")``: no singularity at the
    straight start). The input ``u`` is ``tau_a`` at :func:`actuated_index` (a twisting
    arm's psi is passive: ``u`` holds the bending pairs, ``Fu`` their columns). Attributes
    ``p_ref`` (3,) [m] and ``q_rest`` (nq, curvature vectors) are set per solve;
    ``tau_max`` [N m] bounds every input component.
    """
    arm = arm.with_coordinates("theta_xy")
    if not 0 < dt < math.inf:
        raise ParameterError(f"dt must be a finite number > 0 [s], got {dt}")
    w = MpcWeights.for_arm(arm) if weights is None else weights
    return _model_class()(arm, dt, w, tau_max, terminal)


class TipMPC:
    """Receding-horizon MPC of a tip reference: ``tick(t, frames) -> Tick`` at the control
    rate, like :class:`~pcc_pin.control.pipeline.ControlPipeline`.

    Each tick: the estimator's ``(q, qd)`` (theta_xy, from the frames); at every node
    boundary (every ``dt``) a warm-started re-solve from that state (the last plan shifted by
    a node, ``iters`` iterations of ``SolverBoxFDDP``; the first tick solves cold, up to 100);
    in between, the plan's first moment with its Riccati feedback
    ``u = us[0] - K[0] (x - x_plan(t))`` (``x_plan`` interpolated between the plan's first
    two states), clipped to ``tau_max``.

    Args:
        arm: the model (any coordinates; the MPC runs in theta_xy, the ticks report the
            arm's own); its base must be the plant's ``S_0``.
        reference: ``t -> (p, dp, ddp)`` of the tip [m] (blended in from the first measured
            tip over ``blend_time`` [s], as the pipeline does).
        dt, horizon: node length [s] and prediction horizon [s] (:data:`NODE_TIME`,
            :data:`HORIZON`).
        iters: solver iterations per re-solve.
        weights: :class:`MpcWeights` (default :meth:`MpcWeights.for_arm`).
        tau_max: bound on every moment component [N m] (None: unbounded).
        feedback: apply the Riccati feedback between re-solves (else hold ``us[0]``).
        estimator: default a theta_xy :class:`ConfigurationEstimator` (noise-free frames;
            keeping the twist for a twisting arm).
        offset_free: each re-solve shifts the tip references by the measured tip less the
            model's tip at the estimated state (``p_ref - (p - p(c))``, held over the
            horizon), so a model whose kinematics miss the plant's (a twisting link chain
            against "arc, then ``Rz(psi)``") tracks the measured tip; default: for a twisting
            arm.
        scene, margin: obstacles (a :class:`~pcc_pin.sim.scene.Scene`) the plan keeps the
            tube ``margin`` [m] from (the penalty of the module docstring).
        posture: a configuration reference ``t -> (c, dc, ddc)`` (theta_xy) each node's
            ``q_rest`` follows (default straight), e.g. the postures of
            :func:`~pcc_pin.control.clearance.clear_path`: the plan's prior around an
            obstacle, weighted by ``weights.configuration``.

    Attributes:
        solve_times: wall time of every re-solve [s] (the cold one excluded).
    """

    def __init__(self, arm: SoftArm, reference: Reference, *, dt: float = NODE_TIME,
                 horizon: float = HORIZON, iters: int = 1, weights: MpcWeights | None = None,
                 tau_max: float | None = None, blend_time: float = 5.0, feedback: bool = True,
                 estimator: ConfigurationEstimator | None = None, scene: object = None,
                 margin: float = 0.02, posture: Reference | None = None,
                 offset_free: bool | None = None) -> None:
        croc = _crocoddyl()
        if reference_kind(reference, arm) != "tip":
            raise InputError("TipMPC tracks tip references: reference(t) must return (3,) "
                             "arrays")
        if not (0 < dt < math.inf and dt <= horizon < math.inf):
            raise ParameterError(f"dt and horizon must be finite, 0 < dt <= horizon [s], got "
                                 f"{dt}, {horizon}")
        self.arm = arm
        self.model_arm = arm.with_coordinates("theta_xy")
        self.reference = reference
        self.dt, self.iters, self.feedback = float(dt), int(iters), bool(feedback)
        self.blend_time, self.tau_max = float(blend_time), tau_max
        self.posture = posture
        self.offset_free = arm.twist if offset_free is None else bool(offset_free)
        self._offset = np.zeros(3)
        self.nodes = max(1, round(horizon / dt))
        w = MpcWeights.for_arm(self.model_arm) if weights is None else weights
        self.running = [action_model(self.model_arm, dt, w, tau_max)
                        for _ in range(self.nodes)]
        self.terminal = action_model(self.model_arm, dt, w, None, terminal=True)
        if scene is not None:
            if not 0.0 < margin < math.inf:
                raise ParameterError(f"margin must be finite and > 0 [m], got {margin}")
            for node in (*self.running, self.terminal):
                node.scene, node.margin = scene, float(margin)
        m = arm.nq
        self.act = actuated_index(arm)
        self.problem = croc.ShootingProblem(np.zeros(2 * m), self.running, self.terminal)
        self.solver = croc.SolverBoxFDDP(self.problem)
        self.estimator = estimator or ConfigurationEstimator(arm.n_segments, "theta_xy",
                                                             twist=arm.twist)
        self.solve_times: list[float] = []
        self._t0: float | None = None
        self._target: Reference = reference
        self._plan: tuple[np.ndarray, ...] | None = None
        self._t_solve = -math.inf

    def _set_references(self, t: float) -> None:
        for k, node in enumerate((*self.running, self.terminal)):
            node.p_ref = np.asarray(self._target(t + k * self.dt)[0], float) - self._offset
            if self.posture is not None:
                node.q_rest = np.asarray(self.posture(t + k * self.dt)[0], float)

    def _solve(self, x: np.ndarray, t: float, cold: bool) -> None:
        s = self.solver
        if self.offset_free:
            self._offset = self.estimator.tip - self.model_arm.tip(x[: self.arm.nq])
        self.problem.x0 = x
        self._set_references(t)
        if cold:
            xs, us = [x] * (self.nodes + 1), [np.zeros(self.act.size)] * self.nodes
            s.solve(xs, us, 100, False)
        else:  # the last plan shifted by one node, from the measured state
            xs = [x] + list(s.xs[2:]) + [s.xs[-1]]
            us = list(s.us[1:]) + [s.us[-1]]
            start = time.perf_counter()
            s.solve(xs, us, self.iters, False)
            self.solve_times.append(time.perf_counter() - start)
        self._plan = (np.array(s.us[0]), np.array(s.K[0]), np.array(s.xs[0]),
                      np.array(s.xs[1]))
        self._t_solve = t

    def tick(self, t: float, frames: Sequence[np.ndarray], stamp: float | None = None) -> Tick:
        """Frames seen at ``t`` [s] -> moments (``stamp``: the frames' own clock)."""
        c, dc = self.estimator.update(t if stamp is None else stamp, frames)
        tip = self.estimator.tip
        x = np.concatenate([c, dc])
        if self._t0 is None:
            self.arm.check_base(frames[0], "the plant")
            self._t0 = t
            if self.blend_time > 0:
                self._target = blend(self.reference, tip, self.blend_time)
            self._solve(x, 0.0, cold=True)
        tr = t - self._t0
        if tr - self._t_solve >= self.dt - 1e-9:
            self._solve(x, tr, cold=False)
        us0, K0, xa, xb = self._plan  # type: ignore[misc]
        s = min(max((tr - self._t_solve) / self.dt, 0.0), 1.0)
        x_plan = (1.0 - s) * xa + s * xb
        u = us0 - K0 @ (x - x_plan) if self.feedback else us0.copy()
        if self.tau_max is not None:
            u = np.clip(u, -self.tau_max, self.tau_max)
        m = self.arm.nq
        tau = _moments(m, self.act, u)
        chart = self.arm.chart
        q, dq = chart.from_curvature(c, dc, previous=None)
        q_des, dq_des = chart.from_curvature(x_plan[:m], x_plan[m:], previous=q)
        ddq_des = chart.from_curvature(x_plan[:m], x_plan[m:], (xb[m:] - xa[m:]) / self.dt,
                                       previous=q)[2]
        return Tick(q, dq, q_des, dq_des, ddq_des, tip, np.asarray(self._target(tr)[0], float),
                    tau)
