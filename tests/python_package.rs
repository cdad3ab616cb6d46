//! The Python package (`python/`, `simpl_gym`) against the Rust API: this test records a
//! trajectory of each registered environment through the Rust API (fixed seed, seeded random
//! actions) and runs the package's Python tests with them, which replay the same seed and
//! actions through gymnasium and compare every observation, reward and flag exactly; it also
//! generates a small maze dataset, which the Python tests export to Minari and check against
//! the MCAP shards, and exports it once more through `simpl data export --format minari`.
//!
//! Ignored by plain `cargo test`: it needs the package built into `.venv` (`maturin develop`),
//! which `scripts/test` does before running it with `--ignored`.

use std::path::Path;
use std::sync::Arc;

use rand::Rng;
use serde_json::json;
use simpl::env::Env;
use simpl::env::kitchen::{KitchenConfig, KitchenEnv, KitchenTask};
use simpl::env::light::{LightMazeEnv, LightParams};
use simpl::env::maze::{AntMazeEnv, AntMazeTask, GoalSet, Layout, MazeTask, PointMazeEnv};

/// A trajectory of `env` from `reset(seed)` under uniform random actions in the action box.
fn record(id: &str, mut env: Box<dyn Env>, seed: u64, steps: usize) -> serde_json::Value {
    let mut rng = simpl::rng::stream(seed, "python-package-test", 0);
    let (obs, _) = env.reset(Some(seed)).unwrap();
    let mut observations = vec![obs];
    let (mut actions, mut rewards, mut done) = (vec![], vec![], vec![]);
    let space = env.action_space().clone();
    for _ in 0..steps {
        let action: Vec<f64> = space
            .low
            .iter()
            .zip(&space.high)
            .map(|(lo, hi)| rng.random_range(*lo..*hi))
            .collect();
        let step = env.step(&action).unwrap();
        observations.push(step.obs.clone());
        rewards.push(step.reward);
        done.push([step.terminated, step.truncated]);
        actions.push(action);
        if step.done() {
            break;
        }
    }
    json!({"id": id, "seed": seed, "actions": actions, "observations": observations,
           "rewards": rewards, "done": done})
}

#[test]
#[ignore = "needs the Python package in .venv (scripts/test builds it and runs this)"]
fn the_python_package_steps_the_same_trajectories_as_the_rust_api() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = root.join(".venv/bin/python");
    assert!(
        python.is_file(),
        "{} is missing: run scripts/setup",
        python.display()
    );
    let goal = GoalSet::Target.goals().unwrap()[0];
    let simpl_layout = Arc::new(Layout::simpl());
    let ant_layout = Layout::named("ant-umaze").unwrap();
    let cases = vec![
        record(
            "simpl/PointMaze-v0",
            Box::new(PointMazeEnv::new(simpl_layout.clone(), MazeTask::simpl(goal)).unwrap()),
            11,
            60,
        ),
        record(
            "simpl/LightPointMaze-v0",
            Box::new(
                LightMazeEnv::light(simpl_layout, MazeTask::simpl(goal), LightParams::default())
                    .unwrap(),
            ),
            12,
            60,
        ),
        record(
            "simpl/AntMaze-v0",
            Box::new(
                AntMazeEnv::new(&ant_layout, AntMazeTask::d4rl(&ant_layout).unwrap()).unwrap(),
            ),
            13,
            40,
        ),
        record(
            "simpl/Kitchen-v0",
            Box::new(KitchenEnv::new(KitchenTask::mixed(), KitchenConfig::default()).unwrap()),
            14,
            40,
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("trajectories.json");
    std::fs::write(&file, serde_json::to_string(&cases).unwrap()).unwrap();
    let dataset = dir.path().join("maze");
    let simpl = |args: &[&std::ffi::OsStr]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_simpl"))
            .args(args)
            .env("MINARI_DATASETS_PATH", dir.path().join("minari"))
            .output()
            .unwrap()
    };
    let made = simpl(&[
        "data".as_ref(),
        "maze".as_ref(),
        "--out".as_ref(),
        dataset.as_os_str(),
        "--transitions".as_ref(),
        "3000".as_ref(),
        "--seed".as_ref(),
        "5".as_ref(),
    ]);
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    let out = std::process::Command::new(&python)
        .args(["-m", "unittest", "discover", "-v", "-s"])
        .arg(root.join("python/tests"))
        .env("SIMPL_RUST_TRAJECTORIES", &file)
        .env("SIMPL_TEST_DATASET", &dataset)
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the Python tests failed:\n{log}");
    for test in [
        "test_trajectories_equal_the_rust_apis",
        "test_every_array_equals_the_mcap_source",
    ] {
        assert!(log.contains(test), "{test} did not run:\n{log}");
    }
    assert!(
        !log.contains("skipped"),
        "a Python test was skipped:\n{log}"
    );
    let exported = simpl(&[
        "data".as_ref(),
        "export".as_ref(),
        dataset.as_os_str(),
        "--format".as_ref(),
        "minari".as_ref(),
        "--out".as_ref(),
        "simpl/cli-v0".as_ref(),
    ]);
    assert!(
        exported.status.success(),
        "{}",
        String::from_utf8_lossy(&exported.stderr)
    );
    assert!(String::from_utf8_lossy(&exported.stdout).contains("→ Minari dataset 'simpl/cli-v0'"));
    assert!(
        dir.path()
            .join("minari/simpl/cli-v0/data/main_data.hdf5")
            .is_file()
    );
}
