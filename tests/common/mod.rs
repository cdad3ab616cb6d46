//! Fixtures shared by the integration tests.
#![allow(dead_code)] // each test binary uses its own share of them

pub mod toy;

use std::path::Path;
use std::rc::Rc;
use std::sync::OnceLock;

use simpl::data::maze::{MazeDataConfig, MazeSource};
use simpl::data::{Dataset, Target, generate};
use simpl::skill::{FrozenSkills, SkillConfig, train_skills};
use tch::Device;

/// A small skill model trained for 300 steps on a 10k-transition maze dataset, built once per
/// test binary (the first test that asks trains it, the others wait for it), copied to
/// `dir/skills/skills.safetensors` and loaded from there.
pub fn maze_skills(dir: &Path) -> Rc<FrozenSkills> {
    static BUILT: OnceLock<tempfile::TempDir> = OnceLock::new();
    let built = BUILT.get_or_init(|| {
        let d = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
        train_maze_skills(d.path());
        d
    });
    let artefact = dir.join("skills/skills.safetensors");
    std::fs::create_dir_all(dir.join("skills")).unwrap();
    std::fs::copy(built.path().join("skills/skills.safetensors"), &artefact).unwrap();
    Rc::new(FrozenSkills::load(&artefact, Device::Cpu).unwrap())
}

fn train_maze_skills(dir: &Path) {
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
        validation_fraction: 0.2,
        validate_every: 100,
        ..small_skills(300)
    };
    train_skills(&dir.join("skills"), &d, &config, 0, Device::Cpu, None).unwrap();
}

/// A small kitchen skill model (60-d states, 9-d actions) trained for 100 steps on three
/// planned trajectories, built once per test binary, copied to `dir/skills/skills.safetensors`
/// and loaded from there.
pub fn kitchen_skills(dir: &Path) -> Rc<FrozenSkills> {
    static BUILT: OnceLock<tempfile::TempDir> = OnceLock::new();
    let built = BUILT.get_or_init(|| {
        let d = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
        let data = d.path().join("data");
        let config = simpl::data::kitchen::KitchenDataConfig {
            seed: 3,
            episodes: 3,
            ..simpl::data::kitchen::KitchenDataConfig::default()
        };
        simpl::data::kitchen::generate_kitchen(&data, config, Some(2)).unwrap();
        let dataset = Dataset::load(&data).unwrap();
        let skills = SkillConfig {
            beta: 5e-4,
            validation_fraction: 0.34,
            ..small_skills(100)
        };
        train_skills(
            &d.path().join("skills"),
            &dataset,
            &skills,
            0,
            Device::Cpu,
            None,
        )
        .unwrap();
        d
    });
    let artefact = dir.join("skills/skills.safetensors");
    std::fs::create_dir_all(dir.join("skills")).unwrap();
    std::fs::copy(built.path().join("skills/skills.safetensors"), &artefact).unwrap();
    Rc::new(FrozenSkills::load(&artefact, Device::Cpu).unwrap())
}

/// The fixtures' small skill model: 32/64 wide, 3 layers, batch 64, validating and
/// checkpointing once, at the end of its `steps`.
pub fn small_skills(steps: usize) -> SkillConfig {
    SkillConfig {
        lstm_embed: 32,
        lstm_hidden: 32,
        encoder_out: 32,
        hidden: 64,
        decoder_layers: 3,
        prior_layers: 3,
        batch: 64,
        steps,
        validate_every: steps,
        checkpoint_every: steps,
        threads: 1,
        ..SkillConfig::default()
    }
}

/// The tiny preset of the pipeline-level tests that run the `simpl` binary (6k transitions,
/// 16-wide networks, 4 meta epochs on `goals.csv` in the working directory) with the given
/// `[target]` section.
pub fn tiny_preset_16(target: &str) -> String {
    format!(
        "name = \"tiny\"\nstages = [\"data\", \"skills\", \"meta\", \"spirl\", \"simpl\"]\n{TINY_PHASES_16}\n{target}"
    )
}

const TINY_PHASES_16: &str = r#"
[data]
seed = 2
transitions = 6_000

[skills]
lstm_embed = 16
lstm_hidden = 16
encoder_out = 16
hidden = 32
decoder_layers = 2
prior_layers = 2
batch = 32
steps = 240
validation_fraction = 0.2
validate_every = 40
checkpoint_every = 40
threads = 1

[meta]
goals = "goals.csv"
horizon = 60
epochs = 4
enc_buffer = 300
buffer = 300
reuse_rate = 4.0
checkpoint_every = 1
threads = 1

[meta.simpl]
e_dim = 3
hidden = [16, 16]
batch = 16
n_prior_batch = 1
n_post_batch = 1
post_context = 16

"#;

/// The phases (`[data]` to `[meta.simpl]`) of the tiny presets that the in-process pipeline
/// tests run: 10k transitions, 32-wide networks, 2 meta epochs on the goals file `goals`.
pub fn tiny_phases_32(goals: &Path) -> String {
    format!(
        r#"
[data]
seed = 2
transitions = 10_000

[skills]
lstm_embed = 32
lstm_hidden = 32
encoder_out = 32
hidden = 64
decoder_layers = 3
prior_layers = 3
batch = 64
steps = 200
validation_fraction = 0.2
validate_every = 100
checkpoint_every = 200
threads = 1

[meta]
goals = {goals:?}
horizon = 150
epochs = 2
enc_buffer = 500
buffer = 500
reuse_rate = 8.0
checkpoint_every = 1
threads = 1

[meta.simpl]
e_dim = 3
hidden = [32, 32]
batch = 32
n_prior_batch = 1
n_post_batch = 1
post_context = 32
"#,
        goals = goals.display().to_string()
    )
}

/// The baselines' sections of the tiny presets (`[pearl]`, `[bc]`, `[bc_pearl]`, `[mtrl]`):
/// PEARL's meta-training, the BC policy, BC+PEARL's meta-training and MTRL's experts and
/// distillation in seconds, on `[meta]`'s goals.
pub const TINY_BASELINES: &str = r#"
[pearl]
epochs = 3
tasks_per_epoch = 2
gradient_steps = 3
enc_buffer = 200
buffer = 1000
checkpoint_every = 1
threads = 1
[pearl.agent]
latent = 2
hidden = [16, 16]
encoder_hidden = [16]
meta_batch = 2
context = 8
batch = 16
[bc]
steps = 60
batch = 32
hidden = 16
layers = 2
validation_fraction = 0.2
validate_every = 20
checkpoint_every = 20
[bc_pearl]
epochs = 3
enc_buffer = 200
buffer = 200
reuse_rate = 1.0
checkpoint_every = 1
threads = 1
[bc_pearl.simpl]
e_dim = 2
hidden = [16, 16]
encoder_hidden = 16
batch = 16
n_prior_batch = 1
n_post_batch = 1
post_context = 16
[mtrl]
expert_episodes = 3
steps = 30
tasks_per_step = 2
batch = 16
hidden = [16, 16]
checkpoint_every = 10
[bc_maml]
iterations = 2
meta_batch = 2
hidden = [16]
checkpoint_every = 1
threads = 1
[bc_maml.adaptation]
fast_batch = 2
"#;

/// The preset text of a tiny pipeline run over the BC policy in `dir`: a two-goal training list,
/// a 6k-transition dataset, 40-step episodes, [`TINY_BASELINES`], and target task 7 on seed 0
/// with the `[target]` lines `target`. The working directory becomes `dir`: the data stage
/// writes its dataset under `datasets/generated/` there.
pub fn tiny_bc_preset(dir: &Path, name: &str, stages: &str, target: &str) -> String {
    let goals = dir.join("goals.csv");
    std::fs::write(&goals, "x,y\n12,7\n7,8\n").unwrap();
    std::env::set_current_dir(dir).unwrap();
    format!(
        r#"name = "{name}"
stages = {stages}
[data]
seed = 2
transitions = 6_000
[meta]
goals = "{goals}"
horizon = 40
{TINY_BASELINES}
[target]
tasks = [7]
seeds = [0]
horizon = 40
{target}
"#,
        goals = goals.display(),
    )
}
