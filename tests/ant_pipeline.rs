//! The ant maze end to end: its presets and tasks, and every command that takes `--env ant`
//! (run through the binary, at toy sizes).

use std::path::Path;
use std::process::{Command, Output};

use simpl::env::any::{AnyEnv, TaskSpec, build_envs};
use simpl::env::kitchen::KitchenSceneKind;
use simpl::env::maze::{AntMazeFrame, GoalSet, Layout, ant_maze_goals};
use simpl::env::{Env, EnvKind};
use simpl::experiment::Preset;
use simpl::meta::train::training_tasks;

fn simpl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simpl"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("the simpl binary runs")
}

fn ok(out: &Output, what: &str) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{what} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

#[test]
fn the_ant_presets_build_ant_tasks_in_their_maze() {
    for name in ["ant-quick", "ant-long"] {
        let preset = Preset::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(preset.env, EnvKind::Ant, "{name}");
        assert_eq!(preset.meta.goals, GoalSet::AntTrain);
        assert_eq!(preset.target.goals, GoalSet::AntTarget);
        let tasks = training_tasks(&preset.meta).unwrap();
        assert_eq!(tasks.len(), 40);
        assert!(tasks.iter().all(|t| matches!(t, TaskSpec::Ant(..))));
        let layout = Layout::named(&preset.meta.maze.layout).unwrap();
        let (_, train) = ant_maze_goals(&layout, preset.meta.maze.start);
        let frame = AntMazeFrame::of(&layout);
        let mut envs = build_envs(&tasks[..3], 0, KitchenSceneKind::Primitive).unwrap();
        for (env, goal) in envs.iter_mut().zip(&train) {
            let AnyEnv::Ant(ant) = env else {
                panic!("an ant task builds an ant env")
            };
            let (obs, info) = ant.reset(Some(1)).unwrap();
            assert_eq!(obs.len(), 29);
            // The R cell is the origin; the goal is its cell coordinates in metres.
            assert!(obs[0].abs() < 0.2 && obs[1].abs() < 0.2, "{obs:?}");
            assert_eq!(ant.goal(), frame.point(*goal));
            assert_eq!(ant.task().horizon, 1000);
            assert!(info.goal_distance.unwrap() > 3.0);
        }
    }
}

#[test]
fn every_ant_command_runs() {
    let dir = tempfile::tempdir().unwrap();
    let path = |p: &str| dir.path().join(p).display().to_string();
    let config = dir.path().join("controller.toml");
    std::fs::write(
        &config,
        "episodes = 2\nrandom_episodes = 1\neval_every = 0\nfinal_eval_targets = 2\n\
         [task]\nhorizon = 20\n[sac]\nhidden = [16, 16]\nbatch = 8\n",
    )
    .unwrap();
    let out = simpl(&[
        "ant-controller",
        "train",
        "--out",
        &path("controller"),
        "--config",
        &config.display().to_string(),
    ]);
    assert!(ok(&out, "ant-controller train").contains("2 random targets"));
    assert!(Path::new(&path("controller/controller.safetensors")).exists());
    let out = simpl(&[
        "ant-controller",
        "eval",
        &path("controller"),
        "--targets",
        "2",
        "--out",
        &path("eval.json"),
    ]);
    ok(&out, "ant-controller eval");
    assert!(Path::new(&path("eval.json")).exists());

    let out = simpl(&[
        "expert",
        "--env",
        "ant",
        "--controller",
        &path("controller"),
        "--layout",
        "ant-umaze",
        "--episodes",
        "1",
    ]);
    assert!(ok(&out, "expert --env ant").contains("Ant controller on ant-umaze"));

    let out = simpl(&["profile", "--env", "ant", "--steps", "20"]);
    assert!(ok(&out, "profile --env ant").contains("20 env steps"));

    // An untrained controller reaches no goal: the generator gives up after as many tries as
    // transitions asked for, and says so.
    let data = dir.path().join("data.toml");
    std::fs::write(&data, "max_steps = 20\n").unwrap();
    let out = simpl(&[
        "data",
        "ant",
        "--out",
        &path("ant-data"),
        "--controller",
        &path("controller"),
        "--config",
        &data.display().to_string(),
        "--layout",
        "ant-umaze",
        "--transitions",
        "5",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("gave up after 5 episode indices with 0 kept"),
        "{stderr}"
    );

    let out = simpl(&[
        "train",
        "--method",
        "sac",
        "--env",
        "ant",
        "--task",
        "3",
        "--episodes",
        "1",
        "--horizon",
        "20",
        "--out",
        &path("sac"),
    ]);
    ok(&out, "train --env ant");
    let metrics = std::fs::read_to_string(path("sac/metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 2, "{metrics}");
}

/// The published controller (`reports/ant-controller/`) drives a small D4RL-style dataset in
/// the U-maze: it validates, and every kept episode ends within 0.5 m of its goal.
#[test]
fn a_small_ant_dataset_validates_and_every_episode_reaches_its_goal() {
    use simpl::data::ant::{AntDataConfig, AntSource, DEFAULT_CONTROLLER};
    use simpl::data::{Dataset, Target, generate};
    use simpl::experiment::ant_controller::AntController;

    let controller = Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_CONTROLLER);
    let gait = AntController::load(&controller, tch::Device::Cpu)
        .unwrap()
        .gait();
    let config = AntDataConfig {
        layout: "ant-umaze".into(),
        controller: controller.display().to_string(),
        transitions: 600,
        ..AntDataConfig::default()
    };
    let source = AntSource::new(config, &gait).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let target = Target {
        transitions: Some(600),
        episodes: None,
        shard_size: 4,
        max_indices: 40,
    };
    let summary = generate(dir.path(), &source, target).unwrap();
    assert!(summary.transitions >= 600, "{summary:?}");
    let data = Dataset::load(dir.path()).unwrap();
    assert_eq!(data.manifest.env, "ant");
    for e in &data.episodes {
        let goal = [
            e.meta.extra["goal_x"].parse::<f64>().unwrap(),
            e.meta.extra["goal_y"].parse::<f64>().unwrap(),
        ];
        let last = &e.meta.final_obs;
        let d = (last[0] - goal[0]).hypot(last[1] - goal[1]);
        assert!(
            d <= 0.5,
            "episode {} ends {d:.2} m from its goal",
            e.meta.index
        );
        assert!(*e.terminals.last().unwrap(), "episode {}", e.meta.index);
        assert_eq!(e.layout.obs_dim, 29);
    }
}

/// `simpl run` on a tiny ant preset, every stage the ant presets run: data from the published
/// controller, phase 1, the skill evaluation, meta-training, SPiRL, SiMPL and SAC, and the
/// report.
#[test]
fn a_tiny_ant_pipeline_runs_every_stage() {
    use simpl::experiment::pipeline::run_pipeline;

    let tmp = tempfile::tempdir().unwrap();
    let controller = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(simpl::data::ant::DEFAULT_CONTROLLER)
        .display()
        .to_string();
    let text = format!(
        r#"
name = "tiny-ant"
env = "ant"
stages = ["data", "skills", "skill-eval", "meta", "spirl", "simpl", "sac"]

[ant_data]
layout = "ant-umaze"
controller = {controller:?}
transitions = 3000

[skills]
lstm_embed = 32
lstm_hidden = 32
encoder_out = 32
hidden = 64
decoder_layers = 3
prior_layers = 3
batch = 64
steps = 100
validation_fraction = 0.2
validate_every = 50
checkpoint_every = 100
threads = 1

[skill_eval]
episodes = 2
horizon = 40
layout = "ant-umaze"
start = [1.0, 1.0]
goals = "ant-target"

[meta]
goals = "ant-train"
horizon = 60
epochs = 1
enc_buffer = 300
buffer = 300
reuse_rate = 4.0
checkpoint_every = 1
threads = 1

[meta.maze]
layout = "ant-umaze"
start = [1.0, 1.0]

[meta.simpl]
e_dim = 3
hidden = [32, 32]
batch = 32
n_prior_batch = 1
n_post_batch = 1
post_context = 32

[target]
goals = "ant-target"
tasks = [0]
seeds = [0]
episodes = 2
horizon = 60
conditioning_episodes = 1
baseline_hidden = [32, 32]
sac_updates_per_transition = 0.05

[target.maze]
layout = "ant-umaze"
start = [1.0, 1.0]
"#
    );
    let preset = Preset::parse(&text, Path::new("tiny-ant.toml")).unwrap();
    // The dataset goes to `datasets/generated/` under the working directory.
    std::env::set_current_dir(tmp.path()).unwrap();
    let report = run_pipeline(&preset, &tmp.path().join("runs"), tch::Device::Cpu).unwrap();
    for needle in [
        "## Ant dataset",
        "## Skill model (phase 1)",
        "## Target tasks",
    ] {
        assert!(
            report.contains(needle),
            "report lacks {needle:?}:\n{report}"
        );
    }
    let run = tmp.path().join("runs/tiny-ant");
    for method in ["simpl", "spirl", "sac"] {
        let rows =
            std::fs::read_to_string(run.join(format!("targets/{method}-task0-seed0/metrics.csv")))
                .unwrap_or_else(|e| panic!("{method}: {e}"));
        assert_eq!(rows.lines().count(), 3, "{method}:\n{rows}");
    }
}
