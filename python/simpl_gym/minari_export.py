"""A simpl dataset (MCAP shards) as a Minari dataset.

``python -m simpl_gym.minari_export DATASET_DIR DATASET_ID`` (what ``simpl data export
--format minari`` runs) writes it under Minari's dataset root (``MINARI_DATASETS_PATH``, or
``~/.minari/datasets``). Every episode keeps its recorded observations, actions, rewards,
terminations and truncations, plus its final observation; the metadata names the generator and
its config; the env spec recreates our environment through this package (the physics and the
spaces; each episode's own goal or subtask order is in its ``meta`` info)."""

import json
import shutil
import sys
import warnings

import gymnasium
import numpy as np

from . import _native


def _spec(manifest: dict) -> gymnasium.envs.registration.EnvSpec:
    config = manifest["config"]
    if manifest["env"] == "maze":
        kwargs = {"layout": config["layout"], "horizon": config["max_steps"]}
        return gymnasium.make("simpl/PointMaze-v0", **kwargs).spec
    if manifest["env"] == "kitchen":
        env = config["env"]
        for key, default in (("noise_ratio", 0.1), ("goal_vector", "kitchen-mixed")):
            if env.get(key, default) != default:
                raise ValueError(f"the dataset's kitchen {key} is {env[key]!r}: the Python "
                                 f"package's kitchen has only {default!r}, so no env spec "
                                 "could recreate it")
        kwargs = {
            "crediting": env["crediting"],
            "scene": env.get("scene", "primitive"),
            "horizon": env["horizon"],
            "observation_noise": env["observation_noise"],
        }
        return gymnasium.make("simpl/Kitchen-v0", **kwargs).spec
    raise ValueError(f"datasets of env {manifest['env']!r} have no gymnasium environment here")


def export(dataset_dir: str, dataset_id: str):
    """Writes the dataset in ``dataset_dir`` as Minari dataset ``dataset_id`` and returns it
    (``minari.MinariDataset``). An existing dataset of that id is an error."""
    import minari
    from minari.data_collector import EpisodeBuffer
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.storage import get_dataset_path

    try:
        parse_dataset_id(dataset_id)
    except (ValueError, AssertionError, TypeError):
        raise ValueError(f"{dataset_id!r} is not a Minari dataset id: ids look like "
                         "(namespace/)name-vN, e.g. simpl/maze-v0") from None
    path = get_dataset_path(dataset_id)
    if path.exists():
        raise FileExistsError(f"a Minari dataset {dataset_id!r} already exists at {path}; "
                              "delete it first")
    manifest_text, episodes = _native.read_dataset(str(dataset_dir))
    manifest = json.loads(manifest_text)
    spec = _spec(manifest)
    env = gymnasium.make(spec)
    buffers = [
        EpisodeBuffer(
            id=i,
            observations=ep["observations"],
            actions=ep["actions"],
            rewards=list(ep["rewards"]),
            terminations=list(ep["terminations"]),
            truncations=list(ep["truncations"]),
        )
        for i, ep in enumerate(episodes)
    ]
    description = json.dumps({
        "source": str(dataset_dir),
        "generator": manifest["generator"],
        "config": manifest["config"],
        "physics": manifest.get("physics"),
        "simpl_version": manifest["crate_version"],
        "episode_meta": [json.loads(ep["meta"]) for ep in episodes],
    })
    try:
        with warnings.catch_warnings():
            # Minari asks for a contact e-mail and a code link; a generated dataset has neither.
            warnings.filterwarnings("ignore", message=".*(author_email|code_permalink).*")
            return _create(minari, dataset_id, buffers, spec, env, manifest, description)
    except BaseException:
        # No half-written dataset left behind to block the next attempt.
        shutil.rmtree(path, ignore_errors=True)
        raise


def _create(minari, dataset_id, buffers, spec, env, manifest, description):
    return minari.create_dataset_from_buffers(
        dataset_id=dataset_id,
        buffer=buffers,
        env=spec,
        eval_env=spec,
        algorithm_name=manifest["generator"],
        author="simpl",
        observation_space=env.observation_space,
        action_space=env.action_space,
        description=description,
        data_format="hdf5",
    )


def main(argv):
    if len(argv) != 2:
        print("usage: python -m simpl_gym.minari_export DATASET_DIR DATASET_ID", file=sys.stderr)
        return 2
    try:
        dataset = export(argv[0], argv[1])
    except Exception as e:  # noqa: BLE001 - every failure becomes one line naming it
        print(f"error: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    print(f"{dataset.total_episodes} episodes, {dataset.total_steps} steps → Minari dataset "
          f"{argv[1]!r} in {dataset.spec.data_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
