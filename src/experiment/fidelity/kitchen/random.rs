//! Random action sequences in both kitchen scenes: the divergence the physics alone makes when
//! no planner steers the arm.
//!
//! Each sequence is smooth random D4RL actions, a_t = clip(0.8 a_{t−1} + 0.6 ε_t, −1, 1) with
//! ε_t ~ N(0, I), applied from D4RL's init state through the velocity law on each scene's own
//! state (closed loop, no observation noise), so the arm sweeps through free space, the
//! kitchen's fronts and itself.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

use super::replay::env_step;
use super::{Replay, divergence};
use crate::env::EnvError;
use crate::env::kitchen::{KitchenScene, QPOS_DIM, ROBOT_DOFS};

/// One random sequence run in both scenes.
#[derive(Debug, Clone, Serialize)]
pub struct RandomRun {
    /// The sequence's number (its random stream under the comparison's seed).
    pub sequence: u64,
    /// Env steps.
    pub steps: usize,
    /// Physics seconds in each scene.
    pub seconds: (f64, f64),
    /// Per step, the channels' divergence (not serialised: the report aggregates it).
    #[serde(skip)]
    pub divergence: Vec<[f64; 8]>,
}

/// The actions of sequence `sequence` under `seed`.
pub fn random_actions(seed: u64, sequence: u64, steps: usize) -> Vec<[f64; ROBOT_DOFS]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(sequence);
    let mut a = [0.0; ROBOT_DOFS];
    (0..steps)
        .map(|_| {
            for v in &mut a {
                let e: f64 = StandardNormal.sample(&mut rng);
                *v = (0.8 * *v + 0.6 * e).clamp(-1.0, 1.0);
            }
            a
        })
        .collect()
}

fn run_in(scene: &mut KitchenScene, actions: &[[f64; ROBOT_DOFS]]) -> Result<Replay, EnvError> {
    let ctrl_range: Vec<[f64; 2]> = scene.data.model().actuator_ctrlrange()[..ROBOT_DOFS].to_vec();
    scene.reset()?;
    let mut qpos = Vec::with_capacity(actions.len());
    let start = Instant::now();
    for (t, action) in actions.iter().enumerate() {
        let observed: [f64; ROBOT_DOFS] = std::array::from_fn(|i| scene.qpos()[i]);
        env_step(scene, &observed, action, &ctrl_range, t)?;
        qpos.push(std::array::from_fn::<f64, QPOS_DIM, _>(|i| scene.qpos()[i]));
    }
    Ok(Replay {
        qpos,
        completed: Vec::new(),
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Runs sequence `sequence` (under `seed`) of `steps` steps in both scenes.
pub fn run_random(
    scenes: &mut [KitchenScene; 2],
    seed: u64,
    sequence: u64,
    steps: usize,
) -> Result<RandomRun, EnvError> {
    let actions = random_actions(seed, sequence, steps);
    let a = run_in(&mut scenes[0], &actions)?;
    let b = run_in(&mut scenes[1], &actions)?;
    Ok(RandomRun {
        sequence,
        steps,
        seconds: (a.seconds, b.seconds),
        divergence: divergence(&a, &b),
    })
}
