//! The contract every environment keeps (as dm_control's suite test runs one check over every
//! domain): spaces and observations agree, bad actions are refused with the index or length
//! and leave the episode usable, stepping before a reset or after the end is an error, the
//! horizon truncates, and a seed fixes the whole trajectory while a fresh reset continues it.

use std::sync::Arc;

use simpl::env::kitchen::{KitchenConfig, KitchenEnv, KitchenTask};
use simpl::env::light::{LightMazeEnv, LightParams};
use simpl::env::maze::{AntMazeEnv, AntMazeTask, Layout, MazeTask, PointMazeEnv};
use simpl::env::{Env, EnvError};

const HORIZON: usize = 12;

/// A deterministic, bounded action sequence.
fn action(t: usize, dim: usize) -> Vec<f64> {
    (0..dim)
        .map(|i| (0.37 * (t * dim + i) as f64).sin())
        .collect()
}

fn trajectory<E: Env>(env: &mut E, seed: u64) -> Vec<u64> {
    let dim = env.action_space().dim();
    let (obs, _) = env.reset(Some(seed)).unwrap();
    let mut bits: Vec<u64> = obs.iter().map(|v| v.to_bits()).collect();
    for t in 0..HORIZON - 2 {
        bits.extend(
            env.step(&action(t, dim))
                .unwrap()
                .obs
                .iter()
                .map(|v| v.to_bits()),
        );
    }
    bits
}

/// `make` builds a fresh env whose episodes end after `HORIZON` steps at the latest.
fn env_contract<E: Env>(name: &str, make: impl Fn() -> E) {
    let mut env = make();
    let (obs_dim, act_dim) = (env.observation_space().dim(), env.action_space().dim());
    assert!(
        matches!(env.step(&vec![0.0; act_dim]), Err(EnvError::NotReset)),
        "{name}: a step before reset"
    );
    let (obs, _) = env.reset(Some(1)).unwrap();
    assert_eq!(obs.len(), obs_dim, "{name}: observation length");
    assert!(obs.iter().all(|v| v.is_finite()), "{name}: {obs:?}");
    match env.step(&vec![0.0; act_dim - 1]) {
        Err(EnvError::ActionLength { expected, found }) => {
            assert_eq!((expected, found), (act_dim, act_dim - 1), "{name}")
        }
        other => panic!("{name}: a short action gave {:?}", other.map(|s| s.obs)),
    }
    let mut nan = vec![0.0; act_dim];
    nan[act_dim - 1] = f64::NAN;
    match env.step(&nan) {
        Err(EnvError::NonFiniteAction { index, .. }) => assert_eq!(index, act_dim - 1, "{name}"),
        other => panic!("{name}: a NaN action gave {:?}", other.map(|s| s.obs)),
    }
    // The episode survives the refused actions and truncates at the horizon.
    let mut steps = 0;
    loop {
        let step = env.step(&vec![0.0; act_dim]).unwrap();
        steps += 1;
        assert_eq!(step.obs.len(), obs_dim, "{name}");
        assert!(step.reward.is_finite(), "{name}");
        if step.done() {
            assert!(step.truncated || step.terminated, "{name}");
            break;
        }
        assert!(steps < HORIZON, "{name}: no truncation after {steps} steps");
    }
    assert!(
        matches!(env.step(&vec![0.0; act_dim]), Err(EnvError::EpisodeOver)),
        "{name}: a step after the end"
    );
    // A seed fixes the trajectory; another seed or a seedless reset gives another.
    let (a, b, c) = (
        trajectory(&mut make(), 5),
        trajectory(&mut make(), 5),
        trajectory(&mut make(), 6),
    );
    assert_eq!(a, b, "{name}: same seed, different trajectory");
    assert_ne!(a, c, "{name}: seeds 5 and 6 gave the same trajectory");
    let mut env = make();
    let (first, _) = env.reset(Some(5)).unwrap();
    let (next, _) = env.reset(None).unwrap();
    assert_ne!(first, next, "{name}: a seedless reset repeated the start");
}

fn maze_task() -> MazeTask {
    MazeTask {
        horizon: HORIZON,
        ..MazeTask::simpl([1.0, 19.0])
    }
}

#[test]
fn the_mujoco_point_maze_keeps_the_contract() {
    let layout = Arc::new(Layout::simpl());
    env_contract("point maze", || {
        PointMazeEnv::new(layout.clone(), maze_task()).unwrap()
    });
}

#[test]
fn the_light_point_maze_keeps_the_contract() {
    let layout = Arc::new(Layout::simpl());
    env_contract("light point maze", || {
        LightMazeEnv::light(layout.clone(), maze_task(), LightParams::default()).unwrap()
    });
}

#[test]
fn the_ant_maze_keeps_the_contract() {
    let layout = Layout::named("ant-umaze").unwrap();
    env_contract("ant maze", || {
        let task = AntMazeTask {
            horizon: HORIZON,
            ..AntMazeTask::d4rl(&layout).unwrap()
        };
        AntMazeEnv::new(&layout, task).unwrap()
    });
}

#[test]
fn the_kitchen_keeps_the_contract() {
    env_contract("kitchen", || {
        let config = KitchenConfig {
            horizon: HORIZON,
            ..KitchenConfig::default()
        };
        KitchenEnv::new(KitchenTask::mixed(), config).unwrap()
    });
}
