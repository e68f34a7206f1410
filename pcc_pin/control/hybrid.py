"""Control of a soft arm carried by a rigid robot (:class:`~pcc_pin.model.hybrid.HybridArm`).

The controller (:class:`HybridController`) is computed torque on the rigid joints and (17) on
the segments, both on the coupled model with the coupling fed forward. With the reference
accelerations ``a = [qdd_r,d + Kp_r (q_r,d - q_r) + Kd_r (qd_r,d - qd_r), cdd_d]`` and the
hybrid's ``ff = B(q) a + C(q, qd) qd_d + G(q)`` (``HybridArm.feedforward``: the rigid rows carry
the arm's inertia and weight, the soft rows the flange's motion)::

    tau_r = ff_r,
    tau_a = A(c)^-1 (ff_s + K c_d + D cd_d + Kp(c) (c_d - c) + Kd(c) (cd_d - cd))     (17)

(the segments' gains, regularisation and checks are :class:`~pcc_pin.control.PccController`'s
for the arm). On the exact model the rigid error obeys ``e'' + Kd_r e' + Kp_r e = 0``; the
default ``Kp_r = w^2``, ``Kd_r = 2 w`` (critically damped) with ``w = 2 pi`` times
:data:`RIGID_BANDWIDTH` of the control rate, far below the rate (a sampled PD on a double
integrator needs ``w T << 1``: 0.13 at 1 kHz).

The tip (:class:`HybridPipeline`): the rigid joints follow their own reference; the arm's tip
follows a world target with :class:`~pcc_pin.control.ik.TipIK` run in the flange frame, on the
arm whose ``S_0`` sits at the mount (``HybridArm.soft``). The target is carried into that
moving frame along the flange's planned motion (``F = (R, o)``, velocity ``v``, ``omega``,
accelerations ``a``, ``alpha`` from the rigid reference, ``HybridArm.flange_motion``), with
``r = p - o``::

    p_f = R^T r,   p_f' = R^T (r' - omega x r),
    p_f'' = R^T (r'' - alpha x r - 2 omega x r' + omega x (omega x r)),

and the measured tip through the measured flange. Everything analytic.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..model.hybrid import HybridArm
from ..sim.hybrid_plant import HybridPlant
from ..validation import as_vector
from .controller import PccController
from .estimation import ConfigurationEstimator
from .gains import DEFAULT_RATE_HZ
from .ik import TipIK
from .loop import SimulatedClock, run_ticks
from .trajectories import Reference, blend

#: Natural frequency of the rigid joints' error dynamics, as a fraction of the control rate.
RIGID_BANDWIDTH = 0.02


def rigid_gains(n_joints: int, rate_hz: float = DEFAULT_RATE_HZ,
                bandwidth: float = RIGID_BANDWIDTH) -> tuple[np.ndarray, np.ndarray]:
    """``(Kp_r, Kd_r)`` (n,) [1/s^2], [1/s]: ``w^2`` and ``2 w``, ``w = 2 pi bandwidth rate_hz``
    (module docstring)."""
    if not 0.0 < rate_hz < math.inf or not 0.0 < bandwidth < 0.5:
        raise InputError(f"rate_hz must be > 0 [Hz] and bandwidth in (0, 0.5), got {rate_hz}, "
                         f"{bandwidth}")
    w = 2 * math.pi * bandwidth * rate_hz
    return np.full(n_joints, w * w), np.full(n_joints, 2.0 * w)


class HybridController:
    """Computed torque on the rigid joints, (17) on the segments, coupling fed forward.

    Args:
        hybrid: the model (its arm in any coordinates: the law runs in ``theta_xy``).
        kp_rigid, kd_rigid: rigid gains (n_rigid,) [1/s^2], [1/s]; default
            :func:`rigid_gains` at ``rate_hz``.
        soft: the arm's :class:`PccController` (gains, ``A^-1``); default built for
            ``rate_hz`` (its gains checked on the fixed-base arm).
        rate_hz: the control rate [Hz].
    """

    def __init__(self, hybrid: HybridArm, *, kp_rigid: Sequence[float] | None = None,
                 kd_rigid: Sequence[float] | None = None, soft: PccController | None = None,
                 rate_hz: float = DEFAULT_RATE_HZ) -> None:
        self.hybrid = hybrid.with_coordinates("theta_xy")
        nr = hybrid.n_rigid
        dkp, dkd = rigid_gains(nr, rate_hz)
        self.kp_rigid = dkp if kp_rigid is None else as_vector(kp_rigid, nr, "kp_rigid")
        self.kd_rigid = dkd if kd_rigid is None else as_vector(kd_rigid, nr, "kd_rigid")
        self.soft = soft or PccController(hybrid.arm, rate_hz=rate_hz)

    def torque(self, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray, dq_des: np.ndarray,
               ddq_des: np.ndarray) -> np.ndarray:
        """``[tau_r, tau_a]`` (nq,) from the measured and desired ``[q_r, c]`` (the soft part in
        ``theta_xy`` coordinates) and rates (module docstring)."""
        h, nr = self.hybrid, self.hybrid.n_rigid
        q, dq, q_des, dq_des, ddq_des = (as_vector(x, h.nq, k) for x, k in (
            (q, "q"), (dq, "dq"), (q_des, "q_des"), (dq_des, "dq_des"), (ddq_des, "ddq_des")))
        a = ddq_des.copy()
        a[:nr] += (self.kp_rigid * (q_des[:nr] - q[:nr])
                   + self.kd_rigid * (dq_des[:nr] - dq[:nr]))
        ff = h.feedforward(q, dq, dq_des, a)
        s = h.soft_rows
        c = q[s]
        u = ff[s] + self.soft.feedback(c, dq[s], q_des[s], dq_des[s])
        return np.concatenate([ff[:nr], self.soft.solve_actuation(c, u)])


def _in_flange(p: np.ndarray, dp: np.ndarray, ddp: np.ndarray, motion: tuple
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A world point's position, velocity, acceleration in the moving flange frame."""
    F, v, w, a, al = motion
    R, o = F[:3, :3], F[:3, 3]
    r, dr, ddr = p - o, dp - v, ddp - a
    return (R.T @ r, R.T @ (dr - np.cross(w, r)),
            R.T @ (ddr - np.cross(al, r) - 2.0 * np.cross(w, dr) + np.cross(w, np.cross(w, r))))


@dataclass
class HybridTick:
    """One tick: the hybrid state ``[q_r, c]`` measured and desired, tips [m], inputs."""

    q: np.ndarray
    dq: np.ndarray
    q_des: np.ndarray
    tip: np.ndarray
    tip_des: np.ndarray
    tau: np.ndarray


class HybridPipeline:
    """Rigid reference and soft tip target in, ``[tau_r, tau_a]`` out (module docstring).

    Args:
        hybrid: the model.
        rigid_reference: ``t -> (q_r, qd_r, qdd_r)`` of the rigid joints.
        tip_reference: ``t -> (p, dp, ddp)`` of the tip in the world [m].
        controller, ik, estimator: defaults built from ``hybrid`` (the IK on ``hybrid.soft``,
            in flange coordinates; the estimator on the world frames ``S_0 .. S_n``).
        blend_time: the target is reached from the initial tip over this time [s].
        rate_hz: the control rate [Hz].
    """

    def __init__(self, hybrid: HybridArm, rigid_reference: Reference, tip_reference: Reference,
                 *, controller: HybridController | None = None, ik: TipIK | None = None,
                 estimator: ConfigurationEstimator | None = None, blend_time: float = 1.0,
                 rate_hz: float = DEFAULT_RATE_HZ) -> None:
        self.hybrid = hybrid
        self.rigid_reference, self.tip_reference = rigid_reference, tip_reference
        self.controller = controller or HybridController(hybrid, rate_hz=rate_hz)
        self.ik = ik or TipIK(hybrid.soft)
        self.estimator = estimator or ConfigurationEstimator.for_arm(hybrid.arm)
        self.blend_time = float(blend_time)
        self._target: Reference | None = None
        self._t0: float | None = None
        self._t_prev = 0.0

    def tick(self, t: float, q_rigid: np.ndarray, dq_rigid: np.ndarray,
             frames: Sequence[np.ndarray]) -> HybridTick:
        """The rigid joints (encoders) and the arm's world frames seen at ``t`` [s]."""
        hy, est, ik = self.hybrid, self.estimator, self.ik
        est.update(t, frames)
        qr, dqr = as_vector(q_rigid, hy.n_rigid, "q_rigid"), as_vector(dq_rigid, hy.n_rigid,
                                                                         "dq_rigid")
        measured = hy.flange_motion(qr, dqr, np.zeros(hy.n_rigid))
        tip_f, vtip_f, _ = _in_flange(est.tip, est.tip_velocity, np.zeros(3), measured)
        if self._t0 is None:
            self._t0 = self._t_prev = t
            ik.reset(est.q)
            self._target = (blend(self.tip_reference, est.tip, self.blend_time)
                            if self.blend_time > 0 else self.tip_reference)
        dt, self._t_prev = t - self._t_prev, t
        tr = t - self._t0
        qr_d, dqr_d, ddqr_d = (np.asarray(x, float) for x in self.rigid_reference(tr))
        p, dp, ddp = (np.asarray(x, float) for x in self._target(tr))  # type: ignore[misc]
        pf, dpf, ddpf = _in_flange(p, dp, ddp, hy.flange_motion(qr_d, dqr_d, ddqr_d))
        if dt > 0:
            ik.update(dt, tip_f, pf, dpf, ddpf, vtip_f)
        c_des, dc_des, ddc = ik.c, ik.dc, (ik.ddc if dt > 0 else np.zeros(hy.arm.nq))
        q = np.concatenate([qr, est.c])
        dq = np.concatenate([dqr, est.dc])
        q_des = np.concatenate([qr_d, c_des])
        tau = self.controller.torque(q, dq, q_des, np.concatenate([dqr_d, dc_des]),
                                     np.concatenate([ddqr_d, ddc]))
        return HybridTick(q, dq, q_des, est.tip.copy(), p, tau)


@dataclass
class HybridLog:
    """Per tick: time [s], ``q = [q_r, c]``, tips [m], inputs ``[tau_r, tau_a]``, the flange's
    world position [m]."""

    t: np.ndarray
    q: np.ndarray
    q_des: np.ndarray
    tip: np.ndarray
    tip_des: np.ndarray
    tau: np.ndarray
    flange: np.ndarray

    @property
    def tip_error(self) -> np.ndarray:
        """``|tip - tip_des|`` per tick [m]."""
        return np.linalg.norm(self.tip - self.tip_des, axis=1)


class _HybridRig:
    """The hybrid plant as the loop's rig: frames, encoders, joint torques and moments."""

    def __init__(self, plant: HybridPlant) -> None:
        self.plant = plant

    def read(self, now: float) -> tuple[float, None, list[np.ndarray]]:
        return now, None, self.plant.frames()

    def command(self, now: float, tick: HybridTick) -> tuple[HybridTick, np.ndarray]:
        return tick, tick.tau

    def send(self, now: float, tau: np.ndarray) -> None:
        self.plant.apply(tau)

    def step(self, dt: float) -> None:
        self.plant.step(dt)


class _WithEncoders:
    """The hybrid pipeline as the loop's: the rigid joints read off the plant (encoders)."""

    def __init__(self, pipeline: HybridPipeline, plant: HybridPlant) -> None:
        self.pipeline, self.plant, self.nr = pipeline, plant, pipeline.hybrid.n_rigid

    def tick(self, t: float, frames: Sequence[np.ndarray], stamp: float | None = None
             ) -> HybridTick:
        self.flange = frames[0][:3, 3]
        return self.pipeline.tick(t, self.plant.q[:self.nr], self.plant.v[:self.nr], frames)


class _HybridRows:
    def __init__(self, encoders: _WithEncoders, n: int,
                 progress: Callable[[int, int], object] | None) -> None:
        self.encoders, self.n, self.progress = encoders, n, progress
        self.rows: dict[str, list] = {k: [] for k in ("t", "q", "q_des", "tip", "tip_des",
                                                      "tau", "flange")}

    def add(self, t: float, tick: HybridTick, command: object) -> None:
        for key, val in (("t", t), ("q", tick.q), ("q_des", tick.q_des), ("tip", tick.tip),
                         ("tip_des", tick.tip_des), ("tau", tick.tau),
                         ("flange", self.encoders.flange)):
            self.rows[key].append(val)
        if self.progress is not None:
            self.progress(len(self.rows["t"]), self.n)


def run_hybrid(plant: HybridPlant, pipeline: HybridPipeline, duration: float,
               rate_hz: float = DEFAULT_RATE_HZ,
               progress: Callable[[int, int], object] | None = None) -> HybridLog:
    """Run a :class:`~pcc_pin.sim.hybrid_plant.HybridPlant` (or anything with its ``q``,
    ``v``, ``frames()``, ``apply``, ``step``) under ``pipeline`` for ``duration`` [s] at
    ``rate_hz`` [Hz] on the one control loop (:func:`~pcc_pin.control.loop.run_ticks`):
    read, tick, log, apply, step ``1 / rate_hz``."""
    if not (0 < duration < math.inf and 0 < rate_hz < math.inf):
        raise InputError(f"duration and rate_hz must be finite and > 0, got {duration}, "
                         f"{rate_hz}")
    n = int(round(duration * rate_hz))
    encoders = _WithEncoders(pipeline, plant)
    rows = _HybridRows(encoders, n, progress)
    run_ticks(encoders, _HybridRig(plant), SimulatedClock(rate_hz, n),  # type: ignore[arg-type]
              rows)
    return HybridLog(**{k: np.array(v) for k, v in rows.rows.items()})
