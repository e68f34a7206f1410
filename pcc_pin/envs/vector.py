"""Many arms stepped in one call: a gymnasium ``VectorEnv`` over :class:`SoftArmEnv` copies.

Each arm is its own plant (the plants' steps are compiled kernels around Pinocchio calls on
one model each, so the arms advance one after another); what the native vector environment
saves against ``gymnasium.vector.SyncVectorEnv`` is the per-arm bookkeeping around them: no
wrappers, the actions checked and clipped once for all arms, observations written into one
preallocated ``(N, d)`` array (no copy per arm), and one info array per key instead of a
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
        self._obs = np.zeros((num_envs, d))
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
        for i, (env, s) in enumerate(zip(self.envs, seeds)):
            self._obs[i], info = env.reset(seed=s, options=options)
            errors[i] = info["tip_error"]
        self._done[:] = False
        return self._obs.copy(), {"tip_error": errors, "_tip_error": np.ones(self.num_envs, bool)}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray, dict]:
        """Step every arm with its row of ``actions`` (N, action dim)."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self._lo.shape:
            raise ShapeError(f"actions must have shape {self._lo.shape}, got {a.shape}")
        if not np.isfinite(a).all():  # every row checked and clipped at once, before any step
            raise NonFiniteError("actions hold NaN or inf")
        a = np.minimum(np.maximum(a, self._lo), self._hi)
        errors = np.zeros(self.num_envs)
        diverged = np.full(self.num_envs, None, dtype=object)
        for i, env in enumerate(self.envs):
            if self._done[i]:
                self._obs[i], info = env.reset()
                self._rewards[i], self._terminated[i], self._truncated[i] = 0.0, False, False
            else:
                (self._obs[i], self._rewards[i], self._terminated[i], self._truncated[i],
                 info) = env._advance(a[i])
                if "diverged" in info:
                    diverged[i] = info["diverged"]
            errors[i] = info["tip_error"]
        self._done = self._terminated | self._truncated
        infos: dict = {"tip_error": errors, "_tip_error": np.ones(self.num_envs, bool)}
        mask = diverged != None  # noqa: E711 - elementwise on an object array
        if mask.any():
            infos["diverged"], infos["_diverged"] = diverged, mask
        return (self._obs.copy(), self._rewards.copy(), self._terminated.copy(),
                self._truncated.copy(), infos)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()
