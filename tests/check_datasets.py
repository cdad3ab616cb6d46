"""Cross-check simpl's MCAP datasets and D4RL-style export with independent readers.

Reads every shard of a dataset with the `mcap` PyPI package (not simpl's reader), checks the
message counts against manifest.json and decodes steps by the layout the schema record
declares; then opens the .npz export with numpy and checks it against the same counts.

usage: python tests/check_datasets.py DATASET_DIR EXPORT_NPZ
"""

import json
import struct
import sys
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

failures = []
passed = 0


def check(name, condition, detail=""):
    global passed
    if condition:
        passed += 1
    else:
        failures.append(f"{name}: {detail}")
        print(f"FAIL {name}: {detail}")


def main(dataset_dir: Path, npz_path: Path) -> None:
    manifest = json.loads((dataset_dir / "manifest.json").read_text())
    check("manifest complete", manifest["complete"] is True)
    total_steps = 0
    total_episodes = 0
    for shard in manifest["shards"]:
        steps = episodes = 0
        layout = None
        with open(dataset_dir / shard["file"], "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            check("summary present", summary is not None, shard["file"])
            meta = {m.name: m.metadata for m in reader.iter_metadata()}
            check("dataset metadata", "simpl.dataset" in meta and "crate_version" in meta["simpl.dataset"], shard["file"])
            for schema, channel, message in reader.iter_messages():
                if channel.topic == "/step":
                    if layout is None:
                        check("step schema", schema.name == "simpl.Step" and channel.message_encoding == "simpl-step-f64le-v1")
                        layout = json.loads(schema.data)["layout"]
                    l = layout
                    n = 8 + 4 + 8 * (l["obs_dim"] + l["action_dim"] + 1 + l["nq"] + l["nv"]) + 2
                    if len(message.data) != n:
                        check("step size", False, f"{len(message.data)} != {n}")
                    episode, t = struct.unpack_from("<QI", message.data, 0)
                    obs = struct.unpack_from(f"<{l['obs_dim']}d", message.data, 12)
                    if not all(np.isfinite(obs)):
                        check("finite obs", False, f"episode {episode} step {t}")
                    steps += 1
                elif channel.topic == "/episode":
                    record = json.loads(message.data)
                    check("episode record", record["steps"] > 0 and record["env"] == manifest["env"])
                    episodes += 1
        check("shard steps", steps == shard["transitions"], f"{shard['file']}: {steps} vs {shard['transitions']}")
        check("shard episodes", episodes == shard["episodes"], f"{shard['file']}: {episodes} vs {shard['episodes']}")
        total_steps += steps
        total_episodes += episodes

    data = np.load(npz_path)
    for key in ["observations", "actions", "rewards", "terminals", "timeouts", "infos/qpos", "infos/qvel"]:
        check(f"npz has {key}", key in data.files, str(data.files))
    n = data["observations"].shape[0]
    check("npz transitions", n == total_steps, f"{n} vs {total_steps}")
    check("npz obs dim", data["observations"].shape[1] == manifest["layout"]["obs_dim"])
    check("npz actions in [-1, 1]", float(np.abs(data["actions"]).max()) <= 1.0)
    ends = int(data["terminals"].sum() + data["timeouts"].sum())
    check("one end flag per episode", ends == total_episodes, f"{ends} vs {total_episodes}")
    check("npz dtypes", data["observations"].dtype == np.float32 and data["terminals"].dtype == np.bool_)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
    print(f"{passed} passed, {len(failures)} failed")
    sys.exit(1 if failures else 0)
