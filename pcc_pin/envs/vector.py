"""Many arms stepped in one call: a gymnasium ``VectorEnv`` over :class:`SoftArmEnv` copies.

Each arm is its own plant (the plants' steps are compiled kernels around Pinocchio calls on
one model each, so the arms advance one after another). With a preset arm all arms share one
model (one engine): its Pinocchio ``Data``, the plants' step work array and bound stages
(``PlantStepper``: each plant keeps only its carry, ~0.6 kB) and the controllers' and IKs'
work arrays (``ControlWorkspace``), so that many arms' state stays in a core's caches nearly
as one arm's does. What the native vector environment saves against
``gymnasium.vector.SyncVectorEnv`` is the per-arm bookkeeping around them: no wrappers, the
actions checked and clipped once for all arms (into one preallocated array, each arm stepping
on its row), each arm's observation written by the arm itself into its row of one
preallocated ``(N, d)`` array (no copy per arm), no per-arm ``info`` dictionary (the arms
hand back their tip errors and reasons as values) and one info array per key instead of a
merge of N dictionaries. ``scripts/bench_envs.py`` measures the difference.

Autoreset follows gymnasium's default ``NEXT_STEP`` mode: the step after an arm's episode
ended resets that arm (its reward 0, not terminated nor truncated) and returns its first
observation.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ..errors import InputError, NonFiniteError, ShapeError
from ..model.presets import load_arm
from ..validation import all_finite
from .soft_arm import SoftArmEnv


class SoftArmVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` independent :class:`SoftArmEnv` (the same keyword arguments), stepped
    together.

    ``reset(seed=s)`` seeds arm ``i`` with ``s + i`` (as ``SyncVectorEnv`` does), so arm ``i``
    runs exactly the episodes of ``SoftArmEnv(**kwargs).reset(seed=s + i)``. ``infos`` holds
    ``tip_error`` (N,) [m] and, for the arms that diverged this step, ``diverged`` (object
    array of the reasons, with the mask ``_diverged``).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise InputError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        arm = kwargs.get("arm", "katzschmann2019")
        if isinstance(arm, str):  # one model for all arms: one engine, warm caches
            kwargs = {**kwargs, "arm": load_arm(arm).with_coordinates("theta_xy")}
        self.envs = [SoftArmEnv(**kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, num_envs)
        self.action_space = batch_space(first.action_space, num_envs)
        self._lo, self._hi = self.action_space.low.copy(), self.action_space.high.copy()
        d = first.observation_space.shape[0]
        self._obs = np.zeros((num_envs, d))  # each arm observes into its row (its _obs)
        self._actions = np.zeros(self.action_space.shape)  # clipped, one row per arm
        self._rows = list(self._actions)  # its rows' views, each arm's action
        self._rewards = np.zeros(num_envs)
        self._terminated = np.zeros(num_envs, bool)
        self._truncated = np.zeros(num_envs, bool)
        self._done = np.zeros(num_envs, bool)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Reset every arm (``seed``: one int, arm ``i`` gets ``seed + i``, or one per arm)."""
        if seed is None or isinstance(seed, int):
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ShapeError(f"seed must be an int or {self.num_envs} seeds, got "
                                 f"{len(seeds)}")
        if seed is not None:
            self._np_random, _ = gym.utils.seeding.np_random(seeds[0])
        errors = np.zeros(self.num_envs)
        for i, (env, s, row) in enumerate(zip(self.envs, seeds, self._obs)):
            env._obs = row
            _, info = env.reset(seed=s, options=options)  # the arm wrote its row of _obs
            errors[i] = info["tip_error"]
        self._done[:] = False
        return self._obs.copy(), {"tip_error": errors, "_tip_error": np.ones(self.num_envs, bool)}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray, dict]:
        """Step every arm with its row of ``actions`` (N, action dim)."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self._lo.shape:
            raise ShapeError(f"actions must have shape {self._lo.shape}, got {a.shape}")
        if not all_finite(a):  # every row checked and clipped at once, before any step
            raise NonFiniteError("actions hold NaN or inf")
        np.minimum(np.maximum(a, self._lo, out=self._actions), self._hi, out=self._actions)
        n, envs, rows = self.num_envs, self.envs, self._rows
        diverged: list[str | None] | None = None
        # every arm's plant period first, then every arm's observation (SoftArmEnv._act,
        # _outcome; each arm observes into its row of the batch, its _obs since reset): the
        # same arithmetic per arm, each half's code warm from arm to arm
        if not self._done.any():  # no arm resets: the halves as two comprehensions
            acts = [env._act(action) for env, action in zip(envs, rows)]
            rewards, terminated, truncated, errors, reasons = zip(*[
                env._outcome(action, act) for env, action, act in zip(envs, rows, acts)])
            if reasons.count(None) != n:
                diverged = list(reasons)
        else:
            rewards, terminated, truncated = [0.0] * n, [False] * n, [False] * n
            errors = [0.0] * n
            done = self._done.tolist()
            acts = [None if d else env._act(action) for env, d, action in zip(envs, done, rows)]
            for i, (env, d, action) in enumerate(zip(envs, done, rows)):
                if d:
                    _, info = env.reset()  # the arm wrote its row of _obs
                    errors[i] = info["tip_error"]
                else:
                    (rewards[i], terminated[i], truncated[i], errors[i],
                     reason) = env._outcome(action, acts[i])
                    if reason is not None:
                        if diverged is None:
                            diverged = [None] * n
                        diverged[i] = reason
        self._rewards[:] = rewards
        self._terminated[:] = terminated
        self._truncated[:] = truncated
        self._done = self._terminated | self._truncated
        infos: dict = {"tip_error": np.array(errors), "_tip_error": np.ones(n, bool)}
        if diverged is not None:
            why = np.empty(n, dtype=object)
            why[:] = diverged
            infos["diverged"], infos["_diverged"] = why, why != None  # noqa: E711
        return (self._obs.copy(), self._rewards.copy(), self._terminated.copy(),
                self._truncated.copy(), infos)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()
