//! Where a preset's datasets live: `datasets/generated/<name>`, one folder per generator
//! config, shared by the runs that use it.

use std::path::{Path, PathBuf};

use crate::data::ant::AntDataConfig;
use crate::data::kitchen::KitchenDataConfig;
use crate::data::maze::MazeDataConfig;
use crate::env::kitchen::KitchenSceneKind;

/// Where a preset's kitchen dataset lives.
pub fn kitchen_dataset_dir(config: &KitchenDataConfig) -> PathBuf {
    let mut rest = KitchenDataConfig {
        seed: 0,
        episodes: 0,
        ..config.clone()
    };
    rest.env.scene = KitchenSceneKind::Primitive;
    let base = KitchenDataConfig {
        seed: 0,
        episodes: 0,
        ..KitchenDataConfig::default()
    };
    let scene = match config.env.scene {
        KitchenSceneKind::Primitive => "",
        KitchenSceneKind::Mesh => "-mesh",
    };
    PathBuf::from("datasets/generated").join(format!(
        "kitchen-{}-s{}{scene}{}",
        config.episodes,
        config.seed,
        digest_if_changed(&rest, &base)
    ))
}

/// Where a preset's ant dataset lives: layout, size and seed spelt out, a digest of any other
/// setting (the controller's path included) that differs from the default.
pub fn ant_dataset_dir(config: &AntDataConfig) -> PathBuf {
    let spelt = |c: &AntDataConfig| AntDataConfig {
        layout: String::new(),
        seed: 0,
        transitions: 0,
        ..c.clone()
    };
    // The ant layouts' names already say "ant-".
    let family = if config.layout.starts_with("ant-") {
        ""
    } else {
        "ant-"
    };
    PathBuf::from("datasets/generated").join(format!(
        "{family}{}-{}-s{}{}",
        config.layout,
        config.transitions,
        config.seed,
        digest_if_changed(&spelt(config), &spelt(&AntDataConfig::default()))
    ))
}

/// Where a preset's maze dataset lives: one folder per generator config, shared by runs. The
/// name spells out layout, size, seed and noise; any other setting that differs from the
/// default adds a digest of the config, so two configs never share a folder.
pub fn dataset_dir(config: &MazeDataConfig) -> PathBuf {
    let noise = if config.action_noise > 0.0 {
        format!("-noise{}", config.action_noise)
    } else {
        String::new()
    };
    let physics = if config.physics.is_mujoco() {
        String::new()
    } else {
        format!("-{}", config.physics)
    };
    let walls = if config.walls.is_cells() {
        String::new()
    } else {
        format!("-{}", config.walls)
    };
    let spelt = |c: &MazeDataConfig| MazeDataConfig {
        layout: String::new(),
        seed: 0,
        transitions: 0,
        action_noise: 0.0,
        physics: Default::default(),
        walls: Default::default(),
        ..c.clone()
    };
    PathBuf::from("datasets/generated").join(format!(
        "maze-{}-{}-s{}{noise}{physics}{walls}{}",
        config.layout,
        config.transitions,
        config.seed,
        digest_if_changed(&spelt(config), &spelt(&MazeDataConfig::default()))
    ))
}

/// `-c` and 8 hex digits of the SHA-256 of `config`'s JSON if it differs from `default`, else
/// nothing (so the folders of default configs keep the names they always had).
fn digest_if_changed<T: serde::Serialize + PartialEq>(config: &T, default: &T) -> String {
    use sha2::{Digest, Sha256};
    if config == default {
        return String::new();
    }
    let json = serde_json::to_vec(config).expect("configs serialise");
    let sum = Sha256::digest(json);
    format!(
        "-c{}",
        sum[..4]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect::<String>()
    )
}

/// An exclusive lock on a dataset folder of the shared cache (`<folder>.lock` beside it), held
/// while the data stage writes or checks it, so that two runs (a sweep's units side by side)
/// never write the same shards at once: the second waits, then finds the dataset complete.
/// Released when dropped.
pub fn dataset_lock(dir: &Path) -> Result<std::fs::File, super::PipelineError> {
    let name = dir
        .file_name()
        .map_or_else(|| "dataset".into(), |n| n.to_string_lossy().into_owned());
    let path = dir.with_file_name(format!("{name}.lock"));
    crate::files::lock_exclusive(&path).map_err(|source| super::PipelineError::Io { path, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_configs_keep_their_names_and_any_other_setting_gets_its_own_folder() {
        let base = MazeDataConfig {
            transitions: 1_000_000,
            ..MazeDataConfig::default()
        };
        assert_eq!(
            dataset_dir(&base),
            PathBuf::from("datasets/generated/maze-simpl-seed0-1000000-s0")
        );
        let longer = MazeDataConfig {
            max_steps: base.max_steps + 1,
            ..base.clone()
        };
        let fewer = MazeDataConfig {
            drop_at_most: base.drop_at_most + 1,
            ..base.clone()
        };
        let names: std::collections::BTreeSet<PathBuf> = [&base, &longer, &fewer]
            .map(dataset_dir)
            .into_iter()
            .collect();
        assert_eq!(names.len(), 3, "{names:?}");
        assert!(dataset_dir(&longer).to_string_lossy().contains("-s0-c"));
        assert_eq!(dataset_dir(&longer), dataset_dir(&longer.clone()), "stable");
        let light = MazeDataConfig {
            physics: crate::env::maze::MazePhysics::Light,
            ..base.clone()
        };
        assert_eq!(
            dataset_dir(&light),
            PathBuf::from("datasets/generated/maze-simpl-seed0-1000000-s0-light")
        );
        let kitchen = KitchenDataConfig::default();
        let other = KitchenDataConfig {
            max_attempts: kitchen.max_attempts + 1,
            ..kitchen.clone()
        };
        assert!(
            !kitchen_dataset_dir(&kitchen)
                .to_string_lossy()
                .contains("-c")
        );
        assert_ne!(kitchen_dataset_dir(&kitchen), kitchen_dataset_dir(&other));
        let mut mesh = kitchen.clone();
        mesh.env.scene = KitchenSceneKind::Mesh;
        assert_eq!(
            kitchen_dataset_dir(&mesh),
            PathBuf::from("datasets/generated/kitchen-600-s0-mesh")
        );
    }
}
