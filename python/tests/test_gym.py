"""The Python package: gymnasium's checker on every registered environment, trajectories equal
to the Rust API's (when tests/python_package.rs provides them), the vector environment equal
to N single ones, and the Rust errors as Python exceptions with the Rust messages.

Run: .venv/bin/python -m unittest discover -s python/tests (after maturin develop)."""

import json
import os
import unittest
import warnings

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

import simpl_gym

IDS = ["simpl/PointMaze-v0", "simpl/LightPointMaze-v0", "simpl/AntMaze-v0", "simpl/Kitchen-v0"]


class Checker(unittest.TestCase):
    def test_every_registered_environment_passes_check_env(self):
        for env_id in IDS:
            with self.subTest(env_id), warnings.catch_warnings():
                # Unbounded observation boxes (velocities) are warned about, not wrong; any
                # other warning of the checker fails the test.
                warnings.simplefilter("error")
                warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum) value is.*")
                env = gymnasium.make(env_id)
                check_env(env.unwrapped, skip_render_check=True)
                obs, info = env.reset(seed=3)
                self.assertIn(obs, env.observation_space)
                for key in ("success", "goal_distance", "elapsed_steps", "completed_subtasks"):
                    self.assertIn(key, info)

    def test_random_rollouts_stay_in_the_observation_space(self):
        for env in (simpl_gym.PointMazeEnv(), simpl_gym.LightPointMazeEnv()):
            env.action_space.seed(1)
            obs, _ = env.reset(seed=1)
            for _ in range(2000):
                obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
                self.assertIn(obs, env.observation_space)
                if terminated or truncated:
                    obs, _ = env.reset()

    def test_fresh_environments_start_from_different_streams(self):
        a, _ = simpl_gym.PointMazeEnv().reset()
        b, _ = simpl_gym.PointMazeEnv().reset()
        self.assertFalse(np.array_equal(a, b))

    def test_a_seed_repeats_an_episode_and_no_seed_continues_the_stream(self):
        env = simpl_gym.KitchenEnv()
        a, _ = env.reset(seed=7)
        b, _ = env.reset(seed=7)
        c, _ = env.reset()
        np.testing.assert_array_equal(a, b)
        self.assertFalse(np.array_equal(a, c))

    def test_any_layout_goal_and_subtask_list(self):
        env = simpl_gym.PointMazeEnv(layout="umaze", goal=(3, 1), start=(1, 1), horizon=7)
        env.reset(seed=0)
        for _ in range(7):
            *_, terminated, truncated, info = env.step(np.zeros(2))
        self.assertTrue(truncated)
        self.assertEqual(info["truncation"], "time limit")
        kitchen = simpl_gym.KitchenEnv(tasks=["kettle", 0], crediting="any-order")
        kitchen.reset(seed=0)
        self.assertEqual(kitchen.action_space.shape, (9,))
        self.assertEqual(simpl_gym.SUBTASKS[5], "microwave")


class Errors(unittest.TestCase):
    def test_bad_actions_and_calls_raise_with_the_rust_message(self):
        env = simpl_gym.PointMazeEnv()
        with self.assertRaisesRegex(RuntimeError, "step called before reset"):
            env.step(np.zeros(2))
        env.reset(seed=0)
        with self.assertRaisesRegex(ValueError, "action has 3 values, the action space has 2"):
            env.step(np.zeros(3))
        with self.assertRaisesRegex(ValueError, r"action\[1\] is NaN: actions must be finite"):
            env.step(np.array([0.0, np.nan]))
        with self.assertRaisesRegex(ValueError, r"action has shape \(1, 2\), the action space has \(2,\)"):
            env.step(np.zeros((1, 2)))
        with self.assertRaisesRegex(ValueError, "reset takes no options"):
            env.reset(options={"goal": (1, 1)})
        # The episode is as it was: a good action still steps.
        env.step(np.zeros(2))

    def test_bad_construction_names_the_value(self):
        with self.assertRaisesRegex(ValueError, "unknown layout \"nowhere\""):
            simpl_gym.PointMazeEnv(layout="nowhere")
        with self.assertRaisesRegex(ValueError, "unknown subtask \"toaster\""):
            simpl_gym.KitchenEnv(tasks=["toaster"])
        with self.assertRaisesRegex(ValueError, "subtask index 9 is out of range 0-6"):
            simpl_gym.KitchenEnv(tasks=[9])
        with self.assertRaisesRegex(ValueError, "appears twice"):
            simpl_gym.KitchenEnv(tasks=["kettle", "kettle"])
        with self.assertRaisesRegex(ValueError, "crediting must be"):
            simpl_gym.KitchenEnv(crediting="sometimes")
        with self.assertRaisesRegex(ValueError, "tasks is a list of subtasks"):
            simpl_gym.KitchenEnv(tasks="kettle")
        with self.assertRaisesRegex(ValueError, "goal takes two coordinates"):
            simpl_gym.PointMazeEnv(goal=(1, 2, 3))
        with self.assertRaisesRegex(ValueError, "horizon must be a positive whole number"):
            simpl_gym.PointMazeEnv(horizon=-5)


class Vector(unittest.TestCase):
    def test_the_vector_env_equals_n_single_envs_with_next_step_autoreset(self):
        goals = [(1.0, 1.0), (3.0, 3.0), (5.0, 1.0)]
        make = lambda g: (lambda: simpl_gym.PointMazeEnv(layout="umaze", goal=g, start=(1, 1), horizon=6))
        vec = simpl_gym.SimplVectorEnv([make(g) for g in goals], threads=2)
        singles = [make(g)() for g in goals]
        rng = np.random.default_rng(0)
        obs, _ = vec.reset(seed=20)
        self.assertEqual(obs.shape, (3, 4))
        expected = [s.reset(seed=20 + i)[0] for i, s in enumerate(singles)]
        np.testing.assert_array_equal(obs, np.stack(expected))
        ended = [False] * 3
        for _ in range(15):
            actions = rng.uniform(-1, 1, size=(3, 2))
            obs, rewards, terminated, truncated, infos = vec.step(actions)
            for i, s in enumerate(singles):
                if ended[i]:
                    o, _ = s.reset()
                    r, te, tr = 0.0, False, False
                else:
                    o, r, te, tr, info = s.step(actions[i])
                    self.assertEqual(infos["success"][i], info["success"])
                ended[i] = te or tr
                np.testing.assert_array_equal(obs[i], o)
                self.assertEqual((rewards[i], terminated[i], truncated[i]), (r, te, tr))
        self.assertTrue(infos["_success"].all())
        infos["_success"][0] = False
        self.assertTrue(infos["_goal_distance"][0], "each key has its own mask")
        self.assertEqual(infos["truncation"].dtype, object)
        self.assertEqual(len(infos["completed_subtasks"]), 3)

    def test_unseeded_sub_environments_differ_and_make_vec_gives_the_rust_vector_env(self):
        vec = gymnasium.make_vec("simpl/PointMaze-v0", num_envs=3,
                                 vectorization_mode="vector_entry_point")
        self.assertIsInstance(vec, simpl_gym.SimplVectorEnv)
        obs, _ = vec.reset()
        self.assertEqual(len({tuple(o) for o in obs}), 3)

    def test_a_bad_row_steps_no_environment(self):
        make = lambda: simpl_gym.PointMazeEnv(layout="umaze", goal=(3, 3), start=(1, 1))
        vec = simpl_gym.SimplVectorEnv([make, make])
        single = make()
        obs, _ = vec.reset(seed=4)
        single.reset(seed=4)
        with self.assertRaisesRegex(ValueError, r"environment 1: action\[0\] is NaN"):
            vec.step(np.array([[0.5, 0.5], [np.nan, 0.0]]))
        with self.assertRaisesRegex(ValueError, r"actions have shape \(2, 1\)"):
            vec.step(np.zeros((2, 1)))
        obs, *_ = vec.step(np.array([[0.5, 0.5], [0.0, 0.0]]))
        expected, *_ = single.step(np.array([0.5, 0.5]))
        np.testing.assert_array_equal(obs[0], expected)

    def test_a_moved_env_and_mismatched_spaces_are_errors(self):
        env = simpl_gym.PointMazeEnv()
        simpl_gym.SimplVectorEnv([lambda: env])
        with self.assertRaisesRegex(RuntimeError, "moved into a vector environment"):
            env.reset(seed=0)
        kept = simpl_gym.PointMazeEnv()
        with self.assertRaisesRegex(ValueError, r"environment 1's spaces \(observation 60, action 9\) differ"):
            simpl_gym.SimplVectorEnv([lambda: kept, simpl_gym.KitchenEnv])
        kept.reset(seed=0)  # nothing was moved
        with self.assertRaisesRegex(TypeError, "without wrappers"):
            simpl_gym.SimplVectorEnv([lambda: gymnasium.wrappers.TimeLimit(simpl_gym.PointMazeEnv(), 5)])


@unittest.skipUnless(os.environ.get("SIMPL_RUST_TRAJECTORIES"), "tests/python_package.rs provides them")
class SameAsRust(unittest.TestCase):
    def test_trajectories_equal_the_rust_apis(self):
        with open(os.environ["SIMPL_RUST_TRAJECTORIES"]) as f:
            cases = json.load(f)
        self.assertEqual(sorted(c["id"] for c in cases), sorted(IDS))
        for case in cases:
            with self.subTest(case["id"]):
                env = gymnasium.make(case["id"]).unwrapped
                obs, _ = env.reset(seed=case["seed"])
                self.assertEqual(obs.tolist(), case["observations"][0])
                for t, action in enumerate(case["actions"]):
                    obs, reward, terminated, truncated, _ = env.step(np.array(action))
                    self.assertEqual(obs.tolist(), case["observations"][t + 1], f"step {t}")
                    self.assertEqual(reward, case["rewards"][t])
                    self.assertEqual([terminated, truncated], case["done"][t])


if __name__ == "__main__":
    unittest.main()
