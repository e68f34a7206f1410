"""One soft arm as a gymnasium environment: a plant stepped at the control rate, seen through
motion-capture frames and the package's estimator, driven by moments or chamber pressures.

A step of ``dt = 1 / rate_hz`` [s]: the action becomes the segment moments ``tau_a`` (below),
the plant integrates ``dt`` in steps of at most ``plant_step`` [s], its frames ``S_0..S_n`` get
the measurement noise, wait ``latency`` ticks, and go to the estimator (the residual mode's
default controller, :class:`~pcc_pin.control.pipeline.ControlPipeline`, runs on the same frames
and the same estimator, exactly as in :func:`~pcc_pin.control.closed_loop.run_closed_loop`).

Actions (``action=``, chosen at construction):

* ``"moments"``: ``tau_a`` [N m] (2n,), x/y in ``S_{i-1}``, within ``+-tau_max,i``
  (:func:`~pcc_pin.envs.arms.moment_bound`): an ideal actuator. With random arms the action
  space is the bound of the ranges' top (:func:`~pcc_pin.envs.arms.ranges_bound`) and the
  plant holds the action clipped to the episode's arm's own bound.
* ``"pressures"``: chamber pressures ``p`` [bar] (n_chambers,) of the chamber layout, within
  ``[p_min + bias, p_max]``; the plant holds ``tau_a = M p`` (``ChamberLayout.moments``).

With ``residual=True`` the action is added to the default controller's command (eq. 17 with
the tip IK, gains of :func:`~pcc_pin.control.gains.default_gains` at ``rate_hz``): moments
``tau_a = tau_17 + a`` (not clipped: the ideal actuator of the default controller's own
closed loop), pressures ``p = clip(allocate(tau_17) + a, p_lo, p_max)`` (the hardware loop's
allocation, ``ChamberLayout.allocate``, and the valves' range); the action space is
``+-tau_max`` [N m] or ``+-(p_max - p_lo)`` [bar]. A zero action is the default controller:
in moments mode exactly ``run_closed_loop``'s run (``tests/test_envs.py``).

Plant step (``plant_method=``, the ``"pcc"`` plant's ``PCCPlant(method=...)``): ``"ra34pw2"``
(default) or ``"ros2"``, both under the plant's error control (``STEP_TOLERANCE``). At 100
Hz with 1 ms steps, against RA34PW2 at 0.1 ms steps, the largest tip deviation over 2 s
``track`` episodes of the paper arm and of random 3-segment arms (the zero residual, and random
moments at 0.3 of the bound; 2 seeds each) was 2-4 um in 6 of 8 episodes with ROS2, 13 um and
0.24 mm in the two of a random arm under random moments (RA34PW2: 3-15 um in all 8;
``scripts/env_plant_accuracy.py``). Where a period passes in one step (smooth
actions) ROS2 is the faster, 1.4-1.5x in moments mode; where the action jumps every tick
(random actions, a fresh policy's exploration) its error control takes ~5x the steps and it
is ~3x slower than ``"ra34pw2"`` (README, loaded machine). With ``"ra34pw2"`` under error
control the plant's steps reuse the inertial derivatives of the last step that computed
them, from tick to tick, while every estimate since is far below the tolerance
(``plant_reuse_derivatives``, by default on there: ``PCCPlant``'s ``reuse_derivatives``,
``REUSE_BELOW``): 1.17-1.37x faster where a period passes in 1 ms steps (refreshed every
tick; carried across ticks ~1.06x more), 0.96-1.10x under random moments, the tip as
near the reference as without (README).

With ``plant_fixed_step=True`` the plant crosses each period in equal steps of at most
``plant_step`` (``PCCPlant``'s ``fixed_step``), and with ``plant_reuse_derivatives=True`` a
period's later steps reuse its first one's inertial derivatives; ``"ros2"`` with both is the
fastest: 2.0-2.8x the default's env steps under zero actions, its plant ~8x faster under random
moments (README, loaded machine). Under the default controller (the zero residual) the tip
stayed within 0.003-0.04 mm (RA34PW2) and 0.008-0.08 mm (ROS2, with or without the reuse) of
the reference in those episodes; but under random moments it went 0.16-0.17 m (RA34PW2) and
0.35-0.41 m (ROS2) astray on the 0.33 m paper arm, and the ROS2 step blew up on 13 of 20 random
arms (RA34PW2 fixed: 2; error control: none): a jump of the moments needs the smaller steps the
error control takes (~4 a millisecond there). **For smooth actions only** (a trained policy, a
residual near zero), not for a fresh policy's exploration.

Observation (float64, in ``S_0``'s frame so that a hanging and a standing arm read alike):
``[c (2n) [rad], dc (2n) [rad/s], tip (3) [m], target (3) [m], target velocity (3) [m/s],
gravity direction (3) [1]]``: the estimator's curvature vectors and their rates, the tip seen
in the frames, relative to ``S_0``'s origin; the target unblended; ``g / |g|``.

Reward per step [m]: ``-|tip - x_d(t)| - w_u mean(a_n^2)`` with the true tip (the plant's, not
the noisy one), ``w_u = effort_weight`` [m] and ``a_n`` the action over its half-range. An
episode ends after ``duration`` [s] (``truncated``) or on divergence (``terminated``): the
plant's ``DivergenceError``, a non-finite state, the tip farther than twice the arm's length
from ``S_0``, a segment seen bent beyond :data:`BEND_LIMIT`, or (residual) a default command
beyond ``max_moment``. Then ``info["diverged"]``
holds the reason and the reward is ``-2 L`` [m] for every step left (as if the tip had stayed
as far as the envelope for the rest of the episode: ending early never pays).
"""

from __future__ import annotations

import math
from collections import deque

import gymnasium as gym
import numpy as np
import pinocchio as pin

from ..control.controller import PccController
from ..control.estimation import ConfigurationEstimator
from ..control.ik import TipIK
from ..control.pipeline import ControlPipeline
from ..errors import DivergenceError, InputError, NonFiniteError, ShapeError
from ..hardware.valves import ChamberLayout
from ..model.arm import SoftArm
from ..studies.grids import ArmRanges
from ..validation import all_finite
from .arms import ArmSource, default_layout, moment_bound, paper_controller, ranges_bound
from .tasks import TASKS, Reach, Track

ACTIONS = ("moments", "pressures")

#: An episode ends when a segment is seen bent beyond this [rad]: the frames' reading is
#: exact for bends below pi only (``control.estimation``), and beyond it the plant is far
#: outside any controller's range (the IK's limit is 3 pi / 4).
BEND_LIMIT = 0.9 * math.pi
_MAX = np.maximum.reduce  # ndarray.max without its Python-level wrapper
_NOT_FINITE = "the plant's frames are not finite"


class SoftArmEnv(gym.Env):
    """A soft arm reaching or tracking tip targets (module docstring).

    Args:
        task: ``"reach"``, ``"track"`` or a :class:`~pcc_pin.envs.tasks.Reach` /
            :class:`~pcc_pin.envs.tasks.Track`.
        arm: a preset name, a :class:`SoftArm` (fixed) or an :class:`ArmRanges` with a fixed
            segment count (a new arm each episode).
        plant: ``"pcc"`` or ``"discretized"``; ``links_per_segment`` of the latter.
        plant_method: the step of the ``"pcc"`` plant (``PCCPlant``'s ``method``):
            ``"ra34pw2"`` (default: the faster under actions that jump every tick, as a
            policy's exploration does, and the more accurate) or ``"ros2"`` (the faster
            where a period passes in one 1 ms step: smooth actions); module docstring for
            the accuracy and speed of each.
        plant_fixed_step: the ``"pcc"`` plant crosses each period in equal steps of at most
            ``plant_step`` (``ceil(period / plant_step)`` of them), without error control
            (module docstring: for smooth actions only); with ``"discretized"`` refused.
        plant_reuse_derivatives: the ``"pcc"`` plant's ``reuse_derivatives`` (steps reuse
            an earlier one's inertial derivatives; module docstring); with
            ``"discretized"`` refused; None (default): on for the ``"pcc"`` plant's
            ``"ra34pw2"`` under error control (where it was measured as accurate as without;
            ``False`` gives the step before), off otherwise.
        action: ``"moments"`` or ``"pressures"``; ``residual``: on top of eq. (17).
        rate_hz: control rate [Hz]; ``plant_step``: the plant's largest step [s].
        duration: episode length [s].
        layout: the chamber layout (default :func:`~pcc_pin.envs.arms.default_layout` of each
            episode's arm).
        position_noise: standard deviation of the frames' position noise [m];
            ``angle_noise``: of their rotation noise [rad] (a rotation ``exp(w)``,
            ``w ~ N(0, angle_noise^2 I_3)``), on ``S_1..S_n``.
        latency: the frames reach the estimator this many control ticks late.
        effort_weight: ``w_u`` [m] of the reward.
        blend_time: the residual controller's blend from the initial tip [s] (default a
            third of the episode).
        max_moment: residual mode: a default command beyond this [N m] ends the episode.
    """

    metadata = {"render_modes": []}

    def __init__(self, task: str | Reach | Track = "reach", *,
                 arm: str | SoftArm | ArmRanges = "katzschmann2019", plant: str = "pcc",
                 action: str = "moments", residual: bool = False, rate_hz: float = 100.0,
                 plant_step: float = 1e-3, duration: float = 3.0,
                 layout: ChamberLayout | None = None, position_noise: float = 0.0,
                 angle_noise: float = 0.0, latency: int = 0, links_per_segment: int = 6,
                 effort_weight: float = 0.0, blend_time: float | None = None,
                 max_moment: float = 100.0, plant_method: str = "ra34pw2",
                 plant_fixed_step: bool = False,
                 plant_reuse_derivatives: bool | None = None) -> None:
        if isinstance(task, str):
            if task not in TASKS:
                raise InputError(f"task must be one of {sorted(TASKS)}, got {task!r}")
            task = TASKS[task]()
        if action not in ACTIONS:
            raise InputError(f"action must be one of {ACTIONS}, got {action!r}")
        for name, v in (("rate_hz", rate_hz), ("plant_step", plant_step),
                        ("duration", duration), ("max_moment", max_moment)):
            if not 0.0 < v < math.inf:
                raise InputError(f"{name} must be finite and > 0, got {v}")
        for name, v in (("position_noise", position_noise), ("angle_noise", angle_noise),
                        ("effort_weight", effort_weight)):
            if not 0.0 <= v < math.inf:
                raise InputError(f"{name} must be finite and >= 0, got {v}")
        if isinstance(latency, bool) or not isinstance(latency, int) or latency < 0:
            raise InputError(f"latency must be an integer >= 0 [ticks], got {latency!r}")
        self.n_ticks = int(round(duration * rate_hz))
        if self.n_ticks < 1:
            raise InputError(f"duration {duration} s at {rate_hz} Hz is less than one tick")
        self.task = task
        if plant_reuse_derivatives is None:
            plant_reuse_derivatives = (plant == "pcc" and plant_method == "ra34pw2"
                                       and not plant_fixed_step)
        self.source = ArmSource(arm, plant, links_per_segment, plant_method,
                                bool(plant_fixed_step), bool(plant_reuse_derivatives))
        self.action_mode, self.residual = action, bool(residual)
        self.rate_hz, self.dt, self.plant_step = float(rate_hz), 1.0 / rate_hz, float(plant_step)
        self.duration = float(duration)
        self.position_noise, self.angle_noise = float(position_noise), float(angle_noise)
        self.latency, self.effort_weight = latency, float(effort_weight)
        self.blend_time = duration / 3.0 if blend_time is None else float(blend_time)
        self.max_moment = float(max_moment)
        self._fixed_layout = layout
        nominal = self.source.nominal()
        n = nominal.n_segments
        if layout is not None and layout.n_segments != n:
            raise InputError(f"layout has {layout.n_segments} segments, the arm {n}")
        if layout is not None and layout.rows != 2:
            raise InputError("layout must allocate bending moments only (no axial_gain)")
        self.n_segments = n
        self.tau_max = np.repeat(ranges_bound(self.source.arm) if self.source.randomised
                                 else moment_bound(nominal), 2)
        lay = layout or default_layout(nominal)
        self._p_lo, self._p_max, n_ch = lay.p_lo, lay.p_max, lay.n_chambers
        if action == "moments":
            hi = self.tau_max
            lo = -hi
        elif residual:
            hi = np.full(n_ch, self._p_max - self._p_lo)
            lo = -hi
        else:
            lo, hi = np.full(n_ch, self._p_lo), np.full(n_ch, self._p_max)
        self.action_space = gym.spaces.Box(lo, hi, dtype=np.float64)
        self._a_lo, self._a_hi = self.action_space.low.copy(), self.action_space.high.copy()
        self._a_mid, self._a_half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (4 * n + 12,), np.float64)
        # the observation's parts: c, dc, tip, target, target velocity, gravity direction,
        # written in place into ``_obs`` (the vector env sets it to the arm's row of its batch)
        self._obs = np.zeros(4 * n + 12)
        self._obs_parts = tuple(slice(2 * n * k, 2 * n * (k + 1)) for k in (0, 1)) + tuple(
            slice(4 * n + 3 * k, 4 * n + 3 * (k + 1)) for k in range(4))
        self._arm: SoftArm | None = None
        self._plant = None
        self._controller: PccController | None = None

    # ------------------------------------------------------------------------ episode setup
    def _setup(self, arm: SoftArm) -> None:
        """Plant, layout, estimator and (residual) controller and IK of a new episode's arm; a
        fixed arm keeps them (reset: the pipeline's first tick resets the IK to the estimate),
        a drawn one gets new ones (so many arms' episodes leave no trail of objects for the
        garbage collector to scan: with new ones per episode it took ~15 % of 16 residual
        arms' steps)."""
        if arm is not self._arm:
            self._arm = arm
            self._plant = self.source.plant_for(arm, self.plant_step)
            self._layout = self._fixed_layout or default_layout(arm)
            self._bound = np.repeat(moment_bound(arm), 2)
            self._low = -self._bound
            # the action space is this arm's own bound (a fixed arm): the action is clipped
            # to it already
            self._own_bound = (self._bound.tobytes() == self._a_hi.tobytes()
                               and self._low.tobytes() == self._a_lo.tobytes())
            # the residual is learnt on (17) alone (feedback="paper": stateless, no integral)
            self._controller = (paper_controller(arm, self.rate_hz)
                                if self.residual else None)
            self._ik = TipIK(arm) if self.residual else None
            self._estimator = ConfigurationEstimator(arm.n_segments, "theta_xy")
            R0, p0 = arm.base[:3, :3], arm.base[:3, 3]
            self._R0T, self._p0 = R0.T.copy(), p0.copy()
            g = arm.gravity_vector
            self._gdir = self._R0T @ (g / max(float(np.linalg.norm(g)), 1e-300))
            self._p0_list = p0.tolist()
            # S_0 the world's frame: the observation's vectors are the world's as they are
            self._world_base = bool((arm.base == np.eye(4)).all())
            self._reach = 2.0 * float(arm.lengths.sum())
        else:
            self._plant.reset()
            self._estimator.reset()

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict]:
        """A new episode: the arm (drawn or fixed), the target, the plant straight at rest.
        Every draw comes from ``self.np_random`` (arm, target, noise): a seed fixes the
        episode bit for bit."""
        super().reset(seed=seed)
        rng = self.np_random
        arm = self.source.draw(rng) if self.source.randomised or self._arm is None \
            else self._arm
        self._setup(arm)
        self._obs[self._obs_parts[-1]] = self._gdir
        self._reference = self.task.draw(rng, arm)
        self._k, self._t = 0, 0.0
        self._pipe = (ControlPipeline(arm, self._reference, controller=self._controller,
                                      ik=self._ik, estimator=self._estimator,
                                      blend_time=self.blend_time, rate_hz=self.rate_hz)
                      if self.residual else None)
        frames = np.asarray(self._plant.frames())
        self._queue: deque[np.ndarray] = deque([self._measure(frames)] * self.latency,
                                               maxlen=self.latency + 1)
        reason = self._perceive(frames)
        if reason is not None:  # the default controller refused the very first state
            raise DivergenceError(f"the episode cannot start: {reason}")
        return self._obs.copy(), {"tip_error": self._tip_error}

    # ------------------------------------------------------------------------- the loop
    def _measure(self, frames: np.ndarray) -> np.ndarray:
        """The frames as motion capture reports them: noise on ``S_1..S_n`` (the base is
        bolted down and known)."""
        if self.position_noise == 0.0 and self.angle_noise == 0.0:
            return frames
        rng = self.np_random
        out = frames.copy()
        n = frames.shape[0] - 1
        if self.position_noise > 0.0:
            out[1:, :3, 3] += rng.normal(0.0, self.position_noise, (n, 3))
        if self.angle_noise > 0.0:
            for i, w in enumerate(rng.normal(0.0, self.angle_noise, (n, 3)), start=1):
                out[i, :3, :3] = frames[i, :3, :3] @ pin.exp3(w)
        return out

    def _perceive(self, frames: np.ndarray) -> str | None:
        """Take the plant's frames at ``self._t``: the observation, the true tip error, and
        (residual) the default command of the next step; the reason if the state left the
        envelope, else None. Frames seen as they are are tested for NaN/inf by the
        estimator's compiled reading (``NonFiniteError``), here only to name the reason."""
        tip = frames[-1, :3, 3].tolist()
        direct = not (self.latency or self.position_noise or self.angle_noise)
        if not direct and not all_finite(frames):
            return _NOT_FINITE
        dist = math.dist(tip, self._p0_list)
        if not dist <= self._reach:  # (NaN: frames not finite)
            if direct and not all_finite(frames):
                return _NOT_FINITE
            return (f"the tip is {dist:.3g} m from S_0, beyond twice the arm's length "
                    f"({self._reach:.3g} m)")
        if direct:
            seen = frames
        elif self.latency:
            self._queue.append(self._measure(frames))
            seen = self._queue[0]
        else:
            seen = self._measure(frames)
        x, dx, _ = self._reference(self._t)
        try:
            if self._pipe is not None:
                tick = self._pipe.tick(self._t, seen)
                t = tick.tau_a.tolist()
                biggest = max(map(abs, t))
                if not (biggest <= self.max_moment and math.isfinite(sum(t))):
                    biggest = _MAX(np.abs(tick.tau_a))  # the message's: NaN wherever it is
                    return (f"the default controller commands |tau_a| = {biggest:.3g} N m "
                            f"(max_moment {self.max_moment:g} N m)")
                self._command = tick.tau_a
            else:
                self._estimator.update(self._t, seen)
        except NonFiniteError as exc:
            if direct and not all_finite(frames):
                return _NOT_FINITE
            return f"the estimate is not finite: {exc}"
        est = self._estimator
        c = est.c
        # |(theta_x, theta_y)| <= 2 max |.|: the hypot only where that bound passes the limit
        if 2.0 * max(map(abs, c.tolist())) > BEND_LIMIT:
            bend = float(_MAX(np.hypot(c[0::2], c[1::2])))
            if bend > BEND_LIMIT:
                return (f"a segment is seen bent by {bend:.3g} rad, beyond {BEND_LIMIT:.3g} "
                        "rad (the estimate is exact below pi)")
        o = self._obs  # written in place (the gravity direction: at reset)
        s_c, s_dc, s_tip, s_x, s_dx, _ = self._obs_parts
        o[s_c] = c
        o[s_dc] = est.dc
        if self._world_base:  # R = I, p0 = 0
            o[s_tip] = est.tip
            o[s_x] = x
            o[s_dx] = dx
        else:
            R, p0 = self._R0T, self._p0
            o[s_tip] = R @ (est.tip - p0)
            o[s_x] = R @ (x - p0)
            o[s_dx] = R @ dx
        self._tip_error = math.dist(tip, np.asarray(x).tolist())
        return None

    def _moments(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The moments the plant holds for action ``a`` (and the pressures, in that mode)."""
        if self.action_mode == "moments":
            if self.residual:
                return self._command + a, None
            return (a.copy() if self._own_bound
                    else np.minimum(np.maximum(a, self._low), self._bound)), None
        lay = self._layout
        if self.residual:  # np.clip's values without its dispatch, in place
            p = lay.pressures(self._command) + a
            np.minimum(np.maximum(p, lay.p_lo, out=p), lay.p_max, out=p)
        else:
            p = np.minimum(np.maximum(a, lay.p_lo), lay.p_max)
        return lay.moment_matrix @ p, p  # lay.moments(p): p is checked already

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One control period (module docstring). ``info``: ``tip_error`` [m] (true tip),
        ``tau_a`` [N m] held, ``pressures`` [bar] (pressure mode), ``diverged`` (why, when
        terminated)."""
        if self._arm is None:
            raise InputError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self._a_lo.shape:
            raise ShapeError(f"action must have shape {self._a_lo.shape}, got {a.shape}")
        if not all_finite(a):
            raise NonFiniteError("action holds NaN or inf")
        obs, reward, terminated, truncated, info = self._advance(
            np.minimum(np.maximum(a, self._a_lo), self._a_hi))
        return obs.copy(), reward, terminated, truncated, info

    def _advance(self, a: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """:meth:`step` from the action ``a`` checked and clipped to the action space
        (``np.clip``'s values, ``minimum(maximum(a, low), high)``, without its ~2 us of
        dispatch); the observation is the env's own array (copy it to keep it)."""
        reward, terminated, truncated, tip_error, reason = self._outcome(a, self._act(a))
        info: dict = {"tau_a": self._tau}
        if self._pressures is not None:
            info["pressures"] = self._pressures
        if reason is not None:
            info["diverged"] = reason
        info["tip_error"] = tip_error
        return self._obs, reward, terminated, truncated, info

    def _act(self, a: np.ndarray) -> str | None:
        """A step's first half: the plant holds ``a``'s moments (``self._tau``; the pressures
        in ``self._pressures``, None in moments mode) for a period; why it diverged, or None.
        (The vector env runs every arm's first half, then every arm's second half: each
        half's code stays in the caches from one arm to the next.)"""
        tau, self._pressures = self._moments(a)
        self._tau = tau
        self._plant.apply(tau)
        try:
            self._plant.step(self.dt)
        except DivergenceError as exc:
            return str(exc).splitlines()[0]
        return None

    def _outcome(self, a: np.ndarray, reason: str | None
                 ) -> tuple[float, bool, bool, float, str | None]:
        """A step's second half, after :meth:`_act` (``reason``: its answer): ``(reward,
        terminated, truncated, tip error [m] (inf when diverged), why it diverged or None)``,
        the observation written into ``self._obs``."""
        self._k += 1
        self._t = self._k * self.dt
        if reason is None:
            reason = self._perceive(np.asarray(self._plant.frames()))
        effort = self.effort_weight * float(np.mean(((a - self._a_mid) / self._a_half) ** 2)) \
            if self.effort_weight else 0.0
        if reason is not None:
            left = self.n_ticks - self._k + 1
            return -self._reach * left - effort, True, False, math.inf, reason
        return (-self._tip_error - effort, False, self._k >= self.n_ticks, self._tip_error,
                None)

    # ------------------------------------------------------------------------- access
    @property
    def arm(self) -> SoftArm | None:
        """The current episode's arm (``theta_xy`` coordinates)."""
        return self._arm

    @property
    def plant(self):  # noqa: ANN201 - a Plant
        """The current episode's plant."""
        return self._plant

    @property
    def layout(self) -> ChamberLayout:
        """The current episode's chamber layout."""
        return self._layout
