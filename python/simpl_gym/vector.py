"""A gymnasium VectorEnv whose environments step inside Rust on several threads."""

from typing import Callable, Optional, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from .envs import SimplEnv


class SimplVectorEnv(VectorEnv):
    """N simpl environments stepped in one call into Rust (the GIL released, ``threads`` worker
    threads, 0 = every core), observations and rewards as arrays, no per-step Python work per
    environment. Autoreset is gymnasium's next-step mode. ``info`` holds arrays ``success``,
    ``goal_distance`` (NaN without a goal), ``elapsed_steps``, ``completed_count`` and the list
    ``truncation``, each with its ``_key`` mask."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, env_fns: Sequence[Callable[[], SimplEnv]], threads: int = 0):
        envs = [fn() for fn in env_fns]
        if not envs:
            raise ValueError("a vector environment needs at least one environment")
        for i, env in enumerate(envs):
            if not isinstance(env.unwrapped, SimplEnv):
                raise TypeError(f"environment {i} is {type(env).__name__}, not a simpl environment")
        self.num_envs = len(envs)
        self.single_observation_space = envs[0].observation_space
        self.single_action_space = envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._native = _native.NativeVecEnv([env.unwrapped.native for env in envs], threads)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None and seed < 0:
            raise ValueError(f"seed must be non-negative, got {seed}")
        return self._native.reset(seed)

    def step(self, actions):
        actions = np.ascontiguousarray(actions, dtype=np.float64).reshape(self.num_envs, -1)
        return self._native.step(actions)
