"""A gymnasium VectorEnv whose environments step inside Rust on several threads."""

from typing import Callable, Optional, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker
from gymnasium.vector.utils import batch_space

from . import _native
from .envs import AntMazeEnv, KitchenEnv, LightPointMazeEnv, PointMazeEnv, SimplEnv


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
            inner = env
            # gymnasium.make's own checker and order wrappers change nothing stepped in Rust;
            # any other wrapper would be bypassed, so it is refused.
            while isinstance(inner, (PassiveEnvChecker, OrderEnforcing)):
                inner = inner.env
            if not isinstance(inner, SimplEnv):
                raise TypeError(f"environment {i} is {type(inner).__name__}: the vector "
                                "environment steps bare simpl environments inside Rust, "
                                "without wrappers")
        self._reset_once = False
        self.num_envs = len(envs)
        self.single_observation_space = envs[0].observation_space
        self.single_action_space = envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._native = _native.NativeVecEnv([env.unwrapped.native for env in envs], threads)


    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        if options:
            raise ValueError(f"reset takes no options (got {sorted(options)})")
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise TypeError(f"seed is one integer (environment i gets seed + i), got {seed!r}")
        super().reset(seed=seed)
        if seed is None and not self._reset_once:
            # As single environments: an unseeded first reset draws from entropy.
            seed = int(self.np_random.integers(2**62))
        self._reset_once = True
        obs, infos = self._native.reset(seed)
        return obs, _object_arrays(infos)

    def step(self, actions):
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        if actions.shape != self.action_space.shape:
            raise ValueError(f"actions have shape {actions.shape}, the vector environment takes "
                             f"{self.action_space.shape}")
        obs, rewards, terminated, truncated, infos = self._native.step(actions)
        return obs, rewards, terminated, truncated, _object_arrays(infos)


def _object_arrays(infos: dict) -> dict:
    """The per-environment lists (truncation reasons, completed subtasks) as object arrays, as
    gymnasium's vector info has them."""
    for key in ("truncation", "completed_subtasks"):
        values = infos[key]
        array = np.empty(len(values), dtype=object)
        array[:] = values
        infos[key] = array
    return infos


def _make_vec(env_cls):
    def make_vec(num_envs: int = 1, threads: int = 0, **kwargs) -> SimplVectorEnv:
        return SimplVectorEnv([lambda: env_cls(**kwargs)] * num_envs, threads=threads)

    make_vec.__doc__ = (f"`gymnasium.make_vec`'s entry point: `num_envs` {env_cls.__name__}s "
                        "stepped inside Rust on `threads` threads.")
    return make_vec


point_maze_vec = _make_vec(PointMazeEnv)
light_point_maze_vec = _make_vec(LightPointMazeEnv)
ant_maze_vec = _make_vec(AntMazeEnv)
kitchen_vec = _make_vec(KitchenEnv)
