//! Fixtures shared by the integration tests.
#![allow(dead_code)] // each test binary uses its own share of them

pub mod toy;

use std::path::Path;
use std::rc::Rc;

use simpl::data::maze::{MazeDataConfig, MazeSource};
use simpl::data::{Dataset, Target, generate};
use simpl::skill::{FrozenSkills, SkillConfig, train_skills};
use tch::Device;

/// A small skill model trained for 300 steps on a 10k-transition maze dataset in `dir`
/// (artefact at `dir/skills/skills.safetensors`).
pub fn maze_skills(dir: &Path) -> Rc<FrozenSkills> {
    let data = dir.join("data");
    let source = MazeSource::new(MazeDataConfig {
        seed: 2,
        transitions: 10_000,
        ..MazeDataConfig::default()
    })
    .unwrap();
    generate(
        &data,
        &source,
        Target {
            transitions: Some(10_000),
            episodes: None,
            shard_size: 32,
            max_indices: 10_000,
        },
    )
    .unwrap();
    let d = Dataset::load(&data).unwrap();
    let config = SkillConfig {
        lstm_embed: 32,
        lstm_hidden: 32,
        encoder_out: 32,
        hidden: 64,
        decoder_layers: 3,
        prior_layers: 3,
        batch: 64,
        steps: 300,
        validation_fraction: 0.2,
        validate_every: 100,
        checkpoint_every: 300,
        threads: 1,
        ..SkillConfig::default()
    };
    train_skills(&dir.join("skills"), &d, &config, 0, Device::Cpu, None).unwrap();
    Rc::new(FrozenSkills::load(&dir.join("skills/skills.safetensors"), Device::Cpu).unwrap())
}
