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
        self._reset_once = False
        self.observation_space = _box(native.observation_bounds())
        self.action_space = _box(native.action_bounds())

    @property
    def native(self) -> "_native.NativeEnv":
        """The Rust environment (for ``SimplVectorEnv``)."""
        return self._native

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset takes no options (got {sorted(options)}): the task is set "
                             "when the environment is made")
        if seed is None and not self._reset_once:
            # gymnasium seeds an unseeded first reset from entropy (np_random): so does the
            # environment's own stream.
            seed = int(self.np_random.integers(2**63 - 1))
        self._reset_once = True
        return self._native.reset(seed)

    def step(self, action):
        action = np.ascontiguousarray(action, dtype=np.float64)
        # A 1-D action of the wrong length reaches Rust, whose error names both lengths.
        if action.ndim != 1:
            raise ValueError(f"action has shape {action.shape}, the action space has "
                             f"{self.action_space.shape}")
        return self._native.step(action)


class PointMazeEnv(SimplEnv):
    """SiMPL's point maze on MuJoCo: ``layout`` a built-in name (``simpl_gym.LAYOUTS``) or a
    layout file; ``goal`` (x, y in cells; default SiMPL's first target goal), ``start`` (default
    SiMPL's), ``horizon`` (default 2000)."""

    def __init__(self, layout: str = "simpl-seed0", goal: Optional[Sequence[float]] = None,
                 start: Optional[Sequence[float]] = None, horizon: Optional[int] = None):
        super().__init__(_native.point_maze(layout, _pair("goal", goal), _pair("start", start),
                                            _horizon(horizon)))


class LightPointMazeEnv(SimplEnv):
    """The same maze and task on the lightweight pure-Rust point-mass simulator."""

    def __init__(self, layout: str = "simpl-seed0", goal: Optional[Sequence[float]] = None,
                 start: Optional[Sequence[float]] = None, horizon: Optional[int] = None):
        super().__init__(_native.light_point_maze(layout, _pair("goal", goal),
                                                  _pair("start", start), _horizon(horizon)))


class AntMazeEnv(SimplEnv):
    """D4RL's ant maze on MuJoCo: ``layout`` (``ant-umaze``, ``ant-big``, ``ant-hardest``, ...),
    ``goal`` a fixed world point in metres (default: the layout's goal cells, D4RL's noise)."""

    def __init__(self, layout: str = "ant-umaze", goal: Optional[Sequence[float]] = None,
                 horizon: Optional[int] = None):
        super().__init__(_native.ant_maze(layout, _pair("goal", goal), _horizon(horizon)))


class KitchenEnv(SimplEnv):
    """The Franka kitchen: ``tasks`` subtask indices or names (``simpl_gym.SUBTASKS``; default
    D4RL kitchen-mixed's microwave, kettle, bottom burner, light switch), ``crediting``
    ``"ordered"`` (SiMPL's) or ``"any-order"`` (D4RL's), ``scene`` ``"primitive"`` (ours) or
    ``"mesh"`` (the original model, from the installed gymnasium-robotics package)."""

    def __init__(self, tasks: Optional[Sequence[Any]] = None, crediting: str = "ordered",
                 scene: str = "primitive", horizon: Optional[int] = None,
                 observation_noise: bool = True):
        if isinstance(tasks, str):
            raise ValueError(f"tasks is a list of subtasks (indices or names), got the string "
                             f"{tasks!r}")
        super().__init__(_native.kitchen(None if tasks is None else list(tasks), crediting,
                                         scene, _horizon(horizon), observation_noise))


def _pair(name: str, xy: Optional[Sequence[float]]):
    if xy is None:
        return None
    xy = [float(v) for v in xy]
    if len(xy) != 2:
        raise ValueError(f"{name} takes two coordinates (x, y), got {len(xy)}")
    return (xy[0], xy[1])


def _horizon(horizon: Optional[int]):
    if horizon is not None and (int(horizon) != horizon or horizon < 1):
        raise ValueError(f"horizon must be a positive whole number of steps, got {horizon!r}")
    return None if horizon is None else int(horizon)
