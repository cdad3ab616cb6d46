"""gymnasium.Env subclasses over the native environments."""

from typing import Any, Optional, Sequence

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _native


def _box(bounds) -> spaces.Box:
    low, high = (np.asarray(b, dtype=np.float64) for b in bounds)
    return spaces.Box(low=low, high=high, dtype=np.float64)


class SimplEnv(gymnasium.Env):
    """One simpl environment. ``reset(seed=s)`` reseeds the environment's own random stream
    (start noise, observation noise); ``reset()`` continues it. ``info`` holds ``success``,
    ``goal_distance`` (None without a goal), ``elapsed_steps``, ``completed_subtasks`` and
    ``completed_steps`` (kitchen) and, on truncation, ``truncation`` (the time limit, or the
    physics warning that ended the episode)."""

    metadata = {"render_modes": []}

    def __init__(self, native: "_native.NativeEnv"):
        super().__init__()
        self._native = native
        self.observation_space = _box(native.observation_bounds())
        self.action_space = _box(native.action_bounds())

    @property
    def native(self) -> "_native.NativeEnv":
        """The Rust environment (for ``SimplVectorEnv``)."""
        return self._native

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None and seed < 0:
            raise ValueError(f"seed must be non-negative, got {seed}")
        obs, info = self._native.reset(seed)
        return obs, info

    def step(self, action):
        action = np.ascontiguousarray(action, dtype=np.float64).reshape(-1)
        return self._native.step(action)


class PointMazeEnv(SimplEnv):
    """SiMPL's point maze on MuJoCo: ``layout`` a built-in name (``simpl_gym.LAYOUTS``) or a
    layout file; ``goal`` (x, y in cells; default SiMPL's first target goal), ``start`` (default
    SiMPL's), ``horizon`` (default 2000)."""

    def __init__(self, layout: str = "simpl-seed0", goal: Optional[Sequence[float]] = None,
                 start: Optional[Sequence[float]] = None, horizon: Optional[int] = None):
        super().__init__(_native.point_maze(layout, _pair(goal), _pair(start), horizon))


class LightPointMazeEnv(SimplEnv):
    """The same maze and task on the lightweight pure-Rust point-mass simulator."""

    def __init__(self, layout: str = "simpl-seed0", goal: Optional[Sequence[float]] = None,
                 start: Optional[Sequence[float]] = None, horizon: Optional[int] = None):
        super().__init__(_native.light_point_maze(layout, _pair(goal), _pair(start), horizon))


class AntMazeEnv(SimplEnv):
    """D4RL's ant maze on MuJoCo: ``layout`` (``ant-umaze``, ``ant-big``, ``ant-hardest``, ...),
    ``goal`` a fixed world point in metres (default: the layout's goal cells, D4RL's noise)."""

    def __init__(self, layout: str = "ant-umaze", goal: Optional[Sequence[float]] = None,
                 horizon: Optional[int] = None):
        super().__init__(_native.ant_maze(layout, _pair(goal), horizon))


class KitchenEnv(SimplEnv):
    """The Franka kitchen: ``tasks`` subtask indices or names (``simpl_gym.SUBTASKS``; default
    D4RL kitchen-mixed's microwave, kettle, bottom burner, light switch), ``crediting``
    ``"ordered"`` (SiMPL's) or ``"any-order"`` (D4RL's), ``scene`` ``"primitive"`` (ours) or
    ``"mesh"`` (the original model, from the installed gymnasium-robotics package)."""

    def __init__(self, tasks: Optional[Sequence[Any]] = None, crediting: str = "ordered",
                 scene: str = "primitive", horizon: Optional[int] = None,
                 observation_noise: bool = True):
        super().__init__(_native.kitchen(None if tasks is None else list(tasks), crediting,
                                         scene, horizon, observation_noise))


def _pair(xy: Optional[Sequence[float]]):
    if xy is None:
        return None
    xy = [float(v) for v in xy]
    if len(xy) != 2:
        raise ValueError(f"expected two coordinates (x, y), got {len(xy)}")
    return (xy[0], xy[1])
