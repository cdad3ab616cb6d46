"""simpl's environments as gymnasium environments, stepped by the Rust physics.

Registered ids (``gymnasium.make``):

- ``simpl/PointMaze-v0``: SiMPL's point maze on MuJoCo (any layout and goal),
- ``simpl/LightPointMaze-v0``: the same maze on the lightweight pure-Rust simulator,
- ``simpl/AntMaze-v0``: D4RL's ant maze on MuJoCo,
- ``simpl/Kitchen-v0``: the Franka kitchen with any subtask list (ordered or any-order).

``SimplVectorEnv`` steps N of them inside Rust on several threads.
"""

import gymnasium

from ._native import LAYOUTS, SUBTASKS
from .envs import AntMazeEnv, KitchenEnv, LightPointMazeEnv, PointMazeEnv, SimplEnv
from .vector import SimplVectorEnv

__all__ = [
    "AntMazeEnv",
    "KitchenEnv",
    "LAYOUTS",
    "LightPointMazeEnv",
    "PointMazeEnv",
    "SUBTASKS",
    "SimplEnv",
    "SimplVectorEnv",
]

_IDS = {
    "simpl/PointMaze-v0": ("PointMazeEnv", "point_maze_vec"),
    "simpl/LightPointMaze-v0": ("LightPointMazeEnv", "light_point_maze_vec"),
    "simpl/AntMaze-v0": ("AntMazeEnv", "ant_maze_vec"),
    "simpl/Kitchen-v0": ("KitchenEnv", "kitchen_vec"),
}

for _id, (_cls, _vec) in _IDS.items():
    if _id not in gymnasium.registry:
        # The environments end their own episodes (time limit or physics): no TimeLimit wrapper.
        # gymnasium.make_vec(id, n, vectorization_mode="vector_entry_point") gives the Rust
        # vector environment.
        gymnasium.register(id=_id, entry_point=f"simpl_gym.envs:{_cls}",
                           vector_entry_point=f"simpl_gym.vector:{_vec}")
